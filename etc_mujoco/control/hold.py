r"""The hold: what the actuator applies between events, and what one event carries.

The actuator applies, over each period [t_k, t_k + h), a value computed from transmitted values only
(the loop's torque is constant within a period); the event test of :mod:`.trigger` compares κ with
this ū — what the actuator actually applies.

* ``zero`` (the paper, default): ū(t) = κ(t_s) after the last event t_s (zero-order hold). One value
  per event.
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

from ..config import HOLDS

#: Numbers one event transmits, per hold: the zero hold sends κ_s, the first-order hold κ_s and s_s.
VALUES_PER_EVENT: dict[str, int] = {"zero": 1, "first-order": 2}
assert set(VALUES_PER_EVENT) == set(HOLDS)  # every hold states its payload (tests/test_payload.py)


def values_per_event(hold: str) -> int:
    """Values one event of ``hold`` transmits: 1 (zero hold, κ_s) or 2 (first-order hold, κ_s and s_s)."""
    return VALUES_PER_EVENT[hold]


__all__ = ["VALUES_PER_EVENT", "values_per_event"]
