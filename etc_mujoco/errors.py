"""Exception types of etc-mujoco, each mapped to one process exit code by the CLI.

=====================  =========  ==================================================
exception              exit code  meaning
=====================  =========  ==================================================
``ConfigError``        2          a setting, a file or a model is invalid
``ModelError``         2          the MJCF cannot be used (subclass of ConfigError)
``DivergenceError``    3          the closed loop blew up (non-finite / exploding)
``KeyboardInterrupt``  130        Ctrl-C or SIGTERM
any other exception    1          a bug or an environment failure (traceback shown)
=====================  =========  ==================================================

After the run directory exists, every one of these still leaves ``summary.json`` with the status
(``diverged``, ``interrupted``, ``failed``) and finished recordings; docs/failure-modes.md has the
table of what the user sees in each case.
"""

from __future__ import annotations


class EtcError(Exception):
    """Base class of the errors this package raises on purpose."""

    exit_code = 1


class ConfigError(EtcError, ValueError):
    """An invalid setting: the message names the field and the value."""

    exit_code = 2


class ModelError(ConfigError):
    """An MJCF model that cannot be used as a follower (missing, malformed, no actuated joint)."""


class ParameterConditionWarning(UserWarning):
    """A controller parameter breaks one of the paper's design conditions."""


class DivergenceError(EtcError):
    """The simulation diverged: a non-finite or exploding state, or MuJoCo's bad-acceleration warning.

    Attributes:
        t: simulation time [s] at which the divergence was detected.
        follower: 1-based follower index (``None`` when it cannot be attributed).
        quantity: what diverged, as raised: ``"qpos"``/``"qvel"`` (Plant.check_finite), ``"control torque"``
            (the loop), ``"z_1"``, ``"u*"``, ``"kappa"``, ``"u_f"``, ``"weight W_h_1"`` (the controller's
            state), ``"MuJoCo warning BADQACC (bad acceleration)"``, ``"MuJoCo warning BADCTRL (actuator
            control)"`` (the plant).
        value: the offending value, or a word (``"non-finite"``) when MuJoCo only flags it.
    """

    exit_code = 3

    def __init__(self, t: float, follower: int | None, quantity: str, value: float | str = "") -> None:
        self.t = float(t)
        self.follower = follower
        self.quantity = quantity
        self.value = value
        who = f"follower {follower}" if follower is not None else "the scene"
        super().__init__(f"diverged at t = {self.t:.4f} s: {quantity} of {who} is {value}")
