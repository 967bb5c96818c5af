"""Frozen, typed configuration of a run, with TOML in and out.

A run is described by one :class:`RunConfig` made of sections. Every field carries its unit and,
where it has one, the paper's symbol in its ``metadata``; ``etc-mujoco config --doc`` prints the
table. The defaults *are* the paper's Section IV scenario, so ``RunConfig()`` is the paper run.

Loading is strict: an unknown section or key, a value of the wrong type, NaN or infinity, or a
value outside its range raises :class:`~etc_mujoco.errors.ConfigError` naming ``section.key`` and
the value. Per-follower quantities are tuples; a tuple of length one is broadcast to every
follower by :meth:`RunConfig.per_follower`.

Overrides use dotted keys, ``--set controller.zeta=2.0`` or ``--set scene.theta0=[0,0.1,0.2]``;
the right-hand side is parsed as a TOML value (a bare word is taken as a string).
"""

from __future__ import annotations

from ..errors import ConfigError as ConfigError
from .checks import MAX_ABS_VALUE, MAX_DURATION_WITHOUT_FORCE, check_divides as check_divides, show
from .controller import (
    DYNAMIC_LAWS as DYNAMIC_LAWS,
    HOLD_SLOPES as HOLD_SLOPES,
    HOLDS as HOLDS,
    PER_FOLLOWER_CONTROLLER as PER_FOLLOWER_CONTROLLER,
    SWITCH_READINGS as SWITCH_READINGS,
    TRIGGER_MODES as TRIGGER_MODES,
    ControllerConfig,
)
from .docs import field_docs, field_docs_markdown as field_docs_markdown
from .paths import (
    CONTROLLERS_DIR,
    DATA_ROOT,
    MODELS_DIR,
    ROOT,
    TUNE_FRONTS_DIR,
    default_logs_dir,
    is_checkout as is_checkout,
    path_exists as path_exists,
    resolve_path,
)
from .presets import load, load_preset, preset_names
from .run import (
    OUTPUTS as OUTPUTS,
    SECTION_TYPES as SECTION_TYPES,
    MetricsConfig,
    RecordConfig,
    RunConfig,
    accepts as accepts,
    coerce as coerce,
    from_dict,
    to_dict,
    to_toml,
    without_recording,
)
from .sections import DisturbanceConfig, GraphConfig, LeaderConfig, SceneConfig, SimConfig
from .toml_io import parse_overrides, parse_value, read_toml as read_toml
from .user_files import (
    MAX_MODEL_BYTES as MAX_MODEL_BYTES,
    MAX_TOML_BYTES as MAX_TOML_BYTES,
    absolute as absolute,
    check_user_file as check_user_file,
    read_user_file as read_user_file,
)
from .work import (
    BYTES_PER_FOLLOWER_PAIR as BYTES_PER_FOLLOWER_PAIR,
    BYTES_PER_FOLLOWER_SCENE as BYTES_PER_FOLLOWER_SCENE,
    BYTES_PER_PERIOD_FOLLOWER as BYTES_PER_PERIOD_FOLLOWER,
    MAX_FOLLOWER_STEPS_WITHOUT_FORCE as MAX_FOLLOWER_STEPS_WITHOUT_FORCE,
    check_limits,
    check_work,
    work_estimate,
)

__all__ = [
    "RunConfig",
    "SimConfig",
    "SceneConfig",
    "GraphConfig",
    "LeaderConfig",
    "DisturbanceConfig",
    "ControllerConfig",
    "RecordConfig",
    "MetricsConfig",
    "load",
    "load_preset",
    "preset_names",
    "from_dict",
    "to_dict",
    "to_toml",
    "without_recording",
    "parse_overrides",
    "parse_value",
    "resolve_path",
    "field_docs",
    "ROOT",
    "MODELS_DIR",
    "TUNE_FRONTS_DIR",
    "CONTROLLERS_DIR",
    "DATA_ROOT",
    "default_logs_dir",
    "MAX_DURATION_WITHOUT_FORCE",
    "MAX_ABS_VALUE",
    "check_limits",
    "check_work",
    "work_estimate",
    "show",
]
