"""Checks of a follower model once MuJoCo has compiled it alone: its physics parameters are finite."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..config import show
from ..errors import ModelError

#: Compiled-model arrays that must be finite, and the MJCF element and attribute each comes from:
#: MuJoCo accepts "nan" there with a warning, and the run would only "diverge at t = 0".
_FINITE = (
    ("actuator_gear", mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", "gear"),
    ("actuator_gainprm", mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", "gainprm"),
    ("actuator_biasprm", mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", "biasprm"),
    ("dof_damping", None, "joint", "damping"),
    ("dof_armature", None, "joint", "armature"),
    ("dof_frictionloss", None, "joint", "frictionloss"),
    ("jnt_stiffness", mujoco.mjtObj.mjOBJ_JOINT, "joint", "stiffness"),
    ("body_mass", mujoco.mjtObj.mjOBJ_BODY, "body", "mass"),
    ("body_inertia", mujoco.mjtObj.mjOBJ_BODY, "body", "inertia"),
)


def check_finite_physics(m: mujoco.MjModel, path: Path) -> None:
    """A ModelError naming the element, its name and the attribute when a physics parameter of the
    compiled model is NaN or infinite (tests/system/test_hostile_limits.py, ``gear nan``, ``damping nan``)."""
    for array, obj, element, attr in _FINITE:
        values = np.asarray(getattr(m, array), dtype=float)
        values = values.reshape(values.shape[0], -1) if values.size else values.reshape(0, 1)
        bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
        if bad.size:
            k = int(bad[0])
            if obj is None:  # a dof: name it by its joint
                obj, k = mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[k])
            name = mujoco.mj_id2name(m, obj, k) or f"#{k}"
            value = values[int(bad[0])][~np.isfinite(values[int(bad[0])])][0]
            raise ModelError(f"model {path}: {element} {show(name)} has {attr} = {value}; it must be a finite number")


__all__ = ["check_finite_physics"]
