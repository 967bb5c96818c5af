"""Loading a run config: controller presets, config files and overrides layered over the defaults."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .checks import show
from .controller import ControllerConfig
from .paths import CONTROLLERS_DIR, path_exists
from .run import RunConfig, from_dict
from .toml_io import read_toml


def preset_names() -> list[str]:
    """The shipped controller presets: every ``controllers/<name>.toml``, sorted."""
    return sorted(p.stem for p in CONTROLLERS_DIR.glob("*.toml"))


def load_preset(name: str) -> dict[str, Any]:
    """The ``[controller]`` table of ``controllers/<name>.toml`` (or of a path to a TOML file)."""
    path = Path(name) if name.endswith(".toml") else CONTROLLERS_DIR / f"{name}.toml"
    if not path_exists(path):
        raise ConfigError(f"unknown controller preset {show(name)} (known: {', '.join(preset_names())})")
    data = read_toml(path, "controller preset")
    table = data.get("controller", data)
    table = dict(table)
    # a preset given as a file keeps its full path, so a run's config.toml can load it again
    table.setdefault("preset", str(path.resolve()) if name.endswith(".toml") else path.stem)
    return table


#: Every field of the [controller] table.
_CONTROLLER_FIELDS = tuple(f.name for f in dataclasses.fields(ControllerConfig))


def load(
    path: str | Path | None = None, *, preset: str | None = None, overrides: dict[str, Any] | None = None
) -> RunConfig:
    """Build the run config: defaults ← preset ← config file ← overrides (later wins).

    A config file may name ``controller.preset``; its own ``[controller]`` keys override the
    preset's (a file listing every controller field, like a run directory's config.toml, needs no
    preset file). ``preset`` (the ``--controller`` flag) names the whole controller: the file's
    ``[controller]`` table is then ignored, the rest of the file applies. Relative paths inside a
    config file (``scene.model``, ``graph.file``) resolve against the file's folder.
    """
    data: dict[str, Any] = {}
    base = None
    if path is not None:
        path = Path(path)
        data = read_toml(path, "config file")  # first: a symlink loop is its one-line error
        base = path.resolve().parent
        if not isinstance(data, dict):  # pragma: no cover - tomllib always returns a dict
            raise ConfigError(f"config file {path} must be a TOML table")
    file_ctrl = dict(data.get("controller", {})) if isinstance(data.get("controller", {}), dict) else data["controller"]
    if not isinstance(file_ctrl, dict):
        raise ConfigError(f"config section [controller] must be a table, got {file_ctrl!r}")
    if preset is not None:
        # --controller names the whole controller: the config file's [controller] does not apply
        ctrl = load_preset(preset)
    else:
        chosen = file_ctrl.get("preset") or "paper"
        complete = set(_CONTROLLER_FIELDS) - {"preset"} <= set(file_ctrl)
        try:
            ctrl = load_preset(chosen)
        except ConfigError:
            if not complete:
                raise
            ctrl = {}  # a run directory's config.toml lists every field: the preset file is not needed
        ctrl.update(file_ctrl)
    data = dict(data)
    data["controller"] = ctrl
    if base is not None:
        for section, key in (("scene", "model"), ("graph", "file")):
            value = data.get(section, {}).get(key) if isinstance(data.get(section), dict) else None
            if isinstance(value, str) and value and not Path(value).is_absolute() and path_exists(base / value):
                data[section] = dict(data[section])
                data[section][key] = str((base / value).resolve())
        models = data.get("scene", {}).get("models") if isinstance(data.get("scene"), dict) else None
        if isinstance(models, list):  # per-follower models: the same rule, entry by entry
            data["scene"] = dict(data["scene"])
            data["scene"]["models"] = [
                str((base / m).resolve())
                if isinstance(m, str) and m and not Path(m).is_absolute() and path_exists(base / m)
                else m
                for m in models
            ]
    cfg = from_dict(data)
    if overrides:
        cfg = cfg.with_overrides(overrides)
    return cfg
