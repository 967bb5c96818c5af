"""Shared fixtures. MuJoCo rendering is never needed, but dm_control reads MUJOCO_GL at import."""

import os

os.environ.setdefault(
    "MUJOCO_GL", "egl"
)  # the CLI sets both in etc_mujoco.__main__.entry; tests import the library directly
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off,re_sdk::recording_stream=off")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from etc_mujoco.control.base import ControlOutput, Observation  # noqa: E402


class ScriptedTorque:
    """A test controller that applies a known torque sequence τ(t) to every follower.

    Not a control law: it exists so plant tests can drive the arms open-loop.
    """

    order = 2
    weight_names: tuple[str, ...] = ()

    def __init__(self, torque_of_t):
        self.torque_of_t = torque_of_t

    def reset(self, obs: Observation) -> None:
        pass

    def step(self, obs: Observation) -> ControlOutput:
        n = obs.y.shape[0]
        tau = np.broadcast_to(np.asarray(self.torque_of_t(obs.t), dtype=float), (n,)).copy()
        zero = np.zeros(n)
        return ControlOutput(
            u=tau,
            torque=tau,
            u_star=zero,
            kappa=tau,
            u_f=tau,
            z=np.zeros((n, 2)),
            triggered=np.ones(n, bool),
            mode=np.full(n, 2, np.int8),
            weights={},
        )

    def summary(self) -> dict:
        return {}


@pytest.fixture
def scripted():
    return ScriptedTorque
