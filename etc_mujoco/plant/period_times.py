"""The time-only constants of a control period, computed for a block of periods at once.

:meth:`etc_mujoco.plant.plant.Plant.step_period` needs, for the physics steps t_k = t_0 + k Δt of a
period, 0.1 sin t_k (the paper's f) and the fault factor −c_i(t_k) = −(1 − e^{−μ_i (t_k − T_0,i)})
(0 before T_0,i). They depend on time only, so :class:`TimeTable` forms them for the next
``block`` periods in one numpy call each instead of ~10 calls per period. Every entry is the same
elementwise operation on the same doubles as the per-period formula (numpy's ufuncs give an
element the same bits wherever it sits in an array), and a period's ``t_0`` is used only when it
equals the grid time ``k · control_dt`` the block was formed from bit for bit; any other ``t_0``
(a caller stepping off the grid) gets its constants from that ``t_0`` alone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Entries (periods × physics steps × followers) of one block of fault factors.
BLOCK_ENTRIES = 1 << 16
#: At most this many periods per block.
BLOCK_PERIODS = 100


class PeriodTimes(NamedTuple):
    """The time-only constants of one period."""

    ts: npt.NDArray[np.floating]  #: (n_sub,) t_k = t_0 + k Δt
    fault: bool  #: some follower's fault has started by the period's last step
    neg_c: FloatArray  #: (n_sub, N) −c_i(t_k) when ``fault``
    st: list[float]  #: 0.1 sin t_k per step (empty unless f is computed)


class TimeTable:
    """:class:`PeriodTimes` of consecutive periods, formed ``block`` periods at a time.

    Args:
        control_dt: the control period [s] (grid times are ``k * control_dt``).
        sub_t: ``(n_sub,)`` offsets k Δt of the physics steps in a period.
        fault_t0, neg_mu: per-follower fault onset T_0 and −μ, ``(N,)``.
        fault_on: some follower receives the fault term.
        need_f: the paper's f is computed (its 0.1 sin t_k is needed).
    """

    def __init__(
        self,
        control_dt: float,
        sub_t: npt.NDArray[np.floating],
        fault_t0: FloatArray,
        neg_mu: FloatArray,
        *,
        fault_on: bool,
        fault_start: float,
        need_f: bool,
    ) -> None:
        self.dt, self.sub_t = control_dt, sub_t
        self.fault_t0, self.neg_mu = fault_t0, neg_mu
        self.fault_on, self.fault_start, self.need_f = fault_on, fault_start, need_f
        n_sub, n = sub_t.shape[0], fault_t0.shape[0]
        self.block = max(1, min(BLOCK_PERIODS, BLOCK_ENTRIES // max(1, n_sub * n)))
        self._t0: list[float] = []  # the grid times t_0 of the current block
        self._pos = 0
        self._none = np.zeros((0, n))

    def period(self, t0: float) -> PeriodTimes:
        """The constants of the period that starts at ``t0``."""
        j = self._pos
        if j >= len(self._t0) or self._t0[j] != t0:
            self._fill(t0)
            j = 0
        self._pos = j + 1
        ts = self._ts[j]
        fault = bool(self.fault_on and ts[-1] >= self.fault_start)
        neg_c = self._neg_c[j] if fault else self._none
        return PeriodTimes(ts=ts, fault=fault, neg_c=neg_c, st=self._st[j] if self.need_f else [])

    def _fill(self, t0: float) -> None:
        """The block of periods from ``t0``: the grid's next ``block`` periods when ``t0`` is a grid
        time (``k * control_dt`` for the k it rounds to), else ``t0``'s period alone."""
        k0 = round(t0 / self.dt) if self.dt > 0 and np.isfinite(t0) else 0
        grid = np.arange(k0, k0 + self.block) * self.dt  # the same doubles as the loop's k * dt
        starts = grid if grid.size and grid[0] == t0 else np.array([t0])
        self._t0 = starts.tolist()
        self._pos = 0
        self._ts = starts[:, None] + self.sub_t  # t_k = t_0 + k Δt, (B, n_sub)
        self._st = (0.1 * np.sin(self._ts)).tolist() if self.need_f else []
        self._neg_c = self._none[None]
        if self.fault_on and self._ts[-1, -1] >= self.fault_start:
            # −c_i(t_k): c = 1 − e^{−μ (t − T_0)} for t ≥ T_0, else 0 (the per-period formula, elementwise)
            s = self._ts[:, :, None] - self.fault_t0  # (B, n_sub, N)
            self._neg_c = -np.where(s >= 0.0, 1.0 - np.exp(self.neg_mu * np.maximum(s, 0.0)), 0.0)
