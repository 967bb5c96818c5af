"""Recorders: every run streams to MCAP (``run.mcap``) and to a rerun recording (``run.rrd``).

The simulation loop talks to one :class:`Recorder` — in practice the :class:`MultiRecorder` that
:func:`make_recorders` builds::

    with make_recorders(run_dir, mcap=True, rerun=True) as recorder:
        recorder.open(run_dir, meta)
        for rec in records:            # one StepRecord per control period
            recorder.record(rec)
            ...                        # at a record.flush_every point ≥ record.flush_wall after the last:
            recorder.flush()
        recorder.close(summary)        # idempotent; __exit__ closes too, also on error / Ctrl-C

Recorders copy what they keep from a :class:`~etc_mujoco.records.StepRecord` (the loop may reuse
its arrays). Topics, schemas and the entity tree are documented in ``docs/recordings.md``.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from .errors import ConfigError, EtcError
from .recording_live import Live
from .recording_mcap import McapRecorder, read_mcap_recovering
from .recording_rerun import RerunRecorder
from .records import RunMeta, StepRecord

if TYPE_CHECKING:
    from .rundir import DiskWatch

__all__ = [
    "MCAP_FILE",
    "RRD_FILE",
    "McapRecorder",
    "MultiRecorder",
    "Recorder",
    "RerunRecorder",
    "ViewerError",
    "check_encoder_live",
    "encoder_mode",
    "make_recorders",
    "read_mcap_recovering",
    "recorders_for",
    "view",
]

#: File names inside a run directory.
MCAP_FILE = "run.mcap"
RRD_FILE = "run.rrd"


@runtime_checkable
class Recorder(Protocol):
    """What the simulation loop needs of a recorder (a context manager whose exit closes it)."""

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        """Create the output and log the static run metadata once."""

    def record(self, rec: StepRecord) -> None:
        """Log one control period."""

    def flush(self) -> None:
        """Push buffered data to the file (called at ``record.flush_every`` points, at most every
        ``record.flush_wall`` wall seconds; see docs/recordings.md)."""

    def close(self, summary: dict | None = None) -> None:
        """Finish the file (idempotent; always leaves a valid file)."""

    def __enter__(self) -> Recorder: ...

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...


class MultiRecorder:
    """Forwards every call to several recorders; :meth:`close` closes all even if one raises.

    For ``open``/``record``/``flush`` the first exception propagates (the run should stop);
    for ``close`` every recorder is closed and the first exception is re-raised afterwards.
    """

    def __init__(self, recorders: list[Recorder] | tuple[Recorder, ...] = ()) -> None:
        self.recorders: tuple[Recorder, ...] = tuple(recorders)
        self._closed = False

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        for r in self.recorders:
            r.open(run_dir, meta)

    def record(self, rec: StepRecord) -> None:
        for r in self.recorders:
            r.record(rec)

    def flush(self) -> None:
        for r in self.recorders:
            r.flush()

    def close(self, summary: dict | None = None) -> None:
        if self._closed:
            return
        self._closed = True
        first: BaseException | None = None
        for r in self.recorders:
            try:
                r.close(summary)
            except BaseException as e:  # noqa: BLE001 - close the others, re-raise the first below
                first = first or e
        if first is not None:
            raise first

    def __enter__(self) -> MultiRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __len__(self) -> int:
        return len(self.recorders)


def make_recorders(run_dir: Path, mcap: bool, rerun: bool, *, live: Live | None = None) -> MultiRecorder:
    """The recorders a run asked for: ``run_dir/run.mcap`` and/or ``run_dir/run.rrd``, plus the
    live streams of ``live`` (:func:`etc_mujoco.recording_live.open_live`), which ride on the same
    recorders (a Foxglove server on the MCAP recorder's channels, a gRPC sink on the rerun stream)."""
    run_dir = Path(run_dir)
    recorders: list[Recorder] = []
    fox = live is not None and live.context is not None
    rerun_url = live.rerun_url if live is not None else None
    if mcap or fox:
        recorders.append(
            McapRecorder(
                run_dir / MCAP_FILE if mcap else None, context=live.context if live is not None and fox else None
            )
        )
    if rerun or rerun_url:
        recorders.append(RerunRecorder(run_dir / RRD_FILE if rerun else None, live_url=rerun_url))
    return MultiRecorder(recorders)


#: ``record.encoder`` values.
ENCODERS = ("auto", "process", "inline")


def encoder_mode(setting: str, live: Live | None = None, *, every: int = 1) -> str:
    """``"process"`` or ``"inline"``: where a run's recorders encode (``record.encoder``).

    ``"auto"`` is ``"process"`` only where a recorder process can take work off the run's core: on
    Linux, when this process may use at least 2 CPUs (``os.sched_getaffinity``) and the 1-minute
    load average says the machine was idle but for one CPU (< CPUs - 1: a second busy process
    measurably gets no core of its own otherwise, docs/recordings.md), every period is recorded (``every`` = K = 1: with
    K > 1 the recorders do almost nothing on most periods, while the process still copies each
    one), it is not a worker of a parallel many-run command (reproduce, sweep, Monte Carlo use
    every core already) and no live Foxglove server is fed (its threads live in this process; a
    fork cannot take them along). Else ``"inline"``. Either way the files are the same.

    Raises:
        ConfigError: ``"process"`` with a live Foxglove server, or where ``fork`` does not exist.
    """
    from .interrupts import is_pool_worker

    fox = live is not None and live.context is not None
    if setting == "process":
        check_encoder_live(setting, fox)
        if "fork" not in multiprocessing.get_all_start_methods():
            raise ConfigError(f'record.encoder = "process" needs fork, which {sys.platform} does not have')
        return "process"
    if setting == "inline" or fox or every != 1 or is_pool_worker() or not sys.platform.startswith("linux"):
        return "inline"
    cpus = len(os.sched_getaffinity(0))
    return "process" if cpus >= 2 and os.getloadavg()[0] < cpus - 1 else "inline"


def check_encoder_live(setting: str, foxglove: bool) -> None:
    """Refuse ``record.encoder = "process"`` beside a live Foxglove server (its threads live in
    this process; a fork cannot take them along) — also before the server is started (the CLI)."""
    if setting == "process" and foxglove:
        raise ConfigError(
            'record.encoder = "process" cannot feed --live foxglove (its server runs in this '
            'process); use record.encoder = "inline" or "auto"'
        )


def recorders_for(
    run_dir: Path,
    mcap: bool,
    rerun: bool,
    *,
    live: Live | None = None,
    encoder: str = "inline",
    disk: DiskWatch | None = None,
) -> Recorder:
    """:func:`make_recorders` in mode ``encoder`` (``"inline"`` or ``"process"``, what
    :func:`encoder_mode` resolved ``record.encoder`` to): inline, or in a recorder process (:class:`~etc_mujoco.recording_process.ProcessRecorder`, which calls
    ``make_recorders`` in the child) — the same messages either way. ``disk``: the run's
    :class:`~etc_mujoco.rundir.DiskWatch` (the child's full-disk warnings reach it)."""
    if encoder not in ("process", "inline"):
        raise ValueError(f"recorders_for: encoder {encoder!r} (resolve auto with encoder_mode first)")
    if encoder == "inline" or not (mcap or rerun or live is not None):  # nothing to encode: no process
        return make_recorders(run_dir, mcap, rerun, live=live)
    from .recording_process import ProcessRecorder

    return ProcessRecorder(functools.partial(make_recorders, run_dir, mcap, rerun, live=live), disk=disk)


class ViewerError(EtcError):
    """The rerun viewer cannot be started (no display, no ``rerun`` executable, viewer failed)."""

    exit_code = 1


def _has_display() -> bool:
    """Whether a GUI can open: always on macOS/Windows, on Linux only with X11 or Wayland."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _rerun_command() -> list[str]:
    """The ``rerun`` CLI shipped in the rerun-sdk wheel, next to this interpreter if possible."""
    exe = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def view(run_dir: Path, *, web: bool = False) -> int:
    """Open ``run_dir/run.rrd`` (or an ``.rrd`` path) in the rerun viewer and wait for it to close.

    Args:
        run_dir: a run directory holding ``run.rrd``, or the ``.rrd`` file itself.
        web: serve the web viewer instead of opening the native one (needs no display; the
            viewer prints its URL, Ctrl-C stops it).

    Returns:
        0 once the viewer has been closed (an exit code for the CLI).

    Raises:
        ConfigError: there is no such recording.
        ViewerError: no display (``DISPLAY``/``WAYLAND_DISPLAY`` unset on Linux) for the native
            viewer, the ``rerun`` executable cannot be started, or the viewer exited with an error.
        KeyboardInterrupt: Ctrl-C; the viewer is terminated first.
    """
    path = Path(run_dir)
    if path.is_dir():
        path = path / RRD_FILE
    if not path.is_file():
        raise ConfigError(f"no rerun recording at {path} (was the run made with record.rerun = false?)")
    if not web and not _has_display():
        raise ViewerError(
            f"cannot open the rerun viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset). "
            f"Copy {path} to a machine with a display and run `rerun {path.name}`, "
            f"or serve the web viewer: `rerun --web-viewer {path}`."
        )
    cmd = [*_rerun_command(), *(["--web-viewer"] if web else []), str(path)]
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
    except OSError as e:
        raise ViewerError(f"cannot start the rerun viewer ({' '.join(cmd)}): {e}") from e
    try:
        rc = proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
        raise
    if rc != 0:
        raise ViewerError(f"the rerun viewer exited with code {rc} ({' '.join(cmd)})")
    return 0
