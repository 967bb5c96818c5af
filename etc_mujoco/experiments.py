"""The paper's experiments (Sec. IV) side by side with ours: ``etc-mujoco reproduce`` and ``sweep``.

``reproduce`` runs one experiment set per controller preset (default ``paper`` and ``tuned``), all
with the same seed, initial state, disturbances and faults:

=============  ==================================================================  ===========
variant        what                                                                 overrides
=============  ==================================================================  ===========
method         optimal controller + hybrid ETC (eqs. 12–19), the paper's method     —
continuous     the same optimal controller updated every period (Table I, K_u)      trigger
non-optimal    backstepping + identifier + hybrid ETC, no actor–critic (Figs. 7–8)  kind
fixed          ablation: fixed threshold |π| ≥ λ only                               trigger
relative       ablation: relative threshold |π| ≥ ϱ|u| + λ* only                    trigger
prose          ablation: Sec. II-B prose reading of the switch direction             switch
=============  ==================================================================  ===========

and writes, into a new directory under ``logs/``, every run's directory, ``results.json``,
``table1.csv``, the figures and ``report.md`` (tables, figures, the paper's claims with our
measured value and a verdict, the interpretation choices, versions, seed and the command).

``sweep`` runs a grid of ETC parameters and gains in a process pool and plots the Pareto front of
event savings against RMS tracking error, marking the paper's published operating point.

The verdict criteria are fixed in this module (``CRITERIA``) and printed in the report; nothing
here tunes the plant, the controller or a metric towards the paper's numbers.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import os
import shlex
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import config as config_mod
from . import metrics
from .config import ROOT, RunConfig
from .errors import ConfigError, EtcError
from .parallel import default_workers, pool_map

# --------------------------------------------------------------------------------------------
# The paper's published numbers (PAPER_NOTES "published results")
# --------------------------------------------------------------------------------------------

#: Table I: per follower (static, dynamic, hybrid, continuous, rate as a fraction).
PAPER_TABLE_I: tuple[dict[str, float], ...] = (
    {"follower": 1, "static": 88, "dynamic": 114, "hybrid": 202, "continuous": 1500, "rate": 0.8653},
    {"follower": 2, "static": 134, "dynamic": 148, "hybrid": 282, "continuous": 1500, "rate": 0.8120},
    {"follower": 3, "static": 150, "dynamic": 153, "hybrid": 303, "continuous": 1500, "rate": 0.7980},
)
PAPER_MEAN_RATE = float(np.mean([r["rate"] for r in PAPER_TABLE_I]))
PAPER_TRACKING_WITHIN = 2.0   #: [s] "the tracking task is accomplished within 2 seconds"
PAPER_KU_BAND = (0.9, 1.1)    #: K_u stays in this band ...
PAPER_KU_AFTER = 5.0          #: ... after about this time [s]
PAPER_KU_AVERAGE = 1.05       #: "the average curve remains near 1.05"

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
    "optimal_vs_nonoptimal": "per follower, optimal better on both RMS e over [0, 2 s] (transient) and RMS e "
                             "after 2 s: reproduced if for every follower; partly if for some metric/follower; "
                             "else not",
    "identifier": "‖Ŵ_h‖ rises above its initial value and its maximum over the last third of the run is "
                  "≤ 1.1 × its maximum before (no late growth), for every follower and step",
    "actor_critic": "‖Ŵ_u‖ and ‖Ŵ_c‖ end below their initial values, ≤ 5 % of period-to-period changes are "
                    "increases, for every follower and step",
    "gap": "max over t ≥ 2 s of ‖Ŵ_u − Ŵ_c‖ ≤ 5 % of the initial ‖Ŵ_u‖, for every follower and step",
    "table_rate": "per follower rate within 2 percentage points of the paper's: reproduced; within 10 pp: "
                  "partly; else not (counts are reported beside, not judged separately)",
}


@dataclass(frozen=True)
class Variant:
    """One run of the experiment set: a name, what it is, and the config overrides that make it."""

    name: str
    label: str
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def is_etc(self) -> bool:
        return dict(self.overrides).get("controller.trigger") != "continuous"


VARIANTS: tuple[Variant, ...] = (
    Variant("method", "optimal + hybrid ETC (the method)"),
    Variant("continuous", "optimal, updated every period (benchmark)", (("controller.trigger", "continuous"),)),
    Variant("non-optimal", "non-optimal baseline + hybrid ETC", (("controller.kind", "non-optimal"),)),
    Variant("fixed", "ablation: fixed threshold λ only", (("controller.trigger", "fixed"),)),
    Variant("relative", "ablation: relative threshold ϱ|u|+λ* only", (("controller.trigger", "relative"),)),
    Variant("prose", "ablation: prose switch direction", (("controller.switch", "prose"),)),
)
DEFAULT_PRESETS = ("paper", "tuned")

#: Config fields that are interpretation choices (PAPER_NOTES "what the paper leaves open").
INTERPRETATION_FIELDS = (
    ("controller", "input_gain"), ("controller", "nominal_inertia"), ("controller", "switch"),
    ("controller", "dynamic_law"), ("controller", "feedforward"), ("controller", "lowpass_omega"),
    ("controller", "rbf_nodes"), ("controller", "rbf_width"), ("controller", "rbf_span"),
    ("controller", "w_actor0"), ("controller", "w_critic0"), ("controller", "w_identifier0"),
    ("controller", "zeta"), ("controller", "phi_c"), ("controller", "rho_bar"), ("controller", "H_g"),
    ("controller", "lam"), ("controller", "upsilon"),
    ("disturbance", "f_mode"), ("disturbance", "noise"), ("disturbance", "wiener_intensity"),
    ("disturbance", "fault"), ("scene", "theta_dot0"), ("metrics", "error"), ("metrics", "band"),
    ("metrics", "settle_after"), ("sim", "physics_dt"),
)


def variant_config(base: RunConfig, variant: Variant) -> RunConfig:
    """``base`` with the variant's overrides (the preset name is kept)."""
    return base.with_overrides(dict(variant.overrides)) if variant.overrides else base


# --------------------------------------------------------------------------------------------
# Running many configs: etc_mujoco.parallel (one pool, Ctrl-C to the parent, progress bar)
# --------------------------------------------------------------------------------------------


def _run_job(job: tuple[RunConfig, Path, str]):
    """Worker: one run into a run directory (condition warnings go to the summary, not stderr)."""
    from . import sim
    from .errors import ParameterConditionWarning

    cfg, parent, name = job
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        result = sim.run(cfg, out=parent, name=name)
    if result.status == "interrupted":  # Ctrl-C in this process: stop the whole experiment set
        raise KeyboardInterrupt
    return result


# --------------------------------------------------------------------------------------------
# Analysis of one preset's experiment set
# --------------------------------------------------------------------------------------------


def _f(x: Any) -> float:
    """A float, NaN for None."""
    return float("nan") if x is None else float(x)


def _weight_claims(traj, settle_after: float) -> dict[str, Any]:
    """Measured numbers behind the Fig. 3 claims, per weight array ``(K, N)`` of the method run."""
    out: dict[str, Any] = {}
    t = traj.t
    k = len(t)
    if k < 3 or not traj.weights:
        return out
    for step in ("1", "2"):
        wh, wu, wc, gap = (traj.weights.get(f"{n}_{step}") for n in ("W_h", "W_u", "W_c", "gap"))
        if wh is None:
            continue
        cut = (2 * k) // 3
        out[f"step{step}"] = {
            "W_h_initial": wh[0].tolist(), "W_h_max": wh.max(axis=0).tolist(), "W_h_final": wh[-1].tolist(),
            "W_h_rises": bool(np.all(wh.max(axis=0) > wh[0] + 1e-9)),
            "W_h_late_over_early_max": (wh[cut:].max(axis=0) / np.maximum(wh[:cut].max(axis=0), 1e-300)).tolist(),
            "W_u_initial": wu[0].tolist(), "W_u_final": wu[-1].tolist(),
            "W_c_initial": wc[0].tolist(), "W_c_final": wc[-1].tolist(),
            "W_u_increase_fraction": (np.diff(wu, axis=0) > 1e-12).mean(axis=0).tolist(),
            "W_c_increase_fraction": (np.diff(wc, axis=0) > 1e-12).mean(axis=0).tolist(),
            "gap_initial": gap[0].tolist(),
            "gap_max_after": (gap[t >= settle_after].max(axis=0) if np.any(t >= settle_after) else gap[-1]).tolist(),
        }
    return out


def analyse_family(runs: dict[str, Any]) -> dict[str, Any]:
    """Every metric of one preset's experiment set. ``runs`` maps variant name → RunResult.

    Counts, rates, ∫e², ∫u², RMS after ``settle_after`` come from the runs' summaries (so the
    tables equal summary.json); settling, inter-event statistics and K_u(t) from the
    trajectories. K terms of each ETC variant are against the ``continuous`` run.
    """
    method = runs["method"]
    cfg: RunConfig = method.config
    m, dt = cfg.metrics, cfg.sim.control_dt
    cont = runs.get("continuous")
    out: dict[str, Any] = {"preset": cfg.controller.preset, "variants": {}}
    for name, res in runs.items():
        s, tr = res.summary, res.trajectory
        e = tr.error(m.error)
        settled = metrics.errors_after_settling(tr.t, e, m.band)
        in_band = metrics.fraction_in_band(tr.t, e, -m.band, m.band, m.settle_after)
        sel0 = tr.t < m.settle_after - 1e-12
        transient = np.sqrt(np.mean(e[sel0] ** 2, axis=0)) if np.any(sel0) else np.full(e.shape[1], np.nan)
        rows = []
        for i, f in enumerate(s["followers"]):
            ie = metrics.inter_event_stats(f.get("event_times", []))
            rows.append({
                "follower": f["follower"], "static": int(f["static_events"]), "dynamic": int(f["dynamic_events"]),
                "hybrid": int(f["events"]), "continuous": int(f["continuous_count"]), "rate": _f(f["rate"]),
                "rms_error_after": _f(f["rms_error_after"]), "max_error_after": _f(f["max_error_after"]),
                "rms_transient": float(transient[i]), "int_e2": _f(f["int_e2"]), "int_u2": _f(f["int_u2"]),
                "settling_time": float(settled["settling_time"][i]), "in_band_after": float(in_band[i]),
                "rms_after_settling": float(settled["rms_after_settling"][i]),
                "max_after_settling": float(settled["max_after_settling"][i]),
                "max_abs_torque": _f(f.get("max_abs_torque")),
                "inter_event_min": ie["min"], "inter_event_median": ie["median"], "inter_event_mean": ie["mean"],
                "min_inter_event_summary": _f(f.get("min_inter_event")),
            })
        v: dict[str, Any] = {"status": s["status"], "error": s.get("error", ""), "t_reached": s["t_reached"],
                             "run_dir": str(res.run_dir) if res.run_dir else None, "followers": rows,
                             "warnings": s.get("warnings", []), "summary_mean": s.get("mean", {})}
        if cont is not None and name != "continuous":
            cs = cont.summary["followers"]
            k = metrics.k_terms(events=[r["hybrid"] for r in rows], continuous=[r["continuous"] for r in rows],
                                int_e2=[r["int_e2"] for r in rows], int_e2_continuous=[_f(c["int_e2"]) for c in cs],
                                int_u2=[r["int_u2"] for r in rows], int_u2_continuous=[_f(c["int_u2"]) for c in cs],
                                alpha=m.alpha, beta=m.beta, gamma=m.gamma)
            v["K"] = {key: val.tolist() for key, val in k.items()}
            v["K_mean"] = {key: float(np.nanmean(val)) for key, val in k.items()}
            n = min(tr.length, cont.trajectory.length)
            ct = cont.trajectory
            series = metrics.k_u_series(triggered=tr.triggered[:n], e=e[:n], u=tr.u[:n],
                                        e_continuous=ct.error(m.error)[:n], u_continuous=ct.u[:n], dt=dt,
                                        alpha=m.alpha, beta=m.beta, gamma=m.gamma)
            ku = series["K_u"]
            avg = np.nanmean(ku, axis=1) if ku.size else np.zeros(0)
            t = tr.t[:n]
            late = t >= PAPER_KU_AFTER - 1e-12
            v["K_u_series"] = {"t": t, "K_u": ku, "average": avg, **{k2: series[k2] for k2 in
                                                                     ("K_trigger", "K_track", "K_control")}}
            v["K_u_band_fraction"] = metrics.fraction_in_band(t, ku, *PAPER_KU_BAND, PAPER_KU_AFTER).tolist()
            v["K_u_band_fraction_average"] = float(metrics.fraction_in_band(t, avg, *PAPER_KU_BAND,
                                                                            PAPER_KU_AFTER)[0])
            v["K_u_late_mean"] = (np.nanmean(ku[late], axis=0).tolist() if np.any(late)
                                  else [float("nan")] * ku.shape[1])
            v["K_u_late_mean_average"] = float(np.nanmean(avg[late])) if np.any(late) else float("nan")
        if name in ("method", "non-optimal"):
            v["weights"] = _weight_claims(tr, m.settle_after)
        out["variants"][name] = v
    return out


# --------------------------------------------------------------------------------------------
# Verdicts
# --------------------------------------------------------------------------------------------


def _fmt(x: Any, nd: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not np.isfinite(x):
        return "–" if np.isnan(x) else str(x)
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 10 ** (-nd)):
        return f"{x:.{nd}g}"
    return f"{x:.{nd}f}"


def _secs(x: float) -> str:
    return "never" if x is None or not np.isfinite(x) else f"{x:.2f} s"


def _pct(x: float, nd: int = 2) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.{nd}f} %"


def verdicts(fam: dict[str, Any], band: float) -> list[dict[str, str]]:
    """The paper's claims with our measured value and a plain verdict, for one preset."""
    vs = fam["variants"]
    meth = vs["method"]
    rows_m = meth["followers"]
    out = []

    ts = [r["settling_time"] for r in rows_m]
    by2 = [np.isfinite(x) and x <= PAPER_TRACKING_WITHIN for x in ts]
    mostly = [r["in_band_after"] >= 0.9 for r in rows_m]
    verdict = ("reproduced" if all(by2) else "partly" if all(mostly) or any(by2) else "not reproduced")
    out.append({"claim": "tracking accomplished within 2 s (Fig. 2)",
                "measured": f"time to enter and stay within ±{band:g} rad: "
                            + ", ".join(f"F{r['follower']} {_secs(r['settling_time'])}" for r in rows_m)
                            + f"; time inside ±{band:g} rad after 2 s: "
                            + ", ".join(_pct(r["in_band_after"], 0) for r in rows_m)
                            + "; RMS e after 2 s: " + ", ".join(_fmt(r["rms_error_after"]) for r in rows_m) + " rad",
                "verdict": verdict})

    if "K_u_band_fraction" in meth:
        fr, fa = meth["K_u_band_fraction"], meth["K_u_band_fraction_average"]
        ok_all = all(x >= 0.95 for x in fr) and fa >= 0.95
        verdict = "reproduced" if ok_all else ("partly" if fa >= 0.95 or all(x >= 0.5 for x in fr)
                                              else "not reproduced")
        out.append({"claim": "K_u(t) inside [0.9, 1.1] after about 5 s (Fig. 6)",
                    "measured": "time in band after 5 s: " + ", ".join(f"F{i + 1} {_pct(x, 0)}" for i, x in
                                                                       enumerate(fr)) + f", average {_pct(fa, 0)}",
                    "verdict": verdict})
        la, fa_end = meth["K_u_late_mean_average"], meth["K_mean"]["K_u"]
        near = [abs(x - PAPER_KU_AVERAGE) <= 0.05 for x in (la, fa_end)]
        inband = [PAPER_KU_BAND[0] <= x <= PAPER_KU_BAND[1] for x in (la, fa_end)]
        verdict = "reproduced" if all(near) else "partly" if any(inband) else "not reproduced"
        out.append({"claim": "average K_u near 1.05 (Fig. 6)",
                    "measured": f"mean over t ≥ 5 s of the average K_u(t): {_fmt(la)}; final K_u (t = T): "
                                + ", ".join(_fmt(x) for x in meth["K"]["K_u"])
                                + f", average {_fmt(meth['K_mean']['K_u'])}",
                    "verdict": verdict})
        km = meth["K_mean"]
        ok = [PAPER_KU_BAND[0] <= km["K_track"] <= PAPER_KU_BAND[1], km["K_control"] <= 1.1]
        out.append({"claim": "K_track ≈ 1 and K_control ≤ ~1: ETC tracks and spends like continuous (Sec. IV)",
                    "measured": f"average K_trigger {_fmt(km['K_trigger'])}, K_track {_fmt(km['K_track'])}, "
                                f"K_control {_fmt(km['K_control'])} (t = T)",
                    "verdict": "reproduced" if all(ok) else "partly" if any(ok) else "not reproduced"})

    if "non-optimal" in vs:
        rows_n = vs["non-optimal"]["followers"]
        better_tr = [a["rms_transient"] < b["rms_transient"] for a, b in zip(rows_m, rows_n)]
        better_ss = [a["rms_error_after"] < b["rms_error_after"] for a, b in zip(rows_m, rows_n)]
        verdict = ("reproduced" if all(better_tr) and all(better_ss) else
                   "partly" if any(better_tr) or any(better_ss) else "not reproduced")
        out.append({"claim": "optimal: faster transient and smaller errors than non-optimal (Figs. 7–8)",
                    "measured": "RMS e on [0, 2 s] optimal/non-optimal: "
                                + ", ".join(f"F{a['follower']} {_fmt(a['rms_transient'])}/{_fmt(b['rms_transient'])}"
                                            for a, b in zip(rows_m, rows_n))
                                + "; after 2 s: "
                                + ", ".join(f"{_fmt(a['rms_error_after'])}/{_fmt(b['rms_error_after'])}"
                                            for a, b in zip(rows_m, rows_n)) + " rad",
                    "verdict": verdict})

    w = meth.get("weights", {})
    if w:
        steps = list(w.values())
        rises = all(s["W_h_rises"] for s in steps)
        late_ok = all(x <= 1.1 for s in steps for x in s["W_h_late_over_early_max"])
        out.append({"claim": "identifier weights rise, then stay bounded (Fig. 3)",
                    "measured": "; ".join(f"step {k[-1]}: ‖Ŵ_h‖ 0 → max "
                                          + ", ".join(_fmt(x, 2) for x in s["W_h_max"]) + ", late/early max "
                                          + ", ".join(_fmt(x, 2) for x in s["W_h_late_over_early_max"])
                                          for k, s in w.items()),
                    "verdict": "reproduced" if rises and late_ok else "partly" if rises or late_ok else "not reproduced"})
        dec = all(f < i for s in steps for f, i in zip(s["W_u_final"] + s["W_c_final"],
                                                        s["W_u_initial"] + s["W_c_initial"]))
        smooth = all(x <= 0.05 for s in steps for x in s["W_u_increase_fraction"] + s["W_c_increase_fraction"])
        out.append({"claim": "actor and critic weights decrease smoothly (Fig. 3)",
                    "measured": "; ".join(f"step {k[-1]}: ‖Ŵ_u‖ " + ", ".join(
                        f"{_fmt(a, 2)}→{_fmt(b, 2)}" for a, b in zip(s["W_u_initial"], s["W_u_final"]))
                        + "; ‖Ŵ_c‖ " + ", ".join(f"{_fmt(a, 2)}→{_fmt(b, 2)}" for a, b in
                                                 zip(s["W_c_initial"], s["W_c_final"])) for k, s in w.items()),
                    "verdict": "reproduced" if dec and smooth else "partly" if dec or smooth else "not reproduced"})
        near0 = all(g <= 0.05 * max(u0, 1e-12) for s in steps for g, u0 in zip(s["gap_max_after"], s["W_u_initial"]))
        out.append({"claim": "actor–critic gap near zero (Fig. 3)",
                    "measured": "; ".join(f"step {k[-1]}: gap at 0 s " + ", ".join(_fmt(x, 3) for x in s["gap_initial"])
                                          + ", max after 2 s " + ", ".join(_fmt(x, 3) for x in s["gap_max_after"])
                                          for k, s in w.items()),
                    "verdict": "reproduced" if near0 else "not reproduced"})

    diffs = [abs(r["rate"] - p["rate"]) for r, p in zip(rows_m, PAPER_TABLE_I)]
    verdict = ("reproduced" if diffs and all(d <= 0.02 for d in diffs) else
               "partly" if diffs and all(d <= 0.10 for d in diffs) else "not reproduced")
    out.append({"claim": "Table I: hybrid counts 202/282/303, rates 86.53/81.20/79.80 %",
                "measured": "hybrid counts " + "/".join(str(r["hybrid"]) for r in rows_m) + ", rates "
                            + "/".join(f"{100 * r['rate']:.2f}" for r in rows_m) + " % (static/dynamic "
                            + ", ".join(f"{r['static']}/{r['dynamic']}" for r in rows_m) + ")",
                "verdict": verdict})
    return out


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


def _md_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    cell = lambda c: str(c).replace("|", "\\|")  # noqa: E731 - a literal | would split the cell
    lines = ["| " + " | ".join(map(cell, headers)) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def table_one(fam: dict[str, Any]) -> list[dict[str, Any]]:
    """Table I rows of the method run beside the paper's, one per follower."""
    rows = []
    cont = fam["variants"].get("continuous")
    for i, r in enumerate(fam["variants"]["method"]["followers"]):
        p = PAPER_TABLE_I[i] if i < len(PAPER_TABLE_I) else None
        rows.append({"follower": r["follower"], "static": r["static"], "dynamic": r["dynamic"], "hybrid": r["hybrid"],
                     "continuous": r["continuous"],
                     "continuous_run_events": cont["followers"][i]["hybrid"] if cont else None,
                     "rate": r["rate"], "paper_static": p and p["static"], "paper_dynamic": p and p["dynamic"],
                     "paper_hybrid": p and p["hybrid"], "paper_continuous": p and p["continuous"],
                     "paper_rate": p and p["rate"]})
    return rows


def _table_one_md(fam: dict[str, Any]) -> str:
    rows = [(f"Follower {r['follower']}", r["static"], r["dynamic"], r["hybrid"], r["continuous"], _pct(r["rate"]),
             "/".join(str(r[k]) if r[k] is not None else "–" for k in ("paper_static", "paper_dynamic", "paper_hybrid")),
             _pct(r["paper_rate"]) if r["paper_rate"] is not None else "–",
             f"{100 * (r['rate'] - r['paper_rate']):+.2f} pp" if r["paper_rate"] is not None else "–")
            for r in table_one(fam)]
    return _md_table(("No.", "Static", "Dynamic", "Hybrid", "Continuous", "Rate", "paper S/D/H", "paper rate",
                      "ours − paper"), rows)


def _interpretation_md(families: dict[str, dict], configs: dict[str, RunConfig]) -> str:
    names = list(configs)
    rows = []
    for section, key in INTERPRETATION_FIELDS:
        vals = [getattr(getattr(configs[p], section), key) for p in names]
        vals = [("[" + ", ".join(f"{x:g}" for x in v) + "]") if isinstance(v, tuple) else v for v in vals]
        rows.append((f"`{section}.{key}`", *(f"`{v}`" for v in vals)))
    return _md_table(("setting", *names), rows)


def write_report(out_dir: Path, families: dict[str, dict], configs: dict[str, RunConfig], figures: dict[str, dict],
                 command: str, versions: dict[str, str], tradeoff_png: Path | None) -> Path:
    """``report.md``: every table and figure, each claim with measured value and verdict."""
    first = next(iter(configs.values()))
    seed = first.sim.seed
    rel = lambda p: os.path.relpath(p, out_dir)  # noqa: E731
    L: list[str] = []
    L.append("# Reproduction of the paper's Section IV on MuJoCo arms\n")
    L.append(f"Seed **{seed}**, duration {first.sim.duration:g} s, control period {first.sim.control_dt:g} s "
             f"({first.sim.n_steps} periods = the \"continuous counts\"), presets: {', '.join(configs)}.\n")
    L.append("Regenerate with:\n\n```bash\n" + command + "\n```\n")
    L.append("The same seed, initial state, stochastic disturbances and faults are used for every run "
             "(one Generator from the seed, identical draws per run). Errors e_i are "
             f"`metrics.error = {first.metrics.error!r}` (y: e = y_i − y_r). The tracking band for "
             f"'enter and stay' is ±{first.metrics.band:g} rad (`metrics.band`, the default). K terms: "
             f"α, β, γ = {first.metrics.alpha:g}, {first.metrics.beta:g}, {first.metrics.gamma:g}.\n")

    L.append("## Verdicts at a glance\n")
    vrows = []
    for p, fam in families.items():
        for v in verdicts(fam, configs[p].metrics.band):
            vrows.append((p, v["claim"], v["measured"], f"**{v['verdict']}**"))
    L.append(_md_table(("preset", "paper's claim", "ours (measured)", "verdict"), vrows) + "\n")
    L.append("Verdict rules (`CRITERIA` in etc_mujoco/experiments.py; the same for every preset):\n")
    L += [f"- *{k}*: {v}" for k, v in CRITERIA.items()]
    L.append("")

    L.append("## Table I: triggering counts (method = optimal + hybrid ETC)\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        L.append(_table_one_md(fam) + "\n")
        cont = fam["variants"].get("continuous")
        if cont:
            L.append("The continuous benchmark run updated " + ", ".join(str(r["hybrid"]) for r in cont["followers"])
                     + " times (one per period).\n")

    L.append("## K_u: benchmark-normalised index (against the continuous run of the same preset)\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        rows = []
        for name, v in fam["variants"].items():
            if "K" not in v:
                continue
            for i, r in enumerate(v["followers"]):
                rows.append((name, f"F{r['follower']}", _fmt(v["K"]["K_trigger"][i]), _fmt(v["K"]["K_track"][i]),
                             _fmt(v["K"]["K_control"][i]), f"**{_fmt(v['K']['K_u'][i])}**",
                             _fmt(v["K_u_late_mean"][i]), _pct(v["K_u_band_fraction"][i], 0)))
            km = v["K_mean"]
            rows.append((name, "average", _fmt(km["K_trigger"]), _fmt(km["K_track"]), _fmt(km["K_control"]),
                         f"**{_fmt(km['K_u'])}**", _fmt(v["K_u_late_mean_average"]),
                         _pct(v["K_u_band_fraction_average"], 0)))
        L.append(_md_table(("variant", "follower", "K_trigger", "K_track", "K_control", "K_u (t = T)",
                            "mean K_u(t), t ≥ 5 s", "time in [0.9, 1.1], t ≥ 5 s"), rows) + "\n")
        L.append("For the `non-optimal` variant the benchmark is still the *optimal* continuous run, so its "
                 "K_track also carries the optimal-vs-non-optimal difference.\n")

    L.append("## Tracking (enter-and-stay band, RMS / max error), optimal vs non-optimal and ablations\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        rows = []
        for name, v in fam["variants"].items():
            for r in v["followers"]:
                rows.append((name, f"F{r['follower']}", _secs(r["settling_time"]).removesuffix(" s"),
                             _pct(r["in_band_after"], 0),
                             _fmt(r["rms_after_settling"]),
                             _fmt(r["max_after_settling"]), _fmt(r["rms_transient"]), _fmt(r["rms_error_after"]),
                             _fmt(r["max_error_after"]), _fmt(r["max_abs_torque"], 1)))
        L.append(_md_table(("variant", "follower", f"t in ±{configs[p].metrics.band:g} rad [s]",
                            "time in band after 2 s", "RMS e after it",
                            "max |e| after it", "RMS e, 0–2 s", "RMS e after 2 s", "max |e| after 2 s",
                            "max |torque| [N·m]"), rows) + "\n")

    L.append("## Inter-event times and ETC savings\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        rows = []
        for name, v in fam["variants"].items():
            for r in v["followers"]:
                rows.append((name, f"F{r['follower']}", r["static"], r["dynamic"], r["hybrid"], _pct(r["rate"]),
                             _fmt(r["inter_event_min"]), _fmt(r["inter_event_median"]), _fmt(r["inter_event_mean"])))
        L.append(_md_table(("variant", "follower", "static", "dynamic", "events", "savings (rate)",
                            "min Δt [s]", "median Δt [s]", "mean Δt [s]"), rows) + "\n")
        L.append("A minimum inter-event time of one control period (0.01 s) is the smallest the sampled "
                 "implementation can show; it is not evidence of Zeno behaviour either way.\n")

    L.append("## Experiment set summary\n")
    rows = []
    for p, fam in families.items():
        for name, v in fam["variants"].items():
            km = v.get("K_mean", {})
            rows.append((p, name, next(x.label for x in VARIANTS if x.name == name), v["status"],
                         _pct(float(np.mean([r["rate"] for r in v["followers"]]))),
                         _fmt(float(np.mean([r["rms_error_after"] for r in v["followers"]]))),
                         _fmt(km.get("K_u")), f"`{rel(v['run_dir'])}`" if v["run_dir"] else "–"))
    L.append(_md_table(("preset", "variant", "what", "status", "mean savings", "mean RMS e after 2 s [rad]",
                        "mean K_u (t = T)", "run directory"), rows) + "\n")

    L.append("## Figures\n")
    captions = {
        "fig2": "Fig. 2 — tracking of the leader by the three followers (method)",
        "fig3": "Fig. 3 — actor, critic, identifier weight norms and the actor–critic gap (method)",
        "fig4": "Fig. 4 — control signals under the hybrid ETC (method)",
        "fig5": "Fig. 5 — inter-event intervals per follower, static and dynamic regimes (method)",
        "fig5b": "Inter-event time histogram (method)",
        "fig6": "Fig. 6 — K_u(t) per follower and averaged, with the 0.9–1.1 band",
        "fig7": "Fig. 7 — tracking: optimal vs non-optimal",
        "fig8": "Fig. 8 — tracking errors: optimal vs non-optimal",
    }
    for p, figs in figures.items():
        L.append(f"### preset `{p}`\n")
        for key, path in figs.items():
            L.append(f"**{captions.get(key, key)}**\n\n![{key} {p}]({rel(path)})\n")
    if tradeoff_png is not None:
        L.append("### Trade-off across the experiment set and presets\n")
        L.append(f"![trade-off]({rel(tradeoff_png)})\n")

    L.append("## Interpretation choices in force\n")
    L.append("Everything the paper leaves open (PAPER_NOTES) and the values each preset runs with:\n")
    L.append(_interpretation_md(families, configs) + "\n")
    for p, fam in families.items():
        w = fam["variants"]["method"].get("warnings", [])
        if w:
            L.append(f"Warnings of preset `{p}`:\n")
            L += [f"- {x}" for x in w]
            L.append("")

    L.append("## Notes on the paper\n")
    L.append("- The published parameters break the paper's own conditions: φ_c = 15 > φ_u = 13 (needs "
             "φ_u > φ_c > φ_u/2) and ϱ̄ = 3 < λ*/(1 − ϱ) ≈ 4.44. The `paper` preset runs them as published "
             "(warnings above).")
    ku_needed = (PAPER_KU_AVERAGE - 0.3 * PAPER_MEAN_RATE)
    L.append(f"- Table I's mean saving is {100 * PAPER_MEAN_RATE:.2f} %, i.e. K_trigger ≈ {PAPER_MEAN_RATE:.3f}. "
             f"With K_track = K_control = 1 (ETC as good as continuous), K_u = 0.3·{PAPER_MEAN_RATE:.3f} + 0.7 = "
             f"{0.3 * PAPER_MEAN_RATE + 0.7:.3f}, not 1.05; an average of 1.05 needs 0.6 K_track + 0.1 K_control "
             f"≈ {ku_needed:.3f}, e.g. K_track = K_control ≈ {ku_needed / 0.7:.2f} — ETC ~{100 * (ku_needed / 0.7 - 1):.0f} % "
             "*worse* than continuous in ∫e² and ∫u². The text also says K_trigger 'converges close to 1', "
             "which Table I's rates (≈ 0.8) contradict.")
    L.append("- 'K_u ≈ 1 means good' mixes a quantity that is better when high (K_trigger) with two that "
             "are better when low (K_track, K_control): an ETC that saves nothing but tracks 50 % better "
             "(K = 0, 0.5, 0.5) scores 0.35, one that saves everything and tracks 2× worse (1, 2, 1) scores 1.6.")
    L.append("- The actor and critic laws (eqs. 12–13) contain no error term, so their decay is open-loop "
             "(a linear ODE in the weights driven only by ‖Q_J‖²), and zero initial weights stay zero: the "
             "paper's decaying-weights figure implies non-zero initial weights it does not state.")
    L.append("- The chirp leader needs up to ~190 rad/s² (≈ 2,000 N·m on a 10.5 kg·m² arm) by 15 s; with the "
             "published ζ = 1.2 on torque any reading tracks poorly (PAPER_NOTES feasibility).\n")

    L.append("## Versions\n")
    L.append(_md_table(("package", "version"), sorted(versions.items())) + "\n")
    path = out_dir / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path


# --------------------------------------------------------------------------------------------
# reproduce
# --------------------------------------------------------------------------------------------


def _jsonable_family(fam: dict[str, Any]) -> dict[str, Any]:
    """The family results without the K_u(t) arrays (results.json stays small)."""
    out = {"preset": fam["preset"], "variants": {}}
    for name, v in fam["variants"].items():
        out["variants"][name] = {k: val for k, val in v.items() if k != "K_u_series"}
    return out


def draw_family(fam: dict[str, Any], runs: dict[str, Any], fig_dir: Path) -> dict[str, Path]:
    """The paper's Figs. 2–8 (and the inter-event histogram) for one preset."""
    from . import figures

    p = fam["preset"]
    meth = runs["method"]
    tr = meth.trajectory
    cfg = meth.config
    jt = str(meth.summary.get("joint_type", "hinge"))  # units follow the joint: rad and N·m, or m and N
    y_unit = {"hinge": "rad", "slide": "m"}.get(jt, "rad or m")
    force = {"hinge": "N·m", "slide": "N"}.get(jt, "N·m or N")
    u_unit = (f"{y_unit}/s² (u = force / nominal inertia)" if cfg.controller.input_gain == "inertia" else force)
    tag = f"preset '{p}', seed {cfg.sim.seed}"
    out = {
        "fig2": figures.tracking(tr, fig_dir / f"fig2_tracking_{p}.png", unit=y_unit,
                                 title=f"Fig. 2: leader tracking, optimal + hybrid ETC ({tag})"),
        "fig3": figures.weights(tr, fig_dir / f"fig3_weights_{p}.png",
                                title=f"Fig. 3: NN weight norms, optimal + hybrid ETC ({tag})"),
        "fig4": figures.control_signals(tr, fig_dir / f"fig4_control_{p}.png", unit=u_unit,
                                        title=f"Fig. 4: control signals under hybrid ETC ({tag})"),
        "fig5": figures.inter_event_intervals(tr, fig_dir / f"fig5_intervals_{p}.png",
                                              title=f"Fig. 5: inter-event intervals by regime ({tag})"),
        "fig5b": figures.inter_event_histogram([f.get("event_times", []) for f in meth.summary["followers"]],
                                               fig_dir / f"fig5b_interval_hist_{p}.png",
                                               title=f"Inter-event times, optimal + hybrid ETC ({tag})",
                                               control_dt=cfg.sim.control_dt),
    }
    v = fam["variants"]["method"]
    if "K_u_series" in v:
        s = v["K_u_series"]
        out["fig6"] = figures.k_u(s["t"], s["K_u"], fig_dir / f"fig6_ku_{p}.png",
                                  title=f"Fig. 6: time-varying $K_u$ vs continuous benchmark ({tag})",
                                  band=PAPER_KU_BAND, band_after=PAPER_KU_AFTER, paper_average=PAPER_KU_AVERAGE)
    if "non-optimal" in runs:
        no = runs["non-optimal"].trajectory
        labels = ("optimal (actor–critic) + ETC", "non-optimal + ETC")
        out["fig7"] = figures.compare_tracking(tr, no, fig_dir / f"fig7_tracking_opt_vs_nonopt_{p}.png",
                                               labels=labels, unit=y_unit,
                                               title=f"Fig. 7: tracking, optimal vs non-optimal ({tag})")
        out["fig8"] = figures.compare_errors(tr.t, tr.error(cfg.metrics.error), no.t, no.error(cfg.metrics.error),
                                             fig_dir / f"fig8_errors_opt_vs_nonopt_{p}.png", labels=labels, unit=y_unit,
                                             title=f"Fig. 8: tracking errors, optimal vs non-optimal ({tag})")
    return out


def tradeoff_points(families: dict[str, dict]) -> list[dict[str, Any]]:
    pts = []
    for p, fam in families.items():
        for name, v in fam["variants"].items():
            pts.append({"group": f"preset {p}", "label": f"{p}:{name}",
                        "rms": float(np.mean([r["rms_error_after"] for r in v["followers"]])),
                        "rate": float(np.mean([r["rate"] for r in v["followers"]]))})
    return pts


@dataclass
class ReproduceResult:
    out_dir: Path
    report: Path
    families: dict[str, dict]
    runs: dict[str, dict[str, Any]]
    figures: dict[str, dict[str, Path]]


def reproduce(configs: dict[str, RunConfig], *, parent: Path | None = None, workers: int | None = None,
              command: str = "etc-mujoco reproduce", progress: bool = True) -> ReproduceResult:
    """Run the experiment set for every preset in ``configs`` (preset name → base config).

    Writes ``<parent>/<stamp>-reproduce-s<seed>/`` with ``runs/``, ``figures/``, ``results.json``,
    ``table1.csv`` and ``report.md``; returns the paths and the analysed numbers.
    """
    from . import figures, sim

    if not configs:
        raise ConfigError("reproduce needs at least one preset")
    seeds = {c.sim.seed for c in configs.values()}
    if len(seeds) != 1:
        raise ConfigError(f"all presets must share one seed, got {sorted(seeds)}")
    seed = seeds.pop()
    jobs, keys = [], []
    for p, base in configs.items():
        for v in VARIANTS:
            jobs.append(variant_config(base, v))
            keys.append((p, v.name))
    parent = Path(parent) if parent is not None else ROOT / "logs"
    out_dir = sim.new_run_dir(parent, f"reproduce-s{seed}")
    runs_dir = out_dir / "runs"
    runs_dir.mkdir()
    job_args = [(cfg, runs_dir, f"{p}-{name}") for cfg, (p, name) in zip(jobs, keys)]
    results = pool_map(_run_job, job_args, workers or default_workers(), "reproduce", progress=progress)
    runs: dict[str, dict[str, Any]] = {p: {} for p in configs}
    for (p, name), res in zip(keys, results):
        runs[p][name] = res
    families = {p: analyse_family(runs[p]) for p in configs}
    fig_dir = out_dir / "figures"
    figs = {p: draw_family(families[p], runs[p], fig_dir) for p in configs}
    trade = figures.tradeoff(tradeoff_points(families), fig_dir / "fig9_tradeoff.png",
                             title=f"Event savings vs RMS tracking error after 2 s, experiment set (seed {seed})",
                             paper_rate=PAPER_MEAN_RATE)
    versions = sim.versions()
    sim.write_json_atomic(out_dir / "results.json", {
        "seed": seed, "command": command, "versions": versions, "criteria": CRITERIA,
        "paper_table_i": list(PAPER_TABLE_I),
        "families": {p: _jsonable_family(f) for p, f in families.items()},
        "table_i": {p: table_one(f) for p, f in families.items()},
        "verdicts": {p: verdicts(f, configs[p].metrics.band) for p, f in families.items()},
    })
    with open(out_dir / "table1.csv", "w", newline="") as fh:
        rows = [{"preset": p, **r} for p, f in families.items() for r in table_one(f)]
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for p, fam in families.items():  # K_u(t) as CSV, one per preset
        s = fam["variants"]["method"].get("K_u_series")
        if s is not None:
            n = s["K_u"].shape[1]
            cols = np.column_stack([s["t"], s["K_u"], s["average"], s["K_trigger"], s["K_track"], s["K_control"]])
            header = ",".join(["t"] + [f"K_u_{i + 1}" for i in range(n)] + ["K_u_average"]
                              + [f"{k}_{i + 1}" for k in ("K_trigger", "K_track", "K_control") for i in range(n)])
            np.savetxt(out_dir / f"ku_series_{p}.csv", cols, delimiter=",", header=header, comments="", fmt="%.6g")
    report = write_report(out_dir, families, configs, figs, command, versions, trade)
    return ReproduceResult(out_dir=out_dir, report=report, families=families, runs=runs, figures=figs)


def _command_line(args: argparse.Namespace, presets: Sequence[str], seed: int | None = None) -> str:
    """The command that regenerates the report: the one typed, when this process is that command
    (every scenario flag kept); else rebuilt from ``args`` with the seed that was really used."""
    if sys.argv[1:2] == ["reproduce"]:
        return shlex.join(["etc-mujoco", *sys.argv[1:]])
    used = args.seed if args.seed is not None else seed if seed is not None else 0
    parts = ["etc-mujoco", "reproduce", "--seed", str(used), "--presets", ",".join(presets)]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    if args.no_noise:
        parts.append("--no-noise")
    if args.config:
        parts += ["--config", str(args.config)]
    if args.physics_dt is not None:
        parts += ["--physics-dt", f"{args.physics_dt:g}"]
    for s in args.set:
        parts += ["--set", s]
    return " ".join(shlex.quote(p) for p in parts)


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .cli import config_from_args

    if args.presets:
        presets = [p.strip() for p in args.presets.split(",") if p.strip()]
    elif args.controller:
        presets = [args.controller]
    else:
        presets = list(DEFAULT_PRESETS)
    configs = {}
    for p in presets:
        cfg = config_from_args(argparse.Namespace(**{**vars(args), "controller": p}))
        if not args.record:
            cfg = cfg.with_overrides({"record.mcap": False, "record.rerun": False})
        configs[cfg.controller.preset] = cfg
    res = reproduce(configs, parent=args.out, workers=args.workers, command=_command_line(args, presets, seed=cfg.sim.seed),
                    progress=not args.quiet)
    print(f"reproduction directory: {res.out_dir}")
    print(f"report: {res.report}")
    for p, fam in res.families.items():
        print(f"\nTable I, preset {p!r} (ours | paper):")
        print(f"{'follower':>8} {'static':>7} {'dynamic':>8} {'hybrid':>7} {'cont.':>6} {'rate %':>7} | "
              f"{'static':>6} {'dyn.':>5} {'hybrid':>6} {'rate %':>7}")
        for r in table_one(fam):
            pr = "" if r["paper_rate"] is None else (f"{r['paper_static']:>6} {r['paper_dynamic']:>5} "
                                                     f"{r['paper_hybrid']:>6} {100 * r['paper_rate']:7.2f}")
            print(f"{r['follower']:>8} {r['static']:>7} {r['dynamic']:>8} {r['hybrid']:>7} {r['continuous']:>6} "
                  f"{100 * r['rate']:7.2f} | {pr}")
        km = fam["variants"]["method"].get("K_mean")
        if km:
            print(f"K_u (t = T, average): {km['K_u']:.3f}  (K_trigger {km['K_trigger']:.3f}, "
                  f"K_track {km['K_track']:.3f}, K_control {km['K_control']:.3f})")
        for v in verdicts(fam, configs[p].metrics.band):
            print(f"  [{v['verdict']}] {v['claim']}")
    bad = [(p, n) for p, fam in res.families.items() for n, v in fam["variants"].items() if v["status"] != "ok"]
    for p, n in bad:
        print(f"warning: run {p}:{n} ended with status {res.families[p]['variants'][n]['status']}: "
              f"{res.families[p]['variants'][n]['error']}", file=sys.stderr)
    return 0


# --------------------------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------------------------

#: Default grid (3·3·2·3·3 = 162 runs). zeta = one gain for both backstepping steps.
DEFAULT_GRID: dict[str, list[Any]] = {
    "controller.lam": [5.2, 15.0, 40.0],
    "controller.rho": [0.1, 0.28, 0.6],
    "controller.lam_star": [3.2, 10.0],
    "controller.H_g": [6.0, 30.0, 100.0],
    "controller.zeta": [1.2, 5.0, 15.0],
}
#: The paper's published values of the swept parameters.
PAPER_POINT = {"controller.lam": 5.2, "controller.rho": 0.28, "controller.lam_star": 3.2, "controller.H_g": 6.0,
               "controller.zeta": 1.2}


def parse_grid(items: Sequence[str], *, replace: bool = False) -> dict[str, list[Any]]:
    """``["lam=[1,2]", "controller.zeta=[5.0]"]`` → the grid; a key without a section is ``controller.``.

    Each value is a TOML list (a scalar is a one-value axis). Axes given replace the default ones;
    with ``replace`` only the given axes are swept.
    """
    grid: dict[str, list[Any]] = {} if replace else {k: list(v) for k, v in DEFAULT_GRID.items()}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--grid expects KEY=[v1, v2, ...], got {item!r}")
        if "." not in key:
            key = f"controller.{key}"
        value = config_mod.parse_value(text.strip())
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ConfigError(f"--grid {key} needs at least one value, got {text!r}")
        grid[key] = values
    if not grid:
        raise ConfigError("the sweep grid is empty")
    return grid


def grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _sweep_job(job: tuple[int, RunConfig, dict[str, Any], str]) -> dict[str, Any]:
    """Worker: simulate one grid point in memory; a bad point gives status 'failed', not a crash."""
    from . import sim

    idx, cfg, point, kind = job
    row: dict[str, Any] = {"index": idx, "kind": kind, **point}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = sim.simulate(cfg)
    except (EtcError, ConfigError) as exc:
        return {**row, "status": "failed", "error": str(exc)}
    if res.status == "interrupted":  # Ctrl-C in this process: stop the sweep, report nothing half-done
        raise KeyboardInterrupt
    f = res.summary["followers"]
    row.update({
        "status": res.summary["status"], "error": res.summary.get("error", ""),
        "rate_mean": float(np.mean([x["rate"] for x in f])),
        "rms_mean": float(np.mean([_f(x["rms_error_after"]) for x in f])),
        "events_mean": float(np.mean([x["events"] for x in f])),
        "max_abs_torque_mean": float(np.mean([_f(x.get("max_abs_torque")) for x in f])),
    })
    for i, x in enumerate(f):
        row[f"events_{i + 1}"] = x["events"]
        row[f"rate_{i + 1}"] = x["rate"]
        row[f"rms_{i + 1}"] = _f(x["rms_error_after"])
    if row["status"] != "ok":  # a diverged run has no comparable RMS
        row["rms_mean"] = float("nan")
    return row


def sweep(base: RunConfig, grid: dict[str, list[Any]], *, parent: Path | None = None, workers: int | None = None,
          progress: bool = True, plot: bool = True, reference: RunConfig | None = None) -> tuple[Path, list[dict]]:
    """Run every grid point on ``base`` (and ``reference``, the paper preset as published); write
    ``sweep.csv`` and ``pareto.png`` into a new directory. Returns (directory, rows)."""
    from . import sim

    points = grid_points(grid)
    jobs = []
    for i, pt in enumerate(points):
        try:
            cfg = base.with_overrides(pt)
        except ConfigError as exc:
            raise ConfigError(f"grid point {pt}: {exc}") from None
        jobs.append((i, cfg, pt, "grid"))
    if reference is not None:
        jobs.append((len(points), reference, {k: _config_value(reference, k) for k in grid}, "paper-preset"))
    parent = Path(parent) if parent is not None else ROOT / "logs"
    out_dir = sim.new_run_dir(parent, f"sweep-{base.controller.preset}-s{base.sim.seed}")
    (out_dir / "base_config.toml").write_text(base.to_toml())
    sim.write_json_atomic(out_dir / "grid.json", grid)
    rows = pool_map(_sweep_job, jobs, workers or default_workers(), "sweep", progress=progress)
    grid_rows = [r for r in rows if r["kind"] == "grid"]
    on = metrics.pareto_front([r.get("rms_mean", np.nan) for r in grid_rows],
                              [r.get("rate_mean", np.nan) for r in grid_rows])
    for r, flag in zip(grid_rows, on):
        r["pareto"] = bool(flag)
    for r in rows:
        r.setdefault("pareto", False)
        # every published value in force: the grid's where it varies them, the base preset's elsewhere
        r["paper_values"] = r["kind"] == "grid" and all(
            np.allclose(np.asarray(r[k] if k in r else _config_value(base, k), float), v)
            for k, v in PAPER_POINT.items())
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(out_dir / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()})
    if plot:
        from . import figures

        pts = [{"rms": r["rms_mean"], "rate": r["rate_mean"], "group": "grid run", "label": ""}
               for r in grid_rows if r["status"] == "ok"]
        front = [{"rms": r["rms_mean"], "rate": r["rate_mean"]} for r in grid_rows if r["pareto"]]
        hl = []
        for r in rows:
            if r["status"] != "ok":
                continue
            if r["kind"] == "paper-preset":
                hl.append({"rms": r["rms_mean"], "rate": r["rate_mean"], "label": "paper preset, as published"})
            elif r["paper_values"]:
                hl.append({"rms": r["rms_mean"], "rate": r["rate_mean"],
                           "label": f"published λ, ϱ, λ*, H_g, ζ on '{base.controller.preset}'"})
        figures.tradeoff(pts, out_dir / "pareto.png", front=front, highlight=hl, paper_rate=PAPER_MEAN_RATE,
                         title=f"Sweep on preset '{base.controller.preset}': savings vs RMS error after "
                               f"{base.metrics.settle_after:g} s ({len(grid_rows)} runs, seed {base.sim.seed})")
    return out_dir, rows


def _config_value(cfg: RunConfig, key: str) -> Any:
    section, _, name = key.partition(".")
    v = getattr(getattr(cfg, section), name)
    return list(v) if isinstance(v, tuple) else v


def cmd_sweep(args: argparse.Namespace) -> int:
    from .cli import config_from_args

    base = config_from_args(args)
    grid = parse_grid(args.grid, replace=args.replace_grid)
    n = int(np.prod([len(v) for v in grid.values()]))
    if n > args.max_runs:
        raise ConfigError(f"the grid has {n} points, more than --max-runs {args.max_runs}; shrink it or raise the limit")
    reference = None if args.no_reference else config_mod.load(
        preset="paper", overrides={"sim.seed": base.sim.seed, "sim.duration": base.sim.duration,
                                   "disturbance.noise": base.disturbance.noise})
    out_dir, rows = sweep(base, grid, parent=args.out, workers=args.workers, progress=not args.quiet,
                          plot=not args.no_plot, reference=reference)
    keys = list(grid)
    front = sorted((r for r in rows if r.get("pareto")), key=lambda r: r["rms_mean"])
    print(f"sweep directory: {out_dir}  ({len(rows)} runs; {sum(r['status'] != 'ok' for r in rows)} not ok)")
    print(f"Pareto front (max savings, min RMS e after {base.metrics.settle_after:g} s), {len(front)} runs:")
    head = " ".join(f"{k.split('.')[-1]:>9}" for k in keys)
    print(f"{head} {'savings %':>10} {'RMS e':>8} {'events':>7}")
    for r in front:
        cells = " ".join(f"{_fmt(r[k][0] if isinstance(r[k], list) else r[k], 2):>9}" for k in keys)
        print(f"{cells} {100 * r['rate_mean']:10.2f} {r['rms_mean']:8.4f} {r['events_mean']:7.1f}")
    for r in rows:
        if r["kind"] == "paper-preset" and r["status"] == "ok":
            print(f"paper preset as published: savings {100 * r['rate_mean']:.2f} %, RMS e {r['rms_mean']:.4f}"
                  f" (paper: mean savings {100 * PAPER_MEAN_RATE:.2f} %, no RMS published)")
    return 0


# --------------------------------------------------------------------------------------------
# CLI registration (called by cli._extend_parser)
# --------------------------------------------------------------------------------------------


def add_commands(subparsers, register: Callable[[str, Callable[[argparse.Namespace], int]], None],
                 add_scenario_args: Callable[[argparse.ArgumentParser], None]) -> None:
    r = subparsers.add_parser("reproduce", help="run the paper's experiment set and write report.md")
    add_scenario_args(r)
    r.add_argument("--presets", help=f"comma-separated controller presets (default {','.join(DEFAULT_PRESETS)}; "
                                     "--controller X alone means just X)")
    r.add_argument("--out", type=Path, help="parent folder of the reproduction directory (default: logs/)")
    r.add_argument("--workers", type=int, default=default_workers(), help="parallel runs (default: all cores)")
    r.add_argument("--record", action="store_true", help="also write run.mcap and run.rrd for every run")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    register("reproduce", cmd_reproduce)

    s = subparsers.add_parser("sweep", help="grid over ETC parameters and gains; Pareto front of savings vs error")
    add_scenario_args(s)
    s.set_defaults(controller="tuned")
    s.add_argument("--grid", action="append", default=[], metavar="KEY=[V1,V2,...]",
                   help="sweep axis (replaces the default axis of that key; KEY without a section is "
                        "controller.KEY), repeatable. Default: " + "; ".join(
                            f"{k.split('.')[-1]}={v}" for k, v in DEFAULT_GRID.items()))
    s.add_argument("--replace-grid", action="store_true", help="sweep only the --grid axes")
    s.add_argument("--max-runs", type=int, default=1000, help="refuse grids larger than this (default 1000)")
    s.add_argument("--out", type=Path, help="parent folder of the sweep directory (default: logs/)")
    s.add_argument("--workers", type=int, default=default_workers(), help="parallel runs (default: all cores)")
    s.add_argument("--no-plot", action="store_true", help="write the CSV only")
    s.add_argument("--no-reference", action="store_true", help="skip the extra run of the paper preset as published")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    register("sweep", cmd_sweep)


__all__ = ["VARIANTS", "Variant", "PAPER_TABLE_I", "reproduce", "sweep", "analyse_family", "verdicts", "table_one",
           "parse_grid", "grid_points", "add_commands"]
