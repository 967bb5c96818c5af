"""The visible geoms of a compiled scene and the drawing hints the recorders need (:class:`~etc_mujoco.plant.plant.Plant`).

Recording-side helpers, kept out of the plant's physics: which geoms are drawn (those MuJoCo's own
viewer shows by default: a visible group and a colour with alpha > 0), which follower each belongs
to and how it moves (``GeomInfo.attach``), the triangles of the mesh geoms, and the joint anchors,
axes and reach of every follower for drawing the leader's target.
"""

from __future__ import annotations

import hashlib

import mujoco
import numpy as np
import numpy.typing as npt

from ..records import GeomInfo, MeshData
from .follower_index import FollowerIndex, object_name

_GEOM_TYPES = {int(v): k.removeprefix("mjGEOM_").lower() for k, v in mujoco.mjtGeom.__members__.items()}
#: MuJoCo's geom rgba default: a geom with a material and this rgba takes the material's colour.
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)


def geom_rgba(m: mujoco.MjModel, g: int) -> npt.NDArray[np.float32]:
    """The colour MuJoCo draws geom ``g`` in: its rgba, or its material's when the rgba is left at
    the default (what ``mjv_updateScene`` gives; tests/test_meshes.py checks it against that)."""
    rgba = m.geom_rgba[g]
    if m.geom_matid[g] >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        return m.mat_rgba[m.geom_matid[g]]
    return rgba


def visible_geoms(
    m: mujoco.MjModel, joint_id: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], tuple[GeomInfo, ...]]:
    """Ids and :class:`GeomInfo` of every geom MuJoCo's viewer draws by default — a group switched
    on in a default ``MjvOption`` (0–2), alpha > 0 (``joint_id``: each follower's joint)."""
    shown = np.asarray(mujoco.MjvOption().geomgroup, dtype=bool)
    ids, infos = [], []
    for g in range(m.ngeom):
        rgba = geom_rgba(m, g)
        if rgba[3] == 0 or not shown[min(max(int(m.geom_group[g]), 0), len(shown) - 1)]:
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
                rgba=tuple(float(x) for x in rgba),  # type: ignore[arg-type]
                attach=geom_attach(m, joint_id, int(m.geom_bodyid[g]), follower),
                body=int(m.geom_bodyid[g]),
            )
        )
    return np.asarray(ids, dtype=np.int64), tuple(infos)


def geom_meshes(m: mujoco.MjModel, geom_ids: npt.NDArray[np.int64]) -> tuple[MeshData | None, ...]:
    """The :class:`MeshData` each of ``geom_ids`` draws (``None`` for a primitive), read from the
    compiled model (``geom_dataid``, ``mesh_vert``, ``mesh_face``); ``()`` when none is a mesh.

    Meshes with the same vertices and faces (a mesh used by several geoms, the followers' copies of
    one model's mesh) give one shared object, so a recorder converts each once.
    """
    out: list[MeshData | None] = []
    by_content: dict[bytes, MeshData] = {}
    for g in np.asarray(geom_ids).tolist():
        k = int(m.geom_dataid[g])
        if int(m.geom_type[g]) != mujoco.mjtGeom.mjGEOM_MESH or k < 0:
            out.append(None)
            continue
        v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
        f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
        vert, face = m.mesh_vert[v0 : v0 + nv], m.mesh_face[f0 : f0 + nf]
        key = hashlib.sha256(vert.tobytes() + b"|" + face.tobytes()).digest()
        if key not in by_content:
            by_content[key] = merged_mesh(object_name(m, mujoco.mjtObj.mjOBJ_MESH, k), vert, face)
        out.append(by_content[key])
    return tuple(out) if any(x is not None for x in out) else ()


def merged_mesh(name: str, vert: npt.NDArray[np.float32], face: npt.NDArray[np.int32]) -> MeshData:
    """The mesh with each repeated vertex position kept once (its first occurrence, in order) and
    the faces renumbered: the same triangles (tests/test_meshes.py compares them corner by corner)."""
    rows = np.ascontiguousarray(vert, dtype=np.float32)
    key = rows.view(np.dtype((np.void, rows.dtype.itemsize * 3))).ravel()  # one bytes key per row
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first)  # unique rows by first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    faces = rank[inverse.reshape(-1)][np.asarray(face)].astype(np.int32)
    return MeshData(name=name, vertices=rows[first[order]], faces=faces)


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
