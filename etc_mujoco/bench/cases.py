"""``etc-mujoco bench``: the simulation measured against its own floor, as ratios.

Everything runs in this one process; each number is the median of repeated runs (the machine is
shared, timings are noisy). Cases:

1. the paper scene (3 followers, 15 s, full controller, no recorders) against a *physics-only*
   loop that calls ``mj_step`` on the same compiled model the same number of times (the floor);
2. the recorders' cost per MCAP message — the MCAP recorder alone and both recorders, writing one
   captured N = 3 run — against the Foxglove SDK logging the same bytes on the same channels (the
   *SDK floor*; :mod:`etc_mujoco.bench.recorders`); 2i/2p. the loop with both recorders (opened and
   closed inside the timing) against without (``simulate`` on one plant built outside the timing),
   in each ``record.encoder`` mode, and the file sizes (no goal); 2b. the same at N = 300 (chain,
   15 s) with ``record.every = RECORD_EVERY_LARGE``;
3. N = 300 and N = 3000 followers (chain graph) against their physics-only floors;
4. a 100-seed Monte Carlo batched into one model against 100 sequential single runs (both end to
   end: building the plant(s) included), and against the engine's own floor: the same replica-steps
   of one replica's model through ``mujoco.rollout`` (open loop, one thread, as the batched run);
5. the peak memory of the largest case (process peak RSS, and numpy's peak from tracemalloc).

``--quick`` shrinks everything (fewer repeats, shorter runs, N = 30 and 300, 10 seeds) so the
command runs in the test suite. Timings are printed, never asserted. docs/performance.md records
the measured numbers.
"""

from __future__ import annotations

import resource
import statistics
import tempfile
import time
import tracemalloc
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..config import OUTPUTS, RunConfig
from ..errors import ParameterConditionWarning
from .recorders import recorders_line, recorders_vs_none, recorders_vs_sdk, sdk_line

if TYPE_CHECKING:
    from ..plant.plant import Plant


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
    over: dict[str, object] = {"sim.duration": duration, **{f"record.{name}": record for name in OUTPUTS}}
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
    from ..plant.plant import Plant
    from ..sim import simulate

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


def rollout_floor(cfg: RunConfig, replicas: int) -> tuple[Callable[[], object], dict[str, Any]]:
    """The engine's own floor of a Monte Carlo: ``replicas`` open-loop rollouts of one replica's
    model, ``n_steps · n_substeps`` physics steps each, through ``mujoco.rollout`` (zero control,
    one ``MjData``: the calling thread alone, like the batched Monte Carlo with one worker), from
    the run's initial state, into a state output allocated here (outside any timing). Returns the
    call to time and what it does; after a call ``info["end_time"]()`` is the earliest replica's
    final time (the state's first entry)."""
    import mujoco
    from mujoco import rollout

    from ..plant.plant import Plant
    from ..plant.ranges import start_positions
    from ..sim import initial_positions

    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    plant.reset(start_positions(plant, initial_positions(cfg))[0], np.asarray(cfg.per_follower("scene", "theta_dot0")))
    m, spec = plant.model, mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, plant.data, x0, spec)
    nstep = cfg.sim.n_steps * plant.n_substeps
    init, state = np.tile(x0, (replicas, 1)), np.empty((replicas, nstep, x0.size))
    data = mujoco.MjData(m)
    info = {"replicas": replicas, "steps": nstep, "end_time": lambda: float(state[:, -1, 0].min())}
    return (lambda: rollout.rollout(m, data, init, nstep=nstep, state=state)), info


def batched_vs_sequential(cfg: RunConfig, seeds: int, repeats: int, seq_repeats: int) -> dict[str, Any]:
    """A ``seeds``-replica Monte Carlo in one batched model against ``seeds`` single runs, in-process,
    and against :func:`rollout_floor` of the same replica-steps (the batched run and the floor
    alternated, medians of ``repeats``)."""
    from ..montecarlo import replica_config, run_replicas
    from ..sim import simulate

    floor, info = rollout_floor(cfg, seeds)
    t_batched, t_floor = [], []
    for _ in range(repeats):
        t_batched.append(_median_time(lambda: run_replicas(cfg, seeds, workers=1, batch=seeds), 1))
        t_floor.append(_median_time(floor, 1))
    batched, rolled = statistics.median(t_batched), statistics.median(t_floor)
    seq = _median_time(lambda: [simulate(replica_config(cfg, r)) for r in range(seeds)], seq_repeats)
    return {
        "seeds": seeds,
        "batched_s": batched,
        "sequential_s": seq,
        "speedup": seq / batched,
        "replicas": info["replicas"],
        "steps": info["steps"],
        "rollout_s": rolled,
        "end_time": info["end_time"](),
        "floor_ratio": batched / rolled,
    }


def batched_sweep_vs_per_point(grid: dict[str, list[float]] | None, duration: float) -> dict[str, float]:
    """``sweep`` end to end (no plot, no reference run, one process): each grid point its own run
    against the points batched as replica blocks of one model per group (experiments/sweep.py)."""
    from ..config import load, without_recording
    from ..experiments.sweep import DEFAULT_GRID, sweep

    g = DEFAULT_GRID if grid is None else grid
    base = without_recording(load(preset="tuned", overrides={"sim.duration": duration}))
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
    from ..sim import simulate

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


def _recorder_cases(plan: BenchPlan, out: dict[str, object], echo: Callable[[str], None]) -> None:
    """(2) per message against the SDK; (2i)/(2p) the loop with recorders in each encoder mode (what
    ``auto`` picks first); (2b) a large N."""
    from ..recording.factory import encoder_mode

    n_rec, d_rec = plan.recorders_n
    few = max(1, plan.repeats - 2)
    out["recorders_sdk"] = r2 = recorders_vs_sdk(_cfg(3, plan.paper_duration), plan.repeats)
    echo(sdk_line(r2))
    first = encoder_mode("auto", every=1)  # what auto picks now first, then the other mode
    for mode in (first, "inline" if first == "process" else "process"):
        out[f"recorders_{mode}"] = r = recorders_vs_none(_cfg(3, plan.paper_duration), plan.repeats, encoder=mode)
        echo(recorders_line(f"2{mode[0]}", r, None))
    out["recorders_large"] = r = recorders_vs_none(_cfg(n_rec, d_rec, graph="chain"), few, every=RECORD_EVERY_LARGE)
    echo(recorders_line("2b", r, 1.5))


def _montecarlo_case(plan: BenchPlan, out: dict[str, object], echo: Callable[[str], None]) -> None:
    """(4) batched against sequential, and against the engine's floor (``mujoco.rollout``)."""
    mc_cfg = _cfg(3, plan.mc_duration)
    r4 = batched_vs_sequential(mc_cfg, plan.mc_seeds, plan.repeats, plan.mc_sequential_repeats)
    out["montecarlo"] = r4
    echo(
        f"(4) {r4['seeds']}-seed Monte Carlo, {plan.mc_duration:g} s: sequential {r4['sequential_s']:.2f} s / "
        f"batched {r4['batched_s']:.2f} s = {r4['speedup']:.1f}x faster   (goal >= 20x); batched vs the engine's "
        f"floor (mujoco.rollout, {r4['replicas']} x {r4['steps']} steps, open loop, 1 thread) "
        f"{r4['rollout_s']:.2f} s = {r4['floor_ratio']:.2f}x   (goal <= 1.5x)"
    )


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
        _recorder_cases(plan, out, echo)
        few = max(1, plan.repeats - 2)  # repeats of the large cases
        large = []
        for n, dur in zip(plan.large_n, plan.large_duration):
            r3 = loop_vs_floor(_cfg(n, dur, graph="chain"), few if n >= 1000 else plan.repeats)
            large.append(r3)
            echo(
                f"(3) N = {n}, chain, {dur:g} s: {r3['run_s']:.3f} s / floor {r3['floor_s']:.3f} s = "
                f"{r3['ratio']:.2f}x   (goal <= 1.3x; plant build {r3['build_s']:.1f} s, not timed)"
            )
        out["large"] = large
        _montecarlo_case(plan, out, echo)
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


__all__ = [
    "batched_vs_sequential",
    "bench",
    "loop_vs_floor",
    "physics_floor",
    "recorders_vs_none",
    "recorders_vs_sdk",
    "rollout_floor",
]
