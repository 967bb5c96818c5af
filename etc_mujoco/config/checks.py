"""Limits of what a config may ask for, and the checks the sections' ``__post_init__`` run."""

from __future__ import annotations

import math
import reprlib
from typing import Any

from ..errors import ConfigError

#: Most control periods one run may have (its trajectory is preallocated).
MAX_CONTROL_PERIODS = 1e8

#: Longest simulated duration [s] accepted without ``--force``.
MAX_DURATION_WITHOUT_FORCE = 3600.0

#: Largest magnitude any real-valued setting may have. Beyond it the controller's squares and
#: products (z², Q = exp(−‖χ − c‖²/b²), τ², 1/τ² of the leader) leave the range of a double
#: (≈ 1.8e308) or lose every digit, so such a value is refused up front instead of producing
#: non-finite controller state (tests/system/test_hostile.py). Real settings are 10 orders below it.
MAX_ABS_VALUE = 1e12

#: Largest seed: numpy seeds are unbounded, but a seed ends up in the run directory's name.
MAX_SEED = 2**64 - 1

#: Largest integer TOML can write (a signed 64-bit integer): config.toml must read back.
MAX_TOML_INTEGER = 2**63 - 1

#: Deepest nesting of arrays/tables a config file or ``--set`` value may have (the deepest
#: setting, ``graph.adjacency``, needs 2); deeper input is refused before it reaches a parser
#: that would recurse (tomllib) and hit Python's recursion limit.
MAX_NESTING = 32

_short = reprlib.Repr()
_short.maxstring, _short.maxother, _short.maxlevel, _short.maxlist = 60, 60, 3, 8


def show(value: Any) -> str:
    """``repr(value)`` cut to a readable length (and safe for deeply nested input)."""
    return _short.repr(value)


def check_positive(section: str, name: str, value: float) -> None:
    """ConfigError unless ``value`` is finite, within ±MAX_ABS_VALUE and > 0."""
    _finite_bounded(section, name, value)
    if value <= 0:
        raise ConfigError(f"{section}.{name} must be > 0, got {value!r}")


def check_non_negative(section: str, name: str, value: float) -> None:
    """ConfigError unless ``value`` is finite, within ±MAX_ABS_VALUE and >= 0."""
    _finite_bounded(section, name, value)
    if value < 0:
        raise ConfigError(f"{section}.{name} must be >= 0, got {value!r}")


def _finite_bounded(section: str, name: str, value: float) -> None:
    if not math.isfinite(value):  # NaN compares False with everything: test it first
        raise ConfigError(f"{section}.{name} must be finite, got {value!r}")
    check_bounded(f"{section}.{name}", value)


def check_bounded(where: str, value: float) -> None:
    if abs(value) > MAX_ABS_VALUE:
        raise ConfigError(f"{where} = {value!r} is out of range: settings must lie within ±{MAX_ABS_VALUE:.0e}")


def divides(control_dt: float, physics_dt: float) -> bool:
    """Whether ``control_dt`` is a whole multiple (>= 1) of ``physics_dt``."""
    ratio = control_dt / physics_dt
    return math.isfinite(ratio) and round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio


def check_divides(control_dt: float, physics_dt: float, where: str = "") -> int:
    """The whole number of physics steps per control period, or a ConfigError naming both numbers and
    the two flags that fix it (a physics step that divides the period, or a period that is a multiple)."""
    ratio = control_dt / physics_dt
    if not divides(control_dt, physics_dt):
        if not math.isfinite(ratio) or ratio > MAX_CONTROL_PERIODS:
            raise ConfigError(
                f"sim.control_dt = {control_dt!r} s over the physics time step {physics_dt!r} s{where} "
                f"is {ratio:.3g} steps per period; pass a larger --physics-dt"
            )
        finer = control_dt / max(1, math.ceil(ratio - 1e-9))
        coarser = physics_dt * max(1, round(ratio))
        raise ConfigError(
            f"sim.control_dt = {control_dt!r} s is not a whole multiple of the physics time step "
            f"{physics_dt!r} s{where} (ratio {ratio:.6g}); pass --physics-dt {finer:.6g} "
            f"or --set sim.control_dt={coarser:.6g}"
        )
    return int(round(ratio))


def check_number_or(
    section: str, name: str, value: float | str, words: tuple[str, ...], *, sign: str | None = "positive"
) -> None:
    """A field that takes one of ``words`` or a number: ``sign`` "positive" (> 0), "non-negative"
    (>= 0) or ``None`` (no check on the number)."""
    if isinstance(value, str):
        if value not in words:
            raise ConfigError(
                f"{section}.{name} must be a number or one of {', '.join(map(repr, words))}; got {value!r}"
            )
        return
    if sign == "positive":
        check_positive(section, name, value)
    elif sign == "non-negative":
        check_non_negative(section, name, value)


def check_one_of(section: str, name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{section}.{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
