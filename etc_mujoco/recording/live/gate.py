"""The door of ``--live foxglove``: the port a viewer connects to, in front of the Foxglove SDK's server.

foxglove-sdk 0.30's WebSocket server accepts one subprotocol name, ``foxglove.sdk.v1``, and any
``Origin``/``Host``; it has no setting for either. The viewers of the last two years offer
``foxglove.websocket.v1`` (the npm ``@foxglove/ws-protocol`` client; Lichtblick before v1.22.1,
December 2025, and beside the new name since) or ``foxglove.sdk.v1`` (current Foxglove) — the
same protocol under two names. :class:`Gate` listens on the port the user asked for, checks the
WebSocket upgrade request and hands the connection to the SDK's server:

* ``Host`` must name the loopback (a DNS-rebinding page names its own host: ``400``), ``Origin``
  must be absent (a program, not a web page), ``null``/``file://`` (a desktop app's page) or a
  loopback http(s) origin — or one of the origins the user allowed (``--live-origin``). Anything
  else gets ``403`` and one warning line per origin (tested: ``tests/test_live_session.py``).
* A request offering ``foxglove.websocket.v1`` but not ``foxglove.sdk.v1`` is forwarded offering
  ``foxglove.sdk.v1``, and the server's answer names the client's subprotocol back; after the
  handshake the bytes pass through unchanged both ways (the frames do not depend on the name).

The SDK's server itself listens on a random loopback address (127.x.y.z on Linux) and port that
only the gate is told; it checks no Origin of its own.
"""

from __future__ import annotations

import io
import random
import socket
import sys
import threading
from http.client import parse_headers
from typing import IO
from urllib.parse import urlsplit

#: What the SDK's server accepts, and the older name of the same protocol.
SDK_SUBPROTOCOL = "foxglove.sdk.v1"
OLD_SUBPROTOCOL = "foxglove.websocket.v1"
#: Bytes of an upgrade request's head, at most; seconds a client may take to send it.
MAX_HEAD = 16 * 1024
HEAD_TIMEOUT = 5.0
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def internal_host() -> str:
    """A random loopback address for the SDK's server (Linux routes all of 127/8 to ``lo``)."""
    if sys.platform.startswith("linux"):
        host = f"127.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(2, 254)}"
        try:
            with socket.socket() as s:
                s.bind((host, 0))
            return host
        except OSError:
            pass
    return "127.0.0.1"


def _host_of(value: str) -> str:
    """The host part of a ``Host`` header (``[::1]:8765`` → ``::1``)."""
    return urlsplit(f"//{value.strip()}").hostname or ""


def origin_allowed(origin: str | None, allowed: tuple[str, ...] = ()) -> bool:
    """Whether a WebSocket client with this ``Origin`` header may connect: none (not a browser),
    ``null`` or ``file://`` (a desktop app's own page), a loopback http(s) origin, or one of ``allowed``
    (``*``: any)."""
    if origin is None or "*" in allowed or origin.rstrip("/") in {a.rstrip("/") for a in allowed}:
        return True
    if origin == "null" or origin.startswith("file://"):
        return True
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and (parts.hostname or "") in LOCAL_HOSTS


def _read_head(conn: socket.socket) -> bytes | None:
    """The request's bytes up to and including the blank line (and whatever came after it), or
    ``None`` if it is too long, too slow or cut."""
    conn.settimeout(HEAD_TIMEOUT)
    data = b""
    while b"\r\n\r\n" not in data:
        if len(data) > MAX_HEAD:
            return None
        chunk = conn.recv(4096)
        if not chunk:
            return None
        data += chunk
    conn.settimeout(None)
    return data


def _rewrite_request(head: bytes) -> tuple[bytes, str | None, str | None]:
    """(the request to forward, the subprotocol to name back to the client or ``None``, the Origin).
    Raises ValueError for a head that is not an HTTP request or whose Host is not the loopback."""
    text, _, rest = head.partition(b"\r\n\r\n")
    line, _, fields = text.partition(b"\r\n")
    msg = parse_headers(io.BytesIO(fields + b"\r\n\r\n"))
    if not line.startswith(b"GET ") or _host_of(msg.get("Host", "")) not in LOCAL_HOSTS:
        raise ValueError("not a WebSocket request for this host")
    offered = [p.strip() for v in msg.get_all("Sec-WebSocket-Protocol") or [] for p in v.split(",")]
    back = None
    if OLD_SUBPROTOCOL in offered and SDK_SUBPROTOCOL not in offered:
        back = OLD_SUBPROTOCOL
        del msg["Sec-WebSocket-Protocol"]
        msg["Sec-WebSocket-Protocol"] = SDK_SUBPROTOCOL
    out = line + b"\r\n" + b"".join(f"{k}: {v}\r\n".encode("latin-1") for k, v in msg.items())
    return out + b"\r\n" + rest, back, msg.get("Origin")


def _rewrite_response(head: bytes, back: str | None) -> bytes:
    """The server's answer with ``foxglove.sdk.v1`` named as ``back`` (the client's name for it)."""
    if back is None:
        return head
    text, sep, rest = head.partition(b"\r\n\r\n")
    lines = [
        f"Sec-WebSocket-Protocol: {back}".encode() if ln.lower().startswith(b"sec-websocket-protocol:") else ln
        for ln in text.split(b"\r\n")
    ]
    return b"\r\n".join(lines) + sep + rest


def _pump(src: socket.socket, dst: socket.socket) -> None:
    """Copy ``src`` to ``dst`` until either ends; then end both."""
    try:
        while chunk := src.recv(65536):
            dst.sendall(chunk)
    except OSError:
        pass
    for s in (src, dst):
        try:
            s.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        s.close()


class Gate:
    """Listens on ``127.0.0.1:port`` and hands checked WebSocket clients to the server at ``upstream``.

    ``allowed``: Origins accepted beyond the local ones (:func:`origin_allowed`). ``echo``: where the
    one line per refused origin goes. :meth:`close` ends the listener and every connection.
    """

    def __init__(
        self, port: int, upstream: tuple[str, int], allowed: tuple[str, ...] = (), echo: IO[str] | None = None
    ) -> None:
        self.upstream, self.allowed = upstream, allowed
        self.echo = echo if echo is not None else sys.stderr
        self.refused: set[str] = set()
        self._conns: set[socket.socket] = set()
        self._lock = threading.Lock()
        self._listener = socket.create_server(("127.0.0.1", port))
        self.port = int(self._listener.getsockname()[1])
        self._closed = False
        threading.Thread(target=self._accept, name="etc-mujoco-live-gate", daemon=True).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                conn, _ = self._listener.accept()
            except OSError:
                return
            with self._lock:
                self._conns.add(conn)
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _refuse(self, conn: socket.socket, status: str, origin: str | None) -> None:
        try:
            conn.sendall(f"HTTP/1.1 {status}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n".encode())
        except OSError:
            pass
        conn.close()
        if origin is not None and origin not in self.refused:
            self.refused.add(origin)
            print(
                f"live: refused a Foxglove client from origin {origin} (a web page; allow it with --live-origin {origin})",
                file=self.echo,
                flush=True,
            )

    def _serve(self, conn: socket.socket) -> None:
        try:
            head = _read_head(conn)
            request, back, origin = _rewrite_request(head) if head is not None else (b"", None, None)
        except (OSError, ValueError):
            head = None
        if head is None or not request:
            self._refuse(conn, "400 Bad Request", None)
            return
        if not origin_allowed(origin, self.allowed):
            self._refuse(conn, "403 Forbidden", origin)
            return
        try:
            up = socket.create_connection(self.upstream, timeout=HEAD_TIMEOUT)
            up.sendall(request)
            answer = _read_head(up)
        except OSError:
            answer = None
        if answer is None:
            self._refuse(conn, "502 Bad Gateway", None)
            return
        with self._lock:
            self._conns.add(up)
        try:
            conn.sendall(_rewrite_response(answer, back))
        except OSError:
            pass
        threading.Thread(target=_pump, args=(up, conn), daemon=True).start()
        _pump(conn, up)

    def close(self) -> None:
        self._closed = True
        self._listener.close()
        with self._lock:
            conns, self._conns = list(self._conns), set()
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            c.close()


__all__ = ["Gate", "OLD_SUBPROTOCOL", "SDK_SUBPROTOCOL", "internal_host", "origin_allowed"]
