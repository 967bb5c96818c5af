"""Hostile cases (issue 16): what an adversarial pass found that the promises of
docs/failure-modes.md did not cover. Each case runs the real ``python -m etc_mujoco`` in a
subprocess; docs/failure-modes.md lists them under "Hostile cases".

Cheap refusals are one parametrized test (each a sub-second process that exits before MuJoCo
builds anything); the cases that need a running loop use 0.1–0.3 s simulations.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from subprocess_cli import child_default_sigint, etc

from etc_mujoco import config as C, sim
from tests.conftest import StubController

ARM = C.MODELS_DIR / "arm.xml"


def popen(*args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=child_default_sigint,
        **kw,
    )


def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if not ln.startswith("import time:")]
    assert len(lines) == 1, stderr[-3000:]
    assert "Traceback" not in stderr
    return lines[0]


def periods_in(mcap: Path) -> list[int]:
    """log_time [ns] of every /leader message (one per recorded control period), in file order."""
    with open(mcap, "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary() is not None, f"{mcap} is not finished"
        return [m.log_time for _, _, m in reader.iter_messages(topics=["/leader"], log_time_order=False)]


class StderrWatch:
    """Reads a child's stderr in a thread (a full pipe would block the child) and signals when a
    line matches ``pattern``; ``text()`` is everything read, once the child has ended."""

    def __init__(self, proc: subprocess.Popen, pattern: str) -> None:
        self.lines: list[str] = []
        self.seen = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(proc, re.compile(pattern)), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen, pattern: re.Pattern) -> None:
        for line in proc.stderr:
            self.lines.append(line)
            if pattern.search(line.rstrip()):
                self.seen.set()
        self.seen.set()  # EOF: the caller checks whether the child is still alive

    def text(self) -> str:
        self._thread.join(timeout=30)
        return "".join(self.lines)


def wait_for(predicate, proc: subprocess.Popen, what: str, limit: float = 90) -> None:
    deadline = time.monotonic() + limit
    while not predicate():
        assert proc.poll() is None, (what, proc.communicate())
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


# --------------------------------------------------------------------------------------------
# Refused up front: exit 2, one line naming the key or variable, nothing written
# --------------------------------------------------------------------------------------------

CUSTOM = ["--set", "graph.kind=custom", "--set", "graph.adjacency=[[0,0,0],[1,0,0],[1,0,0]]"]
LONG = "a" * 300
DEEP_ARRAY = "[" * 5000 + "]" * 5000
DEEP_TABLE = "{a=" * 3000 + "1" + "}" * 3000

#: (case id, arguments, environment overrides, text the one line must contain). ``{dir}`` in an
#: argument is the test's scratch folder, where FILES have been written.
REFUSED = [
    (
        "1 pinning 1e160",
        [*CUSTOM, "--set", "graph.pinning=[1e160,0,0]"],
        {},
        "graph.pinning[0] = 1e+160 is out of range",
    ),
    ("1 graph file weight 1e154", ["--graph", "file:{dir}/big.toml"], {}, "adjacency[1][0] = 1e+154 is out of range"),
    ("5 physics-dt 1e-9", ["--physics-dt", "1e-9"], {}, "physics steps x followers"),
    ("5 physics-dt 1e-11", ["--physics-dt", "1e-11"], {}, "GiB of memory"),
    ("5 followers 100000", ["--followers", "100000", "--graph", "chain"], {}, "GiB of memory"),
    (
        "7 leader.time_scale 1e300",
        ["--set", "leader.time_scale=1e300"],
        {},
        "leader.time_scale = 1e+300 is out of range",
    ),
    (
        "7 controller.rbf_width 1e300",
        ["--set", "controller.rbf_width=1e300"],
        {},
        "controller.rbf_width = 1e+300 is out of range",
    ),
    ("7 controller name 300 chars", ["--controller", LONG], {}, "unknown controller preset 'aaaa"),
    (
        "7 controller.preset 300 chars in a config",
        ["--config", "{dir}/longpreset.toml"],
        {},
        "unknown controller preset 'aaaa",
    ),
    ("7 reference name 300 chars", ["--reference", LONG], {}, "unknown reference preset 'aaaa"),
    ("7 model path 300 chars", ["--model", LONG + ".xml"], {}, "model file not found"),
    ("7 config 5000-deep arrays", ["--config", "{dir}/deep_array.toml"], {}, "5000 levels deep"),
    ("7 config 3000-deep inline tables", ["--config", "{dir}/deep_table.toml"], {}, "3000 levels deep"),
    (
        "7 --set 5000-deep arrays",
        ["--set", "scene.theta0=" + DEEP_ARRAY],
        {},
        "--set scene.theta0: the value is nested 5000",
    ),
    (
        "7 --set 3000-deep inline tables",
        ["--set", "scene.theta0=" + DEEP_TABLE],
        {},
        "--set scene.theta0: the value is nested 3000",
    ),
    ("7 MUJOCO_GL=nonsense", [], {"MUJOCO_GL": "nonsense"}, "MUJOCO_GL = 'nonsense'"),
    ("7 PYOPENGL_PLATFORM=nonsense", [], {"PYOPENGL_PLATFORM": "nonsense"}, "PYOPENGL_PLATFORM = 'nonsense'"),
    ("8 --seed 300 digits", ["--seed", "9" * 300], {}, "sim.seed must be in 0 .. 2**64 - 1"),
    ("8 --set smuggling a table", ["--set", "sim.seed=1\n[bogus]\nx=1"], {}, "--set sim.seed: the value must be one"),
    ("8 graph file unknown key", ["--graph", "file:{dir}/unknown_key.toml"], {}, "unknown key 'bogus'"),
    (
        "8 graph file boolean weight",
        ["--graph", "file:{dir}/bool_weight.toml"],
        {},
        "adjacency[1][0] must be a number, got True",
    ),
    ("8 MJCF timestep nan", ["--model", "{dir}/nan.xml"], {}, "<option timestep> = nan must be a finite number > 0"),
    (
        "8 MJCF timestep negative",
        ["--model", "{dir}/neg.xml"],
        {},
        "<option timestep> = -0.002 must be a finite number > 0",
    ),
]

GRAPH_ROWS = "adjacency = [[0.0, 0, 0], [{w}, 0, 0], [1.0, 0, 0]]\npinning = [1.0, 0, 0]\n"
FILES = {
    "big.toml": GRAPH_ROWS.format(w="1e154"),
    "unknown_key.toml": GRAPH_ROWS.format(w="1.0") + "bogus = 1\n",
    "bool_weight.toml": GRAPH_ROWS.format(w="true"),
    "longpreset.toml": f'[controller]\npreset = "{LONG}"\n',
    "deep_array.toml": f"[scene]\ntheta0 = {DEEP_ARRAY}\n",
    "deep_table.toml": f"[scene]\ntheta0 = {DEEP_TABLE}\n",
}


def _write_files(d: Path) -> None:
    for name, text in FILES.items():
        (d / name).write_text(text)
    arm = ARM.read_text()
    assert arm.count('timestep="0.002"') == 1
    (d / "nan.xml").write_text(arm.replace('timestep="0.002"', 'timestep="nan"'))
    (d / "neg.xml").write_text(arm.replace('timestep="0.002"', 'timestep="-0.002"'))


@pytest.mark.parametrize("case,args,env,needle", REFUSED, ids=[c[0] for c in REFUSED])
def test_hostile_input_is_refused_with_one_line_and_nothing_written(tmp_path, case, args, env, needle):
    _write_files(tmp_path)
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    argv = [a.replace("{dir}", str(tmp_path)) for a in args]
    before = set(tmp_path.rglob("*"))
    duration = [] if case.startswith("5 ") else ["--duration", "0.2"]  # case 5: the full 15 s
    r = etc("run", "--out", str(out), *duration, "--no-rerun", *argv, cwd=cwd, env={**os.environ, **env}, timeout=60)
    assert r.returncode == 2, r.stderr[-3000:]
    line = one_line(r.stderr)
    assert line.startswith("etc-mujoco: error: ") and needle in line, line
    assert len(line) < 600, "the message must stay readable"
    assert not out.exists(), "a refused input must not create the --out folder"
    assert set(tmp_path.rglob("*")) == before, "nothing may be written anywhere"


def test_force_lifts_the_work_limits():
    """Case 5, in process: --force (``force=True``) skips both limits; without it they refuse."""
    for overrides in (
        {"sim.physics_dt": 1e-9},
        {"scene.n_followers": 100000, "graph.kind": "chain", "scene.theta0": [0.0]},
    ):
        cfg = C.load(overrides=overrides)
        with pytest.raises(C.ConfigError, match="pass --force"):
            C.check_work(cfg)
        est = C.check_work(cfg, force=True)
        assert est["memory"] >= cfg.sim.n_steps * cfg.scene.n_followers * C.BYTES_PER_PERIOD_FOLLOWER
    assert C.work_estimate(C.load(overrides={"sim.physics_dt": 1e-9}))["follower_steps"] == pytest.approx(4.5e10)


def test_one_sigterm_stops_a_long_control_period_at_once(tmp_path):
    """Case 5: --physics-dt 1e-8 gives 10⁶ physics steps per control period (seconds each). One
    SIGTERM inside the first period ends the run there, not at the period's end: exit 130,
    finished files, t_reached 0 and no period recorded (waiting for the period boundary would
    have recorded period 0 and said t = 0.0100 s)."""
    out = tmp_path / "out"
    proc = popen(
        "-m",
        "etc_mujoco",
        "run",
        "--physics-dt",
        "1e-8",
        "--duration",
        "0.02",
        "--no-rerun",
        "--out",
        str(out),
        "--quiet",
    )
    try:
        wait_for(lambda: bool(list(out.glob("*/config.toml"))), proc, "the run directory")
        time.sleep(0.3)  # inside the first control period
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr
    assert "interrupted at t = 0.0000 s (SIGTERM)" in one_line(stderr)
    run_dir = Path(stdout.strip())
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["t_reached"] == 0.0
    assert periods_in(run_dir / "run.mcap") == []


def test_sigterm_during_scene_composition_exits_130_at_once(tmp_path):
    """Case 5: composing 2000 followers takes many seconds; SIGTERM during it ends the process at
    once with one line, before any run directory exists."""
    out = tmp_path / "out"
    proc = popen(
        "-X",
        "importtime",
        "-m",
        "etc_mujoco",
        "run",
        "--followers",
        "2000",
        "--graph",
        "chain",
        "--duration",
        "0.01",
        "--no-rerun",
        "--out",
        str(out),
    )
    watch = StderrWatch(proc, r"\|\s+etc_mujoco\.cli$")  # -X importtime: the CLI is imported
    try:
        watch.seen.wait(60)
        assert proc.poll() is None, "the process ended before the command started"
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
        stderr = watch.text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr[-2000:]
    assert one_line(stderr) == "etc-mujoco: interrupted"
    assert not out.exists()


def test_interrupt_raised_inside_pyrun_string_still_exits_130(tmp_path):
    """CPython marks a KeyboardInterrupt raised inside ``PyRun_String`` (MuJoCo's ``_callbacks``
    import runs Python that way) as unhandled even when it is caught later, and ``python -m`` then
    ends the process with SIGINT (status -2) instead of the 130 returned. Deterministic reproduction
    of the race a signal during start-up hits: the command raises it through ``PyRun_SimpleString``.
    Run as ``-m`` like ``python -m etc_mujoco`` (a ``-c`` script exits through another path)."""
    (tmp_path / "interrupted_entry.py").write_text(
        "import ctypes\n"
        "import etc_mujoco.__main__ as entry_module, etc_mujoco.cli as cli\n"
        "def interrupted(argv=None):\n"
        "    ctypes.pythonapi.PyRun_SimpleString(b'raise KeyboardInterrupt')\n"
        "    raise KeyboardInterrupt\n"
        "cli.main = interrupted\n"
        "raise SystemExit(entry_module.entry())\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(
        [sys.executable, "-m", "interrupted_entry"], capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1] == "etc-mujoco: interrupted"


def test_sigint_during_start_up_exits_130_with_one_line(tmp_path):
    """Case 6: Ctrl-C while Python imports numpy/mujoco/dm_control (found with -X importtime:
    the signal is sent as soon as numpy has been imported, so it lands in the imports after it)."""
    out = tmp_path / "out"
    proc = popen("-X", "importtime", "-m", "etc_mujoco", "run", "--duration", "0.1", "--out", str(out))
    watch = StderrWatch(proc, r"\|\s+numpy$")
    try:
        watch.seen.wait(60)
        assert proc.poll() is None, "the process ended before numpy was imported"
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        stderr = watch.text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr[-2000:]
    assert one_line(stderr) == "etc-mujoco: interrupted"
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# Divergence inside the controller (case 1)
# --------------------------------------------------------------------------------------------


def _nan_kappa(t, n):
    """κ and one weight turn NaN at t ≥ 0.05 s while the held torque stays finite (what a NaN κ does
    to the real trigger: it never fires again)."""
    bad = np.where(np.arange(n) == 2, math.nan if t >= 0.05 else 0.0, 0.0)
    return {"kappa": bad, "weights": {"W_h_1": bad}}


def test_non_finite_controller_state_is_a_divergence():
    """Case 1: the loop checks z, u*, κ, u_f and the weights, not only the torque."""
    cfg = C.load(overrides={"sim.duration": 0.3, "disturbance.noise": False})
    result = sim.simulate(
        cfg, controller=StubController(lambda t, y: 0.0, events=False, weight_names=("W_h_1",), overrides=_nan_kappa)
    )
    assert result.status == "diverged", result.summary
    d = result.summary["divergence"]
    assert (d["follower"], d["quantity"], d["t"]) == (3, "kappa", 0.05)
    assert result.trajectory.length == 5  # the periods before t = 0.05 s


# --------------------------------------------------------------------------------------------
# Output streams (case 4) and small promises (case 8)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "env",
    [{"PYTHONIOENCODING": "ascii"}, {"LANG": "C", "LC_ALL": "C", "PYTHONUTF8": "0"}],
    ids=["PYTHONIOENCODING=ascii", "LANG=C"],
)
def test_a_stream_that_cannot_encode_gets_ascii(tmp_path, env):
    r = subprocess.run(
        [sys.executable, "-m", "etc_mujoco", "run", "--duration", "0.1", "--no-rerun", "--out", str(tmp_path / "out")],
        capture_output=True,
        env={**os.environ, **env},
        timeout=60,
    )
    assert r.returncode == 0, r.stderr.decode(errors="replace")
    text = r.stdout.decode("ascii")  # strictly ASCII
    assert "status: ok" in text and "max|tau|" in text and "N*m" in text
    assert json.loads(next((tmp_path / "out").glob("*/summary.json")).read_text())["status"] == "ok"


@pytest.mark.parametrize("quiet", [False, True], ids=["table", "quiet"])
def test_stdout_to_dev_full_does_not_turn_a_finished_run_into_a_crash(tmp_path, quiet):
    with open("/dev/full", "w") as full:
        r = etc(
            "run",
            "--duration",
            "0.1",
            "--no-rerun",
            "--out",
            str(tmp_path / "out"),
            *(["--quiet"] if quiet else []),
            stdout=full,
        )
    assert r.returncode == 0, r.stderr
    line = one_line(r.stderr)
    assert "cannot write to stdout" in line and "No space left on device" in line
    run_dir = next((tmp_path / "out").iterdir())
    assert str(run_dir) in line
    assert json.loads((run_dir / "summary.json").read_text())["status"] == "ok"


def test_debug_keeps_exit_2_and_shows_the_traceback(tmp_path):
    r = etc("--debug", "run", "--out", str(tmp_path / "out"), "--set", "sim.duration=-1")
    assert r.returncode == 2, r.stderr
    assert "Traceback" in r.stderr and "sim.duration must be > 0, got -1.0" in r.stderr
    assert not (tmp_path / "out").exists()


def test_empty_out_is_an_error(tmp_path):
    r = etc("run", "--out", "", "--duration", "0.1", "--no-rerun", cwd=tmp_path)
    assert r.returncode == 2 and "--out" in one_line(r.stderr), r.stderr
    assert list(tmp_path.iterdir()) == [], "nothing may be written into the working directory"


# --------------------------------------------------------------------------------------------
# Two quick Ctrl-Cs (case 2)
# --------------------------------------------------------------------------------------------


def test_two_quick_ctrl_c_leave_a_summary_that_matches_the_recording(tmp_path):
    out = tmp_path / "out"
    proc = popen("-m", "etc_mujoco", "run", "--duration", "300", "--out", str(out), "--quiet")
    try:
        wait_for(lambda: any(p.stat().st_size > 64_000 for p in out.glob("*/run.mcap")), proc, "run.mcap to grow")
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr
    assert "interrupted at t = " in one_line(stderr)
    run_dir = next(out.iterdir())
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "interrupted" and "before the loop started" not in s["error"]
    times = periods_in(run_dir / "run.mcap")
    assert len(times) > 10
    assert s["t_reached"] == pytest.approx(len(times) * 0.01), "summary and recording disagree"
    assert times[-1] == round((len(times) - 1) * 0.01 * 1e9)


def test_second_signal_after_the_loop_still_gives_a_matching_summary(tmp_path, monkeypatch):
    """Case 2, made deterministic in process: both signals arrive while the summary of a finished
    loop is computed (the window the issue hit: the result is still None). summary.json must say
    how far the recording goes, not "t_reached 0.0, interrupted before the loop started"."""
    from etc_mujoco.sim import loop  # the module whose run_loop calls summarize

    real = loop.summarize

    def summarize_then_two_signals(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # first: only requests a stop
        os.kill(os.getpid(), signal.SIGINT)  # second: raises here, before simulate() returns
        time.sleep(0.5)
        return real(*args, **kwargs)

    monkeypatch.setattr(loop, "summarize", summarize_then_two_signals)
    cfg = C.load(overrides={"sim.duration": 0.3, "record.rerun": False})
    with pytest.raises(KeyboardInterrupt, match=r"interrupted at t = 0\.3000 s \(SIGINT, then another signal"):
        sim.run(cfg, out=tmp_path)
    run_dir = next(tmp_path.iterdir())
    s = json.loads((run_dir / "summary.json").read_text())
    times = periods_in(run_dir / "run.mcap")
    assert s["status"] == "interrupted" and len(times) == 30
    assert s["t_reached"] == pytest.approx(len(times) * cfg.sim.control_dt)


# --------------------------------------------------------------------------------------------
# A full disk (case 3)
# --------------------------------------------------------------------------------------------


@pytest.fixture
def tiny_disk(tmp_path):
    """A 400 kB tmpfs (needs root and mount permission; skipped cleanly without): room for the run
    directory's small files and the first MCAP chunks, full well before a 3 s run ends."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a 200 kB tmpfs here: {r.stderr.strip() or r.returncode}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


@pytest.mark.parametrize("encoder", ["process", "inline"])
def test_full_disk_is_one_line_exit_1_summary_failed_and_partial_files(tiny_disk, encoder):
    from etc_mujoco.recording.mcap_recorder import read_mcap_recovering

    out = tiny_disk / "out"
    r = etc("run", "--duration", "3", "--out", str(out), "--set", f"record.encoder={encoder}")
    assert r.returncode == 1, r.stderr[-3000:]
    line = one_line(r.stderr)
    assert line.startswith("etc-mujoco: error: disk full writing ") and "No space left on device" in line, line
    run_dir = next(out.iterdir())
    s = json.loads((run_dir / "summary.json").read_text())  # the reserve made room for it
    assert s["status"] == "failed" and "No space left on device" in s["error"]
    assert 0 < s["t_reached"] < 3.0, "a full disk ends the run early"
    names = sorted(p.name for p in run_dir.iterdir())
    assert "run.mcap" not in names and "run.rrd" not in names, "nothing half-written may look complete"
    assert sorted(s["incomplete"]) == sorted(n for n in names if n.endswith(".partial")) != []
    if "run.mcap.partial" in names:  # recoverable up to the last chunk written: a contiguous prefix
        leader = [t for topic, t, _ in read_mcap_recovering(run_dir / "run.mcap.partial") if topic == "/leader"]
        assert len(leader) > 5 and leader == [round(k * 0.01 * 1e9) for k in range(len(leader))]
        assert len(leader) * 0.01 <= s["t_reached"] + 1e-9
    assert ".reserve" not in names
