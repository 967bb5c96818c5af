"""The recorders in a process of their own: the simulation's process only copies numbers.

``record.encoder = "process"`` (:func:`encoder_mode`): :class:`ProcessRecorder` forks a recorder
process when the run opens its recordings. The child builds the run's recorders — the same
:class:`~etc_mujoco.recording.base.MultiRecorder` of :class:`~etc_mujoco.recording.mcap_recorder.McapRecorder`
and :class:`~etc_mujoco.recording.rerun_recorder.RerunRecorder` an inline run uses, so the files get the same
messages — and feeds them the periods it receives. The parent copies each
:class:`~etc_mujoco.records.StepRecord` into a float64 row (:mod:`etc_mujoco.recording.pack`; the
loop may reuse its arrays: the row is the copy) and sends the rows in blocks through a pipe.

Failure semantics (docs/recordings.md, "The recorder process"):

* The child ignores SIGINT, SIGTERM and SIGHUP (the terminal's Ctrl-C and hangup reach the whole
  process group): it finishes the files when the parent says ``close`` — or, if the parent dies, at the end of the
  pipe, with what it has received (no ``summary`` metadata then).
* An exception in the child (a full disk, a recorder's error) is sent to the parent, which raises
  it at its next send, flush or close; the child keeps the pipe drained until the parent closes, so
  the parent never blocks, and then closes the files with the parent's summary, as inline.
* A child that dies (killed) makes the parent's next send, flush or close raise
  :class:`RecorderProcessError` — never a hang.
* With a ``timeout`` (the live rerun stream, :mod:`etc_mujoco.recording.live.rerun_stream`) every wait
  for the child lasts at most that long, and less once Ctrl-C/SIGTERM was asked for: then
  :class:`RecorderTimeout`; :meth:`ProcessRecorder.abandon` kills a child that is stuck.
"""

from __future__ import annotations

import errno
import fcntl
import multiprocessing
import os
import signal
import sys
import time
import weakref
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..errors import EtcError
from ..records import RunMeta, StepRecord
from ..runtime.interrupts import STOP_SIGNALS, active_stop
from .pack import Flattener, RowLayout, Unpackable

if TYPE_CHECKING:
    from ..runtime.rundir import DiskWatch
    from .base import Recorder

__all__ = ["ProcessRecorder", "RecorderProcessError", "RecorderTimeout"]

#: A block of rows goes to the child once it holds this many floats (512 kB) or :data:`BLOCK_ROWS` rows.
BLOCK_FLOATS = 64 * 1024
BLOCK_ROWS = 32
#: Blocks sent and not yet recorded by the child, at most: the parent waits before it sends more. So
#: the recordings lag the loop by at most ``IN_FLIGHT * BLOCK_ROWS`` periods plus the block being
#: filled, and a failure in the child (a full disk) stops the run within as many periods.
IN_FLIGHT = 2
#: Rows after which an idle child sends rerun's buffered series (:meth:`_Child._spare_flush`).
SPARE_FLUSH_ROWS = 512
#: Pipe buffer asked for (Linux ``F_SETPIPE_SZ``; the system's limit caps it): the parent runs ahead by that much.
PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031

#: Ends of the pipes of every open ProcessRecorder in this process: a new child closes them all, or
#: an older child would never see the end of its pipe when the parent dies.
_OPEN_ENDS: weakref.WeakSet[Any] = weakref.WeakSet()


class RecorderProcessError(EtcError):
    """The recorder process ended without being told to (killed, or crashed in the interpreter)."""

    exit_code = 1


class RecorderTimeout(EtcError):
    """A wait for the recorder process ran out (its ``timeout``), or a signal asked to stop waiting."""

    exit_code = 1


class ProcessRecorder:
    """A :class:`~etc_mujoco.recording.base.Recorder` whose recorders run in a forked child.

    Args:
        factory: builds the recorders; called in the child (after the fork), e.g.
            ``lambda: make_recorders(run_dir, mcap=True, rerun=True)``.
        disk: the run's :class:`~etc_mujoco.runtime.rundir.DiskWatch`; the child's copy of it sees the MCAP
            sink's full-disk warnings (they are logged in the child) and the parent's is told.
        timeout: seconds any one wait for the child may last (``None``: no limit, the files'
            recorders); a wait that runs out, or that a signal interrupts, raises
            :class:`RecorderTimeout`.
    """

    def __init__(
        self, factory: Callable[[], Recorder], *, disk: DiskWatch | None = None, timeout: float | None = None
    ) -> None:
        self._factory = factory
        self._disk = disk
        self._timeout = timeout
        self._proc: Any = None
        self._send_conn: Any = None
        self._reply_conn: Any = None
        self._flat: Flattener | None = None
        self._layouts: dict[tuple[Any, ...], tuple[int, RowLayout]] = {}
        self._block = np.empty(BLOCK_FLOATS)
        self._used = 0
        self._rows = 0
        self._runs: list[list[int]] = []  # [layout id, rows] of the block, in order
        self._in_flight = 0
        self._closed = False

    @property
    def pid(self) -> int | None:
        """The recorder process's pid (``None`` before :meth:`open`)."""
        return None if self._proc is None else int(self._proc.pid)

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self, run_dir: Path, meta: RunMeta) -> None:
        """Fork the child (SIGINT/SIGTERM/SIGHUP blocked across the fork, ignored in the child) and have it
        open the recorders."""
        if self._proc is not None:
            raise RuntimeError("ProcessRecorder is already open")
        ctx = multiprocessing.get_context("fork")
        child_recv, send = ctx.Pipe(duplex=False)
        reply, child_send = ctx.Pipe(duplex=False)
        try:
            fcntl.fcntl(send.fileno(), _F_SETPIPE_SZ, PIPE_BYTES)
        except OSError:  # above /proc/sys/fs/pipe-max-size: the default buffer
            pass
        others = list(_OPEN_ENDS)
        proc = ctx.Process(
            target=_child_main,
            args=(self._factory, child_recv, child_send, [send, reply, *others], self._disk),
            name="etc-mujoco-recorder",
            daemon=False,
        )
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, set(STOP_SIGNALS))
        try:
            proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        child_recv.close()
        child_send.close()
        self._proc, self._send_conn, self._reply_conn = proc, send, reply
        _OPEN_ENDS.add(send)
        _OPEN_ENDS.add(reply)
        self._send(("open", run_dir, meta))

    def record(self, rec: StepRecord) -> None:
        """Copy one period into the current block (sent when full)."""
        if self._proc is None or self._closed:
            raise RuntimeError("ProcessRecorder.record() on a recorder that is not open")
        try:
            if self._flat is None:
                self._flat = Flattener(rec)
            key, numbers, arrays = self._flat.split(rec)
            found = self._layouts.get(key)
            if found is None:
                found = self._new_layout(key)
        except (Unpackable, TypeError):  # TypeError: an unhashable leaf in the key
            self._send_block()
            self._send(("record", rec))  # pickled: a copy
            return
        lid, layout = found
        if self._used + layout.size > len(self._block):
            self._send_block()
            if layout.size > len(self._block):
                self._block = np.empty(layout.size)
        at = self._used
        layout.pack(numbers, arrays, self._block[at : at + layout.size])
        self._used = at + layout.size
        runs = self._runs
        if runs and runs[-1][0] == lid:
            runs[-1][1] += 1
        else:
            runs.append([lid, 1])
        self._rows += 1
        if self._used >= BLOCK_FLOATS or self._rows >= BLOCK_ROWS:
            self._send_block()

    def _new_layout(self, key: tuple[Any, ...]) -> tuple[int, RowLayout]:
        assert self._flat is not None
        layout = self._flat.layout(key)
        found = self._layouts[key] = (len(self._layouts), layout)
        self._send_block()  # rows of the other layouts first
        self._send(("layout", found[0], layout))  # before any block that uses it (one pipe: in order)
        return found

    def flush(self) -> None:
        """Send the rows so far and wait until the child has flushed its recorders: what is
        flushed survives a SIGKILL, as inline (flushes are ``record.flush_wall`` apart)."""
        if self._proc is None or self._closed:
            return
        self._send_block()
        self._send(("flush",))
        while self._receive() != "flushed":
            pass

    def close(self, summary: dict | None = None) -> None:
        """Send the last rows and ``close``; wait for the child to finish the files. Idempotent.

        Raises what closing the recorders raised in the child (as an inline close would), an
        earlier child error not raised yet, or :class:`RecorderProcessError` if the child died."""
        if self._closed or self._proc is None:
            self._closed = True
            return
        error: BaseException | None = None
        try:
            try:
                self._send_block()
            except RecorderProcessError:
                raise
            except BaseException as e:  # noqa: BLE001 - the child's error: it still finishes the files with the summary
                error = e
            self._send(("close", summary))
            self._wait_closed()
        finally:
            self._closed = True
            self._end()
        if error is not None:
            raise error

    def _wait_closed(self) -> None:
        while self._receive() != "closed":
            pass

    def _end(self) -> None:
        for conn in (self._send_conn, self._reply_conn):
            _OPEN_ENDS.discard(conn)
            conn.close()
        self._proc.join(self._timeout)
        if self._proc.is_alive():  # only with a timeout: a child stuck past it
            self.abandon()

    def abandon(self) -> None:
        """Kill the child if it still runs and let go of it (no more waits); idempotent."""
        self._closed = True
        if self._proc is None:
            return
        if self._proc.is_alive():
            self._proc.kill()  # it ignores SIGTERM; what it holds is never the run's files
        self._proc.join(5)
        for conn in (self._send_conn, self._reply_conn):
            _OPEN_ENDS.discard(conn)
            conn.close()

    def __enter__(self) -> ProcessRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # -- the pipe ----------------------------------------------------------------------------
    def _send_block(self) -> None:
        if self._used:
            msg = ("rows", self._block[: self._used], self._runs)
            self._used = self._rows = 0
            self._runs = []
            while self._in_flight >= IN_FLIGHT:
                self._receive()  # the child's "done" (or its error, or its end)
            self._send(msg)  # pickled: a copy of the block
            self._in_flight += 1

    def _send(self, msg: tuple[Any, ...]) -> None:
        self._poll()
        try:
            self._send_conn.send(msg)
        except (BrokenPipeError, ConnectionResetError):
            self._poll()  # the child may have said why before it ended
            raise self._died() from None

    def _poll(self) -> None:
        """Act on what the child has sent so far."""
        while self._reply_conn.poll():
            self._receive()

    def _receive(self) -> str:
        """Wait for the child's next message and act on it: count a recorded block, note a full
        disk, raise its error (a full disk's as ENOSPC, as :class:`~etc_mujoco.runtime.rundir.DiskWatch`
        raises it inline), or :class:`RecorderProcessError` when it is gone. Returns its kind."""
        try:
            if self._timeout is not None:
                self._wait_reply(self._timeout)
            msg = self._reply_conn.recv()
        except (EOFError, OSError):
            raise self._died() from None
        kind = msg[0]
        if kind == "done":
            self._in_flight -= 1
        elif kind == "disk-full":
            self._note_disk(True)
        elif kind in ("error", "closed"):
            self._note_disk(msg[2])
            if msg[1] is not None:
                if self._disk is not None and self._disk.full:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self._disk.run_dir)) from msg[1]
                raise msg[1]
        return kind

    def _wait_reply(self, timeout: float) -> None:
        """Until the child has sent something: at most ``timeout`` s, polled every 0.1 s so that a
        Ctrl-C/SIGTERM of the run ends the wait within a second."""
        deadline = time.monotonic() + timeout
        while not self._reply_conn.poll(min(0.1, max(0.0, deadline - time.monotonic()))):
            stop = active_stop()
            if stop is not None and stop.requested:
                raise RecorderTimeout(f"{stop.signal}: no more waiting for it")
            if time.monotonic() >= deadline:
                raise RecorderTimeout(f"no answer within {timeout:g} s")

    def _note_disk(self, full: bool) -> None:
        if full and self._disk is not None:
            self._disk.full = True

    def _died(self) -> RecorderProcessError:
        self._proc.join(timeout=5)
        code = self._proc.exitcode
        how = f"killed by {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        self._closed = True
        return RecorderProcessError(
            f"the recorder process (pid {self._proc.pid}) ended unexpectedly ({how}); "
            "run.mcap keeps every chunk it had written (read it with etc_mujoco.recording.read_mcap_recovering)"
        )


def _child_main(
    factory: Callable[[], Recorder], conn: Any, reply: Any, parent_ends: list[Any], disk: DiskWatch | None
) -> None:
    """The recorder process: ignore the terminal's signals, build the recorders, feed them."""
    for sig in STOP_SIGNALS:  # a hangup of the terminal reaches the whole process group
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, set(STOP_SIGNALS))
    for end in parent_ends:  # only the parent may hold the write end: its death must end our pipe
        end.close()
    child = _Child(factory, reply, disk)
    try:
        child.serve(conn)
    finally:
        reply.close()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


class _Child:
    """The child's state: the recorders, the layouts it was sent, the first error."""

    def __init__(self, factory: Callable[[], Recorder], reply: Any, disk: DiskWatch | None) -> None:
        self.factory, self.reply, self.disk = factory, reply, disk
        self.recorder: Recorder | None = None
        self.layouts: dict[int, RowLayout] = {}
        self.failed = False
        self.disk_told = False
        self.unflushed = 0  # rows since the last flush of the rerun recorders

    def serve(self, conn: Any) -> None:
        summary = None
        try:
            while True:
                try:
                    msg = conn.recv()
                except EOFError:  # the parent died: finish the files with what came
                    break
                if msg[0] == "close":
                    summary = msg[1]
                    break
                if msg[0] == "layout":
                    self.layouts[msg[1]] = msg[2]
                elif not self.failed:  # after an error the rest is dropped: the parent raises it
                    self._run(msg)
                if msg[0] == "rows":
                    self._tell(("done",))
                    self.unflushed += len(msg[2]) and sum(c for _, c in msg[2])
                    if self.unflushed >= SPARE_FLUSH_ROWS and not self.failed and not conn.poll():
                        self._spare_flush()
                elif msg[0] == "flush" and self.failed:
                    self._tell(("flushed",))
                self._tell_disk()
        finally:  # whatever happened, the files are finished
            error = self._close(summary)
        self._tell(("closed", error, self._disk_full()))

    def _spare_flush(self) -> None:
        """Send rerun's buffered series while the child waits for rows anyway (a flush at close
        costs the run's wall time; one now costs nothing): the same rows, in more chunks."""
        from .rerun_recorder import RerunRecorder

        self.unflushed = 0
        try:
            for r in getattr(self.recorder, "recorders", ()):
                if isinstance(r, RerunRecorder):
                    r.flush()
        except BaseException as e:  # noqa: BLE001 - as any recorder error: the parent raises it
            self.failed = True
            self._tell(("error", _picklable(e), self._disk_full()))

    def _tell(self, msg: tuple[Any, ...]) -> None:
        try:
            self.reply.send(msg)
        except OSError:  # the parent is gone: nobody to tell
            pass

    def _run(self, msg: tuple[Any, ...]) -> None:
        try:
            kind = msg[0]
            if kind == "rows":
                self._rows(msg[1], msg[2])
            elif kind == "record":
                self._recorder().record(msg[1])
            elif kind == "flush":
                self._recorder().flush()
                self._tell(("flushed",))
            elif kind == "open":
                self._open(msg[1], msg[2])
        except BaseException as e:  # noqa: BLE001 - the parent raises it; we keep draining until close
            self.failed = True
            self._tell(("error", _picklable(e), self._disk_full()))

    def _open(self, run_dir: Path, meta: RunMeta) -> None:
        self.recorder = self.factory()
        self.recorder.open(run_dir, meta)

    def _recorder(self) -> Recorder:
        assert self.recorder is not None
        return self.recorder

    def _rows(self, block: np.ndarray, runs: list[list[int]]) -> None:
        record, at = self._recorder().record, 0
        for lid, count in runs:
            layout = self.layouts[lid]
            end = at + count * layout.size
            for rec in layout.unpack(block[at:end].reshape(count, layout.size)):
                record(rec)
            at = end

    def _close(self, summary: dict | None) -> BaseException | None:
        if self.recorder is None:
            return None
        try:
            self.recorder.close(summary)
        except BaseException as e:  # noqa: BLE001 - the parent raises it
            return _picklable(e)
        return None

    def _disk_full(self) -> bool:
        return self.disk is not None and self.disk.full

    def _tell_disk(self) -> None:
        if not self.disk_told and self._disk_full():
            self.disk_told = True
            self._tell(("disk-full",))


def _picklable(e: BaseException) -> BaseException:
    """``e`` if it survives pickling, else a RuntimeError with its type and text."""
    import pickle

    try:
        pickle.loads(pickle.dumps(e))
    except Exception:  # noqa: BLE001 - any pickling failure
        return RuntimeError(f"{type(e).__name__}: {e}")
    return e
