"""The command line as a user types it."""

import json
import subprocess
import sys

import pytest

from etc_mujoco import cli
from etc_mujoco.cli import scenario
from etc_mujoco.errors import ConfigError


def _cfg(*argv):
    parser = cli.build_parser()
    return scenario.config_from_args(parser.parse_args(["config", *argv]))


def test_followers_repeat_the_paper_initial_angles_cyclically():
    cfg = _cfg("--followers", "7", "--graph", "chain")
    assert cfg.scene.n_followers == 7
    assert cfg.scene.theta0 == (0.0, -0.1, 0.2, 0.0, -0.1, 0.2, 0.0)
    assert cfg.per_follower("disturbance", "fault_t0") == (10.0,) * 7


def test_explicit_wrong_length_is_still_an_error():
    with pytest.raises(ConfigError, match=r"scene\.theta0 must have 1 or scene\.n_followers = 5 entries, got 2"):
        _cfg("--followers", "5", "--graph", "chain", "--set", "scene.theta0=[0.0, 1.0]")


def test_paper_graph_needs_three_followers_and_says_what_to_use():
    with pytest.raises(ConfigError, match="paper's 3-follower graph.*star, chain"):
        from etc_mujoco.sim import make_graph

        make_graph(_cfg("--followers", "4"))


def test_run_many_followers_from_the_command_line(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "etc_mujoco",
            "run",
            "--followers",
            "30",
            "--graph",
            "tree",
            "--duration",
            "0.5",
            "--no-rerun",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    run_dir = proc.stdout.strip().splitlines()[-1]
    summary = json.loads((tmp_path / run_dir.split("/")[-1] / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["n_followers"] == 30 and len(summary["followers"]) == 30
