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

Counting (docs/paper-map.md#counting): an event is one transmission and is counted in the regime
whose threshold applied ("static"/"dynamic" columns of Table I); ``continuous_count`` is the number
of periods. An event carries :func:`~.hold.values_per_event` numbers (the hold's payload), so
``values_sent`` = events × values per event and the value savings ``value_rate`` = 1 − values_sent /
periods, the basis of comparison with the paper's Table I (one value per event). Every event time
is kept, for the Zeno check (minimum inter-event time).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

from ..config import (
    DYNAMIC_LAWS,
    HOLD_SLOPES,
    HOLDS,
    SWITCH_READINGS,
    TRIGGER_MODES,
    ControllerConfig,
)
from ..errors import ConfigError
from ..problem import metrics
from . import laws
from .base import MODE_CONTINUOUS, MODE_DYNAMIC, MODE_STATIC, FloatArray
from .hold import led_value, values_per_event

#: A constant given for all followers (float) or per follower (an ``(N,)`` array after :meth:`TriggerParams.for_followers`).
Const = float | tuple[float, ...] | FloatArray

#: The per-follower constants of :class:`TriggerParams`.
PER_FOLLOWER = (
    "H_g",
    "lam",
    "lam_bar",
    "lam_star",
    "rho",
    "rho_bar",
    "upsilon",
    "dyn_beta",
    "dyn_theta",
    "dyn_eta0",
    "self_tau_min",
    "self_tau_max",
    "self_gain",
    "hold_lead",
)


def _values(v: Const) -> FloatArray:
    return np.atleast_1d(np.asarray(v, float))


@dataclass(frozen=True)
class TriggerParams:
    """Constants of eqs. (17)–(19) and of the variants (see :class:`~etc_mujoco.config.ControllerConfig`).

    Every name in :data:`PER_FOLLOWER` is a float or a per-follower tuple/array.
    """

    mode: str = "hybrid"
    switch: str = "equations"
    dynamic_law: str = "literal"
    hold: str = "zero"
    hold_slope: str = "kappa"  #: first-order hold: ``kappa`` (κ's backward difference) or ``feedforward``
    H_g: Const = 6.0
    lam: Const = 5.2
    lam_bar: Const = 3.0
    lam_star: Const = 3.2
    rho: Const = 0.28
    rho_bar: Const = 3.0
    upsilon: Const = 0.3
    dyn_beta: Const = 1.0  #: β of the dynamic rule [1/s]
    dyn_theta: Const = 1.0  #: θ of the dynamic rule [s·(units of u)/(units of u)] (multiplies the margin)
    dyn_eta0: Const = 0.0  #: η(0) ≥ 0 of the dynamic rule
    self_tau_min: Const = 0.01  #: shortest inter-event time of the self-triggered rule [s]
    self_tau_max: Const = 0.5  #: longest inter-event time of the self-triggered rule [s]
    self_gain: Const = 1.0  #: g: fraction of the threshold the self-triggered bound lets π reach
    hold_lead: Const = 0.0  #: L [s]: a zero-hold event transmits κ led L along the slope (:func:`.hold.led_value`)

    def __post_init__(self) -> None:
        for name, allowed in (
            ("mode", TRIGGER_MODES),
            ("switch", SWITCH_READINGS),
            ("dynamic_law", DYNAMIC_LAWS),
            ("hold", HOLDS),
            ("hold_slope", HOLD_SLOPES),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"trigger {name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not np.all(_values(self.upsilon) > 0):
            raise ValueError(f"trigger upsilon (Υ) must be > 0, got {self.upsilon!r}")
        for name in ("dyn_beta", "dyn_theta", "self_tau_min", "self_tau_max", "self_gain"):
            if not np.all(_values(getattr(self, name)) > 0):
                raise ValueError(f"trigger {name} must be > 0, got {getattr(self, name)!r}")
        if not np.all(_values(self.hold_lead) >= 0):
            raise ValueError(f"trigger hold_lead (L) must be >= 0, got {self.hold_lead!r}")
        if not np.all(_values(self.dyn_eta0) >= 0):
            raise ValueError(f"trigger dyn_eta0 (η(0)) must be >= 0, got {self.dyn_eta0!r}")

    def for_followers(self, n: int) -> TriggerParams:
        """A copy with every per-follower tuple as an ``(n,)`` array (a length dividing n repeats
        cyclically); floats and length-1 tuples become floats, so they take the scalar path."""
        out: dict[str, object] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name not in PER_FOLLOWER:
                out[f.name] = v
                continue
            a = _values(v)
            if a.size == 1:
                out[f.name] = float(a[0])
            elif n % a.size == 0:
                out[f.name] = np.tile(a, n // a.size)
            else:
                raise ValueError(
                    f"{f.name} has {a.size} per-follower values for {n} followers (give 1, {n}, or a divisor of {n})"
                )
        return TriggerParams(**out)  # type: ignore[arg-type]

    def check_periodic(self, dt: float) -> None:
        """The sampled dynamic rule keeps η ≥ 0 only if θ e^{−βh} ≥ h (see the module docstring)."""
        if self.mode != "dynamic":
            return
        bad = _values(self.dyn_theta) * np.exp(-_values(self.dyn_beta) * dt) < dt
        if np.any(bad):
            raise ValueError(
                f"dyn_theta = {self.dyn_theta!r} with dyn_beta = {self.dyn_beta!r} breaks "
                f"θ·exp(−β·h) ≥ h = {dt:g} s (needed for η ≥ 0 in the sampled dynamic rule)"
            )


def regime(u_held: FloatArray, p: TriggerParams) -> npt.NDArray[np.bool_]:
    """True where the *dynamic* regime applies (eq. 17), from the held control, ``(N,)``.

    equations: dynamic ⇔ |u| ≥ 𝓗_g; prose: dynamic ⇔ |u| < 𝓗_g; fixed: never; relative: always.
    ``dynamic``, ``self`` and ``continuous`` use the hybrid regime.
    """
    u_held = np.asarray(u_held, float)
    if p.mode == "fixed":
        return np.zeros(u_held.shape, bool)
    if p.mode == "relative":
        return np.ones(u_held.shape, bool)
    large = np.abs(u_held) >= p.H_g
    return large if p.switch == "equations" else ~large


def candidates(u_star: FloatArray, zn: FloatArray, p: TriggerParams) -> FloatArray:
    """Both candidates, ``(2, N)``: row 0 eq. (18) (static), row 1 eq. (19) or its signed reading (dynamic)
    (:func:`~.laws.kappa_both`: the bits of :func:`~.laws.kappa_static` and :func:`~.laws.kappa_dynamic`)."""
    return laws.kappa_both(
        u_star,
        zn,
        p.lam_bar,  # type: ignore[arg-type]
        p.rho,  # type: ignore[arg-type]
        p.rho_bar,  # type: ignore[arg-type]
        p.upsilon,  # type: ignore[arg-type]
        signed=p.dynamic_law != "literal",
    )


def candidate(u_star: FloatArray, zn: FloatArray, dynamic: npt.NDArray[np.bool_], p: TriggerParams) -> FloatArray:
    """κ_i: eq. (18) where static, eq. (19) (or its signed reading) where dynamic, ``(N,)``."""
    k_static, k_dynamic = candidates(u_star, zn, p)
    return np.where(dynamic, k_dynamic, k_static)


def threshold(u_held: FloatArray, dynamic: npt.NDArray[np.bool_], p: TriggerParams) -> FloatArray:
    """The hybrid threshold of eq. (17): ϱ|u| + λ* where dynamic, λ where static, ``(N,)``."""
    # static threshold: the constant λ (laws.threshold_static), broadcast by np.where
    scalar = isinstance(p.lam, (float, int)) or (isinstance(p.lam, np.ndarray) and p.lam.ndim == 0)  # np.ndim(λ) == 0
    lam = float(p.lam) if scalar else p.lam  # type: ignore[arg-type]
    return np.where(dynamic, laws.threshold_dynamic(u_held, p.rho, p.lam_star), lam)  # type: ignore[arg-type]


def fires(
    kappa: FloatArray, u_held: FloatArray, dynamic: npt.NDArray[np.bool_], p: TriggerParams
) -> npt.NDArray[np.bool_]:
    """Event test of eq. (17): |π| = |κ − u| ≥ λ (static) or ≥ ϱ|u| + λ* (dynamic), ``(N,)``."""
    if p.mode == "continuous":
        return np.ones(np.shape(kappa), bool)
    return np.abs(kappa - u_held) >= threshold(u_held, dynamic, p)


def margin(kappa: FloatArray, u_held: FloatArray, dynamic: npt.NDArray[np.bool_], p: TriggerParams) -> FloatArray:
    """m = thr − |π| (positive while no static event is due), ``(N,)``."""
    return threshold(u_held, dynamic, p) - np.abs(kappa - u_held)


def dynamic_fires(eta: FloatArray, m: FloatArray, p: TriggerParams) -> npt.NDArray[np.bool_]:
    """Girard's dynamic rule: event where η + θ m ≤ 0, ``(N,)``."""
    return eta + p.dyn_theta * m <= 0


def dynamic_update(eta: FloatArray, m_after: FloatArray, p: TriggerParams, dt: float) -> FloatArray:
    """η_{k+1} = e^{−βh} η_k + h m_k (m_k after the decision), ``(N,)``."""
    return np.exp(-np.asarray(p.dyn_beta, float) * dt) * eta + dt * m_after


def self_interval(tau: FloatArray, p: TriggerParams, dt: float) -> npt.NDArray[np.int64]:
    """Periods until the next self-triggered event, ``(N,)`` ints ≥ 1, from the bound τ [s].

    τ is clipped to [τ_min, τ_max] (NaN — no history yet — gives τ_min; +∞ — a rate of 0 — gives
    τ_max), rounded down to whole periods, and never below ⌈τ_min/h⌉ nor below one period.
    """
    tau_min = np.broadcast_to(np.asarray(p.self_tau_min, float), np.shape(tau))
    tau_max = np.broadcast_to(np.asarray(p.self_tau_max, float), np.shape(tau))
    tau = np.where(np.isnan(tau), tau_min, np.minimum(np.maximum(tau, tau_min), tau_max))
    n_min = np.maximum(1, np.ceil(tau_min / dt - 1e-9)).astype(np.int64)
    return np.maximum(np.floor(tau / dt + 1e-9).astype(np.int64), n_min)


def self_bound(thr: FloatArray, d1: FloatArray | None, d2: FloatArray | None, p: TriggerParams) -> FloatArray:
    """The self-triggered bound τ [s] before clipping, ``(N,)`` (NaN without history, +∞ for a zero rate).

    zero hold: π(t_s + τ) ≈ κ̇ τ, so τ = g·thr/|κ̇|; first-order hold: π ≈ ½ κ̈ τ², so
    τ = √(2 g·thr/|κ̈|). κ̇, κ̈ are the backward differences ``d1``, ``d2`` of the controller's κ.
    """
    g = np.asarray(p.self_gain, float)
    d = d1 if p.hold == "zero" else d2
    if d is None:
        return np.full(np.shape(thr), np.nan)
    r = np.abs(d)
    safe = np.where(r > 0, r, 1.0)
    tau = g * thr / safe if p.hold == "zero" else np.sqrt(2.0 * g * thr / safe)
    return np.where(r > 0, tau, np.inf)


assert (MODE_STATIC, MODE_DYNAMIC) == (0, 1)  # HybridTrigger.step writes the mode as dynamic.astype(int8)


class HybridTrigger:
    """State of the ETC for N followers: the transmitted pair, the dynamic variable, counters, event times.

    Args:
        params: the constants (per-follower tuples are expanded to ``n_followers``).
        n_followers: N.
        dt: control period h [s] (the dynamic rule's step and the self-triggered rounding).
    """

    def __init__(self, params: TriggerParams, n_followers: int, dt: float = 0.01) -> None:
        self.n = int(n_followers)
        self.dt = float(dt)
        self.p = params.for_followers(self.n)
        self.p.check_periodic(self.dt)
        #: whether a zero-hold event transmits κ led along the slope (``hold_lead`` > 0 somewhere)
        self.leads = self.p.hold == "zero" and bool(np.any(_values(self.p.hold_lead) > 0))
        self.reset()

    def reset(self) -> None:
        self.u = np.zeros(self.n)  #: u applied over the current period (eq. 17's held u), ``(N,)``
        self.kappa_s = np.zeros(self.n)  #: last transmitted κ, ``(N,)``
        self.slope_s = np.zeros(self.n)  #: last transmitted slope (first-order hold), ``(N,)``
        self.t_s = np.zeros(self.n)  #: time of the last event [s], ``(N,)``
        self.eta_d = np.broadcast_to(np.asarray(self.p.dyn_eta0, float), (self.n,)).copy()  #: Girard's η, ``(N,)``
        self.next_event = np.zeros(self.n, np.int64)  #: self-triggered: period index of the next event
        self._kappa_hist: list[FloatArray] = []  # the controller's last two (κ_static, κ_dynamic), each (2, N)
        self.started = False
        self.periods = 0
        self._times: list[float] = []
        self._fired: list[npt.NDArray[np.bool_]] = []
        self._dynamic: list[npt.NDArray[np.bool_]] = []  # the regime of every period (counting, below)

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

    def _held(self, t: float) -> FloatArray:
        """What the actuator applies at t without a new transmission (transmitted values only)."""
        if self.p.hold == "zero":
            return self.u
        return self.kappa_s + self.slope_s * (t - self.t_s)

    def _difference(self, both: FloatArray, dynamic: npt.NDArray[np.bool_], order: int) -> FloatArray | None:
        """Backward difference of the controller's own κ over h (order 1) or h² (order 2), ``(N,)``,
        of the candidate of the regime ``dynamic`` names (so a regime switch is no jump); None
        without history. ``both`` is this period's :func:`candidates`."""
        h = self._kappa_hist
        if len(h) < order:
            return None
        row = dynamic.astype(np.intp)[None]
        pick = lambda a: np.take_along_axis(a, row, 0)[0]  # noqa: E731
        if order == 1:
            return (pick(both) - pick(h[-1])) / self.dt
        return (pick(both) - 2.0 * pick(h[-1]) + pick(h[-2])) / (self.dt * self.dt)

    def _next_self(self, k: int, fired: npt.NDArray[np.bool_], kappa: FloatArray, both: FloatArray) -> None:
        """At an event: the next event period from the bound at the new held u = κ (its regime, its threshold)."""
        dyn = regime(kappa, self.p)
        thr = threshold(kappa, dyn, self.p)
        tau = self_bound(thr, self._difference(both, dyn, 1), self._difference(both, dyn, 2), self.p)
        self.next_event = np.where(fired, k + self_interval(tau, self.p, self.dt), self.next_event)

    def _slope(
        self,
        both: FloatArray,
        u_star: FloatArray,
        zn: FloatArray,
        ff_rate: FloatArray | None,
        dynamic: npt.NDArray[np.bool_],
    ) -> FloatArray:
        """The hold's slope s, ``(N,)``: κ's rate along the known feed-forward (``hold_slope =
        "feedforward"``) or the backward difference of κ (``kappa``; 0 without history)."""
        if self.p.hold_slope == "feedforward":
            return self._feedforward_slope(both, u_star, zn, ff_rate, dynamic)
        d1 = self._difference(both, dynamic, 1)
        return np.zeros(self.n) if d1 is None else d1

    def _feedforward_slope(
        self,
        both: FloatArray,
        u_star: FloatArray,
        zn: FloatArray,
        ff_rate: FloatArray | None,
        dynamic: npt.NDArray[np.bool_],
    ) -> FloatArray:
        """s = (κ(u* + h ḟ, z_n) − κ(u*, z_n))/h of the regime ``dynamic`` names (``hold_slope = "feedforward"``)."""
        if ff_rate is None:
            raise ValueError("hold_slope = 'feedforward' needs the feed-forward's rate ḟ (ff_rate) every period")
        ahead = candidates(np.asarray(u_star, float) + self.dt * np.asarray(ff_rate, float), zn, self.p)
        return np.where(dynamic, ahead[1] - both[1], ahead[0] - both[0]) / self.dt

    def step(
        self, t: float, u_star: FloatArray, zn: FloatArray, ff_rate: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.int8]]:
        """One period: regime from the held u, candidate κ, event test, new applied u.

        ``ff_rate``: ḟ, the known feed-forward's time derivative, ``(N,)`` (read only with
        ``hold_slope = "feedforward"``).

        Returns:
            (u, κ, triggered, mode) each ``(N,)``; u is what the actuator applies over the
            period; mode is MODE_STATIC / MODE_DYNAMIC, or MODE_CONTINUOUS in ``continuous`` mode.
        """
        p = self.p
        k = self.periods
        held = self._held(t)
        dynamic = regime(held, p)
        both = candidates(u_star, zn, p)
        kappa = np.where(dynamic, both[1], both[0])
        if not self.started:  # t = 0: always an event, u initialised to κ
            fired = np.ones(self.n, bool)
            self.started = True
        elif p.mode == "dynamic":
            fired = dynamic_fires(self.eta_d, margin(kappa, held, dynamic, p), p)
        elif p.mode == "self":
            fired = k >= self.next_event
        else:
            fired = fires(kappa, held, dynamic, p)
        if p.hold == "zero":
            sent = kappa
            if self.leads:  # one value: κ led along the hold's slope (hold.led_value)
                thr = threshold(kappa, regime(kappa, p), p)
                sent = led_value(kappa, self._slope(both, u_star, zn, ff_rate, dynamic), p.hold_lead, thr)  # type: ignore[arg-type]
            self.u = np.where(fired, sent, self.u)
        else:
            slope = self._slope(both, u_star, zn, ff_rate, dynamic)
            self.kappa_s = np.where(fired, kappa, self.kappa_s)
            self.slope_s = np.where(fired, slope, self.slope_s)
            self.t_s = np.where(fired, t, self.t_s)
            self.u = np.where(fired, kappa, held)
        if p.mode == "dynamic":
            self.eta_d = dynamic_update(self.eta_d, margin(kappa, self.u, dynamic, p), p, self.dt)
            assert np.all(self.eta_d >= 0), f"dynamic trigger: η < 0 ({self.eta_d.min()!r}) at t = {t}"
        if p.mode == "self":
            self._next_self(k, fired, kappa, both)
        if p.hold != "zero" or p.mode == "self" or self.leads:
            self._kappa_hist = [*self._kappa_hist[-1:], both]
        self.periods += 1  # the events are counted from these lists when asked (static/dynamic_events)
        self._times.append(float(t))
        self._fired.append(fired)
        self._dynamic.append(dynamic)
        if p.mode == "continuous":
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
        static, dynamic = self.static_events, self.dynamic_events  # each counted from the history once
        events = static + dynamic
        cont = self.periods
        times = self.event_times()
        min_gap = metrics.min_gaps(self._times, self._fired, self.n)
        rate = [(cont - int(e)) / cont if cont else 0.0 for e in events]
        values = events * values_per_event(self.p.hold)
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


def make_trigger(cfg: ControllerConfig, n_followers: int, dt: float) -> HybridTrigger:
    """The trigger ``cfg`` describes for N followers and control period h (ConfigError on bad per-follower
    lengths or a dynamic rule that breaks θ e^{−βh} ≥ h)."""
    kw = {name: getattr(cfg, name) for name in PER_FOLLOWER}
    try:
        return HybridTrigger(
            TriggerParams(
                mode=cfg.trigger,
                switch=cfg.switch,
                dynamic_law=cfg.dynamic_law,
                hold=cfg.hold,
                hold_slope=cfg.hold_slope,
                **kw,
            ),
            n_followers,
            dt,
        )
    except ValueError as exc:
        raise ConfigError(f"controller.{exc}") from None
