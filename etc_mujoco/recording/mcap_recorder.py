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

Above :data:`PACK_ABOVE` followers the *packed* layout replaces the three per-follower topics by
``/followers/state``, ``/followers/weights`` and ``/followers/disturbance``: one message per
recorded period whose arrays hold every follower (element ``i - 1`` is follower ``i``).

``i`` is 1-based. ``log_time = publish_time = round(t · 1e9)``: integer nanoseconds of *simulation*
time. A period is *recorded* when its index is a multiple of ``RunMeta.record_every`` (K, default 1).
Every JSON field has one JSON type (what Foxglove's JSON-Schema parser accepts); a non-finite
number (a diverging run) is **omitted** and named in the message's ``non_finite`` list.

Writing goes through ``foxglove.open_mcap`` on a private :class:`foxglove.Context` (the Rust
``mcap`` writer of the ``foxglove-sdk`` package); the same context can feed a live Foxglove
WebSocket server (:mod:`etc_mujoco.recording.live.session`), which then sees exactly the file's messages.

Crash safety: the writer writes every completed chunk (:data:`CHUNK_SIZE`) to the file at once, and
:meth:`McapRecorder.flush` finishes the chunk in progress, so a process killed with SIGKILL leaves
every completed chunk readable by mcap's non-seeking reader (:func:`read_mcap_recovering`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader

from ..control.base import MODE_NAMES
from ..records import RunMeta, StepRecord
from ..runtime.rundir import jsonable
from .base import RecorderBase
from .foxglove_scene import LAYOUT_FILE, SCENE_TOPIC, TF_TOPIC, Scene3D, run_layout
from .lichtblick_layout import LICHTBLICK_LAYOUT_FILE, run_lichtblick_layout
from .mcap_encode import PackedEncoder, PeriodEncoder, event_message, leader_message, to_ns
from .mcap_schemas import (
    CONTRACT_VERSION,
    DISTURBANCE_KEYS,
    DISTURBANCE_SCHEMA,
    EVENT_SCHEMA,
    LEADER_SCHEMA,
    NON_FINITE_RULE,
    PACK_ABOVE,
    packed,
    packed_schema,
    packed_state_schema,
    state_schema,
    weights_schema,
)

if TYPE_CHECKING:
    from .live.foxglove_server import Latch

__all__ = [
    "CHUNK_SIZE",
    "CONTRACT_VERSION",
    "NON_FINITE_RULE",
    "PACK_ABOVE",
    "McapRecorder",
    "read_mcap_recovering",
    "state_schema",
    "to_ns",
    "weights_schema",
    "write_options",
]

#: Uncompressed bytes after which the writer closes a chunk.
CHUNK_SIZE = 128 * 1024
#: The MCAP profile: none of the registered ones (ros1/ros2) fits JSON-Schema channels.
PROFILE = ""
#: ``recording.frames`` metadata: the frame tree of ``/tf``.
FRAMES = "world > follower<i>/pivot > follower<i>/joint (y_i), follower<i>/target (y_r); world > geom/<name>"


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


class McapRecorder(RecorderBase):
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
        latch: the live server's :class:`~etc_mujoco.recording.live.foxglove_server.Latch` (a recorder
            without a file that feeds ``--live foxglove``): every log remembers its message, and
            each period first sends again what late subscribers missed.
    """

    def __init__(
        self,
        path: Path | None,
        chunk_size: int = CHUNK_SIZE,
        context: foxglove.Context | None = None,
        latch: Latch | None = None,
    ) -> None:
        super().__init__()
        self.path = Path(path) if path is not None else None
        self._latch = latch
        self.target = self.path
        self.chunk_size = int(chunk_size)
        self.context = context if context is not None else foxglove.Context()
        self._writer: Any = None
        self._meta: RunMeta | None = None
        self._u_before = np.zeros(0)
        self._zero = np.zeros(0)
        self._encoders: dict[int, PeriodEncoder | PackedEncoder] = {}  # per number of z columns
        self._scene: Scene3D | None = None
        self._packed = False
        self.n_written = 0  # periods written (every K-th)

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self, run_dir: Path, meta: RunMeta) -> None:
        """Open the file, create the channels (schemas and channels go to the file), write the
        ``config``/``versions``/``run``/``recording`` metadata, and write the run's Foxglove
        layouts (``foxglove-layout.json``, ``lichtblick-layout.json``: its N and weights) beside it.

        ``run_dir`` is accepted for the common :class:`~etc_mujoco.recording.base.Recorder` interface;
        the file goes to :attr:`path`.
        """
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = foxglove.open_mcap(
                self.path, allow_overwrite=True, context=self.context, writer_options=write_options(self.chunk_size)
            )
        try:
            self._start(meta)
            if self.path is not None:  # the Foxglove and Lichtblick layouts for this run, beside it
                run_layout(self.path.with_name(LAYOUT_FILE), meta)
                run_lichtblick_layout(self.path.with_name(LICHTBLICK_LAYOUT_FILE), meta)
        except BaseException:
            self._close_writer()
            raise

    def _channels(self, meta: RunMeta) -> list[foxglove.Channel]:
        """Create every channel; returns the per-period JSON channels in the encoders' order."""
        n, ctx = meta.n_followers, self.context

        def channel(topic: str, s: dict[str, Any]) -> foxglove.Channel:
            schema = foxglove.Schema(name=s["title"], encoding="jsonschema", data=json.dumps(s).encode())
            return foxglove.Channel(topic, schema=schema, message_encoding="json", context=ctx)

        weights = tuple(meta.weight_names)
        if self._packed:
            period = [
                channel("/followers/state", packed_state_schema(n, meta.order)),
                channel(
                    "/followers/weights",
                    packed_schema(
                        "etc_mujoco.FollowersWeights", "Weight norms of every follower.", weights, "weight norm", n
                    ),
                ),
                channel(
                    "/followers/disturbance",
                    packed_schema(
                        "etc_mujoco.FollowersDisturbance",
                        "Torques injected on every joint, averaged over the control period's physics steps.",
                        DISTURBANCE_KEYS,
                        "disturbance",
                        n,
                    ),
                ),
            ]
        else:
            st, wt = state_schema(meta.order), weights_schema(weights)
            state = [channel(f"/follower/{i}/state", st) for i in range(1, n + 1)]
            wts = [channel(f"/follower/{i}/weights", wt) for i in range(1, n + 1)]
            dist = [channel(f"/disturbance/{i}", DISTURBANCE_SCHEMA) for i in range(1, n + 1)]
            period = [ch for i in range(n) for ch in (state[i], wts[i], dist[i])]
        leader = channel("/leader", LEADER_SCHEMA)
        self._ch_events = channel("/events", EVENT_SCHEMA)
        self._ch_tf = FrameTransformsChannel(TF_TOPIC, context=ctx)
        self._ch_scene = SceneUpdateChannel(SCENE_TOPIC, context=ctx)
        self._ch_leader = leader
        return [*period, leader]

    def _start(self, meta: RunMeta) -> None:
        n = meta.n_followers
        self._packed = packed(meta)
        wrap = (lambda ch: ch.log) if self._latch is None else self._latch.wrap
        self._period_logs = [wrap(ch) for ch in self._channels(meta)]
        self._log_events, self._log_tf, self._log_scene = (
            wrap(self._ch_events),
            wrap(self._ch_tf),
            wrap(self._ch_scene),
        )
        self._scene = Scene3D(meta)
        if self._writer is not None:
            self._write_metadata(meta)
        self._meta = meta
        self._u_before = np.zeros(n)
        self._zero = np.zeros(n)  # a disturbance kind missing from StepRecord.disturbance
        self._weight_keys = tuple(meta.weight_names)

    def _write_metadata(self, meta: RunMeta) -> None:
        w = self._writer
        w.write_metadata("config", {"toml": meta.config_toml, "hash": meta.config_hash})
        w.write_metadata("versions", {str(k): str(v) for k, v in meta.versions.items()})
        w.write_metadata(
            "run",
            {
                "n_followers": str(meta.n_followers),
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
                "layout": "packed" if self._packed else "per-follower",
                "pack_above": str(PACK_ABOVE),
                "record_every": str(self.every),
                "recorded_dt": repr(float(meta.control_dt) * self.every),
                "non_finite": NON_FINITE_RULE,
                "frames": FRAMES,
            },
        )
        w.flush()  # header, schemas, channels and metadata reach the disk before the first step

    def skip_period(self, rec: StepRecord) -> None:
        """A period the every-K-th rule skips: its ``/events`` only."""
        if self._latch is not None:  # late subscribers first get the last message of their channel
            self._latch.resend()
        triggered = np.asarray(rec.out.triggered, dtype=bool).reshape(len(self._u_before))
        if True in triggered.tolist():
            self._events(rec, triggered)
        np.copyto(self._u_before, rec.out.u)

    def write_period(self, rec: StepRecord) -> None:
        """A recorded period: every channel's message, its events, its frames."""
        if self._latch is not None:  # late subscribers first get the last message of their channel
            self._latch.resend()
        triggered = np.asarray(rec.out.triggered, dtype=bool).reshape(len(self._u_before))
        self._write_period(rec, *self._gather(rec), triggered)
        np.copyto(self._u_before, rec.out.u)  # the held u after this period is the next period's u_before

    def _gather(self, rec: StepRecord) -> tuple[np.ndarray, int]:
        """``[t, y_r, y_r_dot, *block.ravel()]`` of a period (block rows: :func:`block_rows`), one
        vector the encoders gather from, and the number of z columns."""
        obs, out, n = rec.obs, rec.out, len(self._u_before)
        z = np.asarray(out.z, dtype=float).reshape(n, -1)
        parts: list[Any] = [rec.t, obs.y_r, obs.y_r_dot, obs.y, obs.y_dot, z.T, out.u_star, out.kappa, out.u, out.u_f]
        parts += (out.torque, rec.applied, *map(out.weights.__getitem__, self._weight_keys))
        parts += [rec.disturbance.get(k, self._zero) for k in DISTURBANCE_KEYS]
        parts.append(self._u_before)
        flat = np.concatenate(parts, axis=None, dtype=float, casting="unsafe")  # one copy, no stacking
        if flat.size != 3 + (len(parts) - 4 + z.shape[1]) * n:  # some part is not (N,): let vstack say which
            np.vstack([np.asarray(p, dtype=float).reshape(-1) for p in parts[3:]])
            raise ValueError(f"StepRecord arrays of the wrong size for N = {n}")
        return flat, z.shape[1]

    def _events(self, rec: StepRecord, triggered: np.ndarray) -> None:
        """The ``/events`` messages of a period (decimation keeps every event)."""
        t = float(rec.t)
        ns = to_ns(t)
        kappa = np.asarray(rec.out.kappa, dtype=float)
        modes = np.asarray(rec.out.mode).astype(int)
        log = self._log_events
        for i in np.flatnonzero(triggered).tolist():
            log(event_message(t, i, MODE_NAMES[modes[i]], float(kappa[i]), float(self._u_before[i])), log_time=ns)

    def _encoder(self, n_z: int) -> PeriodEncoder | PackedEncoder:
        enc = self._encoders.get(n_z)
        if enc is None:
            assert self._meta is not None
            cls = PackedEncoder if self._packed else PeriodEncoder
            enc = self._encoders[n_z] = cls(self._meta.n_followers, n_z, self._weight_keys)
        return enc

    def _write_period(self, rec: StepRecord, src: np.ndarray, n_z: int, triggered: np.ndarray) -> None:
        """The period's JSON messages (file order: per follower state, weights, disturbance — or the
        three packed ones —, the leader), its events, its frames."""
        scene, n = self._scene, len(self._u_before)
        assert scene is not None
        t, y_r, y_r_dot = src[:3].tolist()
        ns = to_ns(t)
        saturated = np.asarray(rec.saturated, dtype=bool).reshape(n)
        modes = np.asarray(rec.out.mode).reshape(n).astype(np.intp)
        enc = self._encoder(n_z)
        datas: list[bytes] | None
        if isinstance(enc, PackedEncoder):
            datas = enc.encode(t, y_r, src[3:].reshape(-1, n), saturated, triggered, modes)
            datas.append(leader_message(t, y_r, y_r_dot))
        else:
            datas = enc.encode(src, saturated.tolist(), triggered.tolist(), modes.tolist())
            if datas is None:  # some written number is not finite
                names = [MODE_NAMES[m] for m in modes.tolist()]
                block = src[3:].reshape(-1, n)
                datas = enc.encode_non_finite(t, y_r, y_r_dot, block, saturated.tolist(), triggered.tolist(), names)
        for log, data in zip(self._period_logs, datas):
            log(data, log_time=ns)
        if True in triggered.tolist():
            self._events(rec, triggered)
        self._log_tf(scene.transforms(ns, src[3 : 3 + n], y_r, rec.geom_xpos, rec.geom_xmat), log_time=ns)
        if self.n_written == 0:
            self._log_scene(scene.scene(ns), log_time=ns)
        self.n_written += 1

    def flush_output(self) -> None:
        """Finish the chunk in progress and flush the file (what is flushed survives SIGKILL)."""
        if self._writer is not None:
            self._writer.flush()

    def _close_writer(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def finish(self, summary: dict | None) -> None:
        """Write the ``summary`` metadata (if given) and finish the file (summary, footer)."""
        if not self.is_open:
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
