"""Running ``python -m etc_mujoco`` in a child process, shared by the subprocess test modules."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path


def ctrl_c_group(proc: subprocess.Popen, timeout: float = 45) -> str:
    """Ctrl-C to the child's process group (as a terminal sends it); its stderr once it ended.
    Fails the test (after SIGKILL) if it does not stop within ``timeout`` seconds."""
    import os

    import pytest

    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"the command did not stop within {timeout:g} s of Ctrl-C")
    return err


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL to the process group of a child started with ``start_new_session`` that is still
    running (a test's ``finally``: nothing is left behind when an assertion failed)."""
    import os

    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def child_default_sigint() -> None:  # a parent started with SIGINT ignored would pass SIG_IGN on
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def etc(
    *args: str, cwd: Path | None = None, env: dict | None = None, stdout=subprocess.PIPE, timeout: float = 120
) -> subprocess.CompletedProcess:
    """``etc-mujoco ARGS`` as a child; stderr always captured, stdout captured unless redirected."""
    return subprocess.run(
        [sys.executable, "-m", "etc_mujoco", *args],
        cwd=cwd,
        env=env,
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        timeout=timeout,
        preexec_fn=child_default_sigint,
    )


def popen_run(*args: str, cwd: Path | None = None, env: dict | None = None) -> subprocess.Popen:
    """``etc-mujoco run ARGS`` started in a child, its stdout and stderr as text pipes."""
    return subprocess.Popen(
        [sys.executable, "-m", "etc_mujoco", "run", *args],
        cwd=cwd,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
