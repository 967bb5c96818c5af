"""The paper's controller: backstepping with actor–critic–identifier RBF networks and hybrid ETC.

:class:`BacksteppingController` implements, for n = 2 (a joint: y = x_1, ẏ = x_2) and all
followers at once:

* eq. (2)   errors z_{i,1} (graph-based), z_{i,2} = ẏ_i − û*_{i,1};
* eq. (12)  virtual control û*_{i,1};  eq. (16)  optimal control u*_i;
* eqs. (12)–(14), (16) actor, critic and identifier laws, integrated by their exact flows
  (:mod:`.laws`, docs/paper-map.md#integration) — :meth:`BacksteppingController._integrate` is the one
  place that integrates;
* eqs. (17)–(19) hybrid ETC (:mod:`.trigger`);
* the low-pass filter u̇_f = ω_f (u − u_f) on the held control (docs/paper-map.md#lowpass), whose output
  feeds the step-2 identifier in place of u (the fault term ξ(θ, θ̇, u) is non-affine in u).

``optimal=False`` is the paper's non-optimal baseline: the same backstepping, identifier and
ETC without the actor–critic terms (the ½ Ŵ_uᵀQ_J terms of eqs. 12 and 16 are dropped).

Options (``ControllerConfig``):

* ``input_gain``: ``torque`` → joint torque = u (the paper: "u … represent[s] the motor
  torque"); ``inertia`` → torque = 𝓘_nom · u, i.e. u is an acceleration as in eq. (1)'s unit
  input gain. The ETC thresholds act on u in controller units either way.
* ``feedforward = "known"`` (docs/paper-map.md#feedforward; Assumption 1 makes ẏ_r known, and the
  neighbours' velocities are taken as broadcast with their outputs) adds exactly:

  - to û*_{i,1} (eq. 12): v_i = (Σ_j a_ij ẏ_j + b_i ẏ_r)/η_i, the known velocity term of ż_{i,1}
    (eq. 3), so that ż_{i,1} = −ζ_{i,1} z_{i,1} + (unknowns);
  - to u*_i (eq. 16): the known part of the derivative of the virtual control,
    d/dt[v_i − ζ_{i,1} z_{i,1}/η_i] = v̇_i − ζ_{i,1}(ẏ_i − v_i), with
    v̇_i = (Σ_j a_ij ÿ_j + b_i ÿ_r)/η_i, where the neighbours' accelerations ÿ_j are the backward
    difference of their velocities over one control period (0 at the first period). The
    derivative of the network terms of û*_{i,1} is still left to the step-2 identifier.

  ``neighbour_accel_tau`` = τ_a > 0 low-passes the differenced accelerations ŷ̈_j before they enter
  v̇_i (a first-order filter, ŷ̈_f,k = ŷ̈_f,k−1 + (1 − e^{−h/τ_a})(ŷ̈_k − ŷ̈_f,k−1), ŷ̈_f,0 = 0): the
  backward difference passes a neighbour's random-torque accelerations straight into v̇_i
  (docs/paper-map.md#accel-filter).

  With ``hold = "first-order"`` and ``hold_slope = "feedforward"`` the controller also computes the
  time derivative of that feed-forward f_i = v̇_i − ζ_{i,1}(ẏ_i − v_i) (times 𝓘_nom when u is a torque),

  .. math:: ḟ_i = (Σ_j a_ij ŷ⁽³⁾_j + b_i y⃛_r)/η_i − ζ_{i,1}(ŷ̈_i − v̇_i),

  with y⃛_r the leader's exact jerk (beyond Assumption 1, which covers y_r and ẏ_r: the leader is a
  known function of time, :meth:`~etc_mujoco.problem.reference.Reference.jerk`),
  ŷ̈_j = (ẏ_j,k − ẏ_j,k−1)/h as above and ŷ⁽³⁾_j = (ŷ̈_j,k − ŷ̈_j,k−1)/h its backward difference
  (0 until two differences exist); the trigger turns it into the transmitted slope
  (:mod:`.trigger`, docs/paper-map.md#first-order-hold). ``ff_rate`` holds it (0 otherwise).
  ``hold_slope_terms = "leader"`` keeps only the exactly known term, ḟ_i = b_i y⃛_r/η_i (no
  differenced measurement; 0 for a follower that does not hear the leader, whose hold is then a
  zero hold).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..config import ControllerConfig
from ..errors import ConfigError
from . import laws
from .base import ControlOutput, FloatArray, NominalModel, Observation
from .conditions import check_conditions
from .identifier import Identifier, u_factor_of
from .rbf import RBFBasis
from .scaling import InputRanges
from .trigger import make_trigger

#: The ETC constants in units of u that ``scale = "auto"`` multiplies by s = ζ²A.
U_UNIT_PARAMETERS = ("H_g", "lam", "lam_star", "lam_bar", "rho_bar", "upsilon")


def auto_scale(zeta: tuple[float, ...], nominal: NominalModel) -> tuple[tuple[FloatArray, ...], FloatArray]:
    """``scale = "auto"``: gains and thresholds from the actuator and the reference (docs/models.md).

    With 𝓘 the joint's effective inertia, F the actuator's force limit, F_r the force the reference
    needs and A the reference amplitude, the acceleration margin is a = (F − F_r)/𝓘 (a quarter of
    F/𝓘 when the reference needs all of F; ∞ for an unlimited actuator). Each ζ_k is lowered to
    √(a/A) when that is smaller — the feedback for an error of the size of the reference then asks
    for about the margin, ζ²A ≈ a — and the u-unit parameters are multiplied by s = ζ_min² A.

    Returns:
        (ζ_k per step, each ``(N,)``; s, ``(N,)``).
    """
    inertia = np.asarray(nominal.inertia, float)
    limit = np.asarray(nominal.force_limit, float)
    margin = limit - np.asarray(nominal.required_force, float)
    margin = np.where(margin > 0.25 * limit, margin, 0.25 * limit)
    a = np.where(np.isfinite(limit), margin / inertia, np.inf)
    amp = max(abs(float(nominal.amplitude)), 1e-6)
    bound = np.sqrt(a / amp)
    zetas = tuple(np.minimum(float(z), bound) for z in zeta)
    z_min = np.min(np.stack(zetas), axis=0)
    return zetas, z_min * z_min * amp


WEIGHT_NAMES = ("W_u_1", "W_c_1", "W_h_1", "gap_1", "W_u_2", "W_c_2", "W_h_2", "gap_2")
#: Per-period diagnostics reported beside the weight norms (in ``ControlOutput.weights``): the
#: identifier outputs ĥ_k = Ŵ_h,kᵀQ_h,k of both steps (what the identifier thinks h*_k is,
#: docs/paper-map.md#identifier-target) and the largest entry of each basis, max_l Q_l, of Q_J,1,
#: Q_h,1, Q_J,2, Q_h,2 (≈ 0: that network is blind at this period, docs/paper-map.md#rbf-inputs).
DIAGNOSTIC_NAMES = ("h_hat_1", "h_hat_2", "S_max_J_1", "S_max_J_2", "S_max_h_1", "S_max_h_2")


def per_step(values: tuple[float, ...], n: int, name: str) -> tuple[float, ...]:
    """A per-backstepping-step gain tuple broadcast to ``n`` entries."""
    if len(values) == 1:
        return tuple(values) * n
    if len(values) != n:
        raise ConfigError(
            f"controller.{name} must have 1 or {n} entries (one per backstepping step), got {len(values)}: {values!r}"
        )
    return tuple(values)


class BacksteppingController:
    """Optimal (eqs. 12–19) or non-optimal distributed ETC controller for N single-joint followers.

    Attributes:
        order: backstepping order n = 2.
        W_u, W_c, W_h: weights Ŵ_{u,k}, Ŵ_{c,k}, Ŵ_{h,k} of every step k, each ``(n, N, p)``
            (``W_h[k]`` is step k's ``(N, p)``; assigning ``W_h[k] = …`` sets it). They are
            views into one array, so the eight weight norms of a period are one reduction.
        neighbours: the adjacency as an edge list (:class:`~.laws.Neighbours`), built once.
        eta: η_i = Σ_j a_ij + b_i, ``(N,)``, computed once (the graph does not change).
        u_f: low-pass-filtered held control, ``(N,)``.
        u1, ff: the last period's virtual control û*_{i,1} and the known feed-forward added to u*_i
            (0 under ``feedforward = "none"``), ``(N,)`` each — what
            :mod:`etc_mujoco.sim.identifier_target` needs to compute the identifier's target h*.
    """

    order = 2
    weight_names: tuple[str, ...] = WEIGHT_NAMES + DIAGNOSTIC_NAMES

    def __init__(
        self,
        cfg: ControllerConfig,
        adjacency: FloatArray,
        pinning: FloatArray,
        control_dt: float,
        *,
        optimal: bool = True,
        ranges: InputRanges | None = None,
        nominal: NominalModel | None = None,
    ) -> None:
        self.cfg = cfg
        self.A = np.asarray(adjacency, float)
        self.b = np.asarray(pinning, float)
        self.n_followers = self.A.shape[0]
        self.dt = float(control_dt)
        self.optimal = bool(optimal)
        self.neighbours = laws.Neighbours.from_dense(self.A)
        self.eta = laws.in_degree_plus_pinning(self.neighbours, self.b)
        self.zeta = per_step(cfg.zeta, self.order, "zeta")
        self.basis_J = RBFBasis.uniform(cfg.rbf_nodes, cfg.rbf_span, cfg.rbf_width)
        self.basis_h = RBFBasis.uniform(cfg.rbf_nodes, cfg.rbf_span, cfg.rbf_width)
        # Q_J,k and Q_h,k share their first input (z_k): one exponential for both when the banks agree
        self._fused_bases = self.basis_J.width == self.basis_h.width and np.array_equal(
            self.basis_J.centres, self.basis_h.centres
        )
        self._set_input_scaling(ranges)
        self.learner = Identifier(cfg, self.n_followers, self.order, u_factor_of(self._scale), self.dt)
        # the paper's identifier (eq. 14 on the RBF nodes of both steps): one flow for both steps
        self._paper_identifier = (cfg.identifier_law, cfg.identifier_basis, cfg.identifier_steps) == (
            "paper",
            "rbf",
            "all",
        ) and not cfg.identifier_gain
        self._set_nominal(nominal)
        self._allocate_buffers()
        self._init_state()

    def _set_input_scaling(self, ranges: InputRanges | None) -> None:
        """``rbf_inputs = "scaled"``: the factors of the χ_k rows (scaling.py); ``"raw"``: none."""
        cfg = self.cfg
        # rbf_inputs = "scaled": χ_k's rows times span/range (scaling.py); "raw": untouched (the same bits)
        self.ranges = ranges
        self._scale: tuple[FloatArray, FloatArray] | None = None
        if cfg.rbf_inputs == "scaled":
            if ranges is None:
                raise ConfigError(
                    "controller.rbf_inputs = 'scaled' needs the input ranges of the run "
                    "(InputRanges.from_leader; the simulation builds them)"
                )
            self._scale = ranges.factors(cfg.rbf_span)

    def _set_nominal(self, nominal: NominalModel | None) -> None:
        """The nominal model's numbers: 𝓘_nom, the q_bias feed-forward, ``scale = "auto"`` (which
        rescales ζ and the u-unit trigger parameters per follower), then the trigger itself."""
        cfg = self.cfg
        #: 𝓘_nom per follower from the loop (``nominal_inertia = "auto"``/``"auto-period"``: read from each
        #: Observation), else the configured number (1 for ``input_gain = "torque"``)
        self.inertia_from_model = isinstance(cfg.nominal_inertia, str)
        self.nominal = nominal
        nominal_inertia = 1.0 if self.inertia_from_model else float(cfg.nominal_inertia)
        self.gain: float | FloatArray = 1.0 if cfg.input_gain == "torque" else nominal_inertia
        self.bias_feedforward = cfg.bias_feedforward == "model"
        if (self.inertia_from_model or self.bias_feedforward or cfg.scale == "auto") and nominal is None:
            raise ConfigError(
                "controller.nominal_inertia = 'auto', bias_feedforward = 'model' and scale = 'auto' "
                "need the nominal model's numbers, which the simulation loop passes in"
            )
        #: per-follower factor of the u-unit parameters (scale = "auto"), else 1
        self.u_scale: float | FloatArray = 1.0
        trigger_cfg = cfg
        if cfg.scale == "auto" and nominal is not None:
            self.zeta, self.u_scale = auto_scale(self.zeta, nominal)  # type: ignore[assignment]
            n = self.n_followers
            scaled: dict[str, object] = {
                name: tuple((np.asarray(cfg.per_follower(name, n), float) * self.u_scale).tolist())
                for name in U_UNIT_PARAMETERS
            }
            trigger_cfg = dataclasses.replace(cfg, **scaled)  # type: ignore[arg-type]
        self.trigger = make_trigger(trigger_cfg, self.n_followers, self.dt)
        self.conditions = check_conditions(cfg)

    def _allocate_buffers(self) -> None:
        """The weights of every step and the per-period scratch arrays (node-major, no allocation
        in the loop)."""
        cfg = self.cfg
        N, p = self.n_followers, cfg.rbf_nodes
        # Ŵ of every step, [step k][Ŵ_u, Ŵ_c, Ŵ_h, Ŵ_u − Ŵ_c] (flattened: WEIGHT_NAMES' order), stored
        # node-major (p, N) so that sums over the nodes are vector additions over all followers;
        # W_u, W_c, W_h are (n, N, p) views of it.
        self._W = np.zeros((self.order, 4, p, N))
        self._W2 = np.empty_like(self._W)  # scratch for the norms
        self.W_u, self.W_c, self.W_h = (self._W[:, j].swapaxes(-1, -2) for j in range(3))
        self._Q = np.empty((2, self.order, p, N))  # [Q_J, Q_h] of every step, this period, node-major
        self._Q_out = [self._Q[:, k].swapaxes(-1, -2) for k in range(self.order)]  # (2, N, p) views per step
        self._sq = [np.empty((3, p, N)), np.empty((4, p, N))]  # scratch of the bases (χ_1, χ_2 rows)
        self._prod = np.empty((2, p, N))  # scratch: (Ŵ_h ⊙ Q_h, Ŵ_u ⊙ Q_J) of one step
        self._forcing = np.empty((self.order, p, N)).swapaxes(-1, -2)  # scratch of the identifier flow
        self._lowpass_decay = math.exp(-cfg.lowpass_omega * self.dt)  # laws.lowpass_flow's factor
        tau_a = cfg.neighbour_accel_tau  # the low-pass of ŷ̈_j: exact discretisation of τ_a ẋ = ŷ̈ − x
        self._accel_gain = 1.0 - math.exp(-self.dt / tau_a) if tau_a > 0 else 0.0
        self._chi1 = np.empty((3, N))  # χ_1 = (z_1, y, v), one row per input
        self._chi2 = np.empty((4, N))  # χ_2 = (z_2, y, ẏ, u_f)
        # the views the fused bases of step k write through, made once: (χ_k, χ_k as (d, 1, N), its
        # squared distances (d, p, N) and their first row, Q_k node-major (2, p, N), Q_J,k and Q_h,k)
        self._plan = [
            (chi, chi[:, None, :], sq, sq[0], self._Q[:, k], self._Q[0, k], self._Q[1, k])
            for k, (chi, sq) in enumerate(zip((self._chi1, self._chi2), self._sq))
        ]
        self._Q_views = [(out[0], out[1]) for out in self._Q_out]  # (Q_J,k, Q_h,k), (N, p) each
        self._centres = self.basis_J.centres[:, None]  # c̄_l as a (p, 1) column
        W, Q = self._W, self._Q
        self._out_plan = [(W[k, 2::-2], Q[::-1, k], W[k, 2], Q[1, k]) for k in range(self.order)]  # (Ŵ_h, Ŵ_u), …
        self._W_u_c_gap = (W[:, 0], W[:, 1], W[:, 3])
        self._flow_views = (Q[0].swapaxes(-1, -2), Q[1].swapaxes(-1, -2), W[:, 3].swapaxes(-1, -2))  # Q_J, Q_h, gap

    # --------------------------------------------------------------------------------------
    def _init_state(self) -> None:
        c = self.cfg
        self.W_u[...] = c.w_actor0 if self.optimal else 0.0
        self.W_c[...] = c.w_critic0 if self.optimal else 0.0
        self.W_h[...] = c.w_identifier0 if self.learner.rbf else 0.0
        self.learner.reset()
        self.u_f = np.zeros(self.n_followers)
        self.u1 = np.zeros(self.n_followers)
        self.ff = np.zeros(self.n_followers)
        self.ff_rate = np.zeros(self.n_followers)
        self._y_dot_prev: FloatArray | None = None
        self._y_ddot_prev: FloatArray | None = None  # last backward difference of ẏ (feed-forward slope only)
        self._y_ddot: FloatArray | None = None
        self._accel_f = np.zeros(self.n_followers)  # low-passed ŷ̈_j (neighbour_accel_tau > 0 only)
        self.trigger.reset()

    def reset(self, obs: Observation) -> None:
        """Weights to their initial values, filter and counters to zero."""
        self._init_state()

    # --------------------------------------------------------------------------------------
    def _bases(self, chi: FloatArray, k: int) -> tuple[FloatArray, FloatArray]:
        """Q_J,k (fed z_k, χ's first row) and Q_h,k (fed all of χ, ``(d, N)``), each ``(N, p)``,
        written into this period's buffer."""
        rows, chi_b, sq, sq_first, q, q_J, q_h = self._plan[k]
        if self._fused_bases and chi is rows:  # RBFBasis.first_and_all's operations through the planned views
            np.subtract(chi_b, self._centres, sq)  # χ_d − c̄_l
            np.multiply(sq, sq, sq)
            np.copyto(q_J, sq_first)  # Q_J,k is fed z_k alone
            np.add.reduce(sq, 0, None, q_h)  # Σ_d (χ_d − c̄_l)², in the order of RBFBasis.__call__
            np.divide(q, -(self.basis_J.width**2), q)
            np.exp(q, q)
        elif self._fused_bases:
            self.basis_J.first_and_all(chi.T, out=self._Q_out[k], scratch=sq)
        else:
            out = self._Q_out[k]  # (2, N, p) view of the node-major buffer
            out[0] = self.basis_J(chi[0])
            out[1] = self.basis_h(chi.T)
        return self._Q_views[k]

    def _network_outputs(self, k: int, block: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        """ĥ_k = Ŵ_h,kᵀQ_h,k and (optimal only) Ŵ_u,kᵀQ_J,k, ``(N,)`` each, from one multiply and
        one reduction over the nodes (laws._dot's operations, the same bits), written into rows
        of this period's output ``block`` (ĥ_k is also the diagnostic ``h_hat_k``)."""
        nw = len(WEIGHT_NAMES)
        W_hu, Q_hJ, W_h, Q_h = self._out_plan[k]  # W[k, 2::-2] = (Ŵ_h, Ŵ_u), Q[::-1, k] = (Q_h, Q_J)
        if not self.optimal:
            out = block[nw + k]
            np.add.reduce(np.multiply(W_h, Q_h, self._prod[0]), axis=0, out=out)
            return out, None
        # rows (h_hat_k, actor_k) of the block are 2 + order rows apart
        rows = block[nw + k :: len(DIAGNOSTIC_NAMES)][:2]
        np.add.reduce(np.multiply(W_hu, Q_hJ, self._prod), axis=1, out=rows)
        return rows[0], rows[1]

    def _errors_and_bases(self, obs: Observation) -> dict[str, FloatArray]:
        """Errors z_{i,1}, z_{i,2} (eq. 2), bases Q_J,k and Q_h,k, û*_{i,1} (eq. 12) and u*_i (eq. 16)."""
        c = self.cfg
        y = np.asarray(obs.y, float)
        y_dot = np.asarray(obs.y_dot, float)
        nb, b, eta = self.neighbours, self.b, self.eta
        # step 1 -------------------------------------------------------------------------
        # laws.consensus_error and laws.neighbourhood_velocity, both neighbour sums in one pass:
        sum_y, sum_yd = nb.sum_both(y, y_dot)
        z1 = eta * y - sum_y - b * obs.y_r  # Σa_ij(y_i−y_j) + b_i(y_i−y_r) = η_i y_i − Σa_ij y_j − b_i y_r
        v = (sum_yd + b * obs.y_r_dot) / eta  # (Σa_ij ẏ_j + b_i ẏ_r)/η_i
        chi1 = self._chi1
        chi1[0], chi1[1], chi1[2] = z1, y, v
        if self._scale is not None:
            chi1 *= self._scale[0]
        Q_J1, Q_h1 = self._bases(chi1, 0)
        block = np.empty((len(self.weight_names) + self.order, self.n_followers))  # this period's outputs
        h1, a1 = self._network_outputs(0, block)
        lin = self.learner.linear(0, chi1)
        if lin is not None:
            h1 += lin  # h1 is the block's h_hat_1 row: ĥ_1 = Ŵ_hᵀQ_h + ŵ_0 + ŵᵀχ_1
        u1 = laws.virtual_control_of(z1, eta, self.zeta[0], h1, a1)
        known = c.feedforward == "known"
        if known:
            u1 = u1 + v
        # step 2 -------------------------------------------------------------------------
        z2 = y_dot - u1  # z_{i,2} = x_{i,2} − û*_{i,1}
        chi2 = self._chi2
        chi2[0], chi2[1], chi2[2], chi2[3] = z2, y, y_dot, self.u_f
        if self._scale is not None:
            chi2 *= self._scale[1]
        Q_J2, Q_h2 = self._bases(chi2, 1)
        self.learner.predict_update(self.W_h[1] if self.learner.rbf else None, z2)  # prediction law only
        h2, a2 = self._network_outputs(1, block)
        lin = self.learner.linear(1, chi2)
        if lin is not None:
            h2 += lin
        u_star = laws.optimal_control_of(z2, self.zeta[1], h2, a2)
        if known:
            u_star, ff = self._known_feedforward(obs, y_dot, v, u_star)
        else:
            ff = np.zeros(u_star.shape)  # np.zeros_like's zeros without its Python-level cost
        self.u1, self.ff = u1, ff  # public: what this period's û*_1 and known feed-forward in u* were
        z = np.empty((self.order, self.n_followers))  # z[k] = z_{i,k+1}; the output is its transpose
        z[0], z[1] = z1, z2
        return {
            "block": block,
            "z": z,
            "z1": z1,
            "z2": z2,
            "Q_J1": Q_J1,
            "Q_h1": Q_h1,
            "Q_J2": Q_J2,
            "Q_h2": Q_h2,
            "u1": u1,
            "u_star": u_star,
        }

    def _known_feedforward(
        self, obs: Observation, y_dot: FloatArray, v: FloatArray, u_star: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """``feedforward = "known"``: u* plus the known part of d/dt[v − ζ_1 z_1/η] (and, for
        ``hold_slope = "feedforward"``, its rate for the hold); returns (u*, that feed-forward)."""
        c, nb, b, eta = self.cfg, self.neighbours, self.b, self.eta
        y_ddot = (
            np.zeros_like(y_dot) if self._y_dot_prev is None else (y_dot - self._y_dot_prev) / self.dt
        )  # backward difference of ẏ_j
        if self._accel_gain:  # neighbour_accel_tau > 0: ŷ̈_f ← ŷ̈_f + (1 − e^{−h/τ_a})(ŷ̈ − ŷ̈_f)
            y_ddot = self._accel_f + self._accel_gain * (y_ddot - self._accel_f)
            self._accel_f = y_ddot
        v_dot = (nb.sum(y_ddot) + b * obs.y_r_ddot) / eta
        # d/dt[v − ζ_1 z_1/η] (known part) is an acceleration; u* is one only when input_gain =
        # "inertia" (torque = 𝓘_nom u). With u a torque it takes the nominal inertia: 𝓘_nom · accel.
        if c.input_gain == "torque":
            inertia = self._inertia(obs) if self.inertia_from_model else float(c.nominal_inertia)
            ff = inertia * (v_dot - self.zeta[0] * (y_dot - v))
            u_star = u_star + ff
        else:  # summed as (u* + v̇) − ζ_1(ẏ − v): the order these bits have always had
            ff = v_dot - self.zeta[0] * (y_dot - v)
            u_star = u_star + v_dot - self.zeta[0] * (y_dot - v)
        if c.hold_slope == "feedforward":
            jerk = (
                np.zeros_like(y_dot) if self._y_ddot_prev is None else (y_ddot - self._y_ddot_prev) / self.dt
            )  # backward difference of ŷ̈_j
            ff_rate = (nb.sum(jerk) + b * obs.y_r_dddot) / eta - self.zeta[0] * (y_ddot - v_dot)
            if c.hold_slope_terms == "leader":  # only the exactly known term: b_i y⃛_r/η_i
                ff_rate = b * obs.y_r_dddot / eta
            self.ff_rate = inertia * ff_rate if c.input_gain == "torque" else ff_rate
            self._y_ddot = None if self._y_dot_prev is None else y_ddot
        return u_star, ff

    def _integrate(self, e: dict[str, FloatArray], u: FloatArray) -> None:
        """The one place that integrates: exact flows of eqs. (12)–(14), (16) and the filter over Δt.

        Both backstepping steps advance in one call of each flow (the laws broadcast over the
        leading step axis: ``Q_J``, ``Q_h``, ``W_*`` are ``(n, N, p)``, ``z`` is ``(n, N)``), in place
        (:func:`~.laws.actor_critic_flow_into`, :func:`~.laws.identifier_flow_into`: the same bits as
        the returning flows). The gap Ŵ_u − Ŵ_c is the one :meth:`_weight_norms` left in ``_W``.
        """
        c, dt = self.cfg, self.dt
        Q_J, Q_h, gap = self._flow_views  # (n, N, p) views of the node-major Q and of the gap in _W
        if self.optimal:
            laws.actor_critic_flow_into(self.W_u, self.W_c, gap, Q_J, c.phi_u, c.phi_c, dt)
        if c.identifier and self._paper_identifier:
            laws.identifier_flow_into(self.W_h, Q_h, e["z"], c.delta, c.sigma, dt, self._forcing)
        elif c.identifier:  # the options of identifier.py, step by step
            for k in self.learner.steps:
                self.learner.flow(k, self.W_h[k] if self.learner.rbf else None, Q_h[k], e["z"][k], u)
        # laws.lowpass_flow with its constant factor e^{−ω_f Δt} taken once (u held over [t, t+Δt))
        self.u_f = u + (self.u_f - u) * self._lowpass_decay

    def _weight_norms(self, block: FloatArray) -> dict[str, FloatArray]:
        """‖Ŵ_u‖, ‖Ŵ_c‖, ‖Ŵ_h‖, ‖Ŵ_u − Ŵ_c‖ of both steps per follower (one reduction) and the
        diagnostics, ``(N,)`` each: rows of this period's ``block`` (ĥ_k already written by
        :meth:`_network_outputs`). Leaves the gap Ŵ_u − Ŵ_c in ``_W[:, 3]`` for :meth:`_integrate`."""
        W, order, n = self._W, self.order, self.n_followers  # W: (n, 4, p, N)
        nw = len(WEIGHT_NAMES)
        np.subtract(*self._W_u_c_gap)  # W[:, 3] = W[:, 0] − W[:, 1]
        norms = block[:nw].reshape(order, 4, n)
        np.add.reduce(np.multiply(W, W, self._W2), axis=-2, out=norms)  # Σ_l Ŵ_l², (n, 4, N)
        np.sqrt(norms, norms)
        # max_l of every basis, [J_1, J_2, h_1, h_2] (ĥ_k = Ŵ_h,kᵀQ_h,k sits in rows nw, nw + 1)
        np.maximum.reduce(self._Q, axis=2, out=block[nw + order : nw + 3 * order].reshape(2, order, n))
        return dict(zip(self.weight_names, block))

    def step(self, obs: Observation) -> ControlOutput:
        """Errors → u* → κ and event test → held u → torque; then the weights advance over Δt."""
        e = self._errors_and_bases(obs)
        u, kappa, fired, mode = self.trigger.step(obs.t, e["u_star"], e["z2"], self.ff_rate)
        u_star = e["u_star"]
        if self.learner.gain_on:  # the trigger acts on u*_0; the transmitted value is κ/ĝ (identifier.py)
            u, kappa, u_star = self.learner.apply_gain(u, kappa, fired, u_star)
        h_hat_2 = e["block"][len(WEIGHT_NAMES) + 1]
        if self.learner.gain_on:
            h_hat_2 += (self.learner.gain() - 1.0) * u  # ĥ_2 with the gain term at the held u
        self.learner.remember(e["Q_h2"] if self.learner.rbf else None, h_hat_2, u, self.ff, e["z2"])
        weights = self._weight_norms(e["block"])  # the weights used this period
        u_f = self.u_f
        self._integrate(e, u)  # rebinds self.u_f: the u_f used this period stays in the output
        self._y_dot_prev = np.array(obs.y_dot, float)
        self._y_ddot_prev = self._y_ddot
        torque = (self._inertia(obs) if self.inertia_from_model and self.cfg.input_gain == "inertia" else self.gain) * u
        if self.bias_feedforward:
            if obs.bias is None:
                raise ConfigError("controller.bias_feedforward = 'model' needs Observation.bias from the loop")
            torque = torque + obs.bias
        return ControlOutput(
            u=u,
            torque=torque,
            u_star=u_star,
            kappa=kappa,
            u_f=u_f,
            z=e["z"].T,
            triggered=fired,
            mode=mode,
            weights=weights,
            weight_block=e["block"][: len(weights)],
        )

    @staticmethod
    def _inertia(obs: Observation) -> FloatArray:
        if obs.inertia is None:
            raise ConfigError("controller.nominal_inertia = 'auto' needs Observation.inertia from the loop")
        return np.asarray(obs.inertia, float)

    def summary(self) -> dict[str, object]:
        out: dict[str, object] = dict(self.trigger.summary())
        out["conditions"] = list(self.conditions)
        return out
