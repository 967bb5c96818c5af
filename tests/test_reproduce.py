"""`etc-mujoco reproduce` and `sweep` end to end on short horizons (one preset, tiny grid)."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from etc_mujoco import cli, experiments
from etc_mujoco.problem import metrics

DURATION = 2.0


@pytest.fixture(scope="module")
def repro(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    rc = cli.main(
        [
            "reproduce",
            "--duration",
            str(DURATION),
            "--presets",
            "tuned",
            "--seed",
            "3",
            "--out",
            str(out),
            "--quiet",
            "--workers",
            "2",
            "--ablation-seeds",
            "2",
        ]
    )
    assert rc == 0
    (d,) = list(out.iterdir())
    return d


def _summaries(d: Path) -> dict[str, dict]:
    out = {}
    for s in (d / "runs").glob("*/summary.json"):
        name = s.parent.name.split("-", 2)[2]  # <date>-<time>-<preset>-<variant>
        out[name] = json.loads(s.read_text())
    return out


def test_report_and_every_figure_exist(repro):
    report = (repro / "report.md").read_text()
    figs = sorted((repro / "figures").glob("*.png"))
    names = {f.name for f in figs}
    for stem in (
        "fig2_tracking",
        "fig3_weights",
        "fig4_control",
        "fig5_intervals",
        "fig5b_interval_hist",
        "fig6_ku",
        "fig7_tracking_opt_vs_nonopt",
        "fig8_errors_opt_vs_nonopt",
        "fig10_identifier",
    ):
        assert f"{stem}_tuned.png" in names
    assert "fig9_tradeoff.png" in names
    for f in figs:
        assert f"figures/{f.name}" in report  # every figure is in the report
    for needed in (
        "Table I",
        "K_u",
        "verdict",
        "Interpretation choices",
        "etc-mujoco reproduce --seed 3",
        "input_gain",
        "f_mode",
        "Versions",
    ):
        assert needed in report
    assert (repro / "table1.csv").exists() and (repro / "ku_series_tuned.csv").exists()


def test_fig6_data_ends_at_the_k_u_of_the_summaries(repro):
    """ku_series_<preset>.csv is what Fig. 6 plots (K_u(t) from the trajectories, cumulative); its
    last row must equal K_u at t = T that results.json computes from the runs' summary integrals."""
    method = json.loads((repro / "results.json").read_text())["families"]["tuned"]["variants"]["method"]
    with open(repro / "ku_series_tuned.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["t"]) == pytest.approx(DURATION - 0.01) and len(rows) == round(DURATION / 0.01)
    last = [float(rows[-1][f"K_u_{i + 1}"]) for i in range(3)]
    assert_allclose(last, method["K"]["K_u"], rtol=1e-5)  # the CSV keeps 6 significant digits
    assert float(rows[-1]["K_u_average"]) == pytest.approx(method["K_mean"]["K_u"], rel=1e-5)
    for term in ("K_trigger", "K_track", "K_control"):
        assert_allclose([float(rows[-1][f"{term}_{i + 1}"]) for i in range(3)], method["K"][term], rtol=1e-5)


def test_all_variants_ran_with_the_same_seed(repro):
    s = _summaries(repro)
    assert set(s) == {f"tuned-{v.name}" for v in experiments.VARIANTS}
    assert {x["seed"] for x in s.values()} == {3}
    assert all(x["status"] == "ok" for x in s.values())


def test_table_one_equals_the_run_summaries(repro):
    results = json.loads((repro / "results.json").read_text())
    rows = results["table_i"]["tuned"]
    method = _summaries(repro)["tuned-method"]
    assert len(rows) == len(method["followers"]) == 3  # one row per follower
    report = (repro / "report.md").read_text()
    n_periods = int(round(DURATION / 0.01))
    for row, f, paper in zip(rows, method["followers"], experiments.PAPER_TABLE_I):
        assert (row["static"], row["dynamic"], row["hybrid"]) == (f["static_events"], f["dynamic_events"], f["events"])
        assert row["continuous"] == f["continuous_count"] == n_periods
        assert row["rate"] == pytest.approx(f["rate"], abs=1e-15)
        assert row["value_rate"] == pytest.approx(f["value_rate"], abs=1e-15)
        assert row["paper_hybrid"] == paper["hybrid"]
        line = (
            f"| Follower {row['follower']} | {f['static_events']} | {f['dynamic_events']} | {f['events']} | "
            f"{f['values_sent']} | {n_periods} | {100 * f['rate']:.2f} % | {100 * f['value_rate']:.2f} % |"
        )
        assert line in report
        # the comparison with the paper (one value per event) is on value savings
        full_row = report[report.index(line) :].split("\n", 1)[0]
        assert full_row.endswith(f"| {100 * (f['value_rate'] - paper['rate']):+.2f} pp |")


def test_k_terms_equal_those_from_the_summaries(repro):
    results = json.loads((repro / "results.json").read_text())
    k = results["families"]["tuned"]["variants"]["method"]["K"]
    s = _summaries(repro)
    m, c = s["tuned-method"]["followers"], s["tuned-continuous"]["followers"]
    ref = metrics.k_terms(
        events=[f["events"] for f in m],
        continuous=[f["continuous_count"] for f in m],
        int_e2=[f["int_e2"] for f in m],
        int_e2_continuous=[f["int_e2"] for f in c],
        int_u2=[f["int_u2"] for f in m],
        int_u2_continuous=[f["int_u2"] for f in c],
        alpha=0.3,
        beta=0.6,
        gamma=0.1,
    )
    for key in ("K_trigger", "K_track", "K_control", "K_u"):
        assert_allclose(k[key], ref[key], rtol=1e-12)
    # K_u(t) CSV: the last row equals the totals
    data = np.genfromtxt(repro / "ku_series_tuned.csv", delimiter=",", names=True)
    assert_allclose([data["K_u_1"][-1], data["K_u_2"][-1], data["K_u_3"][-1]], k["K_u"], rtol=1e-5)
    assert data["t"][-1] == pytest.approx(DURATION - 0.01)


def test_verdicts_are_plain(repro):
    results = json.loads((repro / "results.json").read_text())
    for v in results["verdicts"]["tuned"]:
        assert v["verdict"] in ("reproduced", "not reproduced", "partly", "not judged")


def test_results_json_has_the_ablation(repro):
    """results.json["ablation"]: one entry per variant × scenario, per-follower lists (the numbers are
    checked against single runs in tests/test_learning.py); report.md has the section."""
    res = json.loads((repro / "results.json").read_text())
    entries = res["ablation"]
    names = {"full", "identifier-only", "actor-critic-only", "no-learning"}
    assert names <= {e["variant"] for e in entries}
    from etc_mujoco.experiments import ablation as A

    study = {v.name for v in A.STUDY_VARIANTS} | {v.name for v in A.PRESET_VARIANTS}
    assert {e["variant"] for e in entries} == names | study
    assert len(entries) == 2 * (4 + len(A.STUDY_VARIANTS)) + 2 * len(A.PRESET_VARIANTS)
    assert all(e["seeds"] == 2 for e in entries)
    for e in entries:
        assert {"variant", "scenario", "rms_error_after", "events", "rate", "values_sent", "h_explained"} <= set(e)
        assert len(e["events"]) == len(e["rate"]) == len(e["rms_error_after"]) == len(e["h_explained"]["step_2"]) == 3
    text = (repro / "report.md").read_text()
    assert "## Does the learning matter?" in text
    assert "**Does the learning matter?** " + A.answer(entries) in text  # the sentence of its own numbers


def test_sweep_tiny_grid_writes_csv(tmp_path, capsys):
    rc = cli.main(
        [
            "sweep",
            "--duration",
            "3",
            "--replace-grid",
            "--grid",
            "lam=[5.2, 15.0]",
            "--grid",
            "controller.zeta=[15.0]",
            "--out",
            str(tmp_path),
            "--quiet",
            "--workers",
            "2",
        ]
    )
    assert rc == 0
    (d,) = list(tmp_path.iterdir())
    with open(d / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    grid = [r for r in rows if r["kind"] == "grid"]
    assert len(grid) == 2 and len(rows) == 3  # + the paper preset as published
    assert {float(r["controller.lam"]) for r in grid} == {5.2, 15.0}
    assert all(r["status"] == "ok" for r in rows)
    assert any(r["pareto"] == "True" for r in grid)
    assert (d / "pareto.png").stat().st_size > 5000
    assert "Pareto front" in capsys.readouterr().out


def test_parse_grid():
    g = experiments.parse_grid(["lam=[1, 2]", "controller.zeta=3.0"])
    assert g["controller.lam"] == [1, 2] and g["controller.zeta"] == [3.0]
    assert set(experiments.DEFAULT_GRID) <= set(g)
    assert list(experiments.parse_grid(["rho=[0.1]"], replace=True)) == ["controller.rho"]
    n = int(np.prod([len(v) for v in experiments.DEFAULT_GRID.values()]))
    assert n <= 200
    with pytest.raises(Exception):
        experiments.parse_grid(["lam"])


def test_beyond_the_paper_section(repro):
    """The report's "Beyond the paper" section: the dominant preset's Table I equals its own run's counts."""
    report = (repro / "report.md").read_text()
    path = repro / "beyond.json"
    if not (Path(experiments.__file__).parent.parent.parent / "controllers" / "dominant.toml").exists():
        assert "## Beyond the paper" not in report and not path.exists()
        return
    assert "## Beyond the paper" in report
    b = json.loads(path.read_text())
    d = b["dominant"]
    assert [s + y for s, y in zip(d["static"], d["dynamic"])] == d["events"]
    assert all(c == DURATION / 0.01 for c in d["continuous"])
    for i, (e, c) in enumerate(zip(d["events"], d["continuous"])):
        v = d["values"][i]
        assert (
            f"| Follower {i + 1} | {d['static'][i]} | {d['dynamic'][i]} | {e} | {v} | {c} | "
            f"{100 * (c - e) / c:.2f} % | {100 * (c - v) / c:.2f} %" in report
        )
    assert b["band"] is not None and len(b["band"]["mean"]) == 3


def _report_table(report: str, heading: str) -> list[list[str]]:
    """The cells of the first table after ``heading`` (its header row first)."""
    lines = report[report.index(heading) :].splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| "))
    rows = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        if not ln.startswith("|---"):
            rows.append([c.strip().replace("\\|", "|") for c in ln.strip("|").split(" | ")])
    return rows


def test_report_tables_show_the_numbers_of_results_json(repro):
    """Each per-follower table of report.md holds, in the column its header names, the number
    results.json has for that variant and follower (nothing shifted, swapped or dropped)."""
    from etc_mujoco.experiments.formatting import fmt, pct

    report = (repro / "report.md").read_text()
    variants = json.loads((repro / "results.json").read_text())["families"]["tuned"]["variants"]
    k_u = _report_table(report, "## K_u: benchmark-normalised index")
    head, rows = k_u[0], {(r[0], r[1]): r for r in k_u[1:]}
    tracking = _report_table(report, "## Tracking (enter-and-stay band")
    t_head, t_rows = tracking[0], {(r[0], r[1]): r for r in tracking[1:]}
    events = _report_table(report, "## Inter-event times and ETC savings")
    e_head, e_rows = events[0], {(r[0], r[1]): r for r in events[1:]}
    assert len(t_rows) == len(e_rows) == 3 * len(variants)  # every variant × follower
    for name, v in variants.items():
        for i, f in enumerate(v["followers"]):
            key = (name, f"F{i + 1}")
            if "K" in v:
                row = rows[key]
                for term in ("K_trigger", "K_track", "K_control"):
                    assert row[head.index(term)] == fmt(v["K"][term][i]), (key, term)
                assert row[head.index("K_u (t = T)")] == f"**{fmt(v['K']['K_u'][i])}**"
            row = t_rows[key]  # (a 2-s run has nothing after the 2-s transient: those cells are "–")
            assert row[t_head.index("RMS e, 0–2 s")] == fmt(f["rms_transient"]) != "–", key
            assert row[t_head.index("max |torque| [N·m]")] == fmt(f["max_abs_torque"], 1) != "–", key
            assert row[t_head.index("RMS e after 2 s")] == fmt(f["rms_error_after"]), key
            row = e_rows[key]
            assert row[e_head.index("events")] == str(f["hybrid"]) and row[e_head.index("static")] == str(f["static"])
            assert row[e_head.index("savings (rate)")] == pct(f["rate"]) != "–", key
            assert row[e_head.index("mean Δt [s]")] == fmt(f["inter_event_mean"]), key
        if "K" in v:
            assert rows[(name, "average")][head.index("K_u (t = T)")] == f"**{fmt(v['K_mean']['K_u'])}**"
