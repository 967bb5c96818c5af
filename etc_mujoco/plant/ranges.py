"""Before the run: the reference and the initial poses inside each follower joint's range.

:func:`check_ranges` raises one line (a :class:`~etc_mujoco.errors.ConfigError`, exit 2) naming
the numbers and the setting that fixes it when y_r(t) leaves a limited joint's range over the
run, or when the reference's amplitude is 0 for a shape that moves; :func:`start_positions`
moves an initial pose θ_i(0) = home + ``scene.theta0`` that lies outside the range inside it,
with a note (tests/test_real_robots.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..problem.reference import Reference
from ..records import joint_units

FloatArray = npt.NDArray[np.float64]


def check_ranges(plant, reference: Reference, y0: FloatArray, duration: float, dt: float) -> None:
    """Raise a ConfigError when the reference or an initial pose leaves a follower joint's range.

    ``plant`` is the run's :class:`~etc_mujoco.plant.plant.Plant`, ``reference`` the resolved leader,
    ``y0`` ``(N,)`` the initial joint positions, y_r sampled every ``dt`` over ``duration``.
    """
    cfg = reference.cfg
    amplitude, offset = reference.resolved_amplitude(), reference.resolved_offset()
    if cfg.shape != "constant" and amplitude == 0:
        raise ConfigError(
            f"the reference's amplitude is 0 (leader.amplitude = {cfg.amplitude!r}, offset {offset:g}): the "
            "follower would not move; set leader.amplitude to a number > 0, or leader.offset inside the "
            "joint's range (leader.offset=auto: the home pose)"
        )
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    y = np.broadcast_to(np.asarray(reference(t)[0], float), t.shape)
    low, high = float(y.min()), float(y.max())
    m, idx = plant.model, plant.index
    for i, j in enumerate(idx.joint_id):
        if not m.jnt_limited[j]:
            continue
        lo, hi = (float(x) for x in m.jnt_range[j])
        pos_u, _ = joint_units(idx.joint_types[i] if idx.joint_types else idx.joint_type)
        who = f"{Path(plant.model_paths[i]).name} joint {idx.joint_names[i].split('/', 1)[-1]!r}"
        if low < lo or high > hi:
            raise ConfigError(
                f"{who}: the reference spans {low:.4g} … {high:.4g} {pos_u} (offset {offset:.4g}, amplitude "
                f"{amplitude:.4g}) but the joint's range is [{lo:.4g}, {hi:.4g}] {pos_u}: lower leader.amplitude "
                "or move leader.offset inside the range (leader.offset=auto: the home pose)"
            )


#: A start that home + ``scene.theta0`` puts outside its joint's range is moved this share of the
#: range's width inside it.
START_MARGIN_SHARE = 0.05


def start_positions(plant, offsets: FloatArray) -> tuple[FloatArray, list[str]]:
    """θ_i(0) = home_i + ``offsets_i`` ``(N,)`` (``scene.theta0``), each moved START_MARGIN_SHARE of
    the range's width inside its joint's range when it falls outside it; one note per moved follower."""
    m, idx = plant.model, plant.index
    y0 = plant.qpos_home[idx.qpos_adr] + np.asarray(offsets, float)
    notes: list[str] = []
    for i, j in enumerate(idx.joint_id):
        lo, hi = (float(x) for x in m.jnt_range[j])
        if not m.jnt_limited[j] or lo <= y0[i] <= hi:
            continue
        margin = START_MARGIN_SHARE * (hi - lo)
        moved = min(max(float(y0[i]), lo + margin), hi - margin)
        pos_u, _ = joint_units(idx.joint_types[i] if idx.joint_types else idx.joint_type)
        notes.append(
            f"{Path(plant.model_paths[i]).name} joint {idx.joint_names[i].split('/', 1)[-1]!r}: follower {i + 1} "
            f"would start at {y0[i]:.4g} {pos_u} (home + scene.theta0 {offsets[i]:.4g}), outside the joint's range "
            f"[{lo:.4g}, {hi:.4g}] {pos_u}: it starts at {moved:.4g} (scene.theta0 sets the offsets from home)"
        )
        y0[i] = moved
    return y0, notes


__all__ = ["START_MARGIN_SHARE", "check_ranges", "start_positions"]
