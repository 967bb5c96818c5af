"""The identifier's options beyond eq. (14) (etc_mujoco/control/identifier.py): laws, bases, the learned
input gain, and the ``learning`` preset that uses them (docs/paper-map.md#learning-study)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from etc_mujoco import config as C
from etc_mujoco.control import laws
from etc_mujoco.control.identifier import Identifier
from etc_mujoco.errors import ConfigError

#: Relative error allowed between an exact flow and a fine explicit integration of its rate.
FLOW_RTOL = 1e-4


def test_gradient_flow_matches_fine_integration_of_its_rate():
    """power = 1 is Ŵ̇ = δ(Q z − σŴ): its exact flow over Δt against 10⁴ Euler steps of that rate."""
    rng = np.random.default_rng(0)
    W0, Q, z = rng.normal(size=(3, 5)), rng.uniform(size=(3, 5)), rng.normal(size=3)
    delta, sigma, dt = 40.0, 0.3, 0.01
    W = W0.copy()
    laws.identifier_flow_into(W, Q, z, delta, sigma, dt, np.empty_like(W), power=1)
    ref, h = W0.copy(), dt / 10_000
    for _ in range(10_000):
        ref = ref + h * delta * (Q * z[:, None] - sigma * ref)
    assert_allclose(W, ref, rtol=FLOW_RTOL)
    cubic = W0.copy()  # power = 3 stays eq. (14)'s flow, bit for bit
    laws.identifier_flow_into(cubic, Q, z, delta, sigma, dt, np.empty_like(W))
    assert np.array_equal(cubic, laws.identifier_flow(W0, Q, z, delta, sigma, dt))


def _toy(b: float, d: float, law: str = "prediction", bound: float = 2.0, steps: int = 3000) -> Identifier:
    """A scalar loop ż = b·u + d − ff (h* = (b − 1)u + d, eq. 15 with a wrong input gain b and an offset d),
    Euler at Δt, controlled by u = u*_0/ĝ, u*_0 = −5z − ŵ_0 + ff with a known ff = 100 sin(πt)."""
    cfg = C.ControllerConfig(
        identifier_law=law,
        identifier_basis="bias",
        identifier_steps="last",
        identifier_gain=True,
        delta=3.0,
        sigma=0.001,
        gain_bound=bound,
    )
    dt = 0.01
    idf = Identifier(cfg, n=1, order=2, u_factor=0.03, dt=dt)  # s_u·u of order 1, as scaled inputs give
    z, chi = np.array([0.5]), np.zeros((4, 1))
    for k in range(steps):
        idf.predict_update(None, z)
        rest = idf.linear(1, chi)
        assert rest is not None
        ff = np.array([100.0 * np.sin(np.pi * k * dt)])
        u0 = -5.0 * z - rest + ff
        u, _, _ = idf.apply_gain(u0, u0, np.array([True]), u0)
        idf.remember(None, rest + (idf.gain() - 1.0) * u, u, ff, z)
        z = z + dt * (b * u + d - ff)
    return idf


@pytest.mark.parametrize("b", [1.5, 0.7])
def test_prediction_law_learns_a_wrong_input_gain_and_an_offset(b):
    """ĝ → b and ŵ_0 → d in the toy loop (the oracle: the toy's own b and d)."""
    idf = _toy(b, d=3.0)
    assert idf.gain()[0] == pytest.approx(b, rel=0.02)
    assert idf.W_lin[1][0, 0] == pytest.approx(3.0, rel=0.05)


def test_gain_projection_keeps_the_estimate_in_its_bounds():
    """A true gain 3 outside [1/B, B] = [0.5, 2]: the estimate stops at B."""
    g = _toy(3.0, d=0.0, bound=2.0).gain()[0]
    assert g <= 2.0 + 1e-12 and g == pytest.approx(2.0, rel=0.01)  # at the bound (the leakage σ pulls it just inside)


def test_the_options_are_checked():
    with pytest.raises(ConfigError, match="identifier_steps"):
        C.ControllerConfig(identifier_law="prediction")
    with pytest.raises(ConfigError, match="gain_bound"):
        C.ControllerConfig(gain_bound=0.5)
    with pytest.raises(ConfigError, match="identifier_basis"):
        C.ControllerConfig(identifier_basis="grid")


def test_paper_defaults_are_unchanged():
    """The defaults are eq. (14) on the RBF nodes of both steps, no gain term (the paper's identifier)."""
    c = C.ControllerConfig()
    assert (c.identifier_law, c.identifier_basis, c.identifier_steps, c.identifier_gain) == (
        "paper",
        "rbf",
        "all",
        False,
    )


def _batch(ratio: float, seeds: list[int], **over):
    from etc_mujoco.montecarlo import simulate_batch

    cfg = C.load(preset="learning", overrides={"controller.nominal_inertia": 10.5 * ratio, **over})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = simulate_batch(cfg, seeds).trajectory
    e = tr.error("y").reshape(tr.length, len(seeds), 3)
    rms = np.sqrt(np.mean(e[tr.t >= 2.0] ** 2, axis=0))
    values = 1 - tr.triggered.sum(axis=0).reshape(len(seeds), 3) / tr.length
    return rms, values


@pytest.mark.parametrize("ratio", [1.5, 0.7])
def test_learning_preset_survives_a_wrong_model(ratio):
    """The preset's claims on three seeds neither chosen nor reported on: RMS e after 2 s ≤ 0.05 rad and
    value savings ≥ 80/75/75 % on every follower; learning off (non-optimal, no identifier) ≥ 1.3×
    worse on its worst follower; no paper-condition warning."""
    from etc_mujoco.control.conditions import check_conditions

    seeds = [3000, 3001, 3002]
    rms, saved = _batch(ratio, seeds)
    off, _ = _batch(ratio, seeds, **{"controller.kind": "non-optimal", "controller.identifier": False})
    assert np.all(rms <= 0.05), rms
    assert np.all(saved >= np.array([0.80, 0.75, 0.75])), saved
    assert off.mean(axis=0).max() >= 1.3 * rms.mean(axis=0).max()
    assert check_conditions(C.load(preset="learning").controller) == []


def test_the_transmitted_value_is_divided_by_the_gain_at_its_event():
    """Between events the actuator holds κ_s/ĝ_s: a gain estimate that moves after the event does not move
    the applied u (one transmission per event), the next event divides by the new ĝ."""
    cfg = C.ControllerConfig(identifier_law="prediction", identifier_steps="last", identifier_gain=True)
    idf = Identifier(cfg, n=2, order=2, u_factor=0.5, dt=0.01)
    held = np.array([3.0, 3.0])
    idf.w_gain[:, 0] = 1.0  # ĝ = 1.5
    u, kappa, u_star = idf.apply_gain(held, held, np.array([True, True]), held)
    assert_allclose(u, [2.0, 2.0])
    assert_allclose(kappa, [2.0, 2.0])
    assert_allclose(u_star, [2.0, 2.0])
    idf.w_gain[:, 0] = 2.0  # ĝ = 2 now; follower 1 fires again, follower 2 does not
    u, kappa, _ = idf.apply_gain(held, held, np.array([True, False]), held)
    assert_allclose(u, [1.5, 2.0])  # follower 2 still holds 3/1.5
    assert_allclose(kappa, [1.5, 1.5])  # the candidate at the current ĝ
