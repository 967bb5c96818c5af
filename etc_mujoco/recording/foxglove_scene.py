"""Foxglove's 3D panel for a run: frames, arm geometry and the leader-target arrows; the shipped layout.

Everything here is built from the official Foxglove message types of the ``foxglove-sdk`` package
(``foxglove.messages``: protobuf schemas that the SDK writes into the file) and the official layout
types (``foxglove.layouts``); nothing is hand-copied.

Frames (``i`` 1-based; see docs/recordings.md, "Foxglove 3D")::

    world
    ├── follower<i>/pivot        static: the joint anchor of follower i (identity rotation)
    │   ├── follower<i>/joint    per recorded period: rotation by y_i about the joint axis
    │   │                        (hinge), or translation y_i along it (slide)
    │   └── follower<i>/target   per recorded period: the same with the leader's y_r
    └── geom/<name>              world pose of a geom that is neither fixed to the world nor to its
                                 follower's joint body (GeomInfo.attach == "free"), when it moved

The :class:`~foxglove.messages.SceneUpdate` on ``/scene`` (once, at the first period) draws every
geom — in ``world``, in its follower's ``joint`` frame, or in its own frame (see
:class:`Scene3D`) — (capsule = cylinder + two spheres, cylinder, box, sphere,
ellipsoid; a plane as a thin box; a mesh as its triangles, or its bounding box beyond the file's
triangle budget: :mod:`etc_mujoco.recording.meshes`) and one arrow per
follower in ``follower<i>/target``, from the pivot to where y_r puts the tip — the rerun view's
``/world/leader_target``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from ..records import GeomInfo, MeshData, RunMeta
from .geometry import joint_types, leader_target_geometry, mat_to_quat_xyzw
from .mcap_schemas import PACK_ABOVE
from .meshes import FoxgloveMeshes, body_anchors, bounding_box, drawn_as_triangles, relative_pose

WORLD = "world"
TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"
#: The layout file every run with a run.mcap gets beside it (for its N, its controller's weights).
LAYOUT_FILE = "foxglove-layout.json"
#: The weight norms a follower tab plots when they exist: the first backstepping step's.
LAYOUT_WEIGHTS = ("W_u_1", "W_c_1", "W_h_1")


def pivot_frame(i: int) -> str:
    return f"follower{i}/pivot"


def joint_frame(i: int) -> str:
    return f"follower{i}/joint"


def target_frame(i: int) -> str:
    return f"follower{i}/target"


def timestamp(ns: int) -> Timestamp:
    """Simulation time [ns] as a Foxglove ``Timestamp``."""
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _quat(q: np.ndarray | tuple[float, float, float, float]) -> Quaternion:
    x, y, z, w = (float(v) for v in q)
    return Quaternion(x=x, y=y, z=z, w=w)


def _vec(v: Any) -> Vector3:
    x, y, z = (float(a) for a in v)
    return Vector3(x=x, y=y, z=z)


def _color(rgba: tuple[float, float, float, float]) -> Color:
    r, g, b, a = (float(c) for c in rgba)
    return Color(r=r, g=g, b=b, a=a)


def _x_to(d: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) turning +x onto the direction ``d`` (arrows point along +x)."""
    d = np.asarray(d, dtype=float)
    d = d / np.linalg.norm(d)
    c = float(d[0])
    if c < -1 + 1e-12:  # opposite: half a turn about z
        return (0.0, 0.0, 1.0, 0.0)
    axis = np.cross((1.0, 0.0, 0.0), d)
    w = math.sqrt(0.5 * (1 + c))
    s = 1.0 / (2 * w)
    return (float(axis[0] * s), float(axis[1] * s), float(axis[2] * s), w)


def geom_primitives(
    g: GeomInfo,
    position: Any = (0.0, 0.0, 0.0),
    rotation: Any = None,
    quaternion: Any = None,
    mesh: tuple[MeshData, FoxgloveMeshes | None] | None = None,
) -> dict[str, list[Any]] | None:
    """The primitives drawing ``g`` whose geom frame has pose (``position``, 3×3 ``rotation``, whose
    (x, y, z, w) ``quaternion`` may be given too) in the entity's frame, or ``None`` if not drawn.

    MuJoCo sizes: capsule/cylinder ``(radius, half-length, -)`` with the axis along local z — the
    axis of Foxglove's cylinder too; box: half-extents; sphere: radius; ellipsoid: radii. A mesh
    (``mesh``: its triangles and the converter, or ``None`` for its bounding box) is drawn in the
    geom frame, where MuJoCo's compiled vertices are.
    """
    r, h, s3 = (float(v) for v in g.size)
    color = _color(g.rgba)
    p0 = np.asarray(position, dtype=float)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float).reshape(3, 3)
    quat = _quat(mat_to_quat_xyzw(rot) if quaternion is None else quaternion)

    def at(z: float = 0.0) -> Pose:  # an offset along the geom's own z axis
        return Pose(position=_vec(p0 + rot[:, 2] * z), orientation=quat)

    def size(x: float, y: float, z: float) -> Vector3:
        return Vector3(x=x, y=y, z=z)

    if g.type in ("capsule", "cylinder"):
        prims: dict[str, list[Any]] = {
            "cylinders": [
                CylinderPrimitive(
                    pose=at(), size=size(2 * r, 2 * r, 2 * h), bottom_scale=1.0, top_scale=1.0, color=color
                )
            ]
        }
        if g.type == "capsule":
            prims["spheres"] = [
                SpherePrimitive(pose=at(z), size=size(2 * r, 2 * r, 2 * r), color=color) for z in (-h, h)
            ]
        return prims
    if g.type == "box":
        return {"cubes": [CubePrimitive(pose=at(), size=size(2 * r, 2 * h, 2 * s3), color=color)]}
    if g.type == "sphere":
        return {"spheres": [SpherePrimitive(pose=at(), size=size(2 * r, 2 * r, 2 * r), color=color)]}
    if g.type == "ellipsoid":
        return {"spheres": [SpherePrimitive(pose=at(), size=size(2 * r, 2 * h, 2 * s3), color=color)]}
    if g.type == "plane":  # (x half-extent, y half-extent, spacing); 0 = infinite: draw 2 m × 2 m
        hx, hy = (r if r > 0 else 1.0), (h if h > 0 else 1.0)
        return {"cubes": [CubePrimitive(pose=at(-1e-3), size=size(2 * hx, 2 * hy, 2e-3), color=color)]}
    if g.type == "mesh" and mesh is not None:
        data, converter = mesh
        if converter is not None:
            return {"triangles": [converter.triangles(data, at(), color)]}
        centre, half = bounding_box(data)
        box = Pose(position=_vec(p0 + rot @ centre), orientation=quat)
        return {"cubes": [CubePrimitive(pose=box, size=size(*(2 * half).tolist()), color=color)]}
    return None


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


class Scene3D:
    """Builds the ``/tf`` and ``/scene`` messages of a run from its :class:`RunMeta` and the periods.

    Joint frames need ``meta.extra["pivots"]`` and ``["axes"]`` (what ``Plant.drawing_extra``
    gives; default axis +y for a hinge, +x for a slide); the target arrows also ``"arm_length"``.
    A geom with ``attach == "joint"`` is drawn in its follower's ``joint`` frame, one with
    ``"world"`` in ``world`` (both with the pose of the first recorded period, so per period only
    the 2 N joint and target frames are written); any other geom (or every geom, without pivots)
    gets its own ``geom/<name>`` frame, written whenever its world pose changed.
    """

    def __init__(self, meta: RunMeta) -> None:
        self.meta = meta
        self.n = meta.n_followers
        self.types = joint_types(meta)
        self.slide = np.array([t != "hinge" for t in self.types], dtype=bool)
        ex = meta.extra
        self.pivots: np.ndarray | None = None
        self.axes: np.ndarray | None = None
        self.target = leader_target_geometry(meta)  # (pivots, unit axes, rest·L) or None
        try:
            if "pivots" in ex:
                self.pivots = np.asarray(ex["pivots"], dtype=float).reshape(self.n, 3)
                default = np.array([(0.0, 1.0, 0.0) if not s else (1.0, 0.0, 0.0) for s in self.slide]).reshape(-1, 3)
                axes = np.broadcast_to(
                    np.asarray(ex.get("joint_axis", ex.get("axes", default)), dtype=float), (self.n, 3)
                ).copy()
                self.axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
        except (TypeError, ValueError):
            self.pivots = self.axes = None  # malformed drawing hints: geometry only
        joints = self.axes is not None
        self.anchor = body_anchors(meta)  # a free mesh geom is drawn in its anchor's frame ("rel")
        self.mode = [
            (
                "world"
                if g.attach == "world"
                else "joint"
                if (g.attach == "joint" and joints and g.follower > 0)
                else "free"
                if self.anchor[k] == k
                else "rel"
            )
            for k, g in enumerate(meta.geoms)
        ]
        self.free = np.array([k for k, m in enumerate(self.mode) if m == "free"], dtype=np.intp)
        self.free_frames = [f"geom/{meta.geoms[k].name or f'geom_{k}'}" for k in self.free.tolist()]
        self._free_last: np.ndarray | None = None
        self._first: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # y, xpos, xmat at the first period
        self._ident = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        self._zero = Vector3(x=0.0, y=0.0, z=0.0)
        self._jt: tuple[np.ndarray, list[bool], list[str], list[str]] | None = None
        self._values = np.zeros(2 * self.n)  # y_1..y_N, then N times y_r

    # -- per period ---------------------------------------------------------------------------
    def _joint_transforms(self, ts: Timestamp, y: np.ndarray, y_r: float) -> list[FrameTransform]:
        """``follower<i>/pivot → follower<i>/joint`` (by ``y[i]``) and ``→ follower<i>/target`` (by
        ``y_r``): a rotation about the joint axis (hinge) or a translation along it (slide). One
        numpy pass for all 2 N frames (this runs every recorded period)."""
        if self._jt is None:
            assert self.axes is not None
            n = self.n
            self._jt = (
                np.concatenate([self.axes, self.axes]),
                np.concatenate([self.slide, self.slide]).tolist(),
                [pivot_frame(i + 1) for i in range(n)] * 2,
                [joint_frame(i + 1) for i in range(n)] + [target_frame(i + 1) for i in range(n)],
            )
        a, slide, parents, children = self._jt
        values = self._values
        values[: self.n] = y
        values[self.n :] = y_r
        half = 0.5 * values
        xyz, w = (a * np.sin(half)[:, None]).tolist(), np.cos(half).tolist()
        ident, zero = self._ident, self._zero
        if not any(slide):
            return [
                FrameTransform(
                    timestamp=ts,
                    parent_frame_id=par,
                    child_frame_id=ch,
                    translation=zero,
                    rotation=Quaternion(x=qj[0], y=qj[1], z=qj[2], w=wj),
                )
                for par, ch, qj, wj in zip(parents, children, xyz, w)
            ]
        tr = (a * values[:, None]).tolist()
        return [
            FrameTransform(
                timestamp=ts,
                parent_frame_id=par,
                child_frame_id=ch,
                translation=Vector3(x=tj[0], y=tj[1], z=tj[2]) if sl else zero,
                rotation=ident if sl else Quaternion(x=qj[0], y=qj[1], z=qj[2], w=wj),
            )
            for par, ch, qj, wj, tj, sl in zip(parents, children, xyz, w, tr, slide)
        ]

    def transforms(self, ns: int, y: np.ndarray, y_r: float, xpos: np.ndarray, xmat: np.ndarray) -> FrameTransforms:
        """One period's frames: joints and targets (and the pivots the first time), and the free
        geoms whose world pose changed since the last call."""
        ts = timestamp(ns)
        y = np.asarray(y, dtype=float).reshape(self.n)
        out: list[FrameTransform] = []
        if self._first is None:
            self._first = (y.copy(), np.array(xpos, dtype=float), np.array(xmat, dtype=float).reshape(-1, 9))
            if self.pivots is not None and self.axes is not None:
                out += [
                    FrameTransform(
                        timestamp=ts,
                        parent_frame_id=WORLD,
                        child_frame_id=pivot_frame(i + 1),
                        translation=_vec(self.pivots[i]),
                        rotation=self._ident,
                    )
                    for i in range(self.n)
                ]
        if self.axes is not None:
            out += self._joint_transforms(ts, y, float(y_r))
        if len(self.free):
            fp = np.asarray(xpos, dtype=float)[self.free]
            fm = np.asarray(xmat, dtype=float).reshape(-1, 9)[self.free]
            now = np.concatenate([fp, fm], axis=1)
            moved = np.ones(len(now), dtype=bool) if self._free_last is None else np.any(now != self._free_last, axis=1)
            if moved.any():
                idx = np.flatnonzero(moved)
                quats = mat_to_quat_xyzw(fm[idx].reshape(-1, 3, 3))
                for j, k in enumerate(idx.tolist()):
                    out.append(
                        FrameTransform(
                            timestamp=ts,
                            parent_frame_id=WORLD,
                            child_frame_id=self.free_frames[k],
                            translation=_vec(fp[k]),
                            rotation=_quat(quats[j]),
                        )
                    )
            self._free_last = now
        return FrameTransforms(transforms=out)

    # -- once -----------------------------------------------------------------------------------
    def _geom_poses(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(frame, position, rotation) of every geom in the frame it is drawn in, from the pose of
        the first recorded period."""
        assert self._first is not None
        y0, xpos, xmat = self._first
        free_index = {k: j for j, k in enumerate(self.free.tolist())}
        poses = []
        for k, g in enumerate(self.meta.geoms):
            p, rot = xpos[k], xmat[k].reshape(3, 3)
            mode = self.mode[k]
            if mode == "world":
                frame = WORLD
            elif mode == "joint":
                assert self.pivots is not None and self.axes is not None
                i = g.follower - 1
                if self.slide[i]:
                    p, frame = p - self.pivots[i] - self.axes[i] * y0[i], joint_frame(g.follower)
                else:
                    r0 = _axis_angle(self.axes[i], float(y0[i]))
                    p, rot, frame = r0.T @ (p - self.pivots[i]), r0.T @ rot, joint_frame(g.follower)
            elif mode == "rel":  # rigidly attached to its anchor: the relative pose of the first period
                a = self.anchor[k]
                frame = self.free_frames[free_index[a]]
                p, rot = relative_pose(xpos[a], xmat[a], p, rot)
            else:
                frame, p, rot = self.free_frames[free_index[k]], np.zeros(3), np.eye(3)
            poses.append((frame, p, rot))
        return poses

    def _target_entities(self, ts: Timestamp) -> list[SceneEntity]:
        """One arrow per follower in ``follower<i>/target``: from the pivot along the rest
        direction for the arm's length (where y_r puts the tip)."""
        if self.target is None or self.axes is None:
            return []
        _, _, rest = self.target  # (N, 3): rest direction times the arm length
        out = []
        for i in range(self.n):
            length = float(np.linalg.norm(rest[i]))
            head = 0.15 * length
            pose = Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=_quat(_x_to(rest[i])))
            arrow = ArrowPrimitive(
                pose=pose,
                shaft_length=length - head,
                shaft_diameter=0.02 * length,
                head_length=head,
                head_diameter=0.06 * length,
                color=Color(r=0.84, g=0.15, b=0.16, a=0.9),
            )
            out.append(
                SceneEntity(
                    timestamp=ts,
                    frame_id=target_frame(i + 1),
                    id=f"leader_target/{i + 1}",
                    frame_locked=True,
                    arrows=[arrow],
                )
            )
        return out

    def scene(self, ns: int) -> SceneUpdate:
        """The arm geometry and the target arrows (frame-locked: they follow their frames); call
        after the first :meth:`transforms` (the pose of the first period places the geoms)."""
        assert self._first is not None, "Scene3D.scene() before the first transforms()"
        ts = timestamp(ns)
        entities = []
        poses = self._geom_poses()  # then all quaternions in one call
        quats = mat_to_quat_xyzw(np.array([r for _, _, r in poses]).reshape(-1, 3, 3)).tolist() if poses else []
        meshes = self.meta.meshes or (None,) * len(self.meta.geoms)
        drawn, converter = drawn_as_triangles(self.meta), FoxgloveMeshes()
        for k, (g, (frame, p, rot), q) in enumerate(zip(self.meta.geoms, poses, quats)):
            mesh = meshes[k]
            prims = geom_primitives(g, p, rot, q, None if mesh is None else (mesh, converter if drawn[k] else None))
            if prims is None:
                continue
            entities.append(
                SceneEntity(
                    timestamp=ts,
                    frame_id=frame,
                    id=f"geom/{g.name or f'geom_{k}'}",
                    frame_locked=True,
                    **prims,  # type: ignore[arg-type, unused-ignore]
                )
            )
        return SceneUpdate(entities=entities + self._target_entities(ts))


# -- the shipped layout -------------------------------------------------------------------------
def _plot(title: str, series: list[tuple[str, str]]) -> Any:
    import foxglove.layouts as fl

    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=lab, timestamp_method="receiveTime") for v, lab in series],
            show_legend=True,
        ),
    )


def _follower_tab(i: int, packed: bool, weights: tuple[str, ...]) -> Any:
    """Follower ``i``'s tab: tracking, control & events, weights (packed: element i - 1 of the
    arrays); no weights plot when ``weights`` is empty (a controller without networks)."""
    import foxglove.layouts as fl

    if packed:
        s, w, at = "/followers/state", "/followers/weights", f"[{i - 1}]"
    else:
        s, w, at = f"/follower/{i}/state", f"/follower/{i}/weights", ""
    control = [
        (f"{s}.u{at}", f"u_{i} (held)"),
        (f"{s}.kappa{at}", f"kappa_{i}"),
        (f"/events{{follower=={i}}}.kappa", "event"),
    ]
    plots = [
        fl.SplitItem(content=_plot(f"{i}: tracking", [(f"{s}.y{at}", f"y_{i}"), (f"{s}.y_ref", "y_r")])),
        fl.SplitItem(content=_plot(f"{i}: control & events", control)),
    ]
    if weights:
        plots.append(fl.SplitItem(content=_plot(f"{i}: weights", [(f"{w}.{k}{at}", k) for k in weights])))
    return fl.TabItem(title=f"follower {i}", content=fl.SplitContainer(direction="column", items=plots))


def foxglove_layout(n_followers: int = 3, tabs: int = 12, weights: tuple[str, ...] = LAYOUT_WEIGHTS) -> str:
    """The Foxglove layout (JSON) of ``docs/foxglove-layout.json``: the 3D panel beside one tab per
    follower (the first ``tabs``) with tracking, control & events and weight-norm plots.

    Built with the official ``foxglove.layouts`` types; the weight plots list ``weights``, by
    default the paper controller's norms ``W_u_1``, ``W_c_1``, ``W_h_1`` (the first backstepping
    step). Above
    :data:`PACK_ABOVE` followers the paths address the packed topics' arrays
    (``/followers/state.y[0]`` is follower 1's y).
    """
    import foxglove.layouts as fl

    items = [_follower_tab(i, n_followers > PACK_ABOVE, weights) for i in range(1, min(n_followers, tabs) + 1)]
    three_d = fl.ThreeDeePanel(
        title="arms",
        config=fl.ThreeDeeConfig(
            follow_tf=WORLD,
            fixed_frame=WORLD,
            topics={SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        ),
    )
    layout = fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=2, content=three_d),
                fl.SplitItem(proportion=3, content=fl.TabContainer(tabs=items)),
            ],
        )
    )
    return layout.to_json()


def write_layout(path: Path, n_followers: int = 3, weights: tuple[str, ...] = LAYOUT_WEIGHTS) -> None:
    """Write :func:`foxglove_layout` to ``path``, atomically (a reader never sees half a file)."""
    import json
    import os

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(json.loads(foxglove_layout(n_followers, weights=weights)), indent=2) + "\n")
    os.replace(tmp, path)


def run_layout(path: Path, meta: RunMeta) -> None:
    """The layout of one run, written to ``path``: its N (packed paths above :data:`PACK_ABOVE`)
    and the weight norms of :data:`LAYOUT_WEIGHTS` its controller has (none for e.g. PD)."""
    write_layout(path, meta.n_followers, weights=tuple(w for w in LAYOUT_WEIGHTS if w in meta.weight_names))


if __name__ == "__main__":  # regenerate the shipped layout: python -m etc_mujoco.recording.foxglove_scene
    write_layout(Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json")
