"""Any MJCF tracks without an expert: the nominal model's numbers, the generic preset, the verdict.

The tracking cases run ``--controller generic --set leader.shape=sine`` and nothing else on the five
dm_control suite models of issue 14 and the three shipped models (6 s, seed 0, the default noise).
The oracles for the nominal-model numbers are closed-form mechanics of simple bodies, independent of
MuJoCo's mass matrix code.
"""

import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import dm_control  # MUJOCO_GL is set by conftest.py
import mujoco
import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.errors import ConfigError
from etc_mujoco.plant import nominal
from etc_mujoco.plant.plant import Plant
from etc_mujoco.sim import simulate

SUITE = Path(dm_control.__file__).parent / "suite"
ETC = [sys.executable, "-m", "etc_mujoco"]

#: (model, joint): the Done-when list of issue 14, then the shipped models
CASES = [
    (SUITE / "pendulum.xml", ""),
    (SUITE / "cartpole.xml", "slider"),
    (SUITE / "finger.xml", "proximal"),
    (SUITE / "reacher.xml", "shoulder"),
    (SUITE / "acrobot.xml", "elbow"),
    (C.MODELS_DIR / "arm.xml", ""),
    (C.MODELS_DIR / "cart.xml", ""),
    (C.MODELS_DIR / "two_link.xml", ""),
]


#: Models written for this test, unlike any shipped one: a three-link chain actuated in the middle (passive
#: shoulder, sprung wrist) and a horizontal link held against gravity (2.9 N·m of its ±4 N·m just to hold).
VARIANTS = {
    "three_link_mid": (
        '<body pos="0 0 3"><joint name="a" axis="0 1 0" damping="0.5"/><geom type="capsule" '
        'fromto="0 0 0 0 0 -1" size="0.04" mass="2"/><body pos="0 0 -1"><joint name="b" axis="0 1 0" '
        'damping="0.5"/><geom type="capsule" fromto="0 0 0 0 0 -1" size="0.04" mass="1.5"/>'
        '<body pos="0 0 -1"><joint name="c" axis="0 1 0" damping="0.1" stiffness="2"/><geom '
        'type="capsule" fromto="0 0 0 0 0 -0.7" size="0.03" mass="0.5"/></body></body></body>',
        '<motor joint="b" ctrlrange="-25 25"/>',
        "b",
    ),
    "horizontal_held": (
        '<body pos="0 0 1"><joint name="q" axis="0 1 0" damping="0.05"/><geom type="capsule" '
        'fromto="0 0 0 0.6 0 0" size="0.03" mass="1"/></body>',
        '<motor joint="q" ctrlrange="-4 4"/>',
        "",
    ),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_generic_preset_tracks_models_written_for_this_test(tmp_path, name):
    body, motor, joint = VARIANTS[name]
    path = tmp_path / f"{name}.xml"
    path.write_text(
        f'<mujoco><compiler angle="radian" autolimits="true"/><option timestep="0.002"/><worldbody>{body}'
        f"</worldbody><actuator>{motor}</actuator></mujoco>"
    )
    res = run(generic(path, joint, **{"sim.duration": 6.0}))
    assert res.status == "ok" and res.summary["prerun"] == []
    assert all(f["tracked"] is True for f in res.summary["followers"]), res.summary["tracking"]


def generic(model: Path, joint: str = "", **overrides) -> C.RunConfig:
    return C.load(
        preset="generic",
        overrides={"scene.model": str(model), "scene.joint": joint, "leader.shape": "sine", **overrides},
    )


def run(cfg: C.RunConfig):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(cfg)


@pytest.mark.parametrize("model,joint", CASES, ids=[f"{m.stem}-{j or 'auto'}" for m, j in CASES])
def test_generic_preset_tracks_models_nobody_tuned(model, joint):
    res = run(generic(model, joint, **{"sim.duration": 6.0}))
    s = res.summary
    assert res.status == "ok", res.error
    rms = [f["rms_error_after"] for f in s["followers"]]
    band = s["tracking"]["band"]
    assert band == pytest.approx(0.2 * s["tracking"]["amplitude"])
    print(
        model.stem,
        joint,
        "A =",
        s["reference"]["amplitude"],
        "RMS:",
        np.round(rms, 4),
        "band",
        round(band, 4),
        "saturated:",
        [round(f["saturated_share"], 3) for f in s["followers"]],
    )
    assert all(f["tracked"] is True for f in s["followers"]), (rms, band)
    assert s["tracking"]["line"].startswith("every follower tracked")
    # the pre-run check found nothing to warn about (the only notes allowed: the physics step was refined,
    # the other motor-driven joints were locked at the home pose — finger's distal, reacher's wrist)
    assert all("timestep" in w or "locked at the home pose" in w for w in s["prerun"]), s["prerun"]


def test_pendulum_nominal_numbers_match_rigid_body_mechanics():
    """dm_control's pendulum: a 1 kg point-like sphere (r = 0.05 m) 0.5 m above the hinge, damping 0.1."""
    m_, arm, r, g, b = 1.0, 0.5, 0.05, 9.81, 0.1
    inertia = m_ * arm * arm + 0.4 * m_ * r * r  # point mass + solid sphere about its centre
    cfg = generic(
        SUITE / "pendulum.xml",
        **{"scene.theta0": [0.15], "scene.n_followers": 1, "graph.kind": "chain", "scene.theta_dot0": [0.0]},
    )
    plant = Plant(cfg, np.random.default_rng(0))
    assert plant.physics_dt == 0.01 and plant.n_substeps == 1 and "longer than the control period" in plant.notes[0]
    plant.reset([0.15], [0.7])
    I_eff, bias = plant.nominal_terms()
    np.testing.assert_allclose(I_eff, [inertia], rtol=1e-9)
    # upright at θ = 0: holding needs τ = −m g l sin θ; plus the joint's own damping b θ̇
    np.testing.assert_allclose(bias, [-m_ * g * arm * math.sin(0.15) + b * 0.7], rtol=1e-9)
    np.testing.assert_allclose(nominal.force_limit(plant.model, plant.index.actuator_id, plant.index.joint_id), [1.0])
    # the dry run of y_r = A sin t: τ = I ÿ_r + b ẏ_r − m g l sin y_r, its peak over 6 s
    A = 0.1
    m, jid, _ = plant.followers.alone(plant.model_path, "hinge")
    dry = nominal.required_force(m, jid, C.LeaderConfig(shape="sine", amplitude=A), A, 0.0, 6.0, 0.01)
    t = np.arange(601) * 0.01
    tau = inertia * -A * np.sin(t) + b * A * np.cos(t) - m_ * g * arm * np.sin(A * np.sin(t))
    assert dry.peak_force == pytest.approx(np.max(np.abs(tau)), rel=1e-9)
    # "auto" amplitude: the largest one needing at most half the actuator (1 N·m) over the run
    res = nominal.resolve(cfg.with_overrides({"sim.duration": 6.0}), plant, np.array([0.15]))
    assert 0.45 <= res.required[0] <= 0.5 and 0.08 < res.amplitude < 0.12 and res.messages == []


def test_effective_inertia_with_a_free_passive_elbow_is_the_schur_complement():
    plant = Plant(
        C.RunConfig(scene=C.SceneConfig(model=str(C.MODELS_DIR / "two_link.xml"), n_followers=2, theta0=(0.0,))),
        np.random.default_rng(0),
    )
    plant.reset([0.0, 0.0], [0.0, 0.0])
    # horizontal two-link, elbow straight: link 1 (1.5 kg, COM 0.3 m, I_zz 0.045 about it), link 2 from
    # 0.6 m (1 kg, COM 0.25 m further, I_zz 0.0208333); textbook planar two-link mass matrix at q2 = 0
    m1, c1, i1, l1, m2, c2, i2 = 1.5, 0.3, 0.045, 0.6, 1.0, 0.25, 0.0208333
    M11 = i1 + m1 * c1**2 + i2 + m2 * (l1 + c2) ** 2
    M12 = i2 + m2 * (c2**2 + l1 * c2)
    M22 = i2 + m2 * c2**2
    np.testing.assert_allclose(plant.inertia(), [M11, M11], rtol=1e-5)
    np.testing.assert_allclose(plant.nominal_terms()[0], [M11 - M12 * M12 / M22] * 2, rtol=1e-5)


def test_force_limit_follows_the_clipping_chain(tmp_path):
    path = tmp_path / "lim.xml"
    path.write_text(
        '<mujoco><worldbody><body><joint name="x" type="slide" axis="1 0 0" actuatorfrcrange="-4.5 7"/>'
        '<geom size="0.1" mass="1"/></body></worldbody><actuator><motor joint="x" gear="2" '
        'ctrlrange="-3 3" forcelimited="true" forcerange="-2.5 4"/></actuator></mujoco>'
    )
    m = mujoco.MjModel.from_xml_path(str(path))
    # ctrl ±3 → force ±3 clipped to [−2.5, 4] → ±2.5 symmetric → × gear 2 = 5 → joint clip min(4.5, 7) = 4.5
    assert nominal.force_limit(m, [0], [0])[0] == pytest.approx(4.5)
    for name, joint, limit in (
        ("cartpole", "slider", 10.0),
        ("reacher", "shoulder", 0.05),
        ("finger", "proximal", 30.0),
        ("acrobot", "elbow", 2.0),
    ):
        m = mujoco.MjModel.from_xml_path(str(SUITE / f"{name}.xml"))
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
        a = [k for k in range(m.nu) if m.actuator_trnid[k, 0] == j]
        assert nominal.force_limit(m, a, [j])[0] == pytest.approx(limit), name
    m = mujoco.MjModel.from_xml_path(str(C.MODELS_DIR / "arm.xml"))
    assert nominal.force_limit(m, [0], [0])[0] == math.inf


def test_prerun_check_says_when_the_actuator_cannot_follow():
    cfg = generic(SUITE / "pendulum.xml", **{"leader.amplitude": 1.0, "sim.duration": 3.0})
    plant = Plant(cfg, np.random.default_rng(0))
    res = nominal.resolve(cfg, plant, np.array([0.0, -0.1, 0.2]))
    (msg,) = [m for m in res.messages if "reference needs" in m]
    # 1 rad upright: gravity alone needs m g l sin 1 = 4.13 N·m of the ±1 N·m
    assert "pendulum.xml joint 'hinge'" in msg and "but the actuator gives ±1 N·m" in msg
    assert "lower leader.amplitude (now 1 rad)" in msg
    assert float(msg.split("needs up to ")[1].split(" ")[0]) > 4.1
    # the default noise on reacher's 0.05 N·m motor is reported with its share, before anything runs
    cfg = generic(SUITE / "reacher.xml", "shoulder", **{"disturbance.wiener_intensity": 1.0, "sim.duration": 1.0})
    res = nominal.resolve(cfg, Plant(cfg, np.random.default_rng(0)), np.zeros(3))
    (msg,) = res.messages
    assert "the Wiener torque (σ_w = 1) averages ±10 N·m (1σ) over a 0.01 s period, 20000 %" in msg
    assert "--set disturbance.wiener_intensity=auto" in msg


def test_auto_noise_is_relative_to_the_actuator_and_the_paper_arm_keeps_its_own():
    cfg = C.RunConfig(
        scene=C.SceneConfig(
            models=(str(C.MODELS_DIR / "arm.xml"), str(C.MODELS_DIR / "cart.xml"), str(C.MODELS_DIR / "two_link.xml"))
        )
    )
    plant = Plant(cfg, np.random.default_rng(0))
    np.testing.assert_allclose(plant.wiener, [1.0, 0.0005 * 50, 0.0005 * 40])
    fixed = Plant(cfg.with_overrides({"disturbance.wiener_intensity": 0.3}), np.random.default_rng(0))
    np.testing.assert_array_equal(fixed.wiener, [0.3, 0.3, 0.3])


def test_not_tracking_is_said_with_the_likely_cause():
    res = run(C.load(overrides={"sim.duration": 3.0}))  # the Quick-start run: paper preset, paper arm
    s = res.summary
    assert [f["tracked"] for f in s["followers"]] == [False, False, False]
    line = s["tracking"]["line"]
    assert (
        line.startswith("not tracked (RMS e after 2 s above ") and "followers 1, 2, 3: the control force peaks" in line
    )
    assert line.endswith(
        "the published parameters do not track this arm (u is read as the motor torque): --controller tuned does"
    )
    # the verdict's band is metrics.tracked_band × the reference amplitude: a tight band fails a run that tracks
    tight = run(generic(C.MODELS_DIR / "cart.xml", **{"sim.duration": 3.0, "metrics.tracked_band": 0.001}))
    assert [f["tracked"] for f in tight.summary["followers"]] == [False, False, False]
    assert "the controller's gains or thresholds" in tight.summary["tracking"]["line"]


def test_timestep_messages_name_the_flag(tmp_path):
    with pytest.raises(
        ConfigError,
        match=r"not a whole multiple of the physics time step 0\.003 s.*pass "
        r"--physics-dt 0\.0025 or --set sim\.control_dt=0\.009",
    ):
        C.RunConfig().with_overrides({"sim.physics_dt": 0.003})


def test_divergence_names_the_largest_torque():
    cfg = C.load(
        preset="tuned",
        overrides={
            "scene.model": str(SUITE / "reacher.xml"),
            "scene.joint": "shoulder",
            "leader.shape": "sine",
            "leader.amplitude": 0.2,
            "disturbance.wiener_intensity": 1.0,
            "sim.duration": 1.0,
            "scene.others": "passive",  # the wrist swings free, as the model's own motor at ctrl 0 would let it
        },
    )
    res = run(cfg)
    assert res.status == "diverged"
    assert "the largest torque on follower" in res.error and "in the last period was noise" in res.error
    assert res.error.endswith(
        "--set disturbance.wiener_intensity=auto (relative to the actuator), a smaller number, or --no-noise"
    )


def test_cli_habits(tmp_path, capsys):
    from etc_mujoco import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("etc-mujoco ")
    # --debug after the command: the traceback, and the same exit code as without it
    bad = ["run", "--out", str(tmp_path / "o"), "--set", "sim.control_dt=0.0"]
    plain = subprocess.run(ETC + bad, capture_output=True, text=True, check=False, timeout=60)
    debug = subprocess.run(ETC + bad + ["--debug"], capture_output=True, text=True, check=False, timeout=60)
    assert plain.returncode == debug.returncode == 2 and "Traceback" in debug.stderr and "Traceback" not in plain.stderr
    parser = cli.build_parser()
    for command in ("run", "config", "view", "reproduce", "sweep", "montecarlo", "tune", "bench"):
        assert parser.parse_args([command, "--quiet"]).quiet is True, command
        assert parser.parse_args([command, "--debug"]).debug is True, command

    def help_of(command: str) -> str:
        capsys.readouterr()
        with pytest.raises(SystemExit) as done:
            parser.parse_args([command, "--help"])
        assert done.value.code == 0
        return " ".join(capsys.readouterr().out.split())

    text = help_of("run")
    assert "--controller NAME|PATH" in text and "path of a TOML file" in text
    mc = help_of("montecarlo")
    assert "(default: 100)" in mc and "--no-progress" not in mc
    # in a pipe: the run directory is the first line, no progress bar, the verdict is the last line
    r = subprocess.run(
        ETC + ["run", "--duration", "3", "--no-rerun", "--no-mcap", "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    lines = r.stdout.strip().splitlines()
    assert r.returncode == 0 and lines[0].startswith(f"run directory: {tmp_path / 'r'}")
    assert "simulating" not in r.stderr and "it/s" not in r.stderr
    assert lines[-1].startswith("not tracked") and "--controller tuned does" in lines[-1]


def test_auto_period_inertia_follows_the_pose():
    """nominal_inertia = "auto-period": the effective inertia is re-read every period; on two_link it
    changes with the passive elbow, and the controller still tracks."""
    plant = Plant(
        C.RunConfig(
            scene=C.SceneConfig(model=str(C.MODELS_DIR / "two_link.xml"), n_followers=1, theta0=(0.0,)),
            graph=C.GraphConfig(kind="chain"),
        ),
        np.random.default_rng(0),
    )
    plant.reset([0.0], [0.0])
    straight = plant.nominal_terms()[0][0]
    elbow = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_JOINT, "f1/elbow")
    plant.data.qpos[plant.model.jnt_qposadr[elbow]] = 1.0
    bent = plant.nominal_terms()[0][0]
    assert bent > straight * 1.5  # a bent elbow couples less: more of the shoulder's inertia is felt
    res = run(
        generic(C.MODELS_DIR / "two_link.xml", **{"sim.duration": 4.0, "controller.nominal_inertia": "auto-period"})
    )
    assert res.status == "ok" and all(f["tracked"] for f in res.summary["followers"]), res.summary["tracking"]


def test_progress_bar_only_on_a_terminal(tmp_path):
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))  # a real terminal has columns
    r = subprocess.run(
        ETC + ["run", "--duration", "2", "--no-rerun", "--no-mcap", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=slave,
        text=True,
        check=False,
        timeout=120,
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    assert r.returncode == 0 and b"simulating" in b"".join(chunks)
    assert r.stdout.startswith("run directory: ")
