"""MuJoCo's divergence warnings the physics steps watch (:meth:`etc_mujoco.plant.Plant._physics_steps`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .errors import DivergenceError

if TYPE_CHECKING:
    from .plant import Plant

#: MuJoCo's warning counters the loop watches: bad acceleration; |ctrl| > 1e10 or NaN (zeroed by MuJoCo)
BADQACC, BADCTRL = int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADCTRL)


def raise_divergence(plant: "Plant", t: float, warn_before: int, ctrl_before: int) -> None:
    """MuJoCo counted a bad acceleration or a bad control in the step that just ran: stop."""
    warn = plant._warnings
    if warn[BADQACC] > warn_before:
        yd = np.abs(plant.data.qvel[plant.index.dof_adr])
        worst = int(np.argmax(np.where(np.isfinite(yd), yd, np.inf))) + 1
        raise DivergenceError(t, worst, "MuJoCo warning BADQACC (bad acceleration)", "non-finite")
    if warn[BADCTRL] > ctrl_before:
        ctrl = plant._ctrl
        bad = int(np.argmax(~np.isfinite(ctrl) | (np.abs(ctrl) > 1e10))) + 1
        raise DivergenceError(t, bad, "MuJoCo warning BADCTRL (actuator control)", "non-finite or > 1e10")
