"""The frozen ``[controller]`` section: the control law, trigger, hold and learning constants."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ..errors import ConfigError
from .checks import check_non_negative, check_number_or, check_one_of, check_positive
from .sections import setting

CONTROLLER_KINDS = ("optimal", "non-optimal", "pd")
#: The tail of every per-follower constant's doc (docs/config.md).
_PER_FOLLOWER_DOC = "; per-follower: a number or a list of 1 or N"


def _per_follower(default: float, unit: str, symbol: str, doc: str) -> Any:
    """A field that may be one number for every follower or a list of 1 or N (an ETC constant)."""
    return setting(default, unit, symbol, doc + _PER_FOLLOWER_DOC, per_follower=True)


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
IDENTIFIER_LAWS = ("paper", "gradient", "prediction")
IDENTIFIER_BASES = ("rbf", "linear", "rbf+linear", "bias")
IDENTIFIER_STEPS = ("all", "last")


@dataclass(frozen=True)
class ControllerConfig:
    """The paper's controller (eqs. 2, 12–19) and its open choices; defaults = published values."""

    preset: str = setting("paper", "", "", "name of the preset in controllers/ this config started from")
    kind: str = setting("optimal", "", "", "optimal (eqs. 12–16) | non-optimal (no actor–critic) | pd (stand-in)")
    trigger: str = setting(
        "hybrid",
        "",
        "",
        "hybrid (eq. 17) | continuous | fixed (λ only) | relative (ϱ|u|+λ* only) | "
        "dynamic (Girard's rule on eq. 17's thresholds) | self (self-triggered); docs/paper-map.md#variants",
    )
    hold: str = setting(
        "zero",
        "",
        "",
        "what the actuator applies between events: zero (the paper: κ at the last event) | "
        "first-order (κ_s + s_s (t − t_s), slope s_s transmitted with κ_s); docs/paper-map.md#variants",
    )
    hold_slope: str = setting(
        "kappa",
        "",
        "s_s",
        "hold = first-order: the transmitted slope — kappa: (κ_s − κ_{s−1})/h | "
        "feedforward: κ's rate along the known feed-forward's derivative only (needs feedforward = "
        "known); docs/paper-map.md#first-order-hold",
    )
    hold_slope_terms: str = setting(
        "all",
        "",
        "ḟ",
        "hold_slope = feedforward: all (the whole known feed-forward's "
        "derivative, measured terms by backward differences) | leader (only b_i y⃛_r/η_i, "
        "exact); docs/paper-map.md#first-order-hold",
    )
    switch: str = setting(
        "equations", "", "", "equations: fixed threshold when |u| < H_g (eq. 17); prose: the opposite"
    )
    input_gain: str = setting("torque", "", "", "torque: u is the joint torque; inertia: torque = nominal_inertia · u")
    nominal_inertia: float | str = setting(
        10.5,
        "kg·m² (or kg)",
        "𝓘",
        "nominal inertia used when input_gain = "
        "inertia: a number, 'auto' (the joint's effective inertia 1/(M⁻¹)_jj from "
        "MuJoCo's mass matrix at the initial pose) or 'auto-period' (the same, "
        "re-evaluated every control period at the measured state)",
    )
    feedforward: str = setting(
        "none",
        "",
        "",
        "none: identifier learns u̇*_1 and ẏ_r terms; known: feed forward "
        "v_i = (Σa_ij ẏ_j + b_i ẏ_r)/η_i in u*_1 and its known derivative in u* (docs/paper-map.md)",
    )
    neighbour_accel_tau: float = setting(
        0.0,
        "s",
        "τ_a",
        "feedforward = known: time constant of a first-order low-pass on the neighbours' accelerations "
        "ÿ_j (backward differences of ẏ_j) in v̇_i; 0: unfiltered; docs/paper-map.md#accel-filter",
    )
    dynamic_law: str = setting(
        "literal", "", "", "eq. (19) as printed (literal) | signed: κ = (1+ϱ)(u* − ϱ̄ tanh(ϱ̄ z_n/Υ))"
    )
    bias_feedforward: str = setting(
        "none",
        "",
        "",
        "none | model: add the nominal model's own bias and passive forces "
        "(MuJoCo's qfrc_bias − qfrc_passive at the joint: gravity, Coriolis, springs, "
        "damping), evaluated every period at the measured state of the follower's model, to "
        "the torque (outside the event trigger; docs/models.md)",
    )
    scale: str = setting(
        "none",
        "",
        "",
        "none | auto: zeta is an upper bound lowered to √(a/A) and H_g, lam, lam_star, "
        "lam_bar, rho_bar, upsilon are fractions of ζ²A, with a the actuator's acceleration margin "
        "over the reference and A the reference amplitude (docs/models.md, controllers/generic.toml)",
    )
    zeta: tuple[float, ...] = setting((1.2,), "", "ζ_{i,k}", "error feedback gain per backstepping step")
    phi_u: float = setting(13.0, "", "φ_u", "actor gain")
    phi_c: float = setting(15.0, "", "φ_c", "critic gain")
    delta: float = setting(1.5, "", "δ", "identifier adaptation gain")
    sigma: float = setting(1.5, "", "σ", "identifier leakage")
    H_g: float | tuple[float, ...] = _per_follower(6.0, "controller units of u", "𝓗_g", "hybrid gate")
    rho: float | tuple[float, ...] = _per_follower(0.28, "", "ϱ", "relative threshold coefficient")
    rho_bar: float | tuple[float, ...] = _per_follower(3.0, "", "ϱ̄", "eq. (19) robustifying gain")
    upsilon: float | tuple[float, ...] = _per_follower(0.3, "", "Υ", "tanh smoothing width")
    lam: float | tuple[float, ...] = _per_follower(5.2, "controller units of u", "λ", "fixed threshold")
    lam_bar: float | tuple[float, ...] = _per_follower(3.0, "", "λ̄", "eq. (18) robustifying gain")
    lam_star: float | tuple[float, ...] = _per_follower(
        3.2,
        "controller units of u",
        "λ*",
        "offset of the relative threshold",
    )
    dyn_beta: float | tuple[float, ...] = _per_follower(
        5.0,
        "1/s",
        "β",
        "trigger = dynamic: decay rate of Girard's η, η_{k+1} = e^{−βh}η_k + h·m_k",
    )
    dyn_theta: float | tuple[float, ...] = _per_follower(
        1.0,
        "",
        "θ",
        "trigger = dynamic: event when η + θ·m ≤ 0 (m = threshold − |π|); "
        "θ → ∞ is the static rule; needs θ·e^{−βh} ≥ h",
    )
    dyn_eta0: float | tuple[float, ...] = _per_follower(
        0.0, "s·(units of u)", "η(0)", "trigger = dynamic: initial η ≥ 0"
    )
    self_tau_min: float | tuple[float, ...] = _per_follower(
        0.01,
        "s",
        "τ_min",
        "trigger = self: minimum inter-event time (rounded up to whole periods, at least one)",
    )
    self_tau_max: float | tuple[float, ...] = _per_follower(
        0.5, "s", "τ_max", "trigger = self: longest inter-event time"
    )
    self_gain: float | tuple[float, ...] = _per_follower(
        1.0,
        "",
        "g",
        "trigger = self: next event when the predicted |π| reaches "
        "g·threshold (τ = g·thr/|κ̇| zero hold, √(2g·thr/|κ̈|) first-order)",
    )
    hold_lead: float | tuple[float, ...] = _per_follower(
        0.0,
        "s",
        "L",
        "hold = zero: an event transmits κ led L along hold_slope's slope, κ + clip(s·L, ±0.9·threshold) "
        "(still one value; 0: κ, the paper); docs/paper-map.md#hold-lead",
    )
    lowpass_omega: float = setting(50.0, "rad/s", "ω_f", "cut-off of the first-order low-pass filter on u (item 4)")
    rbf_nodes: int = setting(9, "", "p", "RBF nodes per network (Q_J and Q_h of every step)")
    rbf_width: float = setting(1.0, "", "b", "Gaussian width of every node: Q_l = exp(-‖χ - c_l‖²/b²)")
    rbf_span: float = setting(2.0, "", "c_l", "centres c_l = c̄_l (1,…,1), c̄_l uniform on [-span, span]")
    rbf_inputs: str = setting(
        "raw",
        "",
        "χ",
        "raw: every network is fed its signals as they are (the paper's literal "
        "reading) | scaled: each input times span/range, its range from the leader (max|y_r|, "
        "max|ẏ_r|, max|ÿ_r|) and the nominal inertia (docs/paper-map.md#rbf-inputs)",
    )
    identifier: bool = setting(
        True,
        "",
        "Ŵ_h",
        "false: the identifier laws (eq. 14) are switched off and Ŵ_h stays at w_identifier0 (the learning ablation)",
    )
    identifier_law: str = setting(
        "paper",
        "",
        "Ŵ̇_h",
        "paper: eq. (14), δ(φ z³ − σŴ) | gradient: δ(φ z − σŴ) (the standard gradient law, Γ = δ) | "
        "prediction: δ(φ ε/(1 + φᵀφ) − σŴ), ε the last step's equation error "
        "(needs identifier_steps = last); docs/paper-map.md#learning-study",
    )
    identifier_basis: str = setting(
        "rbf",
        "",
        "φ",
        "what ĥ_k is made of: rbf (the nodes Q_h,k) | linear (a constant and the network's "
        "inputs χ_k) | rbf+linear | bias (a constant only); docs/paper-map.md#learning-study",
    )
    identifier_steps: str = setting(
        "all", "", "", "all | last: which backstepping steps have an identifier (last: step 1's is off)"
    )
    identifier_gain: bool = setting(
        False,
        "",
        "ĝ",
        "true: the last step's ĥ also learns the input-gain error ŵ_g·u, solved for u* "
        "(u* ← u*/ĝ, ĝ = 1 + s_u ŵ_g); docs/paper-map.md#learning-study",
    )
    gain_bound: float = setting(2.0, "", "B", "identifier_gain: ĝ is kept in [1/B, B] by projection (B ≥ 1)")
    w_actor0: float = setting(
        0.6,
        "",
        "Ŵ_u(0)",
        "initial actor weights (every entry); non-zero, else the actor stays 0 forever (its law has no error term)",
    )
    w_critic0: float = setting(
        0.5, "", "Ŵ_c(0)", "initial critic weights (every entry); ≠ w_actor0 so the gap's decay shows"
    )
    w_identifier0: float = setting(0.0, "", "Ŵ_h(0)", "initial identifier weights (every entry)")
    kp: float = setting(400.0, "N·m/rad", "", "pd stand-in: proportional gain")
    kd: float = setting(60.0, "N·m·s/rad", "", "pd stand-in: derivative gain")

    def __post_init__(self) -> None:
        for name, words in _WORDS:  # nominal_inertia: a number or one of its words
            check = check_number_or if name == "nominal_inertia" else check_one_of
            check("controller", name, getattr(self, name), words)
        self._check_hold()
        self._check_numbers()
        if self.identifier_law == "prediction" and self.identifier_steps != "last":
            raise ConfigError(
                "controller.identifier_law = 'prediction' needs identifier_steps = 'last' (its equation "
                f"error is the last step's), got identifier_steps = {self.identifier_steps!r}"
            )
        if not self.gain_bound >= 1.0:
            raise ConfigError(f"controller.gain_bound must be >= 1, got {self.gain_bound!r}")

    def _check_hold(self) -> None:
        """A hold slope needs a hold that uses it (first-order, or a led zero hold), the known feed-forward
        (``feedforward`` slope) and a monitored trigger; a lead needs the zero hold."""
        led = any(v > 0 for v in _each(self.hold_lead))
        if led and self.hold != "zero":
            raise ConfigError(f"controller.hold_lead = {self.hold_lead!r} needs hold = 'zero', got {self.hold!r}")
        if self.hold_slope_terms != "all" and self.hold_slope != "feedforward":
            raise ConfigError(
                f"controller.hold_slope_terms = {self.hold_slope_terms!r} needs hold_slope = "
                f"'feedforward', got {self.hold_slope!r}"
            )
        if self.hold_slope == "feedforward" and (
            (self.hold != "first-order" and not led) or self.feedforward != "known" or self.trigger == "self"
        ):
            raise ConfigError(
                f"controller.hold_slope = 'feedforward' needs hold = 'first-order' (or hold_lead > 0) and feedforward = "
                f"'known' (not trigger = 'self'), got hold = {self.hold!r}, feedforward = "
                f"{self.feedforward!r}, trigger = {self.trigger!r}"
            )

    def _check_numbers(self) -> None:
        """Signs, non-empty lists, τ_min ≤ τ_max, at least one gain ζ and one RBF node."""
        for name in _POSITIVE:
            for v in _each(getattr(self, name)):
                check_positive("controller", name, v)
        for name in _NON_NEGATIVE:
            for v in _each(getattr(self, name)):
                check_non_negative("controller", name, v)
        for name in PER_FOLLOWER_CONTROLLER:
            if isinstance(getattr(self, name), tuple) and not getattr(self, name):
                raise ConfigError(f"controller.{name} must hold at least one value, got []")
        lo, hi = _each(self.self_tau_min), _each(self.self_tau_max)
        if any(lo[i % len(lo)] > hi[i % len(hi)] for i in range(max(len(lo), len(hi)))):
            raise ConfigError(
                f"controller.self_tau_min = {self.self_tau_min!r} must be <= "
                f"controller.self_tau_max = {self.self_tau_max!r}"
            )
        for v in self.zeta:
            check_positive("controller", "zeta", v)
        if not self.zeta:
            raise ConfigError("controller.zeta must hold at least one gain, got ()")
        if self.rbf_nodes < 1:
            raise ConfigError(f"controller.rbf_nodes must be >= 1, got {self.rbf_nodes!r}")

    def per_follower(self, name: str, n: int) -> tuple[float, ...]:
        """An ETC constant (a number or a per-follower list) as n values (a list of 1 or n entries,
        or one whose length divides n, repeated cyclically)."""
        v = _each(getattr(self, name))
        if n % len(v):
            raise ConfigError(f"controller.{name} has {len(v)} values for {n} followers (give 1 or {n})")
        return v * (n // len(v))


#: [controller] constants that may be a per-follower list (every ETC constant), in field order.
PER_FOLLOWER_CONTROLLER = tuple(f.name for f in fields(ControllerConfig) if f.metadata.get("per_follower"))
#: (field, its allowed words), checked in this order.
_WORDS = (
    ("kind", CONTROLLER_KINDS),
    ("trigger", TRIGGER_MODES),
    ("switch", SWITCH_READINGS),
    ("input_gain", INPUT_GAINS),
    ("feedforward", FEEDFORWARD),
    ("dynamic_law", DYNAMIC_LAWS),
    ("bias_feedforward", BIAS_FEEDFORWARD),
    ("scale", SCALES),
    ("nominal_inertia", NOMINAL_INERTIA_WORDS),
    ("rbf_inputs", RBF_INPUTS),
    ("hold", HOLDS),
    ("hold_slope", HOLD_SLOPES),
    ("hold_slope_terms", HOLD_SLOPE_TERMS),
    ("identifier_law", IDENTIFIER_LAWS),
    ("identifier_basis", IDENTIFIER_BASES),
    ("identifier_steps", IDENTIFIER_STEPS),
)
#: Constants that must be > 0 (every entry of a list) ...
_POSITIVE = (
    *("upsilon", "lowpass_omega", "rbf_width", "rbf_span", "delta"),
    *("dyn_beta", "dyn_theta", "self_tau_min", "self_tau_max", "self_gain"),
)
#: ... and >= 0.
_NON_NEGATIVE = (
    *("phi_u", "phi_c", "sigma", "H_g", "lam", "lam_bar", "lam_star"),
    *("rho", "rho_bar", "kp", "kd", "dyn_eta0", "hold_lead", "neighbour_accel_tau"),
)
