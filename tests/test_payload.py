"""Payload accounting: values per event from the hold, value savings in every summary, Table I and tune."""

from __future__ import annotations

import numpy as np
import pytest

from etc_mujoco import config as C, sim
from etc_mujoco.config.controller import HOLDS
from etc_mujoco.control.trigger import values_per_event
from etc_mujoco.control.trigger import Trigger, TriggerParams
from etc_mujoco.experiments.report.tables import table_one_md
from etc_mujoco.experiments.tune.outputs import front, value_savings
from etc_mujoco.experiments.tune.study import objective_values
from etc_mujoco.montecarlo import run_replicas, statistics

PAPER = [86.53, 81.20, 79.80]


def test_every_hold_states_its_values_per_event():
    assert {h: values_per_event(h) for h in HOLDS} == {"zero": 1, "first-order": 2}


@pytest.mark.parametrize("hold, per_event", [("zero", 1), ("first-order", 2)])
def test_trigger_summary_counts_values_sent(hold, per_event):
    """A ramp of κ fires every third period; each event sends the hold's values."""
    trig = Trigger(TriggerParams(H_g=1e9, lam=2.5, hold=hold), 2)
    for k in range(30):
        trig.step(k * 0.01, np.array([float(k), -float(k)]), np.zeros(2))
    s = trig.summary()
    events = np.asarray(s["events"])
    assert np.all(events > 1)
    assert s["values_sent"] == (per_event * events).tolist()
    assert s["value_rate"] == pytest.approx((1 - per_event * events / 30).tolist(), abs=1e-15)
    assert s["rate"] == pytest.approx((1 - events / 30).tolist(), abs=1e-15)


def _short(preset: str, **over):
    o = {"sim.duration": 0.5, "record.mcap": False, "record.rerun": False, **over}
    return C.load(None, preset=preset, overrides=o)


def test_run_summary_has_values_sent_and_value_rate_per_follower():
    cfg = _short("tuned", **{"controller.hold": "first-order"})
    rows = sim.simulate(cfg).summary["followers"]
    for r in rows:
        assert r["values_sent"] == 2 * r["events"]
        assert r["value_rate"] == pytest.approx(1 - 2 * r["events"] / r["continuous_count"], abs=1e-15)
    pd = sim.simulate(_short("pd")).summary["followers"]
    assert all(r["values_sent"] == r["continuous_count"] and r["value_rate"] == 0.0 for r in pd)


def test_montecarlo_keeps_value_savings_per_replica():
    cfg = _short("tuned", **{"controller.hold": "first-order", "metrics.settle_after": 0.2})
    st = run_replicas(cfg, 2, workers=1)
    np.testing.assert_allclose(st.value_rate, 1 - 2 * (1 - st.rate), atol=1e-12)
    v = statistics(cfg, st, 0.5)["verdict"]
    assert v["value_rate_per_follower"][0]["mean"] == pytest.approx(float(st.value_rate[:, 0].mean()))


def test_tune_objective_and_front_use_value_savings():
    res = {"status": "ok", "savings": [90.0, 85.0, 84.0], "value_savings": [80.0, 70.0, 68.0], "rms": [0.01] * 3}
    assert objective_values(res, "worst", PAPER) == [pytest.approx(68.0 - 79.80), 0.01]
    assert objective_values(res, "per-follower", PAPER) == [80.0, 70.0, 68.0, 0.01]
    old = {"variant": "dynamic/first-order", "savings_1": 90.0}  # a row written before values were counted
    assert value_savings(old, 0) == pytest.approx(80.0)  # 100 − 2 × (100 − 90)
    row = {"variant": "dynamic/first-order", "trial": 0, "status": "ok", "feasible": True}
    row.update({f"savings_{i + 1}": 90.0 for i in range(3)} | {f"rms_{i + 1}": 0.04 for i in range(3)})
    f = front([row], PAPER)
    assert f[0]["worst_margin"] == pytest.approx(80.0 - 86.53) and not f[0]["dominates_table_i"]


def test_table_one_compares_the_paper_with_value_savings():
    rows = [
        {"follower": 1, "static": 100, "dynamic": 0, "hybrid": 100, "continuous": 1500, "rate": 1400 / 1500}
        | {"values_sent": 200, "value_rate": 1300 / 1500},
    ]
    md = table_one_md({"variants": {"method": {"followers": rows}}})
    assert "93.33 %" in md and "86.67 %" in md  # event and value savings
    assert f"{100 * (1300 / 1500 - 0.8653):+.2f} pp" in md  # the comparison is on values
