"""Before the run: the reference and the initial poses inside each follower joint's range.

:func:`check_ranges` raises one line (a :class:`~etc_mujoco.errors.ConfigError`, exit 2) naming
the numbers and the setting that fixes it when y_r(t) leaves a limited joint's range over the
run, when the reference's amplitude is 0 for a shape that moves, or when a follower's initial
pose θ_i(0) = home + ``scene.theta0`` lies outside the range (tests/test_real_robots.py).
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
        if not lo <= y0[i] <= hi:
            home = float(plant.home_y[i])
            raise ConfigError(
                f"{who}: follower {i + 1} would start at {y0[i]:.4g} {pos_u} (home {home:.4g} + scene.theta0 "
                f"{y0[i] - home:.4g}), outside the joint's range [{lo:.4g}, {hi:.4g}] {pos_u}: set scene.theta0 "
                "to offsets from the home pose that stay inside it"
            )


__all__ = ["check_ranges"]
