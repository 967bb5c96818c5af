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

import dataclasses
import fcntl
import json
import math
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time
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
from .errors import EtcError
from .records import RunMeta, StepRecord, jsonable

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


def _row_parts(n_z: int, n_w: int) -> int:
    """Rows of the per-period (parts, N) block: y, y_dot, z_1..z_n_z, u_star, kappa, u, u_f, torque,
    applied, the weights, the three disturbances, u_before."""
    return 2 + n_z + 6 + n_w + len(DISTURBANCE_KEYS) + 1


class _Encoder:
    """The one MCAP encoder: opens the file, writes header/schemas/channels/metadata and turns packed
    period rows into messages. Used in process (``background=False`` or as a fallback) and by the
    writer process (:func:`_child_main`).

    A packed row (float64) is ``[t, y_r, y_r_dot, block (parts × N, row-major), saturated (N),
    triggered (N), mode (N)]``: exact float64 copies, so the JSON is byte-identical wherever the
    row is encoded.
    """

    def __init__(self, path: Path, meta: RunMeta, chunk_size: int) -> None:
        self._file: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in close()
        try:
            self.writer = self._start(meta, chunk_size)
        except BaseException:
            self._file.close()
            raise
        self._meta = meta
        self._period_t: dict[int, str] = {}  # period template per number of z columns
        self.n_records = 0

    def _start(self, meta: RunMeta, chunk_size: int) -> _PeriodWriter:
        """Header, schemas, channels and metadata records, flushed to the file."""
        n = meta.n_followers
        w = _PeriodWriter(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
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
        self._weight_keys = tuple(meta.weight_names)
        w.flush()  # header, schemas, channels and metadata reach the disk before the first step
        return w

    def write_block(self, n_z: int, rows: np.ndarray) -> None:
        """:meth:`write_period` for each row of a (count, width) block."""
        for row in rows:
            self.write_period(row, n_z)

    def write_period(self, packed: np.ndarray, n_z: int) -> None:
        """Write one control period: N states, N weights, N disturbances, the leader and events."""
        w, meta = self.writer, self._meta
        n = meta.n_followers
        n_w = len(meta.weight_names)
        n_parts = _row_parts(n_z, n_w)
        end = 3 + n_parts * n
        t, y_r, y_r_dot = packed[:3].tolist()
        ns = to_ns(t)
        seq = self.n_records
        block = packed[3:end].reshape(n_parts, n)
        finite = bool(np.isfinite(block).all()) and math.isfinite(t + y_r + y_r_dot)
        rows = block.T.tolist()  # per follower: Python floats
        flags = packed[end:end + 3 * n].reshape(3, n)
        saturated = (flags[0] != 0).tolist()
        triggered = (flags[1] != 0).tolist()
        modes = [MODE_NAMES[m] for m in flags[2].astype(int).tolist()]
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
        self.n_records += 1

    def flush(self) -> None:
        self.writer.flush()

    def close(self, summary_json: str | None) -> None:
        """Write the ``summary`` metadata (JSON text, if given), ``finish()`` the file, close it."""
        try:
            try:
                if summary_json is not None:
                    self.writer.add_metadata("summary", {"json": summary_json})
            finally:
                self.writer.finish()
        finally:
            self._file.close()


class McapWriterError(EtcError):
    """The background MCAP writer process died or stopped answering."""


#: Periods per block sent to the writer process.
BLOCK_PERIODS = 128
#: Bytes asked for the pipe to the writer process (a 15 s paper run is ~0.8 MB): the loop never
#: waits for the child while it starts.
PIPE_SIZE = 1 << 20
_F_SETPIPE_SZ = 1031
_FRAME = struct.Struct("<cI")  # tag, payload length
_BLOCK_HEAD = struct.Struct("<II")  # n_z, row width
#: Seconds to wait for the writer process's answer (it is alive and busy, or it is dead).
CHILD_TIMEOUT = 300.0
_CHILD_CODE = (
    "import signal as s\n"
    "s.signal(s.SIGINT, s.SIG_IGN); s.signal(s.SIGTERM, s.SIG_IGN)\n"
    "s.pthread_sigmask(s.SIG_UNBLOCK, {s.SIGINT, s.SIGTERM})\n"
    "import sys; sys.path.insert(0, %r)\n"
    "from etc_mujoco.recording_mcap import _child_main; sys.exit(_child_main())\n"
)


class McapRecorder:
    """Writes ``run.mcap``: follower states, weights, leader, events and disturbances.

    Use as a context manager; :meth:`close` is idempotent and always calls the writer's
    ``finish()``, so the file ends with a valid summary even after an exception.

    With ``background=True`` (default) :meth:`record` only copies the period's numbers into a
    block; full blocks go through a pipe to a writer *process* that encodes and writes them with
    the same :class:`_Encoder` (byte-identical file), on the other core. The child ignores
    SIGINT/SIGTERM (the parent handles them and closes the recorder) and finishes the file when the
    pipe closes, so even a SIGKILLed parent leaves a finished file with every block it sent. If
    the child cannot be started, the recorder silently writes in process; a child that dies later
    raises :class:`McapWriterError` at the next record/flush/close.

    Args:
        path: output file, typically ``run_dir / "run.mcap"``.
        chunk_size: uncompressed bytes per chunk (small chunks lose less on a crash).
        background: encode and write in a child process.
    """

    def __init__(self, path: Path, chunk_size: int = CHUNK_SIZE, background: bool = True) -> None:
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.background = bool(background)
        self._enc: _Encoder | None = None
        self._proc: subprocess.Popen | None = None
        self._fd = -1  # write end of the pipe to the child
        self._reply = -1  # read end of the child's answers
        self._ready = False  # the child opened the file; until then blocks are kept for a fallback
        self._kept: list[tuple[int, np.ndarray]] = []
        self._buf = np.zeros((0, 0))
        self._count = 0
        self._buf_nz = -1
        self._opened = False
        self._closed = False
        self._meta: RunMeta | None = None
        self._u_before: np.ndarray | None = None
        self._zero = np.zeros(0)
        self.n_records = 0

    @property
    def _writer(self) -> _PeriodWriter | None:
        """The in-process writer (``None`` while a writer process does the work)."""
        return self._enc.writer if self._enc is not None else None

    @property
    def in_background(self) -> bool:
        """A writer process is encoding and writing the file."""
        return self._proc is not None

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self, run_dir: Path, meta: RunMeta) -> None:
        """Create the file, write schemas, channels and the ``config``/``versions``/``run`` metadata.

        ``run_dir`` is accepted for the common :class:`~etc_mujoco.recording.Recorder` interface;
        the file goes to :attr:`path`.
        """
        if self._opened:
            raise RuntimeError(f"McapRecorder for {self.path} is already open")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        n = meta.n_followers
        if self.background:
            open(self.path, "wb").close()  # an unwritable path fails here, as in process
            self._spawn(meta)
        if self._proc is None:
            self._enc = _Encoder(self.path, meta, self.chunk_size)
        self._meta = meta
        self._u_before = np.zeros(n)
        self._zero = np.zeros(n)  # a disturbance kind missing from StepRecord.disturbance
        self._opened = True

    def _spawn(self, meta: RunMeta) -> None:
        """Start the writer process and send it the path and metadata; on failure leave no child."""
        root = str(Path(__file__).resolve().parents[1])
        sigs = {signal.SIGINT, signal.SIGTERM}
        try:
            old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)  # inherited: the child starts immune
            try:
                proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE % root], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, bufsize=0, close_fds=True)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
        except (OSError, ValueError):
            return
        assert proc.stdin is not None and proc.stdout is not None
        self._proc, self._fd, self._reply = proc, proc.stdin.fileno(), proc.stdout.fileno()
        try:
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, PIPE_SIZE)
        except OSError:
            pass
        light = dataclasses.replace(meta, geoms=(), extra={})  # only what the file needs
        try:
            self._send(b"O", pickle.dumps((str(self.path), self.chunk_size, light), protocol=5))
        except McapWriterError:
            self._fallback()

    def _fallback(self) -> None:
        """The child died before it opened the file: write in process, replaying what was sent."""
        self._drop_child()
        assert self._meta is not None or self._enc is None
        meta = self._meta
        if meta is None:  # still inside open(): nothing was recorded yet
            return
        self._enc = _Encoder(self.path, meta, self.chunk_size)
        for n_z, rows in self._kept:
            self._enc.write_block(n_z, rows)
        self._kept.clear()

    def _drop_child(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for f in (proc.stdin, proc.stdout):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass
        if proc.poll() is None:
            try:
                proc.wait(timeout=CHILD_TIMEOUT)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def _died(self, what: str) -> McapWriterError:
        proc = self._proc
        rc = proc.poll() if proc is not None else None
        text = ""
        try:
            while select.select([self._reply], [], [], 0)[0]:
                tag, payload = self._read_frame()
                if tag == b"E":
                    text = ": " + payload.decode(errors="replace").strip().splitlines()[-1]
        except (OSError, McapWriterError, ValueError):
            pass
        return McapWriterError(f"the MCAP writer process for {self.path} died ({what}, exit code {rc}){text}; "
                               "the file is not finished")

    def _send(self, tag: bytes, payload: bytes | memoryview) -> None:
        view = memoryview(b"".join((_FRAME.pack(tag, len(payload)), payload)))
        try:
            while view:
                view = view[os.write(self._fd, view):]
        except (BrokenPipeError, OSError):
            raise McapWriterError(f"the MCAP writer process for {self.path} is gone") from None

    def _read_frame(self) -> tuple[bytes, bytes]:
        def read(k: int) -> bytes:
            out = b""
            while len(out) < k:
                chunk = os.read(self._reply, k - len(out))
                if not chunk:
                    raise McapWriterError("EOF")
                out += chunk
            return out

        tag, size = _FRAME.unpack(read(_FRAME.size))
        return tag, read(size) if size else b""

    def _wait(self, want: bytes, what: str) -> None:
        """Wait for the child's ``want`` answer (``R`` also counts first); raise if it died."""
        deadline = time.monotonic() + CHILD_TIMEOUT
        while True:
            if select.select([self._reply], [], [], 0.5)[0]:
                try:
                    tag, _ = self._read_frame()
                except McapWriterError:
                    raise self._died(what) from None
                if tag == b"R":
                    self._ready = True
                    self._kept.clear()
                    if want == b"R":
                        return
                elif tag == want:
                    return
                elif tag == b"E":
                    raise self._died(what)
            elif self._proc is not None and self._proc.poll() is not None:
                raise self._died(what)
            if time.monotonic() > deadline:
                raise McapWriterError(f"the MCAP writer process for {self.path} did not answer in "
                                      f"{CHILD_TIMEOUT:.0f} s ({what})")

    def _poll_ready(self) -> None:
        """Non-blocking: note the child's ``R`` (file open) once it arrives."""
        if not self._ready and select.select([self._reply], [], [], 0)[0]:
            self._wait(b"R", "record")

    def _ensure_ready(self, what: str) -> bool:
        """Before a flush/close: wait until the child opened the file; fall back if it died first.
        True when the child does the work."""
        if self._proc is None:
            return False
        if not self._ready:
            try:
                self._wait(b"R", what)
            except McapWriterError:
                self._fallback()
                return False
        return True

    def _send_block(self) -> None:
        """Send the buffered periods to the child (kept until it is ready, for a fallback)."""
        count, self._count = self._count, 0
        if not count:
            return
        rows = self._buf[:count]
        if self._proc is not None:
            try:
                self._poll_ready()
                self._send(b"B", _BLOCK_HEAD.pack(self._buf_nz, rows.shape[1]) + rows.tobytes())
            except McapWriterError:
                if self._ready:
                    raise self._died("record") from None
                self._fallback()
            else:
                if not self._ready:
                    self._kept.append((self._buf_nz, rows.copy()))
                return
        assert self._enc is not None
        self._enc.write_block(self._buf_nz, rows)

    def record(self, rec: StepRecord) -> None:
        """Record one control period (encoded in process, or buffered for the writer process)."""
        meta, u_before = self._meta, self._u_before
        if not self._opened or meta is None or u_before is None or self._closed:
            raise RuntimeError(f"McapRecorder.record() on a recorder that is not open ({self.path})")
        n = meta.n_followers
        obs, out = rec.obs, rec.out
        zero = self._zero
        z = np.asarray(out.z, dtype=float).reshape(n, -1)
        n_z = z.shape[1]
        # one (parts, N) block in template order
        parts = (obs.y, obs.y_dot, *z.T, out.u_star, out.kappa, out.u, out.u_f, out.torque, rec.applied,
                 *(out.weights[name] for name in meta.weight_names),
                 *(rec.disturbance.get(k, zero) for k in DISTURBANCE_KEYS),
                 u_before)
        flat = np.concatenate(parts, dtype=float, casting="unsafe")  # 2× cheaper than vstack
        if flat.size != len(parts) * n:  # some part is not (N,): let vstack say which
            flat = np.vstack(parts).astype(float, copy=False).ravel()
        if n_z != self._buf_nz:  # first period, or the number of z columns changed
            self._send_block()
            width = 3 + flat.size + 3 * n
            self._buf = np.zeros((BLOCK_PERIODS if self._proc is not None else 1, width))
            self._buf_nz = n_z
        row = self._buf[self._count]
        row[0], row[1], row[2] = float(rec.t), float(obs.y_r), float(obs.y_r_dot)
        end = 3 + flat.size
        row[3:end] = flat
        row[end:end + n] = rec.saturated
        row[end + n:end + 2 * n] = out.triggered
        row[end + 2 * n:] = out.mode
        self._count += 1
        if self._proc is None:  # in process: encode now
            self._count = 0
            assert self._enc is not None
            self._enc.write_period(row, n_z)
        elif self._count == len(self._buf):
            self._send_block()
        np.copyto(u_before, out.u)  # the held u after this period is the next period's u_before
        self.n_records += 1

    def flush(self) -> None:
        """Close the chunk in progress and push everything to the OS (survives SIGKILL).
        In background, waits until the writer process has written everything sent."""
        if not self._opened or self._closed:
            return
        self._send_block()
        if self._ensure_ready("flush"):
            try:
                self._send(b"F", b"")
            except McapWriterError:
                raise self._died("flush") from None
            self._wait(b"F", "flush")
        elif self._enc is not None:
            self._enc.flush()

    def close(self, summary: dict | None = None) -> None:
        """Write the ``summary`` metadata (if given), ``finish()`` the file and close it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if not self._opened:
            return
        summary_json: str | None = None
        error: BaseException | None = None
        try:
            if summary is not None:
                summary_json = json.dumps(jsonable(summary), allow_nan=False)
        except BaseException as e:  # noqa: BLE001 - finish the file first, raise below
            error = e
        try:
            self._send_block()
            if self._ensure_ready("close"):
                payload = b"" if summary_json is None else b"\x01" + summary_json.encode()
                try:
                    self._send(b"C", payload)
                except McapWriterError:
                    raise self._died("close") from None
                self._wait(b"C", "close")
            elif self._enc is not None:
                enc, self._enc = self._enc, None
                enc.close(summary_json)
        finally:
            self._drop_child()
        if error is not None:
            raise error

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _child_main() -> int:
    """The writer process: frames on stdin (``O`` open, ``B`` block, ``F`` flush, ``C`` close),
    answers on the original stdout. EOF (the parent died) finishes the file with what arrived."""
    import traceback

    reply = os.dup(1)
    os.dup2(2, 1)  # nothing but answers on the reply pipe
    src = sys.stdin.buffer
    enc: _Encoder | None = None

    def answer(tag: bytes, payload: bytes = b"") -> None:
        try:
            os.write(reply, _FRAME.pack(tag, len(payload)) + payload)
        except OSError:
            pass  # the parent is gone: keep writing the file

    try:
        while True:
            head = src.read(_FRAME.size)
            if len(head) < _FRAME.size:
                break  # EOF: the parent closed the pipe or died
            tag, size = _FRAME.unpack(head)
            payload = src.read(size) if size else b""
            if len(payload) < size:
                break
            if tag == b"B":
                assert enc is not None
                n_z, width = _BLOCK_HEAD.unpack_from(payload)
                rows = np.frombuffer(payload, dtype=np.float64, offset=_BLOCK_HEAD.size).reshape(-1, width)
                enc.write_block(n_z, rows)
            elif tag == b"O":
                path, chunk_size, meta = pickle.loads(payload)
                enc = _Encoder(Path(path), meta, chunk_size)
                answer(b"R")
            elif tag == b"F":
                assert enc is not None
                enc.flush()
                answer(b"F")
            elif tag == b"C":
                assert enc is not None
                e, enc = enc, None
                e.close(payload[1:].decode() if payload else None)
                answer(b"C")
                return 0
    except BaseException:  # noqa: BLE001 - report, then still try to finish the file
        answer(b"E", traceback.format_exc().encode())
        if enc is not None:
            try:
                enc.close(None)
            except BaseException:  # noqa: BLE001
                pass
        return 1
    if enc is not None:
        enc.close(None)
    return 0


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
