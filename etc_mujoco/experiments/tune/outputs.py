"""What ``etc-mujoco tune`` writes: ``trials.csv``, ``front_<variant>.csv``, ``presets.csv``, ``pareto.png``."""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path
from typing import Any

from ...config import CONTROLLERS_DIR, RunConfig, without_recording
from ...errors import ConfigError
from .space import ALL_VARIANTS


def trial_rows(study: Any, variant: str) -> list[dict[str, Any]]:
    """One flat row per finished trial (params, per-follower results, constraints)."""
    from optuna.trial import TrialState

    rows = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        ua = t.user_attrs
        row: dict[str, Any] = {
            "variant": variant,
            "trial": t.number,
            "status": ua.get("status", ""),
            "feasible": max(ua.get("constraints", [1.0])) <= 0,
        }
        row.update({f"p_{k}": v for k, v in sorted(t.params.items())})
        row["rho_bar"] = ua.get("overrides", {}).get("controller.rho_bar")
        row["overrides"] = json.dumps(ua.get("overrides", {}), sort_keys=True)
        for key in ("savings", "value_savings", "rms", "savings_min", "value_savings_min", "min_inter_event"):
            for i, x in enumerate(ua.get(key, [])):
                row[f"{key}_{i + 1}"] = x
        row.update({f"objective_{i}": x for i, x in enumerate(t.values)})
        rows.append(row)
    return rows


def value_savings(row: dict[str, Any], i: int) -> float:
    """Follower i's (0-based) value savings [%] of a trial row: its ``value_savings_<i+1>`` column, or,
    in a row written before values were counted, from its event savings S and the variant's hold:
    100 − values per event × (100 − S) (exact: values sent = events × values per event)."""
    from ...control.trigger import values_per_event

    key = f"value_savings_{i + 1}"
    if row.get(key) not in (None, ""):
        return float(row[key])
    hold = str(row["variant"]).split("/")[1]
    return 100.0 - values_per_event(hold) * (100.0 - float(row[f"savings_{i + 1}"]))


def front(rows: list[dict[str, Any]], paper: list[float]) -> list[dict[str, Any]]:
    """The feasible, simulated rows not dominated in (worst value-savings margin ↑, worst RMS ↓)."""
    ok = [r for r in rows if r["feasible"] and r["status"] == "ok"]
    n = len(paper)
    pts = [
        (min(value_savings(r, i) - paper[i] for i in range(n)), max(r[f"rms_{i + 1}"] for i in range(n))) for r in ok
    ]
    keep = []
    for r, (m, e) in zip(ok, pts):
        if not any((m2 >= m and e2 <= e) and (m2 > m or e2 < e) for m2, e2 in pts):
            keep.append({**r, "worst_margin": m, "worst_rms": e, "dominates_table_i": bool(m >= 0 and e <= 0.05)})
    return sorted(keep, key=lambda r: r["worst_rms"])


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def preset_points(base: RunConfig, seed: int) -> list[dict[str, Any]]:
    """Every shipped preset in controllers/ on the tune's scenario: per-follower value savings and RMS."""
    from ... import sim
    from ...config import from_dict, load_preset
    from ...errors import ParameterConditionWarning

    pts: list[dict[str, Any]] = []
    for path in sorted(CONTROLLERS_DIR.glob("*.toml")):
        try:
            ctrl = from_dict({"controller": load_preset(path.stem)}).controller
            cfg = without_recording(base.replace(controller=ctrl).with_overrides({"sim.seed": seed}))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ParameterConditionWarning)
                res = sim.simulate(cfg)
        except (ConfigError, ValueError) as exc:
            pts.append({"preset": path.stem, "status": f"not run: {exc}"})
            continue
        fol = res.summary["followers"]
        pts.append(
            {
                "preset": path.stem,
                "status": res.status,
                "value_savings": [100 * f["value_rate"] for f in fol],
                "rms": [f["rms_error_after"] for f in fol],
            }
        )
    return pts


def write_outputs(
    out: Path,
    studies: dict[str, str],
    storage: str,
    base: RunConfig,
    paper: list[float],
    objectives: str,
    *,
    plot: bool = True,
    mark_presets: bool = True,
) -> dict[str, list[dict]]:
    import optuna

    all_rows, fronts = [], {}
    for v, name in studies.items():
        rows = trial_rows(optuna.load_study(study_name=name, storage=storage), v)
        all_rows += rows
        fronts[v] = front(rows, paper)
        _write_csv(out / f"front_{v.replace('/', '-')}.csv", fronts[v])
    _write_csv(out / "trials.csv", all_rows)
    if plot:
        presets = preset_points(base, base.sim.seed) if mark_presets else []
        _write_csv(
            out / "presets.csv",
            [
                {
                    "preset": p["preset"],
                    "status": p["status"],
                    **{f"value_savings_{i + 1}": s for i, s in enumerate(p.get("value_savings", []))},
                    **{f"rms_{i + 1}": e for i, e in enumerate(p.get("rms", []))},
                }
                for p in presets
            ],
        )
        figure(out / "pareto.png", fronts, paper, presets, base.metrics.settle_after)
    return fronts


def _log_ticks(ax: Any, ticker: Any) -> None:
    """Plain decimal tick labels on a log axis; minor labels only when it spans about a decade."""
    ax.xaxis.set_major_formatter(ticker.FormatStrFormatter("%.2g"))
    lo, hi = ax.get_xlim()
    ax.xaxis.set_minor_formatter(ticker.FormatStrFormatter("%.2g") if hi / lo < 12 else ticker.NullFormatter())


def _follower_axis(ax: Any, i: int, fronts: dict[str, list[dict]], paper: float, presets: list[dict]) -> None:
    """Follower ``i``'s value savings against its RMS e: every front point, the paper (★), every shipped preset (×)."""
    markers = dict(zip(ALL_VARIANTS, "os^vDP"))
    for v, rows in fronts.items():
        if rows:
            ax.plot(
                [r[f"rms_{i + 1}"] for r in rows],
                [value_savings(r, i) for r in rows],
                markers[v],
                ms=5,
                alpha=0.8,
                label=v,
            )
    ax.axhline(paper, color="k", lw=0.8, ls="--")
    ax.axvline(0.05, color="k", lw=0.8, ls=":")
    ax.plot([0.05], [paper], "k*", ms=14, label="paper Table I (RMS not published; 0.05 rad band)")
    for p in presets:
        if p.get("value_savings") and p["status"] == "ok" and p["rms"][i] < 1.0:
            ax.plot([p["rms"][i]], [p["value_savings"][i]], "kx", ms=8)
            ax.annotate(
                p["preset"], (p["rms"][i], p["value_savings"][i]), fontsize=7, xytext=(3, 3), textcoords="offset points"
            )


def _worst_axis(ax: Any, fronts: dict[str, list[dict]], paper: list[float], presets: list[dict]) -> None:
    """The worst follower's savings margin over Table I against the worst RMS e, fronts joined by lines."""
    markers = dict(zip(ALL_VARIANTS, "os^vDP"))
    for v, rows in fronts.items():
        if rows:
            ax.plot([r["worst_rms"] for r in rows], [r["worst_margin"] for r in rows], markers[v] + "-", ms=5, label=v)
    for p in presets:
        if p.get("value_savings") and p["status"] == "ok" and max(p["rms"]) < 1.0:
            m = min(s - q for s, q in zip(p["value_savings"], paper))
            ax.plot([max(p["rms"])], [m], "kx", ms=8)
            ax.annotate(p["preset"], (max(p["rms"]), m), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axhline(0, color="k", lw=0.8, ls="--")
    ax.axvline(0.05, color="k", lw=0.8, ls=":")
    ax.plot([0.05], [0.0], "k*", ms=14)


def figure(
    path: Path, fronts: dict[str, list[dict]], paper: list[float], presets: list[dict], settle_after: float
) -> None:
    """Per follower: savings against RMS e after the transient of every front point, the paper's
    Table I saving (RMS not published: drawn at the 0.05 rad band), every shipped preset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    n = len(paper)
    fig, axes = plt.subplots(1, n + 1, figsize=(4.2 * (n + 1), 4.2), constrained_layout=True)
    for i in range(n):
        ax = axes[i]
        _follower_axis(ax, i, fronts, paper[i], presets)
        ax.set_xscale("log")
        _log_ticks(ax, ticker)
        ax.set_xlabel(f"RMS e after {settle_after:g} s, follower {i + 1} [rad]")
        ax.set_ylabel(f"value savings, follower {i + 1} [%]")
        ax.set_title(f"follower {i + 1}")
        ax.grid(alpha=0.3)
    ax = axes[n]
    _worst_axis(ax, fronts, paper, presets)
    ax.set_xscale("log")
    _log_ticks(ax, ticker)
    ax.set_xlabel("worst follower's RMS e [rad]")
    ax.set_ylabel("worst follower's value savings − paper [pp]")
    ax.set_title("worst follower (up-left of ★ beats Table I)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.savefig(path.with_suffix(".png.tmp.png"), dpi=110)
    plt.close(fig)
    path.with_suffix(".png.tmp.png").replace(path)
