r"""Trigger rules: when an event happens, one small class per ``controller.trigger`` word.

A rule decides the regime from the held u (eq. 17) and whether follower i transmits this period;
the formulas it shares (thresholds, candidates, margins, the dynamic and self-triggered steps) are
pure functions below. A rule is registered under its config word with :func:`register_rule`;
:data:`RULES` holds exactly the words of :data:`~etc_mujoco.config.TRIGGER_MODES`
(tests/test_control_trigger.py::test_every_config_word_has_a_strategy). docs/extending.md says how
to add one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from .. import laws
from ..base import MODE_CONTINUOUS, MODE_DYNAMIC, MODE_STATIC, FloatArray
from .params import TriggerParams, values

Bools = npt.NDArray[np.bool_]

assert (MODE_STATIC, MODE_DYNAMIC) == (0, 1)  # TriggerRule.mode writes the regime as dynamic.astype(int8)


def candidates(u_star: FloatArray, zn: FloatArray, p: TriggerParams) -> FloatArray:
    """Both candidates, ``(2, N)``: row 0 eq. (18) (static), row 1 eq. (19) or its signed reading (dynamic)
    (:func:`~..laws.kappa_both`: the bits of :func:`~..laws.kappa_static` and :func:`~..laws.kappa_dynamic`)."""
    return laws.kappa_both(
        u_star,
        zn,
        p.lam_bar,  # type: ignore[arg-type]
        p.rho,  # type: ignore[arg-type]
        p.rho_bar,  # type: ignore[arg-type]
        p.upsilon,  # type: ignore[arg-type]
        signed=p.dynamic_law != "literal",
    )


def candidate(u_star: FloatArray, zn: FloatArray, dynamic: Bools, p: TriggerParams) -> FloatArray:
    """κ_i: eq. (18) where static, eq. (19) (or its signed reading) where dynamic, ``(N,)``."""
    k_static, k_dynamic = candidates(u_star, zn, p)
    return np.where(dynamic, k_dynamic, k_static)


def threshold(u_held: FloatArray, dynamic: Bools, p: TriggerParams) -> FloatArray:
    """The hybrid threshold of eq. (17): ϱ|u| + λ* where dynamic, λ where static, ``(N,)``."""
    # static threshold: the constant λ (laws.threshold_static), broadcast by np.where
    scalar = isinstance(p.lam, (float, int)) or (isinstance(p.lam, np.ndarray) and p.lam.ndim == 0)  # np.ndim(λ) == 0
    lam = float(p.lam) if scalar else p.lam  # type: ignore[arg-type]
    return np.where(dynamic, laws.threshold_dynamic(u_held, p.rho, p.lam_star), lam)  # type: ignore[arg-type]


def margin(kappa: FloatArray, u_held: FloatArray, dynamic: Bools, p: TriggerParams) -> FloatArray:
    """m = thr − |π| (positive while no static event is due), ``(N,)``."""
    return threshold(u_held, dynamic, p) - np.abs(kappa - u_held)


def dynamic_fires(eta: FloatArray, m: FloatArray, p: TriggerParams) -> Bools:
    """Girard's dynamic rule: event where η + θ m ≤ 0, ``(N,)``."""
    return eta + p.dyn_theta * m <= 0


def dynamic_update(eta: FloatArray, m_after: FloatArray, p: TriggerParams, dt: float) -> FloatArray:
    """η_{k+1} = e^{−βh} η_k + h m_k (m_k after the decision), ``(N,)``."""
    return np.exp(-np.asarray(p.dyn_beta, float) * dt) * eta + dt * m_after


def backward_difference(
    hist: list[FloatArray], both: FloatArray, dynamic: Bools, order: int, dt: float
) -> FloatArray | None:
    """Backward difference of the controller's own κ over h (order 1) or h² (order 2), ``(N,)``,
    of the candidate of the regime ``dynamic`` names (so a regime switch is no jump); None without
    history. ``both`` is this period's :func:`candidates`, ``hist`` the last two periods' (oldest first)."""
    if len(hist) < order:
        return None
    row = dynamic.astype(np.intp)[None]
    pick = lambda a: np.take_along_axis(a, row, 0)[0]  # noqa: E731
    if order == 1:
        return (pick(both) - pick(hist[-1])) / dt
    return (pick(both) - 2.0 * pick(hist[-1]) + pick(hist[-2])) / (dt * dt)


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


def self_bound(thr: FloatArray, d: FloatArray | None, order: int, p: TriggerParams) -> FloatArray:
    """The self-triggered bound τ [s] before clipping, ``(N,)`` (NaN without history, +∞ for a zero rate).

    ``order`` 1 (zero hold): π(t_s + τ) ≈ κ̇ τ, so τ = g·thr/|κ̇|; ``order`` 2 (first-order hold):
    π ≈ ½ κ̈ τ², so τ = √(2 g·thr/|κ̈|). ``d`` is the backward difference κ̇ or κ̈ of the controller's κ.
    """
    g = np.asarray(p.self_gain, float)
    if d is None:
        return np.full(np.shape(thr), np.nan)
    r = np.abs(d)
    safe = np.where(r > 0, r, 1.0)
    tau = g * thr / safe if order == 1 else np.sqrt(2.0 * g * thr / safe)
    return np.where(r > 0, tau, np.inf)


class TriggerRule:
    """The hybrid rule of the paper, eq. (17); the base of every rule.

    Subclasses override :meth:`fires` (and :meth:`regime`, :meth:`after`, :meth:`mode` where they
    differ). A rule keeps its own state (reset by :meth:`reset`) and reads its constants from
    ``p`` only.

    Args:
        p: the constants, already expanded per follower.
        dt: control period h [s].
        hold_order: the hold's :attr:`~.hold.Hold.order` (π grows like τ^order between events).
    """

    #: True when the rule reads the controller's last two candidate pairs (:func:`backward_difference`).
    needs_history: ClassVar[bool] = False
    #: True when the relative threshold ϱ|u| + λ* can apply, so the paper's ϱ̄ > λ*/(1 − ϱ) is checked.
    uses_relative: ClassVar[bool] = True

    def __init__(self, p: TriggerParams, dt: float, hold_order: int = 1) -> None:
        self.p = p
        self.dt = float(dt)
        self.hold_order = hold_order
        self.large_is_dynamic = p.switch == "equations"  # prose: the opposite reading of eq. (17)

    def reset(self, n: int) -> None:
        """Forget the state of a previous run (none for the hybrid rule)."""

    def regime(self, u_held: FloatArray) -> Bools:
        """True where the *dynamic* regime applies, ``(N,)``: equations: |u| ≥ 𝓗_g; prose: |u| < 𝓗_g."""
        large = np.abs(np.asarray(u_held, float)) >= self.p.H_g
        return large if self.large_is_dynamic else ~large

    def fires(self, k: int, kappa: FloatArray, held: FloatArray, dynamic: Bools) -> Bools:
        """Event test of eq. (17) at period k: |π| = |κ − u| ≥ λ (static) or ≥ ϱ|u| + λ* (dynamic), ``(N,)``."""
        return np.abs(kappa - held) >= threshold(held, dynamic, self.p)

    def after(
        self,
        t: float,
        k: int,
        fired: Bools,
        kappa: FloatArray,
        both: FloatArray,
        dynamic: Bools,
        applied: FloatArray,
        hist: list[FloatArray],
    ) -> None:
        """Update the rule's state once the hold has applied this period's decision (``applied``, ``(N,)``);
        ``hist`` is the last two periods' candidates (kept when :attr:`needs_history`)."""

    def mode(self, dynamic: Bools) -> npt.NDArray[np.int8]:
        """What :attr:`~..base.ControlOutput.mode` reports: MODE_DYNAMIC where dynamic, MODE_STATIC elsewhere."""
        return dynamic.astype(np.int8)


#: Every rule by its config word (``controller.trigger``).
RULES: dict[str, type[TriggerRule]] = {}


def register_rule(name: str) -> Callable[[type[TriggerRule]], type[TriggerRule]]:
    """Class decorator: make ``cls`` the rule of ``controller.trigger = name``."""

    def add(cls: type[TriggerRule]) -> type[TriggerRule]:
        RULES[name] = cls
        return cls

    return add


register_rule("hybrid")(TriggerRule)


@register_rule("fixed")
class FixedRule(TriggerRule):
    """Ablation: always the static regime, |π| ≥ λ (eq. 18's candidate)."""

    uses_relative = False

    def regime(self, u_held: FloatArray) -> Bools:
        return np.zeros(np.shape(u_held), bool)


@register_rule("relative")
class RelativeRule(TriggerRule):
    """Ablation: always the dynamic regime, |π| ≥ ϱ|u| + λ* (eq. 19's candidate)."""

    def regime(self, u_held: FloatArray) -> Bools:
        return np.ones(np.shape(u_held), bool)


@register_rule("continuous")
class ContinuousRule(TriggerRule):
    """The paper's benchmark: the hybrid κ law and regime, an event every period."""

    def fires(self, k: int, kappa: FloatArray, held: FloatArray, dynamic: Bools) -> Bools:
        return np.ones(np.shape(kappa), bool)

    def mode(self, dynamic: Bools) -> npt.NDArray[np.int8]:
        return np.full(dynamic.shape, MODE_CONTINUOUS, np.int8)


@register_rule("dynamic")
class DynamicRule(TriggerRule):
    r"""Girard's dynamic triggering on eq. (17)'s margin m = thr − |π|, sampled every period.

    .. math:: η_{k+1} = e^{-βh} η_k + h\,m_k,\qquad \text{event at } k \iff η_k + θ\,m_k ≤ 0

    Raises:
        ValueError: θ e^{−βh} < h for some follower (η ≥ 0 needs it; the package docstring shows why).
    """

    def __init__(self, p: TriggerParams, dt: float, hold_order: int = 1) -> None:
        super().__init__(p, dt, hold_order)
        bad = values(p.dyn_theta) * np.exp(-values(p.dyn_beta) * self.dt) < self.dt
        if np.any(bad):
            raise ValueError(
                f"dyn_theta = {p.dyn_theta!r} with dyn_beta = {p.dyn_beta!r} breaks "
                f"θ·exp(−β·h) ≥ h = {self.dt:g} s (needed for η ≥ 0 in the sampled dynamic rule)"
            )

    def reset(self, n: int) -> None:
        self.eta_d = np.broadcast_to(np.asarray(self.p.dyn_eta0, float), (n,)).copy()  #: Girard's η, ``(N,)``

    def fires(self, k: int, kappa: FloatArray, held: FloatArray, dynamic: Bools) -> Bools:
        return dynamic_fires(self.eta_d, margin(kappa, held, dynamic, self.p), self.p)

    def after(
        self,
        t: float,
        k: int,
        fired: Bools,
        kappa: FloatArray,
        both: FloatArray,
        dynamic: Bools,
        applied: FloatArray,
        hist: list[FloatArray],
    ) -> None:
        self.eta_d = dynamic_update(self.eta_d, margin(kappa, applied, dynamic, self.p), self.p, self.dt)
        assert np.all(self.eta_d >= 0), f"dynamic trigger: η < 0 ({self.eta_d.min()!r}) at t = {t}"


@register_rule("self")
class SelfRule(TriggerRule):
    r"""Self-triggered: at an event the next event period from the controller's own bound on π's growth.

    .. math:: k_{next} = k + \max(⌊τ_k/h⌋, ⌈τ_{min}/h⌉, 1),\quad τ_k = \mathrm{clip}(\text{bound}, τ_{min}, τ_{max})

    (the bound is :func:`self_bound` of the hold's order at the new held u = κ, its regime and threshold).
    """

    needs_history = True

    def reset(self, n: int) -> None:
        self.next_event = np.zeros(n, np.int64)  #: period index of every follower's next event

    def fires(self, k: int, kappa: FloatArray, held: FloatArray, dynamic: Bools) -> Bools:
        return k >= self.next_event

    def after(
        self,
        t: float,
        k: int,
        fired: Bools,
        kappa: FloatArray,
        both: FloatArray,
        dynamic: Bools,
        applied: FloatArray,
        hist: list[FloatArray],
    ) -> None:
        dyn = self.regime(kappa)
        thr = threshold(kappa, dyn, self.p)
        order = self.hold_order
        tau = self_bound(thr, backward_difference(hist, both, dyn, order, self.dt), order, self.p)
        self.next_event = np.where(fired, k + self_interval(tau, self.p, self.dt), self.next_event)
