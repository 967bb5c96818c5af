"""Mesh geoms in the recordings, shared by the MCAP and rerun views.

A mesh geom is drawn with the triangles MuJoCo compiled (:class:`~etc_mujoco.records.MeshData`:
``RunMeta.meshes``), converted once per run: a Foxglove ``TriangleListPrimitive`` in the one
``/scene`` message, a rerun ``Mesh3D`` logged static. A file holds at most :data:`MESH_TRIANGLES`
triangles; a mesh geom beyond that budget is drawn as the box that bounds its vertices (so a scene
of many mesh robots stays a reasonable size; docs/recordings.md says which).

The geoms of one body move as one: a moving mesh geom is drawn relative to the first moving mesh
geom of its body (its *anchor*, :func:`body_anchors`), so a recording carries one pose per moving
body and period instead of one per geom.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..records import MeshData, RunMeta

#: Triangles a recording file holds at most; mesh geoms beyond it are drawn as bounding boxes.
MESH_TRIANGLES = 1_000_000


def within_budget(triangles: Sequence[int], budget: int | None = None) -> list[bool]:
    """For meshes written in this order with these triangle counts: which are written as triangles —
    the longest prefix within ``budget`` (default :data:`MESH_TRIANGLES`), so the first followers
    are drawn whole and every mesh after the first that does not fit is a box."""
    limit = MESH_TRIANGLES if budget is None else budget
    used, out = 0, []
    for n in triangles:
        used += int(n)
        out.append(used <= limit)
    return out


def drawn_as_triangles(meta: RunMeta, budget: int | None = None) -> list[bool]:
    """Per geom of ``meta``: written with its triangles (a mesh within the budget, every geom
    writing its own copy, in geom order); ``False`` for primitives and for meshes beyond it."""
    meshes = meta.meshes or (None,) * len(meta.geoms)
    fits = iter(within_budget([len(m.faces) for m in meshes if m is not None], budget))
    return [m is not None and next(fits) for m in meshes]


def bounding_box(mesh: MeshData) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(centre, half-extents) [m] of the axis-aligned box around the vertices, in the geom frame."""
    v = np.asarray(mesh.vertices, dtype=float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def vertex_normals(mesh: MeshData) -> npt.NDArray[np.float32]:
    """Unit normals per vertex: the sum of the normals of the faces around it, each weighted by
    its area (the cross product of two edges), normalised; zero for a vertex of no face.
    Rerun shades a mesh only with normals given."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.intp)
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    acc = np.zeros_like(v)
    for corner in range(3):
        np.add.at(acc, f[:, corner], face_n)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0).astype(np.float32)


def body_anchors(meta: RunMeta) -> list[int]:
    """Per geom: the index of the geom it is drawn relative to — for a moving mesh geom (of a
    follower, ``attach != "world"``) the first moving mesh geom of the same follower and body,
    for every other geom itself."""
    meshes = meta.meshes or (None,) * len(meta.geoms)
    first: dict[tuple[int, int], int] = {}
    out = []
    for k, (g, mesh) in enumerate(zip(meta.geoms, meshes)):
        if mesh is None or g.follower <= 0 or g.attach == "world" or g.body < 0:
            out.append(k)
        else:
            out.append(first.setdefault((g.follower, g.body), k))
    return out


def relative_pose(
    anchor_pos: Any, anchor_rot: Any, pos: Any, rot: Any
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A pose (``pos``, 3×3 ``rot``, world) in the frame of the anchor pose: (Rₐᵀ(p − pₐ), RₐᵀR)."""
    ra = np.asarray(anchor_rot, dtype=float).reshape(3, 3)
    p = ra.T @ (np.asarray(pos, dtype=float) - np.asarray(anchor_pos, dtype=float))
    return p, ra.T @ np.asarray(rot, dtype=float).reshape(3, 3)


class FoxgloveMeshes:
    """``TriangleListPrimitive`` parts of each mesh, built once per mesh (the points and indices of a
    mesh drawn by several geoms are converted once)."""

    def __init__(self) -> None:
        self._parts: dict[int, tuple[list[Any], list[int]]] = {}

    def triangles(self, mesh: MeshData, pose: Any, color: Any) -> Any:
        from foxglove.messages import Point3, TriangleListPrimitive

        parts = self._parts.get(id(mesh))
        if parts is None:
            points = [Point3(x=x, y=y, z=z) for x, y, z in np.asarray(mesh.vertices, dtype=float).tolist()]
            parts = self._parts[id(mesh)] = (points, np.asarray(mesh.faces).reshape(-1).tolist())
        return TriangleListPrimitive(pose=pose, points=parts[0], color=color, indices=parts[1])


def rerun_mesh(mesh: MeshData, rgba: tuple[float, float, float, float], normals: dict[int, Any]) -> Any:
    """A rerun ``Mesh3D`` of ``mesh`` in one colour (``normals``: a cache of :func:`vertex_normals`
    by mesh, filled here)."""
    import rerun as rr

    n = normals.get(id(mesh))
    if n is None:
        n = normals[id(mesh)] = vertex_normals(mesh)
    return rr.Mesh3D(
        vertex_positions=mesh.vertices,
        triangle_indices=mesh.faces,
        vertex_normals=n,
        albedo_factor=[int(round(255 * c)) for c in rgba],
    )
