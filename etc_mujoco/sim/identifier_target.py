r"""What the identifier should learn: the true unknown h*_{i,k} of each backstepping step.

The paper's identifier (eq. 14) estimates h*_{i,k} with ĥ_k = Ŵ_h,kᵀQ_h,k. For the paper's arm
(eq. 32: I θ̈ + Q θ̇ + M g K sin θ + f + c ξ − τ = 0) everything in h* is known to the project, so
it can be computed at every control period and put beside ĥ (docs/paper-map.md#identifier-target).

h*_k is the term that, were ĥ_k equal to it, would make the error dynamics exactly those the
design aims at (eqs. 3, 12, 15, 16; ETC error u − u* and the Wiener term aside):

* step 1, ż_1 = η_i(ẏ_i − v_i) (eq. 3; the arm has h_{i,1} = f_{i,1} = 0) with ẏ_i = z_2 + û*_1:

  .. math:: \dot z_1 = η z_2 − ζ_1 z_1 − \hat h_1 − ½\hat W_uᵀQ_J + h^*_1,\qquad
            h^*_1 = −η_i v_i = −(Σ_j a_ij ẏ_j + b_i ẏ_r)\ (\text{feedforward none}),\quad 0\ (\text{known})

* step 2, in controller units (the paper's unit input gain, eq. 15: ż_2 = u − ff + h*_2):

  .. math:: h^*_2 = \ddot θ_{drift} − \dot{\hat u}^*_1 − u + ff,\qquad
            \ddot θ_{drift} = (τ − Q θ̇ − M g K \sin θ − f − c ξ(θ, θ̇, τ))/I

  with τ = 𝓖u the torque held over the period (𝓖 = 1 or ``nominal_inertia``), ff the known
  feed-forward the controller added to u* (0 under ``none``) and

  .. math:: \dot{\hat u}^*_1 = [\dot v_i] − (ζ_1 \dot z_1 + \dot n_1)/η_i,\quad
            \dot z_1 = η_i(ẏ_i − v_i),\quad \dot v_i = (Σ_j a_ij \ddot θ_{j,drift} + b_i \ddot y_r)/η_i

  ([v̇_i] only under ``known``, where û*_1 contains v_i) — exact from the neighbours' true drift
  accelerations — except for the network part n_1 = ĥ_1 + ½Ŵ_uᵀQ_J, differentiated backwards over
  one period (0 at t = 0). h*_2 holds the input-gain error (𝓖/I − 1)u, friction, gravity, f, the
  fault and everything of d/dt û*_1 that was not fed forward.

The paper's eq. (10) also puts ¾(η_i z_1 + z_1³) and z_1(η_i f_{i,1} − Σ_j f_{j,1})⁴ into h*_{i,1}:
terms of its Lyapunov bound (Young's inequality), not of the dynamics; the second is 0 for the arm
(f_{i,1} = 0). They are left out: h* here is what the dynamics need cancelled.

:class:`IdentifierTarget` wraps a :class:`~etc_mujoco.control.BacksteppingController` and adds
``h_true_1`` and ``h_true_2`` to every period's weights (so they reach the trajectory, the MCAP
``/follower/<i>/weights`` messages and the rerun weights view beside ``h_hat_1``/``h_hat_2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..config import RunConfig
from ..control.backstepping import BacksteppingController
from ..control.base import Controller, ControlOutput, Observation
from ..control.laws import neighbourhood_velocity
from ..errors import ConfigError

FloatArray = npt.NDArray[np.float64]

#: Names this wrapper adds to the controller's weights.
TARGET_NAMES = ("h_true_1", "h_true_2")


@dataclass(frozen=True)
class ArmTerms:
    """The paper's arm (eq. 32) and disturbance, per follower ``(N,)``; ``mask`` = who has f and the fault."""

    inertia: FloatArray  #: I [kg·m²]
    friction: FloatArray  #: Q [N·m·s/rad]
    gravity: FloatArray  #: M g K [N·m]
    mask: npt.NDArray[np.bool_]  #: f and the fault are applied (disturbance.paper_terms)
    f_deterministic: bool  #: f is a drift torque (f_mode = "deterministic"); else zero-mean or absent
    fault: bool
    fault_mu: FloatArray
    fault_t0: FloatArray

    @classmethod
    def paper(cls, cfg: RunConfig, mask: npt.ArrayLike | None = None) -> ArmTerms:
        """I = 10.5, Q = 30.5, M g K = 1 · 9.8 · 1.5 for every follower (models/arm.xml)."""
        n = cfg.scene.n_followers
        d = cfg.disturbance
        full = lambda v: np.full(n, float(v))  # noqa: E731
        m = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
        return cls(
            inertia=full(10.5),
            friction=full(30.5),
            gravity=full(1.0 * 9.8 * 1.5),
            mask=m,
            f_deterministic=d.f_mode == "deterministic",
            fault=d.fault,
            fault_mu=np.asarray(cfg.per_follower("disturbance", "fault_mu"), float),
            fault_t0=np.asarray(cfg.per_follower("disturbance", "fault_t0"), float),
        )

    def acceleration(self, t: float, y: FloatArray, y_dot: FloatArray, tau: FloatArray) -> FloatArray:
        """θ̈ without the Wiener term: (τ − Q θ̇ − M g K sin θ − f − c ξ(θ, θ̇, τ))/I, ``(N,)``."""
        rhs = tau - self.friction * y_dot - self.gravity * np.sin(y)
        if self.f_deterministic:
            rhs = rhs - np.where(self.mask, y_dot**2 * np.sin(y) + 0.1 * np.sin(t) * np.cos(y * y_dot), 0.0)
        if self.fault:
            s = t - self.fault_t0
            c = np.where(s >= 0.0, 1.0 - np.exp(-self.fault_mu * np.maximum(s, 0.0)), 0.0)
            rhs = rhs - np.where(self.mask, c * (10.0 * (y * y_dot + np.sin(tau)) + 8.0), 0.0)
        return rhs / self.inertia


class IdentifierTarget:
    """A :class:`BacksteppingController` that also reports the true h*_1, h*_2 of every period."""

    order = 2

    def __init__(self, inner: BacksteppingController, arm: ArmTerms) -> None:
        self.inner = inner
        self.arm = arm
        self.weight_names: tuple[str, ...] = tuple(inner.weight_names) + TARGET_NAMES
        self._n1_prev: FloatArray | None = None

    def reset(self, obs: Observation) -> None:
        self.inner.reset(obs)
        self._n1_prev = None

    def step(self, obs: Observation) -> ControlOutput:
        c = self.inner
        out = c.step(obs)
        y, y_dot = np.asarray(obs.y, float), np.asarray(obs.y_dot, float)
        nb, b, eta, zeta1 = c.neighbours, c.b, c.eta, c.zeta[0]
        known = c.cfg.feedforward == "known"
        v = neighbourhood_velocity(y_dot, obs.y_r_dot, nb, b, eta)
        h1 = np.zeros_like(y) if known else -eta * v
        # d/dt û*_1 = [v̇ if known] − (ζ_1 ż_1 + ṅ_1)/η with ż_1 = η(ẏ − v) exact, v̇ from the true drift
        # accelerations of the neighbours (their torques of this period are known) and ÿ_r, and the
        # network part n_1 = ĥ_1 + ½Ŵ_uᵀQ_J = −η(û*_1 − [v]) − ζ_1 z_1 by a backward difference
        acc = self.arm.acceleration(obs.t, y, y_dot, out.torque)
        v_dot = (nb.sum(acc) + b * obs.y_r_ddot) / eta
        z1 = out.z[:, 0]
        n1 = -eta * (np.asarray(c.u1, float) - (v if known else 0.0)) - zeta1 * z1
        n1_dot = np.zeros_like(n1) if self._n1_prev is None else (n1 - self._n1_prev) / c.dt
        self._n1_prev = n1
        u1_dot = (v_dot if known else 0.0) - (zeta1 * eta * (y_dot - v) + n1_dot) / eta
        h2 = acc - u1_dot - out.u + c.ff
        out.weights["h_true_1"] = h1
        out.weights["h_true_2"] = h2
        return out

    def summary(self) -> dict[str, object]:
        return self.inner.summary()


def wrap_for_target(cfg: RunConfig, ctrl: Controller, plant: object | None) -> Controller:
    """``ctrl`` wrapped in :class:`IdentifierTarget` when ``cfg.record.identifier_target`` asks for it.

    Raises ConfigError when asked for a controller without identifier or a scene in which some
    follower is not the paper's arm with its f and fault (``plant.paper_mask``)."""
    if not cfg.record.identifier_target:
        return ctrl
    if not isinstance(ctrl, BacksteppingController):
        raise ConfigError(
            f"record.identifier_target needs the paper's controller (kind optimal or non-optimal), "
            f"got controller.kind = {cfg.controller.kind!r}"
        )
    mask = getattr(plant, "paper_mask", None)
    if mask is None or not np.all(mask):
        raise ConfigError(
            "record.identifier_target = true needs every follower to be the paper's arm "
            "(models/arm.xml with disturbance.paper_terms auto or on)"
        )
    return IdentifierTarget(ctrl, ArmTerms.paper(cfg, mask))


def approximation_error(
    weights: dict[str, FloatArray], t: FloatArray, windows: tuple[tuple[float, float], ...]
) -> dict[str, list[dict[str, float]]]:
    """RMS of h*_k, of ĥ_k and of ĥ_k − h*_k per follower over each time window [a, b).

    Args:
        weights: a trajectory's weights, with ``h_hat_k`` and ``h_true_k`` arrays ``(K, N)``.
        t: the period start times ``(K,)``.
        windows: (a, b) pairs in seconds.

    Returns:
        ``{"step_1": [{"from", "to", "rms_true", "rms_hat", "rms_error", "relative"} per window], ...}``
        where each number is a per-follower list and ``relative`` = rms_error / rms_true.
    """
    out: dict[str, list[dict[str, float]]] = {}
    for k in (1, 2):
        h, hat = weights[f"h_true_{k}"], weights[f"h_hat_{k}"]
        rows = []
        for a, b in windows:
            sel = (t >= a) & (t < b)
            r_true, r_hat, r_err = (np.sqrt(np.mean(x[sel] ** 2, axis=0)) for x in (h, hat, hat - h))
            rel = np.where(r_true > 0, r_err / np.where(r_true > 0, r_true, 1.0), np.nan)
            rows.append(
                {
                    "from": a,
                    "to": b,
                    "rms_true": r_true.tolist(),
                    "rms_hat": r_hat.tolist(),
                    "rms_error": r_err.tolist(),
                    "relative": rel.tolist(),
                }
            )
        out[f"step_{k}"] = rows
    return out
