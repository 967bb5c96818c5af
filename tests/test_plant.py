"""The MuJoCo arm against the paper's equation, integrated independently with scipy."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from etc_mujoco.config import DisturbanceConfig, RunConfig, SceneConfig, SimConfig
from etc_mujoco.plant.plant import Plant
from etc_mujoco.sim import simulate

# Paper Sec. IV constants, written here independently of the MJCF.
I, Q, M, G, K = 10.5, 30.5, 1.0, 9.8, 1.5


def torque_seq(t):
    """A known, rich open-loop torque: steps and sines within ±40 N·m."""
    return 25.0 * np.sin(1.3 * t) + 10.0 * np.sign(np.sin(0.7 * t)) + 5.0 * np.cos(4.0 * t)


def zoh(t, dt=0.01):
    return torque_seq(np.floor(t / dt + 1e-9) * dt)


def paper_rhs(with_fault: bool, mu=15.0, t0=10.0):
    def rhs(t, x):
        th, om = x
        u = zoh(t)
        f = om * om * np.sin(th) + 0.1 * np.sin(t) * np.cos(th * om)
        c = (1.0 - np.exp(-mu * (t - t0))) if (with_fault and t >= t0) else 0.0
        xi = 10.0 * (th * om + np.sin(u)) + 8.0
        return [om, (u - Q * om - M * G * K * np.sin(th) - f - c * xi) / I]

    return rhs


def ode_solution(theta0, duration, with_fault):
    # Integrate period by period so the zero-order-held torque has no discontinuity inside a span.
    x = np.array([theta0, 0.0])
    out = [x[0]]
    rhs = paper_rhs(with_fault)
    for k in range(int(round(duration / 0.01))):
        sol = solve_ivp(rhs, (k * 0.01, (k + 1) * 0.01), x, rtol=1e-10, atol=1e-12, method="DOP853")
        x = sol.y[:, -1]
        out.append(x[0])
    return np.array(out[:-1])


def run_plant(physics_dt, duration, fault):
    cfg = RunConfig(
        sim=SimConfig(duration=duration, physics_dt=physics_dt),
        disturbance=DisturbanceConfig(noise=False, fault=fault, fault_t0=(0.5,)),
    )
    from tests.conftest import StubController

    res = simulate(cfg, controller=StubController.open_loop(torque_seq))
    return res.trajectory


# Measured: max |θ_mujoco − θ_ode| over 3 s is 2.8e-4 rad at the 2 ms Euler step and 1.4e-5 rad at
# 0.1 ms — the error shrinks 20× for a 20× smaller step: first order, as MuJoCo's semi-implicit
# Euler should be. Tolerances leave ~3.5× headroom.
TOL_2MS = 1e-3  # rad
TOL_01MS = 5e-5  # rad


@pytest.mark.parametrize("physics_dt,tol", [(0.002, TOL_2MS), (0.0001, TOL_01MS)])
def test_arm_matches_paper_equation(physics_dt, tol):
    """Noise off, fault off: MuJoCo's θ(t) against solve_ivp of I θ̈ + Qθ̇ + MgK sinθ + f − u = 0."""
    traj = run_plant(physics_dt, 3.0, fault=False)
    for i, th0 in enumerate((0.0, -0.1, 0.2)):
        ref = ode_solution(th0, 3.0, with_fault=False)
        err = np.max(np.abs(traj.y[:, i] - ref))
        assert err < tol, f"follower {i + 1}: max error {err:.2e} rad at dt={physics_dt}"


def test_arm_with_fault_matches_paper_equation():
    """The fault c(t) ξ(θ, θ̇, u) injected per physics step matches the ODE (onset moved to 0.5 s)."""
    from scipy.integrate import solve_ivp  # noqa: F401

    cfg_t0 = 0.5
    traj = run_plant(0.0001, 1.5, fault=True)

    def rhs(t, x):
        th, om = x
        u = zoh(t)
        f = om * om * np.sin(th) + 0.1 * np.sin(t) * np.cos(th * om)
        c = (1.0 - np.exp(-15.0 * (t - cfg_t0))) if t >= cfg_t0 else 0.0
        xi = 10.0 * (th * om + np.sin(u)) + 8.0
        return [om, (u - Q * om - M * G * K * np.sin(th) - f - c * xi) / I]

    x = np.array([0.2, 0.0])
    ref = []
    for k in range(150):
        ref.append(x[0])
        x = solve_ivp(rhs, (k * 0.01, (k + 1) * 0.01), x, rtol=1e-10, atol=1e-12, method="DOP853").y[:, -1]
    err = np.max(np.abs(traj.y[:, 2] - np.array(ref)))
    print(f"fault run: max error {err:.2e} rad")
    assert err < TOL_01MS, f"max error {err:.2e} rad"  # measured 1.3e-5 rad
    assert np.any(traj.disturbance["fault"][:, 2] != 0) and np.all(traj.disturbance["fault"][:50, 2] == 0)


def test_mass_matrix_and_damping_read_back():
    cfg = RunConfig()
    plant = Plant(cfg, np.random.default_rng(0))
    plant.reset([0.0, -0.1, 0.2], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(plant.inertia(), [10.5] * 3, rtol=1e-12)
    np.testing.assert_allclose(plant.damping(), [30.5] * 3, rtol=1e-12)
    np.testing.assert_allclose(plant.model.opt.gravity, [0, 0, -9.8], rtol=1e-12)
    assert plant.index.joint_names == ("f1/hinge", "f2/hinge", "f3/hinge")


def test_gravity_torque_is_MgK_sin_theta():
    import mujoco

    plant = Plant(RunConfig(), np.random.default_rng(0))
    plant.reset([0.3, -1.0, 2.0], [0.0, 0.0, 0.0])
    bias = plant.data.qfrc_bias[plant.index.dof_adr]
    np.testing.assert_allclose(bias, M * G * K * np.sin([0.3, -1.0, 2.0]), rtol=1e-12)
    assert mujoco.mjtDisableBit.mjDSBL_AUTORESET & plant.model.opt.disableflags


def test_wiener_increment_variance_scales_with_step():
    """σ_w ΔW/Δt per physics step: the torque's variance is σ_w²/Δt, so the velocity kick has variance ∝ Δt
    (read through step_period, which reports each period's mean over its physics steps)."""
    for dt in (0.002, 0.0005):
        cfg = RunConfig(
            sim=SimConfig(physics_dt=dt),
            scene=SceneConfig(n_followers=3),
            disturbance=DisturbanceConfig(paper_terms="off", wiener_intensity=2.0),
        )
        plant = Plant(cfg, np.random.default_rng(1))
        plant.reset(np.zeros(3), np.zeros(3))
        plant.command(np.zeros(3))
        # a period's noise torque is the mean of n_sub physics steps' σ_w N(0,1)/√Δt: variance σ_w²/(n_sub Δt)
        samples = np.array([plant.step_period(0.01 * k)["noise"] for k in range(4000)])
        np.testing.assert_allclose(samples.var(), 4.0 / (plant.n_substeps * dt), rtol=0.05)


def test_no_mujoco_log_in_cwd(tmp_path, monkeypatch):
    """A control MuJoCo refuses (|ctrl| > 1e10) makes MuJoCo warn; the warning must not become a
    MUJOCO_LOG.TXT in the working directory, and the run must stop instead of going on unactuated."""
    from etc_mujoco.errors import DivergenceError

    monkeypatch.chdir(tmp_path)
    plant = Plant(RunConfig(), np.random.default_rng(0))
    plant.reset([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    plant.command(np.full(3, 2e10))
    with pytest.raises(DivergenceError, match="BADCTRL"):
        plant.step_period(0.0)
    import mujoco

    assert plant.data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number > 0  # MuJoCo did warn
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def _noisy(seed):
    from tests.conftest import StubController

    cfg = RunConfig(sim=SimConfig(duration=1.0, seed=seed))
    return simulate(cfg, controller=StubController.open_loop(torque_seq)).trajectory


def test_same_seed_bit_identical_different_seed_differs():
    a, b, c = _noisy(5), _noisy(5), _noisy(6)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.y_dot, b.y_dot)
    np.testing.assert_array_equal(a.disturbance["noise"], b.disturbance["noise"])
    assert not np.array_equal(a.disturbance["noise"], c.disturbance["noise"])
    assert not np.array_equal(a.y, c.y)


def test_no_noise_switch_is_deterministic_across_seeds():
    from tests.conftest import StubController

    runs = [
        simulate(
            RunConfig(sim=SimConfig(duration=0.5, seed=s), disturbance=DisturbanceConfig(noise=False)),
            controller=StubController.open_loop(torque_seq),
        ).trajectory
        for s in (1, 2)
    ]
    np.testing.assert_array_equal(runs[0].y, runs[1].y)
    assert np.all(runs[0].disturbance["noise"] == 0)


def test_divergence_stops_the_run_with_time_and_follower():
    from tests.conftest import StubController

    res = simulate(RunConfig(sim=SimConfig(duration=1.0)), controller=StubController.open_loop(lambda t: np.nan))
    assert res.status == "diverged" and "control torque of follower 1" in res.error
    assert res.trajectory.length == 0


def test_chunked_normal_draws_equal_step_by_step_draws():
    """NormalSource's chunked stream is the Generator's own stream, block by block."""
    from etc_mujoco.plant.noise import NormalSource

    src = NormalSource([np.random.default_rng(4), np.random.default_rng(9)], [2, 3], chunk=7)
    got = np.array([src.draw().copy() for _ in range(30)])
    a = np.random.default_rng(4).standard_normal((35, 2))[:30]
    b = np.random.default_rng(9).standard_normal((35, 3))[:30]
    np.testing.assert_array_equal(got, np.hstack([a, b]))


def test_chunked_block_draws_equal_step_by_step_draws():
    """NormalSource.draw_block(k) gives the same numbers as k draws, also across chunk ends."""
    from etc_mujoco.plant.noise import NormalSource

    a = NormalSource([np.random.default_rng(4), np.random.default_rng(9)], [2, 3], chunk=7)
    b = NormalSource([np.random.default_rng(4), np.random.default_rng(9)], [2, 3], chunk=7)
    got = np.vstack([a.draw_block(5).copy() for _ in range(9)])  # 45 rows: blocks straddle chunk ends
    ref = np.array([b.draw().copy() for _ in range(45)])
    np.testing.assert_array_equal(got, ref)


def _reference_step_period(plant, t0):
    """Plant.step_period written the plain way: the oracle :func:`paper_disturbance` at every physics step."""
    import mujoco

    from tests.conftest import paper_disturbance

    dta, idx = plant.data, plant.index
    acc = np.zeros((3, plant.n))
    applied = plant._applied_force()
    for k in range(plant.n_substeps):
        t = t0 + k * plant.physics_dt
        terms = paper_disturbance(t, dta.qpos[idx.qpos_adr], dta.qvel[idx.dof_adr], applied, plant, plant.noise.draw)
        dta.qfrc_applied[idx.dof_adr] = terms[0] + terms[1] + terms[2]
        mujoco.mj_step(plant.model, dta)
        acc += terms
    return dict(zip(("deterministic", "fault", "noise"), acc / plant.n_substeps))


@pytest.mark.parametrize(
    "over",
    [
        {},  # the paper's arm: f, the fault (onset inside the run) and the Wiener torque
        {"f_mode": "diffusion"},
        {"f_mode": "wiener", "fault": False},
        {"f_mode": "off", "wiener_intensity": 0.0},
    ],
)
@pytest.mark.parametrize("models", [None, ("models/arm.xml", "models/cart.xml")])
def test_fast_step_period_equals_per_step_disturbance(over, models):
    """step_period's per-period shortcuts (views, sin t and c(t) per period, block draws, the
    all-paper-arm path) give the trajectory of the oracle paper_disturbance evaluated at every physics step."""
    from etc_mujoco.config import ROOT

    sc = (
        SceneConfig()
        if models is None
        else SceneConfig(models=tuple(str(ROOT / m) for m in models), n_followers=2, theta0=(0.1, -0.2))
    )
    cfg = RunConfig(scene=sc, disturbance=DisturbanceConfig(fault_t0=(0.2,), **over))
    fast, ref = Plant(cfg, np.random.default_rng(7)), Plant(cfg, np.random.default_rng(7))
    for p in (fast, ref):
        p.reset(sc.theta0 * (p.n if len(sc.theta0) == 1 else 1), np.zeros(p.n))
    for k in range(40):
        torque = 20.0 * np.sin(0.3 * k + np.arange(fast.n))
        fast.command(torque)
        ref.command(torque)
        got, want = fast.step_period(k * 0.01), _reference_step_period(ref, k * 0.01)
        for name in want:
            np.testing.assert_allclose(got[name], want[name], rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(fast.observe(), ref.observe(), rtol=1e-12, atol=1e-12)


def test_wiener_velocity_variance_matches_ou_theory_at_two_steps():
    """Noise only (no f, no fault, zero torque): I dθ̇ = −Q θ̇ dt − MgK sinθ dt + σ dW. For small θ
    over a short horizon θ̇ is an Ornstein–Uhlenbeck process, Var θ̇(t) = σ²/(2IQ)·(1 − e^{−2Qt/I}).
    The MuJoCo step integrates it consistently: the variance does not depend on the physics step.
    1200 samples per step (300 arms × 4 seeds): standard error ≈ 4 %; tolerance 15 %.
    Measured: 1.075e-3 at 2 ms, 1.090e-3 at 0.5 ms, theory 1.073e-3 (rad/s)²."""
    from etc_mujoco.plant.noise import NormalSource
    from tests.conftest import StubController

    t_end, sigma = 0.2, 1.0
    theory = sigma**2 / (2 * I * Q) * (1 - np.exp(-2 * Q * t_end / I))  # ≈ 1.07e-3 (rad/s)²
    for dt in (0.002, 0.0005):
        cfg = RunConfig(
            sim=SimConfig(duration=t_end, physics_dt=dt),
            scene=SceneConfig(n_followers=300, theta0=(0.0,), spacing=0.0),
            disturbance=DisturbanceConfig(paper_terms="off", wiener_intensity=sigma),
        )
        plant = Plant(cfg, np.random.default_rng(0))
        finals = []
        for seed in range(4):
            plant.noise = NormalSource([np.random.default_rng(100 + seed)], [300])
            simulate(cfg, plant=plant, controller=StubController.open_loop(lambda t: 0.0))
            finals.append(plant.observe()[1])
        var = np.var(np.concatenate(finals))
        print(f"dt={dt}: Var θ̇ = {var:.3e}, theory {theory:.3e}")
        assert abs(var / theory - 1) < 0.15, f"dt={dt}: Var θ̇ = {var:.3e}, theory {theory:.3e}"
