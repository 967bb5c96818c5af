"""MCAP recorder: one ``run.mcap`` per run, written through the official Foxglove SDK's MCAP sink.

The topics, their schemas and the metadata records are a public contract (see
``docs/recordings.md``, contract version :data:`CONTRACT_VERSION`); keep the names stable.

=========================  ==============================  =====================================
topic                      schema                          one message
=========================  ==============================  =====================================
``/follower/<i>/state``    ``etc_mujoco.FollowerState``    per recorded period and follower
``/follower/<i>/weights``  ``etc_mujoco.FollowerWeights``  per recorded period and follower
``/leader``                ``etc_mujoco.Leader``           per recorded period
``/events``                ``etc_mujoco.Event``            per trigger (any follower; never decimated)
``/disturbance/<i>``       ``etc_mujoco.Disturbance``      per recorded period and follower
``/tf``                    ``foxglove.FrameTransforms``    per recorded period (protobuf)
``/scene``                 ``foxglove.SceneUpdate``        once, at the first period (protobuf)
=========================  ==============================  =====================================

``i`` is 1-based. ``log_time = publish_time = round(t · 1e9)``: integer nanoseconds of *simulation*
time. A period is *recorded* when its index is a multiple of ``RunMeta.record_every`` (K, default 1).
Every JSON field has one JSON type (what Foxglove's JSON-Schema parser accepts); a non-finite
number (a diverging run) is **omitted** and named in the message's ``non_finite`` list.

Writing goes through ``foxglove.open_mcap`` on a private :class:`foxglove.Context` (the Rust
``mcap`` writer of the ``foxglove-sdk`` package); the same context can feed a live Foxglove
WebSocket server (:mod:`etc_mujoco.recording_live`), which then sees exactly the file's messages.

Crash safety: the writer writes every completed chunk (:data:`CHUNK_SIZE`) to the file at once, and
:meth:`McapRecorder.flush` finishes the chunk in progress, so a process killed with SIGKILL leaves
every completed chunk readable by mcap's non-seeking reader (:func:`read_mcap_recovering`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader

from .control.base import MODE_NAMES
from .recording_foxglove import SCENE_TOPIC, TF_TOPIC, Scene3D
from .records import RunMeta, StepRecord, jsonable

#: Version of the message contract of docs/recordings.md (metadata record ``recording``).
#: 1: numbers typed ``["number", "null"]``, null = non-finite; 2: one type per field, non-finite
#: numbers omitted and listed in ``non_finite``, ``/tf`` + ``/scene``, ``record_every``.
CONTRACT_VERSION = "2"
#: Uncompressed bytes after which the writer closes a chunk.
CHUNK_SIZE = 128 * 1024
#: The MCAP profile: none of the registered ones (ros1/ros2) fits JSON-Schema channels.
PROFILE = ""
NON_FINITE_RULE = (
    "a non-finite number (NaN, +-inf) is omitted from its message and its field name is listed "
    "in the message's non_finite array (absent when every number is finite)"
)

_JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_NUM: dict[str, Any] = {"type": "number"}
_NON_FINITE: dict[str, Any] = {
    "type": "array",
    "items": {"type": "string"},
    "description": "fields omitted because their value was non-finite (only present then)",
}


def _num(description: str) -> dict[str, Any]:
    return {**_NUM, "description": description}


def _object_schema(title: str, description: str, properties: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A closed JSON Schema object. Required: ``t`` and every non-numeric field (a number may be
    omitted when non-finite, see :data:`NON_FINITE_RULE`); ``non_finite`` is allowed on every one."""
    required = [k for k, p in properties.items() if k == "t" or p["type"] not in ("number", "array")]
    return {
        "$schema": _JSON_SCHEMA,
        "title": title,
        "description": description,
        "type": "object",
        "properties": {**properties, "non_finite": _NON_FINITE},
        "required": required,
        "additionalProperties": False,
    }


def state_schema(order: int) -> dict[str, Any]:
    """JSON Schema of ``/follower/<i>/state`` for backstepping order ``order``."""
    return _object_schema(
        "etc_mujoco.FollowerState",
        "One follower at the start of a control period, after the controller ran.",
        {
            "t": _num("simulation time [s]"),
            "y": _num("joint position x_{i,1} [rad or m]"),
            "y_dot": _num("joint velocity x_{i,2} [rad/s or m/s]"),
            "y_ref": _num("leader position y_r [rad or m]"),
            "z": {
                "type": "array",
                "items": _NUM,
                "minItems": order,
                "maxItems": order,
                "description": "backstepping errors z_{i,1..n} (omitted if any is non-finite)",
            },
            "u_star": _num("optimal control u*_i, eq. (16)"),
            "kappa": _num("ETC candidate kappa_i, eqs. (18)/(19)"),
            "u": _num("held (applied) control u_i, eq. (17)"),
            "u_f": _num("low-pass filtered control"),
            "torque": _num("commanded generalized force [N m or N]"),
            "applied": _num("generalized force MuJoCo applied after clipping [N m or N]"),
            "saturated": {"type": "boolean", "description": "the actuator clipped the command"},
            "triggered": {"type": "boolean", "description": "an event fired this period"},
            "mode": {"type": "string", "enum": list(MODE_NAMES), "description": "trigger regime"},
        },
    )


def weights_schema(weight_names: tuple[str, ...]) -> dict[str, Any]:
    """JSON Schema of ``/follower/<i>/weights``: ``t`` plus one number per weight norm."""
    props = {"t": _num("simulation time [s]")}
    props.update({name: _num(f"weight norm {name}") for name in weight_names})
    return _object_schema("etc_mujoco.FollowerWeights", "Weight norms of one follower.", props)


LEADER_SCHEMA = _object_schema(
    "etc_mujoco.Leader",
    "The leader's broadcast y_r and its derivative.",
    {
        "t": _num("simulation time [s]"),
        "y_r": _num("leader position [rad or m]"),
        "y_r_dot": _num("leader velocity [rad/s or m/s]"),
    },
)

EVENT_SCHEMA = _object_schema(
    "etc_mujoco.Event",
    "One triggering event: the held control jumps from u_before to kappa.",
    {
        "t": _num("simulation time [s]"),
        "follower": {"type": "integer", "minimum": 1, "description": "1-based follower index"},
        "mode": {"type": "string", "enum": list(MODE_NAMES), "description": "trigger regime"},
        "kappa": _num("ETC candidate kappa_i, the new held control"),
        "u_before": _num("held control before the event (0 before the first period)"),
        "pi": _num("measurement error pi_i = kappa_i - u_before"),
    },
)

DISTURBANCE_SCHEMA = _object_schema(
    "etc_mujoco.Disturbance",
    "Torques injected on one joint, averaged over the control period's physics steps.",
    {
        "t": _num("simulation time [s]"),
        "deterministic": _num("deterministic disturbance f [N m or N]"),
        "fault": _num("actuator fault c xi [N m or N]"),
        "noise": _num("Wiener noise [N m or N]"),
    },
)

DISTURBANCE_KEYS = ("deterministic", "fault", "noise")


class _Pre:
    """Marks a template field filled with an already formatted string (``%s``)."""


PRE = _Pre()


def _template(example: dict[str, Any]) -> str:
    """A %-format template writing ``example``'s keys as compact JSON: floats ``%r``, ints ``%d``,
    strings ``"%s"`` (only for the fixed MODE_NAMES), bools and :data:`PRE` (a value formatted
    beforehand, e.g. ``repr(t)`` shared by several messages) ``%s``, a list of floats one ``%r``
    per item (``[]`` when empty)."""
    parts = []
    for key, v in example.items():
        if isinstance(v, list) and v:
            fmt = "[" + ",".join("%r" for _ in v) + "]"
        elif isinstance(v, list):
            fmt = "[]"
        elif isinstance(v, bool) or isinstance(v, _Pre):
            fmt = "%s"
        elif isinstance(v, int):
            fmt = "%d"
        elif isinstance(v, str):
            fmt = '"%s"'
        else:
            fmt = "%r"
        parts.append(json.dumps(key).replace("%", "%%") + ":" + fmt)
    return "{" + ",".join(parts) + "}"


_BOOL = ("false", "true")
_EVENT_T = _template({"t": 0.0, "follower": 1, "mode": "", "kappa": 0.0, "u_before": 0.0, "pi": 0.0})


def _period_template(n: int, order: int, weight_names: tuple[str, ...]) -> str:
    """One %-template for all messages of a period without events, ``\n``-separated (compact JSON
    never contains a newline): per follower state, weights, disturbance, then the leader.

    Arguments per follower: ``repr(t)``, y, y_dot, ``repr(y_r)``, z_1..z_order, u_star, kappa, u,
    u_f, torque, applied, saturated, triggered, mode, ``repr(t)``, the weights, ``repr(t)``, the
    three disturbances; then ``repr(t)``, y_r, y_r_dot. ``t`` and ``y_r`` are formatted once per
    period. Formatting a whole period in one ``%`` and one ``encode`` is byte-identical to the
    per-message templates (tested) and saves ~10 Python-level calls per message.
    """
    state = _template(
        {
            "t": PRE,
            "y": 0.0,
            "y_dot": 0.0,
            "y_ref": PRE,
            "z": [0.0] * order,
            "u_star": 0.0,
            "kappa": 0.0,
            "u": 0.0,
            "u_f": 0.0,
            "torque": 0.0,
            "applied": 0.0,
            "saturated": PRE,
            "triggered": PRE,
            "mode": "",
        }
    )
    weights = _template({"t": PRE, **{k: 0.0 for k in weight_names}})
    dist = _template({"t": PRE, **{k: 0.0 for k in DISTURBANCE_KEYS}})
    leader = _template({"t": PRE, "y_r": 0.0, "y_r_dot": 0.0})
    return "\n".join([*(f"{state}\n{weights}\n{dist}" for _ in range(n)), leader])


def to_ns(t: float) -> int:
    """Simulation time [s] → integer nanoseconds, ``round(t · 1e9)``."""
    return round(t * 1e9)


_encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def _finite_only(obj: dict[str, Any]) -> bytes:
    """Compact JSON of ``obj`` without its non-finite numbers (a list with one is dropped whole);
    their names go to ``non_finite``."""
    out: dict[str, Any] = {}
    dropped: list[str] = []
    for k, v in obj.items():
        if (isinstance(v, float) and not math.isfinite(v)) or (
            isinstance(v, list) and not all(math.isfinite(x) for x in v)
        ):
            dropped.append(k)
        else:
            out[k] = v
    if dropped:
        out["non_finite"] = dropped
    return _encode(out).encode()


def _row_parts(n_z: int, n_w: int) -> int:
    """Rows of the per-period (parts, N) block: y, y_dot, z_1..z_n_z, u_star, kappa, u, u_f, torque,
    applied, the weights, the three disturbances, u_before."""
    return 2 + n_z + 6 + n_w + len(DISTURBANCE_KEYS) + 1


def write_options(chunk_size: int = CHUNK_SIZE) -> MCAPWriteOptions:
    """zstd level 1 chunks of ``chunk_size`` uncompressed bytes, compressed on the calling thread (a
    run must not take the other core from a parallel Monte Carlo), every index and the statistics.
    Level 1 instead of the default 3: ≈ 15 % less writer time for ≈ 1 % more bytes (measured on
    30 000 JSON messages of this shape)."""
    return MCAPWriteOptions(
        compression=MCAPCompression.Zstd,
        profile=PROFILE,
        chunk_size=chunk_size,
        compression_threads=0,
        compression_level=1,
    )


class McapRecorder:
    """Writes ``run.mcap`` (and/or feeds a live server) through Foxglove channels on one context.

    Use as a context manager; :meth:`close` is idempotent and always closes the writer, so the file
    ends with a valid summary and footer even after an exception or Ctrl-C.

    Args:
        path: output file, typically ``run_dir / "run.mcap"``; ``None`` writes no file (the
            channels only feed whatever else is attached to ``context``, e.g. ``--live foxglove``
            without ``record.mcap``).
        chunk_size: uncompressed bytes per chunk (small chunks lose less on a crash).
        context: the :class:`foxglove.Context` to create the channels on (a fresh private one by
            default; a live WebSocket server started on the same context sees every message).
    """

    def __init__(
        self, path: Path | None, chunk_size: int = CHUNK_SIZE, context: foxglove.Context | None = None
    ) -> None:
        self.path = Path(path) if path is not None else None
        self.chunk_size = int(chunk_size)
        self.context = context if context is not None else foxglove.Context()
        self._writer: Any = None
        self._opened = False
        self._closed = False
        self._meta: RunMeta | None = None
        self._u_before = np.zeros(0)
        self._zero = np.zeros(0)
        self._period_t: dict[int, str] = {}  # period template per number of z columns
        self._scene: Scene3D | None = None
        self._every = 1
        self.n_records = 0  # periods seen
        self.n_written = 0  # periods written (every K-th)

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self, run_dir: Path, meta: RunMeta) -> None:
        """Open the file, create the channels (schemas and channels go to the file), write the
        ``config``/``versions``/``run``/``recording`` metadata.

        ``run_dir`` is accepted for the common :class:`~etc_mujoco.recording.Recorder` interface;
        the file goes to :attr:`path`.
        """
        if self._opened:
            raise RuntimeError(f"McapRecorder for {self.path} is already open")
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = foxglove.open_mcap(
                self.path, allow_overwrite=True, context=self.context, writer_options=write_options(self.chunk_size)
            )
        try:
            self._start(meta)
        except BaseException:
            self._close_writer()
            raise
        self._opened = True

    def _start(self, meta: RunMeta) -> None:
        n = meta.n_followers
        ctx = self.context
        self._every = max(1, int(meta.record_every))

        def channel(topic: str, s: dict[str, Any]) -> foxglove.Channel:
            schema = foxglove.Schema(name=s["title"], encoding="jsonschema", data=json.dumps(s).encode())
            return foxglove.Channel(topic, schema=schema, message_encoding="json", context=ctx)

        st, wt, dt = state_schema(meta.order), weights_schema(tuple(meta.weight_names)), DISTURBANCE_SCHEMA
        self._ch_state = [channel(f"/follower/{i}/state", st) for i in range(1, n + 1)]
        self._ch_weights = [channel(f"/follower/{i}/weights", wt) for i in range(1, n + 1)]
        self._ch_leader = channel("/leader", LEADER_SCHEMA)
        self._ch_events = channel("/events", EVENT_SCHEMA)
        self._ch_dist = [channel(f"/disturbance/{i}", dt) for i in range(1, n + 1)]
        self._ch_tf = FrameTransformsChannel(TF_TOPIC, context=ctx)
        self._ch_scene = SceneUpdateChannel(SCENE_TOPIC, context=ctx)
        period = [ch for i in range(n) for ch in (self._ch_state[i], self._ch_weights[i], self._ch_dist[i])]
        period.append(self._ch_leader)
        self._period_logs = [ch.log for ch in period]
        self._scene = Scene3D(meta)
        if self._writer is not None:
            w = self._writer
            w.write_metadata("config", {"toml": meta.config_toml, "hash": meta.config_hash})
            w.write_metadata("versions", {str(k): str(v) for k, v in meta.versions.items()})
            w.write_metadata(
                "run",
                {
                    "n_followers": str(n),
                    "order": str(meta.order),
                    "weight_names": json.dumps(list(meta.weight_names)),
                    "control_dt": repr(float(meta.control_dt)),
                    "duration": repr(float(meta.duration)),
                    "joint_type": meta.joint_type,
                    "adjacency": json.dumps(np.asarray(meta.adjacency, dtype=float).tolist()),
                    "pinning": json.dumps(np.asarray(meta.pinning, dtype=float).tolist()),
                },
            )
            w.write_metadata(
                "recording",
                {
                    "contract": CONTRACT_VERSION,
                    "record_every": str(self._every),
                    "recorded_dt": repr(float(meta.control_dt) * self._every),
                    "non_finite": NON_FINITE_RULE,
                    "frames": "world > follower<i>/pivot > follower<i>/joint (y_i), follower<i>/target (y_r); "
                    "world > geom/<name>",
                },
            )
            w.flush()  # header, schemas, channels and metadata reach the disk before the first step
        self._meta = meta
        self._u_before = np.zeros(n)
        self._zero = np.zeros(n)  # a disturbance kind missing from StepRecord.disturbance
        self._weight_keys = tuple(meta.weight_names)

    def record(self, rec: StepRecord) -> None:
        """Record one control period: its events always, the rest when it is every K-th period."""
        meta = self._meta
        if not self._opened or meta is None or self._closed:
            raise RuntimeError(f"McapRecorder.record() on a recorder that is not open ({self.path})")
        n = meta.n_followers
        obs, out = rec.obs, rec.out
        write = self.n_records % self._every == 0
        self.n_records += 1
        triggered = np.asarray(out.triggered, dtype=bool).reshape(n)
        if not write:
            if triggered.any():
                self._events(rec, triggered)
            np.copyto(self._u_before, out.u)
            return
        zero = self._zero
        z = np.asarray(out.z, dtype=float).reshape(n, -1)
        parts = (
            obs.y,
            obs.y_dot,
            *z.T,
            out.u_star,
            out.kappa,
            out.u,
            out.u_f,
            out.torque,
            rec.applied,
            *(out.weights[name] for name in meta.weight_names),
            *(rec.disturbance.get(k, zero) for k in DISTURBANCE_KEYS),
            self._u_before,
        )
        flat = np.concatenate(parts, dtype=float, casting="unsafe")  # 2× cheaper than vstack
        if flat.size != len(parts) * n:  # some part is not (N,): let vstack say which
            flat = np.vstack(parts).astype(float, copy=False).ravel()
        self._write_period(rec, flat.reshape(len(parts), n), z.shape[1], triggered)
        np.copyto(self._u_before, out.u)  # the held u after this period is the next period's u_before

    def _events(self, rec: StepRecord, triggered: np.ndarray) -> None:
        """The ``/events`` messages of a period that is not written (decimation keeps every event)."""
        t = float(rec.t)
        ns = to_ns(t)
        kappa = np.asarray(rec.out.kappa, dtype=float)
        modes = np.asarray(rec.out.mode).astype(int)
        log = self._ch_events.log
        for i in np.flatnonzero(triggered).tolist():
            k, ub = float(kappa[i]), float(self._u_before[i])
            event = {"t": t, "follower": i + 1, "mode": MODE_NAMES[modes[i]], "kappa": k, "u_before": ub, "pi": k - ub}
            if math.isfinite(k) and math.isfinite(ub):
                log((_EVENT_T % (t, i + 1, MODE_NAMES[modes[i]], k, ub, k - ub)).encode(), log_time=ns)
            else:
                log(_finite_only(event), log_time=ns)

    def _write_period(self, rec: StepRecord, block: np.ndarray, n_z: int, triggered_arr: np.ndarray) -> None:
        """N states, N weights, N disturbances, the leader, the events, the frames (file order)."""
        meta = self._meta
        assert meta is not None and self._scene is not None
        n = meta.n_followers
        out, obs = rec.out, rec.obs
        t, y_r, y_r_dot = float(rec.t), float(obs.y_r), float(obs.y_r_dot)
        ns = to_ns(t)
        n_w = len(self._weight_keys)
        finite = bool(np.isfinite(block).all()) and math.isfinite(t + y_r + y_r_dot)
        rows = block.T.tolist()  # per follower: Python floats
        saturated = np.asarray(rec.saturated, dtype=bool).reshape(n).tolist()
        triggered = triggered_arr.tolist()
        modes = [MODE_NAMES[m] for m in np.asarray(out.mode).astype(int).reshape(n).tolist()]
        o_st = 2 + n_z  # u_star, kappa, u, u_f, torque, applied at o_st .. o_st + 5
        o_w = o_st + 6  # weights at o_w .. o_w + n_w - 1, disturbances next, u_before last
        o_d = o_w + n_w
        datas: list[bytes]
        if finite:  # fast path: one %-template per period, byte-identical to compact json.dumps
            template = self._period_t.get(n_z)
            if template is None:
                template = self._period_t[n_z] = _period_template(n, n_z, self._weight_keys)
            ts, yrs = repr(t), repr(y_r)
            args: list[Any] = []
            add = args.extend
            for i in range(n):
                row = rows[i]
                add((ts, row[0], row[1], yrs))
                add(row[2:o_w])
                add((_BOOL[saturated[i]], _BOOL[triggered[i]], modes[i], ts))
                add(row[o_w:o_d])
                args.append(ts)
                add(row[o_d : o_d + 3])
            add((ts, y_r, y_r_dot))
            datas = (template % tuple(args)).encode().split(b"\n")
        else:  # a non-finite value somewhere: dicts through json, non-finite numbers omitted
            datas = []
            put = datas.append
            for i in range(n):
                row = rows[i]
                put(
                    _finite_only(
                        {
                            "t": t,
                            "y": row[0],
                            "y_dot": row[1],
                            "y_ref": y_r,
                            "z": row[2:o_st],
                            "u_star": row[o_st],
                            "kappa": row[o_st + 1],
                            "u": row[o_st + 2],
                            "u_f": row[o_st + 3],
                            "torque": row[o_st + 4],
                            "applied": row[o_st + 5],
                            "saturated": saturated[i],
                            "triggered": triggered[i],
                            "mode": modes[i],
                        }
                    )
                )
                put(_finite_only({"t": t, **dict(zip(self._weight_keys, row[o_w:o_d]))}))
                put(_finite_only({"t": t, **dict(zip(DISTURBANCE_KEYS, row[o_d : o_d + 3]))}))
            put(_finite_only({"t": t, "y_r": y_r, "y_r_dot": y_r_dot}))
        for log, data in zip(self._period_logs, datas):
            log(data, log_time=ns)
        if True in triggered:
            self._events(rec, triggered_arr)
        scene = self._scene
        self._ch_tf.log(
            scene.transforms(ns, np.asarray(obs.y, dtype=float), y_r, rec.geom_xpos, rec.geom_xmat), log_time=ns
        )
        if self.n_written == 0:
            self._ch_scene.log(scene.scene(ns), log_time=ns)
        self.n_written += 1

    def flush(self) -> None:
        """Finish the chunk in progress and flush the file (what is flushed survives SIGKILL)."""
        if self._opened and not self._closed and self._writer is not None:
            self._writer.flush()

    def _close_writer(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def close(self, summary: dict | None = None) -> None:
        """Write the ``summary`` metadata (if given) and finish the file (summary, footer). Idempotent."""
        if self._closed:
            return
        self._closed = True
        if not self._opened:
            return
        error: BaseException | None = None
        try:
            if summary is not None and self._writer is not None:
                self._writer.write_metadata("summary", {"json": json.dumps(jsonable(summary), allow_nan=False)})
        except BaseException as e:  # noqa: BLE001 - finish the file first, raise below
            error = e
        self._close_writer()
        if error is not None:
            raise error

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def read_mcap_recovering(path: Path) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Yield ``(topic, log_time_ns, message)`` of the JSON topics of a possibly truncated ``run.mcap``.

    Reads front to back with :class:`mcap.reader.NonSeekingReader` (no footer/summary needed) and
    stops quietly at the first incomplete record, so a file left by a killed run gives back every
    chunk that was completely written. The protobuf topics (``/tf``, ``/scene``) are skipped.
    """
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, record_size_limit=None)
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                if channel.message_encoding == "json":
                    yield channel.topic, message.log_time, json.loads(message.data)
        except (McapError, EOFError, ValueError, OverflowError):  # the cut: a record that is not complete
            return
