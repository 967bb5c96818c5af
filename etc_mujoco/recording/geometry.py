"""Geometry shared by the rerun and Foxglove views: rotation matrices to quaternions, the joint
types of a run, and the leader-target arrows (from each pivot to where y_r puts the tip)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..records import RunMeta


def mat_to_quat_xyzw(mat: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rotation matrices ``(..., 3, 3)`` → unit quaternions ``(..., 4)`` in rerun's (x, y, z, w) order.

    Shepperd's method, vectorized: take the largest of 4w², 4x², 4y², 4z² (from the trace and the
    diagonal) as the pivot, e.g. for w: :math:`w = \\tfrac12\\sqrt{1 + \\operatorname{tr} R}`,
    :math:`x = (R_{21} - R_{12}) / 4w`, … — numerically safe for every rotation. Used instead of
    ``Transform3D(mat3x3=...)`` because rerun converts a column of matrices one by one.
    """
    m = np.asarray(mat, dtype=float)
    r00, r01, r02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    r10, r11, r12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    r20, r21, r22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    pivot = np.argmax(np.stack([r00 + r11 + r22, r00, r11, r22], axis=-1), axis=-1)
    if not pivot.any():  # the usual case (every rotation below a half turn): only the w pivot
        q = np.stack([r21 - r12, r02 - r20, r10 - r01, 1 + r00 + r11 + r22], axis=-1)
        return q / np.linalg.norm(q, axis=-1, keepdims=True)
    # rows: candidate (x, y, z, w) for each pivot w, x, y, z, each scaled by 4·pivot
    cand = np.stack(
        [
            np.stack([r21 - r12, r02 - r20, r10 - r01, 1 + r00 + r11 + r22], axis=-1),
            np.stack([1 + r00 - r11 - r22, r01 + r10, r02 + r20, r21 - r12], axis=-1),
            np.stack([r01 + r10, 1 - r00 + r11 - r22, r12 + r21, r02 - r20], axis=-1),
            np.stack([r02 + r20, r12 + r21, 1 - r00 - r11 + r22, r10 - r01], axis=-1),
        ],
        axis=-2,
    )  # (..., 4, 4)
    q = np.take_along_axis(cand, pivot[..., None, None], axis=-2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def leader_target_geometry(meta: RunMeta) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(pivots, axis·L, rest·L)`` from ``meta.extra``, each ``(N, 3)``; ``None`` when absent.

    Keys: ``"pivots"`` (N, 3) [m] and ``"arm_length"`` (scalar or (N,)) [m] are required;
    ``"joint_axis"`` or ``"axes"`` ((3,) or (N, 3), world frame; default y for a hinge, x for a
    slide) and
    ``"rest_direction"`` ((3,) or (N, 3), default −z: the arm hangs down at y = 0) are optional.
    """
    ex = meta.extra
    if "pivots" not in ex or "arm_length" not in ex:
        return None
    n = meta.n_followers
    try:
        pivots = np.asarray(ex["pivots"], dtype=float).reshape(n, 3)
        length = np.broadcast_to(np.asarray(ex["arm_length"], dtype=float), (n,))
        default_axis = np.array([(0.0, 1.0, 0.0) if jt == "hinge" else (1.0, 0.0, 0.0) for jt in joint_types(meta)])
        axis_hint = ex.get("joint_axis", ex.get("axes", default_axis))  # plant.drawing_extra() says "axes"
        axis = np.broadcast_to(np.asarray(axis_hint, dtype=float), (n, 3)).copy()
        rest = np.broadcast_to(np.asarray(ex.get("rest_direction", (0.0, 0.0, -1.0)), dtype=float), (n, 3)).copy()
    except (TypeError, ValueError):
        return None  # malformed optional drawing hints: skip the target rather than fail the run
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    rest /= np.linalg.norm(rest, axis=1, keepdims=True)
    return pivots, axis, rest * length[:, None]


def joint_types(meta: RunMeta) -> list[str]:
    """``"hinge"``/``"slide"`` per follower (``meta.extra["joint_types"]`` in a mixed scene)."""
    types = meta.extra.get("joint_types")
    if isinstance(types, (list, tuple)) and len(types) == meta.n_followers:
        return [str(t) for t in types]
    return [meta.joint_type] * meta.n_followers


def target_vectors(
    y_r: np.ndarray, pivots: np.ndarray, axis: np.ndarray, rest: np.ndarray, joint_type: str | list[str]
) -> np.ndarray:
    """Arrow vectors ``(T, N, 3)`` from each pivot to the tip position commanded by y_r.

    Hinge: Rodrigues' rotation of the rest vector r about the unit axis a by θ = y_r,

    .. math:: v = r\\cos θ + (a × r)\\sin θ + a (a · r)(1 − \\cos θ)

    Slide: the rest vector displaced along the axis, v = r + y_r a.
    """
    th = np.asarray(y_r, dtype=float)[:, None, None]  # (T, 1, 1)
    n = rest.shape[0]
    types = [joint_type] * n if isinstance(joint_type, str) else list(joint_type)
    slide = np.array([t != "hinge" for t in types])[None, :, None]  # (1, N, 1)
    cross = np.cross(axis, rest)[None]
    dot = np.sum(axis * rest, axis=1)[None, :, None]
    hinge_v = rest[None] * np.cos(th) + cross * np.sin(th) + axis[None] * dot * (1 - np.cos(th))
    return np.where(slide, rest[None] + th * axis[None], hinge_v)
