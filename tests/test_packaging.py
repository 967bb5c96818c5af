"""etc-mujoco as an installed package: the wheel carries models/ and controllers/ and runs from anywhere.

The wheel is built offline from a copy of the sources (``pip wheel --no-deps --no-build-isolation``,
so the checkout gets no build/ or egg-info), installed with ``--target`` into a temporary folder and
run from an empty directory with only that folder on PYTHONPATH; the dependencies (mujoco, dm_control,
...) are the ones already installed, so this takes seconds.
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from etc_mujoco import config as C

ROOT = C.ROOT


def _can_build_wheels() -> bool:
    """setuptools >= 70.1 builds wheels on its own; older ones need the `wheel` package."""
    try:
        import setuptools
    except ImportError:
        return False
    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    if (major, minor) >= (70, 1):
        return True
    try:
        import wheel  # noqa: F401
    except ImportError:
        return False
    return True


def test_every_python_package_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "etc_mujoco").rglob("__init__.py")}
    assert found <= listed, f"add {sorted(found - listed)} to [tool.setuptools] packages"
    assert {"etc_mujoco.models", "etc_mujoco.controllers"} <= listed


def test_data_and_logs_of_a_checkout():
    # run from this checkout: the top-level folders are the data, logs/ of the checkout the default output
    assert C.DATA_ROOT == ROOT and C.MODELS_DIR == ROOT / "models" and C.is_checkout()
    assert C.default_logs_dir() == ROOT / "logs"


@pytest.mark.skipif(
    not _can_build_wheels(),
    reason="this Python's setuptools cannot build wheels offline "
    "(setuptools >= 70.1 or the wheel package; pip install '.[test]' brings it)",
)
def test_wheel_installs_and_runs_from_an_empty_directory(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("etc_mujoco", "models", "controllers", "docs/tune"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    wheels = tmp_path / "wheels"
    build = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--quiet",
            "--no-index",
            str(src),
            "-w",
            str(wheels),
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = wheels.glob("etc_mujoco-*.whl")
    target = tmp_path / "site"
    inst = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--quiet",
            "--target",
            str(target),
            str(wheel),
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert inst.returncode == 0, inst.stderr[-2000:]
    assert (target / "etc_mujoco" / "models" / "arm.xml").is_file()
    assert (target / "etc_mujoco" / "controllers" / "generic.toml").is_file()
    # reproduce's "Beyond the paper" table and Pareto figure read the shipped tune fronts
    assert (target / "etc_mujoco" / "tune_fronts" / "front_hybrid-zero.csv").is_file()
    assert (target / "bin" / "etc-mujoco").is_file()

    empty = tmp_path / "empty"
    empty.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target), "MUJOCO_GL": "egl"}
    version = subprocess.run(
        [sys.executable, "-m", "etc_mujoco", "--version"],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    assert version.returncode == 0 and version.stdout.strip() == "etc-mujoco 0.1.0", version
    fronts = subprocess.run(
        [
            sys.executable,
            "-c",
            "from etc_mujoco.experiments import beyond; print(len(beyond.read_front('hybrid-zero')))",
        ],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert fronts.returncode == 0 and int(fronts.stdout) > 0, fronts.stderr[-2000:]
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "etc_mujoco",
            "run",
            "--model",
            "models/cart.xml",
            "--controller",
            "generic",
            "--set",
            "leader.shape=sine",
            "--duration",
            "1",
            "--no-rerun",
            "--quiet",
        ],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    run_dir = Path(run.stdout.strip().splitlines()[-1])
    assert run_dir.parent == empty / "logs", run_dir  # ./logs of the working directory
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["controller"]["preset"] == "generic"
    config = (run_dir / "config.toml").read_text()
    assert str(ROOT) not in config  # nothing of this checkout was used
    # the models and presets are the installed package's own
    probe = "from etc_mujoco import config as C; print(C.MODELS_DIR); print(C.CONTROLLERS_DIR); print(C.is_checkout())"
    where = subprocess.run(
        [sys.executable, "-c", probe], cwd=empty, env=env, capture_output=True, text=True, check=False, timeout=60
    ).stdout.split()
    assert where == [str(target / "etc_mujoco" / "models"), str(target / "etc_mujoco" / "controllers"), "False"]
    assert sorted(p.name for p in empty.iterdir()) == ["logs"]  # nothing else was written
