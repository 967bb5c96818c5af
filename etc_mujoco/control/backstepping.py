"""The paper's controller: backstepping with actor–critic–identifier RBF networks and hybrid ETC.

:class:`BacksteppingController` implements, for n = 2 (a joint: y = x_1, ẏ = x_2) and all
followers at once:

* eq. (2)   errors z_{i,1} (graph-based), z_{i,2} = ẏ_i − û*_{i,1};
* eq. (12)  virtual control û*_{i,1};  eq. (16)  optimal control u*_i;
* eqs. (12)–(14), (16) actor, critic and identifier laws, integrated by their exact flows
  (:mod:`.laws`, PAPER_NOTES item 7) — :meth:`BacksteppingController._integrate` is the one
  place that integrates;
* eqs. (17)–(19) hybrid ETC (:mod:`.trigger`);
* the low-pass filter u̇_f = ω_f (u − u_f) on the held control (PAPER_NOTES item 4), whose output
  feeds the step-2 identifier in place of u (the fault term ξ(θ, θ̇, u) is non-affine in u).

``optimal=False`` is the paper's non-optimal baseline: the same backstepping, identifier and
ETC without the actor–critic terms (the ½ Ŵ_uᵀQ_J terms of eqs. 12 and 16 are dropped).

Options (``ControllerConfig``):

* ``input_gain``: ``torque`` → joint torque = u (the paper: "u … represent[s] the motor
  torque"); ``inertia`` → torque = 𝓘_nom · u, i.e. u is an acceleration as in eq. (1)'s unit
  input gain. The ETC thresholds act on u in controller units either way.
* ``feedforward = "known"`` (PAPER_NOTES item 6; Assumption 1 makes ẏ_r known, and the
  neighbours' velocities are taken as broadcast with their outputs) adds exactly:

  - to û*_{i,1} (eq. 12): v_i = (Σ_j a_ij ẏ_j + b_i ẏ_r)/η_i, the known velocity term of ż_{i,1}
    (eq. 3), so that ż_{i,1} = −ζ_{i,1} z_{i,1} + (unknowns);
  - to u*_i (eq. 16): the known part of the derivative of the virtual control,
    d/dt[v_i − ζ_{i,1} z_{i,1}/η_i] = v̇_i − ζ_{i,1}(ẏ_i − v_i), with
    v̇_i = (Σ_j a_ij ÿ_j + b_i ÿ_r)/η_i, where the neighbours' accelerations ÿ_j are the backward
    difference of their velocities over one control period (0 at the first period). The
    derivative of the network terms of û*_{i,1} is still left to the step-2 identifier.
"""

from __future__ import annotations

import numpy as np

from ..config import ControllerConfig
from ..errors import ConfigError
from . import laws
from .base import ControlOutput, FloatArray, Observation
from .conditions import check_conditions
from .rbf import RBFBasis
from .trigger import HybridTrigger, TriggerParams

WEIGHT_NAMES = ("W_u_1", "W_c_1", "W_h_1", "gap_1", "W_u_2", "W_c_2", "W_h_2", "gap_2")


def per_step(values: tuple[float, ...], n: int, name: str) -> tuple[float, ...]:
    """A per-backstepping-step gain tuple broadcast to ``n`` entries."""
    if len(values) == 1:
        return tuple(values) * n
    if len(values) != n:
        raise ConfigError(f"controller.{name} must have 1 or {n} entries (one per backstepping step), "
                          f"got {len(values)}: {values!r}")
    return tuple(values)


class BacksteppingController:
    """Optimal (eqs. 12–19) or non-optimal distributed ETC controller for N single-joint followers.

    Attributes:
        order: backstepping order n = 2.
        W_u, W_c, W_h: per-step lists of weights Ŵ_{u,k}, Ŵ_{c,k}, Ŵ_{h,k}, each ``(N, p)``.
        u_f: low-pass-filtered held control, ``(N,)``.
    """

    order = 2
    weight_names = WEIGHT_NAMES

    def __init__(self, cfg: ControllerConfig, adjacency: FloatArray, pinning: FloatArray,
                 control_dt: float, *, optimal: bool = True) -> None:
        self.cfg = cfg
        self.A = np.asarray(adjacency, float)
        self.b = np.asarray(pinning, float)
        self.n_followers = self.A.shape[0]
        self.dt = float(control_dt)
        self.optimal = bool(optimal)
        self.eta = laws.in_degree_plus_pinning(self.A, self.b)
        self.zeta = per_step(cfg.zeta, self.order, "zeta")
        self.basis_J = RBFBasis.uniform(cfg.rbf_nodes, cfg.rbf_span, cfg.rbf_width)
        self.basis_h = RBFBasis.uniform(cfg.rbf_nodes, cfg.rbf_span, cfg.rbf_width)
        self.gain = 1.0 if cfg.input_gain == "torque" else cfg.nominal_inertia
        self.trigger = HybridTrigger(TriggerParams(
            mode=cfg.trigger, switch=cfg.switch, dynamic_law=cfg.dynamic_law, H_g=cfg.H_g, lam=cfg.lam,
            lam_bar=cfg.lam_bar, lam_star=cfg.lam_star, rho=cfg.rho, rho_bar=cfg.rho_bar,
            upsilon=cfg.upsilon), self.n_followers)
        self.conditions = check_conditions(cfg)
        self._init_state()

    # --------------------------------------------------------------------------------------
    def _init_state(self) -> None:
        N, p = self.n_followers, self.cfg.rbf_nodes
        c = self.cfg
        w_u0 = c.w_actor0 if self.optimal else 0.0
        w_c0 = c.w_critic0 if self.optimal else 0.0
        self.W_u = [np.full((N, p), w_u0) for _ in range(self.order)]
        self.W_c = [np.full((N, p), w_c0) for _ in range(self.order)]
        self.W_h = [np.full((N, p), c.w_identifier0) for _ in range(self.order)]
        self.u_f = np.zeros(N)
        self._y_dot_prev: FloatArray | None = None
        self.trigger.reset()

    def reset(self, obs: Observation) -> None:
        """Weights to their initial values, filter and counters to zero."""
        self._init_state()

    # --------------------------------------------------------------------------------------
    def _errors_and_bases(self, obs: Observation) -> dict[str, FloatArray]:
        """Errors z_{i,1}, z_{i,2} (eq. 2), bases Q_J,k and Q_h,k, û*_{i,1} (eq. 12) and u*_i (eq. 16)."""
        c = self.cfg
        y = np.asarray(obs.y, float)
        y_dot = np.asarray(obs.y_dot, float)
        actor = self.optimal
        # step 1 -------------------------------------------------------------------------
        z1 = laws.consensus_error(y, obs.y_r, self.A, self.b)  # Σa_ij(y_i−y_j) + b_i(y_i−y_r)
        v = laws.neighbourhood_velocity(y_dot, obs.y_r_dot, self.A, self.b)  # (Σa_ij ẏ_j + b_i ẏ_r)/η_i
        Q_J1 = self.basis_J(z1)
        Q_h1 = self.basis_h(np.stack([z1, y, v], axis=1))
        u1 = laws.virtual_control(z1, self.eta, self.zeta[0], self.W_h[0], Q_h1,
                                  self.W_u[0] if actor else None, Q_J1)
        known = c.feedforward == "known"
        if known:
            u1 = u1 + v
        # step 2 -------------------------------------------------------------------------
        z2 = y_dot - u1  # z_{i,2} = x_{i,2} − û*_{i,1}
        Q_J2 = self.basis_J(z2)
        Q_h2 = self.basis_h(np.stack([z2, y, y_dot, self.u_f], axis=1))
        u_star = laws.optimal_control(z2, self.zeta[1], self.W_h[1], Q_h2,
                                      self.W_u[1] if actor else None, Q_J2)
        if known:
            y_ddot = (np.zeros_like(y_dot) if self._y_dot_prev is None
                      else (y_dot - self._y_dot_prev) / self.dt)  # backward difference of ẏ_j
            v_dot = (self.A @ y_ddot + self.b * obs.y_r_ddot) / self.eta
            u_star = u_star + v_dot - self.zeta[0] * (y_dot - v)  # d/dt[v − ζ_1 z_1/η] (known part)
        return {"z1": z1, "z2": z2, "Q_J1": Q_J1, "Q_h1": Q_h1, "Q_J2": Q_J2, "Q_h2": Q_h2,
                "u1": u1, "u_star": u_star}

    def _integrate(self, e: dict[str, FloatArray], u: FloatArray) -> None:
        """The one place that integrates: exact flows of eqs. (12)–(14), (16) and the filter over Δt."""
        c, dt = self.cfg, self.dt
        for k, (Q_J, Q_h, z) in enumerate(((e["Q_J1"], e["Q_h1"], e["z1"]), (e["Q_J2"], e["Q_h2"], e["z2"]))):
            if self.optimal:
                self.W_u[k], self.W_c[k] = laws.actor_critic_flow(self.W_u[k], self.W_c[k], Q_J, c.phi_u, c.phi_c, dt)
            self.W_h[k] = laws.identifier_flow(self.W_h[k], Q_h, z, c.delta, c.sigma, dt)
        self.u_f = laws.lowpass_flow(self.u_f, u, c.lowpass_omega, dt)  # u held over [t, t+Δt)

    def _weight_norms(self) -> dict[str, FloatArray]:
        out: dict[str, FloatArray] = {}
        for k in range(self.order):
            out[f"W_u_{k + 1}"] = np.linalg.norm(self.W_u[k], axis=1)
            out[f"W_c_{k + 1}"] = np.linalg.norm(self.W_c[k], axis=1)
            out[f"W_h_{k + 1}"] = np.linalg.norm(self.W_h[k], axis=1)
            out[f"gap_{k + 1}"] = np.linalg.norm(self.W_u[k] - self.W_c[k], axis=1)
        return out

    def step(self, obs: Observation) -> ControlOutput:
        """Errors → u* → κ and event test → held u → torque; then the weights advance over Δt."""
        e = self._errors_and_bases(obs)
        u, kappa, fired, mode = self.trigger.step(obs.t, e["u_star"], e["z2"])
        weights = self._weight_norms()  # the weights used this period
        u_f = self.u_f.copy()
        self._integrate(e, u)
        self._y_dot_prev = np.array(obs.y_dot, float)
        return ControlOutput(u=u, torque=self.gain * u, u_star=e["u_star"], kappa=kappa, u_f=u_f,
                             z=np.stack([e["z1"], e["z2"]], axis=1), triggered=fired, mode=mode,
                             weights=weights)

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = dict(self.trigger.summary())
        out["conditions"] = list(self.conditions)
        return out
