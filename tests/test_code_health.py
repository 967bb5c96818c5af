"""Habits the code keeps: provenance computed once per process, modules and functions of one job."""

from __future__ import annotations

import subprocess

from etc_mujoco import rundir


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
