"""etc-mujoco tune: constraints from the paper's conditions, fronts, reproducibility and resuming (tiny studies)."""

from __future__ import annotations

import csv

import pytest

from etc_mujoco import config as C
from etc_mujoco.cli import main
from etc_mujoco.experiments.tune.study import constraint_margins, front


def test_constraint_margins_follow_the_paper_conditions():
    base = C.load(preset="tuned")
    m = constraint_margins(base)
    assert max(m) <= 0  # tuned satisfies every condition
    paper = C.load(preset="paper")
    m = constraint_margins(paper)  # φ_c = 15 > φ_u = 13 and ϱ̄ = 3 < 3.2/0.72
    assert m[0] == pytest.approx(2.0 + 1e-9) and m[3] == pytest.approx(3.2 / 0.72 - 3.0 + 1e-9)
    dyn = base.with_overrides(
        {"controller.trigger": "dynamic", "controller.dyn_theta": [0.02, 0.005, 0.02], "controller.dyn_beta": 0.0 + 1.0}
    )
    assert constraint_margins(dyn)[4] == pytest.approx(0.01 - 0.005 * 2.718281828459045**-0.01)


def test_front_keeps_only_non_dominated_feasible_rows():
    paper = [86.53, 81.20, 79.80]
    row = lambda t, s, e, feas=True: {
        "variant": "dynamic/zero",  # one value per event: value savings = event savings
        "trial": t,
        "status": "ok",
        "feasible": feas,
        **{f"savings_{i + 1}": s[i] for i in range(3)},
        **{f"rms_{i + 1}": e[i] for i in range(3)},
    }
    rows = [
        row(0, (90, 85, 82), (0.03, 0.04, 0.045)),  # margin +2.2, worst RMS 0.045: dominates Table I
        row(1, (88, 82, 80), (0.03, 0.05, 0.06)),  # dominated by 0
        row(2, (95, 95, 95), (0.1, 0.2, 0.3)),  # more savings, worse RMS: on the front
        row(3, (99, 99, 99), (0.01, 0.01, 0.01), feas=False),
    ]  # infeasible: never on the front
    f = front(rows, paper)
    assert [r["trial"] for r in f] == [0, 2]
    assert f[0]["dominates_table_i"] and not f[1]["dominates_table_i"]
    assert f[0]["worst_margin"] == pytest.approx(82 - 79.80)


def _trials(path):
    with open(path / "trials.csv") as fh:
        return [{k: v for k, v in r.items()} for r in csv.DictReader(fh)]


def test_tune_is_reproducible_and_resumes(tmp_path, capsys):
    args = [
        "tune",
        "--duration",
        "1",
        "--variants",
        "dynamic/first-order",
        "--batch",
        "2",
        "--workers",
        "1",
        "--no-plot",
        "--quiet",
        "--seed",
        "3",
    ]
    assert main([*args, "--trials", "2", "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--trials", "2", "--out", str(tmp_path / "b")]) == 0
    a, b = _trials(tmp_path / "a"), _trials(tmp_path / "b")
    assert len(a) == 2 and a == b  # same seed: same trials, same results
    assert main([*args, "--trials", "3", "--out", str(tmp_path / "a")]) == 0  # resumes: one more trial
    a2 = _trials(tmp_path / "a")
    assert len(a2) == 3 and a2[:2] == a
    assert (tmp_path / "a" / "front_dynamic-first-order.csv").exists()
    assert "dynamic/first-order" in capsys.readouterr().out


def test_tune_refuses_bad_input_before_writing(tmp_path, capsys):
    assert main(["tune", "--variants", "bogus/zero", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "unknown variant 'bogus/zero'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
