"""What one run is made of: :func:`build_run` builds and checks plant, graph and controller of a
config (shared by :func:`~etc_mujoco.sim.simulate` and :func:`~etc_mujoco.sim.run`) before
anything runs; the pieces (:func:`make_graph`, :func:`initial_positions`, :func:`prepare`,
:func:`build_controller`) serve the batched Monte Carlo and the benchmark too."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..config import RunConfig
from ..control.base import Controller
from ..errors import ConfigError
from ..plant.plant import Plant
from ..problem.graph import Graph, build as build_graph
from .trajectory import FloatArray

if TYPE_CHECKING:
    from ..control import NominalModel
    from ..plant.nominal import Resolution


def make_graph(cfg: RunConfig, base: Path | None = None) -> Graph:
    g = cfg.graph
    file = g.file
    if file and not Path(file).is_absolute() and base is not None:
        file = str(base / file)
    return build_graph(
        g.kind,
        cfg.scene.n_followers,
        adjacency=g.adjacency,
        pinning=g.pinning,
        file=file,
        pinned=g.pinned,
        rng=np.random.default_rng([cfg.sim.seed, 1]),
    )


def initial_positions(cfg: RunConfig) -> FloatArray:
    """θ_i(0), ``(N,)``: ``scene.theta0`` broadcast, plus, when ``scene.theta0_spread`` = s > 0, a
    uniform draw U(−s, s) per follower from ``default_rng([sim.seed, 2])`` — its own stream, so the
    noise realisation of a seed is the same with or without a spread.
    """
    y0 = np.asarray(cfg.per_follower("scene", "theta0"), dtype=float)
    s = cfg.scene.theta0_spread
    if s > 0:
        y0 = y0 + np.random.default_rng([cfg.sim.seed, 2]).uniform(-s, s, y0.shape[0])
    return y0


def build_controller(
    cfg: RunConfig, graph: Graph, plant: Plant | None = None, resolution: "Resolution | None" = None
) -> Controller:
    """The controller ``cfg.controller`` describes, for ``graph``; with ``rbf_inputs = "scaled"`` its
    input ranges come from the run's leader, and ``record.identifier_target`` wraps it so that it
    also reports the true h* (:mod:`etc_mujoco.sim.identifier_target`; needs ``plant``). ``resolution``
    (:func:`prepare`) carries the model-derived numbers that ``nominal_inertia = "auto"``,
    ``bias_feedforward = "model"`` and ``scale = "auto"`` need."""
    from ..control import make_controller
    from ..control.scaling import run_input_ranges
    from .identifier_target import wrap_for_target

    ref = None if resolution is None else resolution.reference(cfg.leader)
    ranges = run_input_ranges(cfg, ref) if cfg.controller.rbf_inputs == "scaled" else None
    ctrl = make_controller(
        cfg.controller,
        graph.adjacency,
        graph.pinning,
        cfg.sim.control_dt,
        ranges=ranges,
        nominal=nominal_model(resolution),
        checked=isinstance(graph, Graph),
    )
    return wrap_for_target(cfg, ctrl, plant)


def nominal_model(resolution: "Resolution | None") -> "NominalModel | None":
    """What the controller gets of :func:`prepare`'s result (numpy arrays only)."""
    from ..control import NominalModel

    return (
        None
        if resolution is None
        else NominalModel(
            inertia=resolution.inertia0,
            force_limit=resolution.force_limit,
            required_force=resolution.required,
            amplitude=resolution.amplitude,
        )
    )


def prepare(cfg: RunConfig, plant: Plant) -> "Resolution":
    """Resolve the model-derived settings ("auto") and run the pre-run check (:mod:`etc_mujoco.plant.nominal`);
    the plant's Wiener intensities are set to the resolved ones."""
    from ..plant.nominal import resolve
    from ..plant.ranges import start_positions

    y0, notes = start_positions(plant, initial_positions(cfg))
    plant.notes += [n for n in notes if n not in plant.notes]
    res = resolve(cfg, plant, y0)
    if not np.array_equal(res.wiener, plant.wiener):
        plant.set_wiener(res.wiener)
    return res


def condition_warnings(cfg: RunConfig) -> list[str]:
    """The paper's parameter conditions that ``cfg.controller`` breaks (docs/paper-map.md#conditions); none for a
    controller kind they do not apply to (:attr:`~etc_mujoco.control.Needs.conditions`, e.g. PD)."""
    from ..control import check_conditions

    return list(check_conditions(cfg.controller))


@dataclass
class RunParts:
    """What one run is made of, built and checked by :func:`build_run` before anything runs.

    ``graph`` is ``None`` when the caller supplied the controller (it brings its own graph);
    ``warnings`` are the paper's parameter conditions the controller breaks, computed once;
    ``resolution`` what ``"auto"`` resolved to and the pre-run check's lines.
    """

    plant: Plant
    controller: Controller
    graph: Graph | None
    warnings: list[str]
    #: the model-derived settings and the pre-run check (:func:`prepare`)
    resolution: "Resolution"


def build_run(
    cfg: RunConfig,
    *,
    base: Path | None = None,
    strict: bool = False,
    controller: Controller | None = None,
    plant: Plant | None = None,
    force: bool = False,
    resolution: "Resolution | None" = None,
) -> RunParts:
    """Plant, graph and controller of ``cfg``, every input checked (model, graph, controller).

    With ``strict`` a broken parameter condition raises :class:`ConfigError`. A given
    ``controller`` or ``plant`` is used as is (no condition check for a given controller).
    ``force`` lifts the work limits of :func:`~etc_mujoco.config.check_work` (``--force``).
    """
    graph = make_graph(cfg, base) if controller is None else None  # cheap: a bad graph fails before the scene
    plant = plant if plant is not None else Plant(cfg, np.random.default_rng(cfg.sim.seed), base, force=force)
    warns = condition_warnings(cfg) if controller is None else []
    if warns and strict:
        raise ConfigError("controller parameters break the paper's conditions (--strict): " + "; ".join(warns))
    res = resolution if resolution is not None else prepare(cfg, plant)
    ctrl = controller if controller is not None else build_controller(cfg, graph, plant, res)  # type: ignore[arg-type]
    return RunParts(plant=plant, controller=ctrl, graph=graph, warnings=warns, resolution=res)


__all__ = [
    "RunParts",
    "build_run",
    "make_graph",
    "initial_positions",
    "build_controller",
    "nominal_model",
    "prepare",
    "condition_warnings",
]
