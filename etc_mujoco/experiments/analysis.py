"""Every metric of one preset's experiment set, from the runs' summaries and trajectories."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import MetricsConfig, RunConfig
from ..problem import metrics
from ..records import joint_units
from ..sim.identifier_target import approximation_error
from .claims import PAPER_KU_AFTER, PAPER_KU_BAND, PAPER_TABLE_I


def nan_if_none(x: Any) -> float:
    """A float, NaN for None (summary.json writes NaN as null)."""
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
            "W_h_initial": wh[0].tolist(),
            "W_h_max": wh.max(axis=0).tolist(),
            "W_h_final": wh[-1].tolist(),
            "W_h_rises": bool(np.all(wh.max(axis=0) > wh[0] + 1e-9)),
            "W_h_late_over_early_max": (wh[cut:].max(axis=0) / np.maximum(wh[:cut].max(axis=0), 1e-300)).tolist(),
            "W_u_initial": wu[0].tolist(),
            "W_u_final": wu[-1].tolist(),
            "W_c_initial": wc[0].tolist(),
            "W_c_final": wc[-1].tolist(),
            "W_u_increase_fraction": (np.diff(wu, axis=0) > 1e-12).mean(axis=0).tolist(),
            "W_c_increase_fraction": (np.diff(wc, axis=0) > 1e-12).mean(axis=0).tolist(),
            "gap_initial": gap[0].tolist(),
            "gap_max_after": (gap[t >= settle_after].max(axis=0) if np.any(t >= settle_after) else gap[-1]).tolist(),
        }
    return out


def _follower_rows(res: Any, m: MetricsConfig) -> list[dict[str, Any]]:
    """One row per follower of a run: the summary's counts and integrals, the trajectory's settling."""
    s, tr = res.summary, res.trajectory
    e = tr.error(m.error)
    settled = metrics.errors_after_settling(tr.t, e, m.band)
    in_band = metrics.fraction_in_band(tr.t, e, -m.band, m.band, m.settle_after)
    sel0 = tr.t < m.settle_after - 1e-12
    transient = np.sqrt(np.mean(e[sel0] ** 2, axis=0)) if np.any(sel0) else np.full(e.shape[1], np.nan)
    rows = []
    for i, f in enumerate(s["followers"]):
        ie = metrics.inter_event_stats(f.get("event_times", []))
        rows.append(
            {
                "follower": f["follower"],
                "static": int(f["static_events"]),
                "dynamic": int(f["dynamic_events"]),
                "hybrid": int(f["events"]),
                "continuous": int(f["continuous_count"]),
                "rate": nan_if_none(f["rate"]),
                "values_sent": int(f["values_sent"]),
                "value_rate": nan_if_none(f["value_rate"]),
                "rms_error_after": nan_if_none(f["rms_error_after"]),
                "max_error_after": nan_if_none(f["max_error_after"]),
                "rms_transient": float(transient[i]),
                "int_e2": nan_if_none(f["int_e2"]),
                "int_u2": nan_if_none(f["int_u2"]),
                "settling_time": float(settled["settling_time"][i]),
                "in_band_after": float(in_band[i]),
                "rms_after_settling": float(settled["rms_after_settling"][i]),
                "max_after_settling": float(settled["max_after_settling"][i]),
                "max_abs_torque": nan_if_none(f.get("max_abs_torque")),
                "inter_event_min": ie["min"],
                "inter_event_median": ie["median"],
                "inter_event_mean": ie["mean"],
                "min_inter_event_summary": nan_if_none(f.get("min_inter_event")),
            }
        )
    return rows


def _k_against_continuous(
    res: Any, cont: Any, rows: list[dict[str, Any]], m: MetricsConfig, dt: float
) -> dict[str, Any]:
    """K terms at t = T and K_u(t) of one ETC run against the preset's continuous run."""
    tr = res.trajectory
    e = tr.error(m.error)
    cs = cont.summary["followers"]
    k = metrics.k_terms(
        events=[r["hybrid"] for r in rows],
        continuous=[r["continuous"] for r in rows],
        int_e2=[r["int_e2"] for r in rows],
        int_e2_continuous=[nan_if_none(c["int_e2"]) for c in cs],
        int_u2=[r["int_u2"] for r in rows],
        int_u2_continuous=[nan_if_none(c["int_u2"]) for c in cs],
        alpha=m.alpha,
        beta=m.beta,
        gamma=m.gamma,
    )
    v: dict[str, Any] = {
        "K": {key: val.tolist() for key, val in k.items()},
        "K_mean": {key: float(np.nanmean(val)) for key, val in k.items()},
    }
    n = min(tr.length, cont.trajectory.length)
    ct = cont.trajectory
    series = metrics.k_u_series(
        triggered=tr.triggered[:n],
        e=e[:n],
        u=tr.u[:n],
        e_continuous=ct.error(m.error)[:n],
        u_continuous=ct.u[:n],
        dt=dt,
        alpha=m.alpha,
        beta=m.beta,
        gamma=m.gamma,
    )
    ku = series["K_u"]
    avg = np.nanmean(ku, axis=1) if ku.size else np.zeros(0)
    t = tr.t[:n]
    late = t >= PAPER_KU_AFTER - 1e-12
    v["K_u_series"] = {
        "t": t,
        "K_u": ku,
        "average": avg,
        **{name: series[name] for name in ("K_trigger", "K_track", "K_control")},
    }
    v["K_u_band_fraction"] = metrics.fraction_in_band(t, ku, *PAPER_KU_BAND, PAPER_KU_AFTER).tolist()
    v["K_u_band_fraction_average"] = float(metrics.fraction_in_band(t, avg, *PAPER_KU_BAND, PAPER_KU_AFTER)[0])
    v["K_u_late_mean"] = np.nanmean(ku[late], axis=0).tolist() if np.any(late) else [float("nan")] * ku.shape[1]
    v["K_u_late_mean_average"] = float(np.nanmean(avg[late])) if np.any(late) else float("nan")
    return v


def analyse_family(runs: dict[str, Any]) -> dict[str, Any]:
    """Every metric of one preset's experiment set. ``runs`` maps variant name → RunResult.

    Counts, rates, ∫e², ∫u², RMS after ``settle_after`` come from the runs' summaries (so the
    tables equal summary.json); settling, inter-event statistics and K_u(t) from the
    trajectories. K terms of each ETC variant are against the ``continuous`` run.
    """
    cfg: RunConfig = runs["method"].config
    m, dt = cfg.metrics, cfg.sim.control_dt
    cont = runs.get("continuous")
    out: dict[str, Any] = {"preset": cfg.controller.preset, "variants": {}}
    for name, res in runs.items():
        s = res.summary
        rows = _follower_rows(res, m)
        v: dict[str, Any] = {
            "status": s["status"],
            "error": s.get("error", ""),
            "t_reached": s["t_reached"],
            "run_dir": str(res.run_dir) if res.run_dir else None,
            "followers": rows,
            "warnings": s.get("warnings", []),
            "summary_mean": s.get("mean", {}),
        }
        if cont is not None and name != "continuous":
            v.update(_k_against_continuous(res, cont, rows, m, dt))
        if name in ("method", "non-optimal"):
            v["weights"] = _weight_claims(res.trajectory, m.settle_after)
        tr = res.trajectory
        if "h_true_2" in tr.weights:  # record.identifier_target: ĥ_k against the true h*_k
            T = cfg.sim.duration
            t0 = min(min(cfg.per_follower("disturbance", "fault_t0")), T) if cfg.disturbance.fault else T
            windows = tuple((a, b) for a, b in ((m.settle_after, t0), (t0, T)) if b > a)
            v["identifier_target"] = approximation_error(tr.weights, tr.t, windows)
        # the regime actually used: periods with the held |u| ≥ 𝓗_g (mode dynamic) and the largest held |u|
        v["dynamic_periods"] = (tr.mode == 1).sum(axis=0).tolist()
        v["max_abs_u"] = (np.abs(tr.u).max(axis=0) if tr.length else np.zeros(tr.u.shape[1])).tolist()
        out["variants"][name] = v
    out["unit"], out["force_unit"] = joint_units(str(runs["method"].summary.get("joint_type", "hinge")))
    t = runs["method"].trajectory.t
    out["t_end"] = float(t[-1]) if len(t) else 0.0  # the last period the claims can look at [s]
    out["settle_after"] = m.settle_after
    return out


def table_one(family: dict[str, Any]) -> list[dict[str, Any]]:
    """Table I rows of the method run beside the paper's, one per follower."""
    rows = []
    cont = family["variants"].get("continuous")
    for i, r in enumerate(family["variants"]["method"]["followers"]):
        p = PAPER_TABLE_I[i] if i < len(PAPER_TABLE_I) else None
        rows.append(
            {
                "follower": r["follower"],
                "static": r["static"],
                "dynamic": r["dynamic"],
                "hybrid": r["hybrid"],
                "continuous": r["continuous"],
                "continuous_run_events": cont["followers"][i]["hybrid"] if cont else None,
                "rate": r["rate"],
                "values_sent": r["values_sent"],
                "value_rate": r["value_rate"],
                "paper_static": p and p["static"],
                "paper_dynamic": p and p["dynamic"],
                "paper_hybrid": p and p["hybrid"],
                "paper_continuous": p and p["continuous"],
                "paper_rate": p and p["rate"],
            }
        )
    return rows


def tradeoff_points(families: dict[str, dict]) -> list[dict[str, Any]]:
    pts = []
    for p, family in families.items():
        for name, v in family["variants"].items():
            pts.append(
                {
                    "group": f"preset {p}",
                    "label": f"{p}:{name}",
                    "rms": float(np.mean([r["rms_error_after"] for r in v["followers"]])),
                    "rate": float(np.mean([r["rate"] for r in v["followers"]])),
                }
            )
    return pts
