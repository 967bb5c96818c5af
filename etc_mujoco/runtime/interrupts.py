"""Deferred Ctrl-C, SIGTERM and SIGHUP: a signal becomes a request the simulation loop acts on between periods."""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator


class StopRequest:
    """Set by SIGINT/SIGTERM/SIGHUP while :func:`deferred_interrupts` is active; read between periods.

    Attributes:
        signal: name of the first signal received (``"SIGINT"``, ``"SIGTERM"``), ``""`` if none.
        count: signals received so far.
        shield: > 0 while the loop hands a period to the recorders: a second signal then only sets
            :attr:`escape`, and the loop raises ``KeyboardInterrupt`` right after the call, so a
            period is recorded whole or not at all and the summary can match the recording.
        escape: a second signal arrived while shielded.
    """

    def __init__(self) -> None:
        self.signal = ""
        self.count = 0
        self.shield = 0
        self.escape = False

    @property
    def requested(self) -> bool:
        return bool(self.signal)


#: The signals that stop a run: Ctrl-C, ``kill``, and a hangup (the terminal closed, ssh dropped).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_ACTIVE_STOP: StopRequest | None = None
_POOL_WORKER = False


def active_stop() -> StopRequest | None:
    """The request of the :func:`deferred_interrupts` in force, if any: a wait that must answer a
    signal within a second (a live viewer's, ``--live-wait``) reads it."""
    return _ACTIVE_STOP


def mark_pool_worker() -> None:
    """This process is a pool worker (etc_mujoco.runtime.executor): its parent owns Ctrl-C and SIGTERM
    must end it at once, so :func:`deferred_interrupts` installs nothing here."""
    global _POOL_WORKER
    _POOL_WORKER = True


def is_pool_worker() -> bool:
    """Whether :func:`mark_pool_worker` marked this process (a worker of a parallel many-run command)."""
    return _POOL_WORKER


@contextmanager
def deferred_interrupts() -> Iterator[StopRequest]:
    """Turn SIGINT, SIGTERM and SIGHUP into a request the loop acts on at the next control period.

    A ``KeyboardInterrupt`` raised at an arbitrary bytecode could land inside a recorder while it
    writes a chunk and leave a corrupt file; inside this context the first signal only sets
    :attr:`StopRequest.signal`, the loop stops cleanly at the next period boundary and every file
    is closed normally. A *second* signal raises ``KeyboardInterrupt`` at once (the escape hatch
    when something hangs). Re-entrant (an inner use shares the outer request); outside the main
    thread, or for a signal the process was started with ignored (``SIG_IGN``), it changes nothing.
    """
    global _ACTIVE_STOP
    if _ACTIVE_STOP is not None:
        yield _ACTIVE_STOP
        return
    stop = StopRequest()
    if _POOL_WORKER or threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: object) -> None:
        stop.count += 1
        if stop.requested:
            if stop.shield > 0:
                stop.escape = True
                return
            raise KeyboardInterrupt
        stop.signal = signal.Signals(signum).name

    previous = {}
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, handler)
    _ACTIVE_STOP = stop
    try:
        yield stop
    finally:
        _ACTIVE_STOP = None
        for sig, old in previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)


__all__ = ["STOP_SIGNALS", "StopRequest", "active_stop", "deferred_interrupts", "is_pool_worker", "mark_pool_worker"]
