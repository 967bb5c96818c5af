"""The paper's claims with our measured value and a plain verdict (rules: ``claims.CRITERIA``).

One function per claim; each takes the analysed family (:func:`~.analysis.analyse_family`) and
returns its verdict rows (none when the family lacks the runs the claim needs).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .claims import PAPER_KU_AFTER, PAPER_KU_AVERAGE, PAPER_KU_BAND, PAPER_TABLE_I, PAPER_TRACKING_WITHIN
from .formatting import fmt, pct, secs

Verdict = dict[str, str]  #: {"claim", "measured", "verdict"}

#: Relative difference below which two RMS errors count as the same (optimal vs non-optimal).
SAME_WITHIN = 0.01


def _grade(full: bool, some: bool) -> str:
    return "reproduced" if full else "partly" if some else "not reproduced"


def _listed(xs: Any, nd: int) -> str:
    """The numbers ``xs`` (one per follower) with ``nd`` digits, comma-separated."""
    return ", ".join(fmt(x, nd) for x in xs)


def _per_step(w: dict[str, Any], text: Callable[[dict[str, Any]], str]) -> str:
    """``step k: text(s)`` for the weight statistics ``s`` of every backstepping step k, joined by "; "."""
    return "; ".join(f"step {k[-1]}: {text(s)}" for k, s in w.items())


def tracking(family: dict[str, Any], band: float) -> list[Verdict]:
    """Fig. 2: every follower enters and stays within ±band by 2 s (CRITERIA["tracking"])."""
    rows = family["variants"]["method"]["followers"]
    unit = family.get("unit", "rad")  # the joint's: rad (hinge) or m (slide)
    by2 = [np.isfinite(r["settling_time"]) and r["settling_time"] <= PAPER_TRACKING_WITHIN for r in rows]
    mostly = [r["in_band_after"] >= 0.9 for r in rows]
    return [
        {
            "claim": "tracking accomplished within 2 s (Fig. 2)",
            "measured": f"time to enter and stay within ±{band:g} {unit}: "
            + ", ".join(f"F{r['follower']} {secs(r['settling_time'])}" for r in rows)
            + f"; time inside ±{band:g} {unit} after 2 s: "
            + ", ".join(pct(r["in_band_after"], 0) for r in rows)
            + "; RMS e after 2 s: "
            + ", ".join(fmt(r["rms_error_after"]) for r in rows)
            + f" {unit}",
            "verdict": _grade(all(by2), all(mostly) or any(by2)),
        }
    ]


def ku_band(family: dict[str, Any], band: float) -> list[Verdict]:
    """Fig. 6: K_u(t) inside [0.9, 1.1] after about 5 s (CRITERIA["ku_band"])."""
    meth = family["variants"]["method"]
    if "K_u_band_fraction" not in meth:
        return []
    fr, fa = meth["K_u_band_fraction"], meth["K_u_band_fraction_average"]
    return [
        {
            "claim": "K_u(t) inside [0.9, 1.1] after about 5 s (Fig. 6)",
            "measured": "time in band after 5 s: "
            + ", ".join(f"F{i + 1} {pct(x, 0)}" for i, x in enumerate(fr))
            + f", average {pct(fa, 0)}",
            "verdict": _grade(all(x >= 0.95 for x in fr) and fa >= 0.95, fa >= 0.95 or all(x >= 0.5 for x in fr)),
        }
    ]


def ku_average(family: dict[str, Any], band: float) -> list[Verdict]:
    """Fig. 6: the follower-averaged K_u near 1.05 (CRITERIA["ku_average"])."""
    meth = family["variants"]["method"]
    if "K_u_band_fraction" not in meth:
        return []
    late_mean, final = meth["K_u_late_mean_average"], meth["K_mean"]["K_u"]
    near = [abs(x - PAPER_KU_AVERAGE) <= 0.05 for x in (late_mean, final)]
    inband = [PAPER_KU_BAND[0] <= x <= PAPER_KU_BAND[1] for x in (late_mean, final)]
    return [
        {
            "claim": "average K_u near 1.05 (Fig. 6)",
            "measured": f"mean over t ≥ 5 s of the average K_u(t): {fmt(late_mean)}; final K_u (t = T): "
            + ", ".join(fmt(x) for x in meth["K"]["K_u"])
            + f", average {fmt(final)}",
            "verdict": _grade(all(near), any(inband)),
        }
    ]


def ku_terms(family: dict[str, Any], band: float) -> list[Verdict]:
    """Sec. IV: K_track ≈ 1 and K_control ≤ ~1 at t = T (CRITERIA["ku_terms"])."""
    meth = family["variants"]["method"]
    if "K_u_band_fraction" not in meth:
        return []
    k_mean = meth["K_mean"]
    ok = [PAPER_KU_BAND[0] <= k_mean["K_track"] <= PAPER_KU_BAND[1], k_mean["K_control"] <= 1.1]
    return [
        {
            "claim": "K_track ≈ 1 and K_control ≤ ~1: ETC tracks and spends like continuous (Sec. IV)",
            "measured": f"average K_trigger {fmt(k_mean['K_trigger'])}, K_track {fmt(k_mean['K_track'])}, "
            f"K_control {fmt(k_mean['K_control'])} (t = T)",
            "verdict": _grade(all(ok), any(ok)),
        }
    ]


def optimal_vs_nonoptimal(family: dict[str, Any], band: float) -> list[Verdict]:
    """Figs. 7–8: the optimal controller beats the non-optimal one (CRITERIA["optimal_vs_nonoptimal"])."""
    vs = family["variants"]
    if "non-optimal" not in vs:
        return []
    pairs = list(zip(vs["method"]["followers"], vs["non-optimal"]["followers"]))
    # "better" = smaller by more than SAME_WITHIN (relative); closer than that counts as no difference
    better_tr = [a["rms_transient"] < (1 - SAME_WITHIN) * b["rms_transient"] for a, b in pairs]
    better_ss = [a["rms_error_after"] < (1 - SAME_WITHIN) * b["rms_error_after"] for a, b in pairs]
    return [
        {
            "claim": "optimal: faster transient and smaller errors than non-optimal (Figs. 7–8)",
            "measured": "RMS e on [0, 2 s] optimal/non-optimal: "
            + ", ".join(f"F{a['follower']} {fmt(a['rms_transient'])}/{fmt(b['rms_transient'])}" for a, b in pairs)
            + "; after 2 s: "
            + ", ".join(f"{fmt(a['rms_error_after'])}/{fmt(b['rms_error_after'])}" for a, b in pairs)
            + f" {family.get('unit', 'rad')}",
            "verdict": _grade(all(better_tr) and all(better_ss), any(better_tr) or any(better_ss)),
        }
    ]


def identifier(family: dict[str, Any], band: float) -> list[Verdict]:
    """Fig. 3: identifier weights rise, then stay bounded (CRITERIA["identifier"])."""
    w = family["variants"]["method"].get("weights", {})
    if not w:
        return []
    steps = list(w.values())
    rises = all(s["W_h_rises"] for s in steps)
    late_ok = all(x <= 1.1 for s in steps for x in s["W_h_late_over_early_max"])
    vs = family["variants"]
    work = ""
    if "no-identifier" in vs:  # what the identifier does for the loop: the same run with its laws off
        pairs = list(zip(vs["method"]["followers"], vs["no-identifier"]["followers"]))
        d_rms = [
            (a["rms_error_after"] - b["rms_error_after"]) / b["rms_error_after"]
            if b["rms_error_after"]
            else float("nan")
            for a, b in pairs
        ]
        work = (
            "; with the identifier laws off (variant no-identifier) RMS e after 2 s changes by "
            + ", ".join(f"{100 * x:+.1f} %" for x in d_rms)
            + " and the events by "
            + ", ".join(f"{a['hybrid'] - b['hybrid']:+d}" for a, b in pairs)
            + " (identifier on − off)"
        )
    return [
        {
            "claim": "identifier weights rise, then stay bounded (Fig. 3)",
            "measured": _per_step(
                w,
                lambda s: (
                    f"‖Ŵ_h‖ 0 → max {_listed(s['W_h_max'], 2)}, "
                    f"late/early max {_listed(s['W_h_late_over_early_max'], 2)}"
                ),
            )
            + work,
            "verdict": _grade(rises and late_ok, rises or late_ok),
        }
    ]


def actor_critic(family: dict[str, Any], band: float) -> list[Verdict]:
    """Fig. 3: actor and critic weights decrease smoothly (CRITERIA["actor_critic"])."""
    w = family["variants"]["method"].get("weights", {})
    if not w:
        return []
    steps = list(w.values())
    dec = all(
        f < i for s in steps for f, i in zip(s["W_u_final"] + s["W_c_final"], s["W_u_initial"] + s["W_c_initial"])
    )
    smooth = all(x <= 0.05 for s in steps for x in s["W_u_increase_fraction"] + s["W_c_increase_fraction"])
    arrows = lambda a, b: ", ".join(f"{fmt(x, 2)}→{fmt(y, 2)}" for x, y in zip(a, b))  # noqa: E731
    return [
        {
            "claim": "actor and critic weights decrease smoothly (Fig. 3)",
            "measured": _per_step(
                w,
                lambda s: (
                    "‖Ŵ_u‖ "
                    + arrows(s["W_u_initial"], s["W_u_final"])
                    + "; ‖Ŵ_c‖ "
                    + arrows(s["W_c_initial"], s["W_c_final"])
                ),
            ),
            "verdict": _grade(dec and smooth, dec or smooth),
        }
    ]


def gap(family: dict[str, Any], band: float) -> list[Verdict]:
    """Fig. 3: the actor–critic gap near zero after 2 s (CRITERIA["gap"])."""
    w = family["variants"]["method"].get("weights", {})
    if not w:
        return []
    near0 = all(g <= 0.05 * max(u0, 1e-12) for s in w.values() for g, u0 in zip(s["gap_max_after"], s["W_u_initial"]))
    return [
        {
            "claim": "actor–critic gap near zero (Fig. 3)",
            "measured": _per_step(
                w,
                lambda s: f"gap at 0 s {_listed(s['gap_initial'], 3)}, max after 2 s {_listed(s['gap_max_after'], 3)}",
            ),
            "verdict": "reproduced" if near0 else "not reproduced",
        }
    ]


def identifier_target(family: dict[str, Any], band: float) -> list[Verdict]:
    """Sec. IV on Fig. 3: the identifier approximates the unknown dynamics (CRITERIA["identifier_target"]).

    Needs the method run's ĥ_k beside the true h*_k (``record.identifier_target``, the paper's arm)."""
    target = family["variants"]["method"].get("identifier_target")
    if not target:
        return []
    parts, rels = [], []
    for step, windows in target.items():
        if not windows:
            continue
        w0 = windows[0]  # after the transient, before the fault
        if max(w0["rms_true"]) == 0.0:
            parts.append(f"step {step[-1]}: h* ≡ 0 (fed forward), RMS ĥ " + ", ".join(fmt(x, 2) for x in w0["rms_hat"]))
            continue
        rels += [x for x in w0["relative"] if x is not None and np.isfinite(x)]
        parts.append(
            f"step {step[-1]}, {w0['from']:g}–{w0['to']:g} s: RMS h* "
            + ", ".join(fmt(x, 3) for x in w0["rms_true"])
            + ", RMS(ĥ − h*)/RMS(h*) "
            + ", ".join(fmt(x, 3) for x in w0["relative"])
        )
    if not parts:
        return []
    return [
        {
            "claim": "the identifier approximates the unknown dynamics h* (Sec. IV on Fig. 3)",
            "measured": "; ".join(parts),
            "verdict": _grade(bool(rels) and all(x <= 0.2 for x in rels), any(x <= 0.8 for x in rels)),
        }
    ]


def table_rate(family: dict[str, Any], band: float) -> list[Verdict]:
    """Table I: per-follower value savings against the paper's rate, which sends one value per event
    (CRITERIA["table_rate"])."""
    rows = family["variants"]["method"]["followers"]
    diffs = [abs(r["value_rate"] - p["rate"]) for r, p in zip(rows, PAPER_TABLE_I)]
    return [
        {
            "claim": "Table I: hybrid counts 202/282/303, rates 86.53/81.20/79.80 %",
            "measured": "hybrid counts "
            + "/".join(str(r["hybrid"]) for r in rows)
            + ", value savings "
            + "/".join(f"{100 * r['value_rate']:.2f}" for r in rows)
            + " % (event savings "
            + "/".join(f"{100 * r['rate']:.2f}" for r in rows)
            + " %; static/dynamic "
            + ", ".join(f"{r['static']}/{r['dynamic']}" for r in rows)
            + ")",
            "verdict": _grade(
                bool(diffs) and all(d <= 0.02 for d in diffs), bool(diffs) and all(d <= 0.10 for d in diffs)
            ),
        }
    ]


#: Every claim, in the order of the report.
CLAIMS: tuple[Callable[[dict[str, Any], float], list[Verdict]], ...] = (
    tracking,
    ku_band,
    ku_average,
    ku_terms,
    optimal_vs_nonoptimal,
    identifier,
    identifier_target,
    actor_critic,
    gap,
    table_rate,
)


#: The verdict of a claim the runs have no data for (a horizon that ends before its window).
NOT_JUDGED = "not judged"


def _needs_after(t: float) -> Callable[[dict[str, Any]], str]:
    """A claim about t ≥ ``t``: what is missing when the runs end before it ("" when nothing)."""

    def missing(family: dict[str, Any]) -> str:
        need = max(t, family.get("settle_after", 0.0))
        end = family.get("t_end", need)
        return f"the runs end at {end:g} s, the claim is about t ≥ {need:g} s" if end < need else ""

    return missing


def _needs_paper_horizon(family: dict[str, Any]) -> str:
    """Table I counts and rates are over the paper's 1500 control periods."""
    rows = family["variants"]["method"]["followers"]
    same = all(r["continuous"] == p["continuous"] for r, p in zip(rows, PAPER_TABLE_I))
    return (
        ""
        if same
        else f"Table I is over {PAPER_TABLE_I[0]['continuous']} periods, these runs have {rows[0]['continuous']}"
    )


#: What each claim needs beyond the runs themselves (tests/system/test_hostile_results.py).
NEEDS: dict[Callable[..., list[Verdict]], Callable[[dict[str, Any]], str]] = {
    tracking: _needs_after(PAPER_TRACKING_WITHIN),
    ku_band: _needs_after(PAPER_KU_AFTER),
    ku_average: _needs_after(PAPER_KU_AFTER),
    optimal_vs_nonoptimal: _needs_after(0.0),
    gap: _needs_after(0.0),
    table_rate: _needs_paper_horizon,
}


def verdicts(family: dict[str, Any], band: float) -> list[Verdict]:
    """The paper's claims with our measured value and a plain verdict, for one preset; a claim
    whose window the runs do not reach is :data:`NOT_JUDGED` (never a verdict without data)."""
    out = []
    for claim in CLAIMS:
        missing = NEEDS[claim](family) if claim in NEEDS else ""
        for v in claim(family, band):
            out.append(
                {**v, "measured": f"{v['measured']} (not judged: {missing})", "verdict": NOT_JUDGED} if missing else v
            )
    return out
