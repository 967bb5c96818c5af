"""Pure-math tests of the paper's formulas (etc_mujoco.control.laws, .rbf, .conditions)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from etc_mujoco.config import ControllerConfig
from etc_mujoco.control import check_conditions, laws
from etc_mujoco.control.rbf import RBFBasis

EXACT = 1e-12  # hand computations with a handful of float operations
FLOW = 1e-10  # closed-form flows vs. a fine reference integration (relative)

A_PAPER = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0]], float)
B_PAPER = np.array([1.0, 0.0, 0.0])


# ----------------------------------------------------------------------------- eq. (2)
def test_consensus_error_by_hand():
    y = np.array([0.3, -0.1, 0.2])
    y_r = 0.5
    z1 = laws.consensus_error(y, y_r, A_PAPER, B_PAPER)
    # follower 1: b_1 (y_1 − y_r) = 0.3 − 0.5 = −0.2
    # follower 2: a_21 (y_2 − y_1) = −0.1 − 0.3 = −0.4
    # follower 3: a_31 (y_3 − y_1) = 0.2 − 0.3 = −0.1
    np.testing.assert_allclose(z1, [-0.2, -0.4, -0.1], atol=EXACT)
    np.testing.assert_allclose(laws.in_degree_plus_pinning(A_PAPER, B_PAPER), [1, 1, 1], atol=0)


def test_consensus_error_two_neighbours_and_velocity():
    A = np.array([[0, 1, 1], [0, 0, 0], [1, 0, 0]], float)
    b = np.array([0.5, 2.0, 0.0])
    y = np.array([1.0, 2.0, 4.0])
    # z_1 = (1−2) + (1−4) + 0.5(1−0) = −3.5;  z_2 = 2(2−0) = 4;  z_3 = (4−1) = 3
    np.testing.assert_allclose(laws.consensus_error(y, 0.0, A, b), [-3.5, 4.0, 3.0], atol=EXACT)
    # η = (2.5, 2, 1);  v_1 = (ẏ_2 + ẏ_3 + 0.5 ẏ_r)/2.5 with ẏ = (1, 2, 4), ẏ_r = 2 → (2+4+1)/2.5 = 2.8
    # v_2 = 2·2/2 = 2;  v_3 = ẏ_1/1 = 1
    v = laws.neighbourhood_velocity(np.array([1.0, 2.0, 4.0]), 2.0, A, b)
    np.testing.assert_allclose(v, [2.8, 2.0, 1.0], atol=EXACT)


# ----------------------------------------------------------------------------- eqs. (12), (16)
def test_virtual_and_optimal_control_by_hand():
    z = np.array([0.5, -1.0])
    eta = np.array([2.0, 1.0])
    W_h = np.array([[1.0, 2.0], [0.0, -1.0]])
    Q_h = np.array([[0.5, 0.25], [1.0, 0.5]])
    W_u = np.array([[2.0, 0.0], [4.0, 4.0]])
    Q_J = np.array([[0.5, 1.0], [0.25, 0.25]])
    zeta = 1.2
    # Ŵ_hᵀQ_h = (0.5 + 0.5, −0.5) = (1, −0.5);  ½Ŵ_uᵀQ_J = ½(1, 2) = (0.5, 1)
    # eq. (12): −(1/η)(ζz + Ŵ_hᵀQ_h + ½Ŵ_uᵀQ_J) = −(0.6 + 1 + 0.5)/2, −(−1.2 − 0.5 + 1)/1
    np.testing.assert_allclose(laws.virtual_control(z, eta, zeta, W_h, Q_h, W_u, Q_J), [-1.05, 0.7], atol=EXACT)
    # without the actor term: −(0.6 + 1)/2, −(−1.2 − 0.5)
    np.testing.assert_allclose(laws.virtual_control(z, eta, zeta, W_h, Q_h, None, None), [-0.8, 1.7], atol=EXACT)
    # eq. (16): −ζz − Ŵ_hᵀQ_h − ½Ŵ_uᵀQ_J = (−0.6 − 1 − 0.5, 1.2 + 0.5 − 1)
    np.testing.assert_allclose(laws.optimal_control(z, zeta, W_h, Q_h, W_u, Q_J), [-2.1, 0.7], atol=EXACT)
    np.testing.assert_allclose(laws.optimal_control(z, zeta, W_h, Q_h, None, None), [-1.6, 1.7], atol=EXACT)


# ----------------------------------------------------------------------------- eqs. (18), (19), (17)
def test_kappa_formulas_by_hand():
    u_star = np.array([2.0, -3.0])
    z = np.array([0.1, 0.2])
    ups, lam_bar, rho, rho_bar = 0.3, 3.0, 0.28, 3.0
    # eq. (18): u* − λ̄ tanh(λ̄ z/Υ)
    expect18 = [2.0 - 3.0 * math.tanh(3.0 * 0.1 / 0.3), -3.0 - 3.0 * math.tanh(3.0 * 0.2 / 0.3)]
    np.testing.assert_allclose(laws.kappa_static(u_star, z, lam_bar, ups), expect18, atol=EXACT)
    # eq. (19): −(1+ϱ)(u* tanh(u* z/Υ) + ϱ̄ tanh(ϱ̄ z/Υ))
    expect19 = [
        -1.28 * (2.0 * math.tanh(2.0 * 0.1 / 0.3) + 3.0 * math.tanh(1.0)),
        -1.28 * (-3.0 * math.tanh(-3.0 * 0.2 / 0.3) + 3.0 * math.tanh(2.0)),
    ]
    np.testing.assert_allclose(laws.kappa_dynamic(u_star, z, rho, rho_bar, ups), expect19, atol=EXACT)
    # signed reading: (1+ϱ)(u* − ϱ̄ tanh(ϱ̄ z/Υ))
    expect_s = [1.28 * (2.0 - 3.0 * math.tanh(1.0)), 1.28 * (-3.0 - 3.0 * math.tanh(2.0))]
    np.testing.assert_allclose(laws.kappa_dynamic_signed(u_star, z, rho, rho_bar, ups), expect_s, atol=EXACT)
    # eq. (17) thresholds
    u = np.array([-10.0, 4.0])
    np.testing.assert_allclose(laws.threshold_dynamic(u, 0.28, 3.2), [0.28 * 10 + 3.2, 0.28 * 4 + 3.2], atol=EXACT)
    np.testing.assert_allclose(laws.threshold_static(5.2, u), [5.2, 5.2], atol=0)


def test_literal_eq19_always_opposes_z():
    """z κ ≤ 0 for the literal eq. (19): it never pushes along z_n, whatever the sign of u*."""
    u_star, z = np.meshgrid(np.linspace(-50, 50, 101), np.linspace(-2, 2, 81))
    kappa = laws.kappa_dynamic(u_star.ravel(), z.ravel(), 0.28, 3.0, 0.3)
    assert np.all(z.ravel() * kappa <= 0.0)


# ----------------------------------------------------------------------------- Lemma 1
LEMMA_TOL = 1e-12


def test_eps_star_solves_its_equation():
    assert abs(laws.EPS_STAR - math.exp(-(laws.EPS_STAR + 1))) < LEMMA_TOL
    assert abs(laws.EPS_STAR - 0.2785) < 1e-4


@pytest.mark.parametrize("eps", [0.3, 0.3 / 3.0, 0.3 / 50.0, 1.0])  # Υ, Υ/λ̄ (=Υ/ϱ̄), Υ/|u*|, other
def test_lemma1_bound(eps):
    """0 ≤ |x| − x tanh(x/ε) ≤ ε* ε — used with x = λ̄ z, ϱ̄ z, u* z and ε = Υ."""
    x = np.linspace(-20, 20, 200_001)
    gap = np.abs(x) - x * np.tanh(x / eps)
    assert gap.min() >= -LEMMA_TOL
    assert gap.max() <= laws.EPS_STAR * eps + LEMMA_TOL
    assert gap.max() >= 0.999 * laws.EPS_STAR * eps  # the bound is tight


# ----------------------------------------------------------------------------- eqs. (12)–(14) rates
def test_update_rates_by_hand():
    W_u = np.array([[1.0, 2.0]])
    W_c = np.array([[0.5, -1.0]])
    Q = np.array([[0.6, 0.8]])  # QᵀQ = 0.36 + 0.64 = 1
    phi_u, phi_c = 13.0, 15.0
    # actor: −1·(13(W_u − W_c) + 15 W_c) = −(13·(0.5, 3) + 15·(0.5, −1)) = −(14, 24)
    np.testing.assert_allclose(laws.actor_rate(W_u, W_c, Q, phi_u, phi_c), [[-14.0, -24.0]], atol=EXACT)
    # critic: −15·1·W_c = (−7.5, 15)
    np.testing.assert_allclose(laws.critic_rate(W_c, Q, phi_c), [[-7.5, 15.0]], atol=EXACT)
    # identifier: δ(Q z³ − σ W) with z = 2, δ = σ = 1.5: 1.5((4.8, 6.4) − 1.5(1, 2)) = (4.95, 5.1)
    np.testing.assert_allclose(laws.identifier_rate(W_u, Q, np.array([2.0]), 1.5, 1.5), [[4.95, 5.1]], atol=EXACT)
    # low-pass: ω(u − u_f) = 50(1 − 0.2) = 40
    np.testing.assert_allclose(laws.lowpass_rate(np.array([0.2]), np.array([1.0]), 50.0), [40.0], atol=EXACT)


def _rk4(rate, W, dt, n):
    h = dt / n
    for _ in range(n):
        k1 = rate(W)
        k2 = rate(W + 0.5 * h * k1)
        k3 = rate(W + 0.5 * h * k2)
        k4 = rate(W + h * k3)
        W = W + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return W


def test_flows_match_fine_integration_of_the_rates():
    rng = np.random.default_rng(0)
    N, p, dt = 3, 7, 0.01
    W_u, W_c, W_h = (rng.normal(size=(N, p)) for _ in range(3))
    Q_J, Q_h = rng.uniform(size=(N, p)), rng.uniform(size=(N, p))
    z = np.array([0.5, -1.0, 2.0])
    phi_u, phi_c, delta, sigma = 13.0, 15.0, 1.5, 1.5

    def ac_rate(X):
        wu, wc = X[:N], X[N:]
        return np.concatenate([laws.actor_rate(wu, wc, Q_J, phi_u, phi_c), laws.critic_rate(wc, Q_J, phi_c)])

    ref = _rk4(ac_rate, np.concatenate([W_u, W_c]), dt, 2000)
    W_u1, W_c1 = laws.actor_critic_flow(W_u, W_c, Q_J, phi_u, phi_c, dt)
    np.testing.assert_allclose(np.concatenate([W_u1, W_c1]), ref, rtol=FLOW, atol=FLOW)
    ref_h = _rk4(lambda W: laws.identifier_rate(W, Q_h, z, delta, sigma), W_h, dt, 2000)
    np.testing.assert_allclose(laws.identifier_flow(W_h, Q_h, z, delta, sigma, dt), ref_h, rtol=FLOW, atol=FLOW)
    np.testing.assert_allclose(
        laws.identifier_flow(W_h, Q_h, z, delta, 0.0, dt), W_h + dt * delta * Q_h * z[:, None] ** 3, atol=EXACT
    )
    u_f, u = np.array([0.0, 1.0, -2.0]), np.array([3.0, 1.0, 4.0])
    ref_f = _rk4(lambda x: laws.lowpass_rate(x, u, 50.0), u_f, dt, 2000)
    np.testing.assert_allclose(laws.lowpass_flow(u_f, u, 50.0, dt), ref_f, rtol=FLOW, atol=FLOW)


def test_actor_critic_gap_closed_form():
    """ġ = −φ_u s g with g = Ŵ_u − Ŵ_c: the gap shrinks by e^{−φ_u s Δt} per period."""
    W_u, W_c = np.full((1, 4), 0.6), np.full((1, 4), 0.5)
    Q = np.full((1, 4), 0.5)  # s = 1
    gap0 = np.linalg.norm(W_u - W_c)
    for k in range(1, 11):
        W_u, W_c = laws.actor_critic_flow(W_u, W_c, Q, 13.0, 15.0, 0.01)
        assert np.linalg.norm(W_u - W_c) == pytest.approx(gap0 * math.exp(-13.0 * k * 0.01), rel=1e-12)
        assert np.linalg.norm(W_c) == pytest.approx(1.0 * math.exp(-15.0 * k * 0.01), rel=1e-12)


def test_flows_bounded_with_many_nodes_where_euler_blows_up():
    """200 nodes, published gains: φ_c s Δt ≈ 15·200·0.01 = 30 ≫ 2."""
    N, p, dt = 3, 200, 0.01
    basis = RBFBasis.uniform(p, 2.0, 50.0)  # wide nodes: Q ≈ 1 everywhere, s ≈ 200
    z = np.array([0.3, -0.2, 0.1])
    Q = basis(z)
    s = np.einsum("ip,ip->i", Q, Q)
    assert np.all(15.0 * s * dt > 2.0)
    W_u = W_c = np.full((N, p), 0.5)
    W_u_e, W_c_e = W_u.copy(), W_c.copy()
    W_h = W_h_e = np.zeros((N, p))
    for _ in range(100):
        W_u, W_c = laws.actor_critic_flow(W_u, W_c, Q, 13.0, 15.0, dt)
        W_h = laws.identifier_flow(W_h, Q, z, 1.5, 1.5, dt)
        W_u_e, W_c_e = (
            laws.euler_step(W_u_e, laws.actor_rate(W_u_e, W_c_e, Q, 13.0, 15.0), dt),
            laws.euler_step(W_c_e, laws.critic_rate(W_c_e, Q, 15.0), dt),
        )
        W_h_e = laws.euler_step(W_h_e, laws.identifier_rate(W_h_e, Q, z, 1.5, 1.5), dt)
    assert np.all(np.isfinite(W_u)) and np.max(np.abs(W_u)) <= 0.5 and np.max(np.abs(W_c)) <= 0.5
    # identifier bounded by its equilibrium |Q z³|/σ
    assert np.max(np.abs(W_h)) <= np.max(np.abs(Q * z[:, None] ** 3)) / 1.5 + EXACT
    assert np.max(np.abs(W_c_e)) > 1e100  # explicit Euler: factor (1 − φ_c s Δt) ≈ −29 per period


# ----------------------------------------------------------------------------- RBF
def test_rbf_gaussian_by_hand():
    basis = RBFBasis.uniform(3, 1.0, 2.0)  # centres −1, 0, 1; b = 2
    chi = np.array([[0.5, -0.5]])
    # ‖χ − c̄(1,1)‖² = (0.5−c̄)² + (−0.5−c̄)² = 2.5, 0.5, 2.5 for c̄ = −1, 0, 1
    np.testing.assert_allclose(basis(chi), [[math.exp(-2.5 / 4), math.exp(-0.5 / 4), math.exp(-2.5 / 4)]], atol=EXACT)
    assert RBFBasis.uniform(1, 2.0, 1.0).centres.tolist() == [0.0]
    with pytest.raises(ValueError, match="width"):
        RBFBasis.uniform(3, 1.0, 0.0)


# ----------------------------------------------------------------------------- conditions
def test_published_values_break_exactly_two_conditions():
    warnings = check_conditions(ControllerConfig())
    assert len(warnings) == 2
    assert any("φ_u > φ_c" in w for w in warnings)
    assert any("ϱ̄ > λ*/(1 − ϱ)" in w and "4.444" in w for w in warnings)


def test_conditions_all_hold_and_each_can_break():
    good = ControllerConfig(phi_u=13.0, phi_c=10.0, rho_bar=5.0)
    assert check_conditions(good) == []
    assert len(check_conditions(ControllerConfig(phi_u=0.4, phi_c=0.3, rho_bar=5.0))) == 1  # φ_u > 1/2
    assert len(check_conditions(ControllerConfig(phi_u=13.0, phi_c=6.0, rho_bar=5.0))) == 1  # φ_c > φ_u/2
    assert len(check_conditions(ControllerConfig(phi_c=10.0, rho=1.5, rho_bar=5.0))) == 1  # 0 < ϱ < 1
    assert len(check_conditions(ControllerConfig(phi_c=10.0, rho_bar=5.0, sigma=0.0))) == 1  # positive σ
    # the actor–critic conditions do not apply to the non-optimal baseline
    assert len(check_conditions(ControllerConfig(kind="non-optimal"))) == 1


def test_edge_list_neighbour_sums_equal_dense_matrix():
    """laws.Neighbours (O(E) sums) and the dense adjacency give the same eq. (2) errors."""
    rng = np.random.default_rng(2)
    for A in (A_PAPER, (rng.random((40, 40)) < 0.1) * rng.uniform(0.5, 2.0, (40, 40))):
        np.fill_diagonal(A, 0.0)
        n = A.shape[0]
        b = np.zeros(n)
        b[0] = 1.0
        nb = laws.Neighbours.from_dense(A)
        y, y_dot = rng.normal(size=n), rng.normal(size=n)
        np.testing.assert_allclose(nb.sum(y), A @ y, rtol=0, atol=EXACT)
        np.testing.assert_allclose(laws.in_degree_plus_pinning(nb, b), laws.in_degree_plus_pinning(A, b), atol=EXACT)
        eta = laws.in_degree_plus_pinning(A, b)
        np.testing.assert_allclose(
            laws.consensus_error(y, 0.3, nb, b, eta), laws.consensus_error(y, 0.3, A, b), atol=EXACT
        )
        np.testing.assert_allclose(
            laws.neighbourhood_velocity(y_dot, -0.2, nb, b), laws.neighbourhood_velocity(y_dot, -0.2, A, b), atol=EXACT
        )


def test_fused_rbf_bases_equal_separate_calls_bit_for_bit():
    basis = RBFBasis.uniform(7, 2.0, 1.3)
    chi = np.random.default_rng(5).normal(size=(6, 4))
    both = basis.first_and_all(chi)
    np.testing.assert_array_equal(both[0], basis(chi[:, 0]))
    np.testing.assert_array_equal(both[1], basis(chi))
