"""Data handed from the simulation loop to recorders: static run metadata and one record per period.

The loop builds one :class:`RunMeta` before the first step and one :class:`StepRecord` per control
period. Recorders (``etc_mujoco.recording.factory``) must not keep references to the arrays of a
``StepRecord`` beyond the call (the loop may reuse buffers): copy what they buffer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .control.base import ControlOutput, Observation

FloatArray = npt.NDArray[np.float64]

#: (output unit, joint-force unit) of a follower by joint type; summary.json's ``joint_type``
#: is ``"mixed"`` for a scene of both, which names both.
JOINT_UNITS = {"hinge": ("rad", "N·m"), "slide": ("m", "N")}


def joint_units(joint_type: str) -> tuple[str, str]:
    """``("rad", "N·m")`` for ``"hinge"``, ``("m", "N")`` for ``"slide"``, both for anything else."""
    return JOINT_UNITS.get(joint_type, ("rad or m", "N·m or N"))


@dataclass(frozen=True)
class GeomInfo:
    """One visible MuJoCo geom, for drawing.

    Attributes:
        name: geom name in the compiled scene (prefixed per follower, e.g. ``"f1/arm/link"``).
        follower: 1-based follower owning it, 0 for scene geometry (floor, ...).
        type: MuJoCo geom type name: ``"capsule"``, ``"box"``, ``"sphere"``, ``"cylinder"``,
            ``"ellipsoid"``, ``"plane"``, ``"mesh"``.
        size: MuJoCo ``geom_size`` (3,) — capsule/cylinder: (radius, half-length, -);
            box: half-extents; sphere: (radius, -, -).
        rgba: colour (4,), 0..1.
        attach: what the geom moves with: ``"joint"`` — rigidly attached to the body of its
            follower's actuated joint (it moves with y_i only); ``"world"`` — no joint between it
            and the world (it never moves); ``"free"`` — anything else (e.g. behind a passive joint).
        body: MuJoCo id of the body it belongs to (the geoms of one body move as one), -1 unknown.
    """

    name: str
    follower: int
    type: str
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    attach: str = "free"
    body: int = -1


@dataclass(frozen=True, eq=False)
class MeshData:
    """The triangles of one compiled MuJoCo mesh, in the frame of every geom that draws it.

    Attributes:
        name: the mesh's name in the compiled scene.
        vertices: ``(V, 3)`` float32 [m] — MuJoCo's ``mesh_vert`` with each repeated position kept
            once (the compiler repeats a position for each of its normals or texture coordinates).
        faces: ``(F, 3)`` int32 triangles, 0-based indices into ``vertices``, MuJoCo's winding.
    """

    name: str
    vertices: npt.NDArray[np.float32]
    faces: npt.NDArray[np.int32]


@dataclass(frozen=True)
class RunMeta:
    """Static information about a run, logged once.

    Attributes:
        config_toml: the resolved configuration as TOML text.
        config_hash: SHA-256 of ``config_toml``.
        versions: package versions and git commit, e.g. ``{"mujoco": "4.0.1", "git": "abc123"}``.
        n_followers: N.
        order: backstepping order n (length of each ``z`` row).
        weight_names: keys of :attr:`ControlOutput.weights`, in order.
        control_dt: control period [s].
        duration: simulated duration [s].
        joint_type: ``"hinge"`` or ``"slide"`` — the unit of y is rad or m.
        geoms: visible geometry, in the order of :attr:`StepRecord.geom_xpos` rows.
        adjacency: (N, N) adjacency matrix; pinning: (N,) leader gains.
        extra: drawing hints (``Plant.drawing_extra``: pivots, axes, arm lengths, joint types).
        record_every: K (``record.every``): recorders write every K-th control period (periods
            0, K, 2K, …) and every event of every period.
        meshes: per geom of :attr:`geoms` (same order) the :class:`MeshData` it draws, ``None`` for
            a primitive; empty when no geom is a mesh. Geoms drawing the same triangles (also the
            followers' copies of one mesh) share one object.
    """

    config_toml: str
    config_hash: str
    versions: dict[str, str]
    n_followers: int
    order: int
    weight_names: tuple[str, ...]
    control_dt: float
    duration: float
    joint_type: str
    geoms: tuple[GeomInfo, ...]
    adjacency: FloatArray
    pinning: FloatArray
    extra: dict[str, object] = field(default_factory=dict)
    record_every: int = 1
    meshes: tuple[MeshData | None, ...] = ()


@dataclass
class StepRecord:
    """One control period, recorded at the period's start time ``t`` (after the controller ran).

    Attributes:
        t: simulation time [s].
        obs: the observation the controller saw.
        out: the controller's output for this period.
        disturbance: torques injected over the period, averaged over its physics steps, keyed
            ``"deterministic"`` (f), ``"fault"`` (c ξ), ``"noise"`` (Wiener), each ``(N,)``.
        applied: torque MuJoCo actually applied (after actuator clipping), ``(N,)``.
        saturated: whether the actuator clipped the command, ``(N,)`` bool.
        geom_xpos: world positions of :attr:`RunMeta.geoms`, ``(G, 3)`` [m] — on recorded periods
            (index a multiple of :attr:`RunMeta.record_every`) only; ``(0, 3)`` on the others.
        geom_xmat: world rotation matrices, row-major, ``(G, 9)`` (``(0, 9)`` when not recorded).
    """

    t: float
    obs: Observation
    out: ControlOutput
    disturbance: dict[str, FloatArray]
    applied: FloatArray
    saturated: npt.NDArray[np.bool_]
    geom_xpos: FloatArray
    geom_xmat: FloatArray
