"""``--realtime FACTOR``: the loop paced to wall time, so a person watching sees the run at the
speed it simulates (``FACTOR`` simulated seconds per wall second).

The pacing only waits: the simulation, and so every file written, is what it is unpaced (which
periods fall into which flush changes, as with any machine's speed; never the content). A wait
ends early when Ctrl-C/SIGTERM was asked for (the loop stops at the next period).
"""

from __future__ import annotations

import time

from .interrupts import active_stop

#: Longest single sleep [s]: a signal is answered within it.
SLICE = 0.05


class Pacer:
    """Holds each period back until ``t / factor`` wall seconds after the first one (``factor``
    > 0: 1 is real time, 2 twice as fast). Tested: tests/test_live_session.py."""

    def __init__(self, factor: float) -> None:
        if not factor > 0:
            raise ValueError(f"pacing factor must be > 0, got {factor}")
        self.factor = float(factor)
        self._start: float | None = None  # wall time of simulated t = 0

    def wait(self, t: float) -> None:
        """Sleep until simulated time ``t`` is due in wall time (or a stop was asked for)."""
        now = time.monotonic()
        if self._start is None:
            self._start = now - t / self.factor
            return
        due = self._start + t / self.factor
        while now < due:
            stop = active_stop()
            if stop is not None and stop.requested:
                return
            time.sleep(min(SLICE, due - now))
            now = time.monotonic()


__all__ = ["Pacer"]
