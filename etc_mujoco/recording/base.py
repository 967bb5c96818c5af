"""What every recorder is to the simulation loop: the :class:`Recorder` protocol, and
:class:`MultiRecorder`, which forwards to several and always closes them all."""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Protocol, runtime_checkable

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
