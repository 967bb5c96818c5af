"""Recorders: MCAP and rerun round trips on a synthetic run (no simulation loop needed)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader

from etc_mujoco.control.base import MODE_NAMES, ControlOutput, Observation
from etc_mujoco.recording.factory import (
    McapRecorder,
    MultiRecorder,
    RerunRecorder,
    make_recorders,
    read_mcap_recovering,
)
from etc_mujoco.recording.viewer import ViewerError, view
from etc_mujoco.records import GeomInfo, RunMeta, StepRecord

N = 2
ORDER = 2
STEPS = 200
DT = 0.01
WEIGHTS = ("W_u_1", "W_c_1", "W_h_1", "gap_1")
ATOL = 0.0  # JSON round-trips float64 exactly (repr is shortest round-trip)


def make_meta(n: int = N, extra: dict[str, object] | None = None) -> RunMeta:
    geoms = [GeomInfo("floor", 0, "plane", (2.0, 2.0, 0.1), (0.8, 0.8, 0.8, 1.0))]
    for i in range(1, n + 1):
        geoms += [
            GeomInfo(f"f{i}/arm/link", i, "capsule", (0.02, 0.25, 0.0), (0.2, 0.4, 0.8, 1.0)),
            GeomInfo(f"f{i}/arm/base", i, "box", (0.05, 0.05, 0.05), (0.5, 0.5, 0.5, 1.0)),
            GeomInfo(f"f{i}/arm/tip", i, "sphere", (0.03, 0.0, 0.0), (0.9, 0.1, 0.1, 1.0)),
            GeomInfo(f"f{i}/arm/hub", i, "cylinder", (0.03, 0.02, 0.0), (0.1, 0.1, 0.1, 1.0)),
        ]
    if extra is None:
        extra = {"pivots": [[0.5 * i, 0.0, 1.0] for i in range(n)], "arm_length": 0.5}
    return RunMeta(
        config_toml="[sim]\ncontrol_dt = 0.01\n",
        config_hash="0" * 64,
        versions={"mujoco": "4.0.1", "git": "abc123"},
        n_followers=n,
        order=ORDER,
        weight_names=WEIGHTS,
        control_dt=DT,
        duration=STEPS * DT,
        joint_type="hinge",
        geoms=tuple(geoms),
        adjacency=np.array([[0.0, 1.0], [1.0, 0.0]])[:n, :n] if n <= 2 else np.ones((n, n)) - np.eye(n),
        pinning=np.eye(1, n).ravel(),
        extra=extra,
    )


class FakeRun:
    """Deterministic StepRecords that reuse their buffers, like the real loop may."""

    def __init__(self, meta: RunMeta) -> None:
        self.meta = meta
        n, g = meta.n_followers, len(meta.geoms)
        self.u = np.zeros(n)
        self.xpos = np.zeros((g, 3))
        self.xmat = np.tile(np.eye(3).ravel(), (g, 1))
        self.held = np.zeros(n)

    def record(self, k: int) -> StepRecord:
        n = self.meta.n_followers
        t = k * DT
        i = np.arange(n)
        y = np.sin(t + i)
        kappa = np.cos(3 * t + i)
        triggered = (k + i) % (7 + i) == 0
        self.held = np.where(triggered, kappa, self.held)
        self.u[:] = self.held  # reused buffer
        mode = np.array([k % 3, (k + 1) % 3][:n] + [0] * max(0, n - 2), dtype=np.int8)
        self.xpos[:, 0] = t  # reused buffer
        self.xpos[:, 2] = np.arange(len(self.meta.geoms))
        c, s = np.cos(t), np.sin(t)
        self.xmat[:] = np.array([c, 0, s, 0, 1, 0, -s, 0, c])
        out = ControlOutput(
            u=self.u,
            torque=2 * self.u,
            u_star=0.5 * kappa,
            kappa=kappa,
            u_f=0.9 * self.u,
            z=np.stack([y - np.sin(t), np.cos(t + i)], axis=1),
            triggered=triggered,
            mode=mode,
            weights={w: (j + 1) * (1 + t) + i for j, w in enumerate(WEIGHTS)},
        )
        obs = Observation(t=t, y=y, y_dot=np.cos(t + i), y_r=np.sin(t), y_r_dot=np.cos(t), y_r_ddot=-np.sin(t))
        return StepRecord(
            t=t,
            obs=obs,
            out=out,
            disturbance={"deterministic": 0.1 * y, "fault": 0.01 * i + t, "noise": 0.001 * kappa},
            applied=np.clip(2 * self.u, -1.5, 1.5),
            saturated=np.abs(2 * self.u) > 1.5,
            geom_xpos=self.xpos,
            geom_xmat=self.xmat,
        )


def expected(meta: RunMeta, steps: int = STEPS) -> list[StepRecord]:
    """Independent copies of what FakeRun hands out (deep-copied arrays)."""
    run = FakeRun(meta)
    out = []
    for k in range(steps):
        r = run.record(k)
        out.append(
            StepRecord(
                t=r.t,
                obs=r.obs,
                out=ControlOutput(
                    u=r.out.u.copy(),
                    torque=r.out.torque.copy(),
                    u_star=r.out.u_star,
                    kappa=r.out.kappa,
                    u_f=r.out.u_f.copy(),
                    z=r.out.z,
                    triggered=r.out.triggered,
                    mode=r.out.mode,
                    weights=r.out.weights,
                ),
                disturbance=r.disturbance,
                applied=r.applied,
                saturated=r.saturated,
                geom_xpos=r.geom_xpos.copy(),
                geom_xmat=r.geom_xmat.copy(),
            )
        )
    return out


def write_run(
    recorder: Any, run_dir: Path, meta: RunMeta, steps: int = STEPS, flush_every: int = 50, summary: dict | None = None
) -> None:
    run = FakeRun(meta)
    with recorder:
        recorder.open(run_dir, meta)
        for k in range(steps):
            recorder.record(run.record(k))
            if (k + 1) % flush_every == 0:
                recorder.flush()
        recorder.close(summary)


# -- a tiny validator for the JSON Schema subset the recorder uses -------------------------------
_TYPES = {
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "boolean": lambda v: isinstance(v, bool),
    "string": lambda v: isinstance(v, str),
    "array": lambda v: isinstance(v, list),
    "object": lambda v: isinstance(v, dict),
    "null": lambda v: v is None,
}
_KNOWN = {
    "$schema",
    "title",
    "description",
    "type",
    "properties",
    "required",
    "additionalProperties",
    "items",
    "minItems",
    "maxItems",
    "enum",
    "minimum",
}


def validate(value: Any, schema: dict[str, Any], where: str = "$") -> None:
    unknown = set(schema) - _KNOWN
    assert not unknown, f"{where}: schema keyword(s) the test validator does not know: {unknown}"
    if "type" in schema:
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        assert any(_TYPES[t](value) for t in types), f"{where}: {value!r} is not {types}"
    if "enum" in schema:
        assert value in schema["enum"], f"{where}: {value!r} not in {schema['enum']}"
    if "minimum" in schema:
        assert value >= schema["minimum"], f"{where}: {value!r} < {schema['minimum']}"
    if isinstance(value, dict):
        for key in schema.get("required", []):
            assert key in value, f"{where}: missing required {key!r}"
        props = schema.get("properties", {})
        if schema.get("additionalProperties") is False:
            assert set(value) <= set(props), f"{where}: extra keys {set(value) - set(props)}"
        for key, v in value.items():
            if key in props:
                validate(v, props[key], f"{where}.{key}")
    if isinstance(value, list):
        if "minItems" in schema:
            assert len(value) >= schema["minItems"], where
        if "maxItems" in schema:
            assert len(value) <= schema["maxItems"], where
        for j, v in enumerate(value):
            if "items" in schema:
                validate(v, schema["items"], f"{where}[{j}]")


def single_types(schema: Any, where: str = "$") -> None:
    """Every ``type`` in a JSON Schema is one string (Foxglove's parser rejects lists of types)."""
    if isinstance(schema, dict):
        if "type" in schema:
            assert isinstance(schema["type"], str), f"{where}: type {schema['type']!r} is not a single type"
        for k, v in schema.items():
            single_types(v, f"{where}.{k}")
    elif isinstance(schema, list):
        for j, v in enumerate(schema):
            single_types(v, f"{where}[{j}]")


def read_all(path: Path) -> tuple[dict[str, list[tuple[int, dict]]], dict[str, dict[str, str]], Any]:
    """The JSON topics of a finished file (schemas validated, one type per field); the protobuf
    topics (/tf, /scene) only counted, under their topic, as (log_time, None)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs: dict[str, list[tuple[int, dict]]] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None and message.publish_time == message.log_time
            if channel.topic in ("/tf", "/scene"):
                assert (schema.encoding, channel.message_encoding) == ("protobuf", "protobuf")
                msgs.setdefault(channel.topic, []).append((message.log_time, None))  # type: ignore[arg-type]
                continue
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            data = json.loads(message.data)
            if not channel.topic.startswith("/followers/"):  # per-follower layout: exactly compact
                assert message.data == json.dumps(data, separators=(",", ":")).encode()  # json.dumps text
            schema_json = json.loads(schema.data)
            single_types(schema_json, channel.topic)
            validate(data, schema_json, channel.topic)
            msgs.setdefault(channel.topic, []).append((message.log_time, data))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return msgs, metadata, summary


def test_mcap_round_trip(tmp_path: Path) -> None:
    meta = make_meta()
    write_run(McapRecorder(tmp_path / "run.mcap"), tmp_path, meta, summary={"events": np.array([3, 4])})
    msgs, metadata, summary = read_all(tmp_path / "run.mcap")
    recs = expected(meta)

    topics = {f"/follower/{i}/{k}" for i in (1, 2) for k in ("state", "weights")}
    topics |= {"/leader", "/events", "/disturbance/1", "/disturbance/2", "/tf", "/scene"}
    assert set(msgs) == topics
    assert {c.topic for c in summary.channels.values()} == topics
    for i in (1, 2):
        for topic in (f"/follower/{i}/state", f"/follower/{i}/weights", f"/disturbance/{i}"):
            assert len(msgs[topic]) == STEPS
    assert len(msgs["/leader"]) == len(msgs["/tf"]) == STEPS and len(msgs["/scene"]) == 1
    n_events = sum(int(r.out.triggered.sum()) for r in recs)
    assert len(msgs["/events"]) == n_events > 0
    assert summary.statistics.message_count == STEPS * (3 * N + 2) + n_events + 1
    assert summary.statistics.chunk_count >= STEPS // 50

    for k, r in enumerate(recs):
        ns = round(r.t * 1e9)
        lt, lead = msgs["/leader"][k]
        assert lt == ns and lead == {"t": r.t, "y_r": r.obs.y_r, "y_r_dot": r.obs.y_r_dot}
        for i in range(N):
            lt, s = msgs[f"/follower/{i + 1}/state"][k]
            assert lt == ns
            assert s["t"] == r.t and s["y"] == r.obs.y[i] and s["y_dot"] == r.obs.y_dot[i]
            assert s["y_ref"] == r.obs.y_r and s["z"] == r.out.z[i].tolist()
            for key in ("u_star", "kappa", "u", "u_f", "torque"):
                assert s[key] == getattr(r.out, key)[i], key
            assert s["applied"] == r.applied[i]
            assert s["saturated"] is bool(r.saturated[i]) and s["triggered"] is bool(r.out.triggered[i])
            assert s["mode"] == MODE_NAMES[r.out.mode[i]]
            lt, w = msgs[f"/follower/{i + 1}/weights"][k]
            assert lt == ns and w == {"t": r.t, **{n: float(r.out.weights[n][i]) for n in WEIGHTS}}
            lt, d = msgs[f"/disturbance/{i + 1}"][k]
            assert lt == ns and d == {"t": r.t, **{n: float(v[i]) for n, v in r.disturbance.items()}}

    # events: u_before = held u of the previous period (0 at the first), pi = kappa - u_before
    held = np.zeros(N)
    ev = iter(msgs["/events"])
    for r in recs:
        for i in range(N):
            if r.out.triggered[i]:
                lt, e = next(ev)
                assert lt == round(r.t * 1e9)
                assert e == {
                    "t": r.t,
                    "follower": i + 1,
                    "mode": MODE_NAMES[r.out.mode[i]],
                    "kappa": r.out.kappa[i],
                    "u_before": held[i],
                    "pi": r.out.kappa[i] - held[i],
                }
        held = r.out.u.copy()
    assert next(ev, None) is None
    assert msgs["/events"][0][1]["u_before"] == 0.0  # t = 0 event of follower 1

    assert metadata["config"] == {"toml": meta.config_toml, "hash": meta.config_hash}
    assert metadata["versions"] == meta.versions
    assert json.loads(metadata["summary"]["json"]) == {"events": [3, 4]}
    assert json.loads(metadata["run"]["weight_names"]) == list(WEIGHTS)
    assert metadata["recording"]["contract"] == "3" and metadata["recording"]["record_every"] == "1"
    assert metadata["recording"]["layout"] == "per-follower"


def test_mcap_non_finite_values_are_omitted_and_named(tmp_path: Path) -> None:
    meta = make_meta()
    run = FakeRun(meta)
    with McapRecorder(tmp_path / "run.mcap") as r:
        r.open(tmp_path, meta)
        rec = run.record(1)
        rec.obs.y[0] = np.nan
        rec.out.kappa[1] = np.inf
        rec.out.z[1, 0] = -np.inf
        r.record(rec)
    msgs, _, _ = read_all(tmp_path / "run.mcap")  # validates against the schema
    s1, s2 = msgs["/follower/1/state"][0][1], msgs["/follower/2/state"][0][1]
    assert "y" not in s1 and s1["non_finite"] == ["y"] and s1["y_dot"] == rec.obs.y_dot[0]
    assert "kappa" not in s2 and "z" not in s2 and s2["non_finite"] == ["z", "kappa"]
    assert s2["y_ref"] == rec.obs.y_r and s2["u"] == rec.out.u[1]
    assert all("non_finite" not in m for _, m in msgs["/follower/1/weights"])


def _write_fake(
    path: Path,
    meta: RunMeta,
    *,
    chunk_size: int = 5000,
    after_open: Callable[[McapRecorder], None] | None = None,
    **kw: Any,
) -> McapRecorder:
    """A fake run through a McapRecorder: NaN/inf values at two periods, a flush every 37 periods."""
    run = FakeRun(meta)
    rec = McapRecorder(path, chunk_size=chunk_size, **kw)
    rec.open(path.parent, meta)
    if after_open is not None:
        after_open(rec)
    for k in range(STEPS):
        r = run.record(k)
        if k in (7, 60):
            r.obs.y[1] = np.nan
            r.out.kappa[0] = -np.inf
        rec.record(r)
        if (k + 1) % 37 == 0:
            rec.flush()
    rec.close({"ok": 1, "a": np.arange(3)})
    rec.close()
    return rec


def _payloads(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


def test_mcap_same_run_gives_byte_identical_payloads(tmp_path: Path) -> None:
    """Same records, different chunk sizes and flushes: the same messages, byte for byte (the
    FrameTransforms/SceneUpdate protobufs included)."""
    meta = make_meta()
    _write_fake(tmp_path / "a.mcap", meta, chunk_size=1000)
    _write_fake(tmp_path / "b.mcap", meta, chunk_size=128 * 1024)
    a = _payloads(tmp_path / "a.mcap")
    assert a == _payloads(tmp_path / "b.mcap") and len(a) > STEPS * (3 * N + 2)
    read_all(tmp_path / "a.mcap")  # and it is a valid file


def test_mcap_truncated_file_recovers_completed_chunks(tmp_path: Path) -> None:
    meta = make_meta()
    path = tmp_path / "run.mcap"
    run = FakeRun(meta)
    rec = McapRecorder(path)
    rec.open(tmp_path, meta)
    sizes = []
    for k in range(STEPS):
        rec.record(run.record(k))
        if (k + 1) % 50 == 0:
            rec.flush()
            sizes.append(path.stat().st_size)  # what is on disk right after a flush
    # "SIGKILL" after the 3rd flush plus half of what the 4th chunk would have written:
    # copy the bytes that were on disk at that moment, never finish().
    data = path.read_bytes()
    cut = sizes[2] + (sizes[3] - sizes[2]) // 2
    truncated = tmp_path / "killed.mcap"
    truncated.write_bytes(data[:cut])
    rec.close()

    got = list(read_mcap_recovering(truncated))
    state1 = [d for topic, _, d in got if topic == "/follower/1/state"]
    assert [d["t"] for d in state1] == [k * DT for k in range(150)]
    n_json = 150 * (3 * N + 1) + sum(int(r.out.triggered.sum()) for r in expected(meta, 150))
    # the plain mcap non-seeking reader yields the same messages before hitting the cut
    n = 0
    with open(truncated, "rb") as f:
        with pytest.raises(Exception):  # noqa: B017 - mcap raises EndOfFile or struct errors
            for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                n += 1
    assert len(got) == n_json and n == n_json + 150 + 1  # mcap's reader also yields /tf and /scene
    # a file cut right after a flush is recovered up to that flush as well
    truncated.write_bytes(data[: sizes[0]])
    assert len([1 for topic, _, _ in read_mcap_recovering(truncated) if topic == "/leader"]) == 50


def test_mcap_close_twice_and_exception_inside_with(tmp_path: Path) -> None:
    meta = make_meta()
    run = FakeRun(meta)
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with McapRecorder(path) as r:
            r.open(tmp_path, meta)
            for k in range(30):
                r.record(run.record(k))
            raise RuntimeError("boom")
    r.close()
    r.close({"late": 1})  # ignored: already closed
    msgs, metadata, summary = read_all(path)  # seeking reader: needs the footer of finish()
    assert len(msgs["/leader"]) == 30
    assert "summary" not in metadata
    assert summary is not None and summary.statistics.message_count > 0


# -- rerun -----------------------------------------------------------------------------------------
def _rrd_contents(path: Path) -> tuple[dict[str, set[str]], dict[str, int], Any]:
    import rerun as rr

    reader = rr.chunk.RrdReader(path)
    components: dict[str, set[str]] = {}
    rows: dict[str, int] = {}
    for chunk in reader.stream():
        components.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
        if not chunk.is_static:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return components, rows, reader


def _scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], value) of a Scalars entity, sorted by time."""
    import rerun as rr

    ts, vs = [], []
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        t = rb.column("sim_time").to_numpy()
        ts.append(t.astype("timedelta64[ns]").astype(np.int64) / 1e9 if t.dtype.kind == "m" else t / 1e9)
        vs.append(np.array([v[0] for v in rb.column("Scalars:scalars").to_pylist()]))
    t, v = np.concatenate(ts), np.concatenate(vs)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def test_rerun_recording_round_trip(tmp_path: Path) -> None:
    meta = make_meta()
    path = tmp_path / "run.rrd"
    rec = RerunRecorder(path)
    write_run(rec, tmp_path, meta, summary={"events": 3})
    rec.close()  # twice is fine
    components, rows, reader = _rrd_contents(path)

    assert [r.application_id for r in reader.recordings()] == ["etc-mujoco"]
    assert len(reader.blueprints()) == 1
    bp_entities = {c.entity_path for c in reader.stream(store=reader.blueprints()[0])}
    assert any("view" in e for e in bp_entities) and any("container" in e for e in bp_entities)

    recs = expected(meta)
    for i in (1, 2):
        o = f"/followers/{i}"
        for name in ("y", "y_ref", "error", "u", "kappa", *(f"weights/{w}" for w in WEIGHTS)):
            assert rows[f"{o}/{name}"] == STEPS, name
        n_ev = sum(bool(r.out.triggered[i - 1]) for r in recs)
        assert rows[f"{o}/events"] == n_ev
        assert rows[f"{o}/inter_event"] == n_ev - 1
        assert any("SeriesPoints" in c for c in components[f"{o}/events"])
        t, y = _scalars(path, f"{o}/y")
        np.testing.assert_allclose(t, [r.t for r in recs], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(y, [r.obs.y[i - 1] for r in recs])
        _, e = _scalars(path, f"{o}/error")
        np.testing.assert_array_equal(e, [r.obs.y[i - 1] - r.obs.y_r for r in recs])
        _, u = _scalars(path, f"{o}/u")
        np.testing.assert_array_equal(u, [r.out.u[i - 1] for r in recs])  # copies, not the reused buffer
        _, applied = _scalars(path, f"{o}/applied")
        np.testing.assert_array_equal(applied, [r.applied[i - 1] for r in recs])
        _, sat = _scalars(path, f"{o}/saturated")
        np.testing.assert_array_equal(sat, [float(r.saturated[i - 1]) for r in recs])
        te, gap = _scalars(path, f"{o}/inter_event")
        ev_t = np.array([r.t for r in recs if r.out.triggered[i - 1]])
        np.testing.assert_allclose(gap, np.diff(ev_t), atol=1e-12)
        # geometry: static shape + one transform per period
        assert any("Capsules3D" in c for c in components[f"/world/followers/{i}/f{i}\\/arm\\/link"]), components.keys()
        assert rows[f"/world/followers/{i}/f{i}\\/arm\\/link"] == STEPS
        assert any("Cylinders3D" in c for c in components[f"/world/followers/{i}/f{i}\\/arm\\/hub"])
    assert any("Boxes3D" in c for c in components["/world/scene/floor"])
    assert rows["/world/scene/floor"] == 1
    assert rows["/world/leader_target"] == STEPS
    assert "/summary" in components


def test_rerun_log_ku_and_no_leader_target(tmp_path: Path) -> None:
    meta = make_meta(extra={})
    path = tmp_path / "run.rrd"
    with RerunRecorder(path) as rec:
        rec.open(tmp_path, meta)
        run = FakeRun(meta)
        for k in range(20):
            rec.record(run.record(k))
        t = np.arange(20) * DT
        rec.log_ku(t, np.stack([t, 2 * t], axis=1))
        with pytest.raises(ValueError, match="shape"):
            rec.log_ku(t, np.zeros((20, 3)))
    _, rows, _ = _rrd_contents(path)
    assert rows["/followers/2/K_u"] == 20
    assert "/world/leader_target" not in rows
    _, ku = _scalars(path, "/followers/2/K_u")
    np.testing.assert_array_equal(ku, 2 * t)


# -- together --------------------------------------------------------------------------------------
def test_make_recorders_and_multi_close_all_even_if_one_raises(tmp_path: Path) -> None:
    multi = make_recorders(tmp_path, mcap=True, rerun=True)
    assert [type(r) for r in multi.recorders] == [McapRecorder, RerunRecorder]
    write_run(multi, tmp_path, make_meta(), steps=40)
    assert (tmp_path / "run.mcap").stat().st_size > 0 and (tmp_path / "run.rrd").stat().st_size > 0
    assert len(make_recorders(tmp_path, mcap=False, rerun=False)) == 0

    class Failing:
        closed = False

        def close(self, summary: dict | None = None) -> None:
            raise OSError("disk full")

    mcap = McapRecorder(tmp_path / "b.mcap")
    mcap.open(tmp_path, make_meta())
    multi = MultiRecorder([Failing(), mcap])  # type: ignore[list-item]
    with pytest.raises(OSError, match="disk full"):
        multi.close()
    multi.close()  # idempotent
    read_all(tmp_path / "b.mcap")  # the second recorder was still finished


def test_view_without_display_fails_fast(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import etc_mujoco.recording.viewer as recording

    with pytest.raises(Exception, match="no rerun recording"):
        view(tmp_path)
    (tmp_path / "run.rrd").write_bytes(b"")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(recording.sys, "platform", "linux")
    with pytest.raises(ViewerError, match="no display"):
        view(tmp_path)
    assert recording.rerun_command()  # the CLI from the wheel is found
    assert shutil.which(recording.rerun_command()[0]) or Path(recording.rerun_command()[0]).exists()


def test_mat_to_quat_matches_axis_angle() -> None:
    from etc_mujoco.recording.geometry import mat_to_quat_xyzw

    rng = np.random.default_rng(0)
    axes = rng.normal(size=(500, 3))
    axes = np.concatenate([axes, np.eye(3), -np.eye(3)])  # include the 180° cases (trace = -1)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(-np.pi, np.pi, 500), np.full(6, np.pi)])
    k = np.zeros((len(axes), 3, 3))  # cross-product matrices [a]_x
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    k -= k.transpose(0, 2, 1)
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    mats = np.eye(3) + s * k + (1 - c) * k @ k  # Rodrigues: R = I + sin θ K + (1 − cos θ) K²
    q = mat_to_quat_xyzw(mats)
    want = np.concatenate([axes * np.sin(angles / 2)[:, None], np.cos(angles / 2)[:, None]], axis=1)
    sign = np.sign(np.sum(q * want, axis=1, keepdims=True))  # q and −q are the same rotation
    np.testing.assert_allclose(q * sign, want, atol=1e-12)


_KILLED_CHILD = """
import os, signal, sys
from pathlib import Path
sys.path.insert(0, {tests!r})
from test_recording import FakeRun, make_meta
from etc_mujoco.recording.factory import make_recorders
run_dir = Path({run_dir!r})
meta = make_meta()
run = FakeRun(meta)
rec = make_recorders(run_dir, mcap=True, rerun=True)
rec.open(run_dir, meta)
for k in range(120):
    rec.record(run.record(k))
    if (k + 1) % 50 == 0:
        rec.flush()
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_sigkill_leaves_flushed_data_readable(tmp_path: Path) -> None:
    import subprocess
    import sys

    import rerun as rr

    code = _KILLED_CHILD.format(tests=str(Path(__file__).parent), run_dir=str(tmp_path))
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=Path(__file__).parents[1], timeout=60, capture_output=True, text=True
    )
    assert proc.returncode == -9, proc.stderr
    leader = [d["t"] for topic, _, d in read_mcap_recovering(tmp_path / "run.mcap") if topic == "/leader"]
    assert 100 <= len(leader) <= 120 and leader[:100] == [k * DT for k in range(100)]
    # the .rrd has no footer but its flushed chunks stream back
    with pytest.warns(rr.error_utils.RerunWarning, match="no footer"):
        reader = rr.chunk.RrdReader(tmp_path / "run.rrd")
    ys = [c.num_rows for c in reader.stream() if c.entity_path == "/followers/1/y" and not c.is_static]
    assert sum(ys) >= 100


def test_view_runs_the_viewer_and_reports_its_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    import etc_mujoco.recording.viewer as recording

    (tmp_path / "run.rrd").write_bytes(b"")
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(recording, "rerun_command", lambda: [sys.executable, "-c", "import sys; sys.exit(0)"])
    assert view(tmp_path) == 0
    monkeypatch.setattr(recording, "rerun_command", lambda: [sys.executable, "-c", "import sys; sys.exit(3)"])
    with pytest.raises(ViewerError, match="code 3"):
        view(tmp_path / "run.rrd")


def test_leader_target_points_where_y_r_puts_the_tip() -> None:
    from etc_mujoco.recording.geometry import leader_target_geometry, target_vectors

    # the keys plant.drawing_extra() writes: pivots, axes, arm_length (per follower)
    meta = make_meta(
        extra={"pivots": [[0, 0, 1], [1, 0, 1]], "axes": [[0, 1, 0], [0, 1, 0]], "arm_length": [0.5, 0.25]}
    )
    geometry = leader_target_geometry(meta)
    assert geometry is not None
    v = target_vectors(np.array([0.0, np.pi / 2]), *geometry, joint_type="hinge")  # (T, N, 3)
    np.testing.assert_allclose(v[0], [[0, 0, -0.5], [0, 0, -0.25]], atol=1e-15)  # hanging down at y_r = 0
    # +90° about +y turns −z into −x (right-hand rule, as MuJoCo's hinge)
    np.testing.assert_allclose(v[1], [[-0.5, 0, 0], [-0.25, 0, 0]], atol=1e-15)
    assert leader_target_geometry(make_meta(extra={"pivots": "bad", "arm_length": 1.0})) is None


def test_loop_flushes_at_flush_points_only_after_flush_wall() -> None:
    """record.flush_every sets the flush points (simulated time); a flush happens at one only when
    record.flush_wall wall seconds have passed since the previous flush (0: at every point)."""
    from etc_mujoco.config import RunConfig
    from etc_mujoco.sim import simulate

    class Counting:
        def __init__(self) -> None:
            self.records = self.flushes = 0

        def record(self, rec: StepRecord) -> None:
            self.records += 1

        def flush(self) -> None:
            self.flushes += 1

    base = RunConfig().with_overrides({"sim.duration": 0.5, "record.flush_every": 0.1})
    for wall, want in ((0.0, 5), (1e6, 0)):
        rec = Counting()
        simulate(base.with_overrides({"record.flush_wall": wall}), recorder=rec)
        assert (rec.records, rec.flushes) == (50, want)


# -- Foxglove: official schemas, frames, scene, layout -------------------------------------------------
def _decoded(path: Path, topics: list[str]) -> list[tuple[str, int, Any, Any]]:
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, s, d) for s, c, m, d in reader.iter_decoded_messages(topics=topics)]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 0.3 s run of the paper scene (MCAP only)."""
    from etc_mujoco.config import RunConfig
    from etc_mujoco.sim import run

    cfg = RunConfig().with_overrides({"sim.duration": 0.3, "record.rerun": False})
    return run(cfg, out=tmp_path_factory.mktemp("paper")).run_dir


def test_foxglove_frames_follow_the_recorded_joint_angle(paper_run: Path) -> None:
    from foxglove.messages import FrameTransforms, SceneUpdate

    msgs, _, summary = read_all(paper_run / "run.mcap")  # every JSON schema: one type per field
    schemas = {s.name: s for s in summary.schemas.values()}
    for cls in (FrameTransforms, SceneUpdate):  # the SDK's own definitions, not copies
        official = cls.get_schema()
        assert (schemas[official.name].encoding, schemas[official.name].data) == (official.encoding, official.data)
    tf = _decoded(paper_run / "run.mcap", ["/tf"])
    assert len(tf) == len(msgs["/leader"]) == 30
    y = {i: dict(msgs[f"/follower/{i}/state"]) for i in (1, 2, 3)}
    y_r = dict(msgs["/leader"])
    for _, log_time, _, m in tf:
        frames = {t.child_frame_id: t for t in m.transforms}
        assert m.transforms[0].timestamp.ToNanoseconds() == log_time
        for i in (1, 2, 3):
            j = frames[f"follower{i}/joint"]
            assert j.parent_frame_id == f"follower{i}/pivot"
            q = j.rotation  # hinge about +y by y_i: (0, sin(y/2), 0, cos(y/2))
            assert (q.x, q.z) == (0.0, 0.0)
            assert 2 * np.arctan2(q.y, q.w) == pytest.approx(y[i][log_time]["y"], abs=1e-12)
            q = frames[f"follower{i}/target"].rotation
            assert 2 * np.arctan2(q.y, q.w) == pytest.approx(y_r[log_time]["y_r"], abs=1e-12)
    first = {t.child_frame_id: t for t in tf[0][3].transforms}
    assert first["follower2/pivot"].translation.x == 4.0 and first["follower2/pivot"].parent_frame_id == "world"
    assert set(first) == {f"follower{i}/{f}" for i in (1, 2, 3) for f in ("pivot", "joint", "target")}
    assert len(tf[5][3].transforms) == 6  # later periods: joints and targets only

    ((_, log_time, _, scene),) = _decoded(paper_run / "run.mcap", ["/scene"])
    assert log_time == 0
    ents = {e.id: e for e in scene.entities}
    assert {f"leader_target/{i}" for i in (1, 2, 3)} <= set(ents)
    link = ents["geom/f1/link"]  # capsule: cylinder + two spheres, MuJoCo sizes doubled
    assert link.frame_locked and link.frame_id == "follower1/joint" and len(link.cylinders) == 1
    assert len(link.spheres) == 2
    # in the joint frame the arm hangs straight down from the pivot: the tip 1.5 m below it
    tip = ents["geom/f1/tip"].spheres[0].pose.position
    assert (tip.x, tip.y, tip.z) == pytest.approx((0.0, 0.0, -1.5), abs=1e-9)
    base = ents["geom/f1/base"]  # fixed to the world: drawn at its world pose
    assert base.frame_id == "world" and len(base.cubes) == 1 and len(ents["geom/f1/axle"].cylinders) == 1
    assert base.cubes[0].pose.position.x == pytest.approx(0.0, abs=1e-9)
    assert ents["geom/f2/base"].cubes[0].pose.position.x == pytest.approx(4.0, abs=1e-9)
    arrow = ents["leader_target/1"].arrows[0]
    assert arrow.shaft_length + arrow.head_length == pytest.approx(1.5)
    q = arrow.pose.orientation  # +x turned onto -z (the arm hangs down at y = 0)
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5)))


def test_foxglove_layout_loads_and_names_only_recorded_topics(paper_run: Path) -> None:
    import re

    from etc_mujoco.recording.foxglove_scene import foxglove_layout

    shipped = Path(__file__).parents[1] / "docs" / "foxglove-layout.json"
    layout = json.loads(shipped.read_text())
    assert layout == json.loads(foxglove_layout(3)), "regenerate: python -m etc_mujoco.recording.foxglove_scene"
    with open(paper_run / "run.mcap", "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    text = json.dumps(layout)
    paths = re.findall(r'"value": "(/[^"]+)"', text)
    named = {re.match(r"(/[^.{]+)", p).group(1) for p in paths}  # type: ignore[union-attr]
    assert len(paths) >= 3 * 7 and named <= topics, named - topics
    assert "/scene" in text
    with open(paper_run / "run.mcap", "rb") as f:
        props = {
            s.name: set(json.loads(s.data)["properties"])
            for s in make_reader(f).get_summary().schemas.values()
            if s.encoding == "jsonschema"
        }
    for p in paths:  # the field after the topic exists in that topic's schema
        topic, field = re.match(r"(/[^.{]+)(?:\{[^}]*\})?\.(\w+)", p).groups()  # type: ignore[union-attr]
        schema = {
            "state": "etc_mujoco.FollowerState",
            "weights": "etc_mujoco.FollowerWeights",
            "events": "etc_mujoco.Event",
        }[topic.rsplit("/", 1)[-1]]
        assert field in props[schema], p


def test_record_every_k_decimates_periods_but_keeps_every_event(tmp_path: Path) -> None:
    import dataclasses

    meta = dataclasses.replace(make_meta(), record_every=4)
    write_run(McapRecorder(tmp_path / "run.mcap"), tmp_path, meta)
    rr_path = tmp_path / "run.rrd"
    write_run(RerunRecorder(rr_path), tmp_path, meta)
    msgs, metadata, _ = read_all(tmp_path / "run.mcap")
    recs = expected(meta)
    kept = [r for k, r in enumerate(recs) if k % 4 == 0]
    assert [lt for lt, _ in msgs["/leader"]] == [round(r.t * 1e9) for r in kept] == [lt for lt, _ in msgs["/tf"]]
    assert [m["y"] for _, m in msgs["/follower/2/state"]] == [r.obs.y[1] for r in kept]
    events = [(round(r.t * 1e9), i + 1) for r in recs for i in range(N) if r.out.triggered[i]]
    assert [(lt, e["follower"]) for lt, e in msgs["/events"]] == events
    assert any(lt not in dict(msgs["/leader"]) for lt, _ in events)  # events of skipped periods too
    # u_before still is the held u of the *previous* period, skipped or not
    held, want = np.zeros(N), []
    for r in recs:
        want += [held[i] for i in range(N) if r.out.triggered[i]]
        held = r.out.u.copy()
    assert [e["u_before"] for _, e in msgs["/events"]] == want
    assert metadata["recording"]["record_every"] == "4"
    _, rows, _ = _rrd_contents(rr_path)
    assert rows["/followers/1/y"] == len(kept) == STEPS // 4
    assert rows["/followers/2/events"] == sum(bool(r.out.triggered[1]) for r in recs)
    t, _ = _scalars(rr_path, "/followers/2/events")
    np.testing.assert_allclose(t, [r.t for r in recs if r.out.triggered[1]], atol=1e-9)


def test_rerun_packed_layout_above_pack_above_followers(tmp_path: Path) -> None:
    """N > PACK_ABOVE: one entity per quantity with N instances, one per geom kind with N poses."""
    import rerun as rr

    from etc_mujoco.recording.rerun_recorder import PACK_ABOVE

    n = PACK_ABOVE + 1
    meta = make_meta(n)
    path = tmp_path / "run.rrd"
    write_run(RerunRecorder(path), tmp_path, meta, steps=40, flush_every=25)
    components, rows, _ = _rrd_contents(path)
    recs = expected(meta, 40)
    assert rows["/followers/y"] == rows["/followers/weights/W_c_1"] == rows["/world/arms/arm\\/link"] == 40
    assert not any(e.startswith("/followers/1/") and not e.endswith("/events") for e in rows)
    assert rows["/followers/2/events"] == sum(bool(r.out.triggered[1]) for r in recs)
    assert any("InstancePoses3D" in c for c in components["/world/arms/arm\\/link"])
    values = []
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.entity_path == "/followers/y" and not chunk.is_static:
            values += chunk.to_record_batch().column("Scalars:scalars").to_pylist()
    assert len(values) == 40 and all(len(v) == n for v in values)
    np.testing.assert_array_equal(np.array(values), [r.obs.y for r in recs])  # instance i-1 = follower i


def test_mcap_packed_layout_above_pack_above_followers(tmp_path: Path) -> None:
    """N > PACK_ABOVE: one /followers/<quantity> message per period whose arrays hold every
    follower (element i - 1 = follower i), equal to the per-follower values; /leader, /events,
    /tf as in the per-follower layout; a non-finite value omits its array and names it."""
    from etc_mujoco.recording.mcap_recorder import PACK_ABOVE

    n, steps = PACK_ABOVE + 1, 30
    meta = make_meta(n)
    run = FakeRun(meta)
    with McapRecorder(tmp_path / "run.mcap") as r:
        r.open(tmp_path, meta)
        for k in range(steps):
            rec = run.record(k)
            if k == 5:
                rec.obs.y[3] = np.nan
                rec.out.z[7, 1] = np.inf
            r.record(rec)
    msgs, metadata, _ = read_all(tmp_path / "run.mcap")  # validates every message against its schema
    recs = expected(meta, steps)
    recs[5].obs.y[3], recs[5].out.z[7, 1] = np.nan, np.inf
    assert set(msgs) == {"/followers/state", "/followers/weights", "/followers/disturbance"} | {
        "/leader",
        "/events",
        "/tf",
        "/scene",
    }
    assert metadata["recording"]["layout"] == "packed" and metadata["recording"]["contract"] == "3"
    assert len(msgs["/followers/state"]) == len(msgs["/tf"]) == len(msgs["/leader"]) == steps
    for k, r in enumerate(recs):
        ns = round(r.t * 1e9)
        (lt, s), (lw, w), (ld, d) = (msgs[f"/followers/{q}"][k] for q in ("state", "weights", "disturbance"))
        assert lt == lw == ld == ns and s["t"] == w["t"] == d["t"] == r.t and s["y_ref"] == r.obs.y_r
        if k == 5:
            assert s["non_finite"] == ["y", "z_2"] and "y" not in s and "z_2" not in s
        else:
            assert "non_finite" not in s and s["y"] == r.obs.y.tolist() and s["z_2"] == r.out.z[:, 1].tolist()
        assert s["y_dot"] == r.obs.y_dot.tolist() and s["z_1"] == r.out.z[:, 0].tolist()
        for key in ("u_star", "kappa", "u", "u_f", "torque"):
            assert s[key] == getattr(r.out, key).tolist(), key
        assert s["applied"] == r.applied.tolist() and s["saturated"] == r.saturated.tolist()
        assert s["triggered"] == r.out.triggered.tolist() and s["mode"] == [MODE_NAMES[m] for m in r.out.mode]
        assert w == {"t": r.t, **{name: np.broadcast_to(r.out.weights[name], n).tolist() for name in WEIGHTS}}
        assert d == {"t": r.t, **{name: np.broadcast_to(v, n).tolist() for name, v in r.disturbance.items()}}
    events = [(round(r.t * 1e9), i + 1, r.out.kappa[i]) for r in recs for i in range(n) if r.out.triggered[i]]
    assert [(lt, e["follower"], e["kappa"]) for lt, e in msgs["/events"]] == events
    # the layout for this N plots array elements: /followers/state.y[i-1] is follower i
    import re

    from etc_mujoco.recording.foxglove_scene import foxglove_layout

    paths = re.findall(r'"value": "(/[^"]+)"', json.dumps(json.loads(foxglove_layout(n))))
    assert "/followers/state.y[11]" in paths and "/followers/weights.W_u_1[0]" in paths
    with open(tmp_path / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    schemas = {
        c.topic: json.loads(summary.schemas[c.schema_id].data)["properties"]
        for c in summary.channels.values()
        if summary.schemas[c.schema_id].encoding == "jsonschema"
    }
    for p in paths:
        topic, field, index = re.match(r"(/[^.{]+)(?:\{[^}]*\})?\.(\w+)(?:\[(\d+)\])?$", p).groups()  # type: ignore[union-attr]
        assert field in schemas[topic], p
        assert (index is None) == (schemas[topic][field]["type"] != "array"), p
        assert index is None or int(index) < n


def _column(path: Path, entity: str, column: str) -> list[Any]:
    """Every non-static row of ``column`` (a component column name) of ``entity``."""
    import rerun as rr

    out: list[Any] = []
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            rb = chunk.to_record_batch()
            if column in rb.schema.names:
                out += rb.column(column).to_pylist()
    return out


@pytest.mark.parametrize("n", [N, 13], ids=["per-follower", "packed"])
def test_rerun_geoms_fixed_to_the_world_get_one_pose(tmp_path: Path, n: int) -> None:
    """A follower geom with attach == "world" (an arm's base) never moves: its pose is logged once,
    at the first period, with that period's world position; the moving link gets one per period."""
    import dataclasses

    meta = make_meta(n)
    geoms = tuple(
        dataclasses.replace(g, attach="world" if g.name.endswith("/base") else "joint") if g.follower else g
        for g in meta.geoms
    )
    meta = dataclasses.replace(meta, geoms=geoms)
    path = tmp_path / "run.rrd"
    write_run(RerunRecorder(path), tmp_path, meta, steps=40, flush_every=25)
    _, rows, _ = _rrd_contents(path)
    first = FakeRun(meta).record(0)
    base = [k for k, g in enumerate(meta.geoms) if g.name.endswith("/base")]
    if n == N:
        for i, k in enumerate(base, start=1):
            assert rows[f"/world/followers/{i}/f{i}\\/arm\\/base"] == 1
            assert rows[f"/world/followers/{i}/f{i}\\/arm\\/link"] == 40
            got = _column(path, f"/world/followers/{i}/f{i}\\/arm\\/base", "Transform3D:translation")
            np.testing.assert_allclose(np.array(got).reshape(3), first.geom_xpos[k])
    else:
        assert rows["/world/arms/arm\\/base"] == 1 and rows["/world/arms/arm\\/link"] == 40
        got = _column(path, "/world/arms/arm\\/base", "InstancePoses3D:translations")
        np.testing.assert_allclose(np.array(got).reshape(n, 3), first.geom_xpos[base])


def test_foxglove_typescript_reader_reads_the_run(paper_run: Path) -> None:
    """@mcap/core (the reader of Foxglove's JavaScript stack) reads every record; JSON.parse accepts
    every JSON message; every jsonschema has one type per field (checked in JavaScript too)."""
    import os
    import subprocess

    node = shutil.which("node")
    modules = Path(os.environ.get("ETC_MUJOCO_NODE_MODULES", Path(__file__).parents[1] / ".ci/node/node_modules"))
    if node is None or not (modules / "@mcap" / "core").is_dir() or not (modules / "fzstd").is_dir():
        pytest.skip("node or the npm packages @mcap/core + fzstd are absent (.ci/run installs them)")
    script = Path(__file__).parent / "node" / "read_mcap.cjs"
    r = subprocess.run(
        [node, str(script), str(paper_run / "run.mcap")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "NODE_PATH": str(modules)},
        check=False,
    )
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    msgs, metadata, _ = read_all(paper_run / "run.mcap")
    assert got["counts"] == {topic: len(v) for topic, v in msgs.items()}
    assert got["badTypes"] == [] and got["footer"] is True
    assert got["encodings"]["/tf"] == ["protobuf", "protobuf"] and got["encodings"]["/leader"] == ["json", "jsonschema"]
    assert set(got["metadata"]) == set(metadata)
    assert got["lastJson"]["/leader"] == msgs["/leader"][-1][1]


def test_number_tokens_spell_every_double_as_repr() -> None:
    """The MCAP writer's one-call number formatting (orjson + exponent respelling) equals Python's
    repr — what compact json.dumps writes — for doubles of every magnitude, sign and edge."""
    from etc_mujoco.recording.mcap_encode import number_tokens

    rng = np.random.default_rng(7)
    mantissa = rng.uniform(1.0, 10.0, 40_000) * rng.choice([-1.0, 1.0], 40_000)
    v = mantissa * 10.0 ** rng.integers(-320, 308, 40_000).astype(float)
    edges = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 1e-4, 1e-5, 1.5e-05]
    edges += [9.999999999999999e-05, 1e-6, 1e-7, 1e15, 1e16, 9999999999999998.0, 1e22, 0.1 + 0.2, 1 / 3, 2.0**53]
    edges += [10.00001, 100.00002, 1.00001, 20.000015, 1e-05 + 1e-20, 3.00000e-5, 1e-10, 1.5e-9, 1e17, 2.5e100]
    v = np.concatenate([v[np.isfinite(v)], edges, -np.array(edges), rng.standard_normal(5000) * 1e-5])
    for chunk in np.array_split(v, 97):  # periods of different sizes
        assert number_tokens(chunk) == [repr(x).encode() for x in chunk.tolist()]


def test_mcap_messages_are_json_dumps_text_for_every_spelling(tmp_path: Path) -> None:
    """Numbers orjson spells unlike repr (1e-07, 1.5e-05, 1e+16), numbers whose inside looks like
    one (10.00001), -0.0, and every saturated/triggered/mode combination: each per-follower
    message is compact json.dumps of its values, byte for byte (read_all checks the text)."""
    meta = make_meta()
    run = FakeRun(meta)
    odd = [1.5e-05, -3.25e-05, 1e-07, -4.5e-09, 1e16, -2.5e17, 10.00001, -100.00002, -0.0, 1e-4, 5e-324, 0.0]
    recs = []
    with McapRecorder(tmp_path / "run.mcap") as r:
        r.open(tmp_path, meta)
        for k in range(2 * 2 * len(MODE_NAMES)):
            rec = run.record(k)
            vals = np.roll(odd, k)
            rec.obs.y[:] = vals[:N]
            rec.out.z[:] = vals[N : 3 * N].reshape(N, 2)
            rec.out.weights["gap_1"] = vals[3 * N : 4 * N]
            rec.disturbance["noise"] = vals[4 * N : 5 * N]
            rec.saturated[:] = [bool(k & 1), not k & 1]
            rec.out.triggered[:] = [bool(k & 2), not k & 2]
            rec.out.mode[:] = [k % 3, (k + 1) % 3]
            r.record(rec)
            recs.append(rec)
    msgs, _, _ = read_all(tmp_path / "run.mcap")
    for k, rec in enumerate(recs):
        for i in range(N):
            s = msgs[f"/follower/{i + 1}/state"][k][1]
            assert s["y"] == rec.obs.y[i] and s["z"] == rec.out.z[i].tolist()
            assert (s["saturated"], s["triggered"]) == (bool(rec.saturated[i]), bool(rec.out.triggered[i]))
            assert s["mode"] == MODE_NAMES[rec.out.mode[i]]
            assert msgs[f"/follower/{i + 1}/weights"][k][1]["gap_1"] == rec.out.weights["gap_1"][i]
            assert msgs[f"/disturbance/{i + 1}"][k][1]["noise"] == rec.disturbance["noise"][i]
    texts = b"".join(m for _, _, m in _payloads(tmp_path / "run.mcap") if m.startswith(b"{"))
    for spelled in (b"1.5e-05", b"1e-07", b"1e+16", b"10.00001", b"-0.0", b"0.0001", b"5e-324"):
        assert spelled in texts


def test_a_controller_without_networks_records_without_rerun_warnings(tmp_path: Path) -> None:
    """PD has no weight norms: its rerun tab has no weights view (an empty one made rerun print
    'Dropping chunk without components' warnings), and its Foxglove layout no weights plot."""
    from subprocess_cli import etc

    r = etc("run", "--controller", "pd", "--duration", "0.1", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0 and r.stderr == "", r.stderr[-2000:]
    (run_dir,) = tmp_path.iterdir()
    assert r.stdout.strip() == str(run_dir)
    assert "weights" not in (run_dir / "foxglove-layout.json").read_text()


# -- extension: the base class and the registry of outputs -----------------------------------------
def test_recorder_base_lifecycle(tmp_path: Path) -> None:
    """RecorderBase: every K-th period written, every other period's events kept, one open, idempotent close."""
    import dataclasses

    from etc_mujoco.recording.base import RecorderBase

    class Log(RecorderBase):
        def __init__(self) -> None:
            super().__init__()
            self.calls: list[tuple[str, float]] = []

        def start(self, run_dir: Path, meta: RunMeta) -> None:
            self.calls.append(("start", meta.record_every))

        def write_period(self, rec: StepRecord) -> None:
            self.calls.append(("write", round(rec.t / DT)))

        def skip_period(self, rec: StepRecord) -> None:
            self.calls.append(("skip", round(rec.t / DT)))

        def finish(self, summary: dict | None) -> None:
            self.calls.append(("finish", len(summary or {})))

    meta, run = dataclasses.replace(make_meta(), record_every=3), None
    rec = Log()
    with pytest.raises(RuntimeError, match="not open"):
        rec.record(FakeRun(meta).record(0))
    run = FakeRun(meta)
    with rec:
        rec.open(tmp_path, meta)
        with pytest.raises(RuntimeError, match="already open"):
            rec.open(tmp_path, meta)
        for k in range(7):
            rec.record(run.record(k))
        rec.close({"a": 1})
    rec.close()
    kinds = [c for c in rec.calls if c[0] in ("write", "skip")]
    assert kinds == [("write" if k % 3 == 0 else "skip", k) for k in range(7)]
    assert rec.calls[0] == ("start", 3) and rec.calls[-1] == ("finish", 1) and rec.n_records == 7
    with pytest.raises(RuntimeError, match="not open"):
        rec.record(run.record(7))


def test_every_output_has_a_recorder(tmp_path: Path) -> None:
    """The registry of outputs is the config's [record] output switches, and without_recording turns all off."""
    from etc_mujoco import config as C
    from etc_mujoco.recording.factory import OUTPUTS

    assert tuple(OUTPUTS) == C.OUTPUTS == ("mcap", "rerun")
    assert {name: file for name, (file, _) in OUTPUTS.items()} == {"mcap": "run.mcap", "rerun": "run.rrd"}
    off = C.without_recording(C.RunConfig())
    assert off.record.outputs() == {"mcap": False, "rerun": False}
    assert off == C.RunConfig().with_overrides({"record.mcap": False, "record.rerun": False})
    assert [type(r) for r in make_recorders(tmp_path, rerun=True).recorders] == [RerunRecorder]
    with pytest.raises(ValueError, match="no output named"):
        make_recorders(tmp_path, mcap=True, hdf5=True)


def test_extending_recorder_example(tmp_path: Path) -> None:
    """docs/extending.md's CSV recorder, on RecorderBase: every K-th row, every event, a closed file."""
    import csv
    import dataclasses
    import re
    import textwrap

    text = (Path(__file__).parents[1] / "docs" / "extending.md").read_text(encoding="utf-8")
    (code,) = [textwrap.dedent(b) for b in re.findall(r"```python\n(.*?)```", text, re.S) if "class CsvRecorder" in b]
    code = code.replace("from ..records", "from etc_mujoco.records").replace(
        "from .base", "from etc_mujoco.recording.base"
    )
    ns: dict[str, Any] = {}
    exec(compile(code, "extending.md", "exec"), ns)
    meta = dataclasses.replace(make_meta(), record_every=4)
    write_run(ns["CsvRecorder"](tmp_path / "run.csv"), tmp_path, meta, steps=40)
    rows = list(csv.reader((tmp_path / "run.csv").open()))
    run = FakeRun(meta)
    recs = [run.record(k) for k in range(40)]
    assert rows[0] == ["t", "y_1", "y_2"] and len(rows) == 1 + 10
    assert [float(v) for v in rows[2]] == [recs[4].t, *recs[4].obs.y.tolist()]
    events = [(float(t), int(i)) for t, i in csv.reader((tmp_path / "run.events.csv").open())]
    assert events == [(r.t, i + 1) for r in recs for i in np.flatnonzero(r.out.triggered).tolist()]
