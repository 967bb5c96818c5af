"""First-order hold with the feed-forward slope (controller.hold_slope = "feedforward") and the leader's jerk."""

from __future__ import annotations

import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.control import make_controller
from etc_mujoco.control.base import Observation
from etc_mujoco.control.trigger import Trigger, TriggerParams
from etc_mujoco.errors import ConfigError
from etc_mujoco.problem.reference import Reference

H = 0.25


@pytest.mark.parametrize("shape", ["paper", "chirp", "sine", "constant"])
def test_leader_jerk_is_the_derivative_of_the_acceleration(shape):
    """y⃛_r against a central difference of the analytic ÿ_r (an independent oracle), scaled and shifted."""
    ref = Reference(C.LeaderConfig(shape=shape, amplitude=0.7, offset=0.2, time_scale=1.3, frequency=2.0))
    t = np.linspace(0.1, 14.0, 97)
    d = 1e-5
    fd = (np.asarray(ref(t + d)[2]) - np.asarray(ref(t - d)[2])) / (2 * d)
    jerk = np.asarray(ref.jerk(t))
    scale = max(1.0, float(np.max(np.abs(fd))))
    assert np.max(np.abs(jerk - fd)) < 1e-6 * scale
    if shape != "constant":
        assert np.max(np.abs(jerk)) > 1.0  # not trivially zero
    assert isinstance(ref.jerk(0.3), float)


def script(p: TriggerParams, u_star, ff_rate):
    trig = Trigger(p, 1, H)
    us, fired = [], []
    for k, (u, f) in enumerate(zip(u_star, ff_rate)):
        out, _, fi, _ = trig.step(k * H, np.array([u], float), np.zeros(1), np.array([f], float))
        us.append(out[0])
        fired.append(bool(fi[0]))
    return us, fired, trig


def test_feedforward_slope_hand_computed():
    """λ = 2.5, λ̄ = 0 (κ = u*), h = 0.25; u* = 0, 1, 2, 3, 4, 4, 4, 4, 4 with ḟ = 4, 4, 4, 4, 0, ….

    Feed-forward slope: the event at k = 0 transmits (κ, s) = (0, 4/s); the actuator applies
    k = 0, 1, 2, 3, 4, 5, 6 — no event until k = 7, where it would apply 7: |4 − 7| ≥ 2.5 fires with
    s = ḟ_7 = 0. The κ-difference slope needs an extra event at k = 3 (test_control_variants).
    """
    u_star = [0, 1, 2, 3, 4, 4, 4, 4, 4]
    rate = [4, 4, 4, 4, 0, 0, 0, 0, 0]
    p = TriggerParams(H_g=1e9, lam=2.5, lam_bar=0.0, hold="first-order", hold_slope="feedforward")
    us, fired, trig = script(p, u_star, rate)
    assert [k for k, f in enumerate(fired) if f] == [0, 7]
    assert us == [0, 1, 2, 3, 4, 5, 6, 4, 4]
    assert trig.hold.slope_s[0] == 0.0 and trig.hold.kappa_s[0] == 4.0
    _, fired_k, _ = script(TriggerParams(H_g=1e9, lam=2.5, lam_bar=0.0, hold="first-order"), u_star, rate)
    assert [k for k, f in enumerate(fired_k) if f] == [0, 3, 7]


def test_feedforward_slope_follows_the_regime_formula():
    """Signed eq. (19), z_n = 0: κ = (1 + ϱ)u*, so s = (1 + ϱ)ḟ = 1.5 · 4 = 6; ḟ is required."""
    p = TriggerParams(H_g=0.0, rho=0.5, rho_bar=1.0, dynamic_law="signed", hold="first-order", hold_slope="feedforward")
    trig = Trigger(p, 1, H)
    trig.step(0.0, np.array([1.0]), np.zeros(1), np.array([4.0]))
    assert trig.hold.slope_s[0] == 6.0 and trig.hold.kappa_s[0] == 1.5
    with pytest.raises(ValueError, match="ff_rate"):
        Trigger(p, 1, H).step(0.0, np.array([1.0]), np.zeros(1))


def _controller(terms: str, gain: str = "inertia"):
    cfg = C.ControllerConfig(
        feedforward="known",
        hold="first-order",
        hold_slope="feedforward",
        hold_slope_terms=terms,
        input_gain=gain,
        zeta=(2.0,),
    )
    A = np.array([[0.0, 0.0], [1.0, 0.0]])  # follower 2 hears follower 1
    return make_controller(cfg, A, np.array([1.0, 0.0]), 0.5)


def _run(ctrl, velocities):
    out = []
    for k, yd in enumerate(velocities):
        ctrl.step(
            Observation(
                t=0.5 * k, y=np.zeros(2), y_dot=np.array(yd, float), y_r=0.0, y_r_dot=0.0, y_r_ddot=1.0, y_r_dddot=10.0
            )
        )
        out.append(ctrl.ff_rate.copy())
    return out


def test_controller_feedforward_rate_hand_computed():
    """h = 0.5, ζ_1 = 2, η = (1, 1), ÿ_r = 1, y⃛_r = 10; ẏ = (0,0), (1,2), (3,3).

    ŷ̈ = (2, 4) at k = 1, (4, 2) at k = 2; ŷ⁽³⁾ = 0 at k = 1 (one difference only), (4, −4) at k = 2.
    k = 1: ḟ_1 = 10 − 2(2 − 1) = 8, ḟ_2 = 0 − 2(4 − 2) = −4.
    k = 2: ḟ_1 = 10 − 2(4 − 1) = 4, ḟ_2 = 4 − 2(2 − 4) = 8. Leader terms only: (10, 0).
    A torque input multiplies by 𝓘_nom = 10.5.
    """
    rates = _run(_controller("all"), [(0, 0), (1, 2), (3, 3)])
    assert rates[1].tolist() == [8.0, -4.0] and rates[2].tolist() == [4.0, 8.0]
    assert _run(_controller("leader"), [(0, 0), (1, 2), (3, 3)])[2].tolist() == [10.0, 0.0]
    assert _run(_controller("all", "torque"), [(0, 0), (1, 2), (3, 3)])[2].tolist() == [42.0, 84.0]


@pytest.mark.parametrize(
    "kw",
    [
        dict(hold="zero", feedforward="known", hold_slope="feedforward"),
        dict(hold="first-order", feedforward="none", hold_slope="feedforward"),
        dict(hold="first-order", feedforward="known", hold_slope="feedforward", trigger="self"),
        dict(hold="first-order", feedforward="known", hold_slope_terms="leader"),
        dict(hold_slope="smooth"),
    ],
)
def test_feedforward_slope_config_errors(kw):
    with pytest.raises(ConfigError, match="controller.hold_slope"):
        C.ControllerConfig(**kw)


def test_zero_feedforward_rate_is_the_zero_hold():
    """An unpinned follower with hold_slope_terms = "leader" gets ḟ = 0: the same u and events as a zero hold."""
    u_star = [0, 1, 2, 3, 4, 4, 4, 4, 1, 0]
    zero = [0.0] * len(u_star)
    u_z, f_z, _ = script(TriggerParams(H_g=1e9, lam=2.5, lam_bar=0.0), u_star, zero)
    u_f, f_f, _ = script(
        TriggerParams(H_g=1e9, lam=2.5, lam_bar=0.0, hold="first-order", hold_slope="feedforward"), u_star, zero
    )
    assert u_f == u_z and f_f == f_z and [k for k, f in enumerate(f_z) if f] == [0, 3, 9]
