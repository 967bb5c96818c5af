"""The physics steps of one control period for the common scene, and MuJoCo's divergence warnings.

:meth:`etc_mujoco.plant.Plant.step_period` runs its period's physics steps through
:func:`paper_steps` when every follower is the paper's arm (or ``paper_terms = "on"``) with the
deterministic f, its joints are read through views and no interrupt poll is needed inside the
period — the paper scene and the large chains. It is the general loop of
``Plant._physics_steps`` with those branches decided once: the same numpy operations on the same
arrays in the same order (the same bits), without the per-step tests and attribute lookups
(~10 µs of a paper period's ~200).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
import numpy.typing as npt

from .errors import DivergenceError

if TYPE_CHECKING:
    from .plant import Plant, _Period

#: MuJoCo's warning counters the loop watches: bad acceleration; |ctrl| > 1e10 or NaN (zeroed by MuJoCo)
BADQACC, BADCTRL = int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADCTRL)


def paper_steps(plant: "Plant", ts: npt.NDArray[np.floating], c: "_Period") -> None:
    """The period's physics steps with τ = −f − c ξ + σ ΔW/Δt on every follower (see the module)."""
    m, dta = plant.model, plant.data
    fault, neg_c, sin_u, st = c.fault, c.neg_c, c.sin_u, c.st
    y, yd, qv = plant._y_view, plant._yd_view, plant._qfrc_view
    assert y is not None and yd is not None and qv is not None  # the condition for this loop
    yyd, f, cos_t, tmp = plant._scratch  # θθ̇, f, 0.1 sin t cos(θθ̇), scratch
    warn = plant._warnings
    warn_before, ctrl_before = int(warn[BADQACC]), int(warn[BADCTRL])
    mj_step = mujoco.mj_step
    mul, add, cos, sin, neg = np.multiply, np.add, np.cos, np.sin, np.negative
    for k, (det_k, fault_k, noise_k) in enumerate(plant._rows):
        mul(y, yd, yyd)  # θ θ̇
        cos(yyd, cos_t)  # f = θ̇² sin θ + 0.1 sin t cos(θ θ̇)
        mul(st[k], cos_t, cos_t)
        mul(yd, yd, f)
        sin(y, tmp)
        mul(f, tmp, f)
        add(f, cos_t, f)
        neg(f, det_k)  # deterministic = −f
        if fault:  # fault = −c ξ, ξ = 10 (θ θ̇ + sin u) + 8
            add(yyd, sin_u, tmp)
            mul(10.0, tmp, tmp)
            add(tmp, 8.0, tmp)
            mul(neg_c[k], tmp, fault_k)
        add(det_k, fault_k, qv)
        add(qv, noise_k, qv)
        mj_step(m, dta)
        if warn[BADQACC] != warn_before or warn[BADCTRL] != ctrl_before:
            raise_divergence(plant, float(ts[k]), warn_before, ctrl_before)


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
