r"""The hold: what the actuator applies between events, and what one event carries.

The actuator applies, over each period [t_k, t_k + h), a value computed from transmitted values only
(the loop's torque is constant within a period); the event test of :mod:`.trigger` compares κ with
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

Payload (docs/paper-map.md#counting): :func:`values_per_event` is the one place that says how many
numbers an event of each hold transmits; ``values_sent`` and ``value_rate`` in every summary come
from it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..config import HOLDS

FloatArray = npt.NDArray[np.float64]

#: Largest lead as a fraction c of the threshold: |v_s − κ_s| ≤ c·thr_s < thr_s.
LEAD_CAP = 0.9

#: Numbers one event transmits, per hold: the zero hold sends κ_s, the first-order hold κ_s and s_s.
VALUES_PER_EVENT: dict[str, int] = {"zero": 1, "first-order": 2}
assert set(VALUES_PER_EVENT) == set(HOLDS)  # every hold states its payload (tests/test_payload.py)


def values_per_event(hold: str) -> int:
    """Values one event of ``hold`` transmits: 1 (zero hold, κ_s) or 2 (first-order hold, κ_s and s_s)."""
    return VALUES_PER_EVENT[hold]


def led_value(kappa: FloatArray, slope: FloatArray, lead: float | FloatArray, thr: FloatArray) -> FloatArray:
    r"""The value a led zero-hold event transmits, ``(N,)``: κ + clip(s L, −c thr, c thr), c = :data:`LEAD_CAP`.

    Args:
        kappa: κ_s, ``(N,)``; slope: the hold's slope s_s [units of u / s], ``(N,)``;
        lead: L [s], a number or ``(N,)``; thr: the threshold at the new held value, ``(N,)``.
    """
    cap = LEAD_CAP * np.asarray(thr, float)
    return kappa + np.clip(np.asarray(slope, float) * lead, -cap, cap)


__all__ = ["LEAD_CAP", "VALUES_PER_EVENT", "led_value", "values_per_event"]
