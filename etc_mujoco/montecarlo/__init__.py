"""Batched Monte Carlo: M noise realisations of one scenario, for the paper's mean-square claims.

The theorem bounds the errors *in mean square* (SGUUB in m.s.: E[‖z‖²] is ultimately bounded);
one noisy run shows nothing about that. ``etc-mujoco montecarlo --seeds M`` runs M realisations
and estimates, at every control period t_k,

.. math::
    \\widehat{E}[e^2](t_k) = \\frac{1}{M}\\sum_{r=1}^{M} \\frac{1}{N}\\sum_{i=1}^{N} e_{r,i}(t_k)^2,\\qquad
    \\widehat{E}[z^2](t_k) = \\frac{1}{M}\\sum_{r} \\frac{1}{N}\\sum_{i} \\lVert z_{r,i}(t_k)\\rVert^2

with bands (5–95 % quantiles over replicas of the follower-mean, and the standard error of the
mean), the distributions of each follower's trigger rate and RMS error after the transient, and
the fraction of runs that stay within a bound after the transient.

**Batching.** Replicas are extra, physically independent arms in one MuJoCo model: a batch of
M_b replicas is one run with N·M_b followers, adjacency blockdiag(𝒜, …, 𝒜) = I_{M_b} ⊗ 𝒜 and
pinning (b, …, b) — no edge joins two replicas, so replica r's dynamics are exactly its own.

**Seeds.** Replica r (0-based) uses seed ``base_seed + r``: its Wiener increments come from
``default_rng(base_seed + r)`` (a :class:`~etc_mujoco.plant.noise.NormalSource` block of its own) and,
with ``scene.theta0_spread > 0``, its θ(0) from ``default_rng([base_seed + r, 2])`` — exactly what
``etc-mujoco run --seed base_seed+r`` uses, so replica r *is* that single run, bit for bit:
every replica block sits at the single run's base positions (the layout repeats every N
followers; the blocks overlap, which only models without contacts allow — with contacts the
replicas are spaced apart and agree to rounding, ~1e-15 rad at first); tests/system/test_scale.py
checks it. The graph is the scenario's, built once from the base seed (a ``tree``
graph is the same tree in every replica).

**Determinism.** Per-replica results do not depend on the batch a replica ran in (elementwise
numpy and block-diagonal products give the same bits whatever the batch size) and the statistics
are reduced in replica order in the parent process, so the same base seed gives identical
statistics for any ``--workers`` and any ``--batch``.

A batch in which some replica diverges stops as a whole; its replicas are then rerun one by one,
so the diverged ones are identified and the others complete.

Modules: :mod:`~etc_mujoco.montecarlo.batch` (replicas as one model), :mod:`~etc_mujoco.montecarlo.replicas`
(per-replica statistics, streamed), :mod:`~etc_mujoco.montecarlo.statistics` (across replicas, the
verdict), :mod:`~etc_mujoco.montecarlo.outputs` (CSV, figure, summaries); :func:`montecarlo` runs all four.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from ..config import MAX_FOLLOWER_STEPS_WITHOUT_FORCE, RunConfig, default_logs_dir, work_estimate
from ..config.work import available_memory
from ..errors import ConfigError
from ..runtime.executor import Executor, LocalExecutor
from .batch import MAX_BATCH_FOLLOWERS, batched_config, block_graph, replica_config, simulate_batch
from .outputs import write_outputs
from .replicas import BatchStats, auto_batch, batch_stats, run_batch, run_replicas, split
from .statistics import GROWTH_LIMIT, Q_HI, Q_LO, STAT_COLUMNS, statistics, verdict


def montecarlo(
    cfg: RunConfig,
    m: int,
    *,
    workers: int = 1,
    batch: int = 0,
    bound: float = 0.5,
    base: Path | None = None,
    out: Path | None = None,
    progress: bool = False,
    executor: Executor | None = None,
) -> tuple[Path, dict]:
    """Run, reduce and write a Monte Carlo study; (run directory, statistics)."""
    from ..runtime.rundir import new_run_dir, result_directory

    ex = executor if executor is not None else LocalExecutor(workers)
    workers = ex.workers
    if batch <= 0:
        batch = auto_batch(cfg, m, workers)
    parent = Path(out) if out is not None else default_logs_dir()
    wall0 = time.perf_counter()
    # Above STORE_ABOVE replica-periods the per-replica rows live in memory-mapped files in a
    # temporary folder (removed afterwards, also after Ctrl-C): bounded memory for any --seeds.
    with tempfile.TemporaryDirectory(prefix="etc-mc-") as tmp:
        store = Path(tmp) if m * cfg.sim.n_steps > STORE_ABOVE else None
        st = run_replicas(cfg, m, batch=batch, base=base, progress=progress, executor=ex, store=store)
        wall = time.perf_counter() - wall0
        stats = statistics(cfg, st, bound)
        run_dir = new_run_dir(parent, f"mc-{cfg.controller.preset}-s{cfg.sim.seed}-M{m}")
        with result_directory(run_dir):  # cut short: renamed NAME.partial and named in the error
            write_outputs(run_dir, cfg, st, stats, workers=workers, batch=batch, wall=wall)
        del st  # close the maps before the folder goes
    return run_dir, stats


#: Bytes the parent holds per replica and follower (its trigger rate and RMS error, float64) and
#: per replica (max |e|, the diverged flag, its index).
BYTES_PER_REPLICA_FOLLOWER, BYTES_PER_REPLICA = 16, 17


def check_montecarlo_work(cfg: RunConfig, m: int, *, force: bool = False) -> None:
    """A ConfigError naming ``--seeds`` when ``m`` replicas of ``cfg`` exceed what one run may
    take (:func:`~etc_mujoco.config.check_work`): physics steps × followers over all replicas (a
    lower bound of one physics step per period while the model's step is unknown), the memory of
    the per-replica statistics, and the disk of their memory-mapped rows (above STORE_ABOVE).
    ``force`` (``--force``) lifts all three."""
    if force:
        return
    n, k = cfg.scene.n_followers, cfg.sim.n_steps
    est = work_estimate(cfg)
    per_run = est["follower_steps"] or est["periods"] * n
    if m * per_run > MAX_FOLLOWER_STEPS_WITHOUT_FORCE:
        raise ConfigError(
            f"--seeds {m}: this Monte Carlo takes at least {m * per_run:.3g} physics steps x followers "
            f"({m} replicas x {per_run:.3g}), more than {MAX_FOLLOWER_STEPS_WITHOUT_FORCE:.0e}: hours of wall "
            "time; lower --seeds, or pass --force"
        )
    rows = 2 * 8 * float(m) * k  # Ê[e²], Ê[z²] per replica and period
    memory = m * (n * BYTES_PER_REPLICA_FOLLOWER + BYTES_PER_REPLICA) + (rows if m * k <= STORE_ABOVE else 0)
    free = available_memory()
    if free is not None and memory > free:
        raise ConfigError(
            f"--seeds {m}: the statistics of {m} replicas need about {memory / 2**30:.3g} GiB of memory, "
            f"more than the {free / 2**30:.3g} GiB available; lower --seeds, or pass --force"
        )
    disk = shutil.disk_usage(tempfile.gettempdir()).free
    if m * k > STORE_ABOVE and rows > disk:
        raise ConfigError(
            f"--seeds {m}: the per-replica rows need {rows / 2**30:.3g} GiB in {tempfile.gettempdir()}, "
            f"more than its {disk / 2**30:.3g} GiB free; lower --seeds, or pass --force"
        )


#: Replica × period count above which :func:`montecarlo` keeps Ê[e²], Ê[z²] per replica in
#: memory-mapped files instead of memory (2 × 8 bytes each: 10⁶ ≈ 16 MB).
STORE_ABOVE = 1_000_000


__all__ = [
    "check_montecarlo_work",
    "montecarlo",
    "simulate_batch",
    "run_replicas",
    "statistics",
    "verdict",
    "batched_config",
    "block_graph",
    "replica_config",
    "write_outputs",
    "BatchStats",
    "batch_stats",
    "run_batch",
    "split",
    "auto_batch",
    "MAX_BATCH_FOLLOWERS",
    "STORE_ABOVE",
    "STAT_COLUMNS",
    "GROWTH_LIMIT",
    "Q_LO",
    "Q_HI",
]
