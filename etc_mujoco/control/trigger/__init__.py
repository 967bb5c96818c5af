r"""Event-triggered control, eqs. (17)–(19), and three variants beyond the paper; vectorized over followers.

Per control period t_k = k·h, for every follower i, with ū_i the value the actuator would apply
at t_k if nothing were transmitted (the *held* u; see ``hold`` below):

1. **Regime** from |ū_i| (eq. 17, ``switch = "equations"``): |ū_i| < 𝓗_g → *static* (fixed
   threshold λ, candidate κ of eq. 18); |ū_i| ≥ 𝓗_g → *dynamic* (relative threshold ϱ|ū|+λ*,
   candidate κ of eq. 19). ``switch = "prose"`` swaps the two (Sec. II-B's wording). The held u
   is the one applied over the period that just ended — the only u that exists before the
   decision, and the one eq. (17) writes.
2. **Candidate** κ_i from the regime's formula.
3. **Event** test (``trigger``, below) on the input error π_i = κ_i − ū_i; at an event the
   controller transmits κ_i (and, with ``hold = "first-order"``, a slope s_i — one transmission).
   At the first call (t = 0) every follower fires.

``trigger`` modes (the margin m_i = thr_i − |π_i|, thr_i = λ_i or ϱ_i|ū_i| + λ*_i, is the hybrid
threshold of eq. 17 in every mode but ``continuous``):

* ``hybrid`` — the paper, eq. (17): event when m_i ≤ 0 (|π_i| ≥ thr_i).
* ``fixed`` / ``relative`` — ablations: always static (λ, eq. 18) / always dynamic (ϱ|u|+λ*, eq. 19).
* ``continuous`` — the paper's benchmark: the same κ law and regime choice, an event every period.
* ``dynamic`` — Girard's dynamic triggering (A. Girard, "Dynamic triggering mechanisms for
  event-triggered control", IEEE TAC 60(7), 2015, eqs. 9–10), sampled every period as in
  periodic ETC (Heemels, Donkers, Teel, IEEE TAC 58(4), 2013). An internal variable η_i ≥ 0
  (Girard's η; not the in-degree η_i of eq. 3 — here ``eta_d``) banks past margin:

  .. math:: η_{i,k+1} = e^{-βh} η_{i,k} + h\,m_{i,k},\qquad \text{event at } k \iff η_{i,k} + θ\,m_{i,k} ≤ 0

  with m_{i,k} evaluated after the decision (π = 0 after an event, so m = thr > 0 then) and
  η(0) = ``dyn_eta0``. θ → ∞ gives back the static rule m ≤ 0 (Girard, Remark 2); smaller θ
  and smaller β allow longer excursions of |π| above thr, so fewer events. Without an event
  m_{i,k} > −η_{i,k}/θ, so η_{i,k+1} > η_{i,k}(e^{−βh} − h/θ) ≥ 0 whenever θ e^{−βh} ≥ h: the
  parameters are checked for that, and η ≥ 0 is asserted every period.
* ``self`` — self-triggered (A. Anta, P. Tabuada, "To sample or not to sample: self-triggered
  control for nonlinear systems", IEEE TAC 55(9), 2010; M. Mazo, A. Anta, P. Tabuada, Automatica
  46(8), 2010 — the paper's named future work). At an event k the controller computes the next
  event time from its own bound on how fast π grows, and nothing is tested in between:

  .. math:: τ_k = \mathrm{clip}\big(g\,\mathrm{thr}_k / |\dot κ_k|,\ τ_{min},\ τ_{max}\big)\ \text{(zero hold)},\qquad
            τ_k = \mathrm{clip}\big(\sqrt{2g\,\mathrm{thr}_k / |\ddot κ_k|},\ τ_{min},\ τ_{max}\big)\ \text{(first-order hold)}

  with κ̇_k = (κ_k − κ_{k−1})/h and κ̈_k = (κ_k − 2κ_{k−1} + κ_{k−2})/h² the backward differences of
  the controller's own κ (with a zero hold π(t_k + τ) ≈ κ̇ τ; with a first-order hold whose slope
  is κ̇_k, π ≈ ½ κ̈ τ²), thr_k the hybrid threshold at the new held u = κ_k (its regime), and
  g = ``self_gain``. The next event is at period k + max(⌊τ_k/h⌋, ⌈τ_min/h⌉, 1): a minimum
  inter-event time by construction (Zeno-free). Without history (t = 0; one period later for
  κ̈) τ = τ_min; a rate of exactly 0 gives τ_max. The networks still
  learn every period (their laws are continuous-time); only the trigger reads nothing between events.

``hold`` — what the actuator applies between events (from transmitted values only), what an
event carries and what the controller transmits: :mod:`.hold` (zero hold, optionally led along a
slope; first-order hold; ``hold_slope``).

Every ETC constant (𝓗_g, λ, λ̄, λ*, ϱ, ϱ̄, Υ, β, θ, η(0), τ_min, τ_max, g) may be a per-follower
tuple (length 1 or N; a length that divides N repeats cyclically, as in a batched Monte Carlo
scene). Scalars and length-1 tuples take the scalar path (same bits as before per-follower values).

Modules: :mod:`.params` (the constants, defaults from the config), :mod:`.rules` (one class per
``trigger`` word and the formulas they share), :mod:`.hold` (one class per ``hold`` word),
:mod:`.state` (:class:`Trigger`: one rule and one hold for N followers). A new rule or hold is one
class registered under its config word (docs/extending.md).

Counting (docs/paper-map.md#counting): an event is one transmission and is counted in the regime
whose threshold applied ("static"/"dynamic" columns of Table I); ``continuous_count`` is the number
of periods. An event carries :attr:`~.hold.Hold.values_sent` numbers (the hold's payload), so
``values_sent`` = events × values per event and the value savings ``value_rate`` = 1 − values_sent /
periods, the basis of comparison with the paper's Table I (one value per event). Every event time
is kept, for the Zeno check (minimum inter-event time).
"""

from __future__ import annotations

from .hold import HOLD_TYPES, LEAD_CAP, FirstOrderHold, Hold, led_value, register_hold, values_per_event
from .params import CONFIG_DEFAULTS, PER_FOLLOWER, Const, TriggerParams
from .rules import (
    RULES,
    ContinuousRule,
    DynamicRule,
    FixedRule,
    RelativeRule,
    SelfRule,
    TriggerRule,
    backward_difference,
    candidate,
    candidates,
    dynamic_fires,
    dynamic_update,
    margin,
    register_rule,
    self_bound,
    self_interval,
    threshold,
)
from .state import Trigger, make_trigger, regime

__all__ = [
    "CONFIG_DEFAULTS",
    "HOLD_TYPES",
    "LEAD_CAP",
    "PER_FOLLOWER",
    "RULES",
    "Const",
    "ContinuousRule",
    "DynamicRule",
    "FirstOrderHold",
    "FixedRule",
    "Hold",
    "RelativeRule",
    "SelfRule",
    "Trigger",
    "TriggerParams",
    "TriggerRule",
    "backward_difference",
    "candidate",
    "candidates",
    "dynamic_fires",
    "dynamic_update",
    "led_value",
    "make_trigger",
    "margin",
    "regime",
    "register_hold",
    "register_rule",
    "self_bound",
    "self_interval",
    "threshold",
    "values_per_event",
]
