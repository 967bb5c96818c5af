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


def _stderr_line(proc: subprocess.Popen, prefix: str, timeout: float = 120) -> tuple[str, list[str]]:
    """The first stderr line starting with ``prefix``, and the lines before it."""
    deadline = time.monotonic() + timeout
    assert proc.stderr is not None
    seen: list[str] = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if line.startswith(prefix):
            return line, seen
        assert line or proc.poll() is None, f"the run ended without printing {prefix!r}: {seen}"
        seen.append(line)
    raise AssertionError(f"no {prefix!r} line within {timeout} s")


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
    from etc_mujoco.recording.live.rerun_stream import LIVE_WAIT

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


# -- a person joins with the official Foxglove client ----------------------------------------------------
NODE_NEEDED = ("@foxglove/ws-protocol", "ws")


def _node_modules() -> Path:
    modules = Path(os.environ.get("ETC_MUJOCO_NODE_MODULES", ROOT / ".ci/node/node_modules"))
    if shutil.which("node") is None or not all((modules / name).is_dir() for name in NODE_NEEDED):
        pytest.skip(f"node or the npm packages {', '.join(NODE_NEEDED)} are absent (.ci/run installs them)")
    return modules


def _reap(*procs: subprocess.Popen | None) -> None:
    """Kill what a failed test left running."""
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()


def _join(modules: Path, url: str, delay_ms: int) -> subprocess.Popen:
    """tests/node/live_client.cjs: FoxgloveClient, default subprotocol, subscribing after ``delay_ms``."""
    return subprocess.Popen(
        ["node", str(ROOT / "tests/node/live_client.cjs"), url, str(delay_ms)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "NODE_PATH": str(modules)},
    )


def _file_times(run_dir: Path) -> dict[str, list[int]]:
    times: dict[str, list[int]] = {}
    with open(run_dir / "run.mcap", "rb") as f:
        for _, c, m in make_reader(f).iter_messages(log_time_order=False):
            times.setdefault(c.topic, []).append(m.log_time)
    return times


def test_the_official_client_joins_2_s_late_and_gets_the_scene_and_every_period(tmp_path: Path) -> None:
    """``@foxglove/ws-protocol``'s FoxgloveClient with its default subprotocol (foxglove.websocket.v1,
    which the SDK alone answers with 400) joins ``--live foxglove --live-wait`` and subscribes 2 s
    after the address is printed: the loop waits for it; it gets /scene and, on every topic, every
    recorded period from its first message to the end, equal to the file's log times."""
    modules = _node_modules()
    proc = _cli("--duration", "2", "--live", "foxglove:0", "--live-wait", "--no-rerun", "--out", str(tmp_path))
    try:
        line, _ = _stderr_line(proc, "live: Foxglove WebSocket server on ")
        client = _join(modules, line.split(" on ", 1)[1].split()[0], 2000)
        got_out, client_err = client.communicate(timeout=180)
        out, err = proc.communicate(timeout=120)
    finally:
        _reap(proc, locals().get("client"))
    got = json.loads(got_out)
    assert got.get("status") is None and got["protocol"] == "foxglove.websocket.v1", (got, client_err)
    assert proc.returncode == 0, err
    assert "live: a client subscribed; the run starts" in err
    file_times = _file_times(_run_dir(out))
    # /scene once, or twice when the latch sent it again to a subscription the SDK reported late
    assert {int(t) for t in got["topics"]["/scene"]} == set(file_times["/scene"])
    for topic in ("/follower/1/state", "/follower/3/weights", "/disturbance/2", "/leader", "/tf"):
        seen = sorted({int(t) for t in got["topics"][topic]})
        assert seen == [t for t in file_times[topic] if t >= seen[0]], topic
        assert len(seen) >= 0.9 * len(file_times[topic]), (topic, seen[0])  # the loop waited for it


def test_a_client_joining_after_the_run_gets_the_last_message_of_every_topic(tmp_path: Path) -> None:
    """``--live-hold``: after the run the server stays up (one line says so) until Ctrl-C, and a
    client that subscribes then gets each topic's last message — /scene included (the SDK itself
    keeps none); Ctrl-C ends it with the run's own exit code."""
    modules = _node_modules()
    proc = _cli("--duration", "1", "--live", "foxglove:0", "--live-hold", "--no-rerun", "--out", str(tmp_path))
    try:
        line, _ = _stderr_line(proc, "live: Foxglove WebSocket server on ")
        _stderr_line(proc, "live: the run is over; the Foxglove server stays up on ws://127.0.0.1:")
        client = _join(modules, line.split(" on ", 1)[1].split()[0], 500)
        time.sleep(5)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
        got_out, _ = client.communicate(timeout=60)
    finally:
        _reap(proc, locals().get("client"))
    assert proc.returncode == 0
    file_times = _file_times(_run_dir(out))
    got = json.loads(got_out)["topics"]
    assert set(got) == set(file_times)
    assert {topic: [int(t) for t in ts] for topic, ts in got.items()} == {t: [v[-1]] for t, v in file_times.items()}


def test_realtime_paces_a_3_s_run_to_at_least_2_7_s_of_wall_time(tmp_path: Path) -> None:
    """``--realtime`` (factor 1, the default under --live) paces the loop to wall time; the run
    writes the same messages as unpaced."""
    from etc_mujoco import sim
    from etc_mujoco.cli import build_parser
    from etc_mujoco.cli.scenario import config_from_args

    args = build_parser().parse_args(["run", "--duration", "3", "--realtime"])
    assert args.realtime == 1.0
    cfg = config_from_args(args).with_overrides({"record.rerun": False})
    t0 = time.monotonic()
    paced = sim.run(cfg, out=tmp_path / "paced", realtime=args.realtime)
    assert time.monotonic() - t0 >= 2.7
    fast = sim.run(cfg, out=tmp_path / "fast")
    assert fast.summary["wall_time"] < paced.summary["wall_time"]

    def messages(d: Path) -> list[tuple[str, int, bytes]]:
        with open(d / "run.mcap", "rb") as f:
            return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(f).iter_messages()]

    assert messages(paced.run_dir) == messages(fast.run_dir)


# -- who may connect ----------------------------------------------------------------------------------
def _handshake(port: int, origin: str | None, host: str = "127.0.0.1", protocol: str = "foxglove.sdk.v1") -> str:
    """The status line of a WebSocket upgrade request to 127.0.0.1:``port``."""
    head = [
        "GET / HTTP/1.1",
        f"Host: {host}:{port}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
        f"Sec-WebSocket-Protocol: {protocol}",
        *([f"Origin: {origin}"] if origin is not None else []),
    ]
    with socket.create_connection(("127.0.0.1", port), timeout=20) as s:
        s.sendall(("\r\n".join(head) + "\r\n\r\n").encode())
        return s.recv(4096).decode("latin-1").split("\r\n", 1)[0]


def test_only_local_origins_may_connect_unless_allowed(tmp_path: Path) -> None:
    """A web page open during the run could read the live stream (the SDK accepts any Origin/Host):
    now a foreign Origin gets 403 (one warning line naming --live-origin), a foreign Host (DNS
    rebinding) 400; programs (no Origin), local pages and the origins of --live-origin get 101."""
    proc = _cli(
        "--duration", "1", "--live", "foxglove:0", "--live-wait", "60", "--live-origin", "https://app.foxglove.dev",
        "--no-rerun", "--no-mcap", "--out", str(tmp_path),
    )  # fmt: skip
    try:
        line, _ = _stderr_line(proc, "live: Foxglove WebSocket server on ")
        port = int(line.split("ws://127.0.0.1:", 1)[1].split()[0])
        assert _handshake(port, "https://evil.example").startswith("HTTP/1.1 403")
        assert _handshake(port, None, host="evil.example").startswith("HTTP/1.1 400")
        for origin in (None, "http://localhost:8080", "file://", "https://app.foxglove.dev"):
            assert _handshake(port, origin).startswith("HTTP/1.1 101"), origin
        assert _handshake(port, None, protocol="foxglove.websocket.v1").startswith("HTTP/1.1 101")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    refused = [ln for ln in err.splitlines() if "refused a Foxglove client from origin" in ln]
    assert len(refused) == 1 and "https://evil.example" in refused[0] and "--live-origin" in refused[0]


def test_origin_rules() -> None:
    from etc_mujoco.recording.live.gate import origin_allowed

    assert origin_allowed(None) and origin_allowed("null") and origin_allowed("file://")
    assert origin_allowed("http://127.0.0.1:3000") and origin_allowed("https://[::1]")
    assert not origin_allowed("https://app.foxglove.dev") and not origin_allowed("http://localhost.evil.example")
    assert origin_allowed("https://app.foxglove.dev", ("https://app.foxglove.dev/",)) and origin_allowed("x", ("*",))


@pytest.mark.parametrize("kind", ["closes at once", "sends garbage"])
def test_a_rerun_target_that_closes_or_sends_garbage_is_dropped(tmp_path: Path, kind: str) -> None:
    """A rerun target that closes every connection at once, or answers with garbage: before, a
    traceback and a summary "failed" without results although the loop finished; now one warning,
    exit 0, summary ok with every result."""
    server = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            if kind == "sends garbage":
                try:
                    conn.sendall(b"HTTP/1.1 200 OK\r\n\r\n" + b"\x00\xff" * 5000)
                except OSError:
                    pass
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    try:
        r, _ = _run("--duration", "2", "--realtime", "0", "--live", f"rerun+grpc://127.0.0.1:{server.getsockname()[1]}",
                    "--out", str(tmp_path))  # fmt: skip
    finally:
        _end_listener(server)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert sum("stopped streaming to the rerun viewer" in ln for ln in r.stderr.splitlines()) == 1
    s = json.loads((_run_dir(r.stdout) / "summary.json").read_text())
    assert s["status"] == "ok" and len(s["followers"]) == 3 and s["t_reached"] == 2.0


def test_live_foxglove_leaves_the_file_as_without_it(tmp_path: Path) -> None:
    """The file is written on a Foxglove context of its own: with ``--live foxglove`` (and the
    live recorder that sends messages again) run.mcap has the same messages as without."""
    ref, _ = _run("--duration", "1", "--no-rerun", "--out", str(tmp_path / "ref"))
    live, _ = _run(
        "--duration", "1", "--no-rerun", "--live", "foxglove:0", "--realtime", "0", "--out", str(tmp_path / "l")
    )
    assert ref.returncode == 0 and live.returncode == 0, live.stderr

    def messages(d: Path) -> list[tuple[str, int, bytes]]:
        with open(d / "run.mcap", "rb") as f:
            return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(f).iter_messages()]

    assert messages(_run_dir(live.stdout)) == messages(_run_dir(ref.stdout))


def test_sigterm_while_waiting_for_a_client_exits_130_at_once(tmp_path: Path) -> None:
    """``--live-wait`` with nobody coming: SIGTERM ends the wait, the run stops at its first
    period, exit 130 with a complete run directory."""
    proc = _cli("--duration", "5", "--live", "foxglove:0", "--live-wait", "--no-rerun", "--out", str(tmp_path))
    try:
        _stderr_line(proc, "live: waiting for a Foxglove client on ws://127.0.0.1:")
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
        elapsed = time.monotonic() - t0
    finally:
        _reap(proc)
    assert proc.returncode == 130, err
    assert elapsed < 5.0, elapsed
    s = json.loads((_run_dir(out) / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["t_reached"] < 0.1


def test_a_foxglove_client_that_stops_reading_does_not_hold_the_run(tmp_path: Path) -> None:
    """A client that subscribes to every channel and then reads nothing more: the run ends as
    without it (exit 0, summary ok): the SDK drops what the client's queue cannot take, and the
    gate's copying threads never block the run's thread (a guard for the gate, not a past failure)."""
    from websockets.sync.client import connect

    proc = _cli(
        "--duration", "5", "--realtime", "0", "--live", "foxglove:0", "--live-wait", "60", "--no-rerun",
        "--out", str(tmp_path),
    )  # fmt: skip
    try:
        line, _ = _stderr_line(proc, "live: Foxglove WebSocket server on ")
        url = line.split(" on ", 1)[1].split()[0]
        with connect(url, subprotocols=["foxglove.sdk.v1"], max_queue=1, max_size=None) as ws:  # type: ignore[list-item]
            channels: list[int] = []
            while len(channels) < 13:
                msg = ws.recv(timeout=60)
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    channels += [c["id"] for c in json.loads(msg)["channels"]]
            subs = [{"id": k, "channelId": c} for k, c in enumerate(channels)]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            out, err = proc.communicate(timeout=180)  # nothing read from here on
    finally:
        _reap(proc)
    assert proc.returncode == 0, err
    s = json.loads((_run_dir(out) / "summary.json").read_text())
    assert s["status"] == "ok" and s["t_reached"] == 5.0
