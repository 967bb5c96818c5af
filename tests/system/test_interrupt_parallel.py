"""Ctrl-C on the commands that run many simulations: they stop at once, exit 130, leave no workers."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
from subprocess_cli import ctrl_c_group


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize(
    "argv,workers",
    [
        (["montecarlo", "--seeds", "8", "--batch", "2", "--workers", "2"], 2),
        (["montecarlo", "--seeds", "4", "--batch", "2", "--workers", "1"], 0),
        (["reproduce", "--presets", "paper", "--workers", "2"], 2),
        (["reproduce", "--presets", "paper", "--workers", "1"], 0),
    ],
)
def test_ctrl_c_stops_parallel_commands(tmp_path, argv, workers):
    """SIGINT to the whole process group (what a terminal's Ctrl-C does) while runs are going."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "etc_mujoco", *argv, "--duration", "120", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    kids: list[int] = []
    while time.monotonic() < deadline:  # wait until the work has really started
        kids = _children(proc.pid)
        if len(kids) >= workers and time.monotonic() > deadline - 54:
            break
        time.sleep(0.2)
    err = ctrl_c_group(proc)
    assert proc.returncode == 130, err
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)], "worker processes left behind"
    assert "Traceback" not in err, err


def _mask_of_worker(_job: int) -> list[int]:
    import signal

    return sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, []))


def test_pool_workers_start_with_stop_signals_held(monkeypatch):
    """A Ctrl-C while the pool's workers start waits until they have started (no worker traceback,
    the one line and exit 130 of the test above); once started, a worker holds nothing back."""
    import multiprocessing
    import signal

    from etc_mujoco.runtime.executor import START_HELD, LocalExecutor

    ctx = multiprocessing.get_context("spawn")
    real_pool = ctx.Pool
    seen: list[set[int]] = []

    def pool(*args, **kwargs):
        seen.append({int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])})
        return real_pool(*args, **kwargs)

    monkeypatch.setattr(ctx, "Pool", pool)
    before = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    masks = [m for _, m in LocalExecutor(2).imap(_mask_of_worker, [0, 1, 2], "mask", progress=False)]
    assert seen and {int(s) for s in START_HELD} <= seen[0]  # held while the workers start
    assert signal.pthread_sigmask(signal.SIG_BLOCK, []) == before  # and released after
    assert all(not set(m) & {int(s) for s in START_HELD} for m in masks)  # workers hold nothing
