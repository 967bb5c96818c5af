"""Reliability: every failure mode is explicit, every file a run writes stays valid (issue 8).

Process-level behaviour (exit codes, signals, files left behind) is tested on real
``python -m etc_mujoco`` subprocesses; the validators are fuzzed with hypothesis. The table of what
a user sees in each case is docs/failure-modes.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from mcap.reader import make_reader
from subprocess_cli import child_default_sigint, etc

from etc_mujoco import config as C, sim
from etc_mujoco.errors import ConfigError, DivergenceError
from etc_mujoco.plant.plant import Plant
from etc_mujoco.problem import graph as G
from etc_mujoco.runtime import interrupts, rundir
from tests.conftest import StubController

RERUN = Path(sys.executable).parent / "rerun"
#: Summary keys that legitimately differ between identical runs.
NONDETERMINISTIC = {"wall_time", "written"}

TINY_MJCF = """<mujoco model="tiny">
  <option timestep="0.001"/>
  <worldbody>
    <body name="link">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" mass="1e-6"/>
    </body>
  </worldbody>
  <actuator><motor name="motor" joint="hinge" gear="1"/></actuator>
</mujoco>
"""


def only_run_dir(out: Path) -> Path:
    dirs = [p for p in out.iterdir() if p.is_dir()]
    assert len(dirs) == 1, dirs
    return dirs[0]


def mcap_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log_time, data) of every message in file order; the file must be *finished*."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None, f"{path} has no summary section: not finished"
        msgs = [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in reader.iter_messages(log_time_order=False)]
        assert summary.statistics.message_count == len(msgs)
    return msgs


def mcap_metadata(path: Path) -> dict[str, dict[str, str]]:
    with open(path, "rb") as fh:
        return {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}


def rrd_verifies(path: Path) -> bool:
    return subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, timeout=60).returncode == 0


def files_under(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


# --------------------------------------------------------------------------------------------
# Exit codes and bad input (rejected before any run directory exists)
# --------------------------------------------------------------------------------------------

BAD_INPUTS = [
    # (args, text the one-line message must contain)
    (["--duration", "abc"], "--duration"),
    (["--set", 'sim.duration="long"'], "sim.duration must be a number, got 'long'"),
    (["--set", "sim.durration=3.0"], "unknown key sim.durration"),
    (["--set", "simm.duration=3.0"], "unknown config section"),
    (["--set", "sim.control_dt=0.0"], "sim.control_dt must be > 0, got 0.0"),
    (["--set", "sim.control_dt=-0.01"], "sim.control_dt must be > 0, got -0.01"),
    (["--set", "record.flush_every=0.0"], "record.flush_every must be > 0"),
    (["--physics-dt", "0.003"], "not a whole multiple"),
    (["--physics-dt", "0.02"], "not a whole multiple"),
    (["--duration", "nan"], "sim.duration must be finite"),
    (["--set", "controller.lam=inf"], "controller.lam must be finite, got inf"),
    (["--set", "scene.theta0=[0.0, nan, 0.0]"], "scene.theta0[1] must be finite"),
    (
        [
            "--set",
            "graph.kind=custom",
            "--set",
            "graph.adjacency=[[0.0,1.0],[1.0,0.0],[1.0,0.0]]",
            "--set",
            "graph.pinning=[1.0,0.0,0.0]",
        ],
        "must be square, got shape (3, 2)",
    ),
    (
        [
            "--set",
            "graph.kind=custom",
            "--set",
            "graph.adjacency=[[1.0,0,0],[1.0,0,0],[1.0,0,0]]",
            "--set",
            "graph.pinning=[1.0,0.0,0.0]",
        ],
        "self-loop at follower 1",
    ),
    (
        [
            "--set",
            "graph.kind=custom",
            "--set",
            "graph.adjacency=[[0.0,0,0],[1.0,0,0],[1.0,0,0]]",
            "--set",
            "graph.pinning=[1.0,0.0]",
        ],
        "pinning must have 3 entries",
    ),
    (
        [
            "--set",
            "graph.kind=custom",
            "--set",
            "graph.adjacency=[[0.0,0,0],[1.0,0,0],[0.0,0,0]]",
            "--set",
            "graph.pinning=[1.0,0.0,0.0]",
        ],
        "followers 3 cannot be reached",
    ),
    (["--duration", "3600.5"], "sim.duration = 3600.5 s is more than an hour"),
    (["--model", "/nonexistent/arm.xml"], "model file not found: /nonexistent/arm.xml"),
    (["--controller", "nope"], "unknown controller preset 'nope'"),
]


@pytest.mark.parametrize("args,needle", BAD_INPUTS, ids=[" ".join(a)[:40] for a, _ in BAD_INPUTS])
def test_bad_input_exits_2_with_one_line_and_no_run_directory(tmp_path, args, needle):
    out = tmp_path / "out"
    r = (
        etc("run", "--out", str(out), "--duration", "0.5", *args)
        if "--duration" not in args
        else etc("run", "--out", str(out), *args)
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists(), "a rejected input must not create the run directory"


def test_debug_shows_the_traceback(tmp_path):
    r = etc("--debug", "run", "--out", str(tmp_path / "out"), "--set", "sim.control_dt=0.0")
    assert r.returncode != 0 and "Traceback" in r.stderr and "sim.control_dt must be > 0" in r.stderr
    assert not (tmp_path / "out").exists()


def test_config_file_is_toml_only_never_pickle(tmp_path):
    evil = tmp_path / "evil.toml"
    evil.write_bytes(pickle.dumps({"sim": {"duration": 1.0}}))
    r = etc("run", "--out", str(tmp_path / "out"), "--config", str(evil))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert f"config file {evil}" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_out_that_is_a_file_is_a_usage_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    r = etc("run", "--out", str(blocker), "--duration", "0.1", "--no-rerun")
    assert r.returncode == 2 and f"--out {blocker}" in r.stderr and "Traceback" not in r.stderr
    assert blocker.read_text() == "keep me"


# --------------------------------------------------------------------------------------------
# Property-based: the validators refuse garbage with a ConfigError, never another exception
# --------------------------------------------------------------------------------------------

FIELDS = {name: [f.name for f in dataclasses.fields(cls)] for name, cls in C.SECTION_TYPES.items()}
scalars = st.one_of(st.floats(width=64), st.integers(-(10**6), 10**6), st.booleans(), st.text(max_size=6))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4), max_leaves=8)


@st.composite
def garbage_config(draw):
    data: dict = {}
    for section in draw(st.lists(st.sampled_from([*FIELDS, "bogus"]), max_size=3, unique=True)):
        keys = FIELDS.get(section, []) + ["nope"]
        data[section] = {k: draw(values) for k in draw(st.lists(st.sampled_from(keys), max_size=3, unique=True))}
    return data


@settings(max_examples=300, deadline=None)
@given(data=garbage_config())
def test_from_dict_refuses_garbage_with_config_error_only(data):
    """Property: any TOML-like table either builds a RunConfig whose numbers are all finite, or raises
    ConfigError naming the offending ``section.key`` (never TypeError, IndexError, …)."""
    try:
        cfg = C.from_dict(data)
    except ConfigError as exc:
        assert any(f"{s}." in str(exc) or f"[{s}]" in str(exc) for s in data), str(exc)
        return
    for section in C.to_dict(cfg).values():
        for v in section.values():
            for x in np.ravel(np.asarray(v, dtype=object)):
                if isinstance(x, float):
                    assert math.isfinite(x)


@settings(max_examples=300, deadline=None)
@given(duration=st.floats(width=64), control_dt=st.floats(width=64), physics_dt=st.floats(width=64))
def test_sim_timing_is_finite_positive_and_commensurate(duration, control_dt, physics_dt):
    """Property (direct construction too, bypassing TOML): accepted ⇔ finite, periods > 0 and
    control_dt a whole multiple of physics_dt (when physics_dt is given)."""
    try:
        s = C.SimConfig(duration=duration, control_dt=control_dt, physics_dt=physics_dt)
    except ConfigError as exc:
        assert "sim." in str(exc)
        return
    assert all(math.isfinite(v) for v in (s.duration, s.control_dt, s.physics_dt))
    assert s.duration > 0 and s.control_dt > 0 and s.physics_dt >= 0
    if s.physics_dt > 0:
        ratio = s.control_dt / s.physics_dt
        assert round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio


cells = st.one_of(st.sampled_from([0.0, 1.0, 2.0, -1.0, math.nan, math.inf]), st.floats(-2, 2))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 4), rows=st.lists(st.lists(cells, max_size=5), max_size=5), pinning=st.lists(cells, max_size=5))
def test_graph_build_refuses_malformed_input_with_config_error_only(n, rows, pinning):
    """Property: ragged, non-square, self-looped, negative, non-finite or unreachable graphs raise
    ConfigError; what is accepted is an N×N graph with L + B non-singular."""
    try:
        g = G.build("custom", n, adjacency=tuple(map(tuple, rows)), pinning=tuple(pinning))
    except ConfigError:
        return
    a, b = g.adjacency, g.pinning
    assert a.shape == (n, n) and b.shape == (n,)
    assert np.all(np.isfinite(a)) and np.all(a >= 0) and np.all(np.diag(a) == 0)
    assert np.all(np.isfinite(b)) and np.all(b >= 0)
    assert abs(np.linalg.det(g.laplacian + np.diag(b))) > 0


# --------------------------------------------------------------------------------------------
# Divergence
# --------------------------------------------------------------------------------------------


def test_divergence_exits_3_and_leaves_valid_files(tmp_path):
    """A huge derivative gain on the pd preset makes MuJoCo's bad-acceleration warning fire: the run
    stops at once (no silent auto-reset), exit 3, the logs are finished, summary says diverged."""
    out = tmp_path / "out"
    r = etc("run", "--out", str(out), "--controller", "pd", "--set", "controller.kd=1e8", "--duration", "2")
    assert r.returncode == 3, r.stderr
    assert "etc-mujoco: diverged at t = " in r.stderr and "BADQACC" in r.stderr and "follower 1" in r.stderr
    assert "Traceback" not in r.stderr
    run_dir = only_run_dir(out)
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "diverged" and "BADQACC" in s["error"]
    d = s["divergence"]
    assert d["follower"] == 1 and "BADQACC" in d["quantity"] and 0 < d["t"] < 0.1
    assert s["t_reached"] <= d["t"] < 2.0
    msgs = mcap_messages(run_dir / "run.mcap")
    assert all(t <= round(d["t"] * 1e9) for _, t, _ in msgs)
    assert json.loads(mcap_metadata(run_dir / "run.mcap")["summary"]["json"])["status"] == "diverged"
    assert rrd_verifies(run_dir / "run.rrd")
    names = ["config.toml", "foxglove-layout.json", "lichtblick-layout.json", "run.mcap", "run.rrd", "summary.json"]
    assert sorted(p.name for p in run_dir.iterdir()) == names


def test_mujoco_auto_reset_is_disabled_and_badqacc_stops_the_loop():
    """In process: the plant disables mjDSBL_AUTORESET, so after the warning the data is *not* reset
    to t = 0 and the loop does not go on with a fresh state."""
    import mujoco

    cfg = C.load(preset="pd", overrides={"controller.kd": 1e8, "sim.duration": 1.0})
    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    assert plant.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    result = sim.simulate(cfg, plant=plant)
    assert result.status == "diverged" and "BADQACC" in result.error
    assert plant.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number >= 1
    assert plant.time > 0.0, "MuJoCo reset the state: the diverged run would have continued silently"
    assert result.trajectory.length < cfg.sim.n_steps


@pytest.mark.parametrize(
    "law,quantity,follower",
    [
        (lambda t, y: np.where(np.arange(y.size) == 1, math.nan if t >= 0.05 else 0.0, 0.0), "control torque", 2),
        (lambda t, y: 5e8 * (t >= 0.05), "qvel", 1),  # finite torque, exploding state
    ],
)
def test_custom_controller_divergence_names_time_follower_quantity(law, quantity, follower):
    cfg = C.load(
        overrides={
            "sim.duration": 1.0,
            "disturbance.noise": False,
            "disturbance.f_mode": "off",
            "disturbance.fault": False,
        }
    )
    result = sim.simulate(cfg, controller=StubController(law, events=False))
    assert result.status == "diverged"
    d = result.summary["divergence"]
    assert (d["quantity"], d["follower"]) == (quantity, follower) and 0.05 <= d["t"] < 0.2
    assert f"t = {d['t']:.4f} s" in result.error and f"follower {d['follower']}" in result.error
    # the message, then (for a state that diverged) which torque was largest and the fix
    assert result.error.startswith(str(DivergenceError(d["t"], d["follower"], quantity, d["value"])))


def test_divergence_cause_of_a_cart_in_a_mixed_scene_is_in_newtons(tmp_path):
    """A mixed arm + cart scene whose cart (a slide joint, here without a ctrlrange so that its
    force is not clipped) is pushed until its velocity passes 1e6 m/s (~0.04 s): the cause names the
    cart's control force in N (the scene's joint_type is "mixed"; the follower's own joint is a slide)."""
    cart = (C.MODELS_DIR / "cart.xml").read_text()
    assert cart.count(' ctrlrange="-5 5"') == 1
    (tmp_path / "free_cart.xml").write_text(cart.replace(' ctrlrange="-5 5"', ""))
    cfg = C.load(
        overrides={
            "sim.duration": 1.0,
            "scene.models": [str(C.MODELS_DIR / "arm.xml"), str(tmp_path / "free_cart.xml")],
            "scene.n_followers": 2,
            "scene.theta0": [0.0],
            "graph.kind": "chain",
            "disturbance.noise": False,
            "disturbance.f_mode": "off",
            "disturbance.fault": False,
        }
    )
    law = lambda t, y: np.where(np.arange(y.size) == 1, 5e7, 0.0)  # noqa: E731  # 2.5e7 m/s² on the 2 kg cart
    result = sim.simulate(cfg, controller=StubController(law, events=False))
    d = result.summary["divergence"]
    assert result.summary["joint_type"] == "mixed" and (d["quantity"], d["follower"]) == ("qvel", 2)
    assert "the largest torque on follower 2 in the last period was control 5e+07 N (" in result.error


# --------------------------------------------------------------------------------------------
# Interruption (real signals to a real process)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_mid_run_finishes_files_and_exits_130(tmp_path, sig):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "etc_mujoco", "run", "--duration", "600", "--force", "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=child_default_sigint,
    )
    try:
        deadline = time.monotonic() + 60
        while True:  # wait until run.mcap exists and has grown past its header
            found = list(out.glob("*/run.mcap"))
            if found and found[0].stat().st_size > 64_000 and list(out.glob("*/run.rrd")):
                break
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "run.mcap never grew"
            time.sleep(0.02)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "interrupted at t = " in stderr and sig.name in stderr and "Traceback" not in stderr
    run_dir = Path(stdout.strip())
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "interrupted" and sig.name in s["error"]
    assert 0 < s["t_reached"] < 600
    msgs = mcap_messages(run_dir / "run.mcap")  # finished: summary section present, counts agree
    assert msgs and max(t for _, t, _ in msgs) < round(s["t_reached"] * 1e9)
    assert json.loads(mcap_metadata(run_dir / "run.mcap")["summary"]["json"])["status"] == "interrupted"
    assert rrd_verifies(run_dir / "run.rrd"), "the .rrd lost its footer"
    assert not list(run_dir.glob("*.tmp"))


def test_first_signal_is_deferred_second_one_raises():
    """In process: inside deferred_interrupts a signal only sets the request (nothing is cut short);
    a second one raises at once; the previous handlers come back afterwards."""
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred_interrupts() as stop:
            # raise_signal delivers to this (the main) thread, so the Python handler runs at the
            # next bytecode; os.kill may pick another thread and lose a fixed sleep under load.
            signal.raise_signal(signal.SIGTERM)
            assert stop.signal == "SIGTERM"
            signal.raise_signal(signal.SIGINT)
            pytest.fail("the second signal did not raise")
    assert signal.getsignal(signal.SIGTERM) is before


# --------------------------------------------------------------------------------------------
# No data lost or clobbered
# --------------------------------------------------------------------------------------------


class _FixedNow(datetime):
    @classmethod
    def now(cls, tz=None):
        return cls(2024, 1, 2, 3, 4, 5, tzinfo=tz)


def test_run_directory_is_never_reused_and_name_stays_inside(tmp_path, monkeypatch):
    monkeypatch.setattr(rundir, "datetime", _FixedNow)
    taken = tmp_path / "20240102-030405-paper-s0"
    taken.mkdir()
    (taken / "summary.json").write_text("precious")
    fresh = rundir.new_run_dir(tmp_path, "paper-s0")
    assert fresh != taken and fresh.name == "20240102-030405-paper-s0-1"
    assert (taken / "summary.json").read_text() == "precious"
    evil = rundir.new_run_dir(tmp_path, "../../escape/x")
    assert evil.parent == tmp_path and ".." not in evil.name and "/" not in evil.name


def test_summary_json_is_atomic(tmp_path):
    path = tmp_path / "summary.json"
    rundir.write_json_atomic(path, {"status": "ok", "x": np.float64(np.nan)})
    assert json.loads(path.read_text()) == {"status": "ok", "x": None}
    with pytest.raises(TypeError):
        rundir.write_json_atomic(path, {"status": "broken", "bad": object()})
    assert json.loads(path.read_text())["status"] == "ok"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_failed_run_leaves_a_complete_directory_marked_failed(tmp_path, monkeypatch):
    """A crash inside the loop (here: a recorder that breaks at the 5th period) still finishes the
    MCAP and writes summary.json with status "failed" and the reason."""
    from etc_mujoco.recording import factory as recording

    real = recording.make_recorders

    class Breaking(recording.MultiRecorder):
        def record(self, rec):
            if rec.t >= 0.045:
                raise RuntimeError("disk on fire")
            super().record(rec)

    monkeypatch.setattr(
        recording,
        "make_recorders",
        lambda run_dir, mcap, rerun, **kw: Breaking(real(run_dir, mcap, rerun, **kw).recorders),
    )
    cfg = C.load(overrides={"sim.duration": 0.5, "record.rerun": False})
    with pytest.raises(RuntimeError, match="disk on fire"):
        sim.run(cfg, out=tmp_path)
    run_dir = only_run_dir(tmp_path)
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "failed" and "RuntimeError: disk on fire" in s["error"] and s["config_hash"] == cfg.digest()
    periodic = [m for m in mcap_messages(run_dir / "run.mcap") if m[0] not in ("/events", "/tf", "/scene")]
    assert len(periodic) == 5 * 10  # 5 periods × (3 state + 3 weights + 3 disturbance + leader)
    assert (run_dir / "config.toml").read_text() == cfg.to_toml()


# --------------------------------------------------------------------------------------------
# Reproducibility
# --------------------------------------------------------------------------------------------


def _numbers(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in NONDETERMINISTIC}


def test_same_seed_gives_identical_bytes_and_config_toml_reproduces(tmp_path):
    args = ["run", "--duration", "1.0", "--seed", "5", "--no-rerun", "--quiet"]
    runs = []
    for k in range(2):
        r = etc(*args, "--out", str(tmp_path / f"out{k}"))
        assert r.returncode == 0, r.stderr
        runs.append(Path(r.stdout.strip()))
    r = etc(
        "run",
        "--config",
        str(runs[0] / "config.toml"),
        "--no-rerun",
        "--quiet",
        "--out",
        str(tmp_path / "out2"),
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    runs.append(Path(r.stdout.strip()))
    msgs = [mcap_messages(d / "run.mcap") for d in runs]
    summaries = [json.loads((d / "summary.json").read_text()) for d in runs]
    assert sum(topic not in ("/events", "/tf", "/scene") for topic, _, _ in msgs[0]) == 100 * 10
    assert msgs[1] == msgs[0], "same config and seed must give byte-identical MCAP payloads"
    assert msgs[2] == msgs[0], "config.toml fed back with --config must reproduce the run"
    assert _numbers(summaries[1]) == _numbers(summaries[0]) == _numbers(summaries[2])
    assert (runs[2] / "config.toml").read_text() == (runs[0] / "config.toml").read_text()
    v = summaries[0]["versions"]
    assert {"python", "etc-mujoco", "mujoco", "numpy", "mcap", "git"} <= set(v) and v["mujoco"] != "unknown"
    assert mcap_metadata(runs[0] / "run.mcap")["versions"]["mujoco"] == v["mujoco"]
    other = etc("run", "--duration", "1.0", "--seed", "6", "--no-rerun", "--quiet", "--out", str(tmp_path / "o6"))
    assert mcap_messages(Path(other.stdout.strip()) / "run.mcap") != msgs[0], "the seed must matter"


# --------------------------------------------------------------------------------------------
# Untrusted input
# --------------------------------------------------------------------------------------------


def test_paths_in_a_config_resolve_relative_to_the_config_file(tmp_path):
    cfg_dir, cwd = tmp_path / "cfg", tmp_path / "cwd"
    (cfg_dir / "sub").mkdir(parents=True)
    cwd.mkdir()
    (cfg_dir / "sub" / "tiny.xml").write_text(TINY_MJCF)
    (cfg_dir / "ring.toml").write_text("adjacency = [[0.0, 0, 1], [1.0, 0, 0], [0.0, 1, 0]]\npinning = [1.0, 0, 0]\n")
    (cfg_dir / "run.toml").write_text(
        '[scene]\nmodel = "sub/tiny.xml"\n[graph]\nkind = "file"\nfile = "ring.toml"\n'
        '[sim]\nduration = 0.2\n[controller]\npreset = "pd"\n'
    )
    r = etc("config", "--config", str(cfg_dir / "run.toml"), cwd=cwd)
    assert r.returncode == 0, r.stderr
    assert f'model = "{(cfg_dir / "sub" / "tiny.xml").resolve()}"' in r.stdout
    assert f'file = "{(cfg_dir / "ring.toml").resolve()}"' in r.stdout
    # per-follower models follow the same rule, entry by entry (in process: no subprocess needed)
    (cfg_dir / "many.toml").write_text('[scene]\nmodels = ["sub/tiny.xml", "/abs/other.xml", "sub/tiny.xml"]\n')
    tiny = str((cfg_dir / "sub" / "tiny.xml").resolve())
    assert C.load(cfg_dir / "many.toml").scene.models == (tiny, "/abs/other.xml", tiny)


def test_nothing_is_written_outside_the_run_directory(tmp_path):
    """cwd in one temp dir, the model in another, HOME in a third: a run that makes MuJoCo warn
    (bad acceleration → divergence, which would write MUJOCO_LOG.TXT if MuJoCo's file log were on)
    and a normal run with both recorders write only under --out."""
    cwd, model_dir, home, out = (tmp_path / n for n in ("cwd", "model", "home", "out"))
    for d in (cwd, model_dir, home):
        d.mkdir()
    (model_dir / "tiny.xml").write_text(TINY_MJCF)
    (model_dir / "arm.xml").write_text((C.MODELS_DIR / "arm.xml").read_text())
    before = files_under(tmp_path)
    env = {**os.environ, "HOME": str(home)}
    model = str(model_dir / "tiny.xml")
    bad = etc(
        "run",
        "--model",
        model,
        "--controller",
        "pd",
        "--set",
        "controller.kp=1e9",
        "--duration",
        "1",
        "--out",
        str(out),
        cwd=cwd,
        env=env,
    )
    assert bad.returncode == 3 and "BADQACC" in bad.stderr, bad.stderr
    ok = etc("run", "--model", "../model/arm.xml", "--duration", "0.3", "--out", str(out), cwd=cwd, env=env)
    assert ok.returncode == 0, ok.stderr
    new = {p for p in files_under(tmp_path) - before if out not in p.parents and p != out}
    assert not new, f"files written outside the run directory: {sorted(map(str, new))}"
    assert not (Path.cwd() / "MUJOCO_LOG.TXT").exists()
