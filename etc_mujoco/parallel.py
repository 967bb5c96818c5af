"""One process pool for every command that runs many simulations (reproduce, sweep, montecarlo).

Ctrl-C belongs to the parent: pool workers ignore SIGINT, run without the loop's deferred
interrupts (:func:`etc_mujoco.interrupts.deferred_interrupts` is a no-op in a worker), and die on the
pool's SIGTERM, so an interrupted command stops at once instead of waiting on workers that
politely finish their period and then block writing a large result into a full pipe. In the
parent (and with one worker) an interrupted simulation raises ``KeyboardInterrupt`` from the job
function, so no half-interrupted result is ever reported as complete.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from typing import Any, Callable, Sequence


def default_workers() -> int:
    """All cores."""
    return os.cpu_count() or 1


def _worker_init() -> None:
    from . import interrupts

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal's Ctrl-C reaches the parent only
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # pool.terminate() ends a worker at once
    interrupts.mark_pool_worker()


def _indexed_call(item: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    fn, i, job = item
    return i, fn(job)


def pool_map(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int, label: str, *,
             progress: bool = True, weights: Sequence[int] | None = None, unit: str = "run") -> list[Any]:
    """``[fn(j) for j in jobs]`` on ``workers`` processes (in this process when 1), in job order.

    ``fn`` must be a picklable module-level function. The progress bar (tqdm, on stderr) advances
    by ``weights[i]`` when job i finishes (default 1 each).
    """
    from tqdm import tqdm

    results: list[Any] = [None] * len(jobs)
    w = list(weights) if weights is not None else [1] * len(jobs)
    with tqdm(total=sum(w), desc=label, unit=unit, file=sys.stderr, disable=not progress,
              dynamic_ncols=True) as bar:
        if workers <= 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                results[i] = fn(job)
                bar.update(w[i])
            return results
        pool = multiprocessing.get_context("spawn").Pool(processes=min(workers, len(jobs)), initializer=_worker_init)
        try:
            for i, res in pool.imap_unordered(_indexed_call, [(fn, i, j) for i, j in enumerate(jobs)]):
                results[i] = res
                bar.update(w[i])
            pool.close()
        except BaseException:
            pool.terminate()  # Ctrl-C / SIGTERM / a worker's error: stop the others at once
            raise
        finally:
            pool.join()
    return results
