"""The runs behind report.md's "Beyond the paper" (:mod:`.report.beyond` writes it): variants, ``dominant``, its band.

Data: the Pareto fronts of ``etc-mujoco tune`` shipped in ``docs/tune/`` (``front_<variant>.csv``,
``pareto.png``, ``command.txt``; docs/reproduction.md#beyond says how they were made). For every
variant the front's best design (the largest worst-follower savings margin over Table I among the
points with every RMS ≤ 0.05 rad, else the smallest worst RMS) is run again on the report's seed,
which measures its savings, RMS and minimum inter-event time here; ``controllers/dominant.toml`` is
run on the seed (Table I beside the paper's) and over ``seeds`` Monte Carlo replicas (seeds
seed … seed + seeds − 1, the batched Monte Carlo of :mod:`etc_mujoco.montecarlo`).

Dominance (the criterion of docs/reproduction.md#beyond), on *value* savings (1 − values sent /
periods: the paper sends one value per event, a first-order hold two): on the seed, every
follower's value savings ≥ the paper's and RMS after the transient ≤ 0.05 rad; over the seeds,
every follower's mean and 5 % quantile of value savings ≥ the paper's and the 95th percentile of
its per-run RMS ≤ 0.05 rad.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..config import CONTROLLERS_DIR, TUNE_FRONTS_DIR, RunConfig, from_dict, load_preset, without_recording
from ..runtime.executor import Executor, LocalExecutor
from .claims import PAPER_TABLE_I
from .tune.study import ALL_VARIANTS

#: Where the shipped fronts live.
FRONTS_DIR = TUNE_FRONTS_DIR
#: The preset the section judges.
DOMINANT = "dominant"
#: The preset the shipped fronts were searched on (``etc-mujoco tune``'s default base).
TUNE_BASE = "tuned"
#: Tracking bound of the dominance criterion [rad] (the paper's "within 2 s", read as the ±0.05 rad band).
RMS_BOUND = 0.05


def read_front(variant: str, directory: Path = FRONTS_DIR) -> list[dict[str, Any]]:
    """The rows of ``front_<variant>.csv`` of the global study (``directory``) and of the local one
    (``directory/local``, ``tune --around``), numbers as floats, ``worst_margin`` on value savings;
    [] when neither is there."""
    from .tune.outputs import value_savings

    rows: list[dict[str, Any]] = []
    for where, d in (("global", directory), ("local", directory / "local")):
        path = d / f"front_{variant.replace('/', '-')}.csv"
        if path.exists():
            rows += [{**r, "study": where} for r in _read_csv(path)]
    paper = [100 * r["rate"] for r in PAPER_TABLE_I]
    for r in rows:  # the margin on value savings (a front written before values were counted has event margins)
        r["worst_margin"] = min(value_savings(r, i) - p for i, p in enumerate(paper))
    return rows


def _read_csv(path: Path) -> list[dict[str, Any]]:
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            out: dict[str, Any] = {}
            for k, v in r.items():
                if k == "overrides":
                    out[k] = v
                    continue
                try:
                    out[k] = float(v)
                except (TypeError, ValueError):
                    out[k] = v
            rows.append(out)
    return rows


def best_point(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The front's best design: max worst margin among worst RMS ≤ 0.05 rad, else min worst RMS."""
    if not rows:
        return None
    within = [r for r in rows if r["worst_rms"] <= RMS_BOUND]
    return max(within, key=lambda r: r["worst_margin"]) if within else min(rows, key=lambda r: r["worst_rms"])


def point_overrides(row: dict[str, Any]) -> dict[str, Any]:
    """``controller.*`` overrides of a front row (its ``overrides`` column, JSON, as :func:`~.tune.suggest` made them)."""
    return dict(json.loads(row["overrides"]))


def _run(cfg: RunConfig) -> dict[str, Any]:
    from .. import sim
    from ..errors import ParameterConditionWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        res = sim.simulate(cfg)
    fol = res.summary["followers"]
    return {
        "status": res.status,
        "warnings": res.summary["warnings"],
        "savings": [100 * f["rate"] for f in fol],
        "value_savings": [100 * f["value_rate"] for f in fol],
        "values": [f["values_sent"] for f in fol],
        "rms": [math.nan if f["rms_error_after"] is None else f["rms_error_after"] for f in fol],
        "static": [f["static_events"] for f in fol],
        "dynamic": [f["dynamic_events"] for f in fol],
        "events": [f["events"] for f in fol],
        "continuous": [f["continuous_count"] for f in fol],
        "min_inter_event": [f["min_inter_event"] for f in fol],
    }


def preset_config(base: RunConfig, preset: str) -> RunConfig:
    """``base`` (the scenario of the report) with ``preset``'s controller, no recordings."""
    ctrl = from_dict({"controller": load_preset(preset)}).controller
    return without_recording(base.replace(controller=ctrl))


def dominant_config(base: RunConfig) -> RunConfig:
    """``base`` with the ``dominant`` preset's controller."""
    return preset_config(base, DOMINANT)


def _variant_points(base: RunConfig, fronts_dir: Path) -> tuple[list[dict[str, Any]], list[RunConfig]]:
    """Every variant's best front design (:func:`best_point`) and its config on ``base``'s scenario."""
    variants: list[dict[str, Any]] = []
    jobs = []
    for v in ALL_VARIANTS:
        pt = best_point(read_front(v, fronts_dir))
        if pt is None:
            continue
        jobs.append(preset_config(base, TUNE_BASE).with_overrides(point_overrides(pt)))
        variants.append({"variant": v, "trial": f"{pt['study']} {int(pt['trial'])}", "front": pt})
    return variants, jobs


def dominates(savings: float, paper: float, rms: float | None, *, ok: bool = True) -> bool | None:
    """Whether one follower beats Table I: ``savings`` ≥ ``paper`` [%] and ``rms`` ≤ :data:`RMS_BOUND`
    (and ``ok``: its runs finished); ``None`` — not judged — when its RMS after the transient is
    not a number (a horizon with no sample after the transient: tests/system/test_hostile_results.py)."""
    if not ok:
        return False
    if rms is None or not math.isfinite(rms):
        return None
    return savings >= paper and rms <= RMS_BOUND


def _band(st: Any, paper: list[float], n: int, first_seed: int) -> dict[str, Any]:
    """The Monte Carlo band of ``dominant``: value savings mean and 5–95 %, event savings mean, RMS mean /
    95 % / max, per follower, and whether each follower dominates (mean and 5 % quantile of value savings
    ≥ paper, 95 % RMS ≤ :data:`RMS_BOUND`, none diverged)."""
    ok = ~st.diverged
    rate, events, rms = 100 * st.value_rate[ok], 100 * st.rate[ok], st.rms[ok]
    if not ok.any():
        rate = events = rms = np.full((1, n), np.nan)
    band = {
        "mean": rate.mean(axis=0).tolist(),
        "event_mean": events.mean(axis=0).tolist(),
        "q05": np.quantile(rate, 0.05, axis=0).tolist(),
        "q95": np.quantile(rate, 0.95, axis=0).tolist(),
        "rms_mean": rms.mean(axis=0).tolist(),
        "rms_q95": np.quantile(rms, 0.95, axis=0).tolist(),
        "rms_max": rms.max(axis=0).tolist(),
        "diverged": int(st.diverged.sum()),
        "first_seed": first_seed,
    }
    band["ok"] = [
        dominates(min(m, lo), p, q, ok=band["diverged"] == 0)
        for m, lo, p, q in zip(band["mean"], band["q05"], paper, band["rms_q95"])
    ]
    return band


def _shipped_study(out: dict[str, Any], fig_dir: Path, fronts_dir: Path) -> None:
    """The shipped study's ``pareto.png`` (copied into ``fig_dir``) and its ``command.txt`` into ``out``."""
    png = fronts_dir / "pareto.png"
    if png.exists():
        fig_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(png, fig_dir / "tune_pareto.png")
        out["figure"] = fig_dir / "tune_pareto.png"
    cmd = fronts_dir / "command.txt"
    out["tune_command"] = (
        " ; ".join(ln.strip() for ln in cmd.read_text().splitlines() if ln.strip()) if cmd.exists() else ""
    )


def beyond(
    base: RunConfig,
    fig_dir: Path,
    *,
    seeds: int = 20,
    executor: Executor | None = None,
    progress: bool = False,
    fronts_dir: Path = FRONTS_DIR,
) -> dict[str, Any] | None:
    """Everything the section shows (None when ``controllers/dominant.toml`` is not shipped); the runs
    go through ``executor`` (default: one local process)."""
    from ..montecarlo import run_replicas

    if not (CONTROLLERS_DIR / f"{DOMINANT}.toml").exists():
        return None
    base = without_recording(base)
    variants, jobs = _variant_points(base, fronts_dir)
    dom = dominant_config(base)
    ex = executor if executor is not None else LocalExecutor(1)
    results = ex.map(_run, [*jobs, dom], "beyond", progress=progress)
    for entry, res in zip(variants, results):
        entry["here"] = res
    here = results[-1]
    st = run_replicas(dom, seeds, workers=ex.workers, progress=progress, executor=ex) if seeds > 0 else None
    paper = [100 * r["rate"] for r in PAPER_TABLE_I]
    out: dict[str, Any] = {
        "variants": variants,
        "dominant": here,
        "paper": paper,
        "seed": base.sim.seed,
        "seeds": seeds,
        "config": dom,
    }
    out["seed_ok"] = [
        dominates(s, p, e, ok=here["status"] == "ok") for s, p, e in zip(here["value_savings"], paper, here["rms"])
    ]
    if st is not None:
        out["band"] = _band(st, paper, base.scene.n_followers, base.sim.seed)
    _shipped_study(out, fig_dir, fronts_dir)
    return out


__all__ = ["FRONTS_DIR", "best_point", "beyond", "dominates", "dominant_config", "point_overrides", "read_front"]
