"""Whether ``--ray-address`` names a Ray cluster that answers, decided within a bounded time.

``ray.init(address=...)`` retries a cluster that does not answer for minutes (400–822 s measured
with nothing listening, or with ``auto`` finding a cluster that is gone), printing Ray's GCS
warnings. :func:`probe_ray_address` decides first: a TCP connection to ``HOST:PORT`` (refused at
once when nothing listens), then ``ray.init`` in a child process that is killed after
:data:`RAY_CONNECT_TIMEOUT` seconds. Either failure is one :class:`ExecutorError` line naming the
address (tests/system/test_hostile_limits.py, ``test_a_wrong_ray_address_fails_within_15_s``).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time

from ..errors import EtcError

#: Seconds a cluster has to answer ``ray.init`` before the command gives up (TCP check included).
RAY_CONNECT_TIMEOUT = 10.0

#: Seconds the TCP connection to ``HOST:PORT`` may take.
TCP_TIMEOUT = 5.0

_PROBE = "import sys, ray; ray.init(address=sys.argv[1], log_to_driver=False); print('ok')"


class RayAddressError(EtcError):
    """``--ray-address`` names no Ray cluster that answers (exit code 1)."""


def _host_port(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` / ``ray://HOST:PORT`` / ``[v6]:PORT``; None for ``auto`` or no port."""
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return None
    return host.strip("[]"), int(port)


def probe_ray_address(address: str, timeout: float = RAY_CONNECT_TIMEOUT) -> None:
    """Return when a Ray cluster at ``address`` accepts a driver within ``timeout`` seconds, else
    raise :class:`RayAddressError` naming the address and what was found."""
    start = time.monotonic()
    target = _host_port(address)
    if target is not None:
        try:
            socket.create_connection(target, timeout=min(TCP_TIMEOUT, timeout)).close()
        except OSError as exc:
            raise RayAddressError(
                f"--ray-address {address!r}: nothing accepts connections at {target[0]}:{target[1]} "
                f"({exc.strerror or exc}); start the cluster or fix the address"
            ) from None
    left = max(1.0, timeout - (time.monotonic() - start))
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE, address],
            capture_output=True,
            text=True,
            timeout=left,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # Ctrl-C reaches this process; run() kills the child on any exception
        )
    except subprocess.TimeoutExpired:
        raise RayAddressError(
            f"--ray-address {address!r}: no Ray cluster answered within {timeout:g} s (not a Ray cluster, "
            "one that is gone, or one of another Ray version)"
        ) from None
    if proc.returncode != 0 or proc.stdout.strip() != "ok":
        lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip() and not ln.startswith((" ", "["))]
        reason = lines[-1] if lines else f"exit status {proc.returncode}"
        raise RayAddressError(f"--ray-address {address!r}: cannot connect to a Ray cluster: {reason}")


__all__ = ["RAY_CONNECT_TIMEOUT", "RayAddressError", "probe_ray_address"]
