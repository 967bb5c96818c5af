"""Watching a run as a person does: the layouts the viewers open on, joining late with the
official Foxglove client, a paced loop, a viewer that stalls, a web page that should not get in,
a port someone else holds.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Iterator

import pytest
from mcap.reader import make_reader
from subprocess_cli import popen_run

ROOT = Path(__file__).parents[1]


def _cli(*args: str) -> subprocess.Popen:
    return popen_run(*args, cwd=ROOT)


def test_the_rerun_blueprint_has_the_views_docs_recordings_lists() -> None:
    """docs/recordings.md, "Default blueprint": per follower tab, 7 views for the paper controller
    (tracking, control & events, weights, inter-event/K_u, applied/saturation, identifier, RBF
    basis), 4 for PD (no networks), in that order."""
    from etc_mujoco.config import load
    from etc_mujoco.recording.rerun_blueprint import default_blueprint
    from etc_mujoco.sim.build import build_run
    from etc_mujoco.sim.recorded import run_meta

    names = {}
    for preset in (None, "pd"):
        cfg = load(preset=preset)
        parts = build_run(cfg)
        meta = run_meta(cfg, parts.plant, parts.graph, parts.controller)
        arms, tabs = default_blueprint(meta).root_container.contents
        assert type(arms).__name__ == "Spatial3DView" and [t.name for t in tabs.contents] == [
            f"follower {i}" for i in range(1, 4)
        ]
        names[preset] = [v.name.split(": ", 1)[1] for v in tabs.contents[0].contents]
    assert names[None] == [
        "tracking",
        "control & events",
        "weights",
        "inter-event, K_u",
        "applied torque, saturation",
        "identifier ĥ_k vs true h*_k",
        "RBF basis activation max S",
    ]
    assert names["pd"] == ["tracking", "control & events", "inter-event, K_u", "applied torque, saturation"]
    doc = (ROOT / "docs/recordings.md").read_text()
    assert "7 views\n  for the paper controller, 4 for PD" in doc and "2×2 grid" not in doc


# -- a viewer that stalls ------------------------------------------------------------------------------
def _end_listener(server: socket.socket) -> None:
    """Stop listening now: a bare close() leaves the socket listening while a thread blocks in accept()."""
    try:
        server.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    server.close()


@pytest.fixture
def silent_viewer() -> Iterator[int]:
    """A TCP server on 127.0.0.1 that accepts every connection and never reads (tiny receive
    buffers): what a hung viewer or a squatting program looks like to rerun's gRPC sink. Its port."""
    server = socket.create_server(("127.0.0.1", 0))
    held: list[socket.socket] = []

    def accept() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            held.append(conn)

    threading.Thread(target=accept, daemon=True).start()
    yield int(server.getsockname()[1])
    _end_listener(server)
    for conn in held:
        conn.close()


def _run(*args: str, timeout: float = 240) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "etc_mujoco", "run", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    return r, time.monotonic() - t0


def _run_dir(stdout: str) -> Path:
    return Path(next(ln for ln in stdout.splitlines() if ln.startswith("run directory: ")).split(": ", 1)[1])


def test_a_rerun_viewer_that_never_reads_is_dropped_and_the_run_is_whole(tmp_path: Path, silent_viewer: int) -> None:
    """``--live rerun+grpc://`` to a server that accepts and never reads: one warning after the
    bounded wait, exit 0, summary ok with every result of the same run without a live target,
    run.mcap byte for byte that run's messages, run.rrd complete; the loop's wall time is that
    run's plus at most two waits (a flush and the close)."""
    from etc_mujoco.recording.live_rerun import LIVE_WAIT

    common = ("--duration", "4", "--realtime", "0")
    ref, _ = _run(*common, "--out", str(tmp_path / "ref"))
    assert ref.returncode == 0, ref.stderr
    url = f"rerun+grpc://127.0.0.1:{silent_viewer}"
    r, _ = _run(*common, "--live", url, "--out", str(tmp_path / "live"))
    assert r.returncode == 0, r.stderr
    warned = [ln for ln in r.stderr.splitlines() if "stopped streaming to the rerun viewer" in ln]
    assert len(warned) == 1 and "the run goes on" in warned[0]
    a, b = _run_dir(ref.stdout), _run_dir(r.stdout)
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sb["status"] == "ok" and sb["followers"] == sa["followers"] and sb["t_reached"] == 4.0
    assert list(sb["live"].values())[0].startswith("dropped at t = ")
    assert sb["wall_time"] <= sa["wall_time"] + 2 * LIVE_WAIT + 5  # a loaded machine's spread on top

    def messages(d: Path) -> list[tuple[str, int, bytes]]:
        with open(d / "run.mcap", "rb") as f:
            reader = make_reader(f)
            assert reader.get_summary() is not None  # finished
            return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in reader.iter_messages(log_time_order=False)]

    assert messages(b) == messages(a)
    rerun = Path(sys.executable).parent / "rerun"
    verify = subprocess.run([str(rerun), "rrd", "verify", str(b / "run.rrd")], capture_output=True, timeout=120)
    assert verify.returncode == 0, verify.stderr[-2000:]


def test_sigterm_while_a_rerun_viewer_stalls_exits_130_at_once(tmp_path: Path, silent_viewer: int) -> None:
    """SIGTERM while the run waits for a viewer that never reads: exit 130, the files finished,
    within a second of the signal on an idle machine (the bound here leaves room for a loaded one;
    before, the run ignored SIGTERM for good)."""
    proc = _cli(
        "--duration", "60", "--realtime", "0", "--live", f"rerun+grpc://127.0.0.1:{silent_viewer}",
        "--out", str(tmp_path),
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("run directory: "), line
        time.sleep(3.5)  # the first flush waits for the viewer after record.flush_wall = 2 s
        assert proc.poll() is None
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert elapsed < 5.0, elapsed
    s = json.loads((Path(line.split(": ", 1)[1].strip()) / "summary.json").read_text())
    assert s["status"] == "interrupted"


# -- the rerun viewer's port, and a display ------------------------------------------------------------
@pytest.fixture
def squatter_9876() -> Iterator[list[socket.socket]]:
    """Another program on 127.0.0.1:9876 (the rerun viewer's usual port) that accepts and never
    reads; the connections it got (none may come from us)."""
    for _ in range(50):  # a viewer of an earlier test may still be closing it
        try:
            server = socket.create_server(("127.0.0.1", 9876))
            break
        except OSError:
            time.sleep(0.2)
    else:
        pytest.skip("127.0.0.1:9876 is in use here")
    got: list[socket.socket] = []

    def accept() -> None:
        while True:
            try:
                got.append(server.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    yield got
    _end_listener(server)
    for conn in got:
        conn.close()


@pytest.fixture
def xvfb() -> Iterator[str]:
    """A virtual X display (Xvfb), its DISPLAY value; skipped where Xvfb is not installed."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    proc = subprocess.Popen([exe, "-displayfd", "1", "-screen", "0", "1024x768x24"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    number = proc.stdout.readline().strip()
    assert number.isdigit(), "Xvfb did not start"
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def _listens_on_loopback_only(port: int) -> bool:
    """Every listening TCP socket on ``port`` (``/proc/net/tcp*``) is bound to the loopback."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for row in Path(table).read_text().splitlines()[1:]:
            local, state = row.split()[1], row.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:
                found.append(address in ("0100007F", "00000000000000000000000001000000"))
    return bool(found) and all(found)


def test_live_rerun_without_a_display_hands_nothing_to_what_holds_9876(
    tmp_path: Path, squatter_9876: list[socket.socket]
) -> None:
    """Whatever listens on 9876 is not taken for a rerun viewer: without a display ``--live rerun``
    is the one-line "no display" error (before, the run streamed to the squatter, exit 0)."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run(
        [sys.executable, "-m", "etc_mujoco", "run", "--duration", "0.2", "--live", "--out", str(tmp_path / "o")],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert r.returncode == 1 and "no display" in r.stderr, r.stderr
    assert squatter_9876 == [] and not (tmp_path / "o").exists()


def test_live_rerun_spawns_its_own_viewer_on_the_loopback_under_xvfb(
    tmp_path: Path, xvfb: str, squatter_9876: list[socket.socket]
) -> None:
    """Where a display exists the viewer is spawned (before: "Rerun is disabled - spawn() call
    ignored"), its gRPC server bound to 127.0.0.1 only and, 9876 being taken, on another port; the
    squatter gets nothing; the run streams to the viewer and ends normally."""
    r = subprocess.run(
        [sys.executable, "-m", "etc_mujoco", "run", "--duration", "1", "--live", "--no-mcap", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=180, env={**os.environ, "DISPLAY": xvfb},
    )  # fmt: skip
    if "exited at once" in r.stderr:  # e.g. a software renderer without what the viewer draws with
        pytest.skip(f"the rerun viewer cannot run on this display: {r.stderr.strip()[-300:]}")
    line = next((ln for ln in r.stderr.splitlines() if ln.startswith("live: spawned the rerun viewer")), "")
    assert line, r.stderr
    pid, port = int(line.split("(pid ")[1].split(")")[0]), int(line.split("127.0.0.1:")[1].split(";")[0])
    try:
        assert r.returncode == 0, r.stderr
        assert port != 9876 and "taken by another program" in line
        assert _listens_on_loopback_only(port)
        assert squatter_9876 == []
        s = json.loads((_run_dir(r.stdout) / "summary.json").read_text())
        assert s["status"] == "ok" and list(s["live"].values()) == ["streamed to the end"]
    finally:
        os.kill(pid, signal.SIGTERM)


def test_view_opens_its_own_viewer_and_hands_nothing_to_what_holds_9876(
    tmp_path: Path, xvfb: str, squatter_9876: list[socket.socket]
) -> None:
    """``etc-mujoco view`` under a display: the rerun CLI gets ``--new`` (a viewer of its own; before,
    it forwarded the recording to whatever listened on 9876) and ``--bind 127.0.0.1``."""
    r, _ = _run("--duration", "0.2", "--no-mcap", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    proc = subprocess.Popen(
        [sys.executable, "-m", "etc_mujoco", "view", str(_run_dir(r.stdout))],
        cwd=ROOT, env={**os.environ, "DISPLAY": xvfb}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        time.sleep(6)
        assert squatter_9876 == []
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
