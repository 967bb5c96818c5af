"""Controllers: the paper's optimal event-triggered distributed backstepping law, its baselines.

Plain numpy — this package never imports mujoco, rerun or mcap. The loop builds a controller with
:func:`make_controller` and talks to it through :class:`~.base.Controller`.

Modules: :mod:`.base` (interface), :mod:`.rbf` (Gaussian RBF bases Q_J, Q_h), :mod:`.laws` (pure
formulas and exact flows), :mod:`.trigger` (ETC, eqs. 17–19: rules, holds, state), :mod:`.backstepping`
(optimal and non-optimal controllers), :mod:`.scaling` (how the networks' inputs are scaled),
:mod:`.pd` (PD stand-in, not the paper's law),
:mod:`.conditions` (the paper's parameter conditions).

Symbol table (paper → identifier):

=================  ===============================  =========================================
paper              identifier                       where
=================  ===============================  =========================================
a_ij, 𝒜            ``adjacency``, ``A``             make_controller, laws.consensus_error
b_i, ℬ             ``pinning``, ``b``               idem
η_i                ``eta``                          laws.in_degree_plus_pinning
z_{i,1}, z_{i,2}   ``z1``, ``z2`` (``z[:, k]``)     laws.consensus_error, eq. (2)
v_i                ``v``                            laws.neighbourhood_velocity (not in paper)
û*_{i,1}           ``u1``                           laws.virtual_control, eq. (12)
u*_i               ``u_star``                       laws.optimal_control, eq. (16)
ζ_{i,k}            ``zeta[k]``                      ControllerConfig.zeta
Q_{J_{i,k}}        ``Q_J1``, ``Q_J2``               rbf.RBFBasis (input z_k)
Q_{h_{i,k}}        ``Q_h1``, ``Q_h2``               rbf.RBFBasis (inputs χ_k)
Ŵ_{u_{i,k}}        ``W_u[k]``                       laws.actor_rate / actor_critic_flow
Ŵ_{c_{i,k}}        ``W_c[k]``                       laws.critic_rate / actor_critic_flow
Ŵ_{h_{i,k}}        ``W_h[k]``                       laws.identifier_rate / identifier_flow
φ_u, φ_c           ``phi_u``, ``phi_c``             eqs. (12), (13)
δ, σ               ``delta``, ``sigma``             eq. (14)
ŵ_0, ŵ (linear)    ``Identifier.W_lin[k]``          identifier.Identifier.linear (not in paper)
ĝ, ŵ_g, B          ``gain()``, ``w_gain``,          identifier.Identifier.apply_gain (not in paper)
                   ``gain_bound``
ε (equation err.)  ``eps``                          identifier.Identifier.predict_update (not in paper)
u_f, ω_f           ``u_f``, ``lowpass_omega``       laws.lowpass_flow (item 4, not in paper)
u_i (held)         ``u``                            trigger.Trigger, eq. (17)
κ_i                ``kappa``                        laws.kappa_static / kappa_dynamic
π_i = κ_i − u_i    ``pi``                           trigger.TriggerRule.fires
𝓗_g                ``H_g``                          trigger.regime
λ, λ̄, λ*           ``lam``, ``lam_bar``, ``lam_star``  eqs. (17), (18)
ϱ, ϱ̄               ``rho``, ``rho_bar``             eqs. (17), (19)
Υ                  ``upsilon``                      eqs. (18), (19)
β, θ (Girard)      ``dyn_beta``, ``dyn_theta``      trigger.dynamic_update / dynamic_fires (not in paper)
η (Girard)         ``eta_d``                        trigger.DynamicRule (not the in-degree η_i)
τ_min, τ_max, g    ``self_tau_*``, ``self_gain``    trigger.self_bound / self_interval (not in paper)
s_s (slope)        ``slope_s``                      trigger.FirstOrderHold
ε* ≈ 0.2785        ``laws.EPS_STAR``                Lemma 1
𝓘 (nominal)        ``nominal_inertia``              input_gain = "inertia"
=================  ===============================  =========================================
"""

from __future__ import annotations

import numpy as np

from ..config import ControllerConfig
from ..errors import ConfigError
from ..problem.graph import validate as validate_graph
from .backstepping import BacksteppingController
from .base import (
    CONTROLLERS,
    Controller,
    ControlOutput,
    Needs,
    NominalModel,
    Observation,
    needs_of,
    register_controller,
)
from .conditions import check_conditions
from .pd import PDController
from .scaling import InputRanges

# -- the controller kinds (docs/extending.md: a new kind is one module plus one registration here) ----
#: Both kinds of the paper's law read the nominal model's terms, obey the paper's conditions and identify h*.
BACKSTEPPING_NEEDS = Needs(model_terms=True, conditions=True, identifiers=True)


@register_controller("optimal", BACKSTEPPING_NEEDS)
def make_optimal(
    cfg: ControllerConfig,
    adjacency: np.ndarray,
    pinning: np.ndarray,
    control_dt: float,
    *,
    ranges: InputRanges | None = None,
    nominal: NominalModel | None = None,
) -> Controller:
    """``kind = "optimal"``: the paper's law with the actor–critic (eqs. 12–19)."""
    return BacksteppingController(cfg, adjacency, pinning, control_dt, optimal=True, ranges=ranges, nominal=nominal)


@register_controller("non-optimal", BACKSTEPPING_NEEDS)
def make_non_optimal(
    cfg: ControllerConfig,
    adjacency: np.ndarray,
    pinning: np.ndarray,
    control_dt: float,
    *,
    ranges: InputRanges | None = None,
    nominal: NominalModel | None = None,
) -> Controller:
    """``kind = "non-optimal"``: the same law without the actor–critic."""
    return BacksteppingController(cfg, adjacency, pinning, control_dt, optimal=False, ranges=ranges, nominal=nominal)


@register_controller("pd", Needs())
def make_pd(
    cfg: ControllerConfig,
    adjacency: np.ndarray,
    pinning: np.ndarray,
    control_dt: float,
    *,
    ranges: InputRanges | None = None,
    nominal: NominalModel | None = None,
) -> Controller:
    """``kind = "pd"``: the stand-in; it needs only y and ẏ (``ranges`` and ``nominal`` are unused)."""
    return PDController(cfg, adjacency, pinning, control_dt)


def make_controller(
    cfg: ControllerConfig,
    adjacency: np.ndarray,
    pinning: np.ndarray,
    control_dt: float,
    *,
    ranges: InputRanges | None = None,
    nominal: NominalModel | None = None,
    checked: bool = False,
) -> Controller:
    """Build the controller ``cfg.kind`` names (its factory in :data:`~.base.CONTROLLERS`) for the graph
    (𝒜, b) and control period Δt.

    Args:
        cfg: controller configuration.
        adjacency: 𝒜, ``(N, N)``, a_ij = 1 when follower i hears follower j (zero diagonal).
        pinning: b, ``(N,)``, b_i > 0 when the leader talks to follower i.
        control_dt: control period Δt [s].
        ranges: ranges of the network inputs (:class:`~.scaling.InputRanges`), needed when
            ``cfg.rbf_inputs = "scaled"`` (ignored otherwise).
        nominal: the numbers the loop derived from the models (``nominal_inertia = "auto"``,
            ``bias_feedforward = "model"``, ``scale = "auto"`` need it).
        checked: (𝒜, b) come from a :class:`~etc_mujoco.problem.graph.Graph`, which validated them already
            (the checks read all N² entries: at N = 3000 they are a visible part of a short run).

    Raises:
        ConfigError: what :func:`etc_mujoco.problem.graph.validate` refuses (bad shapes, a self-loop, negative
            entries, a follower the leader's information cannot reach: η_i = 0 would divide by zero
            in eq. (12)).
    """
    A = np.asarray(adjacency, float)
    b = np.asarray(pinning, float)
    # square, finite, >= 0, no self-loops, every follower reached from the leader (so every η_i > 0)
    if not checked:
        validate_graph(A, b)
    if not control_dt > 0:
        raise ConfigError(f"control_dt must be > 0, got {control_dt!r}")
    return CONTROLLERS[cfg.kind].make(cfg, A, b, control_dt, ranges=ranges, nominal=nominal)


__all__ = [
    "CONTROLLERS",
    "Needs",
    "make_controller",
    "needs_of",
    "register_controller",
    "check_conditions",
    "InputRanges",
    "BacksteppingController",
    "PDController",
    "Controller",
    "ControlOutput",
    "Observation",
    "NominalModel",
]
