"""What every recorder is to the simulation loop: the :class:`Recorder` protocol, :class:`RecorderBase`
(the lifecycle and the every-K-th rule every file recorder shares), and :class:`MultiRecorder`, which
forwards to several and always closes them all."""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

from ..records import RunMeta, StepRecord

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


class RecorderBase:
    """The lifecycle and the every-K-th rule of a recorder; a subclass writes, this class decides when.

    :meth:`open` once (a second call raises), then :meth:`record` per control period: period k
    is *recorded* (:meth:`write_period`) when k is a multiple of K = ``RunMeta.record_every``, else
    only its events are kept (:meth:`skip_period`: events are always all written). :meth:`close` is
    idempotent, also after a failed or missing :meth:`open`, and leaves a valid file; the context
    manager's exit closes. tests/test_recording.py::test_recorder_base_lifecycle checks the rule.

    A subclass implements :meth:`start`, :meth:`write_period`, :meth:`skip_period`,
    :meth:`flush_output` and :meth:`finish`, and sets :attr:`target` (what error messages name).
    """

    def __init__(self) -> None:
        self.every = 1  #: K: every K-th period is recorded
        self.n_records = 0  #: periods seen
        self.is_open = False
        self.closed = False
        self.target: object = None

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        """Create the output and log the static run metadata once (:meth:`start`).

        Raises:
            RuntimeError: the recorder is already open.
        """
        if self.is_open:
            raise RuntimeError(f"{type(self).__name__} for {self.target} is already open")
        self.every = max(1, int(meta.record_every))
        self.start(run_dir, meta)
        self.is_open = True

    def record(self, rec: StepRecord) -> None:
        """One control period: :meth:`write_period` when it is every K-th, else :meth:`skip_period`.

        Raises:
            RuntimeError: the recorder is not open (or closed).
        """
        if not self.is_open or self.closed:
            raise RuntimeError(f"{type(self).__name__}.record() on a recorder that is not open ({self.target})")
        write = self.n_records % self.every == 0
        self.n_records += 1
        if write:
            self.write_period(rec)
        else:
            self.skip_period(rec)

    def flush(self) -> None:
        """Push buffered data to the file while open (:meth:`flush_output`)."""
        if self.is_open and not self.closed:
            self.flush_output()

    def close(self, summary: dict | None = None) -> None:
        """Finish the output once (:meth:`finish`); later calls do nothing."""
        if self.closed:
            return
        self.closed = True
        self.finish(summary)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def start(self, run_dir: Path, meta: RunMeta) -> None:
        """Create the output and log the static metadata (``self.every`` is already K)."""
        raise NotImplementedError

    def write_period(self, rec: StepRecord) -> None:
        """Log a recorded period, its events included."""
        raise NotImplementedError

    def skip_period(self, rec: StepRecord) -> None:
        """Log the events of a period the every-K-th rule skips (nothing else)."""
        raise NotImplementedError

    def flush_output(self) -> None:
        """Push what is buffered to the file."""

    def finish(self, summary: dict | None) -> None:
        """Write ``summary`` (if given) and finish the file; called once, also when :meth:`open` failed
        or never ran (then only what :meth:`start` created is finished)."""
        raise NotImplementedError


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
