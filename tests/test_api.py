"""The Python API (etc_mujoco.load_config / simulate / run) and the README's "From Python" example."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import etc_mujoco
from etc_mujoco.config import ROOT
from etc_mujoco.errors import ConfigError

KEYS = ("events", "static_events", "dynamic_events", "rate", "rms_error_after", "max_abs_u", "int_e2")


def readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## From Python", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_import_etc_mujoco_does_not_import_mujoco():
    code = "import sys, etc_mujoco; print('mujoco' in sys.modules, 'numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_readme_example_matches_the_command_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The README's five lines give the same per-follower numbers as ``etc-mujoco run`` with the
    same settings (the example's own settings, read back from its config)."""
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(readme_example(), "README.md", "exec"), scope)  # noqa: S102 - the project's own README
    result = scope["result"]
    cfg = result.config
    assert result.status == "ok" and result.trajectory.y.shape == (cfg.sim.n_steps, cfg.scene.n_followers)
    cmd = [sys.executable, "-m", "etc_mujoco", "run", "--quiet", "--out", str(tmp_path / "cli"),
           "--controller", cfg.controller.preset, "--seed", str(cfg.sim.seed), "--duration", f"{cfg.sim.duration:g}",
           "--no-mcap", "--no-rerun"]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True, env={**__import__("os").environ, "MUJOCO_GL": "egl"})
    (run_dir,) = (tmp_path / "cli").iterdir()
    cli = json.loads((run_dir / "summary.json").read_text())["followers"]
    api = result.summary["followers"]
    assert [{k: f[k] for k in KEYS} for f in api] == [{k: f[k] for k in KEYS} for f in cli]


def test_run_writes_a_run_directory(tmp_path: Path):
    cfg = etc_mujoco.load_config(overrides={"sim.duration": 0.5, "record.rerun": False})
    result = etc_mujoco.run(cfg, out=tmp_path)
    assert result.run_dir is not None and result.run_dir.parent == tmp_path
    summary = json.loads((result.run_dir / "summary.json").read_text())
    assert summary["status"] == "ok" and {"config.toml", "run.mcap"} <= set(summary["files"])
    again = etc_mujoco.simulate(cfg)
    np.testing.assert_array_equal(again.trajectory.y, result.trajectory.y)  # the run is simulate's run


def test_load_config_names_a_bad_key():
    with pytest.raises(ConfigError, match="sim.sede"):
        etc_mujoco.load_config(overrides={"sim.sede": 1})
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        etc_mujoco.simulat  # noqa: B018
