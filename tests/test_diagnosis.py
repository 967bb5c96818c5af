"""The closing line names the real cause of not tracking, each cause provoked here.

The order of :func:`etc_mujoco.problem.metrics.likely_cause` is checked on its inputs; the runs
provoke the causes a real robot meets: an actuator the pre-run check already called too weak,
other joints left to move (``scene.others = hold``), an injected disturbance larger than the
reference's force. A reference outside the joint's range never runs (tests/test_real_robots.py).
"""

import pytest
from test_generic import SUITE, generic, run
from test_real_robots import servo_arm

from etc_mujoco.problem import metrics


@pytest.mark.parametrize(
    "args,kind",
    [
        ({"diverged": True, "need_share": 3.0, "saturated_share": 0.9}, "diverged"),
        ({"need_share": 3.0, "saturated_share": 0.9, "control_share": 0.01}, "actuator"),
        ({"need_share": 0.9, "saturated_share": 0.5, "control_share": 0.01}, "saturated"),
        ({"control_share": 0.05, "disturbance_share": 2.0}, "weak"),
        ({"disturbance_share": 2.0, "limit_share": 0.5, "others": True}, "disturbance"),
        ({"limit_share": 0.5, "others": True}, "limit"),
        ({"limit_share": 0.01, "others": True}, "others"),
        ({}, "gains"),
    ],
)
def test_causes_are_checked_in_order(args, kind):
    base = {"saturated_share": 0.0, "disturbance_share": 0.0, "control_share": 1.0, "diverged": False}
    got, _ = metrics.likely_cause(**{**base, **args})
    assert got == kind


def test_a_too_weak_actuator_is_named_not_the_gains():
    # the upright pendulum at 1 rad needs ≈ 4.4 N·m of its ±1 N·m: the pre-run check says so, and so does the end
    res = run(generic(SUITE / "pendulum.xml", **{"leader.amplitude": 1.0, "sim.duration": 3.0}))
    line = res.summary["tracking"]["line"]
    assert "% of the actuator's force limit (the actuator is too weak for it" in line, line
    assert "gains" not in line


def test_other_joints_moving_are_named_and_locking_them_is_the_fix(tmp_path):
    tight = {"sim.duration": 3.0, "metrics.tracked_band": 0.001}
    held = run(generic(servo_arm(tmp_path), "j2", **{**tight, "scene.others": "hold"}))
    assert "other joints of the model move with it" in held.summary["tracking"]["line"]
    assert "--set scene.others=lock" in held.summary["tracking"]["line"]
    locked = run(generic(servo_arm(tmp_path), "j2", **tight))
    assert "the controller's gains or thresholds" in locked.summary["tracking"]["line"]


def test_a_disturbance_larger_than_the_reference_is_named_with_its_fix(tmp_path):
    noisy = {"sim.duration": 3.0, "metrics.tracked_band": 0.001, "disturbance.wiener_intensity": 1.0}
    line = run(generic(servo_arm(tmp_path), "j2", **noisy)).summary["tracking"]["line"]
    assert "the injected disturbance (RMS) is" in line and "--no-noise" in line, line
