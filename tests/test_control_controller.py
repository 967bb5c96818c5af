"""The assembled controllers: factory, vectorization, optimal vs non-optimal, weights, outputs."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from etc_mujoco.config import CONTROLLERS_DIR, ControllerConfig, from_dict
from etc_mujoco.control import make_controller
from etc_mujoco.control.backstepping import DIAGNOSTIC_NAMES, WEIGHT_NAMES
from etc_mujoco.control.base import Observation
from etc_mujoco.errors import ConfigError

A_PAPER = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0]], float)
B_PAPER = np.array([1.0, 0.0, 0.0])
DT = 0.01
VECTOR_TOL = 1e-12  # vectorized vs per-follower reference


def scripted_observations(n_steps: int, n: int = 3, seed: int = 0) -> list[Observation]:
    """Smooth pseudo-trajectories: the controller never sees a plant here."""
    rng = np.random.default_rng(seed)
    amp, freq, phase = rng.uniform(0.2, 1.0, n), rng.uniform(0.5, 3.0, n), rng.uniform(0, 6, n)
    obs = []
    for k in range(n_steps):
        t = k * DT
        y = amp * np.sin(freq * t + phase)
        y_dot = amp * freq * np.cos(freq * t + phase)
        obs.append(Observation(t, y, y_dot, 0.5 * math.sin(2 * t), math.cos(2 * t), -2 * math.sin(2 * t)))
    return obs


def run(cfg: ControllerConfig, obs_seq, A=A_PAPER, b=B_PAPER):
    ctl = make_controller(cfg, A, b, DT)
    ctl.reset(obs_seq[0])
    return ctl, [ctl.step(o) for o in obs_seq]


# ----------------------------------------------------------------------------- reference
def gauss(chi, centres, width):
    return [math.exp(-sum((x - c) ** 2 for x in chi) / width**2) for c in centres]


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def reference_run(cfg: ControllerConfig, obs_seq, A, b):
    """A per-follower, scalar, loop-by-loop implementation of eqs. (2), (12)–(19)."""
    N, p = A.shape[0], cfg.rbf_nodes
    centres = list(np.linspace(-cfg.rbf_span, cfg.rbf_span, p)) if p > 1 else [0.0]
    w = cfg.rbf_width
    zeta = list(cfg.zeta) * 2 if len(cfg.zeta) == 1 else list(cfg.zeta)
    gain = 1.0 if cfg.input_gain == "torque" else cfg.nominal_inertia
    opt = cfg.kind == "optimal"
    Wu = [[[cfg.w_actor0 if opt else 0.0] * p for _ in range(2)] for _ in range(N)]
    Wc = [[[cfg.w_critic0 if opt else 0.0] * p for _ in range(2)] for _ in range(N)]
    Wh = [[[cfg.w_identifier0] * p for _ in range(2)] for _ in range(N)]
    uf = [0.0] * N
    u_held = [0.0] * N
    yd_prev = None
    out = []
    for k, o in enumerate(obs_seq):
        torques = []
        new_state = []
        for i in range(N):
            eta = sum(A[i]) + b[i]
            z1 = sum(A[i][j] * (o.y[i] - o.y[j]) for j in range(N)) + b[i] * (o.y[i] - o.y_r)
            v = (sum(A[i][j] * o.y_dot[j] for j in range(N)) + b[i] * o.y_r_dot) / eta
            QJ1 = gauss([z1], centres, w)
            Qh1 = gauss([z1, o.y[i], v], centres, w)
            inner = zeta[0] * z1 + dot(Wh[i][0], Qh1) + (0.5 * dot(Wu[i][0], QJ1) if opt else 0.0)
            u1 = -inner / eta
            if cfg.feedforward == "known":
                u1 += v
            z2 = o.y_dot[i] - u1
            QJ2 = gauss([z2], centres, w)
            Qh2 = gauss([z2, o.y[i], o.y_dot[i], uf[i]], centres, w)
            us = -zeta[1] * z2 - dot(Wh[i][1], Qh2) - (0.5 * dot(Wu[i][1], QJ2) if opt else 0.0)
            if cfg.feedforward == "known":
                acc = [0.0] * N if yd_prev is None else [(o.y_dot[j] - yd_prev[j]) / DT for j in range(N)]
                vdot = (sum(A[i][j] * acc[j] for j in range(N)) + b[i] * o.y_r_ddot) / eta
                us += vdot - zeta[0] * (o.y_dot[i] - v)
            dyn = abs(u_held[i]) >= cfg.H_g
            if dyn:
                kap = -(1 + cfg.rho) * (
                    us * math.tanh(us * z2 / cfg.upsilon) + cfg.rho_bar * math.tanh(cfg.rho_bar * z2 / cfg.upsilon)
                )
                thr = cfg.rho * abs(u_held[i]) + cfg.lam_star
            else:
                kap = us - cfg.lam_bar * math.tanh(cfg.lam_bar * z2 / cfg.upsilon)
                thr = cfg.lam
            if k == 0 or abs(kap - u_held[i]) >= thr:
                u_held[i] = kap
            torques.append(gain * u_held[i])
            new_state.append((QJ1, Qh1, z1, QJ2, Qh2, z2))
        # integrate (exact flows, written out per entry)
        for i in range(N):
            QJ1, Qh1, z1, QJ2, Qh2, z2 = new_state[i]
            for s, (QJ, Qh, z) in enumerate(((QJ1, Qh1, z1), (QJ2, Qh2, z2))):
                sq = dot(QJ, QJ)
                if opt:
                    for l in range(p):
                        gap = math.exp(-cfg.phi_u * sq * DT) * (Wu[i][s][l] - Wc[i][s][l])
                        Wc[i][s][l] *= math.exp(-cfg.phi_c * sq * DT)
                        Wu[i][s][l] = Wc[i][s][l] + gap
                for l in range(p):
                    e = math.exp(-cfg.delta * cfg.sigma * DT)
                    Wh[i][s][l] = e * Wh[i][s][l] + (1 - e) / cfg.sigma * Qh[l] * z**3
            uf[i] = u_held[i] + (uf[i] - u_held[i]) * math.exp(-cfg.lowpass_omega * DT)
        yd_prev = list(o.y_dot)
        out.append(torques)
    return np.array(out)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"kind": "non-optimal"},
        {"feedforward": "known", "input_gain": "inertia", "zeta": (6.0, 4.0)},
        {"rbf_nodes": 5, "rbf_width": 2.0, "w_identifier0": 0.1, "H_g": 0.5},
    ],
)
def test_vectorized_step_equals_per_follower_reference(overrides):
    cfg = dataclasses.replace(ControllerConfig(), **overrides)
    A = np.array([[0, 1, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], float)
    b = np.array([1.0, 0.0, 0.5, 0.0])
    obs = scripted_observations(300, n=4, seed=3)
    _, outs = run(cfg, obs, A, b)
    got = np.array([o.torque for o in outs])
    ref = reference_run(cfg, obs, A, b)
    np.testing.assert_allclose(got, ref, rtol=VECTOR_TOL, atol=VECTOR_TOL)


# ----------------------------------------------------------------------------- optimal vs non-optimal
def test_zero_actor_critic_weights_make_optimal_equal_non_optimal_exactly():
    obs = scripted_observations(500)
    base = dataclasses.replace(ControllerConfig(), w_actor0=0.0, w_critic0=0.0, w_identifier0=0.05)
    _, opt = run(base, obs)
    _, non = run(dataclasses.replace(base, kind="non-optimal"), obs)
    for a, b in zip(opt, non):
        np.testing.assert_array_equal(a.torque, b.torque)
        np.testing.assert_array_equal(a.u_star, b.u_star)
        np.testing.assert_array_equal(a.z, b.z)
        assert a.weights["W_u_1"].max() == 0.0 and a.weights["W_c_2"].max() == 0.0


def test_non_zero_weights_change_the_law_and_gap_shrinks_as_closed_form():
    obs = scripted_observations(200)
    cfg = dataclasses.replace(ControllerConfig(), w_actor0=0.8, w_critic0=0.3)
    ctl, outs = run(cfg, obs)
    _, non = run(dataclasses.replace(cfg, kind="non-optimal"), obs)
    assert not np.array_equal(outs[0].u_star, non[0].u_star)
    # replay the gap with the controller's own Q_J: ‖g(t+Δt)‖ = e^{−φ_u s Δt}‖g(t)‖ per follower
    ctl2 = make_controller(cfg, A_PAPER, B_PAPER, DT)
    ctl2.reset(obs[0])
    for o in obs[:50]:
        e = ctl2._errors_and_bases(o)
        gap_before = np.linalg.norm(ctl2.W_u[0] - ctl2.W_c[0], axis=1)
        s = np.einsum("ip,ip->i", e["Q_J1"], e["Q_J1"])
        ctl2.step(o)
        gap_after = np.linalg.norm(ctl2.W_u[0] - ctl2.W_c[0], axis=1)
        np.testing.assert_allclose(gap_after, np.exp(-cfg.phi_u * s * DT) * gap_before, rtol=1e-12)
    gaps = np.array([o.weights["gap_1"] for o in outs])
    assert np.all(np.diff(gaps, axis=0) <= 0)  # monotone non-increasing
    assert gaps[-1].max() < gaps[0].max()


# ----------------------------------------------------------------------------- outputs
def test_outputs_shapes_names_and_summary():
    obs = scripted_observations(100)
    ctl, outs = run(ControllerConfig(), obs)
    assert ctl.order == 2
    assert tuple(ctl.weight_names) == WEIGHT_NAMES + DIAGNOSTIC_NAMES
    o = outs[-1]
    assert set(o.weights) == set(WEIGHT_NAMES + DIAGNOSTIC_NAMES)
    for arr in (o.u, o.torque, o.u_star, o.kappa, o.u_f, o.triggered, o.mode):
        assert arr.shape == (3,)
    assert o.z.shape == (3, 2)
    assert outs[0].triggered.all()  # t = 0 always fires
    s = ctl.summary()
    for key in (
        "static_events",
        "dynamic_events",
        "events",
        "continuous_count",
        "rate",
        "min_inter_event",
        "event_times",
        "conditions",
    ):
        assert key in s
    assert s["continuous_count"] == [100] * 3
    assert s["events"] == [int(sum(o.triggered[i] for o in outs)) for i in range(3)]
    assert len(s["conditions"]) == 2
    # reset restores the start
    ctl.reset(obs[0])
    again = [ctl.step(x) for x in obs]
    np.testing.assert_array_equal(again[-1].torque, o.torque)


def test_inertia_input_gain_scales_torque():
    obs = scripted_observations(20)
    _, outs = run(dataclasses.replace(ControllerConfig(), input_gain="inertia", nominal_inertia=10.5), obs)
    for o in outs:
        np.testing.assert_allclose(o.torque, 10.5 * o.u, rtol=0)


def test_known_feedforward_is_in_the_units_of_u():
    """u* with input_gain = torque (u is N·m) must be 𝓘_nom times u* with input_gain = inertia (u is
    rad/s²) when ζ_2 is scaled the same way: the fed-forward acceleration is multiplied by 𝓘_nom."""
    obs = scripted_observations(1)
    I_nom = 10.5
    common = dict(feedforward="known", w_actor0=0.0, w_critic0=0.0, w_identifier0=0.0, nominal_inertia=I_nom)
    _, acc = run(dataclasses.replace(ControllerConfig(), input_gain="inertia", zeta=(2.0, 3.0), **common), obs)
    _, tor = run(dataclasses.replace(ControllerConfig(), input_gain="torque", zeta=(2.0, 3.0 * I_nom), **common), obs)
    # First period: identifier and actor terms are zero, so u* = −ζ_2 z_2 + (gain) · feed-forward,
    # whose feed-forward v̇ − ζ_1(ẏ − v) is non-zero (ÿ_r, and ẏ ≠ v).
    np.testing.assert_allclose(tor[0].u_star, I_nom * acc[0].u_star, rtol=1e-12)
    assert np.all(np.abs(acc[0].u_star) > 0)


def test_lowpass_output_follows_held_u():
    obs = scripted_observations(300)
    _, outs = run(ControllerConfig(), obs)
    u_f, u = outs[0].u_f.copy(), outs[0].u
    np.testing.assert_array_equal(u_f, 0.0)
    np.testing.assert_allclose(outs[1].u_f, u + (0.0 - u) * math.exp(-50.0 * DT), rtol=1e-12)


def test_pd_controller_is_a_plain_pd():
    cfg = ControllerConfig(kind="pd", kp=100.0, kd=10.0)
    obs = scripted_observations(5)
    ctl, outs = run(cfg, obs)
    o, x = outs[2], obs[2]
    # follower 1: pinned (η = 1): τ = −100(y_1 − y_r) − 10(ẏ_1 − ẏ_r); follower 2: listens to 1
    np.testing.assert_allclose(o.torque[0], -100 * (x.y[0] - x.y_r) - 10 * (x.y_dot[0] - x.y_r_dot), rtol=1e-12)
    np.testing.assert_allclose(o.torque[1], -100 * (x.y[1] - x.y[0]) - 10 * (x.y_dot[1] - x.y_dot[0]), rtol=1e-12)
    assert ctl.summary()["events"] == [5, 5, 5] and ctl.weight_names == ()


def test_factory_validates_graph():
    cfg = ControllerConfig()
    with pytest.raises(ConfigError, match="followers 2 cannot be reached from the leader"):
        make_controller(cfg, np.zeros((2, 2)), np.array([1.0, 0.0]), DT)
    with pytest.raises(ConfigError, match="square"):
        make_controller(cfg, np.zeros((2, 3)), np.zeros(2), DT)
    with pytest.raises(ConfigError, match="self-loop at follower 1"):
        make_controller(cfg, np.eye(2), np.ones(2), DT)
    with pytest.raises(ConfigError, match="zeta"):
        make_controller(ControllerConfig(zeta=(1.0, 2.0, 3.0)), A_PAPER, B_PAPER, DT)


@pytest.mark.parametrize("name", ["paper", "non-optimal", "continuous", "tuned", "pd"])
def test_presets_load_and_build(name):
    with open(CONTROLLERS_DIR / f"{name}.toml", "rb") as fh:
        table = tomllib.load(fh)["controller"]
    cfg = from_dict({"controller": table}).controller
    ctl = make_controller(cfg, A_PAPER, B_PAPER, DT)
    obs = scripted_observations(10)
    ctl.reset(obs[0])
    assert np.all(np.isfinite(ctl.step(obs[0]).torque))


def test_paper_preset_is_the_published_numbers():
    with open(CONTROLLERS_DIR / "paper.toml", "rb") as fh:
        cfg = from_dict({"controller": tomllib.load(fh)["controller"]}).controller
    assert (cfg.zeta, cfg.phi_u, cfg.phi_c, cfg.delta, cfg.sigma) == ((1.2,), 13.0, 15.0, 1.5, 1.5)
    assert (cfg.H_g, cfg.rho, cfg.rho_bar, cfg.upsilon, cfg.lam, cfg.lam_bar, cfg.lam_star) == (
        6.0,
        0.28,
        3.0,
        0.3,
        5.2,
        3.0,
        3.2,
    )
    assert (cfg.kind, cfg.trigger, cfg.switch, cfg.dynamic_law) == ("optimal", "hybrid", "equations", "literal")


def test_every_kind_is_registered_with_what_it_needs(monkeypatch):
    """controller.kind words are exactly the registered factories; the loop reads needs, make_controller the factory."""
    from etc_mujoco.config.controller import CONTROLLER_KINDS
    from etc_mujoco.control import CONTROLLERS, Needs, needs_of

    assert set(CONTROLLERS) == set(CONTROLLER_KINDS)
    assert needs_of("pd") == Needs() and needs_of("optimal") == needs_of("non-optimal") == Needs(True, True, True)
    made = []
    monkeypatch.setitem(
        CONTROLLERS, "pd", dataclasses.replace(CONTROLLERS["pd"], make=lambda *a, **kw: made.append((a, kw)) or "stub")
    )
    A, b = np.zeros((2, 2)), np.ones(2)
    assert make_controller(ControllerConfig(kind="pd"), A, b, 0.01) == "stub"
    assert made[0][0][3] == 0.01 and set(made[0][1]) == {"ranges", "nominal"}
