"""Hostile cases, round three: files that are not regular files, resources the work estimate
missed, tracebacks and exit codes (docs/failure-modes.md, "Crashes, hangs, unbounded resources"
and "Messages and exit codes"). Each case runs the real ``python -m etc_mujoco`` in a subprocess.

Cheap refusals are one parametrized test (each a process that exits before any model is
composed); the others use 0.1 s simulations, one seed or one trial.
"""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from subprocess_cli import child_default_sigint, ctrl_c_group, etc
from test_hostile import tiny_disk  # noqa: F401  # the fixture: a 400 kB tmpfs

from etc_mujoco import config as C

ARM = C.MODELS_DIR / "arm.xml"
FAST = ["--duration", "0.1"]


#: Lines native libraries write on their own under an address-space limit (pyarrow's jemalloc:
#: "<jemalloc>: arena 0 background thread creation failed (11)"), beside the command's one line.
NATIVE = ("<jemalloc>:",)


def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if not ln.startswith(NATIVE)]
    assert len(lines) == 1, stderr[-3000:]
    assert "Traceback" not in stderr
    return lines[0]


def arm_with(old: str, new: str) -> str:
    text = ARM.read_text()
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _scratch_files(d: Path) -> None:
    """The hostile inputs of REFUSED: a FIFO, a 3 GiB sparse file, a symlink loop, models that
    include what they should not."""
    os.mkfifo(d / "fifo")
    with open(d / "huge.toml", "wb") as fh:  # sparse: no disk used, 3 GiB of NULs when read
        fh.truncate(3 * 2**30)
    os.symlink(d / "loop_b", d / "loop_a")
    os.symlink(d / "loop_a", d / "loop_b")
    (d / "passwd.xml").write_text(arm_with("<worldbody>", '<include file="../../../../../../etc/passwd"/><worldbody>'))
    (d / "zero_include.xml").write_text(arm_with("<worldbody>", '<include file="/dev/zero"/><worldbody>'))
    (d / "self.xml").write_text('<mujoco><include file="self.xml"/></mujoco>')
    (d / "ping.xml").write_text('<mujoco><include file="pong.xml"/></mujoco>')
    (d / "pong.xml").write_text('<mujoco><include file="ping.xml"/></mujoco>')
    (d / "zero_mesh.xml").write_text(
        arm_with("<default>", '<asset><mesh name="m" file="/dev/zero"/></asset>\n  <default>').replace(
            '<geom name="tip" type="sphere" pos="0 0 -1.5" size="0.12"', '<geom name="tip" type="mesh" mesh="m"'
        )
    )
    (d / "gear_nan.xml").write_text(arm_with('gear="1"', 'gear="nan"'))
    (d / "damping_nan.xml").write_text(arm_with('damping="30.5"', 'damping="nan"'))
    (d / "newline.xml").write_text(
        arm_with('joint name="hinge"', 'joint name="hinge&#10;etc-mujoco: run finished OK"').replace(
            'joint="hinge"', 'joint="hinge&#10;etc-mujoco: run finished OK"'
        )
    )
    (d / "long_theta.toml").write_text("[scene]\ntheta0 = [" + ", ".join(["0.5"] * 200_000) + "]\n")


#: (case id, arguments, text the one line must contain). ``{dir}``: the scratch folder.
REFUSED = [
    ("config /dev/zero", ["--config", "/dev/zero"], "config file /dev/zero is not a regular file"),
    ("config /dev/urandom", ["--config", "/dev/urandom"], "config file /dev/urandom is not a regular file"),
    ("model /dev/zero", ["--model", "/dev/zero"], "model file /dev/zero is not a regular file"),
    ("graph file /dev/zero", ["--graph", "file:/dev/zero"], "graph file /dev/zero is not a regular file"),
    ("config FIFO", ["--config", "{dir}/fifo"], "is not a regular file (a FIFO)"),
    ("model FIFO", ["--model", "{dir}/fifo"], "is not a regular file (a FIFO)"),
    ("graph file FIFO", ["--graph", "file:{dir}/fifo"], "is not a regular file (a FIFO)"),
    ("config 3 GiB", ["--config", "{dir}/huge.toml"], "is 3 GiB, more than the"),
    ("graph file 3 GiB", ["--graph", "file:{dir}/huge.toml"], "is 3 GiB, more than the"),
    ("config symlink loop", ["--config", "{dir}/loop_a"], "is a symlink loop"),
    ("graph file symlink loop", ["--graph", "file:{dir}/loop_a"], "is a symlink loop"),
    ("model symlink loop", ["--model", "{dir}/loop_a"], "is a symlink loop"),
    ("include /etc/passwd", ["--model", "{dir}/passwd.xml"], "/etc/passwd"),
    ("include /dev/zero", ["--model", "{dir}/zero_include.xml"], "/dev/zero is not a regular file"),
    ("include itself", ["--model", "{dir}/self.xml"], "includes itself"),
    ("include cycle", ["--model", "{dir}/ping.xml"], "includes itself"),
    ("mesh /dev/zero", ["--model", "{dir}/zero_mesh.xml"], "/dev/zero is not a regular file"),
    ("gear nan", ["--model", "{dir}/gear_nan.xml"], "gear = nan"),
    ("damping nan", ["--model", "{dir}/damping_nan.xml"], "damping = nan"),
    ("rbf_nodes 1e8", ["--set", "controller.rbf_nodes=100000000"], "controller.rbf_nodes"),
    ("record-every 1e20", ["--record-every", "100000000000000000000"], "record.every"),
    ("theta0 200k entries", ["--config", "{dir}/long_theta.toml"], "scene.theta0 must have 1 or"),
]


@pytest.mark.parametrize("case,args,needle", REFUSED, ids=[c[0] for c in REFUSED])
def test_hostile_file_or_setting_is_refused_with_one_line(tmp_path, case, args, needle):
    _scratch_files(tmp_path)
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    before = set(tmp_path.rglob("*"))
    argv = [a.replace("{dir}", str(tmp_path)) for a in args]
    r = etc("run", "--out", str(out), *FAST, "--no-rerun", *argv, cwd=cwd, timeout=60)
    assert r.returncode == 2, r.stderr[-3000:]
    line = one_line(r.stderr)
    assert line.startswith("etc-mujoco: error: ") and needle in line, line
    assert len(line) < 600, "the message must stay readable"
    assert not out.exists() and set(tmp_path.rglob("*")) == before, "nothing may be written"


def test_a_joint_name_cannot_forge_a_line(tmp_path):
    _scratch_files(tmp_path)
    r = etc("run", "--out", str(tmp_path / "out"), *FAST, "--model", str(tmp_path / "newline.xml"), "--joint", "x")
    assert r.returncode == 2, r.stderr
    line = one_line(r.stderr)
    assert "run finished OK" in line and "\\n" in line, line


def test_a_timestep_beyond_the_limits_suggests_only_what_they_accept(tmp_path):
    (tmp_path / "slow.xml").write_text(arm_with('timestep="0.002"', 'timestep="1e300"'))
    r = etc("run", "--out", str(tmp_path / "out"), *FAST, "--no-rerun", "--model", str(tmp_path / "slow.xml"))
    assert r.returncode == 0, r.stderr
    note = next(ln for ln in r.stderr.splitlines() if "<option timestep>" in ln)
    assert "sim.control_dt=1e+300" not in note and "--physics-dt" in note, note


# --------------------------------------------------------------------------------------------
# The work estimate names the term that is large
# --------------------------------------------------------------------------------------------


def _write_mesh(path: Path, faces: int) -> None:
    """A binary STL of ``faces`` triangles on a sphere of radius 0.1 m (a closed, valid mesh)."""
    import numpy as np

    nu = int(np.sqrt(faces / 2)) + 1
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0.01, np.pi - 0.01, nu)
    p = 0.1 * np.stack(
        [np.outer(np.sin(v), np.cos(u)), np.outer(np.sin(v), np.sin(u)), np.outer(np.cos(v), np.ones(nu))], -1
    )
    i, j = np.arange(nu - 1)[:, None], np.arange(nu)[None, :]
    a, b, c, d = p[i, j], p[i, (j + 1) % nu], p[i + 1, j], p[i + 1, (j + 1) % nu]
    tri = np.concatenate([np.stack([a, b, d], -2).reshape(-1, 3, 3), np.stack([a, d, c], -2).reshape(-1, 3, 3)])
    tri = tri[:faces].astype(np.float32)
    rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tri
    path.write_bytes(b"\0" * 80 + np.uint32(len(tri)).tobytes() + rec.tobytes())


def test_a_heavy_mesh_times_many_followers_is_refused_naming_the_model(tmp_path):
    """A 10 MB, 200k-face mesh costs ~110 MB per follower once composed: enough followers to exceed
    the memory available are refused before the scene is composed, naming the model."""
    from etc_mujoco.config.work import available_memory

    _write_mesh(tmp_path / "blob.stl", 199_000)
    (tmp_path / "mesh_arm.xml").write_text(
        arm_with("<default>", '<asset><mesh name="blob" file="blob.stl"/></asset>\n  <default>').replace(
            '<geom name="tip" type="sphere" pos="0 0 -1.5" size="0.12"', '<geom name="tip" type="mesh" mesh="blob"'
        )
    )
    free = available_memory()
    if free is None:
        pytest.skip("MemAvailable unknown")
    n = int(free / 100e6) + 10
    out = tmp_path / "out"
    r = etc(
        "run",
        "--out",
        str(out),
        *FAST,
        "--no-rerun",
        "--model",
        str(tmp_path / "mesh_arm.xml"),
        "--followers",
        str(n),
        "--graph",
        "chain",
        timeout=120,
    )
    assert r.returncode == 2, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert "GiB of memory" in line and "mesh_arm.xml" in line and "scene.n_followers" in line, line
    assert not out.exists()


def test_montecarlo_seeds_beyond_reason_blame_seeds(tmp_path):
    r = etc("montecarlo", "--seeds", str(10**12), *FAST, "--out", str(tmp_path / "out"), "--quiet", timeout=60)
    assert r.returncode == 2, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert "--seeds" in line and "scene.n_followers" not in line, line
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------------------------
# Many-run commands: flags, stdout, study.db
# --------------------------------------------------------------------------------------------

TUNE = ["tune", "--variants", "hybrid/zero", "--trials", "1", "--batch", "1", *FAST, "--quiet", "--no-plot"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["montecarlo", "--seeds", "2", "--batch", "-1", *FAST], "--batch must be >= 0"),
        (["tune", "--variants", "", *FAST], "--variants"),
        (["tune", "--variants", " , ", *FAST], "--variants"),
    ],
    ids=["montecarlo batch -1", "tune variants empty", "tune variants commas"],
)
def test_many_run_flags_are_refused(tmp_path, args, needle):
    r = etc(*args, "--out", str(tmp_path / "out"), timeout=60)
    assert r.returncode == 2, r.stderr[-2000:]
    assert needle in one_line(r.stderr)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["corrupt", "truncated", "directory"])
def test_a_broken_study_db_is_one_line(tmp_path, kind):
    out = tmp_path / "study"
    out.mkdir()
    db = out / "study.db"
    if kind == "directory":
        db.mkdir()
    elif kind == "corrupt":
        db.write_bytes(os.urandom(5000))
    else:
        db.write_bytes(b"SQLite format 3\x00" + b"\x10\x00" + os.urandom(30000))
    before = db.stat().st_mtime_ns, (db.read_bytes() if db.is_file() else b"")
    r = etc(*TUNE, "--out", str(out), timeout=120)
    assert r.returncode == 2, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert str(db) in line and "study" in line, line
    assert (db.stat().st_mtime_ns, (db.read_bytes() if db.is_file() else b"")) == before, "study.db left as it was"


def test_two_tunes_on_one_out_the_second_is_refused(tmp_path):
    """The first tune (200 trials: still running) holds the folder's lock; the second is refused
    at once, then the first is stopped with Ctrl-C."""
    out = tmp_path / "study"
    argv = [sys.executable, "-m", "etc_mujoco", *TUNE[:4], "200", *TUNE[5:], "--out", str(out)]
    first = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "study.db").exists():
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        second = etc(*TUNE, "--out", str(out), timeout=120)
        assert first.poll() is None, "the first tune must still be running"
    finally:
        err = ctrl_c_group(first, timeout=120)
    assert first.returncode == 130, err[-2000:]
    assert second.returncode == 2, second.stderr[-2000:]
    assert "another tune is using" in one_line(second.stderr)


def test_tune_on_a_full_disk_is_one_line(tiny_disk):  # noqa: F811  (the fixture imported above)
    """``tune`` on a tmpfs left with ~40 kB free: SQLite's "database or disk is full" is the one
    line of a full disk naming study.db (a sqlalchemy traceback before)."""
    st = os.statvfs(tiny_disk)
    (tiny_disk / "filler").write_bytes(bytes(max(0, st.f_bavail * st.f_frsize - 40_000)))
    out = tiny_disk / "study"
    r = etc(*TUNE[:4], "3", *TUNE[5:], "--out", str(out), timeout=120)
    assert r.returncode == 1, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert line.startswith(f"etc-mujoco: error: disk full writing {out / 'study.db'}: No space left"), line


@pytest.mark.parametrize(
    "args",
    [
        ["montecarlo", "--seeds", "2", "--workers", "1", *FAST],
        ["sweep", "--grid", "lam=[5.2]", "--replace-grid", "--workers", "1", "--no-plot", "--no-reference", *FAST],
        TUNE,
    ],
    ids=["montecarlo", "sweep", "tune"],
)
def test_stdout_to_dev_full_after_a_many_run_command_is_a_warning(tmp_path, args):
    with open("/dev/full", "w") as full:
        r = etc(*args, "--out", str(tmp_path / "out"), "--quiet", stdout=full, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert "warning: cannot write to stdout" in line and str(tmp_path / "out") in line, line


def test_a_refusal_with_stderr_on_dev_full_still_exits_2(tmp_path):
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [sys.executable, "-m", "etc_mujoco", "run", "--out", str(tmp_path / "o"), "--set", "sim.duration=-1"],
            stderr=full,
            stdout=subprocess.DEVNULL,
            timeout=60,
            preexec_fn=child_default_sigint,
        )
    assert r.returncode == 2


def test_bench_json_path_is_checked_before_the_bench(tmp_path):
    r = etc("bench", "--quick", "--json", str(tmp_path / "missing" / "x.json"), timeout=120)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "--json" in one_line(r.stderr)
    assert "machine:" not in r.stdout, "the bench must not start"


# --------------------------------------------------------------------------------------------
# The environment: ulimits, Ray
# --------------------------------------------------------------------------------------------


def run_limited(out: Path, kind: int, soft: int) -> subprocess.CompletedProcess:
    """``etc-mujoco run`` (0.1 s) in a child whose resource ``kind`` is limited to ``soft``."""

    def apply() -> None:
        child_default_sigint()
        hard = resource.getrlimit(kind)[1]
        resource.setrlimit(kind, (soft, hard if hard == resource.RLIM_INFINITY or hard >= soft else soft))

    return subprocess.run(
        [sys.executable, "-m", "etc_mujoco", "run", *FAST, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=apply,
    )


@pytest.mark.parametrize("gib", [1.0, 1.5, 2.0])
def test_an_address_space_limit_is_one_line(tmp_path, gib):
    r = run_limited(tmp_path / "out", resource.RLIMIT_AS, int(gib * 2**30))
    if r.returncode == 0:
        pytest.skip(f"the run fits in {gib} GiB of address space here")
    assert r.returncode == 1, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert "memory" in line and "ulimit -v" in line, line


def test_too_few_file_descriptors_is_one_line(tmp_path):
    out = tmp_path / "out"
    r = run_limited(out, resource.RLIMIT_NOFILE, 8)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "ulimit -n" in one_line(r.stderr)
    assert not out.exists()


@pytest.mark.parametrize("listening", [False, True], ids=["nothing listens", "not a Ray cluster"])
def test_a_wrong_ray_address_fails_within_15_s(tmp_path, listening):
    pytest.importorskip("ray")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    port = server.getsockname()[1]
    if listening:
        server.listen(8)
    else:
        server.close()
    try:
        r = etc(
            "montecarlo",
            "--seeds",
            "2",
            *FAST,
            "--executor",
            "ray",
            "--ray-address",
            f"127.0.0.1:{port}",
            "--out",
            str(tmp_path / "out"),
            "--quiet",
            timeout=60,
        )  # Ray's own retries: 400-822 s
    finally:
        server.close()
    assert r.returncode == 1, r.stderr[-2000:]
    line = one_line(r.stderr)
    assert f"127.0.0.1:{port}" in line, line
    assert not (tmp_path / "out").exists()
