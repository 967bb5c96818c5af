"""Habits the code keeps: provenance computed once per process, modules and functions of one job."""

from __future__ import annotations

import subprocess

from etc_mujoco.runtime import rundir


def test_versions_starts_git_once_per_process(monkeypatch):
    calls: list[list[str]] = []
    real = subprocess.run

    def counting(cmd, *args, **kwargs):
        calls.append(list(cmd))
        return real(cmd, *args, **kwargs)

    rundir._versions_once.cache_clear()
    monkeypatch.setattr(rundir.subprocess, "run", counting)
    first = rundir.versions()
    first["git"] = "changed by a caller"
    again = [rundir.versions() for _ in range(5)]
    assert len(calls) == 2 and all(c[0] == "git" for c in calls)  # rev-parse and status, once
    assert all(v == again[0] for v in again) and again[0]["git"] != "changed by a caller"
    assert set(again[0]) == {"python", "etc-mujoco", "mujoco", "dm-control", "numpy", "rerun-sdk", "mcap", "git"}


def test_published_parameter_prose_matches_what_the_code_computes():
    """The report generates these numbers from the paper preset; the docs that repeat them must agree."""
    from etc_mujoco.config import ROOT
    from etc_mujoco.experiments.claims import published_facts

    pub = published_facts()
    assert len(pub.broken) == 2 and pub.phi_c > pub.phi_u and pub.rho_bar < pub.rho_bar_needed
    bound = f"≈ {pub.rho_bar_needed:.2f}"
    acc = f"{round(pub.max_leader_acc, -1):.0f} rad/s²"
    assert bound == "≈ 4.44" and acc == "190 rad/s²"  # what the docs below say
    for doc in ("README.md", "docs/reproduction.md", "docs/paper-map.md", "controllers/paper.toml"):
        assert bound in (ROOT / doc).read_text(encoding="utf-8"), doc
    for doc in ("docs/reproduction.md", "docs/paper-map.md", "controllers/tuned.toml"):
        assert "190 rad/s²" in (ROOT / doc).read_text(encoding="utf-8"), doc


def test_modules_and_functions_stay_small():
    """Issue 17's size rule over the whole package: no module over 500 lines and no function over
    60 (docstring included). Split by job when it trips."""
    import ast
    from pathlib import Path

    import etc_mujoco

    pkg = Path(etc_mujoco.__file__).parent
    files = sorted(pkg.rglob("*.py"))
    assert len(files) > 80
    too_long = []
    for path in files:
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > 500:
            too_long.append(f"{path.name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno is not None:
                if node.end_lineno - node.lineno + 1 > 60:
                    too_long.append(f"{path.relative_to(pkg)}:{node.lineno} {node.name}")
    assert too_long == []
