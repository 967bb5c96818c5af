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
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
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


def _dumps(obj: dict[str, Any], finite: bool) -> bytes:
    if not finite:
        obj = {k: _finite_or_none(v) for k, v in obj.items()}
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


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
        self._writer: Writer | None = None
        self._closed = False
        self._meta: RunMeta | None = None
        self._ch_state: list[int] = []
        self._ch_weights: list[int] = []
        self._ch_dist: list[int] = []
        self._ch_leader = -1
        self._ch_events = -1
        self._u_before: np.ndarray | None = None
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
        n = meta.n_followers
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        w = Writer(self._file, chunk_size=self.chunk_size, compression=CompressionType.ZSTD)
        self._writer = w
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
        w.flush()  # header, schemas, channels and metadata reach the disk before the first step

    def record(self, rec: StepRecord) -> None:
        """Write one control period: N states, N weights, N disturbances, the leader and events."""
        w, meta = self._writer, self._meta
        if w is None or meta is None or self._closed:
            raise RuntimeError(f"McapRecorder.record() on a recorder that is not open ({self.path})")
        n = meta.n_followers
        obs, out = rec.obs, rec.out
        t = float(rec.t)
        ns = to_ns(t)
        u_before = self._u_before
        assert u_before is not None

        arrays = {
            "y": obs.y, "y_dot": obs.y_dot, "u_star": out.u_star, "kappa": out.kappa, "u": out.u,
            "u_f": out.u_f, "torque": out.torque, "applied": rec.applied,
        }
        weights = {name: out.weights[name] for name in meta.weight_names}
        dist = {k: rec.disturbance.get(k) for k in DISTURBANCE_KEYS}
        finite = (
            math.isfinite(t) and math.isfinite(obs.y_r) and math.isfinite(obs.y_r_dot)
            and all(np.isfinite(a).all() for a in arrays.values())
            and all(np.isfinite(a).all() for a in weights.values())
            and all(a is None or np.isfinite(a).all() for a in dist.values())
            and bool(np.isfinite(out.z).all()) and bool(np.isfinite(u_before).all())
        )
        # .tolist() once per array: Python floats serialize much faster than numpy scalars
        cols = {k: np.asarray(v, dtype=float).tolist() for k, v in arrays.items()}
        wcols = {k: np.asarray(v, dtype=float).tolist() for k, v in weights.items()}
        dcols = {k: ([0.0] * n if v is None else np.asarray(v, dtype=float).tolist()) for k, v in dist.items()}
        z = np.asarray(out.z, dtype=float).reshape(n, -1).tolist()
        saturated = np.asarray(rec.saturated, dtype=bool).tolist()
        triggered = np.asarray(out.triggered, dtype=bool).tolist()
        modes = [MODE_NAMES[int(m)] for m in np.asarray(out.mode).tolist()]
        y_r = float(obs.y_r)
        ub = u_before.tolist()

        add = w.add_message
        for i in range(n):
            state = {
                "t": t, "y": cols["y"][i], "y_dot": cols["y_dot"][i], "y_ref": y_r, "z": z[i],
                "u_star": cols["u_star"][i], "kappa": cols["kappa"][i], "u": cols["u"][i],
                "u_f": cols["u_f"][i], "torque": cols["torque"][i], "applied": cols["applied"][i],
                "saturated": saturated[i], "triggered": triggered[i], "mode": modes[i],
            }
            add(self._ch_state[i], ns, _dumps(state, finite), ns, self.n_records)
            wmsg = {"t": t}
            wmsg.update({k: v[i] for k, v in wcols.items()})
            add(self._ch_weights[i], ns, _dumps(wmsg, finite), ns, self.n_records)
            dmsg = {"t": t}
            dmsg.update({k: v[i] for k, v in dcols.items()})
            add(self._ch_dist[i], ns, _dumps(dmsg, finite), ns, self.n_records)
        leader = {"t": t, "y_r": y_r, "y_r_dot": float(obs.y_r_dot)}
        add(self._ch_leader, ns, _dumps(leader, finite), ns, self.n_records)
        for i in range(n):
            if triggered[i]:
                kappa = cols["kappa"][i]
                event = {
                    "t": t, "follower": i + 1, "mode": modes[i], "kappa": kappa,
                    "u_before": ub[i], "pi": kappa - ub[i],
                }
                add(self._ch_events, ns, _dumps(event, finite), ns, self.n_records)
        np.copyto(u_before, out.u)  # held u after this period = u_before of the next one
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
            for _schema, channel, message in reader.iter_messages():
                yield channel.topic, message.log_time, json.loads(message.data)
        except (McapError, EOFError, ValueError):
            return
