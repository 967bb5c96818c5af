"""The frozen sections of a run besides the controller: sim, scene, graph, leader, disturbance.

Every field carries its unit, paper symbol and doc in its ``metadata`` (:func:`setting`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .checks import (
    MAX_CONTROL_PERIODS,
    MAX_SEED,
    check_divides,
    check_non_negative,
    check_number_or,
    check_one_of,
    check_positive,
    show,
)
from .paths import MODELS_DIR, path_exists
from .toml_io import read_toml


def setting(
    default: Any,
    unit: str = "",
    symbol: str = "",
    doc: str = "",
    *,
    per_follower: bool = False,
    in_toml: bool = True,
    output: str = "",
    **kw: Any,
) -> Any:
    """A dataclass field with unit / paper symbol / doc metadata (``per_follower``: may be a list of 1
    or N; ``in_toml=False``: how a run executes, never what it writes — left out of the resolved
    TOML and so of the config hash; ``output``: the file a ``[record]`` switch writes, so
    :func:`~etc_mujoco.config.without_recording` finds every output)."""
    meta: dict[str, Any] = {"unit": unit, "symbol": symbol, "doc": doc}
    if per_follower:
        meta["per_follower"] = True
    if output:
        meta["output"] = output
    if not in_toml:
        meta["in_toml"] = False
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for defaults")
    return field(default=default, metadata=meta, **kw)


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimConfig:
    """Time base and randomness of a run."""

    duration: float = setting(15.0, "s", "T", "simulated time")
    control_dt: float = setting(0.01, "s", "", "control period; the paper's 'time-step of 0.01' (1500 updates in 15 s)")
    physics_dt: float = setting(
        0.0, "s", "", "MuJoCo time step; 0 = the model's <option timestep>. control_dt must be a whole multiple of it"
    )
    seed: int = setting(0, "", "", "seed of the one numpy Generator every random draw comes from")

    def __post_init__(self) -> None:
        for name in ("duration", "control_dt"):
            check_positive("sim", name, getattr(self, name))
        check_non_negative("sim", "physics_dt", self.physics_dt)
        if self.physics_dt > 0:
            check_divides(self.control_dt, self.physics_dt)
        steps = self.duration / self.control_dt
        if not math.isfinite(steps) or steps > MAX_CONTROL_PERIODS:
            raise ConfigError(
                f"sim.duration / sim.control_dt = {steps:.3g} control periods; at most "
                f"{MAX_CONTROL_PERIODS:.0e} are supported"
            )
        if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ConfigError(
                f"sim.duration = {self.duration!r} s is not a whole number (>= 1) of control periods of "
                f"sim.control_dt = {self.control_dt!r} s ({steps:.6g} periods)"
            )
        if not 0 <= self.seed <= MAX_SEED:
            raise ConfigError(f"sim.seed must be in 0 .. 2**64 - 1, got {show(self.seed)}")

    @property
    def n_steps(self) -> int:
        """Control periods in the run (the paper's 'continuous counts', 1500)."""
        return int(round(self.duration / self.control_dt))


@dataclass(frozen=True)
class SceneConfig:
    """Which MJCF each follower is, how many followers, and where they start."""

    model: str = setting(
        "models/arm.xml", "", "", "MJCF of one follower (relative paths: to the config file, else the repo)"
    )
    n_followers: int = setting(3, "", "N", "number of followers (copies of the model attached into one scene)")
    joint: str = setting("", "", "", "actuated joint of the follower model; empty = the only actuated hinge/slide")
    actuator: str = setting("", "", "", "actuator driving that joint; empty = the one whose transmission is the joint")
    spacing: float = setting(4.0, "m", "", "distance between neighbouring followers' bases (drawing only)")
    theta0: tuple[float, ...] = setting(
        (0.0, -0.1, 0.2),
        "rad (or m)",
        "θ_i(0)",
        "initial joint positions, per follower, as offsets from the joint's home position (the model's "
        "keyframe 'home', else its first, else qpos0, moved inside the joint's range; 0 on the shipped models)",
    )
    theta_dot0: tuple[float, ...] = setting(
        (0.0,), "rad/s (or m/s)", "θ̇_i(0)", "initial joint velocities (paper: not given, 0)"
    )
    theta0_spread: float = setting(
        0.0,
        "rad (or m)",
        "",
        "> 0: θ_i(0) = theta0_i + U(−spread, spread), drawn from "
        "default_rng([sim.seed, 2]) (independent of the noise stream); 0 = theta0 exactly",
    )
    models: tuple[str, ...] = setting(
        (),
        "",
        "",
        "per-follower MJCF paths (heterogeneous followers); empty = every follower is scene.model; 1 or N entries",
    )
    joints: tuple[str, ...] = setting(
        (), "", "", "per-follower actuated joint names; empty = scene.joint for all; 1 or N entries"
    )
    actuators: tuple[str, ...] = setting(
        (), "", "", "per-follower actuator names; empty = scene.actuator for all; 1 or N entries"
    )
    servo: str = setting(
        "replace",
        "",
        "",
        "a position/velocity servo on the follower joint: 'replace' it at compile time by a torque motor "
        "of its force range, or 'refuse' the model (docs/models.md, 'Real robots')",
    )
    others: str = setting(
        "lock",
        "",
        "",
        "the follower model's other driven joints: 'lock' them at the home pose (dofs removed), 'hold' "
        "them there by their own servos (plain motors: locked), or 'passive' (their actuators removed); "
        "joints no actuator drives stay passive",
    )
    base: str = setting(
        "fixed",
        "",
        "",
        "a floating base (a free joint, or undriven slides of a body on the world): 'fixed' at the home "
        "pose, hanging, or 'free'",
    )

    def __post_init__(self) -> None:
        if self.n_followers < 1:
            raise ConfigError(f"scene.n_followers must be >= 1, got {self.n_followers!r}")
        if not self.model:
            raise ConfigError("scene.model must name an MJCF file, got ''")
        check_non_negative("scene", "spacing", self.spacing)
        check_non_negative("scene", "theta0_spread", self.theta0_spread)
        for name in ("models", "joints", "actuators"):
            value = getattr(self, name)
            if len(value) not in (0, 1, self.n_followers):
                raise ConfigError(
                    f"scene.{name} must have 0, 1 or scene.n_followers = {self.n_followers} entries, "
                    f"got {len(value)}: {value!r}"
                )
        if any(not m for m in self.models):
            raise ConfigError(f"scene.models entries must name MJCF files, got {self.models!r}")
        check_one_of("scene", "servo", self.servo, ("replace", "refuse"))
        check_one_of("scene", "others", self.others, ("lock", "hold", "passive"))
        check_one_of("scene", "base", self.base, ("fixed", "free"))

    def _each(self, many: tuple[str, ...], one: str) -> tuple[str, ...]:
        n = self.n_followers
        return (one,) * n if not many else tuple(many) * n if len(many) == 1 else tuple(many)

    def follower_models(self) -> tuple[str, ...]:
        """The MJCF path of each follower, ``(N,)``: ``models`` broadcast, or ``model`` for all."""
        return self._each(self.models, self.model)

    def follower_joints(self) -> tuple[str, ...]:
        """The actuated joint name of each follower, ``(N,)`` ('' = find the only actuated one)."""
        return self._each(self.joints, self.joint)

    def follower_actuators(self) -> tuple[str, ...]:
        """The actuator name of each follower, ``(N,)`` ('' = the one driving the joint)."""
        return self._each(self.actuators, self.actuator)


GRAPH_KINDS = ("paper", "chain", "star", "ring", "tree", "custom", "file")
#: The graph kinds that read each optional graph setting.
GRAPH_KEY_KINDS: dict[str, tuple[str, ...]] = {
    "adjacency": ("custom",),
    "pinning": ("custom",),
    "file": ("file",),
    "pinned": ("chain", "star", "ring", "tree"),
}


@dataclass(frozen=True)
class GraphConfig:
    """Communication graph: adjacency 𝒜 (a_ij = 1: i hears j) and pinning ℬ = diag(b)."""

    kind: str = setting("paper", "", "𝒢", "paper | chain | star | ring | tree | custom | file")
    adjacency: tuple[tuple[float, ...], ...] = setting((), "", "𝒜", "custom adjacency, rows = receivers")
    pinning: tuple[float, ...] = setting((), "", "b_i", "custom pinning gains (leader → follower i)")
    file: str = setting("", "", "", "kind = 'file': TOML with 'adjacency' and 'pinning'")
    pinned: tuple[int, ...] = setting((1,), "", "", "1-based followers the leader talks to (generated graphs)")

    def __post_init__(self) -> None:
        check_one_of("graph", "kind", self.kind, GRAPH_KINDS)
        # a setting the kind does not read would be recorded as if it had been used: refused
        # (tests/system/test_hostile_results.py)
        default = {f.name: f.default for f in fields(self)}
        unused = [
            k for k, kinds in GRAPH_KEY_KINDS.items() if self.kind not in kinds and getattr(self, k) != default[k]
        ]
        if unused:
            k = unused[0]
            raise ConfigError(
                f"graph.{k} is only read with graph.kind = {' or '.join(map(repr, GRAPH_KEY_KINDS[k]))}, "
                f"not {self.kind!r}: remove it, or set graph.kind"
            )


REFERENCE_SHAPES = ("paper", "constant", "sine", "chirp")


@dataclass(frozen=True)
class LeaderConfig:
    """Leader trajectory y_r(t); the default is the paper's θ_r."""

    shape: str = setting("paper", "", "y_r", "paper | constant | sine | chirp")
    amplitude: float | str = setting(
        "auto",
        "rad (or m)",
        "",
        "y_r = offset + amplitude · shape(t / time_scale); "
        "for 'paper' the shape is θ_r itself, its +0.1 included. 'auto': 1 for 'paper'; "
        "for the other shapes a small amplitude the actuator can follow around offset "
        "(docs/models.md, 'The generic reference')",
    )
    offset: float | str = setting(
        "auto",
        "rad (or m)",
        "",
        "added to the scaled shape; 'auto': the follower joint's home position — in the model's keyframe "
        "'home' (else its first keyframe, else qpos0: 0 unless the joint has a ref), moved inside the "
        "joint's range when it lies outside or near a limit",
    )
    frequency: float = setting(1.0, "rad/s", "", "sine: angular frequency; chirp: start frequency")
    time_scale: float = setting(1.0, "", "", "y_r(t) = shape(t / time_scale): > 1 slows the reference down")

    def __post_init__(self) -> None:
        check_one_of("leader", "shape", self.shape, REFERENCE_SHAPES)
        check_positive("leader", "time_scale", self.time_scale)
        check_number_or("leader", "amplitude", self.amplitude, ("auto",), sign=None)
        check_number_or("leader", "offset", self.offset, ("auto",), sign=None)

    @staticmethod
    def preset_table(name: str) -> dict[str, Any]:
        """The ``[leader]`` table of the reference preset ``models/<name>.reference.toml`` (or of a
        path to a TOML file): what ``--reference NAME`` applies. Keys are validated by the caller
        like any other ``leader.*`` setting."""
        path = Path(name).expanduser() if name.endswith(".toml") else MODELS_DIR / f"{name}.reference.toml"
        if not path_exists(path):
            known = sorted(p.name.removesuffix(".reference.toml") for p in MODELS_DIR.glob("*.reference.toml"))
            raise ConfigError(f"unknown reference preset {show(name)} (known: {', '.join(known) or 'none'})")
        data = read_toml(path, "reference preset")
        table = data.get("leader")
        if not isinstance(table, dict):
            raise ConfigError(f"reference preset {path} must have a [leader] table")
        return dict(table)


F_MODES = ("deterministic", "wiener", "diffusion", "off")
PAPER_TERMS = ("auto", "on", "off")


@dataclass(frozen=True)
class DisturbanceConfig:
    """Torques injected at every physics step (docs/paper-map.md#disturbance, eq. 32).

    ``f_mode`` chooses how the paper's f = θ̇² sin θ + 0.1 sin(t) cos(θ θ̇) enters:

    * ``deterministic`` (default): f is a torque subtracted every physics step, exactly as the arm
      equation writes it; a separate Wiener torque of intensity ``wiener_intensity`` is added when
      ``noise`` is on.
    * ``wiener``: f is not applied; only the Wiener torque σ_w dW/dt is (Euler–Maruyama).
    * ``diffusion``: f is the diffusion coefficient of eq. (1): torque f·ΔW/Δt, ΔW ~ N(0, Δt).
    * ``off``: no f at all.

    ``noise = false`` turns every random term off (deterministic runs).

    f and the fault are terms of the paper's arm, not of physics in general. ``paper_terms``
    decides who gets them: ``auto`` (default) gives them to the followers whose model file *is*
    ``models/arm.xml`` (so the paper scenario is unchanged and any other model is left to its own
    MJCF physics), ``on`` to every follower, ``off`` to none. The Wiener torque is not a paper
    term: it follows ``noise`` and ``wiener_intensity`` for every model. (A Python ``bool`` is
    accepted for the former boolean field: True → ``on``, False → ``off``.)
    """

    paper_terms: str = setting(
        "auto",
        "",
        "",
        "apply the paper arm's f and fault: auto (only to followers whose "
        "model is models/arm.xml) | on (every follower) | off",
    )
    f_mode: str = setting("deterministic", "", "f", "deterministic | wiener | diffusion | off")
    noise: bool = setting(True, "", "dw", "switch for every random term")
    wiener_intensity: float | str = setting(
        "auto",
        "N·m·s^½ (or N·s^½)",
        "σ_w",
        "Wiener torque intensity: torque = σ_w ΔW/Δt. 'auto': 1 N·m·s^½ on the "
        "paper's arm; on any other model wiener_relative × the actuator's force "
        "limit (docs/models.md); a number applies to every follower",
    )
    wiener_relative: float = setting(
        0.0005,
        "s^½",
        "",
        "wiener_intensity = 'auto' on models other than the paper's "
        "arm: σ_w = this × the actuator's force limit (× the reference's peak force when "
        "the actuator is unlimited): the paper arm's own ratio, 1 N·m·s^½ over the "
        "~2,000 N·m its reference needs; the period-mean noise torque then has a standard "
        "deviation of 0.5 % of the limit at a 10 ms period",
    )
    fault: bool = setting(True, "", "c_i ξ", "inject the fault c_i(t) ξ(θ, θ̇, u)")
    fault_mu: tuple[float, ...] = setting((15.0,), "1/s", "μ", "fault evolution rate, per follower")
    fault_t0: tuple[float, ...] = setting((10.0,), "s", "T_0", "fault onset, per follower")

    def __post_init__(self) -> None:
        check_one_of("disturbance", "paper_terms", self.paper_terms, PAPER_TERMS)
        check_one_of("disturbance", "f_mode", self.f_mode, F_MODES)
        check_number_or("disturbance", "wiener_intensity", self.wiener_intensity, ("auto",), sign="non-negative")
        check_non_negative("disturbance", "wiener_relative", self.wiener_relative)
        for v in self.fault_mu:
            check_positive("disturbance", "fault_mu", v)
        for v in self.fault_t0:
            check_non_negative("disturbance", "fault_t0", v)
