"""Shared fixtures. MuJoCo rendering is never needed, but dm_control reads MUJOCO_GL at import."""

import os

# the CLI sets both in etc_mujoco.__main__.entry; the tests import the library directly
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off,re_sdk::recording_stream=off")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from etc_mujoco.control.base import MODE_CONTINUOUS, MODE_STATIC, ControlOutput, Observation  # noqa: E402


def paper_disturbance(t, y, y_dot, u, plant, draw):
    """The oracle of the physics steps' disturbance: (deterministic, fault, noise) [N·m] at one physics
    step, written the plain way from the config (Plant.step_period fuses it; tests/test_plant.py
    compares the two). ``draw()`` gives the next ``(N,)`` standard normals, in the order the plant draws.

    deterministic = −f (or −f ΔW/Δt in diffusion mode, reported under noise), f = θ̇² sin θ + 0.1 sin t
    cos(θ θ̇); fault = −c_i(t) ξ, c_i = 1 − e^{−μ_i (t − T_0,i)} after T_0,i, ξ = 10(θ θ̇ + sin u) + 8;
    noise = σ_w ΔW/Δt with ΔW ~ N(0, Δt), i.e. σ_w N(0, 1)/√Δt. f and the fault only where
    ``plant.paper_mask``.
    """
    d, mask, dt = plant.cfg.disturbance, plant.paper_mask, plant.physics_dt
    paper = bool(mask.any())
    zero = np.zeros(plant.n)
    det, fault, noise = zero, zero, zero
    f = y_dot * y_dot * np.sin(y) + 0.1 * np.sin(t) * np.cos(y * y_dot)
    if paper and d.f_mode == "deterministic":
        det = np.where(mask, -f, 0.0)
    elif paper and d.f_mode == "diffusion" and d.noise:
        noise = np.where(mask, -f * draw() / np.sqrt(dt), 0.0)
    if paper and d.fault:
        s = t - plant.fault_t0
        c = np.where(s >= 0.0, 1.0 - np.exp(-plant.fault_mu * np.maximum(s, 0.0)), 0.0)
        fault = np.where(mask, -c * (10.0 * (y * y_dot + np.sin(u)) + 8.0), 0.0)
    if d.noise and d.f_mode in ("deterministic", "wiener") and np.any(plant.wiener > 0):
        noise = plant.wiener * draw() / np.sqrt(dt)
    return det, fault, noise


class StubController:
    """The test suite's one stand-in controller (not a control law): torque τ = ``law(t, y)`` on every
    follower, with the rest of its :class:`ControlOutput` given rather than computed.

    Args:
        law: τ(t, y) [N·m], a number or ``(N,)``.
        events: every period an event (mode MODE_CONTINUOUS) or none (mode MODE_STATIC).
        weight_names: the names of :attr:`ControlOutput.weights` it reports.
        overrides: ``(t, n) -> {field: value}`` replacing fields of the output (e.g. a NaN κ).
    """

    order = 2

    def __init__(self, law, *, events=True, weight_names=(), overrides=None):
        self.law, self.events, self.overrides = law, events, overrides
        self.weight_names: tuple[str, ...] = tuple(weight_names)

    @classmethod
    def open_loop(cls, torque_of_t):
        """A known torque sequence τ(t) on every follower, every period an event (plant tests)."""
        return cls(lambda t, y: torque_of_t(t))

    def reset(self, obs: Observation) -> None:
        pass

    def step(self, obs: Observation) -> ControlOutput:
        n = obs.y.shape[0]
        tau = np.broadcast_to(np.asarray(self.law(obs.t, obs.y), dtype=float), (n,)).copy()
        fields = dict(
            u=tau,
            torque=tau,
            u_star=np.zeros(n),
            kappa=tau,
            u_f=tau,
            z=np.zeros((n, 2)),
            triggered=np.full(n, bool(self.events)),
            mode=np.full(n, MODE_CONTINUOUS if self.events else MODE_STATIC, np.int8),
            weights={},
        )
        if self.overrides is not None:
            fields.update(self.overrides(obs.t, n))
        return ControlOutput(**fields)

    def summary(self) -> dict:
        return {}


@pytest.fixture
def stub_controller():
    return StubController
