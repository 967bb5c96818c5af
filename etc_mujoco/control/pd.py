"""A PD stand-in controller — NOT the paper's law (``kind = "pd"``).

Useful to check the plant, the loop and the recorders independently of the paper's controller.
It uses the same graph-based error as eq. (2), normalized by η_i so the gains are per radian:

.. math:: τ_i = -k_p\\, z_{i,1}/η_i - k_d\\, \\dot z_{i,1}/η_i,\\qquad
          \\dot z_{i,1} = \\sum_j a_{ij}(\\dot y_i - \\dot y_j) + b_i(\\dot y_i - \\dot y_r)

applied every period (no event triggering: every period counts as an event, mode
MODE_CONTINUOUS). τ is a joint torque [N·m] whatever ``input_gain`` says.
"""

from __future__ import annotations

import numpy as np

from ..config import ControllerConfig
from . import laws
from .base import MODE_CONTINUOUS, ControlOutput, FloatArray, Observation


class PDController:
    """τ = −k_p z_1/η − k_d ż_1/η for all followers; a baseline, not the paper's controller."""

    order = 2
    weight_names: tuple[str, ...] = ()

    def __init__(self, cfg: ControllerConfig, adjacency: FloatArray, pinning: FloatArray, control_dt: float) -> None:
        self.cfg = cfg
        self.A = np.asarray(adjacency, float)
        self.b = np.asarray(pinning, float)
        self.n_followers = self.A.shape[0]
        self.dt = float(control_dt)
        self.neighbours = laws.Neighbours.from_dense(self.A)  # O(E) neighbour sums, built once
        self.eta = laws.in_degree_plus_pinning(self.neighbours, self.b)
        self.periods = 0
        self._times: list[float] = []

    def reset(self, obs: Observation) -> None:
        self.periods = 0
        self._times = []

    def step(self, obs: Observation) -> ControlOutput:
        z1 = laws.consensus_error(obs.y, obs.y_r, self.neighbours, self.b, self.eta)
        z1_dot = laws.consensus_error(obs.y_dot, obs.y_r_dot, self.neighbours, self.b, self.eta)
        tau = -self.cfg.kp * z1 / self.eta - self.cfg.kd * z1_dot / self.eta
        n = self.n_followers
        self.periods += 1
        self._times.append(float(obs.t))
        return ControlOutput(
            u=tau,
            torque=tau.copy(),
            u_star=tau.copy(),
            kappa=tau.copy(),
            u_f=tau.copy(),
            z=np.stack([z1, z1_dot / self.eta], axis=1),
            triggered=np.ones(n, bool),
            mode=np.full(n, MODE_CONTINUOUS, np.int8),
            weights={},
        )

    def summary(self) -> dict[str, object]:
        n, cont = self.n_followers, self.periods
        gaps = float(np.min(np.diff(self._times))) if len(self._times) > 1 else None
        return {
            "static_events": [0] * n,
            "dynamic_events": [0] * n,
            "events": [cont] * n,
            "continuous_count": [cont] * n,
            "rate": [0.0] * n,
            "values_sent": [cont] * n,  # one torque per period
            "value_rate": [0.0] * n,
            "min_inter_event": [gaps] * n,
            "event_times": [list(self._times) for _ in range(n)],
            "conditions": [],
        }
