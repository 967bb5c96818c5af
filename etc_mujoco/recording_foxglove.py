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
    └── geom/<name>              world pose of every visible geom (logged when it moved)

The :class:`~foxglove.messages.SceneUpdate` on ``/scene`` (once, at the first period) draws every
geom in its ``geom/<name>`` frame (capsule = cylinder + two spheres, cylinder, box, sphere,
ellipsoid; a plane as a thin box; meshes are not drawn, as in the rerun view) and one arrow per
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

from .records import GeomInfo, RunMeta

WORLD = "world"
TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"


def pivot_frame(i: int) -> str:
    return f"follower{i}/pivot"


def joint_frame(i: int) -> str:
    return f"follower{i}/joint"


def target_frame(i: int) -> str:
    return f"follower{i}/target"


def geom_frame(g: GeomInfo, index: int) -> str:
    return f"geom/{g.name or f'geom_{index}'}"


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


def geom_primitives(g: GeomInfo) -> dict[str, list[Any]] | None:
    """The primitives drawing ``g`` in its own frame (MuJoCo geom frame), or ``None`` if not drawn.

    MuJoCo sizes: capsule/cylinder ``(radius, half-length, -)`` with the axis along local z — the
    axis of Foxglove's cylinder too; box: half-extents; sphere: radius; ellipsoid: radii.
    """
    r, h, s3 = (float(v) for v in g.size)
    color = _color(g.rgba)
    ident = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

    def at(x: float, y: float, z: float) -> Pose:
        return Pose(position=Vector3(x=x, y=y, z=z), orientation=ident)

    if g.type == "capsule":
        return {"cylinders": [CylinderPrimitive(pose=at(0, 0, 0), size=Vector3(x=2 * r, y=2 * r, z=2 * h),
                                                bottom_scale=1.0, top_scale=1.0, color=color)],
                "spheres": [SpherePrimitive(pose=at(0, 0, z), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=color)
                            for z in (-h, h)]}
    if g.type == "cylinder":
        return {"cylinders": [CylinderPrimitive(pose=at(0, 0, 0), size=Vector3(x=2 * r, y=2 * r, z=2 * h),
                                                bottom_scale=1.0, top_scale=1.0, color=color)]}
    if g.type == "box":
        return {"cubes": [CubePrimitive(pose=at(0, 0, 0), size=Vector3(x=2 * r, y=2 * h, z=2 * s3), color=color)]}
    if g.type == "sphere":
        return {"spheres": [SpherePrimitive(pose=at(0, 0, 0), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=color)]}
    if g.type == "ellipsoid":
        return {"spheres": [SpherePrimitive(pose=at(0, 0, 0), size=Vector3(x=2 * r, y=2 * h, z=2 * s3),
                                            color=color)]}
    if g.type == "plane":  # (x half-extent, y half-extent, spacing); 0 = infinite: draw 2 m × 2 m
        hx, hy = (r if r > 0 else 1.0), (h if h > 0 else 1.0)
        return {"cubes": [CubePrimitive(pose=at(0, 0, -1e-3), size=Vector3(x=2 * hx, y=2 * hy, z=2e-3),
                                        color=color)]}
    return None


class Scene3D:
    """Builds the ``/tf`` and ``/scene`` messages of a run from its :class:`RunMeta` and the periods.

    Joint frames need ``meta.extra["pivots"]`` and ``["axes"]`` (what ``Plant.drawing_extra``
    gives; default axis +y for a hinge, +x for a slide); the target arrows also ``"arm_length"``.
    Without pivots only the geom frames and the geometry are written.
    """

    def __init__(self, meta: RunMeta) -> None:
        from .recording_rerun import _joint_types, _leader_target_geometry

        self.meta = meta
        self.n = meta.n_followers
        self.types = _joint_types(meta)
        self.slide = np.array([t != "hinge" for t in self.types])
        self.geom_frames = [geom_frame(g, k) for k, g in enumerate(meta.geoms)]
        self._last_pos: np.ndarray | None = None
        self._last_mat: np.ndarray | None = None
        ex = meta.extra
        self.pivots: np.ndarray | None = None
        self.axes: np.ndarray | None = None
        self.target = _leader_target_geometry(meta)  # (pivots, unit axes, rest·L) or None
        try:
            if "pivots" in ex:
                self.pivots = np.asarray(ex["pivots"], dtype=float).reshape(self.n, 3)
                default = np.array([(0.0, 1.0, 0.0) if not s else (1.0, 0.0, 0.0) for s in self.slide])
                axes = np.broadcast_to(np.asarray(ex.get("joint_axis", ex.get("axes", default)), dtype=float),
                                       (self.n, 3)).copy()
                self.axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
        except (TypeError, ValueError):
            self.pivots = self.axes = None  # malformed drawing hints: geometry only

    # -- per period ---------------------------------------------------------------------------
    def joint_transforms(self, ts: Timestamp, values: np.ndarray, frame: Any) -> list[FrameTransform]:
        """``follower<i>/pivot → frame(i)``: rotation by ``values[i]`` about the axis (hinge) or
        translation along it (slide)."""
        assert self.axes is not None
        a = self.axes
        half = 0.5 * np.asarray(values, dtype=float)
        s, c = np.sin(half), np.cos(half)
        out = []
        for i in range(self.n):
            if self.slide[i]:
                tr, q = a[i] * float(values[i]), (0.0, 0.0, 0.0, 1.0)
            else:
                tr, q = (0.0, 0.0, 0.0), (a[i, 0] * s[i], a[i, 1] * s[i], a[i, 2] * s[i], c[i])
            out.append(FrameTransform(timestamp=ts, parent_frame_id=pivot_frame(i + 1), child_frame_id=frame(i + 1),
                                      translation=_vec(tr), rotation=_quat(q)))
        return out

    def transforms(self, ns: int, y: np.ndarray, y_r: float, xpos: np.ndarray, xmat: np.ndarray) -> FrameTransforms:
        """One period's frames: joints and targets, and the geoms whose world pose changed since the
        last call (all of them the first time)."""
        from .recording_rerun import mat_to_quat_xyzw

        ts = timestamp(ns)
        out: list[FrameTransform] = []
        first = self._last_pos is None
        if first and self.pivots is not None:
            out += [FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=pivot_frame(i + 1),
                                   translation=_vec(self.pivots[i]), rotation=Quaternion(x=0, y=0, z=0, w=1))
                    for i in range(self.n)]
        if self.axes is not None:
            out += self.joint_transforms(ts, y, joint_frame)
            out += self.joint_transforms(ts, np.full(self.n, float(y_r)), target_frame)
        if len(self.geom_frames):
            xpos = np.asarray(xpos, dtype=float)
            xmat = np.asarray(xmat, dtype=float).reshape(-1, 9)
            if first:
                moved = np.ones(len(xpos), dtype=bool)
            else:
                assert self._last_mat is not None
                moved = np.any(xpos != self._last_pos, axis=1) | np.any(xmat != self._last_mat, axis=1)
            if moved.any():
                idx = np.flatnonzero(moved)
                quats = mat_to_quat_xyzw(xmat[idx].reshape(-1, 3, 3))
                for j, k in enumerate(idx.tolist()):
                    out.append(FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=self.geom_frames[k],
                                              translation=_vec(xpos[k]), rotation=_quat(quats[j])))
            self._last_pos, self._last_mat = xpos.copy(), xmat.copy()
        else:
            self._last_pos = self._last_mat = np.zeros((0, 3))
        return FrameTransforms(transforms=out)

    # -- once -----------------------------------------------------------------------------------
    def scene(self, ns: int) -> SceneUpdate:
        """The arm geometry and the target arrows (frame-locked: they follow their frames)."""
        ts = timestamp(ns)
        entities = []
        for k, g in enumerate(self.meta.geoms):
            prims = geom_primitives(g)
            if prims is None:
                continue
            entities.append(SceneEntity(timestamp=ts, frame_id=self.geom_frames[k], id=self.geom_frames[k],
                                        frame_locked=True, **prims))
        if self.target is not None and self.axes is not None:
            _, _, rest = self.target  # (N, 3): rest direction times the arm length
            for i in range(self.n):
                length = float(np.linalg.norm(rest[i]))
                head = 0.15 * length
                pose = Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=_quat(_x_to(rest[i])))
                arrow = ArrowPrimitive(pose=pose, shaft_length=length - head, shaft_diameter=0.02 * length,
                                       head_length=head, head_diameter=0.06 * length,
                                       color=Color(r=0.84, g=0.15, b=0.16, a=0.9))
                entities.append(SceneEntity(timestamp=ts, frame_id=target_frame(i + 1), id=f"leader_target/{i + 1}",
                                            frame_locked=True, arrows=[arrow]))
        return SceneUpdate(entities=entities)


# -- the shipped layout -------------------------------------------------------------------------
def foxglove_layout(n_followers: int = 3, tabs: int = 12) -> str:
    """The Foxglove layout (JSON) of ``docs/foxglove-layout.json``: the 3D panel beside one tab per
    follower (the first ``tabs``) with tracking, control & events and weight-norm plots.

    Built with the official ``foxglove.layouts`` types; the weight plots list the paper
    controller's norms ``W_u_1``, ``W_c_1``, ``W_h_1`` (the first backstepping step).
    """
    import foxglove.layouts as fl

    def plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=lab, timestamp_method="receiveTime") for v, lab in series],
            show_legend=True))

    items = []
    for i in range(1, min(n_followers, tabs) + 1):
        s, w = f"/follower/{i}/state", f"/follower/{i}/weights"
        items.append(fl.TabItem(title=f"follower {i}", content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=plot(f"{i}: tracking", [(f"{s}.y", f"y_{i}"), (f"{s}.y_ref", "y_r")])),
            fl.SplitItem(content=plot(f"{i}: control & events", [
                (f"{s}.u", f"u_{i} (held)"), (f"{s}.kappa", f"kappa_{i}"),
                (f"/events{{follower=={i}}}.kappa", "event")])),
            fl.SplitItem(content=plot(f"{i}: weights", [(f"{w}.{k}", k) for k in ("W_u_1", "W_c_1", "W_h_1")])),
        ])))
    three_d = fl.ThreeDeePanel(title="arms", config=fl.ThreeDeeConfig(
        follow_tf=WORLD, fixed_frame=WORLD,
        topics={SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
    ))
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d),
        fl.SplitItem(proportion=3, content=fl.TabContainer(tabs=items)),
    ]))
    return layout.to_json()


def write_layout(path: Path, n_followers: int = 3) -> None:
    import json

    Path(path).write_text(json.dumps(json.loads(foxglove_layout(n_followers)), indent=2) + "\n")


if __name__ == "__main__":  # regenerate the shipped layout: python -m etc_mujoco.recording_foxglove
    write_layout(Path(__file__).resolve().parents[1] / "docs" / "foxglove-layout.json")
