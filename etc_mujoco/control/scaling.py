"""How each RBF network's inputs are put onto its centres (``controller.rbf_inputs``).

The paper gives no input scaling (docs/paper-map.md#rbf-inputs). Every centre lies on the diagonal
of [−span, span]^d and every node has width b = 1, so a network only responds where its inputs are
within a few units of each other and of the centres.

* ``raw`` (default, the paper's literal reading): the signals go in as they are. On the paper's
  chirp that leaves some networks blind: under ``tuned`` the step-2 identifier is fed u_f ≈ 200
  (an acceleration in rad/s²), about 100 widths from the nearest centre, so its basis is ≈ 0 at
  every period and the identifier (and the low-pass filter feeding it) can do nothing.
* ``scaled``: every input is multiplied by span/R before the basis, R its range:

  ==========  ==========================  =============================================
  input       range R                     from
  ==========  ==========================  =============================================
  y_i, z_1    R_y = max_t |y_r|           the leader's amplitude (Assumption 1: known)
  v_i, ẏ_i,   R_v = max(max_t |ẏ_r|,      the leader's speed, or the speed the error
  z_2         ζ_1 R_y)                    feedback asks for (a set point has ẏ_r = 0)
  u_f         R_u = 𝓤 · max(max_t |ÿ_r|,  the acceleration the leader needs (or the
              ζ_2 R_v)                    feedback asks for), in controller units: 𝓤 =
                                          nominal_inertia when u is a torque, 1 when it
                                          is an acceleration (``input_gain``)
  ==========  ==========================  =============================================

  so that a signal moving over its range moves over the centres. The ranges use what the
  controller already knows (the leader, its gains and the nominal inertia), never the true plant.

The ranges are computed once per run from the leader sampled at every control period
(:meth:`InputRanges.from_leader`); :mod:`etc_mujoco.sim` builds them and hands them to
:func:`~etc_mujoco.control.make_controller`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..config import ControllerConfig
from .base import FloatArray

if TYPE_CHECKING:
    from ..config import RunConfig
    from ..problem.reference import Reference

#: Smallest position range [rad or m]: a leader at rest at 0 still gets a finite scale.
MIN_RANGE_Y = 0.1


@dataclass(frozen=True)
class InputRanges:
    """Ranges R_y [rad or m], R_v [rad/s or m/s] and R_u [controller units] of the network inputs."""

    y: float
    v: float
    u: float

    @classmethod
    def from_leader(
        cls, y_r: npt.ArrayLike, y_r_dot: npt.ArrayLike, y_r_ddot: npt.ArrayLike, cfg: ControllerConfig
    ) -> InputRanges:
        """The ranges of the table above from the leader sampled over the run."""
        zeta = tuple(cfg.zeta) * 2 if len(cfg.zeta) == 1 else tuple(cfg.zeta)
        r_y = max(float(np.max(np.abs(y_r))), MIN_RANGE_Y)
        r_v = max(float(np.max(np.abs(y_r_dot))), zeta[0] * r_y)
        r_a = max(float(np.max(np.abs(y_r_ddot))), zeta[1] * r_v)
        # with u a torque, its scale is the nominal inertia's ("auto": left at 1, the model is not known here)
        unit = cfg.nominal_inertia if cfg.input_gain == "torque" and not isinstance(cfg.nominal_inertia, str) else 1.0
        return cls(y=r_y, v=r_v, u=unit * r_a)

    def factors(self, span: float) -> tuple[FloatArray, FloatArray]:
        """Multipliers span/R of χ_1 = (z_1, y, v) and χ_2 = (z_2, y, ẏ, u_f), shaped ``(3, 1)``, ``(4, 1)``."""
        f1 = np.array([span / self.y, span / self.y, span / self.v])[:, None]
        f2 = np.array([span / self.v, span / self.y, span / self.v, span / self.u])[:, None]
        return f1, f2

    def as_dict(self) -> dict[str, float]:
        return {"y": self.y, "v": self.v, "u": self.u}


def run_input_ranges(cfg: RunConfig, reference: Reference | None = None) -> InputRanges:
    """The ranges of a run: its leader sampled at every control period t_k = k·Δt (as the loop does);
    ``reference``: the run's leader with its model-derived amplitude/offset resolved (default: from cfg)."""
    from ..problem.reference import Reference

    ref = reference if reference is not None else Reference(cfg.leader)
    t: FloatArray = np.arange(cfg.sim.n_steps, dtype=np.float64) * cfg.sim.control_dt
    y, yd, ydd = (np.broadcast_to(np.asarray(a, float), t.shape) for a in ref(t))
    return InputRanges.from_leader(y, yd, ydd, cfg.controller)
