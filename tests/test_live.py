"""``etc-mujoco run --live``: a real Foxglove WebSocket client and a real in-process rerun gRPC server.

Both tests run the CLI in a subprocess and check that what arrived live is what the files hold.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "etc_mujoco", "run", *args],
        cwd=ROOT,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def _stderr_line(proc: subprocess.Popen, prefix: str, timeout: float = 60) -> str:
    deadline = time.monotonic() + timeout
    assert proc.stderr is not None
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if line.startswith(prefix):
            return line
        assert line or proc.poll() is None, f"the run ended without printing {prefix!r}"
    raise AssertionError(f"no {prefix!r} line within {timeout} s")


def test_live_foxglove_websocket_client_receives_the_file_messages(tmp_path: Path) -> None:
    """A foxglove.websocket.v1 client subscribes to two channels while the run goes; every message
    it gets equals, byte for byte, the file's message at the same log_time."""
    from websockets.asyncio.client import connect

    # long enough never to end by itself (a 120 s run takes only ~5 s of wall time): SIGINT stops it
    proc = _cli(
        "--duration", "3000", "--force", "--live", "foxglove:0", "--no-rerun", "--out", str(tmp_path), "--quiet"
    )
    try:
        line = _stderr_line(proc, "live: Foxglove WebSocket server on ")
        url = line.split(" on ", 1)[1].split()[0]
        assert url.startswith("ws://127.0.0.1:")

        async def client() -> tuple[dict, dict[int, list[tuple[int, bytes]]]]:
            # the protocol of foxglove.websocket.v1, which foxglove-sdk 0.30 serves under the name
            # foxglove.sdk.v1: offer both, as the Foxglove app does
            async with connect(
                url,
                subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"],  # type: ignore[list-item]
                max_size=None,
            ) as ws:
                assert ws.subprotocol in ("foxglove.websocket.v1", "foxglove.sdk.v1")
                channels: dict[str, dict] = {}
                info: dict = {}
                while not {"/follower/1/state", "/tf"} <= set(channels):
                    msg = json.loads(await ws.recv())
                    if msg["op"] == "serverInfo":
                        info = msg
                    elif msg["op"] == "advertise":
                        channels.update({c["topic"]: c for c in msg["channels"]})
                topics = {1: "/follower/1/state", 2: "/tf"}
                got: dict[int, list[tuple[int, bytes]]] = {1: [], 2: []}
                active: dict[int, int] = {}  # live subscription id -> key of got

                async def subscribe(keys: list[int], attempt: int) -> None:
                    for key in keys:
                        active[10 * attempt + key] = key
                    subs = [{"id": 10 * attempt + k, "channelId": channels[topics[k]]["id"]} for k in keys]
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

                # foxglove-sdk can lose a subscription made while it registers the client's sink
                # (foxglove/foxglove-sdk#533, "messages being dropped"): a subscription that has
                # delivered nothing 15 s after it was made is renewed, at most twice, as a client
                # would on a stalled stream (the other one keeps streaming meanwhile)
                loop = asyncio.get_running_loop()
                since = dict.fromkeys(topics, loop.time())
                await subscribe([1, 2], 0)
                attempt, frames = 0, 0
                while min(len(v) for v in got.values()) < 30:
                    silent = [k for k in topics if not got[k] and loop.time() - since[k] > 15]
                    if silent:
                        assert attempt < 2, f"nothing on {silent} after {attempt + 1} subscriptions ({frames} frames)"
                        attempt += 1
                        stale = [sub for sub, k in active.items() if k in silent]
                        await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": stale}))
                        for sub in stale:
                            del active[sub]
                        since.update(dict.fromkeys(silent, loop.time()))
                        await subscribe(silent, attempt)
                    try:
                        frame = await asyncio.wait_for(ws.recv(), timeout=5)
                    except TimeoutError:
                        continue
                    frames += 1
                    if isinstance(frame, bytes) and frame[0] == 0x01:  # MessageData
                        sub, ts = struct.unpack_from("<IQ", frame, 1)
                        if sub in active:
                            got[active[sub]].append((ts, frame[13:]))
                return {"info": info, "channels": channels}, got

        meta, got = asyncio.run(asyncio.wait_for(client(), timeout=240))  # a loaded machine builds slowly
        proc.send_signal(signal.SIGINT)  # stop the run: the files are finished
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert meta["channels"]["/follower/1/state"]["schemaName"] == "etc_mujoco.FollowerState"
    assert meta["channels"]["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    run_dir = Path(out.strip())
    with open(run_dir / "run.mcap", "rb") as f:
        file_msgs = {
            (c.topic, m.log_time): bytes(m.data)
            for _, c, m in make_reader(f).iter_messages(topics=["/follower/1/state", "/tf"])
        }
    for sub, topic in ((1, "/follower/1/state"), (2, "/tf")):
        times = [ts for ts, _ in got[sub]]
        assert times == sorted(times) and len(set(times)) == len(times)
        for ts, data in got[sub]:
            assert file_msgs[(topic, ts)] == data, (topic, ts)
    state = json.loads(got[1][-1][1])
    assert state["t"] == pytest.approx(got[1][-1][0] / 1e9)  # log_time is simulation time


@pytest.mark.parametrize("encoder", ["process", "inline"])
def test_live_rerun_grpc_server_receives_the_rrd_content(tmp_path: Path, encoder: str) -> None:
    """An in-process rerun gRPC server (rerun-sdk's serve_grpc) receives the run; what the wheel's
    `rerun --save` client then reads from it equals the run.rrd series. In both encoder modes the
    gRPC sink lives in a live process of its own (recording.live.rerun_stream), never on the file's stream."""
    import rerun as rr

    port = _free_port()
    holder = rr.RecordingStream("test-holder")
    url = holder.serve_grpc(grpc_port=port)
    proc = _cli(
        "--set",
        f"record.encoder={encoder}",
        "--duration",
        "0.5",
        "--live",
        f"rerun+grpc://127.0.0.1:{port}",
        "--no-mcap",
        "--out",
        str(tmp_path / "out"),
        "--quiet",
    )
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert f"live: rerun stream to rerun+http://127.0.0.1:{port}/proxy" in err
    run_dir = Path(out.strip())

    saved = tmp_path / "received.rrd"
    exe = Path(sys.executable).parent / "rerun"
    client = subprocess.Popen(
        [str(exe) if exe.exists() else "rerun", "--save", str(saved), url],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def y_rows(path: Path) -> np.ndarray:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the client's file has no footer while it runs
            reader = rr.chunk.RrdReader(path)
            rows = [
                (t, v[0])
                for c in reader.stream()
                if c.entity_path == "/followers/1/y" and not c.is_static
                for t, v in zip(
                    c.to_record_batch().column("sim_time").to_pylist(),
                    c.to_record_batch().column("Scalars:scalars").to_pylist(),
                )
            ]
        return np.array(sorted(rows), dtype=object)

    try:
        want = y_rows(run_dir / "run.rrd")
        deadline = time.monotonic() + 30
        while True:
            if saved.exists() and saved.stat().st_size > 0:
                try:
                    got = y_rows(saved)
                    if len(got) >= len(want):
                        break
                except Exception:  # noqa: BLE001 - a file still being written
                    pass
            assert time.monotonic() < deadline, "the gRPC server never delivered the run"
            time.sleep(0.2)
    finally:
        client.send_signal(signal.SIGINT)
        try:
            client.wait(timeout=10)
        except subprocess.TimeoutExpired:
            client.kill()
        holder.disconnect()
    assert len(want) == 50
    assert [r[0] for r in got] == [r[0] for r in want]
    assert [r[1] for r in got] == [r[1] for r in want]


def test_live_targets_are_checked_before_anything_is_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    env = {**os.environ, "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    for args, code, text in (
        (["--live", "bogus"], 2, "unknown target"),
        (["--live", "foxglove:99999"], 2, "0..65535"),
        (["--live", "rerun+grpc://[::1"], 2, "expected rerun+grpc://HOST:PORT"),  # urlsplit's ValueError
        (["--live-wait"], 2, "need --live foxglove"),
        (["--live", "foxglove:0", "--live-origin", "ftp://x"], 2, "expected an origin"),
        (["--realtime", "-1"], 2, "expected a finite number >= 0"),
        (["--live", f"rerun+grpc://127.0.0.1:{_free_port()}"], 1, "no rerun viewer listening"),
    ):
        r = subprocess.run(
            [sys.executable, "-m", "etc_mujoco", "run", "--duration", "0.1", *args, "--out", str(out)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        assert r.returncode == code, (args, r.stderr)
        assert text in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert not out.exists()


def test_live_rerun_spawn_without_display_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from etc_mujoco.recording.live import session as recording_live

    monkeypatch.setattr(recording_live, "DEFAULT_RERUN_PORT", _free_port())  # nothing listens there
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(recording_live.LiveError, match="no display") as err:
        recording_live.open_live(recording_live.parse_live(["rerun"]))
    assert "\n" not in str(err.value)
