"""Hostile cases, data: what a hangup, an interruption, a full disk or a lack of data must not do to
the results (a summary never claims more than happened). Real ``python -m etc_mujoco`` processes
where the signal or the process limit is the point; in process where a failure is injected.
docs/failure-modes.md lists each case ("Hostile cases, round three")."""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from subprocess_cli import child_default_sigint, etc, kill_group
from test_hostile import popen, wait_for

from etc_mujoco import cli, config as C

RERUN = Path(sys.executable).parent / "rerun"


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr[-3000:]
    return lines[0]


# --------------------------------------------------------------------------------------------
# SIGHUP: the terminal closed or ssh dropped
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("encoder", ["process", "inline"])
def test_sighup_to_the_process_group_is_treated_as_sigterm(tmp_path, encoder):
    """A hangup reaches the whole process group (the recorder process too): the run stops like on
    SIGTERM, with summary.json, a finished run.mcap, run.rrd with its footer and no .reserve."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "etc_mujoco",
            "run",
            "--duration",
            "600",
            "--force",
            "--out",
            str(out),
            "--quiet",
            "--set",
            f"record.encoder={encoder}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        wait_for(lambda: any(p.stat().st_size > 64_000 for p in out.glob("*/run.mcap")), proc, "run.mcap to grow")
        os.killpg(proc.pid, signal.SIGHUP)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    assert proc.returncode == 130, stderr[-3000:]
    assert "interrupted at t = " in one_line(stderr) and "SIGHUP" in stderr
    run_dir = Path(stdout.strip())
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "interrupted" and "SIGHUP" in s["error"] and 0 < s["t_reached"] < 600
    with open(run_dir / "run.mcap", "rb") as fh:
        assert make_reader(fh).get_summary() is not None, "run.mcap is not finished"
    assert subprocess.run([str(RERUN), "rrd", "verify", str(run_dir / "run.rrd")], capture_output=True).returncode == 0
    assert not (run_dir / ".reserve").exists()


# --------------------------------------------------------------------------------------------
# Refused up front: exit 2, one line, nothing written
# --------------------------------------------------------------------------------------------

REFUSED = [
    (
        "pinning with a chain",
        ["run", "--graph", "chain", "--set", "graph.pinning=[1,1,1]"],
        "graph.pinning is only read with graph.kind = 'custom'",
    ),
    (
        "adjacency with the paper's graph",
        ["run", "--set", "graph.adjacency=[[0,0,0],[1,0,0],[1,0,0]]"],
        "graph.adjacency is only read with graph.kind = 'custom'",
    ),
    (
        "a graph file with a star",
        ["run", "--graph", "star", "--set", "graph.file='g.toml'"],
        "graph.file is only read with graph.kind = 'file'",
    ),
    (
        "a sweep point beyond an hour",
        ["sweep", "--grid", "sim.duration=[10,3700]", "--replace-grid", "--no-reference", "--no-plot"],
        "grid point {'sim.duration': 3700}: sim.duration = 3700",
    ),
]


@pytest.mark.parametrize("case,args,needle", REFUSED, ids=[c[0] for c in REFUSED])
def test_refused_with_one_line_and_nothing_written(tmp_path, case, args, needle):
    out = tmp_path / "out"
    r = etc(*args, "--out", str(out), *(["--duration", "0.2", "--no-rerun"] if args[0] == "run" else []), cwd=tmp_path)
    assert r.returncode == 2, r.stderr[-3000:]
    line = one_line(r.stderr)
    assert line.startswith("etc-mujoco: error: ") and needle in line, line
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# tune resumed on a study of another scenario
# --------------------------------------------------------------------------------------------

TUNE = ["tune", "--variants", "hybrid/zero", "--trials", "1", "--batch", "1", "--workers", "1", "--no-plot", "--quiet"]


@pytest.mark.parametrize(
    "change,needle",
    [
        (["--duration", "0.4"], "sim.duration 0.3 in the study, 0.4 now"),
        (["--seed", "4"], "sim.seed 3 in the study, 4 now"),
        (["--controller", "paper"], "controller.preset 'tuned' in the study, 'paper' now"),
        (["--eval-seeds", "2"], "--eval-seeds 1 in the study, 2 now"),
    ],
    ids=["duration", "seed", "preset", "eval-seeds"],
)
def test_tune_refuses_to_resume_a_study_of_another_scenario(tmp_path, capsys, change, needle):
    out = tmp_path / "study"
    assert cli.main([*TUNE, "--duration", "0.3", "--seed", "3", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    args = [*TUNE, "--duration", "0.3", "--seed", "3", *change, "--out", str(out), "--trials", "2"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err and "use another --out" in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before, "the refused resume changed the study"


# --------------------------------------------------------------------------------------------
# No data: not judged
# --------------------------------------------------------------------------------------------


def test_montecarlo_shorter_than_the_transient_is_not_judged(tmp_path, capsys):
    """1 s against a 2 s transient: no sample to judge, so no "within the bound: 100 %", no growth
    window running backwards, no verdict."""
    assert (
        cli.main(["montecarlo", "--duration", "1", "--seeds", "2", "--workers", "1", "--quiet", "--out", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    assert "100.0 %" not in out and "NOT JUDGED" in out, out
    (d,) = tmp_path.iterdir()
    v = json.loads((d / "summary.json").read_text())["verdict"]
    assert v["verdict"].startswith("NOT JUDGED") and v["within_bound"] is None
    assert v["growth_window"] == [] and v["sup_e2_after"] is None
    assert "NOT JUDGED" in (d / "summary.md").read_text()


def test_montecarlo_growth_window_never_runs_backwards():
    """A horizon that ends just after the transient: the two halves of the growth window follow
    each other in time, or there is none (then no growth is claimed)."""
    from etc_mujoco.montecarlo import run_replicas, statistics

    for duration in (2.02, 2.05, 2.5):
        cfg = C.load(overrides={"sim.duration": duration, "record.mcap": False, "record.rerun": False})
        v = statistics(cfg, run_replicas(cfg, 2), 0.5)["verdict"]
        w = v["growth_window"]
        assert w == [] or w[0] < w[1] < w[2], (duration, w)
        if w == []:
            assert "grows" not in v["verdict"] and "CONSISTENT" not in v["verdict"], v["verdict"]


def _reproduce(reproduce, preset: str, cfg, parent: Path):
    """``reproduce`` of one preset in this process, without the ablation and the Beyond section."""
    from etc_mujoco.runtime.executor import LocalExecutor

    return reproduce(
        {preset: cfg},
        parent=parent,
        command="t",
        progress=False,
        executor=LocalExecutor(1),
        beyond_seeds=None,
        ablation_seeds=0,
    )


def test_reproduce_claims_without_data_are_not_judged(tmp_path):
    """``reproduce --duration 1``: the claims about t ≥ 2 s and t ≥ 5 s have no sample and Table I
    counts are over the paper's 15 s: "not judged", never a verdict; the claims whose data a 1 s
    run has (K terms at t = T, the weights' course) keep their verdicts."""
    from etc_mujoco.experiments import reproduce

    cfg = C.load(preset="paper", overrides={"sim.duration": 1.0, "record.mcap": False, "record.rerun": False})
    res = _reproduce(reproduce, "paper", cfg, tmp_path)
    from etc_mujoco.experiments import verdicts

    got = {v["claim"].split(" (")[0]: v["verdict"] for v in verdicts(res.families["paper"], cfg.metrics.band)}
    for claim, verdict in got.items():
        data = claim.startswith(("K_track", "identifier weights", "actor and critic"))
        assert (verdict != "not judged") == data, (claim, verdict)
    assert "**not judged**" in res.report.read_text()


def test_beyond_without_rms_after_the_transient_is_not_judged():
    """The Beyond section's "beats Table I": a follower whose RMS after the transient is not a
    number (no sample after it) is not judged, never a "no" (or a "yes"); a diverged run is a "no"."""
    from etc_mujoco.experiments.beyond import dominates
    from etc_mujoco.experiments.report.beyond import judged

    assert dominates(90.0, 86.53, float("nan")) is None and judged(None) == "not judged"
    assert dominates(90.0, 86.53, None) is None
    assert dominates(90.0, 86.53, float("nan"), ok=False) is False
    assert dominates(90.0, 86.53, 0.04) is True and dominates(80.0, 86.53, 0.04) is False


# --------------------------------------------------------------------------------------------
# Interrupted, full or crashed many-run commands: the result directory is marked partial
# --------------------------------------------------------------------------------------------


def test_sigterm_in_a_sweep_marks_its_directory_partial_and_names_it(tmp_path):
    out = tmp_path / "out"
    argv = ["sweep", "--grid", "lam=[5.2,15]", "--replace-grid", "--no-reference", "--duration", "300"]
    proc = popen("-m", "etc_mujoco", *argv, "--workers", "1", "--quiet", "--out", str(out), start_new_session=True)
    try:
        wait_for(lambda: bool(list(out.glob("*/grid.json"))), proc, "the sweep directory")
        time.sleep(0.5)  # the first point runs
        os.kill(proc.pid, signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    assert proc.returncode == 130, stderr
    (d,) = out.iterdir()
    assert d.name.endswith(".partial"), d
    assert one_line(stderr) == f"etc-mujoco: interrupted; partial results kept in {d}"


def _inject(monkeypatch, module, name, exc):
    def broken(*args, **kwargs):
        raise exc

    monkeypatch.setattr(module, name, broken)


@pytest.mark.parametrize(
    "exc",
    [KeyboardInterrupt(), OSError(errno.ENOSPC, "No space left on device"), RuntimeError("a bug")],
    ids=["interrupt", "disk full", "crash"],
)
def test_montecarlo_cut_while_writing_leaves_a_partial_directory(tmp_path, monkeypatch, exc):
    from etc_mujoco.montecarlo import figure, montecarlo

    _inject(monkeypatch, figure, "montecarlo_figure", exc)
    cfg = C.load(overrides={"sim.duration": 0.3, "metrics.settle_after": 0.1})
    with pytest.raises(type(exc)) as info:
        montecarlo(cfg, 2, out=tmp_path)
    (d,) = tmp_path.iterdir()
    assert d.name.endswith(".partial") and (d / "followers.csv").exists() and not (d / "summary.json").exists()
    said = str(info.value) + " ".join(getattr(info.value, "__notes__", []))
    assert str(d) in said, said


def test_reproduce_cut_while_writing_leaves_a_partial_directory(tmp_path, monkeypatch):
    import importlib

    reproduce_mod = importlib.import_module("etc_mujoco.experiments.reproduce")

    _inject(monkeypatch, reproduce_mod, "write_report", KeyboardInterrupt())
    cfg = C.load(preset="tuned", overrides={"sim.duration": 1.0, "record.mcap": False, "record.rerun": False})
    with pytest.raises(KeyboardInterrupt, match="partial results kept in"):
        _reproduce(reproduce_mod.reproduce, "tuned", cfg, tmp_path)
    (d,) = tmp_path.iterdir()
    assert d.name.endswith(".partial") and (d / "results.json").exists()


# --------------------------------------------------------------------------------------------
# Out of file descriptors
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("limit", [11, 12, 15])
def test_out_of_file_descriptors_is_one_line_and_a_summary(tmp_path, limit):
    """``ulimit -n`` 11, 12 or 15 with the recorder process: the run cannot start its child (or open
    a file); one line naming the limit, exit 1, and summary.json says failed (the run keeps file
    descriptors in reserve for it, as it keeps disk space). 11 and 15 gave two tracebacks and no
    summary.json before."""

    def low_limit():
        child_default_sigint()
        resource.setrlimit(resource.RLIMIT_NOFILE, (limit, limit))

    out = tmp_path / "out"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "etc_mujoco",
            "run",
            "--duration",
            "0.3",
            "--out",
            str(out),
            "--set",
            "record.encoder=process",
        ],
        capture_output=True,
        text=True,
        preexec_fn=low_limit,
        timeout=120,
    )
    (d,) = out.iterdir()
    s = json.loads((d / "summary.json").read_text())  # always written, whatever the limit
    if r.returncode == 0:  # enough descriptors on this machine: a normal run (11 never is, here)
        assert s["status"] == "ok" and limit > 11, r.stderr[-3000:]
        return
    assert r.returncode == 1, r.stderr[-3000:]
    line = one_line(r.stderr)
    assert f"too many open files (ulimit -n {limit}; raise it)" in line, line
    assert s["status"] == "failed" and "Too many open files" in s["error"]
    assert f"{d / 'summary.json'} says status failed" in line
