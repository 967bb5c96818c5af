"""Rerun recorder: one ``run.rrd`` per run, written headless, with a default blueprint.

Timeline ``sim_time`` (duration, seconds of *simulation* time). Entity tree (``i`` 1-based)::

    /world                         ViewCoordinates RIGHT_HAND_Z_UP (static)
    /world/followers/<i>/<geom>    the follower's geoms in their local frame (static)
                                   + Transform3D(translation, quaternion from geom_xmat) per recorded
                                   period (once for a geom fixed to the world)
    /world/scene/<geom>            scene geometry (follower 0), transform logged at the first period
    /world/leader_target           Arrows3D per period: from each arm's pivot to where y_r would put
                                   the tip (only when meta.extra has "pivots" and "arm_length")
    /followers/<i>/y               Scalars   joint position y_i
    /followers/<i>/y_ref           Scalars   leader y_r
    /followers/<i>/error           Scalars   e_i = y_i − y_r
    /followers/<i>/u               Scalars   held control u_i
    /followers/<i>/kappa           Scalars   ETC candidate κ_i
    /followers/<i>/applied         Scalars   joint torque/force MuJoCo applied (after actuator clipping)
    /followers/<i>/saturated       Scalars   1 while the actuator clipped the command, else 0
    /followers/<i>/events          Scalars at trigger instants (value κ_i, the new u_i), SeriesPoints
    /followers/<i>/inter_event     Scalars at trigger instants: time since the previous event [s]
    /followers/<i>/weights/<name>  Scalars   weight norms (meta.weight_names)
    /followers/<i>/K_u             Scalars   K_u(t), only through :meth:`RerunRecorder.log_ku`

Series are buffered in memory and sent with ``send_columns`` in blocks at :meth:`flush` and
:meth:`close`; :meth:`record` only copies arrays.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr

from ..records import RunMeta, StepRecord
from ..runtime.rundir import jsonable
from .base import RecorderBase
from .geometry import joint_types, leader_target_geometry, mat_to_quat_xyzw, target_vectors
from .meshes import body_anchors, drawn_as_triangles, relative_pose, within_budget
from .rerun_blueprint import (
    PACK_ABOVE,
    TIMELINE,
    default_blueprint,
    geom_entity,
    geom_shape,
    log_packed_styles,
    log_series_styles,
    packed,
)

__all__ = ["APPLICATION_ID", "PACK_ABOVE", "TIMELINE", "RerunRecorder", "mat_to_quat_xyzw"]

APPLICATION_ID = "etc-mujoco"
#: Seconds a flush waits for a live viewer (``--live``) before the run goes on.
LIVE_FLUSH_TIMEOUT = 5.0


class RerunRecorder(RecorderBase):
    """Writes ``run.rrd`` headless (a file sink, no viewer is spawned), and/or streams to a viewer.

    Args:
        path: output file, typically ``run_dir / "run.rrd"``; ``None``: no file (``live_url`` only).
        recording_id: rerun recording id; a fresh UUID when omitted.
        live_url: also stream to this rerun gRPC server (``rerun+http://HOST:PORT/proxy``; ``--live``):
            the same recording stream with a second sink, so the viewer sees what the file gets.
    """

    def __init__(self, path: Path | None, recording_id: str | None = None, live_url: str | None = None) -> None:
        if path is None and live_url is None:
            raise ValueError("RerunRecorder needs a path, a live_url or both")
        super().__init__()
        self.path = Path(path) if path is not None else None
        self.target = self.path
        self.live_url = live_url
        self.recording_id = recording_id or str(uuid.uuid4())
        self._rec: rr.RecordingStream | None = None
        self._meta: RunMeta | None = None
        self._reset_buffers()
        self._last_event: npt.NDArray[np.float64] = np.zeros(0)
        self._geom_entities: list[str] = []
        self._moving: npt.NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self._moving_sel: slice | npt.NDArray[np.intp] = self._moving
        self._anchor: list[int] = []
        self._fixed_logged = False
        self._target: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._packed = False
        # packed: (entity, geom indices, moving) per geom kind; moving kinds index the moving geoms
        self._kinds: list[tuple[str, np.ndarray, bool]] = []

    def _reset_buffers(self) -> None:
        self._t: list[float] = []
        self._y_r: list[float] = []
        # one flat copy per record: y, u, kappa, applied, saturated, triggered, the weight norms
        # (each (N,)), so record() is one numpy call instead of one per series
        self._rows: list[np.ndarray] = []
        self._xpos: list[np.ndarray] = []
        self._xmat: list[np.ndarray] = []
        # events of every period (also the ones decimation skips): time, follower indices, kappa
        self._ev: list[tuple[float, np.ndarray, np.ndarray]] = []

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self, run_dir: Path, meta: RunMeta) -> None:
        """Start the file sink with the default blueprint and log the static metadata once."""
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._meta = meta
        # no wall-clock anywhere: no start-time property, no log_time/log_tick timelines
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id, send_properties=False)
        sinks: list[Any] = []
        if self.path is not None:
            sinks.append(rr.FileSink(self.path))
        if self.live_url is not None:
            sinks.append(rr.GrpcSink(self.live_url))
        rec.set_sinks(*sinks, default_blueprint=default_blueprint(meta))
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.send_recording_name(Path(run_dir).name or (self.path.stem if self.path is not None else APPLICATION_ID))
        self._rec = rec
        self._last_event = np.full(meta.n_followers, np.nan)
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(
            "/run",
            rr.TextDocument(
                f"config hash `{meta.config_hash}`\n\n```toml\n{meta.config_toml}\n```\n\n"
                + "\n".join(f"- {k}: {v}" for k, v in meta.versions.items()),
                media_type="text/markdown",
            ),
            static=True,
        )
        self._packed = packed(meta)
        self._log_geoms(meta)
        types = joint_types(meta)  # per follower: a mixed scene has hinges and slides
        if self._packed:
            log_packed_styles(rec, meta, types)
        else:
            log_series_styles(rec, meta, types)
        self._target = leader_target_geometry(meta)

    def _log_geoms(self, meta: RunMeta) -> None:
        """The static shapes. A follower geom that can move (``attach != "world"``) gets a pose per
        recorded period; scene geoms and follower geoms fixed to the world get theirs once."""
        rec = self._rec
        assert rec is not None
        geoms, meshes = meta.geoms, meta.meshes or (None,) * len(meta.geoms)
        # a moving mesh geom hangs below its body's anchor (one pose per body and period)
        self._anchor = list(range(len(geoms))) if self._packed else body_anchors(meta)
        self._geom_entities = [geom_entity(g, k) for k, g in enumerate(geoms)]
        for k, a in enumerate(self._anchor):
            if a != k:
                part = rr.escape_entity_path_part(geoms[k].name or f"geom_{k}")
                self._geom_entities[k] = f"{self._geom_entities[a]}/{part}"
        moving = [k for k, g in enumerate(geoms) if g.follower > 0 and g.attach != "world" and self._anchor[k] == k]
        self._moving = np.array(moving, dtype=np.intp)
        where = {k: j for j, k in enumerate(moving)}
        self._kinds = []
        kinds: dict[tuple, list[int]] = {}
        drawn, normals = drawn_as_triangles(meta), dict[int, Any]()  # normals: a cache per mesh

        def mesh_of(k: int, draw: bool) -> tuple | None:
            return None if meshes[k] is None else (meshes[k], normals if draw else None)

        for k, (g, ent) in enumerate(zip(geoms, self._geom_entities, strict=True)):
            if self._packed and g.follower > 0:  # one entity per geom kind, drawn at N instance poses
                key = (g.name.split("/", 1)[-1], g.type, g.size, g.rgba, g.attach == "world", id(meshes[k]))
                kinds.setdefault(key, []).append(k)
                continue
            shape = geom_shape(g, mesh_of(k, drawn[k]))
            if shape is not None:
                rec.log(ent, shape, static=True)
        # packed: each kind's mesh is written once, whatever N
        kind_meshes = [meshes[ks[0]] for ks in kinds.values()]
        fits = iter(within_budget([len(m.faces) for m in kind_meshes if m is not None]))
        for j, ((name, *_, fixed, _), ks) in enumerate(kinds.items()):
            shape = geom_shape(geoms[ks[0]], mesh_of(ks[0], meshes[ks[0]] is not None and next(fits)))
            if shape is None:
                continue
            ent = f"/world/arms/{rr.escape_entity_path_part(name)}"
            if any(ent == e for e, _, _ in self._kinds):  # same name, other size, colour or attachment
                ent += f"_{j}"
            rec.log(ent, shape, static=True)
            cols = ks if fixed else [where[k] for k in ks]
            self._kinds.append((ent, np.array(cols, dtype=np.intp), not fixed))
        m = self._moving  # usually one contiguous run of geoms: copy a slice, not a fancy index
        contiguous = len(m) > 0 and bool(np.all(np.diff(m) == 1))
        self._moving_sel = slice(int(m[0]), int(m[-1]) + 1) if contiguous else m

    def skip_period(self, rec: StepRecord) -> None:
        """A period the every-K-th rule skips: buffer its events only."""
        trig = np.asarray(rec.out.triggered, dtype=bool)
        if trig.any():
            idx = np.flatnonzero(trig)
            self._ev.append((float(rec.t), idx, np.asarray(rec.out.kappa, dtype=float)[idx]))

    def write_period(self, rec: StepRecord) -> None:
        """Buffer a recorded period, its events first (copies every array it keeps)."""
        meta = self._meta
        assert meta is not None
        obs, out = rec.obs, rec.out
        self.skip_period(rec)
        self._t.append(float(rec.t))
        self._y_r.append(float(obs.y_r))
        parts = (
            obs.y,
            out.u,
            out.kappa,
            rec.applied,
            rec.saturated,
            out.triggered,
            *(out.weights[name] for name in meta.weight_names),
        )
        row = np.concatenate(parts, dtype=float, casting="unsafe")  # a copy; bools → 0/1
        if row.size != len(parts) * meta.n_followers:  # some part is not (N,): let stack say which
            row = np.stack([np.asarray(a, dtype=float) for a in parts]).reshape(-1)
        self._rows.append(row)
        if meta.geoms:
            if not self._fixed_logged:
                self._log_fixed_poses(float(rec.t), rec.geom_xpos, rec.geom_xmat)
            if len(self._moving):
                sel = self._moving_sel
                self._xpos.append(np.array(rec.geom_xpos[sel], dtype=float))
                self._xmat.append(np.array(rec.geom_xmat[sel], dtype=float))

    def _log_fixed_poses(self, t: float, xpos: np.ndarray, xmat: np.ndarray) -> None:
        """Geoms that never move (scene geometry, follower parts fixed to the world): their world
        pose is logged once, at the first period."""
        assert self._rec is not None and self._meta is not None
        self._rec.set_time(TIMELINE, duration=t)
        moving = set(self._moving.tolist())
        for k, g in enumerate(self._meta.geoms):
            if k not in moving and not (self._packed and g.follower > 0):
                a = self._anchor[k]  # below its anchor: the pose relative to it
                pos, rot = (xpos[k], xmat[k]) if a == k else relative_pose(xpos[a], xmat[a], xpos[k], xmat[k])
                self._rec.log(
                    self._geom_entities[k],
                    rr.Transform3D(
                        translation=np.asarray(pos, dtype=float),
                        mat3x3=np.asarray(rot, dtype=float).reshape(3, 3),
                    ),
                )
        for ent, cols, is_moving in self._kinds:
            if not is_moving:
                quat = mat_to_quat_xyzw(np.asarray(xmat, dtype=float)[cols].reshape(-1, 3, 3))
                self._rec.log(
                    ent, rr.InstancePoses3D(translations=np.asarray(xpos, dtype=float)[cols], quaternions=quat)
                )
        self._fixed_logged = True

    def flush_output(self) -> None:
        """Send the buffered block with ``send_columns`` and flush rerun's batcher to the file."""
        if self._rec is None:
            return
        self._send_block()
        self._flush_sinks()

    def _flush_sinks(self) -> None:
        """rerun's flush; with a live viewer at most :data:`LIVE_FLUSH_TIMEOUT` s (a viewer that
        went away must not stall the run; the file sink is written regardless)."""
        assert self._rec is not None
        if self.live_url is None:
            self._rec.flush()
        else:
            self._rec.flush(timeout_sec=LIVE_FLUSH_TIMEOUT)

    def _send_events(self) -> None:
        """Every buffered event (decimation never drops one): ``events`` and ``inter_event``."""
        rec = self._rec
        assert rec is not None
        if not self._ev:
            return

        def series(entity: str, values: np.ndarray, index: list[rr.TimeColumn]) -> None:
            rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values))

        ev_t = np.concatenate([np.full(len(ix), te) for te, ix, _ in self._ev])
        ev_i = np.concatenate([ix for _, ix, _ in self._ev])
        ev_k = np.concatenate([kv for _, _, kv in self._ev])
        order = np.argsort(ev_i, kind="stable")  # group by follower, in time order within each
        ev_i, ev_t, ev_k = ev_i[order], ev_t[order], ev_k[order]
        starts = np.flatnonzero(np.r_[True, ev_i[1:] != ev_i[:-1]])
        for lo, hi in zip(starts.tolist(), [*starts[1:].tolist(), len(ev_i)]):
            i = int(ev_i[lo])
            o = f"/followers/{i + 1}"
            te = ev_t[lo:hi]
            series(f"{o}/events", ev_k[lo:hi], [rr.TimeColumn(TIMELINE, duration=te)])
            if self._packed:
                continue
            prev = np.concatenate(([self._last_event[i]], te[:-1]))
            gap = te - prev  # inter-event interval; the first event of the run has none
            ok = np.isfinite(gap)
            if ok.any():
                series(f"{o}/inter_event", gap[ok], [rr.TimeColumn(TIMELINE, duration=te[ok])])
            self._last_event[i] = te[-1]
        self._ev = []

    def _send_block(self) -> None:
        """Everything buffered since the last flush: events, series, geom poses, target arrows."""
        self._send_events()
        if not self._t:
            return
        meta = self._meta
        assert meta is not None
        t = np.asarray(self._t)
        y_r = np.asarray(self._y_r)  # (T,)
        block = np.stack(self._rows).reshape(len(self._t), -1, meta.n_followers)  # (T, 6 + n_weights, N)
        idx = [rr.TimeColumn(TIMELINE, duration=t)]
        if self._packed:
            self._send_packed_series(idx, y_r, block)
        else:
            self._send_series(idx, y_r, block)
        if self._xpos:
            self._send_poses(idx)
        if self._target is not None:
            self._send_target(idx, y_r)
        self._reset_buffers()

    def _send_series(self, idx: list[rr.TimeColumn], y_r: np.ndarray, block: np.ndarray) -> None:
        """Per-follower tree: one ``send_columns`` per follower and series."""
        rec, meta = self._rec, self._meta
        assert rec is not None and meta is not None
        y, u, kappa, applied, sat = (block[:, j] for j in range(5))  # (T, N) each

        def series(entity: str, values: np.ndarray) -> None:
            rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(scalars=values))

        for i in range(meta.n_followers):
            o = f"/followers/{i + 1}"
            series(f"{o}/y", y[:, i])
            series(f"{o}/y_ref", y_r)
            series(f"{o}/error", y[:, i] - y_r)
            series(f"{o}/u", u[:, i])
            series(f"{o}/kappa", kappa[:, i])
            series(f"{o}/applied", applied[:, i])
            series(f"{o}/saturated", sat[:, i])
            for k, name in enumerate(meta.weight_names):
                series(f"{o}/weights/{name}", block[:, 6 + k, i])

    def _send_packed_series(self, idx: list[rr.TimeColumn], y_r: np.ndarray, block: np.ndarray) -> None:
        """Packed tree: one call per quantity, T rows of N instances."""
        rec, meta = self._rec, self._meta
        assert rec is not None and meta is not None
        n, n_t = meta.n_followers, len(y_r)

        def multi(entity: str, values: np.ndarray) -> None:
            scalars = rr.Scalars.columns(scalars=np.ascontiguousarray(values).reshape(-1)).partition([n] * n_t)
            rec.send_columns(entity, indexes=idx, columns=scalars)

        rec.send_columns("/followers/y_ref", indexes=idx, columns=rr.Scalars.columns(scalars=y_r))
        y = block[:, 0]
        for key, values in (
            ("y", y),
            ("error", y - y_r[:, None]),
            ("u", block[:, 1]),
            ("kappa", block[:, 2]),
            ("applied", block[:, 3]),
            ("saturated", block[:, 4]),
        ):
            multi(f"/followers/{key}", values)
        for k, name in enumerate(meta.weight_names):
            multi(f"/followers/weights/{name}", block[:, 6 + k, :])

    def _send_poses(self, idx: list[rr.TimeColumn]) -> None:
        """The buffered poses of the moving geoms (packed: N instance poses per row and geom kind)."""
        rec = self._rec
        assert rec is not None
        n_t = len(self._xpos)
        xpos = np.stack(self._xpos)  # (T, G', 3)
        quat = mat_to_quat_xyzw(np.stack(self._xmat).reshape(n_t, -1, 3, 3))  # (T, G', 4)
        for ent, cols, moving in self._kinds:
            if moving:
                poses = rr.InstancePoses3D.columns(
                    translations=xpos[:, cols].reshape(-1, 3), quaternions=quat[:, cols].reshape(-1, 4)
                )
                rec.send_columns(ent, indexes=idx, columns=poses.partition([len(cols)] * n_t))
        for j, k in enumerate([] if self._packed else self._moving.tolist()):
            rec.send_columns(
                self._geom_entities[k],
                indexes=idx,
                columns=rr.Transform3D.columns(translation=xpos[:, j], quaternion=quat[:, j]),
            )

    def _send_target(self, idx: list[rr.TimeColumn], y_r: np.ndarray) -> None:
        """The leader-target arrows of the buffered periods."""
        rec, meta = self._rec, self._meta
        assert rec is not None and meta is not None and self._target is not None
        pivots, axis, rest = self._target  # (N, 3) each
        vectors = target_vectors(y_r, pivots, axis, rest, joint_types(meta))  # (T, N, 3)
        n_t, n = vectors.shape[:2]
        rec.send_columns(
            "/world/leader_target",
            indexes=idx,
            columns=rr.Arrows3D.columns(
                origins=np.broadcast_to(pivots, (n_t, n, 3)).reshape(-1, 3),
                vectors=vectors.reshape(-1, 3),
            ).partition([n] * n_t),
        )

    def log_ku(self, t: npt.ArrayLike, ku: npt.ArrayLike) -> None:
        """Log K_u(t) of every follower on ``/followers/<i>/K_u``.

        Args:
            t: simulation times [s], ``(T,)``.
            ku: K_u values, ``(T, N)``.
        """
        if self._rec is None or self.closed or self._meta is None:
            raise RuntimeError(f"RerunRecorder.log_ku() on a recorder that is not open ({self.path})")
        t = np.asarray(t, dtype=float).reshape(-1)
        ku = np.asarray(ku, dtype=float)
        if ku.ndim == 1:
            ku = ku[:, None]
        if ku.shape != (t.size, self._meta.n_followers):
            raise ValueError(f"ku must have shape (T, N) = ({t.size}, {self._meta.n_followers}), got {ku.shape}")
        idx = [rr.TimeColumn(TIMELINE, duration=t)]
        for i in range(ku.shape[1]):
            self._rec.send_columns(f"/followers/{i + 1}/K_u", indexes=idx, columns=rr.Scalars.columns(scalars=ku[:, i]))

    def finish(self, summary: dict | None) -> None:
        """Send what is buffered, log the summary (static) and finalize the file."""
        rec = self._rec
        if rec is None:
            return
        try:
            self._send_block()
            if summary is not None:
                rec.log(
                    "/summary",
                    rr.TextDocument(
                        "```json\n" + json.dumps(jsonable(summary), indent=2, allow_nan=False) + "\n```",
                        media_type="text/markdown",
                    ),
                    static=True,
                )
        finally:
            self._flush_sinks()
            rec.disconnect()  # writes the footer and closes the file
            self._rec = None
