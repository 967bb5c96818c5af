"""``reproduce``: run the experiment set of every preset, analyse it, draw the figures, write the report."""

from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import RunConfig, default_logs_dir
from ..control.base import needs_of
from ..errors import ConfigError
from ..runtime.executor import Executor, LocalExecutor
from . import ablation
from .analysis import analyse_family, table_one, tradeoff_points
from .claims import CRITERIA, PAPER_KU_AFTER, PAPER_KU_AVERAGE, PAPER_KU_BAND, PAPER_MEAN_RATE, PAPER_TABLE_I
from .report.document import write_report
from .variants import VARIANTS, variant_config
from .verdicts import verdicts


def _run_job(job: tuple[RunConfig, Path, str]):
    """Worker: one run into a run directory (condition warnings go to the summary, not stderr)."""
    from .. import sim
    from ..errors import ParameterConditionWarning

    cfg, parent, name = job
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        result = sim.run(cfg, out=parent, name=name)
    if result.status == "interrupted":  # Ctrl-C in this process: stop the whole experiment set
        raise KeyboardInterrupt
    return result


def _jsonable_family(fam: dict[str, Any]) -> dict[str, Any]:
    """The family results without the K_u(t) arrays (results.json stays small)."""
    out = {"preset": fam["preset"], "variants": {}}
    for name, v in fam["variants"].items():
        out["variants"][name] = {k: val for k, val in v.items() if k != "K_u_series"}
    return out


def _labels(fam: dict[str, Any], cfg: RunConfig) -> tuple[str, str, str, str]:
    """The preset, the joint's length unit, the unit of u and the seed tag of one preset's figure titles."""
    y_unit, force = fam["unit"], fam["force_unit"]  # the joint's: rad and N·m, or m and N
    u_unit = f"{y_unit}/s² (u = force / nominal inertia)" if cfg.controller.input_gain == "inertia" else force
    return fam["preset"], y_unit, u_unit, f"preset '{fam['preset']}', seed {cfg.sim.seed}"


def _method_figures(fam: dict[str, Any], meth: Any, fig_dir: Path) -> dict[str, Path]:
    """Figs. 2–6 and the inter-event histogram: the method run of one preset."""
    from .. import figures

    tr, cfg = meth.trajectory, meth.config
    p, y_unit, u_unit, tag = _labels(fam, cfg)
    out = {
        "fig2": figures.tracking(
            tr,
            fig_dir / f"fig2_tracking_{p}.png",
            unit=y_unit,
            title=f"Fig. 2: leader tracking, optimal + hybrid ETC ({tag})",
        ),
        "fig3": figures.weights(
            tr, fig_dir / f"fig3_weights_{p}.png", title=f"Fig. 3: NN weight norms, optimal + hybrid ETC ({tag})"
        ),
        "fig4": figures.control_signals(
            tr,
            fig_dir / f"fig4_control_{p}.png",
            unit=u_unit,
            title=f"Fig. 4: control signals under hybrid ETC ({tag})",
        ),
        "fig5": figures.inter_event_intervals(
            tr, fig_dir / f"fig5_intervals_{p}.png", title=f"Fig. 5: inter-event intervals by regime ({tag})"
        ),
        "fig5b": figures.inter_event_histogram(
            [f.get("event_times", []) for f in meth.summary["followers"]],
            fig_dir / f"fig5b_interval_hist_{p}.png",
            title=f"Inter-event times, optimal + hybrid ETC ({tag})",
            control_dt=cfg.sim.control_dt,
        ),
    }
    s = fam["variants"]["method"].get("K_u_series")
    if s is not None:
        out["fig6"] = figures.k_u(
            s["t"],
            s["K_u"],
            fig_dir / f"fig6_ku_{p}.png",
            title=f"Fig. 6: time-varying $K_u$ vs continuous benchmark ({tag})",
            band=PAPER_KU_BAND,
            band_after=PAPER_KU_AFTER,
            paper_average=PAPER_KU_AVERAGE,
        )
    return out


def _comparison_figures(fam: dict[str, Any], meth: Any, non_optimal: Any, fig_dir: Path) -> dict[str, Path]:
    """Figs. 7–8: the method run against the non-optimal run of one preset."""
    from .. import figures

    tr, no, cfg = meth.trajectory, non_optimal.trajectory, meth.config
    p, y_unit, _, tag = _labels(fam, cfg)
    labels = ("optimal (actor–critic) + ETC", "non-optimal + ETC")
    return {
        "fig7": figures.compare_tracking(
            tr,
            no,
            fig_dir / f"fig7_tracking_opt_vs_nonopt_{p}.png",
            labels=labels,
            unit=y_unit,
            title=f"Fig. 7: tracking, optimal vs non-optimal ({tag})",
        ),
        "fig8": figures.compare_errors(
            tr.t,
            tr.error(cfg.metrics.error),
            no.t,
            no.error(cfg.metrics.error),
            fig_dir / f"fig8_errors_opt_vs_nonopt_{p}.png",
            labels=labels,
            unit=y_unit,
            title=f"Fig. 8: tracking errors, optimal vs non-optimal ({tag})",
        ),
    }


def draw_family(fam: dict[str, Any], runs: dict[str, Any], fig_dir: Path) -> dict[str, Path]:
    """The paper's Figs. 2–8 (and the inter-event histogram) for one preset."""
    out = _method_figures(fam, runs["method"], fig_dir)
    if "non-optimal" in runs:
        out.update(_comparison_figures(fam, runs["method"], runs["non-optimal"], fig_dir))
    return out


@dataclass
class ReproduceResult:
    out_dir: Path
    report: Path
    families: dict[str, dict]
    runs: dict[str, dict[str, Any]]
    figures: dict[str, dict[str, Path]]


def _the_seed(configs: dict[str, RunConfig]) -> int:
    """The one seed every preset shares (a ConfigError otherwise, or for no preset)."""
    if not configs:
        raise ConfigError("reproduce needs at least one preset")
    seeds = {c.sim.seed for c in configs.values()}
    if len(seeds) != 1:
        raise ConfigError(f"all presets must share one seed, got {sorted(seeds)}")
    return seeds.pop()


def _experiment_set(configs: dict[str, RunConfig]) -> list[tuple[str, str, RunConfig]]:
    """(preset, variant, config) of every run of the set. The method runs log the identifiers' true
    target h* when the scene allows it (:func:`.ablation.available` finds nothing against it)."""
    out = []
    for p, base in configs.items():
        for v in VARIANTS:
            cfg = variant_config(base, v)
            if v.name == "method" and needs_of(cfg.controller.kind).identifiers and not ablation.available(cfg):
                cfg = cfg.with_overrides({"record.identifier_target": True})
            out.append((p, v.name, cfg))
    return out


def _run_set(
    jobs: list[tuple[str, str, RunConfig]], ex: Executor, runs_dir: Path, progress: bool
) -> dict[str, dict[str, Any]]:
    """Every run of the set, one run directory each under ``runs_dir``: preset → variant → result."""
    results = ex.map(
        _run_job, [(cfg, runs_dir, f"{p}-{name}") for p, name, cfg in jobs], "reproduce", progress=progress
    )
    runs: dict[str, dict[str, Any]] = {}
    for (p, name, _), res in zip(jobs, results):
        runs.setdefault(p, {})[name] = res
    return runs


def _run_ablation(first: RunConfig, seeds: int, ex: Executor, fig_dir: Path, progress: bool) -> dict[str, Any]:
    """The learning ablation (:mod:`.ablation`) and its identifier figures, or why it was skipped."""
    from .. import figures

    why_not = ablation.available(first) or ("skipped (--ablation-seeds 0)" if seeds <= 0 else "")
    abl: dict[str, Any] = {"entries": [], "skipped": why_not, "seeds": seeds}
    if why_not:
        return abl
    entries, series = ablation.run_ablation(first, seeds=seeds, executor=ex, progress=progress)
    abl["entries"] = entries
    t0 = float(min(first.per_follower("disturbance", "fault_t0")))
    abl["figures"] = {
        scen: figures.identifier_target(
            s["t"],
            s,
            fig_dir / f"fig11_identifier_ablation_{i + 1}.png",
            fault_t0=t0,
            title=f"Identifier ĥ_k vs true h*_k: ablation 'full', {scen}, no feed-forward (seed {first.sim.seed})",
        )
        for i, (scen, s) in enumerate(series.items())
    }
    return abl


def _identifier_figures(runs: dict[str, dict[str, Any]], figs: dict[str, dict], fig_dir: Path, seed: int) -> None:
    """Fig. 10 (ĥ_k beside h*_k) into ``figs`` for every preset whose method run logged h*."""
    from .. import figures

    for p, res in ((p, r["method"]) for p, r in runs.items()):
        if "h_true_2" in res.trajectory.weights:
            w = res.trajectory.weights
            figs[p]["fig10"] = figures.identifier_target(
                res.trajectory.t,
                {k: w[k] for k in ("h_true_1", "h_hat_1", "h_true_2", "h_hat_2")},
                fig_dir / f"fig10_identifier_{p}.png",
                fault_t0=float(min(res.config.per_follower("disturbance", "fault_t0"))),
                title=f"Identifier ĥ_k vs true h*_k, optimal + hybrid ETC (preset '{p}', seed {seed})",
            )


def _write_results(
    out_dir: Path,
    families: dict[str, dict],
    configs: dict[str, RunConfig],
    abl: dict[str, Any],
    *,
    seed: int,
    command: str,
    versions: dict[str, str],
) -> None:
    """``results.json`` (every number of the report), ``table1.csv`` and one ``ku_series_<preset>.csv`` each."""
    from ..runtime import rundir

    rundir.write_json_atomic(
        out_dir / "results.json",
        {
            "ablation": abl["entries"],
            "ablation_skipped": abl["skipped"],
            "seed": seed,
            "command": command,
            "versions": versions,
            "criteria": CRITERIA,
            "paper_table_i": list(PAPER_TABLE_I),
            "families": {p: _jsonable_family(f) for p, f in families.items()},
            "table_i": {p: table_one(f) for p, f in families.items()},
            "verdicts": {p: verdicts(f, configs[p].metrics.band) for p, f in families.items()},
        },
    )
    with open(out_dir / "table1.csv", "w", newline="") as fh:
        rows = [{"preset": p, **r} for p, f in families.items() for r in table_one(f)]
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for p, fam in families.items():
        s = fam["variants"]["method"].get("K_u_series")
        if s is not None:
            _write_ku_series(out_dir / f"ku_series_{p}.csv", s)


def _write_ku_series(path: Path, s: dict[str, Any]) -> None:
    """K_u(t), its average and its three terms per follower, one row per period (what Fig. 6 plots)."""
    n = s["K_u"].shape[1]
    cols = np.column_stack([s["t"], s["K_u"], s["average"], s["K_trigger"], s["K_track"], s["K_control"]])
    header = ",".join(
        ["t"]
        + [f"K_u_{i + 1}" for i in range(n)]
        + ["K_u_average"]
        + [f"{k}_{i + 1}" for k in ("K_trigger", "K_track", "K_control") for i in range(n)]
    )
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.6g")


def _run_beyond(
    first: RunConfig, out_dir: Path, fig_dir: Path, seeds: int, ex: Executor, progress: bool
) -> dict[str, Any] | None:
    """The "Beyond the paper" section's runs (:mod:`.beyond`) and ``beyond.json``; None without ``dominant``."""
    from ..runtime import rundir
    from .beyond import beyond

    b = beyond(first, fig_dir, seeds=seeds, executor=ex, progress=progress)
    if b is not None:
        rundir.write_json_atomic(
            out_dir / "beyond.json",
            {
                "variants": [{"variant": v["variant"], "trial": v["trial"], "here": v["here"]} for v in b["variants"]],
                "dominant": b["dominant"],
                "paper": b["paper"],
                "seed_ok": b["seed_ok"],
                "band": b.get("band"),
                "tune_command": b["tune_command"],
            },
        )
    return b


def reproduce(
    configs: dict[str, RunConfig],
    *,
    parent: Path | None = None,
    workers: int | None = None,
    command: str = "etc-mujoco reproduce",
    progress: bool = True,
    executor: Executor | None = None,
    beyond_seeds: int | None = None,
    ablation_seeds: int = ablation.DEFAULT_SEEDS,
) -> ReproduceResult:
    """Run the experiment set for every preset in ``configs`` (preset name → base config).

    The runs go through ``executor`` (default: the local pool with ``workers`` processes); each
    writes its run directory under ``runs/``, so on a Ray cluster ``parent`` must be on a file
    system every node shares.

    Writes ``<parent>/<stamp>-reproduce-s<seed>/`` with ``runs/``, ``figures/``, ``results.json``,
    ``table1.csv`` and ``report.md``; returns the paths and the analysed numbers. ``beyond_seeds``:
    Monte Carlo replicas of the "Beyond the paper" section (:mod:`.beyond`; 0: the seed only, None: no section).
    With ``ablation_seeds`` > 0 (and the paper's arm) it also runs the learning ablation
    (:mod:`.ablation`, ``results.json["ablation"]``); the method runs log the identifiers' true
    target h* (``record.identifier_target``) when every follower is the paper's arm.
    """
    from .. import figures
    from ..runtime import rundir

    seed = _the_seed(configs)
    jobs = _experiment_set(configs)  # every config checked before anything is written
    out_dir = rundir.new_run_dir(Path(parent) if parent is not None else default_logs_dir(), f"reproduce-s{seed}")
    with rundir.result_directory(out_dir):
        (out_dir / "runs").mkdir()
        ex = executor if executor is not None else LocalExecutor(workers)
        runs = _run_set(jobs, ex, out_dir / "runs", progress)
        families = {p: analyse_family(runs[p]) for p in configs}
        fig_dir = out_dir / "figures"
        figs = {p: draw_family(families[p], runs[p], fig_dir) for p in configs}
        trade = figures.tradeoff(
            tradeoff_points(families),
            fig_dir / "fig9_tradeoff.png",
            title=f"Event savings vs RMS tracking error after 2 s, experiment set (seed {seed})",
            paper_rate=PAPER_MEAN_RATE,
        )
        first = next(iter(configs.values()))
        abl = _run_ablation(first, ablation_seeds, ex, fig_dir, progress)
        _identifier_figures(runs, figs, fig_dir, seed)
        versions = rundir.versions()
        _write_results(out_dir, families, configs, abl, seed=seed, command=command, versions=versions)
        b = _run_beyond(first, out_dir, fig_dir, beyond_seeds, ex, progress) if beyond_seeds is not None else None
        report = write_report(out_dir, families, configs, figs, command, versions, trade, b, ablation=abl)
        return ReproduceResult(out_dir=out_dir, report=report, families=families, runs=runs, figures=figs)
