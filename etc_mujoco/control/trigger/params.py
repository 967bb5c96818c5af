"""The trigger's constants, taken from :class:`~etc_mujoco.config.ControllerConfig` (the single source of
their defaults, units and symbols) and expanded per follower."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ...config import (
    DYNAMIC_LAWS,
    HOLD_SLOPES,
    HOLDS,
    SWITCH_READINGS,
    TRIGGER_MODES,
    ControllerConfig,
)
from ..base import FloatArray

#: A constant given for all followers (float) or per follower (an ``(N,)`` array after :meth:`TriggerParams.for_followers`).
Const = float | tuple[float, ...] | FloatArray

#: The per-follower constants of :class:`TriggerParams`.
PER_FOLLOWER = (
    "H_g",
    "lam",
    "lam_bar",
    "lam_star",
    "rho",
    "rho_bar",
    "upsilon",
    "dyn_beta",
    "dyn_theta",
    "dyn_eta0",
    "self_tau_min",
    "self_tau_max",
    "self_gain",
    "hold_lead",
)

#: Every [controller] default by field name: the trigger's defaults are these values
#: (tests/test_control_trigger.py::test_params_defaults_are_the_config_defaults).
CONFIG_DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(ControllerConfig)}


def values(v: Const) -> FloatArray:
    """A constant as a 1-d float array (a float gives one entry)."""
    return np.atleast_1d(np.asarray(v, float))


@dataclass(frozen=True)
class TriggerParams:
    """Constants of eqs. (17)–(19) and of the variants; ``mode`` is the config's ``trigger``.

    Every default is the [controller] default (docs/config.md has units and symbols); every name in
    :data:`PER_FOLLOWER` is a float or a per-follower tuple/array.

    Raises:
        ValueError: a word outside its allowed set, Υ, β, θ, τ_min, τ_max or g not > 0, or η(0) or L < 0.
    """

    mode: str = CONFIG_DEFAULTS["trigger"]
    switch: str = CONFIG_DEFAULTS["switch"]
    dynamic_law: str = CONFIG_DEFAULTS["dynamic_law"]
    hold: str = CONFIG_DEFAULTS["hold"]
    hold_slope: str = CONFIG_DEFAULTS["hold_slope"]
    H_g: Const = CONFIG_DEFAULTS["H_g"]
    lam: Const = CONFIG_DEFAULTS["lam"]
    lam_bar: Const = CONFIG_DEFAULTS["lam_bar"]
    lam_star: Const = CONFIG_DEFAULTS["lam_star"]
    rho: Const = CONFIG_DEFAULTS["rho"]
    rho_bar: Const = CONFIG_DEFAULTS["rho_bar"]
    upsilon: Const = CONFIG_DEFAULTS["upsilon"]
    dyn_beta: Const = CONFIG_DEFAULTS["dyn_beta"]
    dyn_theta: Const = CONFIG_DEFAULTS["dyn_theta"]
    dyn_eta0: Const = CONFIG_DEFAULTS["dyn_eta0"]
    self_tau_min: Const = CONFIG_DEFAULTS["self_tau_min"]
    self_tau_max: Const = CONFIG_DEFAULTS["self_tau_max"]
    self_gain: Const = CONFIG_DEFAULTS["self_gain"]
    hold_lead: Const = CONFIG_DEFAULTS["hold_lead"]  #: L [s]: a zero-hold event transmits κ led L along the slope

    def __post_init__(self) -> None:
        for name, allowed in (
            ("mode", TRIGGER_MODES),
            ("switch", SWITCH_READINGS),
            ("dynamic_law", DYNAMIC_LAWS),
            ("hold", HOLDS),
            ("hold_slope", HOLD_SLOPES),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"trigger {name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not np.all(values(self.upsilon) > 0):
            raise ValueError(f"trigger upsilon (Υ) must be > 0, got {self.upsilon!r}")
        for name in ("dyn_beta", "dyn_theta", "self_tau_min", "self_tau_max", "self_gain"):
            if not np.all(values(getattr(self, name)) > 0):
                raise ValueError(f"trigger {name} must be > 0, got {getattr(self, name)!r}")
        if not np.all(values(self.hold_lead) >= 0):
            raise ValueError(f"trigger hold_lead (L) must be >= 0, got {self.hold_lead!r}")
        if not np.all(values(self.dyn_eta0) >= 0):
            raise ValueError(f"trigger dyn_eta0 (η(0)) must be >= 0, got {self.dyn_eta0!r}")

    @classmethod
    def from_config(cls, cfg: ControllerConfig) -> TriggerParams:
        """The trigger constants of a [controller] section.

        Args:
            cfg: the controller configuration (``cfg.trigger`` becomes ``mode``).

        Returns:
            The constants, per-follower values still as the config gives them.
        """
        kw = {name: getattr(cfg, name) for name in PER_FOLLOWER}
        return cls(
            mode=cfg.trigger,
            switch=cfg.switch,
            dynamic_law=cfg.dynamic_law,
            hold=cfg.hold,
            hold_slope=cfg.hold_slope,
            **kw,
        )

    def for_followers(self, n: int) -> TriggerParams:
        """A copy with every per-follower tuple as an ``(n,)`` array (a length dividing n repeats
        cyclically); floats and length-1 tuples become floats, so they take the scalar path.

        Raises:
            ValueError: a per-follower length that does not divide ``n``.
        """
        out: dict[str, object] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name not in PER_FOLLOWER:
                out[f.name] = v
                continue
            a = values(v)
            if a.size == 1:
                out[f.name] = float(a[0])
            elif n % a.size == 0:
                out[f.name] = np.tile(a, n // a.size)
            else:
                raise ValueError(
                    f"{f.name} has {a.size} per-follower values for {n} followers (give 1, {n}, or a divisor of {n})"
                )
        return TriggerParams(**out)  # type: ignore[arg-type]
