"""The one simulation loop: observe → control → actuate → step → record.

:func:`simulate` runs a configured scene in memory and returns a :class:`RunResult` (trajectory
arrays and the summary); :func:`run` does the same inside a new run directory with
``config.toml``, ``summary.json`` and the recordings (directories: :mod:`etc_mujoco.runtime.rundir`;
deferred Ctrl-C: :mod:`etc_mujoco.runtime.interrupts`).

Timing: the controller runs at ``t_k = k · control_dt``, k = 0 … K−1 (K = duration / control_dt,
the paper's 1500 "continuous counts"); its torque is held (zero-order hold) for the
``control_dt / physics_dt`` physics steps of the period. Row k of the trajectory is the state the
controller saw at ``t_k`` and what it decided.

Modules, one job each (imports point down the list):

* :mod:`~etc_mujoco.sim.trajectory` — :class:`Trajectory`, :class:`RunResult` (what a run produced);
* :mod:`~etc_mujoco.sim.build` — :func:`build_run` and its pieces (plant, graph, controller, the
  pre-run check), shared by :func:`simulate` and :func:`run`;
* :mod:`~etc_mujoco.sim.summary` — summary.json: :func:`summarize`, tracking verdict, divergence cause;
* :mod:`~etc_mujoco.sim.loop` — :func:`simulate` and :func:`run_loop`, the loop and its checks;
* :mod:`~etc_mujoco.sim.recorded` — :func:`run`: the run directory, recorders, failure summaries.
"""

from .build import (
    RunParts,
    build_controller,
    build_run,
    condition_warnings,
    initial_positions,
    make_graph,
    nominal_model,
    prepare,
)
from .loop import U_EXPLODE, run_loop, saturated, simulate
from .recorded import DISK_CHECK_PERIODS, run, run_meta
from .summary import divergence_cause, summarize, tracking
from .trajectory import RunResult, Trajectory

__all__ = [
    "simulate",
    "run",
    "build_run",
    "run_loop",
    "RunParts",
    "RunResult",
    "Trajectory",
    "make_graph",
    "initial_positions",
    "build_controller",
    "nominal_model",
    "prepare",
    "condition_warnings",
    "saturated",
    "summarize",
    "tracking",
    "divergence_cause",
    "run_meta",
    "U_EXPLODE",
    "DISK_CHECK_PERIODS",
]
