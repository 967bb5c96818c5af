"""Hybrid event-triggered control, eqs. (17)–(19), vectorized over followers.

Per control period, for every follower i, with the currently *held* control u_i:

1. **Regime** from |u_i| (eq. 17, ``switch = "equations"``): |u_i| < 𝓗_g → *static* (fixed
   threshold λ, candidate κ of eq. 18); |u_i| ≥ 𝓗_g → *dynamic* (relative threshold ϱ|u|+λ*,
   candidate κ of eq. 19). ``switch = "prose"`` swaps the two (Sec. II-B's wording). The held u
   is the one applied over the period that just ended — the only u that exists before the
   decision, and the one eq. (17) writes.
2. **Candidate** κ_i from the regime's formula.
3. **Event** when |π_i| = |κ_i − u_i| reaches the regime's threshold; then u_i ← κ_i (held
   until the next event). At the first call (t = 0) every follower fires: u is initialised to κ.

``trigger`` modes: ``hybrid`` (above); ``fixed`` (always static: λ and eq. 18); ``relative``
(always dynamic: ϱ|u|+λ* and eq. 19); ``continuous`` — the paper's benchmark "continuous
control": the *same* κ law with the same regime choice, but an event every period (u = κ each
period), so K_track and K_control compare like with like and only the triggering differs.

Counting (PAPER_NOTES item 8): an event is counted in the regime whose threshold fired it
("static"/"dynamic" columns of Table I); ``continuous_count`` is the number of periods. Every
event time is kept, for the Zeno check (minimum inter-event time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..config import DYNAMIC_LAWS, SWITCH_READINGS, TRIGGER_MODES
from . import laws
from .base import MODE_CONTINUOUS, MODE_DYNAMIC, MODE_STATIC, FloatArray


@dataclass(frozen=True)
class TriggerParams:
    """Constants of eqs. (17)–(19) (see :class:`~etc_mujoco.config.ControllerConfig`)."""

    mode: str = "hybrid"
    switch: str = "equations"
    dynamic_law: str = "literal"
    H_g: float = 6.0
    lam: float = 5.2
    lam_bar: float = 3.0
    lam_star: float = 3.2
    rho: float = 0.28
    rho_bar: float = 3.0
    upsilon: float = 0.3

    def __post_init__(self) -> None:
        for name, allowed in (("mode", TRIGGER_MODES), ("switch", SWITCH_READINGS),
                              ("dynamic_law", DYNAMIC_LAWS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"trigger {name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not self.upsilon > 0:
            raise ValueError(f"trigger upsilon (Υ) must be > 0, got {self.upsilon!r}")


def regime(u_held: FloatArray, p: TriggerParams) -> npt.NDArray[np.bool_]:
    """True where the *dynamic* regime applies (eq. 17), from the held control, ``(N,)``.

    equations: dynamic ⇔ |u| ≥ 𝓗_g; prose: dynamic ⇔ |u| < 𝓗_g; fixed: never; relative: always.
    """
    u_held = np.asarray(u_held, float)
    if p.mode == "fixed":
        return np.zeros(u_held.shape, bool)
    if p.mode == "relative":
        return np.ones(u_held.shape, bool)
    large = np.abs(u_held) >= p.H_g
    return large if p.switch == "equations" else ~large


def candidate(u_star: FloatArray, zn: FloatArray, dynamic: npt.NDArray[np.bool_], p: TriggerParams) -> FloatArray:
    """κ_i: eq. (18) where static, eq. (19) (or its signed reading) where dynamic, ``(N,)``."""
    k_static = laws.kappa_static(u_star, zn, p.lam_bar, p.upsilon)
    law = laws.kappa_dynamic if p.dynamic_law == "literal" else laws.kappa_dynamic_signed
    k_dynamic = law(u_star, zn, p.rho, p.rho_bar, p.upsilon)
    return np.where(dynamic, k_dynamic, k_static)


def fires(kappa: FloatArray, u_held: FloatArray, dynamic: npt.NDArray[np.bool_], p: TriggerParams) -> npt.NDArray[np.bool_]:
    """Event test of eq. (17): |π| = |κ − u| ≥ λ (static) or ≥ ϱ|u| + λ* (dynamic), ``(N,)``."""
    if p.mode == "continuous":
        return np.ones(np.shape(kappa), bool)
    pi = np.abs(kappa - u_held)
    # static threshold: the constant λ (laws.threshold_static), broadcast by np.where
    thr = np.where(dynamic, laws.threshold_dynamic(u_held, p.rho, p.lam_star), float(p.lam))
    return pi >= thr


assert (MODE_STATIC, MODE_DYNAMIC) == (0, 1)  # HybridTrigger.step writes the mode as dynamic.astype(int8)


class HybridTrigger:
    """State of the hybrid ETC for N followers: the held u, counters and event times."""

    def __init__(self, params: TriggerParams, n_followers: int) -> None:
        self.p = params
        self.n = int(n_followers)
        self.reset()

    def reset(self) -> None:
        self.u = np.zeros(self.n)  #: held control u_i (eq. 17), ``(N,)``
        self.started = False
        self.static_events = np.zeros(self.n, int)
        self.dynamic_events = np.zeros(self.n, int)
        self.periods = 0
        self._times: list[float] = []
        self._fired: list[npt.NDArray[np.bool_]] = []

    def step(self, t: float, u_star: FloatArray, zn: FloatArray
             ) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.int8]]:
        """One period: regime from the held u, candidate κ, event test, new held u.

        Returns:
            (u, κ, triggered, mode) each ``(N,)``; mode is MODE_STATIC / MODE_DYNAMIC, or
            MODE_CONTINUOUS in ``continuous`` mode.
        """
        dynamic = regime(self.u, self.p)
        kappa = candidate(u_star, zn, dynamic, self.p)
        if self.started:
            fired = fires(kappa, self.u, dynamic, self.p)
        else:  # t = 0: always an event, u initialised to κ
            fired = np.ones(self.n, bool)
            self.started = True
        self.u = np.where(fired, kappa, self.u)
        self.static_events += fired & ~dynamic
        self.dynamic_events += fired & dynamic
        self.periods += 1
        self._times.append(float(t))
        self._fired.append(fired)
        if self.p.mode == "continuous":
            mode = np.full(self.n, MODE_CONTINUOUS, np.int8)
        else:
            mode = dynamic.astype(np.int8)  # MODE_DYNAMIC = 1 where dynamic, MODE_STATIC = 0 elsewhere
        return self.u.copy(), kappa, fired, mode

    def event_times(self) -> list[list[float]]:
        """Event times of every follower [s]."""
        if not self._fired:
            return [[] for _ in range(self.n)]
        times = np.asarray(self._times)
        fired = np.asarray(self._fired)  # (steps, N)
        return [times[fired[:, i]].tolist() for i in range(self.n)]

    def summary(self) -> dict[str, list]:
        """Per-follower counts (Table I), rate and the Zeno check."""
        events = self.static_events + self.dynamic_events
        cont = self.periods
        times = self.event_times()
        min_gap = [float(np.min(np.diff(ts))) if len(ts) > 1 else None for ts in times]
        rate = [(cont - int(e)) / cont if cont else 0.0 for e in events]
        return {
            "static_events": self.static_events.tolist(),
            "dynamic_events": self.dynamic_events.tolist(),
            "events": events.tolist(),
            "continuous_count": [cont] * self.n,
            "rate": rate,
            "min_inter_event": min_gap,
            "event_times": times,
        }
