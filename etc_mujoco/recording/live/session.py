"""``etc-mujoco run --live``: stream a run, while it goes, to a rerun viewer and/or a Foxglove client.

Targets (``--live`` may be repeated; without a value it means ``rerun``):

* ``rerun`` — spawn the rerun viewer of the wheel (needs a display) and stream to it;
* ``rerun+grpc://HOST:PORT`` (or the SDK's own spelling ``rerun+http://HOST:PORT/proxy``) —
  stream to a viewer or proxy that already listens there;
* ``foxglove`` / ``foxglove:PORT`` — a Foxglove WebSocket server (``foxglove.websocket.v1``) on
  127.0.0.1, port 8765 by default (0: any free port); the port is printed.

The live streams carry exactly what the files get (the same rerun recording stream with one more
sink; the same Foxglove channels, on one :class:`foxglove.Context` shared by the MCAP writer and the
server); the files written do not change. Everything is checked and connected *before* the run
directory exists: a missing viewer is a one-line :class:`~etc_mujoco.recording.viewer.ViewerError`, a
malformed target a :class:`~etc_mujoco.errors.ConfigError` (exit 2).
"""

from __future__ import annotations

import socket
import sys
import time
from dataclasses import dataclass, field
from typing import IO, Any
from urllib.parse import urlsplit

from ...errors import ConfigError, EtcError

DEFAULT_RERUN_PORT = 9876  # the rerun viewer's usual gRPC port: a spawned one takes it if it is free
DEFAULT_FOXGLOVE_PORT = 8765
#: Seconds to wait for a viewer to accept a connection (probe, or after spawning one).
CONNECT_TIMEOUT = 5.0


class LiveError(EtcError):
    """A live viewer cannot be reached or started (one line, exit code 1)."""

    exit_code = 1


@dataclass(frozen=True)
class LiveTargets:
    """What ``--live`` asked for, parsed: ``rerun`` is ``"spawn"`` or a ``rerun+http://…/proxy``
    URL (or ``None``); ``foxglove`` the WebSocket port (or ``None``)."""

    rerun: str | None = None
    foxglove: int | None = None
    #: Web page origins the Foxglove server accepts beyond the local ones (``--live-origin``; ``*``: any).
    origins: tuple[str, ...] = ()


def parse_live(values: list[str] | None, origins: list[str] | None = None) -> LiveTargets:
    """Parse ``--live`` values (and ``--live-origin``'s); a ConfigError names the bad one."""
    rerun: str | None = None
    fox: int | None = None
    for raw in values or []:
        v = raw.strip()
        if v in ("rerun", "rerun+spawn"):
            target: str | None = "spawn"
        elif v.startswith(("rerun+grpc://", "rerun+http://", "rerun+https://", "rerun://")):
            target = _rerun_url(v)
        else:
            target = None
        if target is not None:
            if rerun is not None:
                raise ConfigError(f"--live {raw!r}: only one rerun target per run (already {rerun!r})")
            rerun = target
            continue
        if v == "foxglove" or v.startswith("foxglove:"):
            port_text = v.partition(":")[2] or str(DEFAULT_FOXGLOVE_PORT)
            if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
                raise ConfigError(f"--live {raw!r}: the Foxglove port must be an integer 0..65535")
            if fox is not None:
                raise ConfigError(f"--live {raw!r}: only one Foxglove server per run")
            fox = int(port_text)
            continue
        raise ConfigError(f"--live {raw!r}: unknown target; use rerun, rerun+grpc://HOST:PORT or foxglove[:PORT]")
    for origin in origins or []:
        parts = urlsplit(origin) if origin != "*" else None
        if parts is not None and (parts.scheme not in ("http", "https") or not parts.netloc):
            raise ConfigError(f"--live-origin {origin!r}: expected an origin like https://app.foxglove.dev, or *")
    if origins and fox is None:
        raise ConfigError("--live-origin needs --live foxglove")
    return LiveTargets(rerun=rerun, foxglove=fox, origins=tuple(o.rstrip("/") for o in origins or []))


def _rerun_url(value: str) -> str:
    """``rerun+grpc://HOST:PORT`` → the SDK's ``rerun+http://HOST:PORT/proxy``; a ConfigError if malformed."""
    try:  # urlsplit refuses an unclosed "[" (an IPv6 host), .port a port out of range
        parts = urlsplit(value)
        port = parts.port
    except ValueError:
        raise ConfigError(f"--live {value!r}: expected rerun+grpc://HOST:PORT") from None
    if not parts.hostname or port is None:
        raise ConfigError(f"--live {value!r}: expected rerun+grpc://HOST:PORT")
    scheme = "rerun+https" if parts.scheme == "rerun+https" else "rerun+http"
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"{scheme}://{host}:{port}/proxy"


def _reachable(host: str, port: int, timeout: float, retry: bool = False) -> OSError | None:
    """``None`` if something accepts TCP connections at host:port, else the error; ``retry``: keep
    trying for ``timeout`` seconds (a viewer that is starting)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, port), timeout=min(2.0, timeout)):
                return None
        except OSError as e:
            if not retry or time.monotonic() >= deadline:
                return e
            time.sleep(0.1)


@dataclass
class Live:
    """The connected live sinks of one run (from :func:`open_live`); :meth:`close` after the run."""

    targets: LiveTargets = field(default_factory=LiveTargets)
    rerun_url: str | None = None
    context: Any = None  # foxglove.Context of the live channels (the MCAP file has its own)
    server: Any = None  # foxglove WebSocketServer, behind the gate
    gate: Any = None  # recording.live.gate.Gate: the port clients connect to
    latch: Any = None  # recording.live.foxglove_server.Latch: last messages, sent again on subscribe
    foxglove_port: int | None = None
    #: ``--live-wait``: seconds to wait for the first subscriber before the loop (inf: no limit).
    wait: float | None = None
    #: What happened to each live target (``summary.json``'s ``live``), e.g. a dropped rerun stream.
    outcome: dict[str, str] = field(default_factory=dict)

    def before_loop(self, echo: IO[str] | None = None) -> None:
        """``--live-wait``: return when a Foxglove client subscribed (or the wait ended)."""
        if self.latch is not None and self.wait is not None and self.foxglove_port is not None:
            from .foxglove_server import wait_for_client

            wait_for_client(self.latch, self.wait, self.foxglove_port, echo if echo is not None else sys.stderr)

    def hold(self, echo: IO[str] | None = None) -> None:
        """``--live-hold``: keep the Foxglove server up after the run, until Ctrl-C."""
        if self.latch is not None and self.foxglove_port is not None:
            from .foxglove_server import hold

            hold(self.latch, self.foxglove_port, echo if echo is not None else sys.stderr)

    def close(self) -> None:
        gate, self.gate = self.gate, None
        if gate is not None:
            gate.close()
        server, self.server = self.server, None
        if server is not None:
            server.stop()

    def __enter__(self) -> Live:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_live(targets: LiveTargets, *, echo: IO[str] | None = None) -> Live:
    """Reach the rerun viewer (spawning it if asked) and start the Foxglove server; say where.

    Raises:
        LiveError: no display to spawn the viewer on, the viewer does not start, nothing listens
            at the rerun URL, or the Foxglove port cannot be bound.
    """
    echo = echo if echo is not None else sys.stderr
    live = Live(targets=targets)
    try:
        if targets.rerun == "spawn":
            live.rerun_url = _spawn_rerun(echo)
        elif targets.rerun is not None:
            parts = urlsplit(targets.rerun)
            assert parts.hostname is not None and parts.port is not None
            err = _reachable(parts.hostname, parts.port, CONNECT_TIMEOUT)
            if err is not None:
                raise LiveError(
                    f"--live: no rerun viewer listening at {targets.rerun} ({err.strerror or err}); "
                    f"start one with `rerun`, or use --live rerun to spawn one"
                )
            live.rerun_url = targets.rerun
        if live.rerun_url is not None:
            print(f"live: rerun stream to {live.rerun_url}", file=echo, flush=True)
        if targets.foxglove is not None:
            from .foxglove_server import start_foxglove

            try:
                live.context, live.server, live.gate, live.latch = start_foxglove(
                    targets.foxglove, targets.origins, echo
                )
            except Exception as e:  # noqa: BLE001 - OSError or the SDK's RuntimeError subclass: one line
                raise LiveError(
                    f"--live foxglove: cannot start the WebSocket server on 127.0.0.1:{targets.foxglove} ({e})"
                ) from None
            live.foxglove_port = int(live.gate.port)
            print(
                f"live: Foxglove WebSocket server on ws://127.0.0.1:{live.foxglove_port} "
                "(Foxglove: Open connection → Foxglove WebSocket)",
                file=echo,
                flush=True,
            )
    except BaseException:
        live.close()
        raise
    return live


def _spawn_rerun(echo: IO[str]) -> str:
    """Start the wheel's rerun viewer (:func:`~etc_mujoco.recording.live.rerun_stream.spawn_viewer`) and say where."""
    from ...runtime.environment import has_display
    from .rerun_stream import SpawnError, spawn_viewer

    if not has_display():
        raise LiveError(
            "--live rerun: no display to open the rerun viewer on (DISPLAY and WAYLAND_DISPLAY are "
            "unset); start `rerun --serve-grpc` somewhere and use --live rerun+grpc://HOST:PORT"
        )
    try:
        pid, port = spawn_viewer(DEFAULT_RERUN_PORT)
    except SpawnError as e:
        raise LiveError(str(e)) from None
    taken = (
        ""
        if port == DEFAULT_RERUN_PORT
        else f"; 127.0.0.1:{DEFAULT_RERUN_PORT} is taken by another program, which gets nothing "
        f"(--live rerun+grpc://127.0.0.1:{DEFAULT_RERUN_PORT} streams to it)"
    )
    print(f"live: spawned the rerun viewer (pid {pid}) on 127.0.0.1:{port}{taken}", file=echo, flush=True)
    return f"rerun+http://127.0.0.1:{port}/proxy"


__all__ = ["Live", "LiveError", "LiveTargets", "open_live", "parse_live"]
