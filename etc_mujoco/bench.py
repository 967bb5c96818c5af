"""``etc-mujoco bench``: the simulation measured against its own floor, as ratios.

Everything runs in this one process; each number is the median of repeated runs (the machine is
shared, timings are noisy). Cases:

1. the paper scene (3 followers, 15 s, full controller, no recorders) against a *physics-only*
   loop that calls ``mj_step`` on the same compiled model the same number of times (the floor);
2. the same loop with both recorders (MCAP + rerun, opened and closed inside the timing) against
   without (``simulate`` on one plant built outside the timing), and the file sizes; 2b. the same at
   N = 300 (chain, 15 s) with ``record.every = RECORD_EVERY_LARGE``;
3. N = 300 and N = 3000 followers (chain graph) against their physics-only floors;
4. a 100-seed Monte Carlo batched into one model against 100 sequential single runs (both end to
   end: building the plant(s) included);
5. the peak memory of the largest case (process peak RSS, and numpy's peak from tracemalloc).

``--quick`` shrinks everything (fewer repeats, shorter runs, N = 30 and 300, 10 seeds) so the
command runs in the test suite. Timings are printed, never asserted. docs/performance.md records
the measured numbers.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import shutil
import statistics
import tempfile
import time
import tracemalloc
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .config import RunConfig
from .errors import ParameterConditionWarning

if TYPE_CHECKING:
    from .control.base import Controller
    from .plant.plant import Plant
    from .records import RunMeta


@dataclass(frozen=True)
class BenchPlan:
    """Sizes of the benchmark (``full`` or ``quick``)."""

    repeats: int
    paper_duration: float  # [s] simulated, cases 1 and 2
    large_n: tuple[int, ...]  # followers, case 3
    large_duration: tuple[float, ...]  # [s] simulated per large N
    mc_seeds: int  # case 4
    mc_duration: float  # [s]
    mc_sequential_repeats: int
    recorders_n: tuple[int, float] = (300, 15.0)  # case 2b: followers, duration [s]
    sweep_grid: dict[str, list[float]] | None = None  # case 6: None = the default sweep grid
    sweep_duration: float = 15.0  # case 6 [s]


FULL = BenchPlan(
    repeats=5,
    paper_duration=15.0,
    large_n=(300, 3000),
    large_duration=(15.0, 3.0),
    mc_seeds=100,
    mc_duration=15.0,
    mc_sequential_repeats=1,
)
QUICK = BenchPlan(
    repeats=2,
    paper_duration=2.0,
    large_n=(30, 300),
    large_duration=(1.0, 0.5),
    mc_seeds=10,
    mc_duration=1.0,
    mc_sequential_repeats=1,
    recorders_n=(30, 1.0),
    sweep_grid={"controller.lam": [5.2, 40.0], "controller.rho": [0.1, 0.6], "controller.zeta": [1.2, 15.0]},
    sweep_duration=1.0,
)
#: record.every of case 2b (N = 300): what the large-N recording needs to stay within its goals
#: (docs/recordings.md "Cost" has the measurements behind it).
RECORD_EVERY_LARGE = 10


_PLANTS: dict[str, "Plant"] = {}


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time [s] of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _cfg(n: int, duration: float, *, graph: str = "paper", record: bool = False) -> RunConfig:
    cfg = RunConfig()
    over: dict[str, object] = {"sim.duration": duration, "record.mcap": record, "record.rerun": record}
    if n != 3 or graph != "paper":
        over.update({"scene.n_followers": n, "scene.theta0": [0.0], "scene.theta0_spread": 0.2, "graph.kind": graph})
    return cfg.with_overrides(over)


def physics_floor(plant, cfg: RunConfig) -> Callable[[], None]:
    """A loop of ``n_steps · n_substeps`` bare ``mj_step`` calls on the plant's compiled model."""
    import mujoco

    m, d = plant.model, plant.data
    count = cfg.sim.n_steps * plant.n_substeps

    def loop() -> None:
        mujoco.mj_resetData(m, d)
        step = mujoco.mj_step
        for _ in range(count):
            step(m, d)

    return loop


def loop_vs_floor(cfg: RunConfig, repeats: int) -> dict[str, float]:
    """Median time of ``simulate`` (plant built once, outside the timing) and of its physics floor."""
    from .plant.plant import Plant
    from .sim import simulate

    t0 = time.perf_counter()
    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    build = time.perf_counter() - t0
    _PLANTS[cfg.digest()] = plant  # reused by peak_memory (N = 3000 takes a minute to compose)
    run = _median_time(lambda: simulate(cfg, plant=plant), repeats)
    run_steps = round(plant.data.time / plant.model.opt.timestep)  # mj_step calls of the last run
    floor = _median_time(physics_floor(plant, cfg), repeats)
    return {
        "n": cfg.scene.n_followers,
        "duration": cfg.sim.duration,
        "build_s": build,
        "run_s": run,
        "floor_s": floor,
        "ratio": run / floor,
        "run_steps": run_steps,
        "floor_steps": round(plant.data.time / plant.model.opt.timestep),
    }


def recorders_vs_none(
    cfg: RunConfig, repeats: int, every: int | None = None, encoder: str | None = None
) -> dict[str, Any]:
    """The loop with both recorders (MCAP + rerun: open, every period, close) against the loop
    without them — ``simulate`` on one plant built outside the timing (so a large scene's build
    does not dilute the ratio), runs interleaved, medians — and the sizes of the two files.

    ``every``: ``record.every`` of the recording run (default: the config's); ``encoder``:
    ``record.encoder`` (default: the config's; ``"encoder"`` in the result says which mode ran).
    CPU time counts the recorder process too (``os.times`` of the waited-for children).
    """
    from .plant.plant import Plant
    from .recording.factory import encoder_mode, recorders_for
    from .sim import build_controller, make_graph, run_meta, simulate

    k = cfg.record.every if every is None else every
    enc = cfg.record.encoder if encoder is None else encoder
    mode = encoder_mode(enc, every=k)  # resolved once: every repeat runs the same mode
    cfg = cfg.replace(record=dataclasses.replace(cfg.record, every=k, encoder=mode))
    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    graph = make_graph(cfg)
    t_on, t_off, c_on, c_off, p_on, sizes = [], [], [], [], [], {}
    with tempfile.TemporaryDirectory(prefix="etc-bench-") as tmp:
        for rep in range(repeats):
            run_dir = Path(tmp) / f"r{rep}"
            run_dir.mkdir()
            ctrl = build_controller(cfg, graph, plant)
            meta = run_meta(cfg, plant, graph, ctrl)
            wall, cpu, own = _timed(_recorded_run, recorders_for, cfg, run_dir, meta, ctrl, plant)
            p_on.append(own)  # the run's process alone (not the recorder process)
            t_on.append(wall)
            c_on.append(cpu)
            sizes = {p.name: p.stat().st_size for p in run_dir.iterdir()}
            shutil.rmtree(run_dir)
            ctrl = build_controller(cfg, graph, plant)
            wall, cpu, _ = _timed(simulate, cfg, controller=ctrl, plant=plant)
            t_off.append(wall)
            c_off.append(cpu)
    a, b = statistics.median(t_on), statistics.median(t_off)
    return {
        "n": cfg.scene.n_followers,
        "duration": cfg.sim.duration,
        "every": k,
        "encoder": mode,
        "with_s": a,
        "without_s": b,
        "ratio": a / b,
        "cpu_ratio": statistics.median(c_on) / statistics.median(c_off),
        "run_cpu_ratio": statistics.median(p_on) / statistics.median(c_off),
        "mcap_mb": sizes.get("run.mcap", 0) / 1e6,
        "rrd_mb": sizes.get("run.rrd", 0) / 1e6,
    }


def _timed(fn: Callable[..., object], *args: object, **kwargs: object) -> tuple[float, float, float]:
    """Wall time, CPU time and this process's own CPU time [s] of one call ``fn(*args, **kwargs)``
    (the arguments are made before). The CPU time adds that of the child processes the call waited
    for (the recorder process)."""
    t0, c0, own0 = time.perf_counter(), _children_cpu(), time.process_time()
    fn(*args, **kwargs)
    own = time.process_time() - own0
    return time.perf_counter() - t0, own + _children_cpu() - c0, own


def _children_cpu() -> float:
    """CPU time of this process's waited-for children (``os.times``, in clock ticks)."""
    t = os.times()
    return t.children_user + t.children_system


def _recorded_run(
    recorders_for: Callable[..., Any], cfg: RunConfig, run_dir: Path, meta: RunMeta, ctrl: Controller, plant: "Plant"
) -> None:
    """One ``simulate`` with both recorders (in ``record.encoder``'s mode), opened and closed
    around it (case 2's timed unit)."""
    from .sim import simulate

    with recorders_for(run_dir, mcap=True, rerun=True, encoder=cfg.record.encoder) as rec:
        rec.open(run_dir, meta)
        res = simulate(cfg, recorder=rec, controller=ctrl, plant=plant)
        rec.close(res.summary)


def _recorders_line(tag: str, r: dict[str, float], goal: float) -> str:
    return (
        f"({tag}) loop with recorders, N = {r['n']}, {r['duration']:g} s, record.every = {r['every']}, "
        f"encoder {r['encoder']}: MCAP + rerun "
        f"{r['with_s']:.3f} s / without {r['without_s']:.3f} s = {r['ratio']:.2f}x   (goal <= {goal:g}x; "
        f"CPU time {r['cpu_ratio']:.2f}x, of the run's process alone {r['run_cpu_ratio']:.2f}x); "
        f"run.mcap {r['mcap_mb']:.1f} MB, run.rrd {r['rrd_mb']:.1f} MB   (goal <= 40 MB each)"
    )


def batched_vs_sequential(cfg: RunConfig, seeds: int, repeats: int, seq_repeats: int) -> dict[str, float]:
    """A ``seeds``-replica Monte Carlo in one batched model against ``seeds`` single runs, in-process."""
    from .montecarlo import replica_config, run_replicas
    from .sim import simulate

    batched = _median_time(lambda: run_replicas(cfg, seeds, workers=1, batch=seeds), repeats)
    seq = _median_time(lambda: [simulate(replica_config(cfg, r)) for r in range(seeds)], seq_repeats)
    return {"seeds": seeds, "batched_s": batched, "sequential_s": seq, "speedup": seq / batched}


def batched_sweep_vs_per_point(grid: dict[str, list[float]] | None, duration: float) -> dict[str, float]:
    """``sweep`` end to end (no plot, no reference run, one process): each grid point its own run
    against the points batched as replica blocks of one model per group (experiments/sweep.py)."""
    from .config import load
    from .experiments.sweep import DEFAULT_GRID, sweep

    g = DEFAULT_GRID if grid is None else grid
    base = load(preset="tuned", overrides={"sim.duration": duration, "record.mcap": False, "record.rerun": False})
    with tempfile.TemporaryDirectory(prefix="etc-bench-") as tmp:
        t0 = time.perf_counter()
        _, rows_b = sweep(base, g, parent=Path(tmp), workers=1, progress=False, plot=False, batched=True)
        t_b = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, rows_s = sweep(base, g, parent=Path(tmp), workers=1, progress=False, plot=False, batched=False)
        t_s = time.perf_counter() - t0
    return {
        "points": len(rows_s),
        "duration": duration,
        "per_point_s": t_s,
        "batched_s": t_b,
        "speedup": t_s / t_b,
        "identical": repr(rows_s) == repr(rows_b),
    }


def peak_memory(cfg: RunConfig) -> dict[str, float]:
    """Peak numpy/Python allocation (tracemalloc) of one run of ``cfg``, and the process peak RSS."""
    from .sim import simulate

    plant = _PLANTS.pop(cfg.digest(), None)
    tracemalloc.start()
    simulate(cfg, plant=plant)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux → MiB
    return {
        "n": cfg.scene.n_followers,
        "duration": cfg.sim.duration,
        "tracemalloc_peak_mib": peak / 2**20,
        "process_peak_rss_mib": rss,
    }


def bench(quick: bool = False, echo: Callable[[str], None] = print) -> dict[str, object]:
    """Run every case; print as it goes; return the numbers."""
    plan = QUICK if quick else FULL
    out: dict[str, object] = {"quick": quick}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        r1 = loop_vs_floor(_cfg(3, plan.paper_duration), plan.repeats)
        out["paper_vs_floor"] = r1
        echo(
            f"(1) paper scene, {r1['duration']:g} s, full controller vs physics-only floor: "
            f"{r1['run_s']:.3f} s / {r1['floor_s']:.4f} s = {r1['ratio']:.1f}x   (goal <= 3x)"
        )
        n_rec, d_rec = plan.recorders_n
        few = max(1, plan.repeats - 2)  # repeats of the large cases
        for key, tag, cfg, repeats, every, goal in (  # (2) the paper scene, (2b) a large N, sparser
            ("recorders", "2", _cfg(3, plan.paper_duration), plan.repeats, None, 1.3),
            ("recorders_large", "2b", _cfg(n_rec, d_rec, graph="chain"), few, RECORD_EVERY_LARGE, 1.5),
        ):
            out[key] = r2 = recorders_vs_none(cfg, repeats, every=every)
            echo(_recorders_line(tag, r2, goal))
            if key == "recorders":  # the other record.encoder too: what auto chose is load-dependent
                other = "inline" if r2["encoder"] == "process" else "process"
                out["recorders_" + other] = r2o = recorders_vs_none(cfg, repeats, every=every, encoder=other)
                echo(_recorders_line(f"{tag}{other[0]}", r2o, goal))
        large = []
        for n, dur in zip(plan.large_n, plan.large_duration):
            r3 = loop_vs_floor(_cfg(n, dur, graph="chain"), few if n >= 1000 else plan.repeats)
            large.append(r3)
            echo(
                f"(3) N = {n}, chain, {dur:g} s: {r3['run_s']:.3f} s / floor {r3['floor_s']:.3f} s = "
                f"{r3['ratio']:.2f}x   (goal <= 1.3x; plant build {r3['build_s']:.1f} s, not timed)"
            )
        out["large"] = large
        r4 = batched_vs_sequential(_cfg(3, plan.mc_duration), plan.mc_seeds, plan.repeats, plan.mc_sequential_repeats)
        out["montecarlo"] = r4
        echo(
            f"(4) {r4['seeds']}-seed Monte Carlo, {plan.mc_duration:g} s: sequential {r4['sequential_s']:.2f} s / "
            f"batched {r4['batched_s']:.2f} s = {r4['speedup']:.1f}x faster   (goal >= 20x)"
        )
        n_big, d_big = plan.large_n[-1], plan.large_duration[-1]
        r5 = peak_memory(_cfg(n_big, d_big, graph="chain"))
        out["memory"] = r5
        echo(
            f"(5) peak memory, N = {n_big}, {d_big:g} s: numpy/Python {r5['tracemalloc_peak_mib']:.0f} MiB "
            f"(tracemalloc), process peak RSS {r5['process_peak_rss_mib']:.0f} MiB   (goal <= 1024 MiB)"
        )
        r6 = batched_sweep_vs_per_point(plan.sweep_grid, plan.sweep_duration)
        out["sweep"] = r6
        echo(
            f"(6) sweep, {r6['points']} points, {r6['duration']:g} s, one process: per point {r6['per_point_s']:.2f} s / "
            f"batched {r6['batched_s']:.2f} s = {r6['speedup']:.1f}x faster, rows "
            f"{'bit-identical' if r6['identical'] else 'DIFFERENT'}   (goal >= 10x)"
        )
        big = large[-1]
        out["scene_build"] = {"n": big["n"], "build_s": big["build_s"]}
        echo(
            f"(7) building the N = {big['n']} scene (compose + compile + plant): {big['build_s']:.1f} s"
            f"   (goal <= 5 s at N = 3000)"
        )
    return out


__all__ = ["bench", "loop_vs_floor", "physics_floor", "recorders_vs_none", "batched_vs_sequential"]
