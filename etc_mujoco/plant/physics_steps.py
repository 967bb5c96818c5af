"""MuJoCo's divergence warnings the physics steps watch, and the views into MjData they read and write
(the physics steps of :class:`~etc_mujoco.plant.plant.Plant`)."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from ..errors import DivergenceError

#: MuJoCo's warning counters the loop watches: bad acceleration; |ctrl| > 1e10 or NaN (zeroed by MuJoCo)
BADQACC, BADCTRL = int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADCTRL)


def raise_divergence(
    warn: npt.NDArray[np.int32],
    follower_qvel: npt.NDArray[np.float64],
    ctrl: npt.NDArray[np.float64],
    t: float,
    warn_before: int,
    ctrl_before: int,
) -> None:
    """MuJoCo counted a bad acceleration or a bad control in the step that just ran: stop.

    Args:
        warn: MjData's warning counters (``data.warning.number``).
        follower_qvel: each follower's joint velocity, shape ``(n_followers,)``.
        ctrl: the control each follower's motor was given, shape ``(n_followers,)``.
        t: simulation time of the step [s]; ``warn_before``/``ctrl_before``: the counters before it.

    Raises:
        DivergenceError: naming the time, the worst follower and MuJoCo's warning.
    """
    if warn[BADQACC] > warn_before:
        yd = np.abs(follower_qvel)
        worst = int(np.argmax(np.where(np.isfinite(yd), yd, np.inf))) + 1
        raise DivergenceError(t, worst, "MuJoCo warning BADQACC (bad acceleration)", "non-finite")
    if warn[BADCTRL] > ctrl_before:
        bad = int(np.argmax(~np.isfinite(ctrl) | (np.abs(ctrl) > 1e10))) + 1
        raise DivergenceError(t, bad, "MuJoCo warning BADCTRL (actuator control)", "non-finite or > 1e10")


def field_view(field: npt.NDArray[np.float64], adr: npt.NDArray[np.int64]) -> npt.NDArray[np.float64] | None:
    """``field[adr]`` as a view (basic slicing) when ``adr`` is evenly spaced and increasing, else ``None``."""
    adr = np.asarray(adr)
    if adr.size == 0:
        return None
    step = int(adr[1] - adr[0]) if adr.size > 1 else 1
    if step <= 0 or not np.array_equal(adr, adr[0] + step * np.arange(adr.size)):
        return None
    return field[int(adr[0]) : int(adr[-1]) + 1 : step]
