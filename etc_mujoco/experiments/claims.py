"""The paper's published numbers (Sec. IV, Table I) and the verdict rules they are judged by."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Table I: per follower (static, dynamic, hybrid, continuous, rate as a fraction).
PAPER_TABLE_I: tuple[dict[str, float], ...] = (
    {"follower": 1, "static": 88, "dynamic": 114, "hybrid": 202, "continuous": 1500, "rate": 0.8653},
    {"follower": 2, "static": 134, "dynamic": 148, "hybrid": 282, "continuous": 1500, "rate": 0.8120},
    {"follower": 3, "static": 150, "dynamic": 153, "hybrid": 303, "continuous": 1500, "rate": 0.7980},
)
PAPER_MEAN_RATE = float(np.mean([r["rate"] for r in PAPER_TABLE_I]))
PAPER_TRACKING_WITHIN = 2.0  #: [s] "the tracking task is accomplished within 2 seconds"
PAPER_KU_BAND = (0.9, 1.1)  #: K_u stays in this band ...
PAPER_KU_AFTER = 5.0  #: ... after about this time [s]
PAPER_KU_AVERAGE = 1.05  #: "the average curve remains near 1.05"

#: The verdict rules, printed in the report so a reader can check every verdict.
CRITERIA = {
    "tracking": "reproduced if every follower enters and stays within ±metrics.band by 2 s; partly if some "
    "do, or every follower is inside the band ≥ 90 % of the time after 2 s; else not reproduced",
    "ku_band": "fraction of t ≥ 5 s with K_u(t) in [0.9, 1.1]: reproduced if ≥ 95 % for every follower "
    "and the average; partly if ≥ 95 % for the average or ≥ 50 % for every follower; else not",
    "ku_average": "follower-averaged K_u: reproduced if both its mean over t ≥ 5 s and its final value (t = T) "
    "are within ±0.05 of 1.05; partly if at least one is inside [0.9, 1.1]; else not",
    "ku_terms": "the paper's reading of K_u ≈ 1 (its 'theoretical analysis'): K_track within [0.9, 1.1] and "
    "K_control ≤ 1.1 at t = T, averaged over followers: reproduced if both; partly if one; else not",
    "optimal_vs_nonoptimal": "per follower, optimal better (smaller by more than 1 %; closer counts as the same) "
    "on both RMS e over [0, 2 s] (transient) and RMS e after 2 s: reproduced if for "
    "every follower; partly if for some metric/follower; else not",
    "identifier": "‖Ŵ_h‖ rises above its initial value and its maximum over the last third of the run is "
    "≤ 1.1 × its maximum before (no late growth), for every follower and step",
    "identifier_target": "RMS(ĥ_k − h*_k)/RMS(h*_k) after the transient and before the fault, for every follower "
    "and step whose h* is not ≡ 0: reproduced if ≤ 0.2 everywhere; partly if ≤ 0.8 "
    "somewhere; else not (needs record.identifier_target)",
    "actor_critic": "‖Ŵ_u‖ and ‖Ŵ_c‖ end below their initial values, ≤ 5 % of period-to-period changes are "
    "increases, for every follower and step",
    "gap": "max over t ≥ 2 s of ‖Ŵ_u − Ŵ_c‖ ≤ 5 % of the initial ‖Ŵ_u‖, for every follower and step",
    "table_rate": "per follower value savings (1 − values sent / periods; the paper sends one value per "
    "event) within 2 percentage points of the paper's rate: reproduced; within 10 pp: partly; else not "
    "(counts and event savings are reported beside, not judged separately)",
}


@dataclass(frozen=True)
class PublishedFacts:
    """What the paper's published parameters imply, computed from the ``paper`` preset (not copied)."""

    phi_u: float
    phi_c: float
    rho_bar: float
    rho_bar_needed: float  #: λ*/(1 − ϱ): eq. (19) needs ϱ̄ above it
    broken: tuple[str, ...]  #: check_conditions of the published values
    max_leader_acc: float  #: max |ÿ_r| over the run [rad/s²]
    inertia: float  #: the arm's nominal inertia [kg·m²]
    duration: float  #: [s]
    zeta: float  #: the published ζ


def published_facts() -> PublishedFacts:
    """:class:`PublishedFacts` of the ``paper`` preset: its conditions via ``check_conditions``,
    its leader's largest acceleration over the run via :class:`~etc_mujoco.problem.reference.Reference`."""
    from .. import config as config_mod
    from ..control import check_conditions
    from ..problem.reference import Reference

    cfg = config_mod.load(preset="paper")
    c = cfg.controller
    t = np.arange(cfg.sim.n_steps) * cfg.sim.control_dt
    acc = float(np.max(np.abs(np.asarray(Reference(cfg.leader)(t)[2], float))))
    return PublishedFacts(
        phi_u=c.phi_u,
        phi_c=c.phi_c,
        rho_bar=float(np.max(c.rho_bar)),
        rho_bar_needed=float(np.max(np.asarray(c.lam_star) / (1.0 - np.asarray(c.rho)))),
        broken=tuple(check_conditions(c)),
        max_leader_acc=acc,
        inertia=float(c.nominal_inertia),
        duration=cfg.sim.duration,
        zeta=float(np.max(c.zeta)),
    )
