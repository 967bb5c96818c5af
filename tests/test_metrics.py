"""Scores on hand-made signals with known answers (pure numpy, no simulation)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from etc_mujoco.problem import metrics

TOL = 1e-12  # exact arithmetic on short sums


def test_rate_matches_table_one_arithmetic():
    # The paper's own rows: (1500 - 202) / 1500 = 86.53 %, ...
    assert_allclose(metrics.rate([202, 282, 303], 1500), [0.86533, 0.812, 0.798], atol=5e-6)
    assert np.isnan(metrics.rate(3, 0))


def test_integrals_of_constants_and_ramps():
    dt = 0.01
    k = 1000
    x = np.column_stack([np.full(k, 2.0), np.arange(k) * dt])  # 2 and t on [0, 10)
    assert_allclose(metrics.integral_sq(x, dt), [4.0 * k * dt, np.sum((np.arange(k) * dt) ** 2) * dt], rtol=TOL)
    cum = metrics.cumulative_integral_sq(x, dt)
    assert cum.shape == x.shape
    assert_allclose(cum[-1], metrics.integral_sq(x, dt), rtol=TOL)
    assert_allclose(cum[:, 0], 4.0 * dt * np.arange(1, k + 1), rtol=TOL)
    # left Riemann sum of t² over [0, 10) → 1000/3 to first order
    assert_allclose(cum[-1, 1], 1000.0 / 3.0, rtol=2e-3)


def test_k_terms_known_values():
    # ETC: 300 of 1500 events, ∫e² twice the benchmark's, ∫u² half of it.
    k = metrics.k_terms(
        events=300,
        continuous=1500,
        int_e2=2.0,
        int_e2_continuous=1.0,
        int_u2=5.0,
        int_u2_continuous=10.0,
        alpha=0.3,
        beta=0.6,
        gamma=0.1,
    )
    assert_allclose(k["K_trigger"], 0.8, rtol=TOL)
    assert_allclose(k["K_track"], 2.0, rtol=TOL)
    assert_allclose(k["K_control"], 0.5, rtol=TOL)
    assert_allclose(k["K_u"], 0.3 * 0.8 + 0.6 * 2.0 + 0.1 * 0.5, rtol=TOL)
    z = metrics.k_terms(
        events=1,
        continuous=1,
        int_e2=1.0,
        int_e2_continuous=0.0,
        int_u2=1.0,
        int_u2_continuous=1.0,
        alpha=0.3,
        beta=0.6,
        gamma=0.1,
    )
    assert np.isnan(z["K_track"]) and np.isnan(z["K_u"])


def test_k_u_series_step_by_step_and_final_equals_totals():
    dt, k = 0.1, 10
    trig = np.zeros((k, 2), bool)
    trig[::2, 0] = True  # follower 1: every other period
    trig[0, 1] = True  # follower 2: once
    e = np.ones((k, 2))
    e_c = np.full((k, 2), 0.5)  # K_track = 1 / 0.25 = 4 at every t
    u = np.full((k, 2), 3.0)
    u_c = np.full((k, 2), 3.0)  # K_control = 1
    s = metrics.k_u_series(
        triggered=trig, e=e, u=u, e_continuous=e_c, u_continuous=u_c, dt=dt, alpha=0.3, beta=0.6, gamma=0.1
    )
    n = np.arange(1, k + 1)
    expected_trig_1 = (n - np.cumsum(trig[:, 0])) / n
    assert_allclose(s["K_trigger"][:, 0], expected_trig_1, rtol=TOL)
    assert_allclose(s["K_trigger"][:, 1], (n - 1) / n, rtol=TOL)
    assert_allclose(s["K_track"], 4.0, rtol=TOL)
    assert_allclose(s["K_control"], 1.0, rtol=TOL)
    assert_allclose(s["K_u"], 0.3 * s["K_trigger"] + 0.6 * 4.0 + 0.1, rtol=TOL)
    tot = metrics.k_terms(
        events=trig.sum(0),
        continuous=k,
        int_e2=metrics.integral_sq(e, dt),
        int_e2_continuous=metrics.integral_sq(e_c, dt),
        int_u2=metrics.integral_sq(u, dt),
        int_u2_continuous=metrics.integral_sq(u_c, dt),
        alpha=0.3,
        beta=0.6,
        gamma=0.1,
    )
    for key in tot:
        assert_allclose(s[key][-1], tot[key], rtol=TOL)
    # an explicit benchmark count gives the same answer when the benchmark fires every period
    s2 = metrics.k_u_series(
        triggered=trig,
        e=e,
        u=u,
        e_continuous=e_c,
        u_continuous=u_c,
        dt=dt,
        alpha=0.3,
        beta=0.6,
        gamma=0.1,
        triggered_continuous=np.ones((k, 2), bool),
    )
    assert_allclose(s2["K_u"], s["K_u"], rtol=TOL)


def test_fraction_in_band():
    t = np.arange(10.0)
    x = np.array([5, 5, 5, 5, 5, 1.0, 1.05, 0.95, 1.2, 0.8])
    assert_allclose(metrics.fraction_in_band(t, x, 0.9, 1.1, after=5.0), [3 / 5], rtol=TOL)
    assert np.isnan(metrics.fraction_in_band(t, x, 0.9, 1.1, after=100.0)[0])
    assert_allclose(metrics.fraction_in_band(t, np.column_stack([x, np.ones(10)]), 0.9, 1.1, 0.0), [0.3, 1.0])


def test_inter_event_stats():
    st = metrics.inter_event_stats([0.0, 0.01, 0.05, 0.15, 0.5])
    assert_allclose([st["min"], st["median"], st["max"]], [0.01, 0.07, 0.35], rtol=1e-9)
    assert st["n_intervals"] == 4
    assert np.isnan(metrics.inter_event_stats([1.0])["min"])


def test_settling_and_errors_after_it():
    t = np.arange(0, 5, 0.5)  # 10 samples
    e = np.column_stack(
        [
            np.array([1.0, 0.5, 0.2, 0.04, 0.03, 0.02, 0.01, 0.0, 0.0, 0.0]),  # settles at t = 1.5
            np.full(10, 0.2),  # never within 0.05
        ]
    )
    out = metrics.errors_after_settling(t, e, band=0.05)
    assert_allclose(out["settling_time"][0], 1.5)
    assert_allclose(out["max_after_settling"][0], 0.04)
    assert_allclose(out["rms_after_settling"][0], np.sqrt(np.mean(e[3:, 0] ** 2)), rtol=TOL)
    assert np.isnan(out["settling_time"][1]) and np.isnan(out["rms_after_settling"][1])


def test_pareto_front():
    rms = np.array([0.1, 0.2, 0.05, 0.3, np.nan, 0.1])
    sav = np.array([0.8, 0.9, 0.5, 0.85, 0.99, 0.7])
    # (0.1, .8) front; (.2,.9) front; (.05,.5) front; (.3,.85) dominated by (.2,.9); NaN never; (.1,.7) dominated
    assert_array_equal(metrics.pareto_front(rms, sav), [True, True, True, False, False, False])


@pytest.mark.parametrize("after", [0.0, 1.0])
def test_rms_after_on_a_sine(after):
    dt = 1e-3
    t = np.arange(0, 10, dt)
    e = np.sin(2 * np.pi * t)[:, None]
    assert_allclose(metrics.rms_after(t, e, after), [np.sqrt(0.5)], rtol=1e-3)
