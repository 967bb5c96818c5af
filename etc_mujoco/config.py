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

import dataclasses
import hashlib
import math
import os
import reprlib
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ConfigError

_PACKAGE = Path(__file__).resolve().parent
#: Repository root of a checkout (the folder above the package).
ROOT = _PACKAGE.parent
#: Where ``models/`` and ``controllers/`` are: inside the package when it is installed from a wheel
#: (pyproject.toml maps the top-level folders into it as package data), else the checkout's root.
DATA_ROOT = _PACKAGE if (_PACKAGE / "models").is_dir() else ROOT
MODELS_DIR = DATA_ROOT / "models"
CONTROLLERS_DIR = DATA_ROOT / "controllers"


def is_checkout() -> bool:
    """Whether the package runs from a source checkout (editable install or PYTHONPATH), not a wheel."""
    return DATA_ROOT == ROOT and (ROOT / "pyproject.toml").is_file()


def default_logs_dir() -> Path:
    """Where run directories go without ``--out``: the checkout's ``logs/`` (git-ignored), or
    ``./logs`` of the working directory for an installed package."""
    return ROOT / "logs" if is_checkout() else Path.cwd() / "logs"


#: Most control periods one run may have (its trajectory is preallocated).
MAX_CONTROL_PERIODS = 1e8

#: Longest simulated duration [s] accepted without ``--force``.
MAX_DURATION_WITHOUT_FORCE = 3600.0

#: Largest magnitude any real-valued setting may have. Beyond it the controller's squares and
#: products (z², Q = exp(−‖χ − c‖²/b²), τ², 1/τ² of the leader) leave the range of a double
#: (≈ 1.8e308) or lose every digit, so such a value is refused up front instead of producing
#: non-finite controller state (issue 16, case 1/7). Real settings are 10 orders below it.
MAX_ABS_VALUE = 1e12

#: Largest seed: numpy seeds are unbounded, but a seed ends up in the run directory's name.
MAX_SEED = 2**64 - 1

#: Deepest nesting of arrays/tables a config file or ``--set`` value may have (the deepest
#: setting, ``graph.adjacency``, needs 2); deeper input is refused before it reaches a parser
#: that would recurse (tomllib) and hit Python's recursion limit.
MAX_NESTING = 32

_short = reprlib.Repr()
_short.maxstring, _short.maxother, _short.maxlevel, _short.maxlist = 60, 60, 3, 8


def show(value: Any) -> str:
    """``repr(value)`` cut to a readable length (and safe for deeply nested input)."""
    return _short.repr(value)


def _f(default: Any, unit: str = "", symbol: str = "", doc: str = "", **kw: Any) -> Any:
    """A dataclass field with unit / paper symbol / doc metadata."""
    meta = {"unit": unit, "symbol": symbol, "doc": doc}
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for defaults")
    return field(default=default, metadata=meta, **kw)


def _positive(section: str, name: str, value: float) -> None:
    """ConfigError unless ``value`` is finite, within ±MAX_ABS_VALUE and > 0."""
    _finite_bounded(section, name, value)
    if value <= 0:
        raise ConfigError(f"{section}.{name} must be > 0, got {value!r}")


def _non_negative(section: str, name: str, value: float) -> None:
    """ConfigError unless ``value`` is finite, within ±MAX_ABS_VALUE and >= 0."""
    _finite_bounded(section, name, value)
    if value < 0:
        raise ConfigError(f"{section}.{name} must be >= 0, got {value!r}")


def _finite_bounded(section: str, name: str, value: float) -> None:
    if not math.isfinite(value):  # NaN compares False with everything: test it first
        raise ConfigError(f"{section}.{name} must be finite, got {value!r}")
    _bounded(f"{section}.{name}", value)


def _bounded(where: str, value: float) -> None:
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


def _number_or(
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
        _positive(section, name, value)
    elif sign == "non-negative":
        _non_negative(section, name, value)


def _one_of(section: str, name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{section}.{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimConfig:
    """Time base and randomness of a run."""

    duration: float = _f(15.0, "s", "T", "simulated time")
    control_dt: float = _f(0.01, "s", "", "control period; the paper's 'time-step of 0.01' (1500 updates in 15 s)")
    physics_dt: float = _f(
        0.0, "s", "", "MuJoCo time step; 0 = the model's <option timestep>. control_dt must be a whole multiple of it"
    )
    seed: int = _f(0, "", "", "seed of the one numpy Generator every random draw comes from")

    def __post_init__(self) -> None:
        for name in ("duration", "control_dt"):
            _positive("sim", name, getattr(self, name))
        _non_negative("sim", "physics_dt", self.physics_dt)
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

    model: str = _f(
        "models/arm.xml", "", "", "MJCF of one follower (relative paths: to the config file, else the repo)"
    )
    n_followers: int = _f(3, "", "N", "number of followers (copies of the model attached into one scene)")
    joint: str = _f("", "", "", "actuated joint of the follower model; empty = the only actuated hinge/slide")
    actuator: str = _f("", "", "", "actuator driving that joint; empty = the one whose transmission is the joint")
    spacing: float = _f(4.0, "m", "", "distance between neighbouring followers' bases (drawing only)")
    theta0: tuple[float, ...] = _f((0.0, -0.1, 0.2), "rad (or m)", "θ_i(0)", "initial joint positions, per follower")
    theta_dot0: tuple[float, ...] = _f(
        (0.0,), "rad/s (or m/s)", "θ̇_i(0)", "initial joint velocities (paper: not given, 0)"
    )
    theta0_spread: float = _f(
        0.0,
        "rad (or m)",
        "",
        "> 0: θ_i(0) = theta0_i + U(−spread, spread), drawn from "
        "default_rng([sim.seed, 2]) (independent of the noise stream); 0 = theta0 exactly",
    )
    models: tuple[str, ...] = _f(
        (),
        "",
        "",
        "per-follower MJCF paths (heterogeneous followers); empty = every follower is scene.model; 1 or N entries",
    )
    joints: tuple[str, ...] = _f(
        (), "", "", "per-follower actuated joint names; empty = scene.joint for all; 1 or N entries"
    )
    actuators: tuple[str, ...] = _f(
        (), "", "", "per-follower actuator names; empty = scene.actuator for all; 1 or N entries"
    )

    def __post_init__(self) -> None:
        if self.n_followers < 1:
            raise ConfigError(f"scene.n_followers must be >= 1, got {self.n_followers!r}")
        if not self.model:
            raise ConfigError("scene.model must name an MJCF file, got ''")
        _non_negative("scene", "spacing", self.spacing)
        _non_negative("scene", "theta0_spread", self.theta0_spread)
        for name in ("models", "joints", "actuators"):
            value = getattr(self, name)
            if len(value) not in (0, 1, self.n_followers):
                raise ConfigError(
                    f"scene.{name} must have 0, 1 or scene.n_followers = {self.n_followers} entries, "
                    f"got {len(value)}: {value!r}"
                )
        if any(not m for m in self.models):
            raise ConfigError(f"scene.models entries must name MJCF files, got {self.models!r}")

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


@dataclass(frozen=True)
class GraphConfig:
    """Communication graph: adjacency 𝒜 (a_ij = 1: i hears j) and pinning ℬ = diag(b)."""

    kind: str = _f("paper", "", "𝒢", "paper | chain | star | ring | tree | custom | file")
    adjacency: tuple[tuple[float, ...], ...] = _f((), "", "𝒜", "custom adjacency, rows = receivers")
    pinning: tuple[float, ...] = _f((), "", "b_i", "custom pinning gains (leader → follower i)")
    file: str = _f("", "", "", "kind = 'file': TOML with 'adjacency' and 'pinning'")
    pinned: tuple[int, ...] = _f((1,), "", "", "1-based followers the leader talks to (generated graphs)")

    def __post_init__(self) -> None:
        _one_of("graph", "kind", self.kind, GRAPH_KINDS)


REFERENCE_SHAPES = ("paper", "constant", "sine", "chirp")


@dataclass(frozen=True)
class LeaderConfig:
    """Leader trajectory y_r(t); the default is the paper's θ_r."""

    shape: str = _f("paper", "", "y_r", "paper | constant | sine | chirp")
    amplitude: float | str = _f(
        "auto",
        "rad (or m)",
        "",
        "y_r = offset + amplitude · shape(t / time_scale); "
        "for 'paper' the shape is θ_r itself, its +0.1 included. 'auto': 1 for 'paper'; "
        "for the other shapes a small amplitude the actuator can follow around offset "
        "(docs/models.md, 'The generic reference')",
    )
    offset: float | str = _f(
        "auto",
        "rad (or m)",
        "",
        "added to the scaled shape; 'auto': the follower joint's "
        "position in the model's reference configuration (MJCF qpos0: 0 unless the joint has "
        "a ref), i.e. the pose the model is drawn in",
    )
    frequency: float = _f(1.0, "rad/s", "", "sine: angular frequency; chirp: start frequency")
    time_scale: float = _f(1.0, "", "", "y_r(t) = shape(t / time_scale): > 1 slows the reference down")

    def __post_init__(self) -> None:
        _one_of("leader", "shape", self.shape, REFERENCE_SHAPES)
        _positive("leader", "time_scale", self.time_scale)
        _number_or("leader", "amplitude", self.amplitude, ("auto",), sign=None)
        _number_or("leader", "offset", self.offset, ("auto",), sign=None)

    @staticmethod
    def preset_table(name: str) -> dict[str, Any]:
        """The ``[leader]`` table of the reference preset ``models/<name>.reference.toml`` (or of a
        path to a TOML file): what ``--reference NAME`` applies. Keys are validated by the caller
        like any other ``leader.*`` setting."""
        path = Path(name).expanduser() if name.endswith(".toml") else MODELS_DIR / f"{name}.reference.toml"
        if not _exists(path):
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

    paper_terms: str = _f(
        "auto",
        "",
        "",
        "apply the paper arm's f and fault: auto (only to followers whose "
        "model is models/arm.xml) | on (every follower) | off",
    )
    f_mode: str = _f("deterministic", "", "f", "deterministic | wiener | diffusion | off")
    noise: bool = _f(True, "", "dw", "switch for every random term")
    wiener_intensity: float | str = _f(
        "auto",
        "N·m·s^½ (or N·s^½)",
        "σ_w",
        "Wiener torque intensity: torque = σ_w ΔW/Δt. 'auto': 1 N·m·s^½ on the "
        "paper's arm; on any other model wiener_relative × the actuator's force "
        "limit (docs/models.md); a number applies to every follower",
    )
    wiener_relative: float = _f(
        0.0005,
        "s^½",
        "",
        "wiener_intensity = 'auto' on models other than the paper's "
        "arm: σ_w = this × the actuator's force limit (× the reference's peak force when "
        "the actuator is unlimited): the paper arm's own ratio, 1 N·m·s^½ over the "
        "~2,000 N·m its reference needs; the period-mean noise torque then has a standard "
        "deviation of 0.5 % of the limit at a 10 ms period",
    )
    fault: bool = _f(True, "", "c_i ξ", "inject the fault c_i(t) ξ(θ, θ̇, u)")
    fault_mu: tuple[float, ...] = _f((15.0,), "1/s", "μ", "fault evolution rate, per follower")
    fault_t0: tuple[float, ...] = _f((10.0,), "s", "T_0", "fault onset, per follower")

    def __post_init__(self) -> None:
        _one_of("disturbance", "paper_terms", self.paper_terms, PAPER_TERMS)
        _one_of("disturbance", "f_mode", self.f_mode, F_MODES)
        _number_or("disturbance", "wiener_intensity", self.wiener_intensity, ("auto",), sign="non-negative")
        _non_negative("disturbance", "wiener_relative", self.wiener_relative)
        for v in self.fault_mu:
            _positive("disturbance", "fault_mu", v)
        for v in self.fault_t0:
            _non_negative("disturbance", "fault_t0", v)


CONTROLLER_KINDS = ("optimal", "non-optimal", "pd")
#: [controller] constants that may be a per-follower list (every ETC constant).
PER_FOLLOWER_CONTROLLER = (
    "H_g",
    "rho",
    "rho_bar",
    "upsilon",
    "lam",
    "lam_bar",
    "lam_star",
    "dyn_beta",
    "dyn_theta",
    "dyn_eta0",
    "self_tau_min",
    "self_tau_max",
    "self_gain",
)


def _each(v: float | tuple[float, ...]) -> tuple[float, ...]:
    """A number or a tuple of numbers as a tuple."""
    return tuple(v) if isinstance(v, tuple) else (v,)


TRIGGER_MODES = ("hybrid", "continuous", "fixed", "relative", "dynamic", "self")
HOLDS = ("zero", "first-order")
HOLD_SLOPES = ("kappa", "feedforward")
HOLD_SLOPE_TERMS = ("all", "leader")
SWITCH_READINGS = ("equations", "prose")
INPUT_GAINS = ("torque", "inertia")
FEEDFORWARD = ("none", "known")
DYNAMIC_LAWS = ("literal", "signed")
RBF_INPUTS = ("raw", "scaled")
BIAS_FEEDFORWARD = ("none", "model")
SCALES = ("none", "auto")
NOMINAL_INERTIA_WORDS = ("auto", "auto-period")


@dataclass(frozen=True)
class ControllerConfig:
    """The paper's controller (eqs. 2, 12–19) and its open choices; defaults = published values."""

    preset: str = _f("paper", "", "", "name of the preset in controllers/ this config started from")
    kind: str = _f("optimal", "", "", "optimal (eqs. 12–16) | non-optimal (no actor–critic) | pd (stand-in)")
    trigger: str = _f(
        "hybrid",
        "",
        "",
        "hybrid (eq. 17) | continuous | fixed (λ only) | relative (ϱ|u|+λ* only) | "
        "dynamic (Girard's rule on eq. 17's thresholds) | self (self-triggered); docs/paper-map.md#variants",
    )
    hold: str = _f(
        "zero",
        "",
        "",
        "what the actuator applies between events: zero (the paper: κ at the last event) | "
        "first-order (κ_s + s_s (t − t_s), slope s_s transmitted with κ_s); docs/paper-map.md#variants",
    )
    hold_slope: str = _f(
        "kappa",
        "",
        "s_s",
        "hold = first-order: the transmitted slope — kappa: (κ_s − κ_{s−1})/h | "
        "feedforward: κ's rate along the known feed-forward's derivative only (needs feedforward = "
        "known); docs/paper-map.md#first-order-hold",
    )
    hold_slope_terms: str = _f(
        "all",
        "",
        "ḟ",
        "hold_slope = feedforward: all (the whole known feed-forward's "
        "derivative, measured terms by backward differences) | leader (only b_i y⃛_r/η_i, "
        "exact); docs/paper-map.md#first-order-hold",
    )
    switch: str = _f("equations", "", "", "equations: fixed threshold when |u| < H_g (eq. 17); prose: the opposite")
    input_gain: str = _f("torque", "", "", "torque: u is the joint torque; inertia: torque = nominal_inertia · u")
    nominal_inertia: float | str = _f(
        10.5,
        "kg·m² (or kg)",
        "𝓘",
        "nominal inertia used when input_gain = "
        "inertia: a number, 'auto' (the joint's effective inertia 1/(M⁻¹)_jj from "
        "MuJoCo's mass matrix at the initial pose) or 'auto-period' (the same, "
        "re-evaluated every control period at the measured state)",
    )
    feedforward: str = _f(
        "none",
        "",
        "",
        "none: identifier learns u̇*_1 and ẏ_r terms; known: feed forward "
        "v_i = (Σa_ij ẏ_j + b_i ẏ_r)/η_i in u*_1 and its known derivative in u* (docs/paper-map.md)",
    )
    dynamic_law: str = _f("literal", "", "", "eq. (19) as printed (literal) | signed: κ = (1+ϱ)(u* − ϱ̄ tanh(ϱ̄ z_n/Υ))")
    bias_feedforward: str = _f(
        "none",
        "",
        "",
        "none | model: add the nominal model's own bias and passive forces "
        "(MuJoCo's qfrc_bias − qfrc_passive at the joint: gravity, Coriolis, springs, "
        "damping), evaluated every period at the measured state of the follower's model, to "
        "the torque (outside the event trigger; docs/models.md)",
    )
    scale: str = _f(
        "none",
        "",
        "",
        "none | auto: zeta is an upper bound lowered to √(a/A) and H_g, lam, lam_star, "
        "lam_bar, rho_bar, upsilon are fractions of ζ²A, with a the actuator's acceleration margin "
        "over the reference and A the reference amplitude (docs/models.md, controllers/generic.toml)",
    )
    zeta: tuple[float, ...] = _f((1.2,), "", "ζ_{i,k}", "error feedback gain per backstepping step")
    phi_u: float = _f(13.0, "", "φ_u", "actor gain")
    phi_c: float = _f(15.0, "", "φ_c", "critic gain")
    delta: float = _f(1.5, "", "δ", "identifier adaptation gain")
    sigma: float = _f(1.5, "", "σ", "identifier leakage")
    H_g: float | tuple[float, ...] = _f(
        6.0, "controller units of u", "𝓗_g", "hybrid gate; per-follower: a number or a list of 1 or N"
    )
    rho: float | tuple[float, ...] = _f(
        0.28, "", "ϱ", "relative threshold coefficient; per-follower: a number or a list of 1 or N"
    )
    rho_bar: float | tuple[float, ...] = _f(
        3.0, "", "ϱ̄", "eq. (19) robustifying gain; per-follower: a number or a list of 1 or N"
    )
    upsilon: float | tuple[float, ...] = _f(
        0.3, "", "Υ", "tanh smoothing width; per-follower: a number or a list of 1 or N"
    )
    lam: float | tuple[float, ...] = _f(
        5.2, "controller units of u", "λ", "fixed threshold; per-follower: a number or a list of 1 or N"
    )
    lam_bar: float | tuple[float, ...] = _f(
        3.0, "", "λ̄", "eq. (18) robustifying gain; per-follower: a number or a list of 1 or N"
    )
    lam_star: float | tuple[float, ...] = _f(
        3.2,
        "controller units of u",
        "λ*",
        "offset of the relative threshold; per-follower: a number or a list of 1 or N",
    )
    dyn_beta: float | tuple[float, ...] = _f(
        5.0,
        "1/s",
        "β",
        "trigger = dynamic: decay rate of Girard's η, "
        "η_{k+1} = e^{−βh}η_k + h·m_k; per-follower: a number or a list of 1 or N",
    )
    dyn_theta: float | tuple[float, ...] = _f(
        1.0,
        "",
        "θ",
        "trigger = dynamic: event when η + θ·m ≤ 0 (m = threshold − |π|); "
        "θ → ∞ is the static rule; needs θ·e^{−βh} ≥ h; per-follower: a number or a list of 1 or N",
    )
    dyn_eta0: float | tuple[float, ...] = _f(
        0.0, "s·(units of u)", "η(0)", "trigger = dynamic: initial η ≥ 0; per-follower: a number or a list of 1 or N"
    )
    self_tau_min: float | tuple[float, ...] = _f(
        0.01,
        "s",
        "τ_min",
        "trigger = self: minimum inter-event time "
        "(rounded up to whole periods, at least one); per-follower: a number or a list of 1 or N",
    )
    self_tau_max: float | tuple[float, ...] = _f(
        0.5, "s", "τ_max", "trigger = self: longest inter-event time; per-follower: a number or a list of 1 or N"
    )
    self_gain: float | tuple[float, ...] = _f(
        1.0,
        "",
        "g",
        "trigger = self: next event when the predicted |π| reaches "
        "g·threshold (τ = g·thr/|κ̇| zero hold, √(2g·thr/|κ̈|) first-order); per-follower: a number or a list of 1 or N",
    )
    lowpass_omega: float = _f(50.0, "rad/s", "ω_f", "cut-off of the first-order low-pass filter on u (item 4)")
    rbf_nodes: int = _f(9, "", "p", "RBF nodes per network (Q_J and Q_h of every step)")
    rbf_width: float = _f(1.0, "", "b", "Gaussian width of every node: Q_l = exp(-‖χ - c_l‖²/b²)")
    rbf_span: float = _f(2.0, "", "c_l", "centres c_l = c̄_l (1,…,1), c̄_l uniform on [-span, span]")
    rbf_inputs: str = _f(
        "raw",
        "",
        "χ",
        "raw: every network is fed its signals as they are (the paper's literal "
        "reading) | scaled: each input times span/range, its range from the leader (max|y_r|, "
        "max|ẏ_r|, max|ÿ_r|) and the nominal inertia (docs/paper-map.md#rbf-inputs)",
    )
    identifier: bool = _f(
        True,
        "",
        "Ŵ_h",
        "false: the identifier laws (eq. 14) are switched off and Ŵ_h stays at w_identifier0 (the learning ablation)",
    )
    w_actor0: float = _f(
        0.6,
        "",
        "Ŵ_u(0)",
        "initial actor weights (every entry); non-zero, else the actor stays 0 forever (its law has no error term)",
    )
    w_critic0: float = _f(
        0.5, "", "Ŵ_c(0)", "initial critic weights (every entry); ≠ w_actor0 so the gap's decay shows"
    )
    w_identifier0: float = _f(0.0, "", "Ŵ_h(0)", "initial identifier weights (every entry)")
    kp: float = _f(400.0, "N·m/rad", "", "pd stand-in: proportional gain")
    kd: float = _f(60.0, "N·m·s/rad", "", "pd stand-in: derivative gain")

    def __post_init__(self) -> None:
        _one_of("controller", "kind", self.kind, CONTROLLER_KINDS)
        _one_of("controller", "trigger", self.trigger, TRIGGER_MODES)
        _one_of("controller", "switch", self.switch, SWITCH_READINGS)
        _one_of("controller", "input_gain", self.input_gain, INPUT_GAINS)
        _one_of("controller", "feedforward", self.feedforward, FEEDFORWARD)
        _one_of("controller", "dynamic_law", self.dynamic_law, DYNAMIC_LAWS)
        _one_of("controller", "bias_feedforward", self.bias_feedforward, BIAS_FEEDFORWARD)
        _one_of("controller", "scale", self.scale, SCALES)
        _number_or("controller", "nominal_inertia", self.nominal_inertia, NOMINAL_INERTIA_WORDS)
        _one_of("controller", "rbf_inputs", self.rbf_inputs, RBF_INPUTS)
        _one_of("controller", "hold", self.hold, HOLDS)
        _one_of("controller", "hold_slope", self.hold_slope, HOLD_SLOPES)
        _one_of("controller", "hold_slope_terms", self.hold_slope_terms, HOLD_SLOPE_TERMS)
        if self.hold_slope_terms != "all" and self.hold_slope != "feedforward":
            raise ConfigError(
                f"controller.hold_slope_terms = {self.hold_slope_terms!r} needs hold_slope = "
                f"'feedforward', got {self.hold_slope!r}"
            )
        if self.hold_slope == "feedforward" and (
            self.hold != "first-order" or self.feedforward != "known" or self.trigger == "self"
        ):
            raise ConfigError(
                f"controller.hold_slope = 'feedforward' needs hold = 'first-order' and feedforward = "
                f"'known' (not trigger = 'self'), got hold = {self.hold!r}, feedforward = "
                f"{self.feedforward!r}, trigger = {self.trigger!r}"
            )
        for name in (
            "upsilon",
            "lowpass_omega",
            "rbf_width",
            "rbf_span",
            "delta",
            "dyn_beta",
            "dyn_theta",
            "self_tau_min",
            "self_tau_max",
            "self_gain",
        ):
            for v in _each(getattr(self, name)):
                _positive("controller", name, v)
        for name in (
            "phi_u",
            "phi_c",
            "sigma",
            "H_g",
            "lam",
            "lam_bar",
            "lam_star",
            "rho",
            "rho_bar",
            "kp",
            "kd",
            "dyn_eta0",
        ):
            for v in _each(getattr(self, name)):
                _non_negative("controller", name, v)
        for name in PER_FOLLOWER_CONTROLLER:
            if isinstance(getattr(self, name), tuple) and not getattr(self, name):
                raise ConfigError(f"controller.{name} must hold at least one value, got []")
        lo, hi = _each(self.self_tau_min), _each(self.self_tau_max)
        if any(lo[i % len(lo)] > hi[i % len(hi)] for i in range(max(len(lo), len(hi)))):
            raise ConfigError(
                f"controller.self_tau_min = {self.self_tau_min!r} must be <= "
                f"controller.self_tau_max = {self.self_tau_max!r}"
            )

    def per_follower(self, name: str, n: int) -> tuple[float, ...]:
        """An ETC constant (a number or a per-follower list) as n values (a list of 1 or n entries,
        or one whose length divides n, repeated cyclically)."""
        v = _each(getattr(self, name))
        if n % len(v):
            raise ConfigError(f"controller.{name} has {len(v)} values for {n} followers (give 1 or {n})")
        return v * (n // len(v))
        for v in self.zeta:
            _positive("controller", "zeta", v)
        if not self.zeta:
            raise ConfigError("controller.zeta must hold at least one gain, got ()")
        if self.rbf_nodes < 1:
            raise ConfigError(f"controller.rbf_nodes must be >= 1, got {self.rbf_nodes!r}")


@dataclass(frozen=True)
class RecordConfig:
    """What a run writes besides config.toml and summary.json."""

    mcap: bool = _f(True, "", "", "write run.mcap")
    rerun: bool = _f(True, "", "", "write run.rrd")
    flush_every: float = _f(
        1.0,
        "s (simulated)",
        "",
        "flush points: every this many simulated seconds (a flush happens at one only if flush_wall has passed too)",
    )
    flush_wall: float = _f(
        2.0,
        "s (wall clock)",
        "",
        "flush at the first flush point at least this long after the previous flush "
        "(0: at every flush point); close always flushes. A SIGKILL loses at most "
        "the data since the last flush",
    )
    identifier_target: bool = _f(
        False,
        "",
        "h*_{i,k}",
        "also log the true h*_1, h*_2 of the paper's arm beside the "
        "identifier's ĥ_k (weights h_true_1/2; every follower must be models/arm.xml; "
        "docs/paper-map.md#identifier-target)",
    )
    every: int = _f(
        1,
        "control periods",
        "K",
        "write every K-th control period (0, K, 2K, ...) to run.mcap, run.rrd and --live; "
        "events are always all written",
    )

    def __post_init__(self) -> None:
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 1:
            raise ConfigError(f"record.every must be an integer >= 1, got {self.every!r}")
        _positive("record", "flush_every", self.flush_every)
        _non_negative("record", "flush_wall", self.flush_wall)


@dataclass(frozen=True)
class MetricsConfig:
    """How results are scored (paper Sec. IV)."""

    error: str = _f("y", "", "e_i", "y: e = y_i - y_r (default); z1: e = z_{i,1}")
    alpha: float = _f(0.3, "", "α", "K_u weight of K_trigger")
    beta: float = _f(0.6, "", "β", "K_u weight of K_track")
    gamma: float = _f(0.1, "", "γ", "K_u weight of K_control")
    settle_after: float = _f(2.0, "s", "", "transient excluded from 'RMS error after' (the paper's 2 s)")
    band: float = _f(0.05, "rad (or m)", "", "tracking tolerance band for the settling time")
    tracked_band: float = _f(
        0.2,
        "",
        "",
        "a follower 'tracked' when its run did not diverge and its RMS e after "
        "settle_after is at most this fraction of the reference amplitude (half the peak-to-"
        "peak of y_r after settle_after; metrics.band when y_r is constant)",
    )

    def __post_init__(self) -> None:
        _one_of("metrics", "error", self.error, ("y", "z1"))
        for name in ("alpha", "beta", "gamma", "settle_after"):
            _non_negative("metrics", name, getattr(self, name))
        _positive("metrics", "band", self.band)
        _positive("metrics", "tracked_band", self.tracked_band)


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
                    f"{section}.{name} must have 1 or scene.n_followers = {n} entries, got {len(value)}: {value!r}"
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


_SECTION_TYPES = {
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


def _coerce(where: str, tp: Any, value: Any) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert lists to tuples."""
    origin = typing.get_origin(tp)
    if set(typing.get_args(tp)) == {float, str}:  # a number or a word such as "auto" (checked by the section)
        return value if isinstance(value, str) else _coerce(where, float, value)
    if origin in (typing.Union, types.UnionType):  # float | tuple[float, ...]: a number or a list of numbers
        args = typing.get_args(tp)
        scalar = next(a for a in args if typing.get_origin(a) is not tuple)
        many = next(a for a in args if typing.get_origin(a) is tuple)
        return _coerce(where, many if isinstance(value, (list, tuple)) else scalar, value)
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
        _bounded(where, x)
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
        return tuple(_coerce(f"{where}[{k}]", args[0], v) for k, v in enumerate(value))
    raise TypeError(f"unsupported config type {tp!r} at {where}")  # pragma: no cover


def _section_from_dict(name: str, cls: type, data: Any) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"config section [{name}] must be a table, got {show(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"unknown key {name}.{show(unknown[0])[1:-1]} (known: {', '.join(sorted(fields))})")
    kwargs = {k: _coerce(f"{name}.{k}", hints[k], v) for k, v in data.items()}
    return cls(**kwargs)


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Build and validate a :class:`RunConfig` from nested dicts (as TOML parses)."""
    if not isinstance(data, dict):
        raise ConfigError(f"config must be a table, got {show(data)}")
    unknown = sorted(set(data) - set(_SECTION_TYPES))
    if unknown:
        raise ConfigError(f"unknown config section [{show(unknown[0])[1:-1]}] (known: {', '.join(_SECTION_TYPES)})")
    sections = {name: _section_from_dict(name, cls, data.get(name, {})) for name, cls in _SECTION_TYPES.items()}
    return RunConfig(**sections)


def to_dict(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """Nested plain dicts (tuples become lists) of every field, defaults included."""
    out: dict[str, dict[str, Any]] = {}
    for name in _SECTION_TYPES:
        section = getattr(cfg, name)
        out[name] = {f.name: _plain(getattr(section, f.name)) for f in dataclasses.fields(section)}
    return out


def _plain(v: Any) -> Any:
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")  # pragma: no cover


def to_toml(cfg: RunConfig) -> str:
    """The resolved config as TOML (every field, so the file alone reproduces the run)."""
    lines = ["# etc-mujoco resolved run configuration", ""]
    for name, values in to_dict(cfg).items():
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in values.items())
        lines.append("")
    return "\n".join(lines)


def nesting_depth(text: str) -> int:
    """Deepest bracket/brace nesting of TOML text, ignoring brackets inside strings and comments.

    A cheap linear scan run before :mod:`tomllib`, whose recursive parser would otherwise hit
    Python's recursion limit on input like 5000 nested arrays (a RecursionError, not a message).
    """
    depth = deepest = 0
    quote = ""
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth -= 1
        i += 1
    return deepest


def parse_value(text: str, key: str = "value") -> Any:
    """Parse the right-hand side of ``--set key=value`` as one TOML value; a bare word is a string.

    Raises :class:`ConfigError` naming ``key`` for text nested deeper than :data:`MAX_NESTING` or
    text that is more than one value (``1\n[bogus]\nx=1`` would otherwise add a table).
    """
    depth = nesting_depth(text)
    if depth > MAX_NESTING:
        raise ConfigError(f"--set {key}: the value is nested {depth} levels deep (at most {MAX_NESTING})")
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        if "\n" in text or "\r" in text:
            raise ConfigError(
                f"--set {key}: the value spans several lines and is not one TOML value: {show(text)}"
            ) from None
        return text
    if set(parsed) != {"v"}:
        raise ConfigError(
            f"--set {key}: the value must be one TOML value, got extra keys or tables "
            f"({', '.join(map(show, sorted(set(parsed) - {'v'})))}) in {show(text)}"
        )
    return parsed["v"]


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["sim.seed=3", ...]`` → ``{"sim.seed": 3, ...}``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects section.key=value, got {show(item)}")
        out[key.strip()] = parse_value(text.strip(), key.strip())
    return out


def _exists(path: Path) -> bool:
    """``path.exists()``, False for a name the OS cannot even look up (too long, NUL, ...)."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML table in ``path``; any failure is one ConfigError naming ``what`` and the file
    (missing, a directory, unreadable, not UTF-8, nested deeper than :data:`MAX_NESTING`, not TOML)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise ConfigError(f"{what} not found: {show(str(path))[1:-1]}") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} is a directory, not a TOML file: {path}") from None
    except (OSError, ValueError) as exc:  # name too long, permission denied, NUL in the name
        raise ConfigError(
            f"{what} {show(str(path))[1:-1]} cannot be read: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path} is not UTF-8 text") from None
    depth = nesting_depth(text)
    if depth > MAX_NESTING:
        raise ConfigError(f"{what} {path} nests arrays/tables {depth} levels deep (at most {MAX_NESTING})")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from None
    except RecursionError:  # pragma: no cover - nesting_depth refuses such input first
        raise ConfigError(f"{what} {path} is nested too deeply") from None


def resolve_path(path: str | Path, base: Path | None = None) -> Path:
    """An absolute path: as given if absolute, else relative to ``base`` if the file exists there,
    else relative to :data:`DATA_ROOT` (so ``models/arm.xml`` works from any directory, installed or not)."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    if base is not None and _exists(base / p):
        return (base / p).resolve()
    if _exists(Path.cwd() / p):
        return (Path.cwd() / p).resolve()
    return (DATA_ROOT / p).resolve()


def load_preset(name: str) -> dict[str, Any]:
    """The ``[controller]`` table of ``controllers/<name>.toml`` (or of a path to a TOML file)."""
    path = Path(name) if name.endswith(".toml") else CONTROLLERS_DIR / f"{name}.toml"
    if not _exists(path):
        known = sorted(p.stem for p in CONTROLLERS_DIR.glob("*.toml"))
        raise ConfigError(f"unknown controller preset {show(name)} (known: {', '.join(known)})")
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
        base = path.resolve().parent
        data = read_toml(path, "config file")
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
            if isinstance(value, str) and value and not Path(value).is_absolute() and _exists(base / value):
                data[section] = dict(data[section])
                data[section][key] = str((base / value).resolve())
        models = data.get("scene", {}).get("models") if isinstance(data.get("scene"), dict) else None
        if isinstance(models, list):  # per-follower models: the same rule, entry by entry
            data["scene"] = dict(data["scene"])
            data["scene"]["models"] = [
                str((base / m).resolve())
                if isinstance(m, str) and m and not Path(m).is_absolute() and _exists(base / m)
                else m
                for m in models
            ]
    cfg = from_dict(data)
    if overrides:
        cfg = cfg.with_overrides(overrides)
    return cfg


#: Physics steps × followers one run may take without ``--force``: at the ~1–10 µs a follower's
#: physics step costs (docs/performance.md), 1e9 is between 20 minutes and hours of wall time.
MAX_FOLLOWER_STEPS_WITHOUT_FORCE = 1e9

#: Bytes per control period and follower the run keeps in memory: the trajectory's 21 float64
#: columns (y, ẏ, u, τ, applied, u*, κ, u_f, z₁, z₂, 8 weight norms, 3 disturbances) and 3 flags
#: (171 B), doubled for the temporaries of the summary's metrics.
BYTES_PER_PERIOD_FOLLOWER = 2 * 171

#: Bytes per follower of the composed scene (dm_control's MJCF tree, MjModel, MjData), measured
#: as peak RSS growth of building a 200-follower plant (~0.7 MB each) and rounded up.
BYTES_PER_FOLLOWER_SCENE = 1 << 20

#: Bytes per physics step of a control period and follower held by the period loop (3 disturbance
#: terms and the Wiener draw, float64).
BYTES_PER_SUBSTEP_FOLLOWER = 4 * 8

#: Bytes per physics step of a control period independent of N: the loop's three row views per
#: step and, for a period longer than the noise chunk, one array object per Wiener draw (measured:
#: 1e7 physics steps per period with 3 followers reached 7.3 GB RSS, ~240 B per step and follower).
BYTES_PER_SUBSTEP = 640


def available_memory() -> int | None:
    """Bytes of memory the system can give this process now (``MemAvailable``), ``None`` if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


def work_estimate(cfg: RunConfig, physics_dt: float | None = None) -> dict[str, float]:
    """What a run of ``cfg`` will cost, before anything is built.

    Args:
        physics_dt: the physics step [s] if known (``sim.physics_dt`` when > 0, else the model's
            timestep once compiled); ``None``: the sub-step terms are left out.

    Returns:
        ``periods``, ``substeps`` (per period, 0 if unknown), ``follower_steps`` (physics steps ×
        followers) and ``memory`` (bytes: trajectory, period buffers, scene).
    """
    n = cfg.scene.n_followers
    periods = cfg.sim.n_steps
    dt = physics_dt if physics_dt is not None else (cfg.sim.physics_dt or None)
    substeps = cfg.sim.control_dt / dt if dt else 0.0
    memory: float = periods * n * BYTES_PER_PERIOD_FOLLOWER + n * BYTES_PER_FOLLOWER_SCENE
    memory += substeps * (BYTES_PER_SUBSTEP + n * BYTES_PER_SUBSTEP_FOLLOWER)
    return {
        "periods": float(periods),
        "substeps": substeps,
        "follower_steps": periods * substeps * n,
        "memory": float(memory),
    }


def check_work(cfg: RunConfig, physics_dt: float | None = None, *, force: bool = False) -> dict[str, float]:
    """Refuse, with one :class:`ConfigError` line, a run that cannot fit in memory or finish.

    Two limits, both lifted by ``force`` (``--force``): the estimated memory
    (:func:`work_estimate`) must be below what the system has available now, and the physics
    steps × followers at most :data:`MAX_FOLLOWER_STEPS_WITHOUT_FORCE`. Returns the estimate.
    """
    est = work_estimate(cfg, physics_dt)
    if force:
        return est
    free = available_memory()
    if free is not None and est["memory"] > free:
        raise ConfigError(
            f"this run needs about {est['memory'] / 2**30:.3g} GiB of memory ({cfg.scene.n_followers} followers x "
            f"{est['periods']:.0f} control periods"
            + (f" x {est['substeps']:.3g} physics steps per period" if est["substeps"] else "")
            + f"), more than the {free / 2**30:.3g} GiB available; reduce scene.n_followers, sim.duration or "
            "raise sim.physics_dt, or pass --force"
        )
    if est["follower_steps"] > MAX_FOLLOWER_STEPS_WITHOUT_FORCE:
        raise ConfigError(
            f"this run takes {est['follower_steps']:.3g} physics steps x followers ({est['substeps']:.3g} physics "
            f"steps per control period of {cfg.sim.control_dt!r} s, {est['periods']:.0f} periods, "
            f"{cfg.scene.n_followers} followers), more than {MAX_FOLLOWER_STEPS_WITHOUT_FORCE:.0e}: hours of "
            "wall time; raise sim.physics_dt, or pass --force"
        )
    return est


def field_docs() -> list[tuple[str, str, str, str, str]]:
    """(``section.key``, default, unit, symbol, doc) for every field: the documentation table."""
    rows = []
    for name, cls in _SECTION_TYPES.items():
        for f in dataclasses.fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
            rows.append(
                (
                    f"{name}.{f.name}",
                    _toml_value(_plain(default)),
                    f.metadata.get("unit", ""),
                    f.metadata.get("symbol", ""),
                    f.metadata.get("doc", ""),
                )
            )
    return rows


def field_docs_markdown() -> str:
    """docs/config.md: every field as a markdown table (kept in sync by a test)."""
    lines = [
        "# Configuration reference",
        "",
        "Generated from `etc_mujoco/config.py` (`etc-mujoco config --doc --markdown`); a test keeps it in sync.",
        "Defaults are the paper's Section IV scenario; the `[controller]` defaults are the `paper` preset.",
        "",
        "| key | default | unit | paper symbol | meaning |",
        "|---|---|---|---|---|",
    ]
    for key, default, unit, symbol, doc in field_docs():
        cell = lambda x: x.replace("|", "\\|")  # noqa: E731
        lines.append(f"| `{key}` | `{cell(default)}` | {cell(unit)} | {cell(symbol)} | {cell(doc)} |")
    return "\n".join(lines) + "\n"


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
    "from_dict",
    "to_dict",
    "to_toml",
    "parse_overrides",
    "parse_value",
    "resolve_path",
    "field_docs",
    "ROOT",
    "MODELS_DIR",
    "CONTROLLERS_DIR",
    "DATA_ROOT",
    "default_logs_dir",
    "MAX_DURATION_WITHOUT_FORCE",
    "MAX_ABS_VALUE",
    "check_work",
    "work_estimate",
    "show",
]
