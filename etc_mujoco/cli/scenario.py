"""The scenario a command line describes: defaults ← preset ← ``--config`` ← named flags ← ``--set``.

Below the CLI and above :mod:`etc_mujoco.config`: every command that takes the scenario flags
(``run``, ``config``, ``reproduce``, ``sweep``, ``montecarlo``) builds its :class:`RunConfig` here.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .. import config as config_mod
from ..errors import ConfigError


def config_from_args(args: argparse.Namespace) -> config_mod.RunConfig:
    """defaults ← preset ← --config ← named flags ← --set."""
    overrides: dict[str, Any] = {}
    if args.model:
        overrides["scene.model"] = (
            str(Path(args.model).expanduser().resolve()) if config_mod.path_exists(Path(args.model)) else args.model
        )
    if args.joint:
        overrides["scene.joint"] = args.joint
    if args.actuator:
        overrides["scene.actuator"] = args.actuator
    if getattr(args, "reference", None):
        overrides.update({f"leader.{k}": v for k, v in config_mod.LeaderConfig.preset_table(args.reference).items()})
    if args.followers is not None:
        overrides["scene.n_followers"] = args.followers
    if args.graph:
        kind, _, path = args.graph.partition(":")
        overrides["graph.kind"] = kind
        if path:
            overrides["graph.file"] = str(config_mod.absolute(path, "graph file"))
    if args.seed is not None:
        overrides["sim.seed"] = args.seed
    if args.duration is not None:
        overrides["sim.duration"] = args.duration
    if args.physics_dt is not None:
        overrides["sim.physics_dt"] = args.physics_dt
    if args.no_noise:
        overrides["disturbance.noise"] = False
    overrides.update(config_mod.parse_overrides(args.set))
    if args.followers is not None:
        overrides = _tile_per_follower(args, overrides, args.followers)
    cfg = config_mod.load(args.config, preset=args.controller, overrides=overrides or None)
    # duration, memory, physics steps, before any model is built (printing a config costs nothing)
    config_mod.check_limits(cfg, force=args.force, work=getattr(args, "command", "") != "config")
    return cfg


#: Per-follower settings that ``--followers N`` repeats cyclically when they were given for another N.
PER_FOLLOWER = ("scene.theta0", "scene.theta_dot0", "disturbance.fault_mu", "disturbance.fault_t0")


def _tile_per_follower(args: argparse.Namespace, overrides: dict[str, Any], n: int) -> dict[str, Any]:
    """``--followers N`` with per-follower values written for another count (the paper's
    θ(0) = (0, −0.1, 0.2) for 3 arms): repeat them cyclically to N entries, unless ``--set`` gave
    them explicitly (then a wrong length stays an error naming the key)."""
    base = {k: v for k, v in overrides.items() if k != "scene.n_followers"}
    try:
        base_cfg = config_mod.load(args.config, preset=args.controller, overrides=base or None)
    except ConfigError:
        return overrides  # the same error will surface, with its own message, in the real load
    out = dict(overrides)
    for key in PER_FOLLOWER:
        if key in base:
            continue
        section, name = key.split(".")
        value = tuple(getattr(getattr(base_cfg, section), name))
        if len(value) not in (1, n):
            out[key] = [value[i % len(value)] for i in range(n)]
    return out


__all__ = ["config_from_args", "PER_FOLLOWER"]
