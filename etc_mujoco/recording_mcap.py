"""MCAP recorder: one ``run.mcap`` per run, JSON messages on JSON-Schema channels, zstd chunks.

The topics, their schemas and the metadata records are a public contract (see
``docs/recordings.md``); keep the names stable.

=========================  ==============================  =====================================
topic                      schema                          one message
=========================  ==============================  =====================================
``/follower/<i>/state``    ``etc_mujoco.FollowerState``    per control period and follower
``/follower/<i>/weights``  ``etc_mujoco.FollowerWeights``  per control period and follower
``/leader``                ``etc_mujoco.Leader``           per control period
``/events``                ``etc_mujoco.Event``            per trigger (any follower)
``/disturbance/<i>``       ``etc_mujoco.Disturbance``      per control period and follower
=========================  ==============================  =====================================

``i`` is 1-based. ``log_time = publish_time = round(t · 1e9)``: integer nanoseconds of *simulation*
time. Non-finite floats (a diverging run) are written as JSON ``null`` — the schemas allow it.

Crash safety: chunks are kept small (:data:`CHUNK_SIZE`) and :meth:`McapRecorder.flush` closes the
chunk in progress and flushes the file, so a process killed with SIGKILL leaves every completed
chunk readable by a non-seeking reader (:func:`read_mcap_recovering`).
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterator
from itertools import chain
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from .control.base import MODE_NAMES
from .records import RunMeta, StepRecord

#: Uncompressed bytes after which the mcap writer closes a chunk (~40 periods of 3 followers).
CHUNK_SIZE = 128 * 1024
#: The MCAP profile: none of the registered ones (ros1/ros2) fits JSON-Schema channels.
PROFILE = ""

_JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_NUM: dict[str, Any] = {"type": ["number", "null"]}  # null only when the value was non-finite


def _num(description: str) -> dict[str, Any]:
    return {**_NUM, "description": description}


def _object_schema(title: str, description: str, properties: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A closed JSON Schema object in which every property is required."""
    return {
        "$schema": _JSON_SCHEMA,
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": list(properties),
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
                "description": "backstepping errors z_{i,1..n}",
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
    state = _template({"t": PRE, "y": 0.0, "y_dot": 0.0, "y_ref": PRE, "z": [0.0] * order, "u_star": 0.0,
                       "kappa": 0.0, "u": 0.0, "u_f": 0.0, "torque": 0.0, "applied": 0.0, "saturated": PRE,
                       "triggered": PRE, "mode": ""})
    weights = _template({"t": PRE, **{k: 0.0 for k in weight_names}})
    dist = _template({"t": PRE, **{k: 0.0 for k in DISTURBANCE_KEYS}})
    leader = _template({"t": PRE, "y_r": 0.0, "y_r_dot": 0.0})
    return "\n".join([*(f"{state}\n{weights}\n{dist}" for _ in range(n)), leader])


def to_ns(t: float) -> int:
    """Simulation time [s] → integer nanoseconds, ``round(t · 1e9)``."""
    return round(t * 1e9)


def _finite_or_none(x: Any) -> Any:
    """Replace non-finite floats (recursively in lists) by ``None`` so the JSON stays valid."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    return x


_encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def _dumps(obj: dict[str, Any], finite: bool) -> bytes:
    """Compact JSON; with ``finite=False`` non-finite floats become ``null`` first."""
    if not finite:
        obj = {k: _finite_or_none(v) for k, v in obj.items()}
    return _encode(obj).encode()


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode 0x05, record length, channel, sequence, log/publish time
_MESSAGE_OPCODE = 0x05
_MESSAGE_INDEX_OPCODE = 0x07
_MESSAGE_FIXED = 2 + 4 + 8 + 8  # record bytes before the data
_HEAD_SIZE = _MESSAGE_HEAD.size  # 31: opcode + length + the fixed fields


class _MessageIndex(MessageIndex):
    """``MessageIndex`` whose ``write`` packs the record in one ``struct.pack`` (same bytes):
    the library writes two ``write8`` calls per message at every chunk end."""

    def write(self, stream: Any) -> None:
        k = len(self.records)
        stream.write(struct.pack(f"<BQHI{2 * k}Q", _MESSAGE_INDEX_OPCODE, 2 + 4 + 16 * k, self.channel_id,
                                 16 * k, *chain.from_iterable(self.records)))


class _PeriodWriter(Writer):
    """``mcap.writer.Writer`` plus :meth:`add_messages`: one call for all messages of a period.

    ``Writer.add_message`` costs ~4 µs per message in pure Python (a ``Message`` dataclass, five
    ``struct.pack`` + ``BytesIO.write`` calls, a seek back to patch the length, the statistics).
    :meth:`add_messages` writes the *same bytes* — one ``struct.pack`` for the 31-byte record head
    and one buffer write per period — and updates the same chunk builder, message indexes and
    statistics, finalizing the chunk after a message exactly where ``add_message`` would (when
    the chunk exceeds ``chunk_size``), so the file is byte-identical to one written message by
    message (tested). It relies on the private state of mcap 1.6's Writer (pinned in
    pyproject.toml); if that is absent it falls back to ``add_message``.
    """

    def __init__(self, output: IO[bytes], chunk_size: int, compression: CompressionType) -> None:
        super().__init__(output, chunk_size=chunk_size, compression=compression)
        self._limit = chunk_size
        cb = getattr(self, "_Writer__chunk_builder", None)
        stats = getattr(self, "_Writer__statistics", None)
        finalize = getattr(self, "_Writer__finalize_chunk", None)
        ok = (cb is not None and stats is not None and finalize is not None
              and hasattr(getattr(cb, "record_writer", None), "_buffer")
              and all(hasattr(cb, a) for a in ("message_indices", "message_start_time", "message_end_time",
                                               "num_messages"))
              and all(hasattr(stats, a) for a in ("channel_message_counts", "message_count",
                                                  "message_start_time", "message_end_time")))
        self._fast = ok
        self._cb, self._stats, self._finalize = cb, stats, finalize

    def add_messages(self, channels: list[int], datas: list[bytes], log_time: int, sequence: int) -> None:
        """``add_message(ch, log_time, data, log_time, sequence)`` for each pair, in order."""
        if not self._fast:
            for ch, data in zip(channels, datas):
                self.add_message(ch, log_time, data, log_time, sequence)
            return
        cb, stats = self._cb, self._stats
        if stats.message_count == 0:
            stats.message_start_time = log_time
        else:
            stats.message_start_time = min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.message_count += len(datas)
        counts = stats.channel_message_counts
        for ch in channels:
            counts[ch] += 1
        pack, limit, head = _MESSAGE_HEAD.pack, self._limit, _HEAD_SIZE
        buf = cb.record_writer._buffer
        pos = buf.tell()
        parts: list[bytes] = []
        put = parts.append
        indices = cb.message_indices
        in_chunk = 0  # messages added to the current chunk by this call
        for ch, data in zip(channels, datas):
            index = indices.get(ch)
            if index is None:
                index = indices[ch] = _MessageIndex(channel_id=ch, records=[])
            index.records.append((log_time, pos))
            size = len(data)
            put(pack(_MESSAGE_OPCODE, _MESSAGE_FIXED + size, ch, sequence, log_time, log_time))
            put(data)
            pos += head + size
            in_chunk += 1
            if pos > limit:  # where add_message would finalize the chunk
                self._chunk_times(in_chunk, log_time)
                buf.write(b"".join(parts))
                parts.clear()
                in_chunk = 0
                self._finalize()
                buf = cb.record_writer._buffer
                pos = buf.tell()
        if in_chunk:
            self._chunk_times(in_chunk, log_time)
            buf.write(b"".join(parts))

    def _chunk_times(self, count: int, log_time: int) -> None:
        """The chunk builder's message count and time range after ``count`` more messages."""
        cb = self._cb
        if cb.num_messages == 0:
            cb.message_start_time = log_time
        else:
            cb.message_start_time = min(cb.message_start_time, log_time)
        cb.message_end_time = max(cb.message_end_time, log_time)
        cb.num_messages += count


class McapRecorder:
    """Writes ``run.mcap``: follower states, weights, leader, events and disturbances.

    Use as a context manager; :meth:`close` is idempotent and always calls the writer's
    ``finish()``, so the file ends with a valid summary even after an exception.

    Args:
        path: output file, typically ``run_dir / "run.mcap"``.
        chunk_size: uncompressed bytes per chunk (small chunks lose less on a crash).
    """

    def __init__(self, path: Path, chunk_size: int = CHUNK_SIZE) -> None:
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self._file: IO[bytes] | None = None
        self._writer: _PeriodWriter | None = None
        self._closed = False
        self._meta: RunMeta | None = None
        self._ch_state: list[int] = []
        self._ch_weights: list[int] = []
        self._ch_dist: list[int] = []
        self._ch_leader = -1
        self._ch_events = -1
        self._period_channels: list[int] = []
        self._u_before: np.ndarray | None = None
        self._zero = np.zeros(0)
        self._weight_keys: tuple[str, ...] = ()
        self._period_t: dict[int, str] = {}  # period template per number of z columns
        self.n_records = 0

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self, run_dir: Path, meta: RunMeta) -> None:
        """Create the file, write schemas, channels and the ``config``/``versions``/``run`` metadata.

        ``run_dir`` is accepted for the common :class:`~etc_mujoco.recording.Recorder` interface;
        the file goes to :attr:`path`.
        """
        if self._writer is not None:
            raise RuntimeError(f"McapRecorder for {self.path} is already open")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._meta = meta
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        try:
            self._writer = self._start(meta)
        except BaseException:
            self._file.close()
            self._file = None
            raise

    def _start(self, meta: RunMeta) -> _PeriodWriter:
        """Header, schemas, channels and metadata records, flushed to the file."""
        assert self._file is not None
        n = meta.n_followers
        w = _PeriodWriter(self._file, chunk_size=self.chunk_size, compression=CompressionType.ZSTD)
        w.start(profile=PROFILE, library="etc-mujoco")

        def schema(s: dict[str, Any]) -> int:
            return w.register_schema(name=s["title"], encoding="jsonschema", data=json.dumps(s).encode())

        sid_state = schema(state_schema(meta.order))
        sid_weights = schema(weights_schema(tuple(meta.weight_names)))
        sid_leader = schema(LEADER_SCHEMA)
        sid_event = schema(EVENT_SCHEMA)
        sid_dist = schema(DISTURBANCE_SCHEMA)

        def channel(topic: str, sid: int) -> int:
            return w.register_channel(topic=topic, message_encoding="json", schema_id=sid)

        self._ch_state = [channel(f"/follower/{i}/state", sid_state) for i in range(1, n + 1)]
        self._ch_weights = [channel(f"/follower/{i}/weights", sid_weights) for i in range(1, n + 1)]
        self._ch_leader = channel("/leader", sid_leader)
        self._ch_events = channel("/events", sid_event)
        self._ch_dist = [channel(f"/disturbance/{i}", sid_dist) for i in range(1, n + 1)]
        self._period_channels = [ch for i in range(n) for ch in
                                 (self._ch_state[i], self._ch_weights[i], self._ch_dist[i])]
        self._period_channels.append(self._ch_leader)

        w.add_metadata("config", {"toml": meta.config_toml, "hash": meta.config_hash})
        w.add_metadata("versions", {str(k): str(v) for k, v in meta.versions.items()})
        w.add_metadata(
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
        self._u_before = np.zeros(n)
        self._zero = np.zeros(n)  # a disturbance kind missing from StepRecord.disturbance
        self._weight_keys = tuple(meta.weight_names)
        w.flush()  # header, schemas, channels and metadata reach the disk before the first step
        return w

    def record(self, rec: StepRecord) -> None:
        """Write one control period: N states, N weights, N disturbances, the leader and events."""
        w, meta, u_before = self._writer, self._meta, self._u_before
        if w is None or meta is None or u_before is None or self._closed:
            raise RuntimeError(f"McapRecorder.record() on a recorder that is not open ({self.path})")
        n = meta.n_followers
        obs, out = rec.obs, rec.out
        t = float(rec.t)
        y_r, y_r_dot = float(obs.y_r), float(obs.y_r_dot)
        ns = to_ns(t)
        seq = self.n_records
        zero = self._zero
        z = np.asarray(out.z, dtype=float).reshape(n, -1)
        n_z = z.shape[1]
        # one (rows, N) block in template order: a single finiteness test and a single .tolist()
        parts = (obs.y, obs.y_dot, *z.T, out.u_star, out.kappa, out.u, out.u_f, out.torque, rec.applied,
                 *(out.weights[name] for name in meta.weight_names),
                 *(rec.disturbance.get(k, zero) for k in DISTURBANCE_KEYS),
                 u_before)
        flat = np.concatenate(parts, dtype=float, casting="unsafe")  # 2× cheaper than vstack
        if flat.size != len(parts) * n:  # some part is not (N,): let vstack say which
            flat = np.vstack(parts).astype(float, copy=False)
        block = flat.reshape(len(parts), n)
        finite = bool(np.isfinite(block).all()) and math.isfinite(t + y_r + y_r_dot)
        rows = block.T.tolist()  # per follower: Python floats
        saturated = np.asarray(rec.saturated, dtype=bool).tolist()
        triggered = np.asarray(out.triggered, dtype=bool).tolist()
        modes = [MODE_NAMES[m] for m in np.asarray(out.mode).tolist()]
        n_w = len(meta.weight_names)
        w_keys, d_keys = self._weight_keys, DISTURBANCE_KEYS
        o_st = 2 + n_z  # u_star, kappa, u, u_f, torque, applied at o_st .. o_st + 5
        o_w = o_st + 6  # weights at o_w .. o_w + n_w - 1, disturbances next, u_before last
        o_d = o_w + n_w
        # per follower state, weights, disturbance; then the leader; then the events (file order)
        datas: list[bytes] = []
        put = datas.append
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
                add(row[o_d:o_d + 3])
            add((ts, y_r, y_r_dot))
            datas.extend((template % tuple(args)).encode().split(b"\n"))
            channels = self._period_channels
            if True in triggered:
                channels = channels.copy()
                for i in range(n):
                    if triggered[i]:
                        kappa, ub = rows[i][o_st + 1], rows[i][-1]
                        put((_EVENT_T % (t, i + 1, modes[i], kappa, ub, kappa - ub)).encode())
                        channels.append(self._ch_events)
        else:  # a non-finite value somewhere: dicts through json, NaN/inf → null
            for i in range(n):
                row = rows[i]
                state = {
                    "t": t, "y": row[0], "y_dot": row[1], "y_ref": y_r, "z": row[2:o_st],
                    "u_star": row[o_st], "kappa": row[o_st + 1], "u": row[o_st + 2], "u_f": row[o_st + 3],
                    "torque": row[o_st + 4], "applied": row[o_st + 5], "saturated": saturated[i],
                    "triggered": triggered[i], "mode": modes[i],
                }
                put(_dumps(state, finite))
                wmsg = {"t": t}
                wmsg.update(zip(w_keys, row[o_w:o_d]))
                put(_dumps(wmsg, finite))
                dmsg = {"t": t}
                dmsg.update(zip(d_keys, row[o_d:o_d + 3]))
                put(_dumps(dmsg, finite))
            put(_dumps({"t": t, "y_r": y_r, "y_r_dot": y_r_dot}, finite))
            channels = self._period_channels.copy()
            for i in range(n):
                if triggered[i]:
                    kappa, ub = rows[i][o_st + 1], rows[i][-1]
                    event = {"t": t, "follower": i + 1, "mode": modes[i], "kappa": kappa, "u_before": ub,
                             "pi": kappa - ub}
                    put(_dumps(event, finite))
                    channels.append(self._ch_events)
        w.add_messages(channels, datas, ns, seq)
        np.copyto(u_before, out.u)  # the held u after this period is the next period's u_before
        self.n_records += 1
    def flush(self) -> None:
        """Close the chunk in progress and push everything to the OS (survives SIGKILL)."""
        if self._writer is not None and not self._closed:
            self._writer.flush()

    def close(self, summary: dict | None = None) -> None:
        """Write the ``summary`` metadata (if given), ``finish()`` the file and close it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        w, f = self._writer, self._file
        self._writer = self._file = None
        try:
            if w is not None:
                try:
                    if summary is not None:
                        w.add_metadata("summary", {"json": json.dumps(summary, default=_json_default)})
                finally:
                    w.finish()
        finally:
            if f is not None:
                f.close()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _json_default(o: Any) -> Any:
    """``json.dumps`` fallback for numpy values in summary dicts."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"summary value of type {type(o).__name__} is not JSON serializable: {o!r}")


def read_mcap_recovering(path: Path) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Yield ``(topic, log_time_ns, message)`` from a possibly truncated ``run.mcap``.

    Reads front to back with :class:`mcap.reader.NonSeekingReader` (no footer/summary needed) and
    stops quietly at the first incomplete record, so a file left by a killed run gives back every
    chunk that was completely written.
    """
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, record_size_limit=None)
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                yield channel.topic, message.log_time, json.loads(message.data)
        except (McapError, EOFError, ValueError):
            return
