"""The controller interface the simulation loop talks to.

A controller is plain numpy: it never imports mujoco, rerun or mcap. The loop calls
:meth:`Controller.reset` once with the initial observation and then :meth:`Controller.step` once per
control period; whatever ``step`` returns in :attr:`ControlOutput.torque` is held (zero-order hold)
on the joints until the next period.

Shapes: ``N`` followers, ``n`` backstepping order (2 for a joint: position and velocity).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Trigger regimes, the values of :attr:`ControlOutput.mode`.
MODE_STATIC = 0  #: fixed threshold |π| ≥ λ (the paper's "static" column)
MODE_DYNAMIC = 1  #: relative threshold |π| ≥ ϱ|u| + λ* (the paper's "dynamic" column)
MODE_CONTINUOUS = 2  #: updated every period (the benchmark)
MODE_NAMES = ("static", "dynamic", "continuous")


@dataclass(frozen=True)
class Observation:
    """What every follower can measure at time ``t``, plus the leader's broadcast.

    Attributes:
        t: simulation time [s].
        y: joint positions x_{i,1}, shape ``(N,)`` [rad or m].
        y_dot: joint velocities x_{i,2}, shape ``(N,)`` [rad/s or m/s].
        y_r, y_r_dot, y_r_ddot: leader position and its exact derivatives (y_r, ẏ_r: the paper's
            Assumption 1; ÿ_r: known because the leader is a known function of time).
        inertia: effective inertia of each follower joint from the nominal model, ``(N,)``, when the
            controller asked for it (``nominal_inertia = "auto"``: at the initial pose;
            ``"auto-period"``: at this period's state); else ``None``.
        bias: the nominal model's bias feed-forward force per follower joint, ``(N,)``
            (``bias_feedforward = "model"``), else ``None``.
        y_r_dddot: the leader's jerk y⃛_r (exact; only the first-order hold's feed-forward slope reads
            it, docs/paper-map.md#first-order-hold; NaN when the caller does not provide it).
    """

    t: float
    y: FloatArray
    y_dot: FloatArray
    y_r: float
    y_r_dot: float
    y_r_ddot: float
    inertia: FloatArray | None = None
    bias: FloatArray | None = None
    y_r_dddot: float = float("nan")


@dataclass(frozen=True)
class NominalModel:
    """Numbers the loop derives from the follower models once, before the run (numpy only here).

    Attributes:
        inertia: effective inertia 1/(M⁻¹)_jj of each follower joint at the initial pose, ``(N,)``.
        force_limit: the actuator's symmetric force limit, ``(N,)`` (inf: unlimited).
        required_force: peak force the reference needs on the nominal model, ``(N,)``.
        amplitude: the reference's amplitude A (resolved ``leader.amplitude``) [rad or m].
    """

    inertia: FloatArray
    force_limit: FloatArray
    required_force: FloatArray
    amplitude: float


@dataclass
class ControlOutput:
    """One control period's result for all followers.

    Attributes:
        u: held control u_i of eq. (17), in controller units, ``(N,)``.
        torque: generalized force applied to each joint for the period, ``(N,)`` [N·m or N]
            (``u`` times the input gain).
        u_star: optimal control u*_i of eq. (16), ``(N,)``.
        kappa: ETC candidate κ_i of eqs. (18)/(19), ``(N,)``.
        u_f: low-pass filtered control, ``(N,)``.
        z: backstepping errors z_{i,1..n}, ``(N, n)``.
        triggered: whether an event fired this period, ``(N,)`` bool.
        mode: regime used for the trigger test this period (MODE_*), ``(N,)`` int.
        weights: weight norms per follower, e.g. ``"W_u_1"``, ``"W_c_2"``, ``"W_h_1"``,
            ``"gap_1"`` (‖Ŵ_u − Ŵ_c‖), each ``(N,)``.
        weight_block: optional ``(m, N)`` array whose rows *are* the first m values of ``weights``
            (the same arrays, in order), so a trajectory can store them in one assignment.
    """

    u: FloatArray
    torque: FloatArray
    u_star: FloatArray
    kappa: FloatArray
    u_f: FloatArray
    z: FloatArray
    triggered: npt.NDArray[np.bool_]
    mode: npt.NDArray[np.int8]
    weights: dict[str, FloatArray] = field(default_factory=dict)
    weight_block: FloatArray | None = None


def non_finite_state(out: ControlOutput) -> tuple[int, str, float] | None:
    """The first non-finite entry of a controller's state, or ``None`` when all of it is finite.

    Covers the errors z, u*, κ, the filtered u_f and every weight norm (a NaN or ±inf weight has a
    non-finite norm). The held torque is checked by the loop itself; this catches the case where the
    controller's state has blown up but the trigger keeps holding a finite u (a NaN κ never fires).
    One reduction per part when everything is finite (a few µs per period).

    Returns:
        (1-based follower, quantity, value), e.g. ``(1, "z_1", nan)`` or ``(2, "weight W_h_2", inf)``.
    """
    block = out.weight_block
    m = 0 if block is None else len(block)  # the first m weights are the rows of the block
    weights = list(out.weights.values())[m:] if m < len(out.weights) else []
    parts: list[FloatArray] = [out.z, out.u_star, out.kappa, out.u_f, *([block] if block is not None else []), *weights]
    # one sum per part, no concatenated copy (26 rows × N at N = 3000); only finite parts give a finite
    # total, and a total that overflowed falls through to the entry-by-entry search below (None)
    total = 0.0
    for part in parts:
        total += float(np.add.reduce(part, axis=None))
    if math.isfinite(total):
        return None
    named: list[tuple[str, FloatArray]] = [(f"z_{k + 1}", out.z[:, k]) for k in range(out.z.shape[1])]
    named += [("u*", out.u_star), ("kappa", out.kappa), ("u_f", out.u_f)]
    named += [(f"weight {name}", np.asarray(w)) for name, w in out.weights.items()]
    for name, arr in named:
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            return i + 1, name, float(arr[i])
    return None  # finite entries whose sum overflowed: huge, but not (yet) non-finite


class Controller(Protocol):
    """What the loop needs of a controller."""

    #: Backstepping order n (columns of :attr:`ControlOutput.z`).
    order: int
    #: Names of :attr:`ControlOutput.weights` in the order they are produced.
    weight_names: tuple[str, ...]

    def reset(self, obs: Observation) -> None:
        """Start from the initial observation (weights to their initial values, counters to 0)."""

    def step(self, obs: Observation) -> ControlOutput:
        """One control period: errors, networks, candidate κ, trigger test, held u."""
        ...

    def summary(self) -> dict[str, object]:
        """Per-follower counters at the end of a run (static, dynamic, total events, ...)."""
        ...


@dataclass(frozen=True)
class Needs:
    """What a controller kind needs from the loop beyond the measurements of :class:`Observation`.

    Attributes:
        model_terms: the nominal model's terms its config may ask for — the effective inertia
            (``nominal_inertia = "auto"`` / ``"auto-period"``) and the bias force
            (``bias_feedforward = "model"``) in :class:`Observation`.
        conditions: the paper's parameter conditions (:func:`~.conditions.check_conditions`) apply.
        identifiers: it has identifier networks ĥ whose true target h* a run can log beside them
            (``record.identifier_target``).
    """

    model_terms: bool = False
    conditions: bool = False
    identifiers: bool = False


#: Builds a controller: ``make(cfg, adjacency, pinning, control_dt, *, ranges, nominal)``
#: (the arguments of :func:`etc_mujoco.control.make_controller`).
ControllerFactory = Callable[..., Controller]


@dataclass(frozen=True)
class ControllerKind:
    """A registered ``controller.kind``: how it is built and what it needs from the loop."""

    make: ControllerFactory
    needs: Needs


#: Every controller kind by its config word (``controller.kind``); holds exactly
#: :data:`~etc_mujoco.config.CONTROLLER_KINDS` once :mod:`etc_mujoco.control` is imported
#: (tests/test_control_controller.py::test_every_kind_is_registered).
CONTROLLERS: dict[str, ControllerKind] = {}


def register_controller(name: str, needs: Needs) -> Callable[[ControllerFactory], ControllerFactory]:
    """Decorator: make the function the factory of ``controller.kind = name`` (docs/extending.md)."""

    def add(make: ControllerFactory) -> ControllerFactory:
        CONTROLLERS[name] = ControllerKind(make, needs)
        return make

    return add


def needs_of(kind: str) -> Needs:
    """What the controller kind ``kind`` needs from the loop (:class:`Needs`)."""
    return CONTROLLERS[kind].needs
