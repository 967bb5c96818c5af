"""The search space of ``etc-mujoco tune``: the variants, what a trial samples, and the constraints.

:func:`suggest` is Optuna's define-by-run sampling of one trial's ``controller.*`` overrides;
:func:`constraint_margins` the paper's conditions as margins (≤ 0 when they hold), named by
:data:`CONSTRAINT_NAMES`. The module docstring of :mod:`.tune` has the ranges and the reasons."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...config import ControllerConfig, RunConfig

TRIGGERS = ("hybrid", "dynamic", "self")
HOLD_NAMES = ("zero", "first-order")
#: Every variant, ``"trigger/hold"``.
ALL_VARIANTS = tuple(f"{t}/{h}" for t in TRIGGERS for h in HOLD_NAMES)
OBJECTIVES = ("worst", "per-follower")
#: RMS [rad] and margin [pp] recorded for a run that diverged or was not simulated (a constraint broke).
BAD_RMS, BAD_MARGIN = 10.0, -100.0

#: ``--around``: every constant is searched within [c/AROUND, c·AROUND] of the preset's value c (log scale).
AROUND = 1.5


def suggest(trial: Any, variant: str, n: int, around: ControllerConfig | None = None) -> dict[str, Any]:
    """The trial's ``controller.*`` overrides for ``variant`` and ``n`` followers (Optuna's define-by-run).

    Global search (``around = None``): the ranges below. Local search: every constant within a factor
    :data:`AROUND` of ``around``'s value (per follower for the ETC constants; ϱ kept below 0.95).
    A first-order-hold variant takes ``around``'s ``hold_slope``/``hold_slope_terms`` (fixed).
    """
    trigger, hold = variant.split("/")

    def num(name: str, lo: float, hi: float, i: int | None = None, *, cap: float = math.inf) -> float:
        key = name if i is None else f"{name}_{i + 1}"
        if around is None:
            return trial.suggest_float(key, lo, hi, log=True)
        v = getattr(around, name)
        c = (
            float(v[0] if name == "zeta" else around.per_follower(name, n)[i or 0])
            if isinstance(v, tuple)
            else float(v)
        )
        return trial.suggest_float(key, c / AROUND, min(c * AROUND, cap), log=True)

    lam = [num("lam", 10.0, 200.0, i) for i in range(n)]
    lam_star = [num("lam_star", 2.0, 80.0, i) for i in range(n)]
    rho = num("rho", 0.05, 0.7, cap=0.95)
    if around is None:
        rho_bar = trial.suggest_float("rho_bar_factor", 0.9, 4.0, log=True) * max(lam_star) / (1.0 - rho)
    else:
        rho_bar = num("rho_bar", 0.0, 0.0)
    over: dict[str, Any] = {
        "controller.trigger": trigger,
        "controller.hold": hold,
        "controller.zeta": [num("zeta", 10.0, 32.0)],
        "controller.lam": lam,
        "controller.lam_star": lam_star,
        "controller.rho": rho,
        "controller.rho_bar": rho_bar,
        "controller.H_g": num("H_g", 10.0, 400.0),
        "controller.upsilon": num("upsilon", 0.5, 15.0),
        "controller.lam_bar": num("lam_bar", 0.3, 15.0),
    }
    if trigger == "dynamic":
        over["controller.dyn_beta"] = [num("dyn_beta", 0.5, 100.0, i) for i in range(n)]
        over["controller.dyn_theta"] = [num("dyn_theta", 0.02, 20.0, i) for i in range(n)]
    if hold == "first-order" and around is not None and around.hold_slope != "kappa" and trigger != "self":
        # the first-order hold's slope rule is the centre's (fixed, not searched)
        over["controller.hold_slope"] = around.hold_slope
        over["controller.hold_slope_terms"] = around.hold_slope_terms
    if trigger == "self":
        over["controller.self_gain"] = num("self_gain", 0.05, 1.0, cap=1.0)
        over["controller.self_tau_max"] = num("self_tau_max", 0.02, 0.3)
    return over


def constraint_margins(cfg: RunConfig) -> list[float]:
    """The paper's conditions (and the sampled dynamic rule's) as margins, each ≤ 0 when it holds.

    [φ_c − φ_u, φ_u/2 − φ_c, 1/2 − φ_u, max_i (λ*_i/(1 − ϱ_i) − ϱ̄_i), max_i (h − θ_i e^{−β_i h}),
    number of other broken conditions]; strict inequalities get a 1e-9 margin.
    """
    from ...control.conditions import check_conditions

    c = cfg.controller
    n, h = cfg.scene.n_followers, cfg.sim.control_dt
    eps = 1e-9
    arr = lambda name: np.asarray(c.per_follower(name, n), float)  # noqa: E731
    rho, rho_bar, lam_star = arr("rho"), arr("rho_bar"), arr("lam_star")
    rel = float(np.max(np.where(rho < 1, lam_star / np.maximum(1 - rho, eps), np.inf) - rho_bar)) + eps
    dyn = float(np.max(h - arr("dyn_theta") * np.exp(-arr("dyn_beta") * h))) if c.trigger == "dynamic" else -1.0
    named = (rel, c.phi_c - c.phi_u + eps, c.phi_u / 2 - c.phi_c + eps, 0.5 - c.phi_u + eps)
    others = [w for w in check_conditions(c) if "rho_bar" not in w and "phi_" not in w]
    if c.kind != "optimal":
        named = (rel, -1.0, -1.0, -1.0)
    return [named[1], named[2], named[3], named[0], dyn, float(len(others))]


#: Names of :func:`constraint_margins`' entries (Optuna constraint keys).
CONSTRAINT_NAMES = (
    "phi_u>phi_c",
    "phi_c>phi_u/2",
    "phi_u>1/2",
    "rho_bar>lam_star/(1-rho)",
    "theta*exp(-beta*h)>=h",
    "other_conditions",
)
