"""``etc-mujoco view``: a run's ``run.rrd`` opened in the rerun viewer shipped with rerun-sdk."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

from ..errors import ConfigError, EtcError
from ..runtime.environment import has_display
from .base import RRD_FILE


class ViewerError(EtcError):
    """The rerun viewer cannot be started (no display, no ``rerun`` executable, viewer failed)."""

    exit_code = 1


def rerun_command() -> list[str]:
    """The ``rerun`` CLI shipped in the rerun-sdk wheel, next to this interpreter if possible."""
    exe = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def view(run_dir: Path, *, web: bool = False) -> int:
    """Open ``run_dir/run.rrd`` (or an ``.rrd`` path) in the rerun viewer and wait for it to close.

    Args:
        run_dir: a run directory holding ``run.rrd``, or the ``.rrd`` file itself.
        web: serve the web viewer instead of opening the native one (needs no display; the
            viewer prints its URL, Ctrl-C stops it).

    Returns:
        0 once the viewer has been closed (an exit code for the CLI).

    Raises:
        ConfigError: there is no such recording.
        ViewerError: no display (``DISPLAY``/``WAYLAND_DISPLAY`` unset on Linux) for the native
            viewer, the ``rerun`` executable cannot be started, or the viewer exited with an error.
        KeyboardInterrupt: Ctrl-C; the viewer is terminated first.
    """
    path = Path(run_dir)
    if path.is_dir():
        path = path / RRD_FILE
    if not path.is_file():
        raise ConfigError(f"no rerun recording at {path} (was the run made with record.rerun = false?)")
    if not web and not has_display():
        raise ViewerError(
            f"cannot open the rerun viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset). "
            f"Copy {path} to a machine with a display and run `rerun {path.name}`, "
            f"or serve the web viewer: `rerun --web-viewer {path}`."
        )
    # a free port of its own: the rerun CLI hands the file to whatever listens on its port (9876 by
    # default) and even --new probes it; --bind: the viewer's gRPC server on the loopback only
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [*rerun_command(), "--port", str(port), "--bind", "127.0.0.1", *(["--web-viewer"] if web else []), str(path)]
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
    except OSError as e:
        raise ViewerError(f"cannot start the rerun viewer ({' '.join(cmd)}): {e}") from e
    try:
        rc = proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
        raise
    if rc != 0:
        raise ViewerError(f"the rerun viewer exited with code {rc} ({' '.join(cmd)})")
    return 0
