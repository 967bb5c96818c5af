"""The paper scene in closed loop, end to end: the published preset and the tuned one.

These are measurements, not targets: the bounds below are the measured values with headroom,
so a regression (divergence, lost events, a broken summary) fails, while the honest gap to the
paper's Table I stays visible in the README and docs/reproduction.md.
"""

import json

import pytest

from etc_mujoco import config, sim


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    cfg = config.load(preset="paper", overrides={"record.mcap": False, "record.rerun": False})
    return sim.run(cfg, out=tmp_path_factory.mktemp("runs"))


def test_paper_preset_completes_and_reports_every_number(paper_run):
    s = json.loads((paper_run.run_dir / "summary.json").read_text())
    assert s["status"] == "ok" and s["t_reached"] == pytest.approx(15.0)
    assert s["continuous_count"] == 1500 and len(s["followers"]) == 3
    for row in s["followers"]:
        for key in (
            "static_events",
            "dynamic_events",
            "events",
            "continuous_count",
            "rate",
            "min_inter_event",
            "rms_error_after",
            "int_e2",
            "int_u2",
            "max_abs_u",
        ):
            assert key in row, key
        assert row["events"] == row["static_events"] + row["dynamic_events"] >= 1
        assert row["continuous_count"] == 1500
    # The published parameters break two of the paper's own conditions; the run says so.
    assert any("phi_c" in w for w in s["warnings"]) and any("rho_bar" in w for w in s["warnings"])


def test_event_times_agree_with_the_trajectory(paper_run):
    """The summary's counts and rate against the per-period trajectory: the periods that fired, and
    the regime (trajectory.mode, 1 = dynamic) each was in."""
    traj = paper_run.trajectory
    for i, row in enumerate(paper_run.summary["followers"]):
        fired = traj.triggered[:, i]
        assert row["event_times"] == pytest.approx(traj.t[fired].tolist())
        assert row["events"] == int(fired.sum())
        assert row["dynamic_events"] == int((fired & (traj.mode[:, i] == 1)).sum())
        assert row["static_events"] == int((fired & (traj.mode[:, i] == 0)).sum())
        assert row["rate"] == pytest.approx(1.0 - fired.mean(), abs=1e-15)  # periods without an event


def test_tuned_preset_tracks():
    """Measured: RMS error after 2 s of 0.028 / 0.053 / 0.054 rad (seed 0); bound 0.1 rad."""
    cfg = config.load(preset="tuned")
    res = sim.simulate(cfg)
    assert res.status == "ok"
    rms = [row["rms_error_after"] for row in res.summary["followers"]]
    assert max(rms) < 0.1, rms
    events = [row["events"] for row in res.summary["followers"]]
    assert all(100 < e < 1500 for e in events), events


def test_rerun_leader_target_matches_the_arm_kinematics(tmp_path):
    """The drawn target arrow for angle y_r equals where MuJoCo puts the arm tip at θ = y_r."""
    import numpy as np
    import rerun as rr

    from etc_mujoco.problem.reference import Reference

    cfg = config.load(overrides={"sim.duration": 0.2, "record.mcap": False})
    res = sim.run(cfg, out=tmp_path)
    vectors = None
    for chunk in rr.chunk.RrdReader(res.run_dir / "run.rrd").stream():
        if chunk.entity_path == "/world/leader_target" and not chunk.is_static:
            vectors = np.array(chunk.to_record_batch().column("Arrows3D:vectors").to_pylist()[0])
            break
    assert vectors is not None and np.all(np.isfinite(vectors))
    y_r = Reference(cfg.leader)(0.0)[0]
    # Independent kinematics: a 1.5 m arm hanging along −z, rotated by y_r about +y.
    expect = np.array([-1.5 * np.sin(y_r), 0.0, -1.5 * np.cos(y_r)])
    np.testing.assert_allclose(vectors, np.tile(expect, (3, 1)), atol=1e-6)  # rerun stores float32


def test_summaries_in_the_recordings_are_strict_json(tmp_path):
    """A short run has NaN metrics (nothing after the 2 s transient): summary.json, the MCAP
    `summary` metadata and the rerun /summary must still be strict JSON (no bare NaN)."""
    import math

    from mcap.reader import make_reader

    def strict(text):
        return json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))

    res = sim.run(config.load(overrides={"sim.duration": 0.5}), out=tmp_path)
    assert math.isnan(res.summary["followers"][0]["rms_error_after"])  # the case that used to leak NaN
    strict((res.run_dir / "summary.json").read_text())
    with open(res.run_dir / "run.mcap", "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert strict(meta["summary"]["json"])["status"] == "ok"
