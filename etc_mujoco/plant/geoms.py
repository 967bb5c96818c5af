"""The visible geoms of a compiled scene and the drawing hints the recorders need (:class:`~etc_mujoco.plant.plant.Plant`).

Recording-side helpers, kept out of the plant's physics: which geoms are drawn (alpha > 0), which
follower each belongs to and how it moves (``GeomInfo.attach``), and the joint anchors, axes and
reach of every follower for drawing the leader's target.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from ..records import GeomInfo
from .follower_index import FollowerIndex, object_name

_GEOM_TYPES = {int(v): k.removeprefix("mjGEOM_").lower() for k, v in mujoco.mjtGeom.__members__.items()}


def visible_geoms(
    m: mujoco.MjModel, joint_id: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], tuple[GeomInfo, ...]]:
    """Ids and :class:`GeomInfo` of every geom with alpha > 0 (``joint_id``: each follower's joint)."""
    ids, infos = [], []
    for g in range(m.ngeom):
        if m.geom_rgba[g, 3] == 0:
            continue
        name = object_name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        follower = (
            int(name[1 : name.index("/")])
            if name.startswith("f") and "/" in name and name[1 : name.index("/")].isdigit()
            else 0
        )
        ids.append(g)
        infos.append(
            GeomInfo(
                name=name,
                follower=follower,
                type=_GEOM_TYPES.get(int(m.geom_type[g]), "?"),
                size=tuple(float(x) for x in m.geom_size[g]),  # type: ignore[arg-type]
                rgba=tuple(float(x) for x in m.geom_rgba[g]),  # type: ignore[arg-type]
                attach=geom_attach(m, joint_id, int(m.geom_bodyid[g]), follower),
            )
        )
    return np.asarray(ids, dtype=np.int64), tuple(infos)


def geom_attach(m: mujoco.MjModel, joint_id: npt.NDArray[np.int64], body: int, follower: int) -> str:
    """GeomInfo.attach: walk up from ``body``; "joint" if the follower's joint body is reached
    before any other joint, "world" if the world is, else "free" (recordings only)."""
    joint_body = int(m.jnt_bodyid[joint_id[follower - 1]]) if follower > 0 else -1
    while body != 0:
        if body == joint_body:
            return "joint"
        if m.body_jntnum[body] > 0:
            return "free"
        body = int(m.body_parentid[body])
    return "world"


def drawing_extra(
    m: mujoco.MjModel, idx: FollowerIndex, geom_ids: npt.NDArray[np.int64], geoms: tuple[GeomInfo, ...]
) -> dict[str, object]:
    """Joint anchors, axes and the reach of each follower, for drawing the leader's target.

    Evaluated on a scratch ``MjData`` at the model's reference configuration (``qpos0``), so
    the result does not depend on the simulation state and the kinematics are computed.
    """
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    anchors = d.xanchor[idx.joint_id].copy()
    axes = d.xaxis[idx.joint_id].copy()
    reach = []
    for i in range(len(idx.joint_id)):
        pts = [d.geom_xpos[g] for g, info in zip(geom_ids, geoms) if info.follower == i + 1]
        reach.append(max((float(np.linalg.norm(p - anchors[i])) for p in pts), default=1.0))
    return {
        "pivots": anchors.tolist(),
        "axes": axes.tolist(),
        "arm_length": reach,
        "joint_type": idx.joint_type,
        "joint_types": list(idx.joint_types),
    }
