"""``sweep``: a grid of ETC parameters and gains in a process pool, and its Pareto front."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import config as config_mod
from ..config import RunConfig, default_logs_dir
from ..errors import ConfigError, EtcError
from ..montecarlo import MAX_BATCH_FOLLOWERS  # followers per batched model, as Monte Carlo's
from ..problem import metrics
from ..runtime.executor import Executor, LocalExecutor
from .analysis import nan_if_none
from .claims import PAPER_MEAN_RATE

#: Default grid (3·3·2·3·3 = 162 runs). zeta = one gain for both backstepping steps.
DEFAULT_GRID: dict[str, list[Any]] = {
    "controller.lam": [5.2, 15.0, 40.0],
    "controller.rho": [0.1, 0.28, 0.6],
    "controller.lam_star": [3.2, 10.0],
    "controller.H_g": [6.0, 30.0, 100.0],
    "controller.zeta": [1.2, 5.0, 15.0],
}
#: The paper's published values of the swept parameters.
PAPER_POINT = {
    "controller.lam": 5.2,
    "controller.rho": 0.28,
    "controller.lam_star": 3.2,
    "controller.H_g": 6.0,
    "controller.zeta": 1.2,
}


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
    from .. import sim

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
    return _row(row, res.summary["status"], res.summary.get("error", ""), res.summary["followers"])


def _row(row: dict[str, Any], status: str, error: str, f: list[dict[str, Any]]) -> dict[str, Any]:
    """A sweep row from one point's status and per-follower summary rows."""
    row.update(
        {
            "status": status,
            "error": error,
            "rate_mean": float(np.mean([x["rate"] for x in f])),
            "rms_mean": float(np.mean([nan_if_none(x["rms_error_after"]) for x in f])),
            "events_mean": float(np.mean([x["events"] for x in f])),
            "max_abs_torque_mean": float(np.mean([nan_if_none(x.get("max_abs_torque")) for x in f])),
        }
    )
    for i, x in enumerate(f):
        row[f"events_{i + 1}"] = x["events"]
        row[f"rate_{i + 1}"] = x["rate"]
        row[f"rms_{i + 1}"] = nan_if_none(x["rms_error_after"])
    if row["status"] != "ok":  # a diverged run has no comparable RMS
        row["rms_mean"] = float("nan")
    return row


def _batch_key(cfg: RunConfig) -> str:
    """Points whose configs differ only in per-follower ETC constants can share one batched model."""
    c = dataclasses.replace(cfg.controller, **{k: 1.0 for k in config_mod.PER_FOLLOWER_CONTROLLER})  # type: ignore[arg-type]
    return cfg.replace(controller=c).digest()


def _sweep_batch_job(jobs: list[tuple[int, RunConfig, dict[str, Any], str]]) -> list[dict[str, Any]]:
    """Worker: the points ``jobs`` as replica blocks of one batched model, each block with its own
    ETC constants (per-follower arrays) and the common seed; point p is followers p·N … p·N + N − 1.

    Each row equals :func:`_sweep_job` of that point alone (tests/system/test_scale.py). When a point
    diverges the batch stops; that point is run alone and the others are batched again. A batch
    that fails otherwise is rerun point by point, so each point gets its own status.
    """
    from ..montecarlo import simulate_batch

    if len(jobs) == 1:
        return [_sweep_job(jobs[0])]
    cfg0 = jobs[0][1]
    n, m = cfg0.scene.n_followers, len(jobs)
    try:
        ctrl = dataclasses.replace(
            cfg0.controller,
            **{  # type: ignore[arg-type]
                k: tuple(v for _, c, _, _ in jobs for v in c.controller.per_follower(k, n))
                for k in config_mod.PER_FOLLOWER_CONTROLLER
            },
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = simulate_batch(cfg0, [0] * m, controller=ctrl)
    except (EtcError, ConfigError):
        return [_sweep_job(j) for j in jobs]
    if res.status == "interrupted":
        raise KeyboardInterrupt
    who = (res.summary.get("divergence") or {}).get("follower") if res.status == "diverged" else None
    if who is not None:  # that point alone (it diverges there too, bit for bit), the others batched again
        p = (int(who) - 1) // n
        rows = [_sweep_job(jobs[p])] + _sweep_batch_job(jobs[:p] + jobs[p + 1 :])
        return sorted(rows, key=lambda r: r["index"])
    if res.status != "ok":
        return [_sweep_job(j) for j in jobs]
    f = res.summary["followers"]
    return [
        _row({"index": idx, "kind": kind, **pt}, "ok", res.summary.get("error", ""), f[p * n : (p + 1) * n])
        for p, (idx, _, pt, kind) in enumerate(jobs)
    ]


def batch_jobs(jobs: list[tuple[int, RunConfig, dict[str, Any], str]], workers: int) -> list[list[tuple]]:
    """Group points that can share a batched model; split each group into at least ``workers``
    batches (both cores busy) of at most MAX_BATCH_FOLLOWERS followers."""
    groups: dict[str, list[tuple]] = {}
    for j in jobs:
        groups.setdefault(_batch_key(j[1]), []).append(j)
    out: list[list[tuple]] = []
    per = max(1, MAX_BATCH_FOLLOWERS // jobs[0][1].scene.n_followers) if jobs else 1
    chunks = max(1, math.ceil(workers / max(1, len(groups))))  # batches per group
    for g in groups.values():
        size = min(per, max(1, math.ceil(len(g) / chunks)))
        out += [g[s : s + size] for s in range(0, len(g), size)]
    return out


def _jobs(base: RunConfig, grid: dict[str, list[Any]], reference: RunConfig | None, force: bool) -> list[tuple]:
    """(index, config, point, kind) of every grid point on ``base``, then of ``reference`` (kind
    ``paper-preset``); each point within the limits ``run`` has unless ``force``
    (:func:`~etc_mujoco.config.check_limits`)."""
    points = grid_points(grid)
    jobs: list[tuple] = []
    for i, pt in enumerate(points):
        try:
            cfg = base.with_overrides(pt)
            config_mod.check_limits(cfg, force=force)
        except ConfigError as exc:
            raise ConfigError(f"grid point {pt}: {exc}") from None
        jobs.append((i, cfg, pt, "grid"))
    if reference is not None:
        jobs.append((len(points), reference, {k: _config_value(reference, k) for k in grid}, "paper-preset"))
    return jobs


def _mark(rows: list[dict[str, Any]], base: RunConfig) -> list[dict[str, Any]]:
    """Flag the grid rows on the Pareto front and those that run every published value; the grid rows."""
    grid_rows = [r for r in rows if r["kind"] == "grid"]
    on = metrics.pareto_front(
        [r.get("rms_mean", np.nan) for r in grid_rows], [r.get("rate_mean", np.nan) for r in grid_rows]
    )
    for r, flag in zip(grid_rows, on):
        r["pareto"] = bool(flag)
    for r in rows:
        r.setdefault("pareto", False)
        # every published value in force: the grid's where it varies them, the base preset's elsewhere
        r["paper_values"] = r["kind"] == "grid" and all(
            np.allclose(np.asarray(r[k] if k in r else _config_value(base, k), float), v)
            for k, v in PAPER_POINT.items()
        )
    return grid_rows


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``sweep.csv``: every key any row has, lists as JSON."""
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()})


def _figure(path: Path, rows: list[dict[str, Any]], grid_rows: list[dict[str, Any]], base: RunConfig) -> None:
    """``pareto.png``: the grid runs, their front, the paper preset and the published values on the base."""
    from .. import figures

    pts = [
        {"rms": r["rms_mean"], "rate": r["rate_mean"], "group": "grid run", "label": ""}
        for r in grid_rows
        if r["status"] == "ok"
    ]
    front = [{"rms": r["rms_mean"], "rate": r["rate_mean"]} for r in grid_rows if r["pareto"]]
    hl = []
    for r in rows:
        if r["status"] != "ok":
            continue
        if r["kind"] == "paper-preset":
            hl.append({"rms": r["rms_mean"], "rate": r["rate_mean"], "label": "paper preset, as published"})
        elif r["paper_values"]:
            label = f"published λ, ϱ, λ*, H_g, ζ on '{base.controller.preset}'"
            hl.append({"rms": r["rms_mean"], "rate": r["rate_mean"], "label": label})
    figures.tradeoff(
        pts,
        path,
        front=front,
        highlight=hl,
        paper_rate=PAPER_MEAN_RATE,
        title=f"Sweep on preset '{base.controller.preset}': savings vs RMS error after "
        f"{base.metrics.settle_after:g} s ({len(grid_rows)} runs, seed {base.sim.seed})",
    )


def sweep(
    base: RunConfig,
    grid: dict[str, list[Any]],
    *,
    parent: Path | None = None,
    workers: int | None = None,
    progress: bool = True,
    plot: bool = True,
    reference: RunConfig | None = None,
    executor: Executor | None = None,
    batched: bool = True,
    force: bool = False,
) -> tuple[Path, list[dict]]:
    """Run every grid point on ``base`` (and ``reference``, the paper preset as published); write
    ``sweep.csv`` and ``pareto.png`` into a new directory. Returns (directory, rows).

    The points go through ``executor`` (default: the local pool with ``workers`` processes); each
    returns its row, nothing is written by the workers. With ``batched`` (default), points that
    differ only in per-follower ETC constants (λ, ϱ, λ*, H_g, …) run as replica blocks of one
    batched model (:func:`_sweep_batch_job`), bit for bit the rows of the single runs. Every point
    must keep the limits of ``run`` (an hour of simulated time, memory, physics steps) unless
    ``force``; a point beyond them is refused before anything is written."""
    from ..runtime import rundir

    jobs = _jobs(base, grid, reference, force)
    parent = Path(parent) if parent is not None else default_logs_dir()
    out_dir = rundir.new_run_dir(parent, f"sweep-{base.controller.preset}-s{base.sim.seed}")
    with rundir.result_directory(out_dir):
        (out_dir / "base_config.toml").write_text(base.to_toml())
        rundir.write_json_atomic(out_dir / "grid.json", grid)
        ex = executor if executor is not None else LocalExecutor(workers)
        if batched:
            batches = batch_jobs(jobs, ex.workers)
            parts = ex.map(_sweep_batch_job, batches, "sweep", progress=progress, weights=[len(b) for b in batches])
            rows = sorted((r for p in parts for r in p), key=lambda r: r["index"])
        else:
            rows = ex.map(_sweep_job, jobs, "sweep", progress=progress)
        grid_rows = _mark(rows, base)
        _write_csv(out_dir / "sweep.csv", rows)
        if plot:
            _figure(out_dir / "pareto.png", rows, grid_rows, base)
    return out_dir, rows


def _config_value(cfg: RunConfig, key: str) -> Any:
    section, _, name = key.partition(".")
    v = getattr(getattr(cfg, section), name)
    return list(v) if isinstance(v, tuple) else v
