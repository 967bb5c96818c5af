"""Swapping the MJCF: shipped models track, joints resolve, assets load, bad input is one clear line.

Tiny MJCF strings are written to ``tmp_path`` (with an ``<include>``, a binary STL made by numpy and
a PNG texture where the test needs files). Tracking bounds are measured values with stated
headroom; every closed loop is noise-free, so its numbers are deterministic.
"""

import struct
import subprocess
import sys
import warnings
import zlib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.config import DisturbanceConfig, RunConfig, SceneConfig, SimConfig
from etc_mujoco.errors import ConfigError, ModelError
from etc_mujoco.plant.plant import Plant
from etc_mujoco.sim import simulate
from tests.conftest import StubController

MODELS = C.MODELS_DIR
ETC = [sys.executable, "-m", "etc_mujoco"]

OPTION = (
    '<compiler angle="radian" autolimits="true"/>'
    '<option timestep="0.002" gravity="0 0 -9.8" integrator="Euler"><flag contact="disable"/></option>'
)


def mjcf(body: str, actuators: str = "", *, name: str = "m", option: str = OPTION, extra: str = "") -> str:
    """A one-file MJCF: ``body`` inside <worldbody>, ``actuators`` inside <actuator>."""
    return (
        f'<mujoco model="{name}">{option}{extra}<worldbody>{body}</worldbody><actuator>{actuators}</actuator></mujoco>'
    )


SLIDER = '<body name="b"><joint name="x" type="slide" axis="1 0 0" damping="1"/><geom size="0.1" mass="1"/></body>'
TWO_ACTUATED = (
    '<body name="l1"><joint name="j1" axis="0 1 0" damping="1"/><geom size="0.1" mass="1"/>'
    '<body name="l2" pos="0 0 -1"><joint name="j2" axis="0 1 0" damping="1"/>'
    '<geom size="0.1" mass="1"/></body></body>'
)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def scene(model: Path | str, n: int = 1, **kw) -> RunConfig:
    theta = kw.pop("theta0", (0.0,))
    return RunConfig(
        scene=SceneConfig(model=str(model), n_followers=n, theta0=theta, **kw),
        sim=SimConfig(duration=kw.pop("duration", 0.2)),
        disturbance=DisturbanceConfig(noise=False),
    )


# --------------------------------------------------------------------------------------------
# Shipped models track their presets
# --------------------------------------------------------------------------------------------

# (model, controller preset, reference preset, duration [s], measured RMS e after 2 s per follower,
# bound). Measured at 6 s, seed 0, no noise; bounds are 1.5× the worst follower.
TRACKING = [
    ("arm", "tuned", "arm", 6.0, (0.0188, 0.0336, 0.0336), 0.050),  # rad
    ("cart", "cart", "cart", 6.0, (0.0093, 0.0184, 0.0184), 0.028),  # m
    ("two_link", "two_link", "two_link", 6.0, (0.0094, 0.0163, 0.0163), 0.025),  # rad
]


@pytest.mark.parametrize("model,preset,reference,duration,measured,bound", TRACKING, ids=[t[0] for t in TRACKING])
def test_shipped_model_tracks_its_preset(model, preset, reference, duration, measured, bound):
    leader = {f"leader.{k}": v for k, v in C.LeaderConfig.preset_table(reference).items()}
    cfg = C.load(
        preset=preset,
        overrides={
            "scene.model": f"models/{model}.xml",
            "sim.duration": duration,
            "disturbance.noise": False,
            **leader,
        },
    )
    assert cfg.controller.kind == "optimal"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = simulate(cfg)
    assert res.status == "ok", res.error
    rms = [f["rms_error_after"] for f in res.summary["followers"]]
    print(model, "RMS e after 2 s:", np.round(rms, 4))
    assert max(rms) < bound, f"{model}: RMS {rms} (measured {measured})"
    np.testing.assert_allclose(rms, measured, rtol=0.15)  # the documented numbers still hold


def test_reference_presets_exist_for_every_shipped_model():
    for xml in MODELS.glob("*.xml"):
        table = C.LeaderConfig.preset_table(xml.stem)
        C.LeaderConfig(**table)  # valid keys and values
        assert (C.CONTROLLERS_DIR / f"{xml.stem}.toml").exists() or xml.stem == "arm"
    with pytest.raises(ConfigError, match=r"unknown reference preset 'nope' \(known: arm, cart, two_link"):
        C.LeaderConfig.preset_table("nope")


def test_reference_flag_sets_the_leader():
    from etc_mujoco.cli import build_parser
    from etc_mujoco.cli.scenario import config_from_args

    args = build_parser().parse_args(["config", "--model", "models/cart.xml", "--reference", "cart"])
    cfg = config_from_args(args)
    assert (cfg.leader.shape, cfg.leader.amplitude, cfg.leader.offset, cfg.leader.frequency) == ("sine", 0.3, 0.1, 2.0)


# --------------------------------------------------------------------------------------------
# Joint resolution
# --------------------------------------------------------------------------------------------


def test_single_actuated_joint_is_found_and_others_stay_passive():
    plant = Plant(scene(MODELS / "two_link.xml", 2, theta0=(0.3,)), np.random.default_rng(0))
    assert plant.index.joint_names == ("f1/shoulder", "f2/shoulder")
    assert plant.index.actuator_names == ("f1/shoulder_motor", "f2/shoulder_motor")
    plant.reset([0.3, 0.3], [0.0, 0.0])
    elbow = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_JOINT, "f1/elbow")
    qadr = plant.model.jnt_qposadr[elbow]
    assert plant.data.qpos[qadr] == 0.0  # reset sets only the follower joint
    plant.command(np.array([10.0, 10.0]))
    for k in range(20):
        plant.step_period(k * 0.01)
    assert abs(plant.data.qpos[qadr]) > 1e-3  # the passive elbow swings as the shoulder accelerates
    assert plant.observe()[0].shape == (2,)


def test_several_actuated_joints_need_joint_and_joint_picks(tmp_path):
    path = write(tmp_path / "two.xml", mjcf(TWO_ACTUATED, '<motor name="m1" joint="j1"/><motor name="m2" joint="j2"/>'))
    with pytest.raises(
        ModelError,
        match=r"several actuated joints in .*two\.xml: j1 \(hinge\), j2 \(hinge\); "
        r"choose one with --joint",
    ):
        Plant(scene(path), np.random.default_rng(0))
    plant = Plant(scene(path, joint="j2"), np.random.default_rng(0))
    assert plant.index.joint_names == ("f1/j2",) and plant.index.actuator_names == ("f1/m2",)
    with pytest.raises(ModelError, match=r"joint 'j3' not found .*actuated hinge/slide joints: j1 \(hinge\), j2"):
        Plant(scene(path, joint="j3"), np.random.default_rng(0))


def test_joint_without_actuator_and_wrong_actuator(tmp_path):
    path = write(tmp_path / "one.xml", mjcf(TWO_ACTUATED, '<motor name="m1" joint="j1"/>'))
    with pytest.raises(ModelError, match=r"joint 'j2' in .* has no actuator; actuated hinge/slide joints: j1"):
        Plant(scene(path, joint="j2"), np.random.default_rng(0))
    with pytest.raises(ModelError, match=r"actuator 'nope' not found .*actuators: m1"):
        Plant(scene(path, actuator="nope"), np.random.default_rng(0))
    pos = write(tmp_path / "pos.xml", mjcf(SLIDER, '<position name="p" joint="x" kp="10"/>'))
    refuse = scene(pos).with_overrides({"scene.servo": "refuse"})
    with pytest.raises(ModelError, match=r"actuator 'p' .* is a position/velocity servo .*--set scene.servo=replace"):
        Plant(refuse, np.random.default_rng(0))
    odd = write(tmp_path / "odd.xml", mjcf(SLIDER, '<general name="g" joint="x" gaintype="affine" gainprm="1 1"/>'))
    with pytest.raises(ModelError, match=r"actuator 'g' .* is not a plain motor .* nor a position/velocity servo"):
        Plant(scene(odd), np.random.default_rng(0))


def test_heterogeneous_followers_one_scene():
    models = tuple(str(MODELS / f"{m}.xml") for m in ("arm", "cart", "two_link"))
    cfg = RunConfig(
        scene=SceneConfig(models=models, n_followers=3, joints=("hinge", "slider", "shoulder")),
        sim=SimConfig(duration=0.3),
        disturbance=DisturbanceConfig(noise=False, fault_t0=(0.1,)),
    )
    plant = Plant(cfg, np.random.default_rng(0))
    assert plant.index.joint_types == ("hinge", "slide", "hinge") and plant.index.joint_type == "mixed"
    assert plant.index.joint_names == ("f1/hinge", "f2/slider", "f3/shoulder")
    plant.reset(np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(plant.inertia(), [10.5, 2.0, 0.9233333], rtol=1e-6)  # each from its own MJCF
    np.testing.assert_array_equal(plant.paper_mask, [True, False, False])  # "auto": only the paper arm
    res = simulate(cfg, controller=StubController.open_loop(lambda t: 1.0), plant=plant)
    assert res.status == "ok"
    assert np.all(res.trajectory.disturbance["fault"][:, 1:] == 0) and np.any(res.trajectory.disturbance["fault"][:, 0])


def test_scene_lists_must_match_follower_count():
    with pytest.raises(ConfigError, match=r"scene\.models must have 0, 1 or scene\.n_followers = 3 entries, got 2"):
        C.RunConfig().with_overrides({"scene.models": ["a.xml", "b.xml"]})
    assert SceneConfig(models=("a.xml",), n_followers=2).follower_models() == ("a.xml", "a.xml")
    assert SceneConfig(joint="q", n_followers=2).follower_joints() == ("q", "q")


# --------------------------------------------------------------------------------------------
# <option>, includes and assets
# --------------------------------------------------------------------------------------------


def test_conflicting_options_between_models_are_named(tmp_path):
    rk4 = write(
        tmp_path / "rk4.xml",
        mjcf(SLIDER, '<motor joint="x"/>', name="rk4", option='<option timestep="0.002" integrator="RK4"/>'),
    )
    cfg = RunConfig(scene=SceneConfig(models=(str(MODELS / "cart.xml"), str(rk4)), n_followers=2, theta0=(0.0,)))
    with pytest.raises(
        ModelError,
        match=r"models .*cart\.xml and .*rk4\.xml disagree on <option integrator>: "
        r"EULER vs RK4",
    ):
        Plant(cfg, np.random.default_rng(0))
    fast = write(
        tmp_path / "fast.xml",
        mjcf(SLIDER, '<motor joint="x"/>', name="fast", option=OPTION.replace('timestep="0.002"', 'timestep="0.001"')),
    )
    cfg = RunConfig(scene=SceneConfig(models=(str(MODELS / "cart.xml"), str(fast)), n_followers=2, theta0=(0.0,)))
    with pytest.raises(ModelError, match=r"disagree on <option timestep>: 0\.002 vs 0\.001.* or pass --physics-dt"):
        Plant(cfg, np.random.default_rng(0))
    plant = Plant(cfg.replace(sim=SimConfig(physics_dt=0.0005)), np.random.default_rng(0))
    assert plant.model.opt.timestep == 0.0005 and plant.n_substeps == 20


def test_model_options_are_kept_and_timestep_must_divide(tmp_path):
    opt = '<option timestep="0.001" integrator="RK4" gravity="0 0 -3"/>'
    path = write(tmp_path / "rk.xml", mjcf(SLIDER, '<motor joint="x"/>', option=opt))
    plant = Plant(scene(path), np.random.default_rng(0))
    assert plant.physics_dt == 0.001 and plant.n_substeps == 10
    assert plant.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    np.testing.assert_array_equal(plant.model.opt.gravity, [0, 0, -3])
    odd = write(tmp_path / "odd.xml", mjcf(SLIDER, '<motor joint="x"/>', option='<option timestep="0.003"/>'))
    with pytest.raises(
        ConfigError,
        match=r"sim\.control_dt = 0\.01 s is not a whole multiple of the physics time "
        r"step 0\.003 s \(<option timestep> of .*odd\.xml\)",
    ):
        Plant(scene(odd), np.random.default_rng(0))
    plant = Plant(scene(odd).replace(sim=SimConfig(physics_dt=0.002)), np.random.default_rng(0))
    assert plant.n_substeps == 5


def _binary_stl(path: Path) -> None:
    """A unit tetrahedron as binary STL, written with numpy."""
    v = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]], np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    tri = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    tri["v"] = [v[list(f)] for f in faces]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(faces)) + tri.tobytes())


def _png(path: Path) -> None:
    """A 2×2 RGB PNG, written with zlib."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = b"".join(b"\0" + bytes([255, 0, 0, 0, 255, 0]) for _ in range(2))
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


def test_include_mesh_and_texture_resolve_relative_to_the_model(tmp_path, monkeypatch):
    model_dir = tmp_path / "robot"
    _binary_stl(model_dir / "meshes" / "tet.stl")
    _png(model_dir / "tex.png")
    write(
        model_dir / "parts" / "body.xml",
        '<mujoco><worldbody><body name="b"><joint name="x" type="slide" axis="1 0 0" damping="1"/>'
        '<geom type="mesh" mesh="tet" material="red" mass="1"/></body></worldbody></mujoco>',
    )
    path = write(
        model_dir / "robot.xml",
        mjcf(
            "",
            '<motor joint="x"/>',
            name="robot",
            option='<compiler meshdir="meshes"/><option timestep="0.002"/>',
            extra='<asset><mesh name="tet" file="tet.stl"/><texture name="t" type="2d" file="tex.png"/>'
            '<material name="red" texture="t"/></asset>',
        ).replace("<worldbody></worldbody>", '<include file="parts/body.xml"/>'),
    )
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    plant = Plant(scene(path, 2), np.random.default_rng(0))
    m = plant.model
    assert m.nmesh == 2 and m.ntex == 2 and plant.index.joint_names == ("f1/x", "f2/x")
    assert m.mesh_vertnum[0] == 4
    assert any(g.type == "mesh" for g in plant.geoms)


# --------------------------------------------------------------------------------------------
# Actuator limits and gear
# --------------------------------------------------------------------------------------------

LIMITED = '<motor name="m" joint="x" gear="2" ctrlrange="-3 3" forcelimited="true" forcerange="-2.5 4"/>'


def test_applied_force_mirrors_mujoco_clipping(tmp_path):
    """The applied force (MuJoCo's qfrc_actuator, read before the period) equals the force MuJoCo applied
    during the period and the clipping chain written out by hand: ctrl clip, force clip, gear, joint clip."""
    body = SLIDER.replace('damping="1"', 'damping="1" actuatorfrcrange="-4.5 7"')
    path = write(tmp_path / "lim.xml", mjcf(body, LIMITED))
    plant = Plant(scene(path, 2, theta0=(0.0,)), np.random.default_rng(0))
    plant.reset([0.0, 0.0], [0.0, 0.0])
    dof = plant.index.dof_adr
    rng = np.random.default_rng(3)
    for k, torque in enumerate(rng.uniform(-20, 20, size=(40, 2))):
        plant.command(torque)
        out = plant.step_period(k * 0.01)
        np.testing.assert_array_equal(out["applied"], plant.data.qfrc_actuator[dof])
        # by hand: ctrl = τ/2 clipped to ±3, force = ctrl clipped to [-2.5, 4], ×2, joint clip [-4.5, 7]
        expect = np.clip(2.0 * np.clip(np.clip(torque / 2.0, -3, 3), -2.5, 4), -4.5, 7)
        np.testing.assert_allclose(out["applied"], expect, rtol=1e-15)
        np.testing.assert_allclose(
            plant.data.actuator_force[plant.index.actuator_id],
            np.clip(np.clip(torque / 2.0, -3, 3), -2.5, 4),
            rtol=1e-15,
        )


def test_tight_ctrlrange_reports_saturation_and_never_exceeds_it(tmp_path):
    path = write(tmp_path / "tight.xml", mjcf(SLIDER, '<motor name="m" joint="x" gear="2" ctrlrange="-1 1"/>'))
    cfg = scene(path, 2, theta0=(0.0,)).replace(sim=SimConfig(duration=1.0))
    # 5 N for 0.5 s (saturated: at most 2 N), then 1 N (within the range)
    res = simulate(cfg, controller=StubController.open_loop(lambda t: 5.0 if t < 0.5 - 1e-9 else 1.0))
    traj = res.trajectory
    assert np.max(np.abs(traj.applied)) == 2.0
    np.testing.assert_array_equal(traj.saturated[:50], True)
    np.testing.assert_array_equal(traj.saturated[50:], False)
    for f in res.summary["followers"]:
        assert f["saturated_time"] == pytest.approx(0.5, abs=1e-9) and f["max_abs_torque"] == 2.0
    assert any("saturated 0.50 s (50 % of the run)" in w for w in res.summary["warnings"])


# --------------------------------------------------------------------------------------------
# Disturbance terms of the paper's arm
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode,arm_on,cart_on", [("auto", True, False), ("on", True, True), ("off", False, False)])
def test_paper_terms_auto_on_off(mode, arm_on, cart_on):
    models = (str(MODELS / "arm.xml"), str(MODELS / "cart.xml"))
    cfg = RunConfig(
        scene=SceneConfig(models=models, n_followers=2, theta0=(0.0,)),
        disturbance=DisturbanceConfig(paper_terms=mode, noise=False, fault_t0=(0.0,)),
    )
    plant = Plant(cfg, np.random.default_rng(0))
    plant.reset(np.array([0.3, 0.3]), np.array([0.3, 0.3]))
    plant.command(np.array([0.3, 0.3]))
    terms = plant.step_period(1.0)
    det, fault = terms["deterministic"], terms["fault"]
    assert (det[0] != 0, fault[0] != 0) == (arm_on, arm_on)
    assert (det[1] != 0, fault[1] != 0) == (cart_on, cart_on)


def test_paper_terms_is_validated():
    with pytest.raises(ConfigError, match=r"disturbance\.paper_terms must be one of 'auto', 'on', 'off'; got True"):
        DisturbanceConfig(paper_terms=True)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"disturbance\.paper_terms must be one of 'auto', 'on', 'off'; got 'yes'"):
        C.RunConfig().with_overrides({"disturbance.paper_terms": "yes"})


# --------------------------------------------------------------------------------------------
# Bad input: exit 2, one line, no run directory
# --------------------------------------------------------------------------------------------

BAD = {
    "no_actuator": (mjcf(SLIDER), [], r"no actuated joint in .*no_actuator\.xml"),
    "ball": (
        mjcf(
            '<body><joint name="q" type="ball"/><geom size="0.1" mass="1"/></body>', '<motor joint="q" gear="1 0 0"/>'
        ),
        [],
        r"actuated joint in .*ball\.xml is ball; only hinge and slide",
    ),
    "bad_joint": (
        mjcf(SLIDER, '<motor joint="x"/>'),
        ["--joint", "nope"],
        r"joint 'nope' not found in .*bad_joint\.xml; actuated hinge/slide joints: x \(slide\)",
    ),
    "malformed": ("<mujoco><worldbody><body>", [], r"model .*malformed\.xml cannot be parsed"),
    "missing": (None, [], r"model file not found: .*missing\.xml"),
    "include": (
        mjcf(SLIDER, '<motor joint="x"/>').replace("<worldbody>", '<include file="gone.xml"/><worldbody>'),
        [],
        r"model .*include\.xml: a file it refers to cannot be found: .*gone\.xml",
    ),
}


def test_bad_models_exit_2_with_one_line_and_no_run_dir(tmp_path):
    import re

    procs = {}
    for name, (text, flags, _) in BAD.items():
        path = tmp_path / f"{name}.xml"
        if text is not None:
            path.write_text(text)
        out = tmp_path / f"out_{name}"
        procs[name] = (
            out,
            subprocess.Popen(
                ETC
                + ["run", "--model", str(path), *flags, "--duration", "0.1", "--out", str(out), "--controller", "pd"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                cwd=tmp_path,
            ),
        )
    for name, (out, proc) in procs.items():
        stdout, stderr = proc.communicate(timeout=60)
        lines = stderr.strip().splitlines()
        assert proc.returncode == 2, (name, stderr)
        assert len(lines) == 1, (name, stderr)
        assert re.search(BAD[name][2], lines[0]), (name, lines[0])
        assert "Traceback" not in stderr and lines[0].startswith("etc-mujoco: error: ")
        assert not out.exists() or not any(out.iterdir()), f"{name}: left {list(out.iterdir())}"
