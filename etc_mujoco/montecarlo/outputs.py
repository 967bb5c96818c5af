"""The files of a Monte Carlo study: montecarlo.csv, followers.csv, the figure, summary.md,
summary.json, config.toml."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..config import RunConfig
from .replicas import BatchStats


def write_outputs(
    run_dir: Path, cfg: RunConfig, st: BatchStats, stats: dict[str, Any], *, workers: int, batch: int, wall: float
) -> None:
    """montecarlo.csv, followers.csv, montecarlo.png, summary.md, summary.json, config.toml."""
    from ..runtime.rundir import versions, write_json_atomic

    (run_dir / "config.toml").write_text(cfg.to_toml())
    t = stats["t"]
    cols = ["t"] + [f"{q}_{s}" for q in ("e2", "z2") for s in ("mean", "sem", "q05", "q50", "q95")]
    data = np.column_stack([t] + [stats[q][s] for q in ("e2", "z2") for s in ("mean", "sem", "q05", "q50", "q95")])
    np.savetxt(run_dir / "montecarlo.csv", data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    n = st.rate.shape[1]
    rows = [
        [
            *(int(r), int(r) + cfg.sim.seed, i + 1, st.rate[k, i], st.value_rate[k, i]),
            *(st.rms[k, i], st.max_e[k], int(st.diverged[k])),
        ]
        for k, r in enumerate(st.replicas)
        for i in range(n)
    ]
    np.savetxt(
        run_dir / "followers.csv",
        np.array(rows, float),
        delimiter=",",
        comments="",
        fmt="%.10g",
        header="replica,seed,follower,rate,value_rate,rms_error_after,max_abs_e_after_replica,diverged",
    )
    from .figure import montecarlo_figure

    montecarlo_figure(run_dir / "montecarlo.png", cfg, st, stats)
    v = stats["verdict"]
    summary = {
        "kind": "montecarlo",
        "preset": cfg.controller.preset,
        "n_followers": n,
        "base_seed": cfg.sim.seed,
        "seeds": f"{cfg.sim.seed} … {cfg.sim.seed + len(st.replicas) - 1}",
        "workers": workers,
        "batch": batch,
        "wall_time": wall,
        "config_hash": cfg.digest(),
        "verdict": v,
        "errors": st.errors,
        "versions": versions(),
    }
    write_json_atomic(run_dir / "summary.json", summary)
    (run_dir / "summary.md").write_text(_markdown(cfg, st, v, workers, batch, wall))


def within_text(v: dict[str, Any]) -> str:
    """The share of runs within the bound after the transient, or "not judged" without a sample."""
    return f"{100 * v['within_bound']:.1f} %" if v["within_bound"] == v["within_bound"] else "not judged (no sample)"


def _window_rows(v: dict[str, Any]) -> list[str]:
    """The growth test's rows: the two windows' means and their ratio (none without a window)."""
    w = v["growth_window"]
    if not w:
        return ["| growth windows | none: fewer than 4 periods after the transient |"]
    return [
        f"| Ê[e²] mean on [{w[0]:g}, {w[1]:g}) / [{w[1]:g}, {w[2]:g}] s [rad²] | "
        f"{v['mean_e2_first_half']:.4g} / {v['mean_e2_second_half']:.4g} (×{v['growth_e2']:.2f}) |",
        f"| Ê[‖z‖²] mean, same windows | {v['mean_z2_first_half']:.4g} / "
        f"{v['mean_z2_second_half']:.4g} (×{v['growth_z2']:.2f}) |",
    ]


def _markdown(cfg: RunConfig, st: BatchStats, v: dict[str, Any], workers: int, batch: int, wall: float) -> str:
    m, n = len(st.replicas), st.rate.shape[1]
    lines = [
        f"# Monte Carlo: {cfg.controller.preset}, N = {n}, M = {m} realisations",
        "",
        f"Seeds {cfg.sim.seed} … {cfg.sim.seed + m - 1} (replica r uses seed base + r), "
        f"{cfg.sim.duration:g} s, graph `{cfg.graph.kind}`, noise {'on' if cfg.disturbance.noise else 'off'}, "
        f"fault {'on' if cfg.disturbance.fault else 'off'}; {workers} worker(s), batches of {batch}, "
        f"wall {wall:.1f} s.",
        "",
        "## Verdict (SGUUB in mean square)",
        "",
        v["verdict"],
        "",
        "## Numbers",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| runs diverged | {v['diverged']} / {m} |",
        f"| sup over t ≥ {v['settle_after']:g} s of Ê[e²] [rad²] | {v['sup_e2_after']:.4g} |",
        f"| sup over t ≥ {v['settle_after']:g} s of Ê[‖z‖²] | {v['sup_z2_after']:.4g} |",
        *_window_rows(v),
        f"| runs with max |e_i(t)| ≤ {v['bound']:g} rad for t ≥ {v['settle_after']:g} s | {within_text(v)} |",
        "",
        "## Per follower (over realisations: mean [5 %, 50 %, 95 %])",
        "",
        "| follower | trigger rate (event savings) | value savings | RMS error after transient [rad] |",
        "|---|---|---|---|",
    ]
    per = zip(v["rate_per_follower"], v["value_rate_per_follower"], v["rms_per_follower"])
    for i, (r, vr, e) in enumerate(per):
        if i >= 20:
            lines.append(f"| … ({n - 20} more in followers.csv) | | | |")
            break
        lines.append(
            f"| {i + 1} | {_band(r)} | {_band(vr)} | {e['mean']:.4f} [{e['q05']:.4f}, {e['q50']:.4f}, {e['q95']:.4f}] |"
        )
    lines += [
        "",
        "Files: `montecarlo.csv` (Ê[e²], Ê[‖z‖²]: mean, standard error, 5/50/95 % quantiles over "
        "realisations of the follower-mean, per control period), `followers.csv` (per realisation and "
        "follower), `montecarlo.png`, `summary.json`, `config.toml` (the scenario; `--config` on it with "
        "`--seed s` reproduces realisation s − base as a single run).",
    ]
    if st.errors:
        lines += ["", "## Diverged", ""] + [f"- {e}" for e in st.errors[:20]]
    return "\n".join(lines) + "\n"


def _band(d: dict[str, float]) -> str:
    """A savings distribution as ``mean % [5 %, 50 %, 95 %]``."""
    return f"{100 * d['mean']:.2f} % [{100 * d['q05']:.2f}, {100 * d['q50']:.2f}, {100 * d['q95']:.2f}]"


__all__ = ["within_text", "write_outputs"]
