"""Executors: one interface for "run these jobs" (reproduce, sweep, montecarlo, tune).

Two implementations:

* :class:`LocalExecutor` (the default, no extra install): a process pool on this machine (in this
  process with one worker). Ctrl-C belongs to the parent: pool workers ignore SIGINT, run without
  the loop's deferred interrupts (:func:`etc_mujoco.runtime.interrupts.deferred_interrupts` is a no-op in a
  worker) and die on the pool's SIGTERM, so an interrupted command stops at once instead of
  waiting on workers that finish their period and then block writing a large result into a full
  pipe. In the parent (and with one worker) an interrupted simulation raises
  ``KeyboardInterrupt`` from the job function, so no half-interrupted result is ever reported.
* :class:`RayExecutor` (``--executor ray``, ``pip install 'etc-mujoco[ray]'``): one Ray task per
  job on a local Ray (started here and shut down afterwards) or an existing cluster
  (``--ray-address ADDRESS|auto``). Ctrl-C cancels every submitted task (``ray.cancel(force=True)``)
  and re-raises ``KeyboardInterrupt`` (exit 130). A task whose worker process or node dies is
  retried by Ray (:data:`RAY_RETRIES` times); if it still cannot finish, the whole command stops
  with an :class:`ExecutorError` naming the job — a job is never silently dropped.

Both run the same job function on the same inputs, so results are bit for bit those of the local
pool whichever executor and worker count ran them (tests/test_executor.py), provided every Ray
node has the same etc-mujoco, numpy and MuJoCo versions (:meth:`RayExecutor.check_versions`).
Results are always returned in job order; :meth:`Executor.imap` also yields them as they finish
(``(index, result)``), for callers that reduce a stream (Monte Carlo) instead of keeping a list.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import signal
import sys
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Self

from ..errors import ConfigError, EtcError
from .ray_probe import probe_ray_address

#: How often Ray resubmits a task whose worker process (or node) died before giving up on it.
RAY_RETRIES = 3

EXECUTORS = ("local", "ray")


class ExecutorError(EtcError):
    """A job could not be run: its worker was lost more often than the retries allow, or the
    executor itself failed (a Ray cluster that cannot be reached)."""

    exit_code = 1


def default_workers() -> int:
    """All cores."""
    return os.cpu_count() or 1


class Executor(ABC):
    """Runs ``fn(job)`` for every job; ``fn`` must be a picklable module-level function."""

    name: str = ""

    @property
    @abstractmethod
    def workers(self) -> int:
        """How many jobs run at the same time (callers size their batches by it)."""

    @abstractmethod
    def imap(
        self,
        fn: Callable[[Any], Any],
        jobs: Sequence[Any],
        label: str,
        *,
        progress: bool = True,
        weights: Sequence[int] | None = None,
        unit: str = "run",
    ) -> Iterator[tuple[int, Any]]:
        """``(i, fn(jobs[i]))`` for every job, in the order they finish; a tqdm bar on stderr
        advances by ``weights[i]`` (default 1) when job i finishes. Stopping the iteration early
        (or an exception) stops the jobs still running."""

    def map(
        self,
        fn: Callable[[Any], Any],
        jobs: Sequence[Any],
        label: str,
        *,
        progress: bool = True,
        weights: Sequence[int] | None = None,
        unit: str = "run",
    ) -> list[Any]:
        """``[fn(j) for j in jobs]``, in job order."""
        results: list[Any] = [None] * len(jobs)
        for i, res in self.imap(fn, jobs, label, progress=progress, weights=weights, unit=unit):
            results[i] = res
        return results

    def close(self) -> None:  # noqa: B027 - optional hook: most executors hold nothing to release
        """Release what the executor started (a local Ray instance)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> str:
        return f"{self.name}, {self.workers} worker(s)"


def _bar(jobs: Sequence[Any], weights: Sequence[int] | None, label: str, unit: str, progress: bool):
    from tqdm import tqdm

    w = list(weights) if weights is not None else [1] * len(jobs)
    return w, tqdm(total=sum(w), desc=label, unit=unit, file=sys.stderr, disable=not progress, dynamic_ncols=True)


# --------------------------------------------------------------------------------------------
# Local process pool
# --------------------------------------------------------------------------------------------


#: Signals held back while the pool's processes start (test_pool_workers_start_with_stop_signals_held):
#: a Ctrl-C that lands while the parent is still sending a new worker its start-up data, or while the
#: worker is still bootstrapping, would otherwise leave that worker printing a traceback (EOFError or
#: KeyboardInterrupt in multiprocessing's spawn_main). Spawned workers inherit the mask.
START_HELD = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})


def _worker_init() -> None:
    from . import interrupts

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal's Ctrl-C reaches the parent only
    signal.signal(signal.SIGHUP, signal.SIG_IGN)  # so does its hangup
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # pool.terminate() ends a worker at once
    signal.pthread_sigmask(signal.SIG_UNBLOCK, START_HELD)  # a held Ctrl-C/hangup is dropped, a SIGTERM ends it
    interrupts.mark_pool_worker()


def _indexed_call(item: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    fn, i, job = item
    return i, fn(job)


class LocalExecutor(Executor):
    """``workers`` spawned processes on this machine; in this process when 1 (or one job)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        w = default_workers() if workers is None else int(workers)
        if w < 1:
            raise ConfigError(f"--workers must be >= 1, got {workers!r}")
        self._workers = w

    @property
    def workers(self) -> int:
        return self._workers

    def imap(
        self,
        fn: Callable[[Any], Any],
        jobs: Sequence[Any],
        label: str,
        *,
        progress: bool = True,
        weights: Sequence[int] | None = None,
        unit: str = "run",
    ) -> Iterator[tuple[int, Any]]:
        w, bar = _bar(jobs, weights, label, unit, progress)
        with bar:
            if self._workers <= 1 or len(jobs) <= 1:
                for i, job in enumerate(jobs):
                    res = fn(job)
                    bar.update(w[i])
                    yield i, res
                return
            ctx = multiprocessing.get_context("spawn")
            held = signal.pthread_sigmask(signal.SIG_BLOCK, START_HELD)
            try:
                pool = ctx.Pool(processes=min(self._workers, len(jobs)), initializer=_worker_init)
            except BaseException:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)
                raise
            try:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)  # a signal that came meanwhile lands here
                for i, res in pool.imap_unordered(_indexed_call, [(fn, i, j) for i, j in enumerate(jobs)]):
                    bar.update(w[i])
                    yield i, res
                pool.close()
            except BaseException:  # Ctrl-C / SIGTERM / a worker's error / the caller stopped early
                pool.terminate()
                raise
            finally:
                pool.join()


# --------------------------------------------------------------------------------------------
# Ray
# --------------------------------------------------------------------------------------------


def _ray_call(fn: Callable[[Any], Any], job: Any) -> Any:
    """The body of every Ray task: the same job function the local pool runs, in a worker that
    leaves interrupts to the driver (as a pool worker does)."""
    from . import interrupts

    interrupts.mark_pool_worker()
    return fn(job)


def _ray_versions() -> dict[str, str]:
    import mujoco
    import numpy

    from .. import __version__

    return {"etc-mujoco": __version__, "numpy": numpy.__version__, "mujoco": mujoco.__version__}


#: Ray's single-machine mode (its default on macOS and Windows), read once when Ray is imported:
#: the node's address is 127.0.0.1, so every process of a local cluster (driver, GCS, raylet,
#: workers) listens on loopback only instead of on every interface
#: (tests/system/test_hostile_security.py checks the listening sockets).
RAY_LOOPBACK_ENV = ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")


def _import_ray(local: bool = False):
    """``ray``; with ``local`` (a cluster this process starts) in its single-machine mode, when
    Ray is not imported yet."""
    if local and "ray" not in sys.modules:
        os.environ.setdefault(*RAY_LOOPBACK_ENV)
    try:
        import ray
    except ModuleNotFoundError:
        raise ConfigError("--executor ray needs Ray: pip install 'etc-mujoco[ray]'") from None
    return ray


def _check_loopback(ray: Any) -> None:
    """Refuse to start a local cluster that would listen beyond loopback (Ray imported before
    :data:`RAY_LOOPBACK_ENV` could be set, or set otherwise)."""
    import ipaddress

    ip = ray.util.get_node_ip_address()
    if not ipaddress.ip_address(ip).is_loopback:
        raise ConfigError(
            f"a local Ray cluster would listen on {ip} and every other interface, reachable "
            f"from the network; start it in a process that sets {RAY_LOOPBACK_ENV[0]}={RAY_LOOPBACK_ENV[1]} "
            "before importing Ray, or run a cluster on a private network and pass --ray-address "
            "(docs/failure-modes.md, 'Ray')"
        )


def _init_keeping_handlers(ray: Any, address: str | None, **kwargs: Any) -> None:
    """``ray.init`` with this process's SIGTERM and SIGHUP handlers put back afterwards: Ray
    replaces them with its own (exit 15, or a C stack dump), so a signal would no longer end the
    command like Ctrl-C (exit 130, tasks cancelled). A SIGTERM that Ray's handler turns into
    ``SystemExit`` while it starts is a ``KeyboardInterrupt`` too."""
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        ray.init(address=address, **kwargs)
    except SystemExit as exc:  # Ray's handler while it starts: sys.exit(SIGTERM)
        if exc.code != signal.SIGTERM:
            raise
        ray.shutdown()
        raise KeyboardInterrupt from None
    finally:
        with contextlib.suppress(ValueError):  # not the main thread: Ray could not install its own either
            for s, h in before.items():
                signal.signal(s, h if h is not None else signal.SIG_DFL)


class RayExecutor(Executor):
    """One Ray task per job, at most ``workers`` in flight (default: the cluster's CPUs).

    ``address`` None starts a local Ray instance (``num_cpus`` = ``workers`` or all cores) unless
    Ray is already initialised in this process (then it is used as it is and left running);
    ``"auto"`` or ``"HOST:PORT"`` / ``"ray://HOST:10001"`` connect to an existing cluster.
    """

    name = "ray"

    def __init__(
        self, address: str | None = None, workers: int | None = None, *, retries: int = RAY_RETRIES, quiet: bool = False
    ) -> None:
        if workers is not None and workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {workers!r}")
        self.ray = _import_ray(local=address is None)
        self.address = address
        self.retries = retries
        self._owned = False
        if not self.ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is None:
                _check_loopback(self.ray)
                kwargs["num_cpus"] = workers or default_workers()
            else:
                probe_ray_address(address)  # a cluster that does not answer: one line within RAY_CONNECT_TIMEOUT
            try:
                _init_keeping_handlers(self.ray, address if address is not None else "local", **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise ExecutorError(f"--ray-address {address!r}: cannot connect to a Ray cluster: {first}") from None
            self._owned = True
        cpus = int(self.ray.cluster_resources().get("CPU", 1)) or 1
        self._workers = min(workers, cpus) if workers else cpus
        self._remote = self.ray.remote(_ray_call).options(max_retries=retries, retry_exceptions=False, num_cpus=1)
        if not quiet:
            where = address or ("this process's Ray" if not self._owned else "a local Ray instance")
            print(f"ray: {where}, {cpus} CPU(s), {self._workers} task(s) at a time", file=sys.stderr)

    @property
    def workers(self) -> int:
        return self._workers

    def check_versions(self) -> None:
        """One task on the cluster reports its versions; an ExecutorError if they are not this
        process's (results are bit-identical only with the same numpy and MuJoCo)."""
        remote = self.ray.get(self.ray.remote(_ray_versions).options(num_cpus=1).remote())
        local = _ray_versions()
        if remote != local:
            diff = ", ".join(
                f"{k} {local[k]} here vs {remote.get(k)} on the cluster" for k in local if remote.get(k) != local[k]
            )
            raise ExecutorError(f"the Ray cluster runs other versions: {diff}")

    def imap(
        self,
        fn: Callable[[Any], Any],
        jobs: Sequence[Any],
        label: str,
        *,
        progress: bool = True,
        weights: Sequence[int] | None = None,
        unit: str = "run",
    ) -> Iterator[tuple[int, Any]]:
        ray = self.ray
        from ray import exceptions as rex

        w, bar = _bar(jobs, weights, label, unit, progress)
        fn_ref = ray.put(fn)
        index: dict[Any, int] = {}
        pending: list[Any] = []
        nxt = 0

        def submit() -> None:
            nonlocal nxt
            while nxt < len(jobs) and len(pending) < 2 * self._workers:  # bounded: results stream back
                ref = self._remote.remote(fn_ref, jobs[nxt])
                index[ref] = nxt
                pending.append(ref)
                nxt += 1

        with bar:
            try:
                submit()
                while pending:
                    done, rest = ray.wait(pending, num_returns=1, timeout=0.5)
                    pending[:] = rest
                    for ref in done:
                        i = index.pop(ref)
                        try:
                            res = ray.get(ref)
                        except (
                            rex.WorkerCrashedError,
                            rex.NodeDiedError,
                            rex.ObjectLostError,
                            rex.OwnerDiedError,
                        ) as exc:
                            raise ExecutorError(
                                f"{label}: job {i + 1} of {len(jobs)} lost its Ray worker "
                                f"{self.retries + 1} times ({type(exc).__name__}); stopped"
                            ) from None
                        except rex.TaskCancelledError:
                            raise KeyboardInterrupt from None
                        except rex.RayTaskError as exc:  # the job's own exception, re-raised as itself
                            cause = exc.as_instanceof_cause()
                            raise cause from None
                        bar.update(w[i])
                        yield i, res
                    submit()
            except BaseException:  # Ctrl-C / SIGTERM / a job's error / the caller stopped early
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise

    def close(self) -> None:
        if self._owned and self.ray.is_initialized():
            self.ray.shutdown()
            self._owned = False


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``--workers``, ``--executor``, ``--ray-address`` for a many-run command."""
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="jobs at the same time (default: all cores; with --executor ray: the cluster's CPUs)",
    )
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local = process pool on this machine (default); ray = Ray tasks (pip install 'etc-mujoco[ray]')",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDRESS|auto",
        default=None,
        help="an existing Ray cluster (HOST:PORT, ray://HOST:10001 or auto); "
        "default: start a local Ray for this command",
    )


def executor_from_args(args: argparse.Namespace) -> Executor:
    """The executor the command line asks for (a ConfigError, exit 2, for a bad combination)."""
    workers = getattr(args, "workers", None)
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers!r}")
    kind = getattr(args, "executor", "local") or "local"
    address = getattr(args, "ray_address", None)
    if kind == "local":
        if address is not None:
            raise ConfigError(f"--ray-address {address!r} needs --executor ray")
        return LocalExecutor(workers)
    if address is not None and not address.strip():
        raise ConfigError("--ray-address must not be empty (HOST:PORT, ray://HOST:10001 or auto)")
    ex = RayExecutor(address, workers)
    try:
        ex.check_versions()
    except BaseException:
        ex.close()
        raise
    return ex


def pool_map(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    workers: int,
    label: str,
    *,
    progress: bool = True,
    weights: Sequence[int] | None = None,
    unit: str = "run",
) -> list[Any]:
    """``LocalExecutor(workers).map(...)`` (the pool every command used before the executor seam)."""
    return LocalExecutor(workers).map(fn, jobs, label, progress=progress, weights=weights, unit=unit)


__all__ = [
    "RAY_RETRIES",
    "Executor",
    "ExecutorError",
    "LocalExecutor",
    "RayExecutor",
    "add_executor_args",
    "default_workers",
    "executor_from_args",
    "pool_map",
]
