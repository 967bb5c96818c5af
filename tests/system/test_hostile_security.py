"""Hostile cases, security: git is asked only about the project's own checkout, and a local Ray
cluster listens on loopback only. docs/failure-modes.md lists them ("Hostile cases, round three")."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from subprocess_cli import kill_group

import etc_mujoco

PACKAGE = Path(etc_mujoco.__file__).resolve().parent
PROJECT = PACKAGE.parent


def _git(repo: Path, *args: str) -> str:
    env = {
        **os.environ,
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@t",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@t",
    }
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True, env=env).stdout


def _arm_fsmonitor(repo: Path, root: Path) -> Path:
    """Set ``repo``'s core.fsmonitor to a command that creates a marker file; check that a plain
    ``git status`` runs it; return the (removed again) marker."""
    marker, script = root / "fsmonitor-ran", root / "monitor.sh"
    script.write_text(f"#!/bin/sh\ntouch {marker}\n")
    script.chmod(0o755)
    _git(repo, "config", "core.fsmonitor", str(script))
    _git(repo, "status", "--porcelain")
    assert marker.exists(), "the trap does not work: git status did not run core.fsmonitor"
    marker.unlink()
    return marker


def _versions_git(path_entry: Path, cwd: Path) -> str:
    code = "from etc_mujoco.runtime.rundir import versions; print(versions()['git'])"
    r = subprocess.run(
        [sys.executable, "-c", code],
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(path_entry)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def _copy_package(dest: Path) -> None:
    shutil.copytree(PACKAGE, dest / "etc_mujoco", ignore=shutil.ignore_patterns("__pycache__"))


@pytest.mark.parametrize("layout", ["wheel", "vendored checkout"])
def test_git_is_never_asked_about_an_enclosing_repository(tmp_path, layout):
    """The package inside someone else's repository: as an installed wheel (models inside the
    package, no pyproject.toml) or as a vendored copy of the checkout (pyproject.toml naming
    etc-mujoco, but no .git of its own). Git must not run there: their core.fsmonitor command would
    run, and their commit would be recorded as ours."""
    repo = tmp_path / "repo"
    site = repo / ("site-packages" if layout == "wheel" else "vendor/etc-mujoco")
    site.mkdir(parents=True)
    _copy_package(site)
    if layout == "wheel":
        for data in ("models", "controllers"):
            shutil.copytree(PROJECT / data, site / "etc_mujoco" / data)
    else:
        shutil.copy(PROJECT / "pyproject.toml", site / "pyproject.toml")
    _git(repo, "init", "-q")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "theirs, with our package inside")
    theirs = _git(repo, "rev-parse", "HEAD").strip()
    marker = _arm_fsmonitor(repo, tmp_path)
    assert _versions_git(site, cwd=tmp_path) == "unknown"
    assert not marker.exists(), "git ran the enclosing repository's core.fsmonitor command"
    assert theirs not in _versions_git(site, cwd=repo)


def test_git_of_the_own_checkout_runs_no_fsmonitor_or_hook(tmp_path):
    """The project's own checkout is asked (its commit recorded, "+dirty" when modified) with its
    fsmonitor and hooks switched off."""
    root = tmp_path / "checkout"
    root.mkdir()
    _copy_package(root)
    shutil.copy(PROJECT / "pyproject.toml", root / "pyproject.toml")
    _git(root, "init", "-q")
    _git(root, "add", "-A")
    _git(root, "commit", "-qm", "ours")
    marker = _arm_fsmonitor(root, tmp_path)
    head = _git(root, "rev-parse", "HEAD").strip()
    assert _versions_git(root, cwd=tmp_path) == head
    (root / "pyproject.toml").write_text((root / "pyproject.toml").read_text() + "\n")
    assert _versions_git(root, cwd=tmp_path) == head + "+dirty"
    assert not marker.exists(), "git ran core.fsmonitor"


# --------------------------------------------------------------------------------------------
# Ray: a local cluster on loopback only
# --------------------------------------------------------------------------------------------


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for c in children.get(p, []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _listening(pids: set[int]) -> list[str]:
    """``ADDRESS:PORT`` of every TCP socket in LISTEN state that one of ``pids`` holds."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                m = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(fd))
                if m:
                    inodes.add(m.group(1))
        except OSError:
            continue
    out = []
    for table in ("tcp", "tcp6"):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A: LISTEN
                addr, port = f[1].split(":")
                out.append(f"{_ip(addr)}:{int(port, 16)}")
    return out


def _ip(hexaddr: str) -> str:
    import ipaddress

    raw = bytes.fromhex(hexaddr)
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))  # each 32-bit word is little-endian
    ip = ipaddress.ip_address(words)
    return str(ip.ipv4_mapped or ip) if isinstance(ip, ipaddress.IPv6Address) else str(ip)


def test_local_ray_listens_on_loopback_only_and_sigterm_exits_130(tmp_path):
    """``montecarlo --executor ray`` without an address starts a local cluster: every process of it
    (driver, GCS, raylet, workers) listens on loopback only. A SIGTERM then ends the command like
    Ctrl-C: exit 130, one line, no result directory, the cluster gone."""
    pytest.importorskip("ray")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "etc_mujoco",
            "montecarlo",
            "--executor",
            "ray",
            "--workers",
            "1",
            "--seeds",
            "2",
            "--batch",
            "1",
            "--duration",
            "60",
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        addrs: list[str] = []
        while time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            kids = _descendants(proc.pid)
            names = {Path(f"/proc/{p}/comm").read_text().strip() for p in kids if Path(f"/proc/{p}/comm").exists()}
            if "ray::_ray_call" in names:  # a task runs: Ray has started (its workers are named after it)
                time.sleep(1.0)
                addrs = _listening(_descendants(proc.pid) | {proc.pid})
                break
            time.sleep(0.3)
        assert addrs, "the local Ray cluster never started a worker"
        import ipaddress

        wide = [a for a in addrs if not ipaddress.ip_address(a.rsplit(":", 1)[0]).is_loopback]
        assert not wide, f"listening beyond loopback: {wide} (all: {addrs})"
        cluster = _descendants(proc.pid)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    assert proc.returncode == 130, err[-3000:]
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith(("ray:", "20"))]
    assert lines == ["etc-mujoco: interrupted"], err[-3000:]
    assert "SIGTERM received" not in err
    assert not out.exists() or not list(out.iterdir())
    time.sleep(2)
    alive = [p for p in cluster if Path(f"/proc/{p}").exists()]
    assert not alive, f"Ray processes left running: {alive}"
