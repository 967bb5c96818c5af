"""``--live foxglove``: a session a person can join — the server, the late subscriber, the waits.

* :func:`start_foxglove`: the Foxglove SDK's WebSocket server on a private loopback address, behind
  the :class:`~etc_mujoco.recording.live.gate.Gate` on the port the user asked for (subprotocol
  names and Origin/Host checks).
* :class:`Latch`: the SDK has no latched topics, so a client that subscribes after ``/scene`` (one
  message, at the first period) or between periods would wait for the next message or never get
  one. The live channels remember their last message; when a client subscribes to a channel
  (the SDK's ``on_subscribe``, on its own thread) the run's thread sends that message again, at
  its own log time, at the next period or while it waits. The live channels are not the file's:
  the MCAP file is written on a context of its own, so a message sent again never reaches it
  (tested: tests/test_live_session.py compares the files).
* :func:`wait_for_client` (``--live-wait [SECONDS]``): the loop starts when the first client
  subscribes; :func:`hold` (``--live-hold``): after the run the server stays up until Ctrl-C.
  Both answer Ctrl-C/SIGTERM within 0.1 s.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from typing import IO, Any, Callable

from foxglove.websocket import ServerListener

from ...runtime.interrupts import deferred_interrupts
from .gate import Gate, internal_host

#: Longest single wait [s] between two looks at a signal and at new subscriptions.
SLICE = 0.1


class Latch(ServerListener):
    """The last message of every live channel, sent again to whoever subscribes to it later.

    Also the server's listener: :meth:`on_subscribe` is the SDK's callback (any thread); only
    :meth:`resend`, on the run's thread, logs."""

    def __init__(self) -> None:
        self.subscribed = threading.Event()
        self._pending: queue.SimpleQueue[int] = queue.SimpleQueue()
        self._last: dict[int, tuple[Callable[..., None], Any, int]] = {}

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._pending.put(int(channel.id))
        self.subscribed.set()

    def wrap(self, channel: Any) -> Callable[..., None]:
        """``channel.log`` that also remembers the message (the same call signature)."""
        cid, log, last = int(channel.id()), channel.log, self._last

        def logged(msg: Any, log_time: int) -> None:
            log(msg, log_time=log_time)
            last[cid] = (log, msg, log_time)

        return logged

    def resend(self) -> None:
        """Send the last message of every channel subscribed to since the last call."""
        while True:
            try:
                cid = self._pending.get_nowait()
            except queue.Empty:
                return
            found = self._last.get(cid)
            if found is not None:
                log, msg, log_time = found
                log(msg, log_time=log_time)


def start_foxglove(port: int, origins: tuple[str, ...], echo: IO[str]) -> tuple[Any, Any, Gate, Latch]:
    """(context, server, gate, latch): the SDK's server on a random loopback address and port, the
    gate on 127.0.0.1:``port`` in front of it. Raises whatever binding raises (OSError, the SDK's
    RuntimeError)."""
    import foxglove

    context, latch = foxglove.Context(), Latch()
    host = internal_host()
    server = foxglove.start_server(name="etc-mujoco", host=host, port=0, context=context, server_listener=latch)
    try:
        gate = Gate(port, (host, int(server.port)), allowed=origins, echo=echo)
    except BaseException:
        server.stop()
        raise
    return context, server, gate, latch


def wait_for_client(latch: Latch, seconds: float, port: int, echo: IO[str]) -> None:
    """Return when a client has subscribed to a channel, ``seconds`` have passed (``inf``: no
    limit) or Ctrl-C/SIGTERM was asked for (the loop then stops at its first period)."""
    limit = "" if math.isinf(seconds) else f" (at most {seconds:g} s)"
    print(f"live: waiting for a Foxglove client on ws://127.0.0.1:{port} to subscribe{limit}", file=echo, flush=True)
    deadline = time.monotonic() + seconds
    with deferred_interrupts() as stop:
        while not latch.subscribed.wait(SLICE):
            if stop.requested:
                return
            if time.monotonic() >= deadline:
                print(f"live: no client subscribed within {seconds:g} s; the run starts", file=echo, flush=True)
                return
    print("live: a client subscribed; the run starts", file=echo, flush=True)


def hold(latch: Latch, port: int, echo: IO[str]) -> None:
    """Keep the server up (answering late subscribers with the last messages) until Ctrl-C/SIGTERM."""
    print(
        f"live: the run is over; the Foxglove server stays up on ws://127.0.0.1:{port} until Ctrl-C",
        file=echo,
        flush=True,
    )
    with deferred_interrupts() as stop:
        while not stop.requested:
            latch.resend()
            time.sleep(SLICE)


__all__ = ["Latch", "hold", "start_foxglove", "wait_for_client"]
