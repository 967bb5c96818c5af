"""The Python API: build a configuration, simulate it in memory, or run it into a run directory.

These are the functions ``etc_mujoco.load_config``, ``etc_mujoco.simulate`` and ``etc_mujoco.run``
(imported lazily by the package). They do what ``etc-mujoco run`` does, without the command line:
``simulate(load_config(...))`` gives the same per-follower numbers as the command with the same
settings (tests/test_api.py). On a machine without a display, set ``MUJOCO_GL=egl`` before MuJoCo is
imported (the command line does this itself).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Callable

from .config import RunConfig, load as _load
from .sim import RunResult, run as _run, simulate as _simulate


def load_config(
    path: str | Path | None = None,
    *,
    controller: str | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> RunConfig:
    """A validated run configuration: defaults ← ``controller`` preset ← config file ← ``overrides``.

    The same layering as the command line (docs/config.md lists every setting with its unit).

    Args:
        path: a TOML config file (e.g. a run directory's ``config.toml``), or None for the defaults
            (the paper's Section IV scenario).
        controller: a preset name in ``controllers/`` (``"paper"``, ``"tuned"``, ``"dominant"``, …)
            or a path to a controller TOML; it replaces the file's whole ``[controller]`` table.
        overrides: ``{"section.key": value}`` with Python values, e.g. ``{"sim.seed": 3,
            "sim.duration": 5.0, "controller.zeta": [4.0, 8.0]}`` (``--set`` of the command line).

    Returns:
        The frozen :class:`~etc_mujoco.config.RunConfig`.

    Raises:
        ConfigError: an unknown key, an invalid value or an unreadable file, with a message naming it.
    """
    return _load(path, preset=controller, overrides=dict(overrides) if overrides else None)


def simulate(
    config: RunConfig,
    *,
    strict: bool = False,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """Run ``config`` in memory and return what it produced; nothing is written.

    Args:
        config: from :func:`load_config`.
        strict: a broken parameter condition of the paper raises instead of warning.
        progress: called as ``progress(t, duration)`` about every simulated second.

    Returns:
        A :class:`~etc_mujoco.sim.RunResult`: ``status`` (``"ok"``, ``"diverged"``,
        ``"interrupted"``), ``summary`` (the content of summary.json: ``summary["followers"][i]``
        has ``rms_error_after`` [rad], ``events``, ``rate``, …) and ``trajectory``, whose arrays
        have one row per control period: ``t`` ``(K,)`` [s], ``y``/``y_dot`` ``(K, N)`` [rad,
        rad/s], ``y_r`` ``(K,)``, ``u``/``torque`` ``(K, N)`` [N·m], ``z`` ``(K, N, n)``,
        ``triggered`` ``(K, N)`` bool, ``weights[name]`` ``(K, N)``. Only the first
        ``trajectory.length`` rows are filled when the run stopped early.

    Raises:
        ConfigError: the model, graph or controller cannot be built, or the run is too large
            (:func:`~etc_mujoco.config.check_work`).
        ModelError: the MJCF does not compile or has no usable joint.
    """
    return _simulate(config, strict=strict, progress=progress)


def run(
    config: RunConfig,
    out: str | Path | None = None,
    *,
    strict: bool = False,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """Run ``config`` into a new run directory, exactly as ``etc-mujoco run`` does.

    Args:
        config: from :func:`load_config`.
        out: the parent folder of the run directory (default: ``logs/``).
        strict: a broken parameter condition of the paper raises instead of warning.
        progress: called as ``progress(t, duration)`` about every simulated second.

    Returns:
        The :class:`~etc_mujoco.sim.RunResult` of :func:`simulate`, with ``run_dir`` set to the new
        directory (``config.toml``, ``summary.json``, ``run.mcap``, ``run.rrd`` and the layouts).

    Raises:
        ConfigError, ModelError: as :func:`simulate`, before the directory is made.
    """
    return _run(config, out=Path(out) if out is not None else None, strict=strict, progress=progress)


__all__ = ["load_config", "simulate", "run"]
