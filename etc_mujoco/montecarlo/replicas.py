"""Running the replicas: each batch reduced to per-replica statistics (:class:`BatchStats`) in
the worker, streamed into their rows in replica order (:func:`run_replicas`)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..config import RunConfig
from ..errors import ParameterConditionWarning
from ..runtime.executor import Executor, LocalExecutor
from .batch import MAX_BATCH_FOLLOWERS, simulate_batch

FloatArray = npt.NDArray[np.float64]


@dataclass
class BatchStats:
    """What the parent needs of a batch, per replica (row r ↔ ``replicas[r]``).

    Attributes:
        replicas: 0-based replica indices, ``(M_b,)``.
        e2, z2: follower-mean e² and ‖z‖² per period, ``(M_b, K)`` (NaN after a divergence).
        rate, value_rate, rms: per-follower trigger rate (event savings), value savings
            (1 − values sent / periods) and RMS error after the transient, ``(M_b, N)``.
        max_e: max |e_i(t)| over followers and t ≥ settle_after, ``(M_b,)`` (inf if diverged).
        diverged: ``(M_b,)`` bool; errors: one message per diverged replica.
    """

    replicas: npt.NDArray[np.int64]
    e2: FloatArray
    z2: FloatArray
    rate: FloatArray
    value_rate: FloatArray
    rms: FloatArray
    max_e: FloatArray
    diverged: npt.NDArray[np.bool_]
    errors: list[str]

    @staticmethod
    def concat(parts: list["BatchStats"]) -> "BatchStats":
        parts = sorted(parts, key=lambda p: int(p.replicas[0]))
        return BatchStats(
            *(
                np.concatenate([getattr(p, f) for p in parts])  # type: ignore[misc,arg-type]
                for f in ("replicas", "e2", "z2", "rate", "value_rate", "rms", "max_e", "diverged")
            ),
            errors=[e for p in parts for e in p.errors],
        )


def batch_stats(cfg: RunConfig, replicas: list[int], result) -> BatchStats:
    """Reduce a batched result to :class:`BatchStats` (per replica, nothing across replicas)."""
    n, m, steps = cfg.scene.n_followers, len(replicas), cfg.sim.n_steps
    tr = result.trajectory
    k = tr.length
    e = tr.error(cfg.metrics.error).reshape(k, m, n)  # (K, M_b, N)
    zz = np.sum(tr.z**2, axis=2).reshape(k, m, n)  # ‖z_i‖² = Σ_k z_{i,k}²
    e2 = np.full((m, steps), np.nan)
    z2 = np.full((m, steps), np.nan)
    e2[:, :k] = np.mean(e**2, axis=2).T
    z2[:, :k] = np.mean(zz, axis=2).T
    rows = result.summary["followers"]
    rate = np.array([row.get("rate", np.nan) for row in rows], float).reshape(m, n)
    value_rate = np.array([row.get("value_rate", np.nan) for row in rows], float).reshape(m, n)
    rms = np.array(
        [np.nan if row.get("rms_error_after") is None else row["rms_error_after"] for row in rows], float
    ).reshape(m, n)
    after = tr.t >= cfg.metrics.settle_after
    max_e = np.abs(e[after]).max(axis=(0, 2)) if np.any(after) else np.zeros(m)
    diverged = np.full(m, result.status == "diverged")
    errors = [f"replica {r} (seed {cfg.sim.seed + r}): {result.error}" for r in replicas] if diverged.any() else []
    max_e = np.where(diverged, np.inf, max_e)
    return BatchStats(np.asarray(replicas, np.int64), e2, z2, rate, value_rate, rms, max_e, diverged, errors)


def run_batch(job: tuple[RunConfig, list[int], Path | None]) -> BatchStats:
    """Simulate one batch and reduce it; a diverged batch is rerun replica by replica."""
    cfg, replicas, base = job
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        result = simulate_batch(cfg, replicas, base)
        if result.status == "interrupted":  # Ctrl-C in this process: no statistics from a cut batch
            raise KeyboardInterrupt
        if result.status == "diverged" and len(replicas) > 1:
            return BatchStats.concat([run_batch((cfg, [r], base)) for r in replicas])
    return batch_stats(cfg, replicas, result)


def split(m: int, batch: int) -> list[list[int]]:
    """Replicas 0 … m−1 in consecutive batches of at most ``batch``."""
    return [list(range(s, min(m, s + batch))) for s in range(0, m, batch)]


def auto_batch(cfg: RunConfig, m: int, workers: int) -> int:
    """Replicas per batched model: ⌈m / workers⌉, at most MAX_BATCH_FOLLOWERS / N."""
    return max(1, min(math.ceil(m / workers), MAX_BATCH_FOLLOWERS // cfg.scene.n_followers))


def run_replicas(
    cfg: RunConfig,
    m: int,
    *,
    workers: int = 1,
    batch: int = 0,
    base: Path | None = None,
    progress: bool = False,
    executor: Executor | None = None,
    store: Path | None = None,
) -> BatchStats:
    """Run replicas 0 … m−1 of ``cfg`` (seeds base+r) through ``executor`` (default: the local pool
    with ``workers`` processes); stats in replica order.

    ``batch`` = replicas per batched model (0: :func:`auto_batch` for the executor's workers).
    **Streaming:** each batch's statistics are written into their rows as the batch finishes
    (no list of batches, no trajectory kept: a worker reduces its batch before returning it).
    With ``store`` (a folder) the two (M, K) arrays Ê[e²], Ê[z²] per replica are memory-mapped
    files there (``e2.f64``, ``z2.f64``), so memory stays bounded for any M (10,000 seeds × 1500
    periods: 240 MB on disk); the per-follower arrays (M, N) stay in memory.
    """
    if m < 1:
        raise ValueError(f"--seeds must be >= 1, got {m!r}")
    ex = executor if executor is not None else LocalExecutor(workers)
    if batch <= 0:
        batch = auto_batch(cfg, m, ex.workers)
    n, steps = cfg.scene.n_followers, cfg.sim.n_steps

    def rows(name: str) -> FloatArray:
        if store is None:
            return np.empty((m, steps))
        return np.lib.format.open_memmap(Path(store) / f"{name}.npy", mode="w+", dtype=np.float64, shape=(m, steps))

    st = BatchStats(
        np.arange(m, dtype=np.int64),
        rows("e2"),
        rows("z2"),
        np.empty((m, n)),
        np.empty((m, n)),
        np.empty((m, n)),
        np.empty(m),
        np.zeros(m, bool),
        [],
    )
    errors: dict[int, list[str]] = {}
    jobs = [(cfg, reps, base) for reps in split(m, batch)]
    for _, part in ex.imap(
        run_batch, jobs, "monte carlo", progress=progress, weights=[len(j[1]) for j in jobs], unit="seed"
    ):
        r = part.replicas
        for f in ("e2", "z2", "rate", "value_rate", "rms", "max_e", "diverged"):
            getattr(st, f)[r] = getattr(part, f)
        errors[int(r[0])] = part.errors
    st.errors = [e for k in sorted(errors) for e in errors[k]]
    return st


__all__ = ["BatchStats", "batch_stats", "run_batch", "split", "auto_batch", "run_replicas"]
