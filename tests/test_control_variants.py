"""Trigger and hold variants beyond the paper (dynamic, self-triggered, first-order hold, per-follower
constants): hand-computed sequences, and a scalar reference implementation as oracle.

Scripts use z_n = 0 and a huge 𝓗_g, so the regime is static and κ = u* exactly (eq. 18 with
tanh 0 = 0): κ is scripted directly. A period of h = 0.25 s keeps every number exact in binary.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.control.conditions import check_conditions
from etc_mujoco.control.trigger import Trigger, TriggerParams, make_trigger
from etc_mujoco.errors import ConfigError

H = 0.25


def script(p: TriggerParams, kappa, dt: float = H):
    """Run a scripted κ sequence (one follower or ``(K, N)``); (applied u, fired) as arrays ``(K, N)``."""
    k = np.asarray(kappa, float)
    k = k[:, None] if k.ndim == 1 else k
    trig = Trigger(p, k.shape[1], dt)
    us, fired = [], []
    for i, row in enumerate(k):
        u, _, f, _ = trig.step(i * dt, row, np.zeros(k.shape[1]))
        us.append(u)
        fired.append(f)
    return np.array(us), np.array(fired), trig


# ------------------------------------------------------------------------------------------
# Girard's dynamic rule
# ------------------------------------------------------------------------------------------


def test_dynamic_rule_hand_computed():
    """λ = 1, h = 0.01, β = 0, θ = 0.02, κ = 0, 1.4, 1.4, 1.4.

    k=0 fires (u = 0), m after = 1 → η₁ = 0.01. k=1: m = 1 − 1.4 = −0.4, η + θm = 0.01 − 0.008 > 0:
    no event (the static rule fires here), η₂ = 0.01 − 0.004 = 0.006. k=2: 0.006 − 0.008 < 0: event,
    u = 1.4, m after = 1, η₃ = 0.016. k=3: π = 0, no event, η₄ = 0.026.
    """
    p = TriggerParams(mode="dynamic", H_g=1e9, lam=1.0, dyn_beta=0.0 + 1e-300, dyn_theta=0.02)
    trig = Trigger(p, 1, 0.01)
    etas, fired = [], []
    for k, kap in enumerate([0.0, 1.4, 1.4, 1.4]):
        _, _, f, _ = trig.step(k * 0.01, np.array([kap]), np.zeros(1))
        fired.append(bool(f[0]))
        etas.append(float(trig.rule.eta_d[0]))
    assert fired == [True, False, True, False]
    np.testing.assert_allclose(etas, [0.01, 0.006, 0.016, 0.026], rtol=1e-12)
    static = script(TriggerParams(H_g=1e9, lam=1.0), [0.0, 1.4, 1.4, 1.4], 0.01)[1][:, 0].tolist()
    assert static == [True, True, False, False]


def test_dynamic_rule_large_theta_is_the_static_rule_and_eta_stays_nonnegative():
    rng = np.random.default_rng(3)
    kappa = np.cumsum(rng.normal(0, 0.6, (400, 4)), axis=0)
    u_st, f_st, _ = script(TriggerParams(H_g=1e9, lam=1.0), kappa, 0.01)
    u_dy, f_dy, trig = script(
        TriggerParams(mode="dynamic", H_g=1e9, lam=1.0, dyn_beta=5.0, dyn_theta=1e12), kappa, 0.01
    )
    assert np.array_equal(f_st, f_dy) and np.array_equal(u_st, u_dy)
    # a small θ banks margin: strictly fewer events on the same sequence, η ≥ 0 throughout (asserted inside)
    _, f_small, trig = script(
        TriggerParams(mode="dynamic", H_g=1e9, lam=1.0, dyn_beta=5.0, dyn_theta=0.05), kappa, 0.01
    )
    assert (f_small.sum(axis=0) < f_st.sum(axis=0)).all()
    assert (trig.rule.eta_d >= 0).all()


def test_dynamic_rule_refuses_parameters_that_let_eta_go_negative():
    """θ e^{−βh} ≥ h is what keeps η ≥ 0 between events; θ = 0.009 < h = 0.01 breaks it."""
    cfg = C.ControllerConfig(trigger="dynamic", dyn_theta=0.009, dyn_beta=1.0)
    with pytest.raises(ConfigError, match=r"dyn_theta.*h = 0.01"):
        make_trigger(cfg, 3, 0.01)
    make_trigger(
        C.ControllerConfig(trigger="dynamic", dyn_theta=0.0102, dyn_beta=1.0), 3, 0.01
    )  # 0.0102·e^−0.01 ≥ 0.01


# ------------------------------------------------------------------------------------------
# First-order (predictive) hold
# ------------------------------------------------------------------------------------------


def test_first_order_hold_hand_computed():
    """λ = 2.5, h = 0.25: κ = 0, 1, 2, 3, 4, 4, 4, 4, 4.

    Zero hold: events at k = 0 (u = 0) and k = 3 (|3 − 0| ≥ 2.5, u = 3); then |4 − 3| < 2.5.
    First-order hold: the same until k = 3, where the slope (3 − 2)/0.25 = 4/s is transmitted;
    the actuator applies 3 + 4(t − 0.75) = k: 4, 5, 6 at k = 4, 5, 6 (π = 0, −1, −2), and at k = 7
    it would apply 7: |4 − 7| ≥ 2.5 fires, slope (4 − 4)/0.25 = 0, u = 4 from then on.
    """
    kappa = [0, 1, 2, 3, 4, 4, 4, 4, 4]
    u0, f0, _ = script(TriggerParams(H_g=1e9, lam=2.5), kappa)
    assert np.flatnonzero(f0[:, 0]).tolist() == [0, 3]
    assert u0[:, 0].tolist() == [0, 0, 0, 3, 3, 3, 3, 3, 3]
    u1, f1, trig = script(TriggerParams(H_g=1e9, lam=2.5, hold="first-order"), kappa)
    assert np.flatnonzero(f1[:, 0]).tolist() == [0, 3, 7]
    assert u1[:, 0].tolist() == [0, 0, 0, 3, 4, 5, 6, 4, 4]
    assert trig.hold.slope_s[0] == 0.0 and trig.hold.kappa_s[0] == 4.0 and trig.hold.t_s[0] == 7 * H


def test_first_order_slope_ignores_a_regime_switch():
    """The transmitted slope is the difference of the candidate of the regime in force, so the jump
    from eq. (18) to eq. (19) when |u| crosses 𝓗_g is not extrapolated.

    signed eq. (19) with z = 0 is κ = (1 + ϱ) u*. u* = 0, 10, 24 (𝓗_g = 15, λ = 5, ϱ = 0.5, λ* = 1):
    k=1 static, |10 − 0| ≥ 5 fires, slope (10 − 0)/h = 40; k=2 the held value is 10 + 40·0.25 = 20 ≥ 𝓗_g:
    dynamic, κ = 1.5·24 = 36, |36 − 20| = 16 ≥ 0.5·20 + 1 fires with slope (36 − 1.5·10)/h = 84 (not
    (36 − 10)/h = 104 from mixing the two formulas).
    """
    p = TriggerParams(H_g=15.0, lam=5.0, rho=0.5, lam_star=1.0, rho_bar=3.0, dynamic_law="signed", hold="first-order")
    _, f, trig = script(p, [0.0, 10.0, 24.0])
    assert f[:, 0].tolist() == [True, True, True]
    assert trig.hold.kappa_s[0] == 36.0 and trig.hold.slope_s[0] == 84.0


# ------------------------------------------------------------------------------------------
# Self-triggered
# ------------------------------------------------------------------------------------------


def test_self_triggered_zero_hold_hand_computed():
    """κ = k (rate 4/s), λ = 2.5, g = 1, τ ∈ [0.25, 2] s, h = 0.25.

    k=0: no history → τ_min → next event k = 1. At k = 1, 3, 5: τ = 2.5/4 = 0.625 s → 2 periods.
    From k = 6 κ stays at 6: the event at k = 7 sees rate 0 → τ_max = 2 s → next at k = 15.
    A jump of κ to 1000 at k = 8 between events is not seen (nothing is monitored in between).
    """
    kappa = [0, 1, 2, 3, 4, 5, 6, 6, 1000, 6, 6, 6, 6, 6, 6, 6, 6]
    p = TriggerParams(mode="self", H_g=1e9, lam=2.5, self_tau_min=0.25, self_tau_max=2.0)
    u, f, _ = script(p, kappa)
    assert np.flatnonzero(f[:, 0]).tolist() == [0, 1, 3, 5, 7, 15]
    assert u[8, 0] == 6.0 and u[15, 0] == 6.0


def test_self_triggered_first_order_hold_and_minimum_inter_event_time():
    """κ = k² (κ̈ = 2/h² = 32/s²), λ = 16, g = 1: τ = √(2·16/32) = 1 s = 4 periods, once κ̈ has
    history (k ≥ 2); before that τ_min. With τ_min = 0.75 s every gap is ≥ 3 periods."""
    kappa = [float(k * k) for k in range(12)]
    p = TriggerParams(mode="self", hold="first-order", H_g=1e9, lam=16.0, self_tau_min=0.25, self_tau_max=5.0)
    u, f, _ = script(p, kappa)
    assert np.flatnonzero(f[:, 0]).tolist() == [0, 1, 2, 6, 10]
    assert u[3, 0] == 4.0 + 12.0 * 0.25  # κ₂ = 4 with slope (4 − 1)/0.25 = 12
    p2 = TriggerParams(mode="self", H_g=1e9, lam=0.01, self_tau_min=0.75, self_tau_max=5.0)
    _, f2, trig2 = script(p2, np.cumsum(np.random.default_rng(0).normal(0, 5, 60)))
    assert np.flatnonzero(f2[:, 0]).tolist() == list(range(0, 60, 3))  # tiny λ: always the minimum, 3 periods
    assert min(trig2.summary()["min_inter_event"]) == pytest.approx(0.75)


# ------------------------------------------------------------------------------------------
# Per-follower constants, against a scalar reference implementation
# ------------------------------------------------------------------------------------------


def reference_trigger(
    kappa: list[float], *, lam: float, hold: str, mode: str, beta: float, theta: float, dt: float
) -> tuple[list[float], list[bool]]:
    """One follower, static regime, written with Python floats from the docstring's equations."""
    u = ks = ss = ts = 0.0
    eta = 0.0
    prev = None
    us, fired = [], []
    for k, kap in enumerate(kappa):
        t = k * dt
        held = u if hold == "zero" else ks + ss * (t - ts)
        m = lam - abs(kap - held)
        if k == 0:
            fire = True
        elif mode == "dynamic":
            fire = eta + theta * m <= 0
        else:
            fire = abs(kap - held) >= lam
        if fire:
            ks, ss, ts = kap, (0.0 if prev is None else (kap - prev) / dt), t
            u = kap
        else:
            u = held
        if mode == "dynamic":
            eta = math.exp(-beta * dt) * eta + dt * (lam - abs(kap - u))
        prev = kap
        us.append(u)
        fired.append(fire)
    return us, fired


@pytest.mark.parametrize(
    "mode,hold", [("hybrid", "zero"), ("hybrid", "first-order"), ("dynamic", "zero"), ("dynamic", "first-order")]
)
def test_vectorized_per_follower_equals_scalar_reference(mode, hold):
    rng = np.random.default_rng(7)
    t = np.arange(300) * 0.01
    kappa = np.column_stack([40 * np.sin(3 * t) + rng.normal(0, 0.3, t.size) for _ in range(3)])
    lam, beta, theta = (1.0, 2.5, 4.0), (1.0, 5.0, 20.0), (0.5, 1.0, 3.0)
    p = TriggerParams(mode=mode, hold=hold, H_g=1e9, lam=lam, dyn_beta=beta, dyn_theta=theta)
    u, f, _ = script(p, kappa, 0.01)
    for i in range(3):
        ru, rf = reference_trigger(
            kappa[:, i].tolist(), lam=lam[i], hold=hold, mode=mode, beta=beta[i], theta=theta[i], dt=0.01
        )
        assert f[:, i].tolist() == rf
        np.testing.assert_allclose(u[:, i], ru, rtol=0, atol=1e-9)
    assert len({int(n) for n in f.sum(axis=0)}) >= 2  # the followers' constants really differ


def test_per_follower_lists_in_config_broadcast_and_check():
    cfg = C.ControllerConfig(lam=(10.0, 20.0, 30.0), rho=0.28, rho_bar=(5.0, 5.0, 4.0), lam_star=3.2)
    assert cfg.per_follower("lam", 6) == (10.0, 20.0, 30.0) * 2  # a batched Monte Carlo scene repeats cyclically
    with pytest.raises(ConfigError, match=r"controller\.lam has 3 values for 4 followers"):
        cfg.per_follower("lam", 4)
    with pytest.raises(ConfigError, match=r"controller\.lam has 3 per-follower values for 4 followers"):
        make_trigger(cfg, 4, 0.01)
    # ϱ̄ = 4 < λ*/(1 − ϱ) ≈ 4.44 only for follower 3: the warning names it
    warns = check_conditions(C.ControllerConfig(phi_c=10.0, rho_bar=(5.0, 5.0, 4.0)))
    assert warns == ["follower 3: rho_bar = 4 <= lam_star/(1 - rho) = 4.444 breaks ϱ̄ > λ*/(1 − ϱ) (eq. 19)"]
    assert C.from_dict({"controller": {"lam": [1, 2]}}).controller.lam == (1.0, 2.0)
    with pytest.raises(ConfigError, match=r"controller\.lam\[1\] must be a number"):
        C.from_dict({"controller": {"lam": [1, "x"]}})
    with pytest.raises(ConfigError, match=r"controller\.self_tau_min = 0\.3 must be <= controller\.self_tau_max"):
        C.ControllerConfig(self_tau_min=0.3, self_tau_max=0.2)


def test_equal_per_follower_values_give_the_scalar_run_bit_for_bit():
    from etc_mujoco import sim

    over = {"sim.duration": 1.0, "record.mcap": False, "record.rerun": False}
    a = sim.simulate(C.load(preset="tuned", overrides=over)).trajectory
    b = sim.simulate(
        C.load(
            preset="tuned",
            overrides={**over, "controller.lam": [15.0, 15.0, 15.0], "controller.H_g": [30.0, 30.0, 30.0]},
        )
    ).trajectory
    assert a.triggered.sum() > 20
    assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y)
