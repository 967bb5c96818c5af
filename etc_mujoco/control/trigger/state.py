"""The trigger of N followers: one rule (:mod:`.rules`) and one hold (:mod:`.hold`), built from the
config, plus what every rule shares — the candidates, the κ history, the counters and event times."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...config import ControllerConfig
from ...errors import ConfigError
from ...problem import metrics
from .. import laws
from ..base import FloatArray
from .hold import HOLD_TYPES, Hold
from .params import TriggerParams
from .rules import RULES, TriggerRule


def regime(u_held: FloatArray, p: TriggerParams) -> npt.NDArray[np.bool_]:
    """True where the *dynamic* regime applies (eq. 17) under the rule ``p.mode`` names, ``(N,)``."""
    return RULES[p.mode](p, 1.0).regime(u_held)


class Trigger:
    """State of the ETC for N followers: the rule, the hold (the transmitted values), counters, event times.

    Args:
        params: the constants (per-follower tuples are expanded to ``n_followers``).
        n_followers: N.
        dt: control period h [s] (the dynamic rule's step and the self-triggered rounding).

    Raises:
        ValueError: a per-follower length that does not divide N, or a dynamic rule with θ e^{−βh} < h.
    """

    def __init__(self, params: TriggerParams, n_followers: int, dt: float = 0.01) -> None:
        self.n = int(n_followers)
        self.dt = float(dt)
        self.p = params.for_followers(self.n)
        self.hold: Hold = HOLD_TYPES[self.p.hold](self.p, self.dt)
        self.rule: TriggerRule = RULES[self.p.mode](self.p, self.dt, self.hold.order)
        self.keep_history = self.rule.needs_history or self.hold.needs_history
        self.signed = self.p.dynamic_law != "literal"
        self.reset()

    def reset(self) -> None:
        """Forget the previous run: nothing transmitted, no events, the rule's state at its start."""
        self.rule.reset(self.n)
        self.hold.reset(self.n)
        self.kappa_hist: list[FloatArray] = []  #: the controller's last two (κ_static, κ_dynamic), each (2, N)
        self.started = False
        self.periods = 0
        self._times: list[float] = []
        self._fired: list[npt.NDArray[np.bool_]] = []
        self._dynamic: list[npt.NDArray[np.bool_]] = []  # the regime of every period (counting, below)

    @property
    def u(self) -> FloatArray:
        """u applied over the current period (eq. 17's held u), ``(N,)``."""
        return self.hold.u

    @property
    def static_events(self) -> npt.NDArray[np.int_]:
        """Events so far counted in the static regime, per follower, ``(N,)`` ints."""
        return self._counts(False)

    @property
    def dynamic_events(self) -> npt.NDArray[np.int_]:
        """Events so far counted in the dynamic regime, per follower, ``(N,)`` ints."""
        return self._counts(True)

    def _counts(self, dynamic: bool) -> npt.NDArray[np.int_]:
        if not self._fired:
            return np.zeros(self.n, int)
        fired, regime_ = np.asarray(self._fired), np.asarray(self._dynamic)
        return np.count_nonzero(fired & (regime_ if dynamic else ~regime_), axis=0).astype(int)

    def step(
        self, t: float, u_star: FloatArray, zn: FloatArray, ff_rate: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.int8]]:
        """One period: regime from the held u, candidate κ, event test, new applied u.

        Args:
            t: the period's time t_k [s].
            u_star: u*, ``(N,)``.
            zn: the last backstepping error z_n, ``(N,)``.
            ff_rate: ḟ, the known feed-forward's time derivative, ``(N,)`` (read only with
                ``hold_slope = "feedforward"``).

        Returns:
            (u, κ, triggered, mode) each ``(N,)``; u is what the actuator applies over the
            period; mode is MODE_STATIC / MODE_DYNAMIC, or MODE_CONTINUOUS in ``continuous`` mode.
            At the first call (t = 0) every follower fires.
        """
        p, rule, hold = self.p, self.rule, self.hold
        k = self.periods
        held = hold.held(t)
        dynamic = rule.regime(held)
        both = laws.kappa_both(u_star, zn, p.lam_bar, p.rho, p.rho_bar, p.upsilon, signed=self.signed)  # type: ignore[arg-type]
        kappa = np.where(dynamic, both[1], both[0])
        if not self.started:  # t = 0: always an event, u initialised to κ
            fired = np.ones(self.n, bool)
            self.started = True
        else:
            fired = rule.fires(k, kappa, held, dynamic)
        hold.transmit(t, fired, kappa, held, both, u_star, zn, ff_rate, dynamic, self.kappa_hist, rule)
        rule.after(t, k, fired, kappa, both, dynamic, hold.u, self.kappa_hist)
        if self.keep_history:
            self.kappa_hist = [*self.kappa_hist[-1:], both]
        self.periods += 1  # the events are counted from these lists when asked (static/dynamic_events)
        self._times.append(float(t))
        self._fired.append(fired)
        self._dynamic.append(dynamic)
        return hold.u.copy(), kappa, fired, rule.mode(dynamic)

    def event_times(self) -> list[list[float]]:
        """Event times of every follower [s]."""
        if not self._fired:
            return [[] for _ in range(self.n)]
        times = np.asarray(self._times)
        fired = np.asarray(self._fired)  # (steps, N)
        return [times[fired[:, i]].tolist() for i in range(self.n)]

    def summary(self) -> dict[str, list]:
        """Per-follower counts (Table I), rate, values sent (events × :attr:`~.hold.Hold.values_sent`) and the Zeno check."""
        static, dynamic = self.static_events, self.dynamic_events  # each counted from the history once
        events = static + dynamic
        cont = self.periods
        times = self.event_times()
        min_gap = metrics.min_gaps(self._times, self._fired, self.n)
        rate = [(cont - int(e)) / cont if cont else 0.0 for e in events]
        values = events * self.hold.values_sent
        return {
            "static_events": static.tolist(),
            "dynamic_events": dynamic.tolist(),
            "events": events.tolist(),
            "continuous_count": [cont] * self.n,
            "rate": rate,
            "values_sent": values.tolist(),
            "value_rate": [(cont - int(v)) / cont if cont else 0.0 for v in values],
            "min_inter_event": min_gap,
            "event_times": times,
        }


def make_trigger(cfg: ControllerConfig, n_followers: int, dt: float) -> Trigger:
    """The trigger ``cfg`` describes.

    Args:
        cfg: the [controller] section (its ``trigger``, ``hold`` and ETC constants).
        n_followers: N.
        dt: control period h [s].

    Returns:
        A reset :class:`Trigger`.

    Raises:
        ConfigError: bad per-follower lengths, or a dynamic rule that breaks θ e^{−βh} ≥ h.
    """
    try:
        return Trigger(TriggerParams.from_config(cfg), n_followers, dt)
    except ValueError as exc:
        raise ConfigError(f"controller.{exc}") from None
