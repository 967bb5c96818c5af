"""``--live rerun…``: the live rerun stream in a process of its own, dropped when the viewer stalls.

rerun's gRPC sink waits for its viewer without end: a viewer that accepts and never reads makes a
stream's ``disconnect`` (and rerun's own exit hook) block for good, with signals unanswered. So the
live stream is not a second sink on the file's recording stream: :class:`LiveRerun` runs a
:class:`~etc_mujoco.recording.rerun_recorder.RerunRecorder` with only the gRPC sink in a forked
:class:`~etc_mujoco.recording.process.ProcessRecorder` whose every wait is bounded by
:data:`LIVE_WAIT` seconds (and cut short by Ctrl-C/SIGTERM). When the viewer is slow, silent or
broken — a wait runs out, the child reports an error, or it dies — the child is killed, one
warning line says so, and the run goes on exactly as without a live target: the files are written
by the run's own recorders, never by this process (tested: tests/test_live_session.py).
"""

from __future__ import annotations

import functools
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Callable

from ...errors import EtcError
from ...records import RunMeta, StepRecord
from ..base import MultiRecorder
from ..process import ProcessRecorder
from ..rerun_recorder import RerunRecorder

#: Seconds the run waits for the live rerun stream at a flush, a full pipe or the close, at most.
LIVE_WAIT = 5.0
#: Seconds a spawned viewer may take to listen, and must then keep running (its window opening).
SPAWN_TIMEOUT = 10.0
SPAWN_GRACE = 1.0


class SpawnError(EtcError):
    """The rerun viewer could not be started or ended at once (one line, exit code 1)."""

    exit_code = 1


def live_recorders(url: str) -> MultiRecorder:
    """What the live process runs: a rerun recorder whose only sink is the viewer at ``url``."""
    return MultiRecorder([RerunRecorder(None, live_url=url)])


class LiveRerun:
    """A :class:`~etc_mujoco.recording.Recorder` streaming to the rerun viewer at ``url``; never raises
    for the viewer's sake (``dropped`` then says why, ``None`` while it streams)."""

    def __init__(
        self, url: str, *, outcome: dict[str, str] | None = None, wait: float = LIVE_WAIT, echo: IO[str] | None = None
    ) -> None:
        self.url = url
        self.echo = echo if echo is not None else sys.stderr
        self.outcome = outcome if outcome is not None else {}  # url -> what happened, for summary.json
        self.dropped: str | None = None
        self.t = 0.0  # the simulated time of the last period handed over
        self._proc = ProcessRecorder(functools.partial(live_recorders, url), timeout=wait)

    def _guard(self, call: Callable[..., None], *args: Any) -> None:
        if self.dropped is not None:
            return
        try:
            call(*args)
        except Exception as e:  # noqa: BLE001 - whatever the live stream did, the run goes on without it
            self.dropped = f"at t = {self.t:.2f} s: {e}"
            self.outcome[self.url] = f"dropped {self.dropped}"
            self._proc.abandon()
            print(
                f"warning: live: stopped streaming to the rerun viewer at {self.url} ({e}); the run goes on",
                file=self.echo,
                flush=True,
            )

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        self._guard(self._proc.open, run_dir, meta)

    def record(self, rec: StepRecord) -> None:
        self.t = float(rec.t)
        self._guard(self._proc.record, rec)

    def flush(self) -> None:
        self._guard(self._proc.flush)

    def close(self, summary: dict | None = None) -> None:
        self._guard(self._proc.close, summary)
        self._proc.abandon()  # idempotent: a closed child is gone already
        self.outcome.setdefault(self.url, "streamed to the end")

    def __enter__(self) -> LiveRerun:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _last_line(log: IO[bytes]) -> str:
    log.seek(0)
    lines = [ln for ln in log.read().decode("utf-8", "replace").splitlines() if ln.strip()]
    return lines[-1].strip()[-300:] if lines else "no output"


def spawn_viewer(port: int) -> tuple[int, int]:
    """Start the wheel's rerun viewer with its gRPC server on 127.0.0.1 only; wait until it listens
    and is still running :data:`SPAWN_GRACE` s later. Returns (pid, port): ``port`` if it was free,
    else a free one — whatever listens there already is not known to be a rerun viewer and is never
    handed the run (``--live rerun+grpc://127.0.0.1:PORT`` streams to it on purpose).

    Raises:
        SpawnError: the ``rerun`` executable cannot be started, exits at once (its last line said
            why, e.g. a graphics driver it cannot draw with), or does not listen in time.
    """
    from ..viewer import rerun_command

    if not _port_free(port):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
    log = tempfile.TemporaryFile()  # noqa: SIM115 - the viewer outlives this call; it holds its own handle
    cmd = [*rerun_command(), "--port", str(port), "--bind", "127.0.0.1"]
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True)
    except OSError as e:
        raise SpawnError(f"--live rerun: cannot start the rerun viewer ({' '.join(cmd)}): {e}") from None
    up = time.monotonic() + SPAWN_TIMEOUT
    listening: float | None = None
    while proc.poll() is None and time.monotonic() < up:
        if listening is None and not _port_free(port):
            listening = time.monotonic()
        if listening is not None and time.monotonic() - listening >= SPAWN_GRACE:
            return proc.pid, port
        time.sleep(0.05)
    if proc.poll() is not None:
        raise SpawnError(f"--live rerun: the rerun viewer exited at once (code {proc.returncode}): {_last_line(log)}")
    proc.kill()
    raise SpawnError(f"--live rerun: the rerun viewer did not listen on 127.0.0.1:{port} within {SPAWN_TIMEOUT:g} s")


__all__ = ["LIVE_WAIT", "LiveRerun", "SpawnError", "live_recorders", "spawn_viewer"]
