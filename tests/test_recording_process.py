"""The recorder process (record.encoder = "process"): the same messages as inline, exact rows,
and its failure semantics (a killed child, a killed run, Ctrl-C)."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from subprocess_cli import child_default_sigint, ctrl_c_group, etc
from test_recording import FakeRun, make_meta

from etc_mujoco import config as C, sim
from etc_mujoco.errors import ConfigError
from etc_mujoco.recording import factory as recording
from etc_mujoco.recording.factory import encoder_mode, make_recorders, read_mcap_recovering
from etc_mujoco.recording.live.session import Live
from etc_mujoco.recording.pack import Flattener, Unpackable
from etc_mujoco.recording.process import ProcessRecorder, RecorderProcessError
from etc_mujoco.runtime import interrupts


def mcap_content(path: Path) -> tuple[list[tuple], dict[str, dict[str, str]]]:
    """Every message (topic, schema, log/publish time, sequence, bytes) in file order and the metadata;
    the file must be finished."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary() is not None, f"{path} is not finished"
        msgs = [
            (ch.topic, sc.name if sc else None, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for sc, ch, m in reader.iter_messages(log_time_order=False)
        ]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return msgs, meta


def rrd_rows(path: Path) -> dict[str, list]:
    """Per entity, the columns of its non-static chunks, in order (without the random row ids)."""
    import rerun as rr

    out: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        if not chunk.is_static:
            batch = chunk.to_record_batch()
            cols = {n: c.to_pylist() for n, c in zip(batch.schema.names, batch.columns) if "RowId" not in n}
            out.setdefault(chunk.entity_path, []).append(cols)
    return out


def same_leaves(a: object, b: object) -> None:
    """``a`` and ``b`` hold the same classes, dict keys (in order), dtypes, shapes, types and bits."""
    assert type(a) is type(b), (type(a), type(b))
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            same_leaves(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, dict):
        assert list(a) == list(b)  # type: ignore[arg-type]
        for k in a:
            same_leaves(a[k], b[k])  # type: ignore[index]
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape  # type: ignore[union-attr]
        assert a.tobytes() == b.tobytes()  # type: ignore[union-attr]  # bits: NaN, -0.0, subnormals
    else:
        assert a is b or np.asarray(a).tobytes() == np.asarray(b).tobytes()


def odd_record(k: int):
    """A FakeRun record with awkward values: NaN, ±inf, -0.0, a subnormal, float32 and uint8
    arrays, a float32 number, an inertia array where the loop usually has None."""
    rec = FakeRun(make_meta()).record(k)
    y = rec.obs.y.copy()
    y[:] = [np.nan, -0.0] if k % 2 else [np.inf, 5e-324]
    obs = dataclasses.replace(rec.obs, y=y, inertia=np.array([1.5, -np.inf]), y_r=np.float32(0.25))
    out = dataclasses.replace(rec.out, weights={**rec.out.weights, "f32": np.arange(2, dtype=np.float32)})
    return dataclasses.replace(rec, obs=obs, out=out, saturated=np.array([True, False]), geom_xpos=rec.geom_xpos[:0])


def test_a_row_gives_back_every_leaf_exactly() -> None:
    meta = make_meta()
    run = FakeRun(meta)
    recs = [run.record(0), odd_record(1), odd_record(2), run.record(3)]
    flat = Flattener(recs[0])
    layouts: dict = {}
    for rec in recs:
        key, numbers, arrays = flat.split(rec)
        layout = layouts.setdefault(key, flat.layout(key))
        row = np.full((1, layout.size), -1.0)
        layout.pack(numbers, arrays, row[0])
        back = layout.unpack(row)[0]
        same_leaves(rec, back)
    assert len(layouts) == 2  # FakeRun's, and the odd records' (other leaves, geoms (0, 3))
    bad = dataclasses.replace(recs[0], applied=np.arange(2, dtype=np.int64))  # 2**63 does not fit a double
    with pytest.raises(Unpackable, match="int64"):
        flat.layout(flat.split(bad)[0])


@dataclasses.dataclass
class _KwOnly:
    a: np.ndarray
    b: float = dataclasses.field(kw_only=True, default=0.0)


@dataclasses.dataclass
class _Derived:
    a: np.ndarray
    c: float = dataclasses.field(init=False, default=1.0)


def test_rows_of_other_dataclasses_keyword_only_fields_and_refusals() -> None:
    rec = _KwOnly(np.arange(3.0), b=np.float32(2.5))
    flat = Flattener(rec)  # type: ignore[arg-type]
    key, numbers, arrays = flat.split(rec)  # type: ignore[arg-type]
    layout = flat.layout(key)
    row = np.zeros((2, layout.size))
    layout.pack(numbers, arrays, row[1])
    same_leaves(rec, layout.unpack(row)[1])
    with pytest.raises(Unpackable, match="__init__"):
        Flattener(_Derived(np.zeros(2)))  # type: ignore[arg-type]


def _process(run_dir: Path) -> ProcessRecorder:
    return ProcessRecorder(functools.partial(make_recorders, run_dir, True, True))


def test_process_and_inline_recorders_write_the_same_messages(tmp_path: Path) -> None:
    """FakeRun reuses its arrays between records; a record whose mode is int64 (no row layout)
    travels pickled. Both files get the same messages, metadata and rerun rows."""
    meta = make_meta()

    class Mixed(FakeRun):
        def record(self, k: int):
            rec = super().record(k)
            if k % 37 == 5:
                rec.out.mode = rec.out.mode.astype(np.int64)
            return rec

    dirs = {}
    for mode in ("inline", "process"):
        d = dirs[mode] = tmp_path / mode
        d.mkdir()
        run = Mixed(meta)
        with make_recorders(d, True, True) if mode == "inline" else _process(d) as rec:
            rec.open(d, meta)
            for k in range(150):
                rec.record(run.record(k))
                if k % 40 == 39:
                    rec.flush()
            rec.close({"status": "ok", "x": 1.5})
    a, b = (mcap_content(dirs[m] / "run.mcap") for m in ("inline", "process"))
    assert len(a[0]) > 150 * 7 and a == b
    assert json.loads(b[1]["summary"]["json"]) == {"status": "ok", "x": 1.5}
    assert rrd_rows(dirs["inline"] / "run.rrd") == rrd_rows(dirs["process"] / "run.rrd") != {}


def test_a_record_with_an_empty_dict_leaf_gives_one_record_per_row() -> None:
    """A PD controller has no weights (``out.weights == {}``): every row still gives its record
    (an empty dict leaf once made the child record nothing, silently)."""
    rec = FakeRun(make_meta()).record(0)
    rec = dataclasses.replace(rec, out=dataclasses.replace(rec.out, weights={}))
    flat = Flattener(rec)
    key, numbers, arrays = flat.split(rec)
    layout = flat.layout(key)
    rows = np.zeros((3, layout.size))
    for row in rows:
        layout.pack(numbers, arrays, row)
    back = layout.unpack(rows)
    assert len(back) == 3 and all(b.out.weights == {} for b in back) and back[0].out.weights is not back[1].out.weights
    same_leaves(rec, back[2])


@pytest.mark.parametrize("preset", [None, "pd", "two_link"])
def test_a_run_writes_the_same_files_in_both_modes(tmp_path: Path, preset: str | None) -> None:
    """Every MCAP message and metadata record and summary.json are the same (record.encoder is
    not part of config.toml nor of the config hash); only the time stamp of writing differs.
    The paper's controller, PD (no weights) and the two-link arm (another model)."""
    results = {}
    for mode in ("inline", "process"):
        cfg = C.load(preset=preset, overrides={"sim.duration": 1.0, "record.encoder": mode})
        results[mode] = sim.run(cfg, out=tmp_path / mode)
    a, b = (mcap_content(results[m].run_dir / "run.mcap") for m in ("inline", "process"))
    assert a[0] == b[0] and len(a[0]) > 100 * 10
    sa, sb = (json.loads(m[1].pop("summary")["json"]) for m in (a, b))
    assert a[1] == b[1] and "encoder" not in a[1]["config"]["toml"]
    assert C.load(overrides={"record.encoder": "process"}).digest() == C.load().digest()
    assert rrd_rows(results["inline"].run_dir / "run.rrd") == rrd_rows(results["process"].run_dir / "run.rrd")
    for s in (sa, sb):
        s.pop("written", None)
    assert {k: v for k, v in sa.items() if "wall" not in k} == {k: v for k, v in sb.items() if "wall" not in k}
    ra, rb = (results[m].run_dir for m in ("inline", "process"))
    assert (ra / "config.toml").read_bytes() == (rb / "config.toml").read_bytes()


class _Dies(recording.MultiRecorder):
    """Recorders whose process kills itself at period 30 (a crash the child cannot report)."""

    def record(self, rec):
        if rec.t >= 0.295:
            os.kill(os.getpid(), signal.SIGKILL)
        super().record(rec)


def test_a_killed_recorder_process_fails_the_run_with_a_clear_error(tmp_path, monkeypatch) -> None:
    real = recording.make_recorders
    monkeypatch.setattr(recording, "make_recorders", lambda *a, **kw: _Dies(real(*a, **kw).recorders))
    cfg = C.load(overrides={"sim.duration": 3.0, "record.encoder": "process", "record.rerun": False})
    t0 = time.monotonic()
    with pytest.raises(
        RecorderProcessError, match=r"recorder process \(pid \d+\) ended unexpectedly \(killed by SIGKILL\)"
    ):
        sim.run(cfg, out=tmp_path)
    assert time.monotonic() - t0 < 60
    run_dir = next(tmp_path.iterdir())
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "failed" and "ended unexpectedly" in s["error"]
    leader = [t for topic, t, _ in read_mcap_recovering(run_dir / "run.mcap") if topic == "/leader"]
    assert leader == [round(k * 0.01 * 1e9) for k in range(len(leader))] and len(leader) <= 30


def test_a_recorder_killed_from_outside_is_noticed_at_the_next_send(tmp_path: Path) -> None:
    meta = make_meta()
    run = FakeRun(meta)
    rec = _process(tmp_path)
    rec.open(tmp_path, meta)
    for k in range(10):
        rec.record(run.record(k))
    rec.flush()
    os.kill(rec.pid, signal.SIGKILL)
    with pytest.raises(RecorderProcessError, match="killed by SIGKILL"):
        for k in range(10, 10_000):  # at most IN_FLIGHT + 1 blocks until the parent sees it
            rec.record(run.record(k))
    rec.close()  # said already: closing returns (no hang, nothing more to finish)
    rec.close()
    assert len(_leader(tmp_path / "run.mcap")) >= 10  # the flushed periods


class _Fails(recording.MultiRecorder):
    """Recorders that raise at period 10 (in the recorder process)."""

    def record(self, rec):
        if rec.t >= 0.095:
            raise RuntimeError("disk on fire")
        super().record(rec)


def test_an_error_in_the_child_is_raised_and_the_file_still_gets_the_summary(tmp_path: Path) -> None:
    """The error reaches the run at its next send (here: the last rows, sent by close); the child
    still finishes the file with the run's summary, as an inline close after the error would."""
    meta = make_meta()
    run = FakeRun(meta)
    rec = ProcessRecorder(lambda: _Fails(make_recorders(tmp_path, True, False).recorders))
    rec.open(tmp_path, meta)
    for k in range(40):  # the first block (32 periods) goes at period 32: the child fails on it
        rec.record(run.record(k))
    assert rec._reply_conn.poll(30)  # the child's error is waiting: close's first send raises it
    with pytest.raises(RuntimeError, match="disk on fire"):
        rec.close({"status": "failed"})
    msgs, meta_records = mcap_content(tmp_path / "run.mcap")
    assert json.loads(meta_records["summary"]["json"]) == {"status": "failed"}
    assert [t for topic, _, t, *_ in msgs if topic == "/leader"] == [round(k * 0.01 * 1e9) for k in range(10)]


def test_encoder_mode_auto_is_inline_where_a_process_buys_nothing(monkeypatch) -> None:
    monkeypatch.setattr(recording.sys, "platform", "linux")
    monkeypatch.setattr(recording.os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(recording.os, "getloadavg", lambda: (0.9, 2.0, 2.0))
    assert encoder_mode("auto") == "process" and encoder_mode("inline") == "inline"
    assert encoder_mode("auto", every=10) == "inline" and encoder_mode("process", every=10) == "process"
    monkeypatch.setattr(recording.os, "getloadavg", lambda: (1.0, 0.5, 0.5))  # one CPU busy already
    assert encoder_mode("auto") == "inline"
    monkeypatch.setattr(recording.os, "getloadavg", lambda: (0.9, 2.0, 2.0))
    monkeypatch.setattr(recording.os, "sched_getaffinity", lambda pid: {1})
    assert encoder_mode("auto") == "inline" and encoder_mode("process") == "process"
    monkeypatch.setattr(recording.os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(interrupts, "_POOL_WORKER", True)
    assert encoder_mode("auto") == "inline"
    monkeypatch.setattr(interrupts, "_POOL_WORKER", False)
    fox = Live(context=object())
    assert encoder_mode("auto", fox) == "inline"
    with pytest.raises(ConfigError, match="cannot feed --live foxglove"):
        encoder_mode("process", fox)
    with pytest.raises(ConfigError, match="record.encoder"):
        C.load(overrides={"record.encoder": "thread"})


def _start_run(out: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "etc_mujoco", "run", "--duration", "600", "--force", "--quiet", "--out", str(out)]
        + ["--set", "record.encoder=process", "--set", "record.flush_wall=0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=child_default_sigint,
    )
    deadline = time.monotonic() + 60
    while not any(p.stat().st_size > 64_000 for p in out.glob("*/run.mcap")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "run.mcap never grew"
        time.sleep(0.02)
    return proc


def _leader(path: Path) -> list[int]:
    return [t for topic, t, _ in read_mcap_recovering(path) if topic == "/leader"]


def _finished(path: Path) -> bool:
    with open(path, "rb") as fh:
        try:
            return make_reader(fh).get_summary() is not None
        except Exception:  # noqa: BLE001 - not finished (yet)
            return False


@pytest.mark.parametrize("who", ["group", "run"])
def test_sigkill_with_the_process_encoder_keeps_the_recording(tmp_path: Path, who: str) -> None:
    """SIGKILL of the whole process group: every completed chunk reads back. SIGKILL of the run
    only: its recorder process sees the end of the pipe and finishes the file."""
    out = tmp_path / "out"
    proc = _start_run(out)
    if who == "group":
        os.killpg(proc.pid, signal.SIGKILL)
    else:
        proc.kill()
    proc.communicate(timeout=30)
    path = next(out.glob("*/run.mcap"))
    if who == "run":
        deadline = time.monotonic() + 30
        while not _finished(path):
            assert time.monotonic() < deadline, "the recorder process did not finish run.mcap"
            time.sleep(0.05)
    leader = _leader(path)
    assert len(leader) > 50 and leader == [round(k * 0.01 * 1e9) for k in range(len(leader))]


def test_ctrl_c_to_the_group_finishes_the_file_and_exits_130(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _start_run(out)
    err = ctrl_c_group(proc)
    assert proc.returncode == 130, err
    run_dir = next(out.iterdir())
    s = json.loads((run_dir / "summary.json").read_text())
    msgs, meta = mcap_content(run_dir / "run.mcap")
    leader = [t for topic, _, t, *_ in msgs if topic == "/leader"]
    assert s["status"] == "interrupted" and json.loads(meta["summary"]["json"])["status"] == "interrupted"
    assert s["t_reached"] == pytest.approx(len(leader) * 0.01), "summary and recording disagree"


def test_process_encoder_with_live_foxglove_is_refused_before_the_server_starts(tmp_path: Path) -> None:
    """The conflict is a one-line error (exit 2) before anything listens or is written."""
    out = tmp_path / "runs"
    res = etc("run", "--duration", "0.1", "--set", "record.encoder=process", "--live", "foxglove:0", "--out", str(out))
    assert res.returncode == 2
    text = res.stdout + res.stderr
    assert "cannot feed --live foxglove" in text and "WebSocket server" not in text
    assert len(res.stderr.strip().splitlines()) == 1 and not out.exists()


def test_no_recorder_process_when_nothing_is_recorded(tmp_path: Path) -> None:
    """--no-mcap --no-rerun without --live: a process would copy every period for nothing."""
    assert not isinstance(recording.recorders_for(tmp_path, False, False, encoder="process"), ProcessRecorder)
    assert isinstance(recording.recorders_for(tmp_path, True, False, encoder="process"), ProcessRecorder)
