"""Real robots through ``--model FILE --joint NAME --controller generic``, with zero MJCF edits.

Small MJCF written for these tests carry each feature of a real robot model: position servos on
every joint and a keyframe (like Menagerie's Panda and UR5e), a joint whose qpos0 lies outside its
range, a free-floating base over a floor (dm_control's humanoid), plain motors on the other joints
(KUKA iiwa14, dm_control's walkers). The oracle for the locked pose is MuJoCo's own kinematics of
the user's unmodified file at its keyframe.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_generic import generic as cfg_for, run  # the generic preset's run of a model, warnings quiet

from etc_mujoco.errors import ConfigError, ModelError
from etc_mujoco.plant.plant import Plant

#: A vertical three-link arm driven by position servos only, with a home keyframe; j2's qpos0 (0)
#: lies outside its range, as the Panda's joint4 does.
SERVO_ARM = """<mujoco model="servo_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="base" pos="0 0 1">
      <geom type="cylinder" size="0.05 0.05"/>
      <body name="l1">
        <joint name="j1" axis="0 1 0" range="-2 2" damping="0.5"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="1"/>
        <body name="l2" pos="0.4 0 0">
          <joint name="j2" axis="0 1 0" range="-2.5 -0.1" damping="0.5"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="0.6"/>
          <body name="l3" pos="0.3 0 0">
            <joint name="j3" axis="0 1 0" range="-2 2" damping="0.2"/>
            <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.3"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="a1" joint="j1" kp="200" kv="20" forcerange="-30 30"/>
    <position name="a2" joint="j2" kp="150" kv="15" forcerange="-20 20" ctrlrange="-2.5 -0.1"/>
    <position name="a3" joint="j3" kp="50" kv="5" forcerange="-5 5"/>
  </actuator>
  KEYFRAME
</mujoco>"""
HOME = '<keyframe><key name="home" qpos="0.3 -1.2 0.4" ctrl="0.3 -1.2 0.4"/></keyframe>'

#: A floating torso over a floor with a motor-driven hip and knee (dm_control's humanoid, small).
FLOATING = """<mujoco model="floating">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="torso" pos="0 0 0.9">
      <freejoint name="root"/>
      <geom type="box" size="0.1 0.1 0.1" mass="5"/>
      <body name="thigh" pos="0 0 -0.1">
        <joint name="hip" axis="0 1 0" range="-1 1" damping="1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" mass="1"/>
        <body name="shin" pos="0 0 -0.4">
          <joint name="knee" axis="0 1 0" range="-2.5 0.02" damping="0.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035" mass="0.8"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip" joint="hip" gear="40" ctrlrange="-1 1"/>
    <motor name="knee" joint="knee" gear="30" ctrlrange="-1 1"/>
  </actuator>
</mujoco>"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.xml"
    path.write_text(text)
    return path


def servo_arm(tmp_path: Path, keyframe: str = HOME) -> Path:
    return write(tmp_path, "servo_arm", SERVO_ARM.replace("KEYFRAME", keyframe))


def test_servo_becomes_a_motor_and_the_other_joints_lock_at_the_keyframe(tmp_path):
    path = servo_arm(tmp_path)
    plant = Plant(cfg_for(path, "j2"), np.random.default_rng(0))
    m = plant.model
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "f1/a2")
    assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE and m.actuator_gainprm[a, 0] == 1.0
    np.testing.assert_array_equal(m.actuator_ctrlrange[a], [-20.0, 20.0])  # the servo's force range
    assert m.nq == 3 and m.nu == 3  # one joint and one motor per follower: j1, j3 locked
    assert any("replaced by a torque motor of ±20" in n for n in plant.notes)
    assert any("locked at the home pose" in n and "scene.others=" in n for n in plant.notes)
    np.testing.assert_array_equal(plant.home_y, [-1.2, -1.2, -1.2])
    # the locked bodies sit where the user's own model puts them at its keyframe (MuJoCo's kinematics)
    m0 = mujoco.MjModel.from_xml_path(str(path))
    d0 = mujoco.MjData(m0)
    mujoco.mj_resetDataKeyframe(m0, d0, 0)
    mujoco.mj_forward(m0, d0)
    plant.reset(plant.home_y, np.zeros(3))
    for body in ("l1", "l2", "l3"):
        got = plant.data.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"f1/{body}")]
        want = d0.xpos[mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_BODY, body)]
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_servo_refusal_on_request_says_how_to_fix_it(tmp_path):
    with pytest.raises(ModelError, match="position/velocity servo.*--set scene.servo=replace"):
        Plant(cfg_for(servo_arm(tmp_path), "j2", **{"scene.servo": "refuse"}), np.random.default_rng(0))


def test_held_servos_are_commanded_to_the_keyframe_and_keep_it(tmp_path):
    plant = Plant(cfg_for(servo_arm(tmp_path), "j2", **{"scene.others": "hold"}), np.random.default_rng(0))
    m = plant.model
    assert m.nq == 9 and m.nu == 9 and m.nkey > 0  # nothing removed: the keyframes still compile
    act = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"f1/{n}") for n in ("a1", "a3")}
    assert plant.ctrl_home[act["a1"]] == 0.3 and plant.ctrl_home[act["a3"]] == 0.4
    plant.reset(plant.home_y, np.zeros(3))
    plant.command(np.zeros(3))
    for k in range(100):  # 1 s with the follower's motor off: the servos hold j1, j3 near the keyframe
        plant.step_period(k * 0.01)
    q = plant.data.qpos
    j1 = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "f1/j1")]
    assert abs(q[j1] - 0.3) < 0.1  # gravity (≈ 6 N·m) against kp = 200 N·m/rad: a few centiradians of sag


def test_servo_robot_tracks_around_its_keyframe(tmp_path):
    res = run(cfg_for(servo_arm(tmp_path), "j2", **{"sim.duration": 6.0}))
    s = res.summary
    assert res.status == "ok" and s["reference"]["offset"] == -1.2 and s["reference"]["amplitude"] > 0.05
    assert all(f["tracked"] is True for f in s["followers"]), s["tracking"]


def test_qpos0_outside_the_range_moves_the_home_inside(tmp_path):
    # no keyframe: j2's qpos0 = 0 is outside [-2.5, -0.1]; home = -0.1 - min(¼ · 2.4, 0.5) = -0.6
    res = run(cfg_for(servo_arm(tmp_path, keyframe=""), "j2", **{"sim.duration": 3.0}))
    ref = res.summary["reference"]
    assert ref["offset"] == pytest.approx(-0.6) and 0.0 < ref["amplitude"] <= 0.25 * 0.5


@pytest.mark.parametrize(
    "overrides,match",
    [
        (
            {"leader.offset": -0.2, "leader.amplitude": 0.2},
            r"spans -0\.4 … .* rad \(offset -0\.2, amplitude 0\.2\) but the joint.s range is \[-2\.5, -0\.1\] rad",
        ),
        ({"leader.amplitude": 0.0}, "amplitude is 0 .* set leader.amplitude to a number > 0"),
    ],
)
def test_a_reference_or_start_outside_the_range_is_refused_before_the_run(tmp_path, overrides, match):
    with pytest.raises(ConfigError, match=match):
        run(cfg_for(servo_arm(tmp_path), "j2", **overrides))


def test_a_start_outside_the_range_is_moved_inside_with_a_note(tmp_path):
    # home −1.2 + θ0 1.2 = 0 lies outside [−2.5, −0.1]: follower 3 starts 5 % of the width inside, −0.22
    res = run(cfg_for(servo_arm(tmp_path), "j2", **{"scene.theta0": [0.0, -0.1, 1.2], "sim.duration": 0.5}))
    (note,) = [n for n in res.summary["prerun"] if "would start at" in n]
    assert "follower 3 would start at 0 rad (home + scene.theta0 1.2)" in note and "it starts at -0.22" in note
    assert res.trajectory.y[0, 2] == pytest.approx(-0.22, abs=0.02)  # where the first period ended


def test_floating_base_is_fixed_and_the_leg_tracks(tmp_path):
    path = write(tmp_path, "floating", FLOATING)
    res = run(cfg_for(path, "knee", **{"sim.duration": 6.0}))
    s = res.summary
    assert any("floating base (root) is fixed" in w for w in s["prerun"] + s["warnings"]), s["prerun"]
    assert all(f["tracked"] is True for f in s["followers"]), s["tracking"]
    plant = Plant(cfg_for(path, "knee"), np.random.default_rng(0))
    assert plant.model.nq == 3  # the free joint and the locked hip are gone
    floor = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "f1/floor")
    assert plant.model.geom_contype[floor] == 0 and plant.model.geom_conaffinity[floor] == 0  # it hangs


def test_a_free_joint_cannot_be_kept_free_and_the_message_says_so(tmp_path):
    path = write(tmp_path, "floating", FLOATING)
    with pytest.raises(ModelError, match="scene.base = 'free' cannot keep the free joint 'root'.*scene.base=fixed"):
        Plant(cfg_for(path, "knee", **{"scene.base": "free"}), np.random.default_rng(0))


def test_motors_on_other_joints_are_locked_by_default_and_passive_on_request(tmp_path):
    path = write(tmp_path, "floating", FLOATING)
    passive = Plant(cfg_for(path, "knee", **{"scene.others": "passive"}), np.random.default_rng(0))
    assert passive.model.nq == 6 and passive.model.nu == 3  # hip kept, its motor removed
    assert any("other actuators are removed" in n for n in passive.notes)


def test_compile_errors_name_the_users_file_and_line(tmp_path):
    bad = FLOATING.replace('<body name="shin" pos="0 0 -0.4">', '<body name="shin" pos="0 0 -0.4"><freejoint/>')
    path = write(tmp_path, "bad", bad)
    with pytest.raises(ModelError, match=rf"model {path} does not compile: .*line 12"):
        Plant(cfg_for(path, "knee"), np.random.default_rng(0))


def test_one_motor_among_servos_is_found_without_a_joint_name(tmp_path):
    text = SERVO_ARM.replace("KEYFRAME", HOME).replace(
        '<position name="a3" joint="j3" kp="50" kv="5" forcerange="-5 5"/>',
        '<motor name="a3" joint="j3" ctrlrange="-5 5"/>',
    )
    plant = Plant(cfg_for(write(tmp_path, "one_motor", text)), np.random.default_rng(0))
    assert plant.index.joint_names == ("f1/j3", "f2/j3", "f3/j3")


def test_a_joint_whose_holding_takes_half_the_actuator_still_gets_a_usable_amplitude(tmp_path):
    # a horizontal 1 kg link at 0.3 m needs m g l = 2.94 N·m to hold, 45 % of its ±6.5 N·m: the
    # reference's own motion gets half of what holding leaves, not half of the whole limit
    text = (
        '<mujoco><compiler angle="radian" autolimits="true"/><option timestep="0.002"/><worldbody>'
        '<body pos="0 0 1"><joint name="q" axis="0 1 0" damping="0.05"/><geom type="capsule" '
        'fromto="0 0 0 0.6 0 0" size="0.03" mass="1"/></body></worldbody>'
        '<actuator><motor joint="q" ctrlrange="-6.5 6.5"/></actuator></mujoco>'
    )
    res = run(cfg_for(write(tmp_path, "held_out", text), **{"sim.duration": 6.0, "leader.frequency": 4.0}))
    ref = res.summary["reference"]
    # at 4 rad/s the cap A = 0.25 rad needs ≈ 3.4 N·m: over half the limit, under 0.45 + ½ · 0.55 of it
    assert ref["amplitude"] == 0.25 and 0.5 * 6.5 < ref["required_force"][0] <= 0.725 * 6.5, ref
    assert all(f["tracked"] is True for f in res.summary["followers"]), res.summary["tracking"]
