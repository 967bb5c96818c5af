"""The led zero hold (controller.hold_lead) and the low-passed neighbour accelerations (neighbour_accel_tau)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.control import make_controller
from etc_mujoco.control.base import Observation
from etc_mujoco.control.trigger import LEAD_CAP, led_value
from etc_mujoco.control.trigger import Trigger, TriggerParams
from etc_mujoco.errors import ConfigError

H = 0.25


def script(p: TriggerParams, u_star, ff_rate):
    trig = Trigger(p, 1, H)
    us, fired = [], []
    for k, (u, f) in enumerate(zip(u_star, ff_rate)):
        out, _, fi, _ = trig.step(k * H, np.array([u], float), np.zeros(1), np.array([f], float))
        us.append(float(out[0]))
        fired.append(bool(fi[0]))
    return us, fired, trig


def test_led_zero_hold_hand_computed():
    """λ = 2.5, λ̄ = 0 (κ = u*), h = 0.25, u* = k (a ramp of 4 /s) with ḟ = 4; lead L = 0.25 s.

    Each event transmits κ + 4 · 0.25 = κ + 1 (cap 0.9 · 2.5 = 2.25 not reached) and the actuator
    holds it: events at k = 0 (sends 1), 4 (|4 − 1| = 3 ≥ 2.5, sends 5), 8 (sends 9); the plain zero
    hold fires at 0, 3, 6 (|π| from 0 to λ: every 2.5 units instead of 3.5).
    """
    u_star = list(range(10))
    rate = [4.0] * 10
    base = dict(H_g=1e9, lam=2.5, lam_bar=0.0, hold_slope="feedforward")
    us, fired, trig = script(TriggerParams(**base, hold_lead=0.25), u_star, rate)
    assert [k for k, f in enumerate(fired) if f] == [0, 4, 8]
    assert us == [1, 1, 1, 1, 5, 5, 5, 5, 9, 9]
    s = trig.summary()
    assert s["values_sent"] == s["events"] == [3]  # a led zero hold still sends one value per event
    _, fired0, _ = script(TriggerParams(**base), u_star, rate)
    assert [k for k, f in enumerate(fired0) if f] == [0, 3, 6, 9]


def test_lead_is_capped_below_the_threshold():
    """|v − κ| ≤ 0.9 thr: a steep slope cannot make the input error after an event reach the threshold."""
    v = led_value(np.array([0.0, 0.0, 1.0]), np.array([1e6, -1e6, 2.0]), 0.01, np.array([10.0, 10.0, 10.0]))
    assert v.tolist() == [LEAD_CAP * 10.0, -LEAD_CAP * 10.0, 1.02]
    us, fired, _ = script(
        TriggerParams(H_g=1e9, lam=2.5, lam_bar=0.0, hold_slope="feedforward", hold_lead=10.0), [0, 0], [100.0, 100.0]
    )
    assert fired == [True, False] and us[0] == pytest.approx(LEAD_CAP * 2.5)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(hold="first-order", hold_lead=0.01), "hold_lead"),
        (dict(hold_lead=-0.01), "hold_lead"),
        (dict(neighbour_accel_tau=-1.0), "neighbour_accel_tau"),
    ],
)
def test_lead_and_filter_config_errors(kw, match):
    with pytest.raises(ConfigError, match=match):
        C.ControllerConfig(**kw)


def test_led_zero_hold_accepts_the_feedforward_slope():
    cfg = C.ControllerConfig(feedforward="known", hold_slope="feedforward", hold_slope_terms="leader", hold_lead=0.01)
    assert cfg.hold == "zero"


def _ff(tau: float, velocities):
    cfg = C.ControllerConfig(feedforward="known", input_gain="inertia", zeta=(2.0,), neighbour_accel_tau=tau)
    A = np.array([[0.0, 0.0], [1.0, 0.0]])  # follower 2 hears follower 1
    ctrl = make_controller(cfg, A, np.array([1.0, 0.0]), 0.5)
    out = []
    for k, yd in enumerate(velocities):
        obs = Observation(t=0.5 * k, y=np.zeros(2), y_dot=np.array(yd, float), y_r=0.0, y_r_dot=0.0, y_r_ddot=1.0)
        ctrl.step(obs)
        out.append(ctrl.ff.copy())
    return out


def test_neighbour_acceleration_low_pass_hand_computed():
    """h = 0.5, ζ_1 = 2, ẏ_1 = 0, 1, 3, ẏ_2 = 0: raw ŷ̈_1 = 0, 2, 4. With τ_a, α = 1 − e^{−h/τ_a}:
    ŷ̈_f = 0, 2α, 2α + α(4 − 2α). Follower 2's feed-forward f_2 = v̇_2 − ζ_1(ẏ_2 − v_2) = ŷ̈_f,1 + 2 ẏ_1."""
    vel = [(0, 0), (1, 0), (3, 0)]
    tau = 0.5 / math.log(2.0)  # α = 1/2
    raw, filt = _ff(0.0, vel), _ff(tau, vel)
    assert [f[1] for f in raw] == [0.0, 2.0 + 2.0, 4.0 + 6.0]
    assert [f[1] for f in filt] == pytest.approx([0.0, 1.0 + 2.0, 2.5 + 6.0], abs=1e-12)
    assert [f[0] for f in filt] == [f[0] for f in raw]  # follower 1 has no neighbour: unchanged
