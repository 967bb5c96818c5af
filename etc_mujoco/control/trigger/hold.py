r"""The hold: what the actuator applies between events, and what one event carries.

The actuator applies, over each period [t_k, t_k + h), a value computed from transmitted values only
(the loop's torque is constant within a period); the event test of :mod:`.rules` compares κ with
this ū — what the actuator actually applies.

* ``zero`` (the paper, default): ū(t) = v_s after the last event t_s (zero-order hold), v_s the
  transmitted value: κ_s (``hold_lead`` = 0, the paper) or, with a lead L > 0, κ_s led along the hold's
  slope s_s (``hold_slope``, below):

  .. math:: v_s = κ_s + \mathrm{clip}(s_s L,\ −c\,\mathrm{thr}_s,\ c\,\mathrm{thr}_s),\qquad c = 0.9

  (thr_s the eq.-17 threshold at the new held value κ_s). While κ moves at a rate s the input error
  π = κ − ū then starts a hold at −s L instead of 0 and fires at +thr, so a hold lasts
  (thr + s L)/s instead of thr/s. The actuator still receives one value and applies it unchanged:
  it knows only what was transmitted; the lead is the controller's choice of what to send. |π| ≤
  c·thr < thr right after an event, so an event is never followed by a forced one (tests/test_hold_lead.py).
  One value per event.
* ``first-order``: predictive hold, the simplest model-based ETC (J. Lunze, D. Lehmann, "A
  state-feedback approach to event-based control", Automatica 46(1), 2010): at an event the
  controller transmits κ_s and the slope s_s = (κ_s − κ_{s−1})/h of its own κ, both κ's from the
  formula of the regime in force at t_s, so a regime switch (eq. 18 ↔ 19) is no jump (the
  controller computes both candidates every period, so it knows κ_{s−1}; s = 0 at t = 0); the
  actuator applies ū(t_k) = κ_s + s_s (t_k − t_s). Two values per event. Who knows what: the
  controller knows y, ẏ, its neighbours' broadcasts and its own κ history; the actuator knows only
  the last transmitted pair (κ_s, s_s), the time t_s and its clock.

``hold_slope`` chooses s_s. ``kappa`` (default): the backward difference above, which carries the
noise-driven feedback part of κ. ``feedforward``: the rate of κ along the *known* feed-forward only,

.. math:: s_s = \big(κ(u^*_s + h\,\dot f_s,\ z_{n,s}) − κ(u^*_s,\ z_{n,s})\big)/h

(κ the formula of the regime in force, z_n held; = ḟ_s for eq. 18, (1+ϱ)ḟ_s for the signed eq. 19),
with ḟ_s the time derivative of the feed-forward f added to u* (``BacksteppingController``,
docs/paper-map.md#first-order-hold), computed by the controller from known values only.

One class per ``hold`` word, registered under it with :func:`register_hold`; :data:`HOLD_TYPES` holds
exactly the words of :data:`~etc_mujoco.config.HOLDS`
(tests/test_control_trigger.py::test_every_config_word_has_a_strategy). A hold keeps the transmitted
values and computes the applied u from them only.

Payload (docs/paper-map.md#counting): :attr:`Hold.values_sent` is the one place that says how many
numbers an event of each hold transmits (:func:`values_per_event` by word); ``values_sent`` and
``value_rate`` in every summary come from it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from ..base import FloatArray
from .params import TriggerParams, values
from .rules import TriggerRule, backward_difference, candidates, threshold

Bools = npt.NDArray[np.bool_]

#: Largest lead as a fraction c of the threshold: |v_s − κ_s| ≤ c·thr_s < thr_s.
LEAD_CAP = 0.9


def led_value(kappa: FloatArray, slope: FloatArray, lead: float | FloatArray, thr: FloatArray) -> FloatArray:
    r"""The value a led zero-hold event transmits, ``(N,)``: κ + clip(s L, −c thr, c thr), c = :data:`LEAD_CAP`.

    Args:
        kappa: κ_s, ``(N,)``; slope: the hold's slope s_s [units of u / s], ``(N,)``;
        lead: L [s], a number or ``(N,)``; thr: the threshold at the new held value, ``(N,)``.
    """
    cap = LEAD_CAP * np.asarray(thr, float)
    return kappa + np.clip(np.asarray(slope, float) * lead, -cap, cap)


class Hold:
    """The zero-order hold of the paper: ū(t) = v_s after the last event t_s (v_s = κ_s, or κ_s led
    along the slope when ``hold_lead`` > 0: :func:`led_value`).

    Args:
        p: the constants, already expanded per follower.
        dt: control period h [s].
    """

    #: Numbers one event transmits per follower: κ_s (zero hold); κ_s and the slope s_s (first-order).
    values_sent: ClassVar[int] = 1
    #: π(t_s + τ) grows like τ^order between events (1: κ̇ τ; 2: ½ κ̈ τ²).
    order: ClassVar[int] = 1
    #: True when the hold reads the controller's last candidate pair (:func:`~.rules.backward_difference`).
    needs_history: bool = False

    def __init__(self, p: TriggerParams, dt: float) -> None:
        self.p = p
        self.dt = float(dt)
        self.from_feedforward = p.hold_slope == "feedforward"
        #: whether an event transmits κ led along the slope (zero hold, ``hold_lead`` > 0 somewhere)
        self.leads = bool(np.any(values(p.hold_lead) > 0))
        self.needs_history = self.leads

    def reset(self, n: int) -> None:
        """Nothing transmitted yet: u = 0 for n followers."""
        self.n = n
        self.u = np.zeros(n)  #: u applied over the current period (eq. 17's held u), ``(N,)``

    def held(self, t: float) -> FloatArray:
        """What the actuator applies at t without a new transmission, ``(N,)``."""
        return self.u

    def transmit(
        self,
        t: float,
        fired: Bools,
        kappa: FloatArray,
        held: FloatArray,
        both: FloatArray,
        u_star: FloatArray,
        zn: FloatArray,
        ff_rate: FloatArray | None,
        dynamic: Bools,
        hist: list[FloatArray],
        rule: TriggerRule,
    ) -> None:
        """Apply this period's decision: u = the transmitted value where an event fired, the held value
        elsewhere (``hist``: the last two periods' candidates, kept when :attr:`needs_history`; ``rule``
        gives the regime and threshold a led value is capped by)."""
        sent = kappa
        if self.leads:  # one value: κ led along the hold's slope (led_value)
            thr = threshold(kappa, rule.regime(kappa), self.p)
            sent = led_value(kappa, self.slope(both, u_star, zn, ff_rate, dynamic, hist), self.p.hold_lead, thr)  # type: ignore[arg-type]
        self.u = np.where(fired, sent, self.u)

    def slope(
        self,
        both: FloatArray,
        u_star: FloatArray,
        zn: FloatArray,
        ff_rate: FloatArray | None,
        dynamic: Bools,
        hist: list[FloatArray],
    ) -> FloatArray:
        """The hold's slope s, ``(N,)``: κ's rate along the known feed-forward (``hold_slope =
        "feedforward"``, :meth:`feedforward_slope`) or the backward difference of κ (``kappa``; 0 without history)."""
        if self.from_feedforward:
            return self.feedforward_slope(both, u_star, zn, ff_rate, dynamic)
        d1 = backward_difference(hist, both, dynamic, 1, self.dt)
        return np.zeros(self.n) if d1 is None else d1

    def feedforward_slope(
        self, both: FloatArray, u_star: FloatArray, zn: FloatArray, ff_rate: FloatArray | None, dynamic: Bools
    ) -> FloatArray:
        """s = (κ(u* + h ḟ, z_n) − κ(u*, z_n))/h of the regime ``dynamic`` names, ``(N,)``.

        Raises:
            ValueError: ``ff_rate`` is None.
        """
        if ff_rate is None:
            raise ValueError("hold_slope = 'feedforward' needs the feed-forward's rate ḟ (ff_rate) every period")
        ahead = candidates(np.asarray(u_star, float) + self.dt * np.asarray(ff_rate, float), zn, self.p)
        return np.where(dynamic, ahead[1] - both[1], ahead[0] - both[0]) / self.dt


#: Every hold by its config word (``controller.hold``).
HOLD_TYPES: dict[str, type[Hold]] = {}


def register_hold(name: str) -> Callable[[type[Hold]], type[Hold]]:
    """Class decorator: make ``cls`` the hold of ``controller.hold = name``."""

    def add(cls: type[Hold]) -> type[Hold]:
        HOLD_TYPES[name] = cls
        return cls

    return add


register_hold("zero")(Hold)


@register_hold("first-order")
class FirstOrderHold(Hold):
    r"""Predictive hold: ū(t_k) = κ_s + s_s (t_k − t_s) from the last transmitted pair (κ_s, s_s).

    ``hold_slope = "kappa"``: s_s = (κ_s − κ_{s−1})/h, the backward difference of the controller's κ
    in the regime in force (0 at t = 0); ``"feedforward"``:

    .. math:: s_s = \big(κ(u^*_s + h\,\dot f_s,\ z_{n,s}) − κ(u^*_s,\ z_{n,s})\big)/h

    Raises:
        ValueError: (at :meth:`transmit`) ``hold_slope = "feedforward"`` without the rate ḟ.
    """

    values_sent = 2
    order = 2

    def __init__(self, p: TriggerParams, dt: float) -> None:
        super().__init__(p, dt)
        self.leads = False  # the slope travels in the event; nothing is led
        self.needs_history = True

    def reset(self, n: int) -> None:
        super().reset(n)
        self.kappa_s = np.zeros(n)  #: last transmitted κ, ``(N,)``
        self.slope_s = np.zeros(n)  #: last transmitted slope, ``(N,)``
        self.t_s = np.zeros(n)  #: time of the last event [s], ``(N,)``

    def held(self, t: float) -> FloatArray:
        return self.kappa_s + self.slope_s * (t - self.t_s)

    def transmit(
        self,
        t: float,
        fired: Bools,
        kappa: FloatArray,
        held: FloatArray,
        both: FloatArray,
        u_star: FloatArray,
        zn: FloatArray,
        ff_rate: FloatArray | None,
        dynamic: Bools,
        hist: list[FloatArray],
        rule: TriggerRule,
    ) -> None:
        slope = self.slope(both, u_star, zn, ff_rate, dynamic, hist)
        self.kappa_s = np.where(fired, kappa, self.kappa_s)
        self.slope_s = np.where(fired, slope, self.slope_s)
        self.t_s = np.where(fired, t, self.t_s)
        self.u = np.where(fired, kappa, held)


def values_per_event(hold: str) -> int:
    """Values one event of ``hold`` transmits: 1 (zero hold, κ_s) or 2 (first-order hold, κ_s and s_s)."""
    return HOLD_TYPES[hold].values_sent
