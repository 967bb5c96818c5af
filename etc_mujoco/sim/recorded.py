"""A run into a run directory: :func:`run` checks everything before the directory exists, then
writes ``config.toml``, the recordings while running and ``summary.json`` at the end — also after
a divergence, an error or Ctrl-C, with the status in it (directories: :mod:`etc_mujoco.runtime.rundir`;
deferred Ctrl-C: :mod:`etc_mujoco.runtime.interrupts`)."""

from __future__ import annotations

import errno
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..config import RunConfig, default_logs_dir
from ..control.base import Controller
from ..errors import EtcError
from ..plant.plant import Plant
from ..problem.graph import Graph
from ..records import RunMeta, StepRecord
from ..runtime.interrupts import StopRequest, deferred_interrupts
from ..runtime.pacing import Pacer
from ..runtime.rundir import DiskWatch, finish_failed, new_run_dir, versions, write_json_atomic
from .build import build_run
from .loop import run_loop
from .trajectory import RunResult

if TYPE_CHECKING:  # the recorders pull in mcap and rerun: imported only where a run writes files
    from ..recording.factory import Recorder
    from ..recording.live.session import Live

#: Periods between two checks for a full disk while a run records (one statvfs call each).
DISK_CHECK_PERIODS = 8


def run_meta(cfg: RunConfig, plant: Plant, graph: Graph, ctrl: Controller) -> RunMeta:
    """What the recorders are told about a run before its first period."""
    return RunMeta(
        config_toml=cfg.to_toml(),
        config_hash=cfg.digest(),
        versions=versions(),
        n_followers=plant.n,
        order=ctrl.order,
        weight_names=tuple(ctrl.weight_names),
        control_dt=cfg.sim.control_dt,
        duration=cfg.sim.duration,
        joint_type=plant.index.joint_type,
        geoms=plant.geoms,
        adjacency=graph.adjacency,
        pinning=graph.pinning,
        extra=plant.drawing_extra(),
        meshes=plant.geom_meshes(),
        record_every=cfg.record.every,
    )


class _Counting:
    """The recorders, counting the periods handed to them whole: when a second Ctrl-C ends a run
    before the loop returns, summary.json still says how far the recordings go."""

    def __init__(self, inner: Recorder, disk: DiskWatch | None = None, pacer: Pacer | None = None) -> None:
        self.inner = inner
        self.periods = 0
        self.disk = disk
        self.pacer = pacer

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        self.inner.open(run_dir, meta)

    def record(self, rec: StepRecord) -> None:
        self.inner.record(rec)
        self.periods += 1
        if self.disk is not None and self.periods % DISK_CHECK_PERIODS == 0:
            self.disk.check()  # a full disk ends the run (OSError ENOSPC) instead of losing every period after
        if self.pacer is not None:
            self.pacer.wait(float(rec.t))

    def flush(self) -> None:
        self.inner.flush()

    def close(self, summary: dict | None = None) -> None:
        self.inner.close(summary)


def run(
    cfg: RunConfig,
    *,
    out: Path | None = None,
    base: Path | None = None,
    strict: bool = False,
    name: str | None = None,
    progress: Callable[[float, float], None] | None = None,
    live: Live | None = None,
    force: bool = False,
    on_start: Callable[[Path, list[str]], None] | None = None,
    realtime: float = 0.0,
) -> RunResult:
    """Run ``cfg`` into a new run directory under ``out`` (default :func:`~etc_mujoco.config.default_logs_dir`).

    Everything that can be checked is checked before the directory exists (config, graph, model,
    controller), so a bad input leaves nothing behind. The directory then receives
    ``config.toml`` at once, the recordings while running, and ``summary.json`` (atomically) at
    the end — also after a divergence or Ctrl-C, with the status in it. ``live``: the live streams
    of ``--live`` (:func:`etc_mujoco.recording.live.session.open_live`), fed by the same recorders.
    ``on_start(run_dir, notes)`` is called once the directory exists, before the loop starts, with
    the pre-run check's lines (:func:`~etc_mujoco.sim.build.prepare`). ``realtime`` > 0 paces the
    loop to that many simulated seconds per wall second (:class:`~etc_mujoco.runtime.pacing.Pacer`;
    the files are the same). Returns the :class:`RunResult` (its summary is summary.json); raises ConfigError or ModelError
    before the directory exists (nothing is written).
    """
    from ..recording.factory import encoder_mode

    parts = build_run(cfg, base=base, strict=strict, force=force)  # validates model, graph, controller, work
    assert parts.graph is not None
    encoder = encoder_mode(cfg.record.encoder, live, every=cfg.record.every)  # process + live foxglove: ConfigError
    meta = run_meta(cfg, parts.plant, parts.graph, parts.controller)
    parent = Path(out) if out is not None else default_logs_dir()
    with deferred_interrupts() as stop:  # from here a signal stops the loop; it never cuts a file short
        run_dir = new_run_dir(parent, name or f"{Path(cfg.controller.preset).stem}-s{cfg.sim.seed}")
        # The directory exists: every way out of here leaves summary.json saying how the run ended.
        recorders: _Counting | None = None
        result: RunResult | None = None
        disk = DiskWatch(run_dir)
        try:
            (run_dir / "config.toml").write_text(meta.config_toml)
            if on_start is not None:  # before anything runs: where, and what the pre-run check found
                on_start(run_dir, parts.resolution.notes + parts.resolution.messages)
            recorders = _recorders(cfg, run_dir, live, encoder, disk, realtime)
            recorders.open(run_dir, meta)
            if live is not None:  # --live-wait: the channels are advertised; the loop starts on a subscriber
                live.before_loop()
            # The same parts and loop as simulate(cfg), so the run equals simulate(cfg).
            result = run_loop(cfg, parts, recorder=recorders, progress=progress)  # type: ignore[arg-type]
            recorders.close(result.summary)
            if disk.full:  # the MCAP sink lost messages to a full disk without raising
                disk.check()
        except BaseException as exc:
            _end_failed(exc, cfg, meta, run_dir, recorders, result, stop, disk)  # raises instead of exc, if it must
            raise
        disk.close()  # the reserve goes before the listing below
        _write_summary(result, run_dir, live)
    result.run_dir = run_dir
    return result


def _recorders(
    cfg: RunConfig, run_dir: Path, live: Live | None, encoder: str, disk: DiskWatch, realtime: float
) -> _Counting:
    """The run's recorders (and live streams), counted, paced to ``realtime`` when > 0."""
    from ..recording.factory import recorders_for

    inner = recorders_for(run_dir, live=live, encoder=encoder, disk=disk, **cfg.record.outputs())
    return _Counting(inner, disk, Pacer(realtime) if realtime > 0 else None)


def _write_summary(result: RunResult, run_dir: Path, live: Live | None) -> None:
    """summary.json of a run whose recordings are closed: its files, and what the live viewers got
    (the status stays the run's own: a dropped viewer is not a failed run)."""
    if live is not None and live.outcome:
        result.summary["live"] = dict(live.outcome)
    result.summary["files"] = sorted(p.name for p in run_dir.iterdir()) + ["summary.json"]
    write_json_atomic(run_dir / "summary.json", result.summary)


def _end_failed(
    exc: BaseException,
    cfg: RunConfig,
    meta: RunMeta,
    run_dir: Path,
    recorders: _Counting | None,
    result: RunResult | None,
    stop: StopRequest,
    disk: DiskWatch,
) -> None:
    """Close the recordings and write summary.json of a run that ``exc`` ended after its directory
    existed (how far the recordings go, status ``"interrupted"`` or ``"failed"``). Raises what the
    caller sees instead of ``exc``: a ``KeyboardInterrupt`` naming the kept files, an ENOSPC
    ``OSError`` when the disk filled up; otherwise returns and the caller re-raises ``exc``."""
    reached = result.summary["t_reached"] if result else (recorders.periods * cfg.sim.control_dt if recorders else 0.0)
    status, error = _failure(exc, result is not None, reached, stop)
    stop.shield += 1  # the summary is written whole: further signals wait for it
    try:
        finish_failed(
            run_dir,
            recorders,
            {
                "status": status,
                "error": error,
                "t_reached": reached,
                "duration": cfg.sim.duration,
                "seed": cfg.sim.seed,
                "config_hash": meta.config_hash,
                "versions": meta.versions,
                "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            },
            disk=disk,
        )
    except OSError as summary_exc:  # a full disk may refuse summary.json too: say so, keep the cause
        error += f"; summary.json could not be written: {summary_exc.strerror or summary_exc}"
    finally:
        stop.shield -= 1
        disk.close()
    if isinstance(exc, KeyboardInterrupt):
        raise KeyboardInterrupt(f"{error}; partial results kept in {run_dir}") from None
    if disk.full and not isinstance(exc, OSError):  # e.g. the MCAP sink's RuntimeError at close
        full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(run_dir))
        full.etc_run_dir = run_dir  # type: ignore[attr-defined]  # the CLI's one line names it
        raise full from exc
    if isinstance(exc, OSError):
        exc.etc_run_dir = run_dir  # type: ignore[attr-defined]


def _failure(exc: BaseException, looped: bool, reached: float, stop: StopRequest) -> tuple[str, str]:
    """Status and error line of a run ``exc`` ended; ``looped``: the loop had returned (the
    recordings were being closed), ``reached``: the simulated time the recordings go to [s]."""
    if not isinstance(exc, KeyboardInterrupt):
        return "failed", str(exc) if isinstance(exc, EtcError) else f"{type(exc).__name__}: {exc}"
    how = f"{stop.signal or 'KeyboardInterrupt'}, then another signal"
    if looped:
        return "interrupted", f"interrupted while closing the recordings ({how})"
    return "interrupted", f"interrupted at t = {reached:.4f} s ({how}; no metrics)"


__all__ = ["run", "run_meta", "DISK_CHECK_PERIODS"]
