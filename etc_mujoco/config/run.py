"""The whole run config (:class:`RunConfig`) and its conversion to and from dicts and TOML text."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from .checks import (
    MAX_ABS_VALUE,
    MAX_TOML_INTEGER,
    check_bounded,
    check_non_negative,
    check_one_of,
    check_positive,
    show,
)
from .controller import ControllerConfig
from .sections import DisturbanceConfig, GraphConfig, LeaderConfig, SceneConfig, SimConfig, setting


@dataclass(frozen=True)
class RecordConfig:
    """What a run writes besides config.toml and summary.json."""

    mcap: bool = setting(True, "", "", "write run.mcap", output="run.mcap")
    rerun: bool = setting(True, "", "", "write run.rrd", output="run.rrd")
    flush_every: float = setting(
        1.0,
        "s (simulated)",
        "",
        "flush points: every this many simulated seconds (a flush happens at one only if flush_wall has passed too)",
    )
    flush_wall: float = setting(
        2.0,
        "s (wall clock)",
        "",
        "flush at the first flush point at least this long after the previous flush "
        "(0: at every flush point); close always flushes. A SIGKILL loses at most "
        "the data since the last flush",
    )
    identifier_target: bool = setting(
        False,
        "",
        "h*_{i,k}",
        "also log the true h*_1, h*_2 of the paper's arm beside the "
        "identifier's ĥ_k (weights h_true_1/2; every follower must be models/arm.xml; "
        "docs/paper-map.md#identifier-target)",
    )
    every: int = setting(
        1,
        "control periods",
        "K",
        "write every K-th control period (0, K, 2K, ...) to run.mcap, run.rrd and --live; "
        "events are always all written",
    )
    encoder: str = setting(
        "auto",
        "",
        "",
        "where the recorders encode: process (a forked recorder process on another core; the run "
        "only copies numbers), inline (in the run's process), auto (process on Linux with a free "
        "CPU — >= 2 CPUs, 1-minute load average below CPUs - 1 — when record.every = 1, outside parallel "
        "many-run workers and without --live foxglove; else inline). The files are the same either "
        "way: not written to config.toml, not part of the config hash "
        "(docs/recordings.md#the-recorder-process)",
        in_toml=False,
    )

    def __post_init__(self) -> None:
        check_one_of("record", "encoder", self.encoder, ("auto", "process", "inline"))
        if isinstance(self.every, bool) or not isinstance(self.every, int) or not 1 <= self.every <= MAX_TOML_INTEGER:
            raise ConfigError(
                f"record.every must be an integer in 1 .. 2**63 - 1 (TOML's integers), got {show(self.every)}"
            )
        check_positive("record", "flush_every", self.flush_every)
        check_non_negative("record", "flush_wall", self.flush_wall)

    def outputs(self) -> dict[str, bool]:
        """Every output switch by name (:data:`OUTPUTS`), e.g. ``{"mcap": True, "rerun": True}``."""
        return {name: getattr(self, name) for name in OUTPUTS}


#: The [record] switches that each write one output file, in field order (``setting(..., output=FILE)``);
#: the recording package builds a recorder for each (tests/test_recording.py::test_every_output_has_a_recorder).
OUTPUTS = tuple(f.name for f in dataclasses.fields(RecordConfig) if f.metadata.get("output"))


@dataclass(frozen=True)
class MetricsConfig:
    """How results are scored (paper Sec. IV)."""

    error: str = setting("y", "", "e_i", "y: e = y_i - y_r (default); z1: e = z_{i,1}")
    alpha: float = setting(0.3, "", "α", "K_u weight of K_trigger")
    beta: float = setting(0.6, "", "β", "K_u weight of K_track")
    gamma: float = setting(0.1, "", "γ", "K_u weight of K_control")
    settle_after: float = setting(2.0, "s", "", "transient excluded from 'RMS error after' (the paper's 2 s)")
    band: float = setting(0.05, "rad (or m)", "", "tracking tolerance band for the settling time")
    tracked_band: float = setting(
        0.2,
        "",
        "",
        "a follower 'tracked' when its run did not diverge and its RMS e after "
        "settle_after is at most this fraction of the reference amplitude (half the peak-to-"
        "peak of y_r after settle_after; metrics.band when y_r is constant)",
    )

    def __post_init__(self) -> None:
        check_one_of("metrics", "error", self.error, ("y", "z1"))
        for name in ("alpha", "beta", "gamma", "settle_after"):
            check_non_negative("metrics", name, getattr(self, name))
        check_positive("metrics", "band", self.band)
        check_positive("metrics", "tracked_band", self.tracked_band)


@dataclass(frozen=True)
class RunConfig:
    """Everything a run needs. ``RunConfig()`` is the paper's Section IV scenario."""

    sim: SimConfig = field(default_factory=SimConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    leader: LeaderConfig = field(default_factory=LeaderConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)

    def __post_init__(self) -> None:
        n = self.scene.n_followers
        for section, name in (
            ("scene", "theta0"),
            ("scene", "theta_dot0"),
            ("disturbance", "fault_mu"),
            ("disturbance", "fault_t0"),
        ):
            value = getattr(getattr(self, section), name)
            if len(value) not in (1, n):
                raise ConfigError(
                    f"{section}.{name} must have 1 or scene.n_followers = {n} entries, got {len(value)}: {show(value)}"
                )

    def per_follower(self, section: str, name: str) -> tuple[float, ...]:
        """A per-follower tuple broadcast to ``scene.n_followers`` entries."""
        value = getattr(getattr(self, section), name)
        n = self.scene.n_followers
        return tuple(value) * n if len(value) == 1 else tuple(value)

    def replace(self, **sections: Any) -> "RunConfig":
        """A copy with whole sections replaced, e.g. ``cfg.replace(sim=...)``."""
        return dataclasses.replace(self, **sections)

    def with_overrides(self, overrides: dict[str, Any]) -> "RunConfig":
        """A copy with dotted-key overrides applied (``{"sim.seed": 3}``); validated again.

        ``controller.preset`` cannot be overridden: it records which preset the controller
        values came from, and changing it alone would label one controller with another's name.
        """
        if "controller.preset" in overrides:
            raise ConfigError(
                "controller.preset only records where the controller came from; choose a preset with --controller NAME"
            )
        data = to_dict(self)
        for key, value in overrides.items():
            section, _, name = key.partition(".")
            if not name:
                raise ConfigError(f"override key {key!r} must be 'section.key'")
            if section not in data:
                raise ConfigError(f"unknown config section {section!r} in {key!r}; sections: {', '.join(data)}")
            data[section][name] = value
        return from_dict(data)

    def to_toml(self) -> str:
        return to_toml(self)

    def digest(self) -> str:
        """SHA-256 of the resolved TOML: the run's config hash."""
        return hashlib.sha256(self.to_toml().encode()).hexdigest()


def without_recording(cfg: RunConfig) -> RunConfig:
    """``cfg`` with every output of :data:`OUTPUTS` switched off (a run that writes only its summary).

    Args:
        cfg: any run configuration.

    Returns:
        The same configuration with ``record.<output> = false`` for each output.
    """
    return cfg.with_overrides({f"record.{name}": False for name in OUTPUTS})


SECTION_TYPES = {
    "sim": SimConfig,
    "scene": SceneConfig,
    "graph": GraphConfig,
    "leader": LeaderConfig,
    "disturbance": DisturbanceConfig,
    "controller": ControllerConfig,
    "record": RecordConfig,
    "metrics": MetricsConfig,
}


# --------------------------------------------------------------------------------------------
# Conversion
# --------------------------------------------------------------------------------------------


def coerce(where: str, tp: Any, value: Any) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert lists to tuples."""
    origin = typing.get_origin(tp)
    if set(typing.get_args(tp)) == {float, str}:  # a number or a word such as "auto" (checked by the section)
        return value if isinstance(value, str) else coerce(where, float, value)
    if origin in (typing.Union, types.UnionType):  # float | tuple[float, ...]: a number or a list of numbers
        args = typing.get_args(tp)
        scalar = next(a for a in args if typing.get_origin(a) is not tuple)
        many = next(a for a in args if typing.get_origin(a) is tuple)
        return coerce(where, many if isinstance(value, (list, tuple)) else scalar, value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {show(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {show(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {show(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer beyond a double's range
            raise ConfigError(
                f"{where} = {show(value)} is out of range: settings must lie within ±{MAX_ABS_VALUE:.0e}"
            ) from None
        if not math.isfinite(x):
            raise ConfigError(f"{where} must be finite, got {value!r}")
        check_bounded(where, x)
        return x
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {show(value)}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and args[0] in (int, float):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {show(value)}")
        return tuple(coerce(f"{where}[{k}]", args[0], v) for k, v in enumerate(value))
    raise TypeError(f"unsupported config type {tp!r} at {where}")  # pragma: no cover


def _section_from_dict(name: str, cls: type, data: Any) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"config section [{name}] must be a table, got {show(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"unknown key {name}.{show(unknown[0])[1:-1]} (known: {', '.join(sorted(fields))})")
    kwargs = {k: coerce(f"{name}.{k}", hints[k], v) for k, v in data.items()}
    return cls(**kwargs)


def accepts(cfg: RunConfig, overrides: dict[str, Any]) -> bool:
    """Whether ``cfg`` with ``overrides`` passes every check (a note suggests only settings that do)."""
    try:
        cfg.with_overrides(overrides)
    except ConfigError:
        return False
    return True


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Build and validate a :class:`RunConfig` from nested dicts (as TOML parses)."""
    if not isinstance(data, dict):
        raise ConfigError(f"config must be a table, got {show(data)}")
    unknown = sorted(set(data) - set(SECTION_TYPES))
    if unknown:
        raise ConfigError(f"unknown config section [{show(unknown[0])[1:-1]}] (known: {', '.join(SECTION_TYPES)})")
    sections = {name: _section_from_dict(name, cls, data.get(name, {})) for name, cls in SECTION_TYPES.items()}
    return RunConfig(**sections)


def to_dict(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """Nested plain dicts (tuples become lists) of every field, defaults included."""
    out: dict[str, dict[str, Any]] = {}
    for name in SECTION_TYPES:
        section = getattr(cfg, name)
        out[name] = {f.name: plain_value(getattr(section, f.name)) for f in dataclasses.fields(section)}
    return out


def plain_value(v: Any) -> Any:
    return [plain_value(x) for x in v] if isinstance(v, tuple) else v


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")  # pragma: no cover


def to_toml(cfg: RunConfig) -> str:
    """The resolved config as TOML (every field that can change what a run writes, so the file alone
    reproduces the run; fields made with ``setting(..., in_toml=False)`` — how it executes — are left out)."""
    lines = ["# etc-mujoco resolved run configuration", ""]
    for name, values in to_dict(cfg).items():
        skip = {f.name for f in dataclasses.fields(SECTION_TYPES[name]) if f.metadata.get("in_toml") is False}
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {toml_value(v)}" for k, v in values.items() if k not in skip)
        lines.append("")
    return "\n".join(lines)
