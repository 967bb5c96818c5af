"""The one simulation loop: observe → control → actuate → step → record.

:func:`simulate` builds a run (:func:`~etc_mujoco.sim.build.build_run`) and runs it in memory;
:func:`run_loop` is the loop itself, shared with :func:`~etc_mujoco.sim.recorded.run`. Divergence
checks stop it with a partial trajectory; a deferred Ctrl-C (:mod:`etc_mujoco.runtime.interrupts`) stops
it between periods.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import numpy.typing as npt

from ..config import RunConfig
from ..control.base import Controller, ControlOutput, Observation, needs_of, non_finite_state
from ..errors import DivergenceError, ParameterConditionWarning
from ..plant.follower_index import FollowerIndex
from ..plant.plant import Plant
from ..plant.ranges import start_positions
from ..records import StepRecord
from ..runtime.interrupts import StopRequest, deferred_interrupts
from .build import RunParts, build_run, initial_positions
from .summary import divergence_cause, summarize
from .trajectory import FloatArray, RunResult, Trajectory

if TYPE_CHECKING:
    from ..plant.nominal import Resolution
    from ..recording.factory import Recorder

#: |u| above which a controller output counts as exploding [controller units].
U_EXPLODE = 1e9


def simulate(
    cfg: RunConfig,
    *,
    base: Path | None = None,
    recorder: "Recorder | None" = None,
    controller: Controller | None = None,
    strict: bool = False,
    progress: Callable[[float, float], None] | None = None,
    plant: Plant | None = None,
    force: bool = False,
    resolution: "Resolution | None" = None,
) -> RunResult:
    """Run ``cfg`` in memory.

    Args:
        cfg: the run configuration.
        base: folder relative paths in ``cfg`` resolve against (the config file's).
        recorder: receives one :class:`StepRecord` per period; it is *not* opened or closed here
            (:func:`run` does that, with the :class:`RunMeta`).
        controller: overrides the one ``cfg.controller`` describes (tests, stand-ins).
        strict: parameter-condition violations raise :class:`ConfigError` instead of warning.
        progress: called as ``progress(t, duration)`` about every simulated second.
        plant: a plant built for ``cfg`` already (its Generator seeded with ``sim.seed``).
        force: lift the work limits of :func:`~etc_mujoco.config.check_work` (``--force``).
        resolution: :func:`prepare` of that plant, when the caller has it (batched Monte Carlo).

    Returns:
        The trajectory (arrays ``(n_steps, N)`` per quantity) and the summary. Divergence (non-finite
        or exploding torque, non-finite controller state z/u*/κ/u_f/weights, non-finite or huge
        joint state, MuJoCo's warnings) and Ctrl-C stop the loop; the partial trajectory and a
        summary with ``status`` ``"diverged"``/``"interrupted"`` come back in the result (nothing is lost).

    Raises:
        ConfigError: a config, model or graph the run refuses (and, with ``strict``, a broken
            parameter condition); ModelError: a model file that cannot be a follower.
    """
    parts = build_run(
        cfg, base=base, strict=strict, controller=controller, plant=plant, force=force, resolution=resolution
    )
    for w in parts.warnings:
        warnings.warn(w, ParameterConditionWarning, stacklevel=2)
    return run_loop(cfg, parts, recorder=recorder, progress=progress)


def _leader(cfg: RunConfig, res: "Resolution") -> tuple[FloatArray, FloatArray, FloatArray]:
    """y_r, ẏ_r, ÿ_r at every t_k = k·Δt, ``(K,)`` each, in one numpy call (the same bits as the
    scalar ``k * dt``: elementwise ufuncs give an array the same values as a scalar); amplitude and
    offset as :func:`prepare` resolved them."""
    steps = cfg.sim.n_steps
    ref = res.reference(cfg.leader)
    values = ref(np.arange(steps) * cfg.sim.control_dt)
    yr, yrd, yrdd = (np.broadcast_to(np.asarray(a, float), (steps,)) for a in values)
    return yr, yrd, yrdd


def _leader_jerk(cfg: RunConfig, res: "Resolution") -> FloatArray:
    """y⃛_r at every t_k, ``(K,)`` (read only by ``controller.hold_slope = "feedforward"``)."""
    steps = cfg.sim.n_steps
    ref = res.reference(cfg.leader)
    return np.broadcast_to(np.asarray(ref.jerk(np.arange(steps) * cfg.sim.control_dt), float), (steps,))


def _check_torque(t: float, torque: FloatArray, abs_torque: FloatArray) -> None:
    """:class:`DivergenceError` naming the first follower whose torque is non-finite or above U_EXPLODE."""
    if (
        not np.maximum.reduce(abs_torque) <= U_EXPLODE
    ):  # one reduction (ndarray.max without its wrapper); NaN compares False
        bad = ~np.isfinite(torque) | (abs_torque > U_EXPLODE)
        i = int(np.flatnonzero(bad)[0])
        raise DivergenceError(t, i + 1, "control torque", float(torque[i]))


def _check_state(t: float, out: ControlOutput) -> None:
    """:class:`DivergenceError` when the controller's state (z, u*, κ, u_f, weights) is non-finite,
    even if the torque it holds is not: a NaN κ never fires the trigger again."""
    bad = non_finite_state(out)
    if bad is not None:
        raise DivergenceError(t, *bad)


class _FlushClock:
    """Flush points every ``record.flush_every`` simulated seconds; a flush happens at one only when
    ``record.flush_wall`` wall seconds have passed since the last (rerun's send_columns cost is per
    call, so a fast run flushes a few large blocks; a slow one still flushes every flush_every)."""

    def __init__(self, cfg: RunConfig) -> None:
        self.every = max(1, int(round(cfg.record.flush_every / cfg.sim.control_dt)))
        self.wall = cfg.record.flush_wall
        self.last = time.perf_counter()

    def due(self, k: int) -> bool:
        """Whether to flush after period ``k``."""
        return (k + 1) % self.every == 0 and time.perf_counter() - self.last >= self.wall

    def flushed(self) -> None:
        self.last = time.perf_counter()


class _Observer:
    """The :class:`Observation` of period k: the plant's state, the leader's row k (computed for all
    periods at once), and the model terms (inertia, bias) the controller config asks for."""

    def __init__(self, cfg: RunConfig, parts: RunParts) -> None:
        res, c = parts.resolution, cfg.controller
        self.plant = parts.plant
        self.yr, self.yrd, self.yrdd = _leader(cfg, res)
        model = needs_of(c.kind).model_terms  # the controller kind reads the nominal model's terms
        self.inertia_period = model and c.nominal_inertia == "auto-period"  # the model's, every period
        self.bias_on = model and c.bias_feedforward == "model"
        self.inertia_const = res.inertia0 if model and c.nominal_inertia == "auto" else None
        self.yrddd = _leader_jerk(cfg, res)

    def __call__(self, k: int, t: float) -> Observation:
        y, yd = self.plant.observe()
        inertia, bias = self.plant.nominal_terms() if (self.inertia_period or self.bias_on) else (None, None)
        return Observation(
            t=t,
            y=y,
            y_dot=yd,
            y_r=self.yr[k],
            y_r_dot=self.yrd[k],
            y_r_ddot=self.yrdd[k],
            inertia=inertia if self.inertia_period else self.inertia_const,
            bias=bias if self.bias_on else None,
            y_r_dddot=self.yrddd[k],
        )


def saturated(applied: FloatArray, torque: FloatArray) -> npt.NDArray[np.bool_]:
    """Where the joint force MuJoCo applied differs from the commanded one (actuator/joint limits)."""
    return np.abs(applied - torque) > 1e-9 * np.maximum(1.0, np.abs(torque))


class _Recorded:
    """Period k stepped for the recorders: the geoms' poses before the step, the period's
    saturation, one :class:`StepRecord` handed over whole (a second Ctrl-C waits for it) and the
    flushes of the :class:`_FlushClock`."""

    def __init__(self, cfg: RunConfig, plant: Plant, recorder: "Recorder", stop: StopRequest) -> None:
        self.plant, self.recorder, self.stop = plant, recorder, stop
        self.flush = _FlushClock(cfg)
        self.every = max(1, int(cfg.record.every))  # the recorders draw only every K-th period
        self.no_geoms = (np.zeros((0, 3)), np.zeros((0, 9)))

    def step(self, k: int, t: float, obs: Observation, out: ControlOutput, traj: Trajectory) -> None:
        gpos, gmat = self.plant.geom_poses() if k % self.every == 0 else self.no_geoms
        dist = self.plant.step_period(t)
        sat = saturated(dist["applied"], out.torque)
        traj.store(k, obs, out, dist, sat)
        self.stop.shield += 1  # a second Ctrl-C waits until the period is recorded whole
        self.recorder.record(
            StepRecord(
                t=t,
                obs=obs,
                out=out,
                disturbance=dist,
                applied=dist["applied"],
                saturated=sat,
                geom_xpos=gpos,
                geom_xmat=gmat,
            )
        )
        if self.flush.due(k):
            self.recorder.flush()
            self.flush.flushed()
        self.stop.shield -= 1


def run_loop(
    cfg: RunConfig,
    parts: RunParts,
    *,
    recorder: "Recorder | None" = None,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """The loop of :func:`simulate` and :func:`~etc_mujoco.sim.run`: observe → control → actuate → step → record."""
    plant, ctrl = parts.plant, parts.controller
    y0, _ = start_positions(plant, initial_positions(cfg))  # its notes were said by prepare
    plant.reset(y0, np.asarray(cfg.per_follower("scene", "theta_dot0")))
    steps, dt = cfg.sim.n_steps, cfg.sim.control_dt
    observe = _Observer(cfg, parts)
    traj = Trajectory.empty(steps, plant.n, ctrl.order, tuple(ctrl.weight_names))
    progress_every = max(1, int(round(1.0 / dt)))
    status, error = "ok", ""
    divergence: dict | None = None
    wall0 = time.perf_counter()
    t = 0.0
    stop_guard = deferred_interrupts()  # SIGINT/SIGTERM stop the loop between periods, files intact
    stop = stop_guard.__enter__()
    recorded = None if recorder is None else _Recorded(cfg, plant, recorder, stop)
    plant.interrupt_check = lambda: stop.requested  # a period of many physics steps polls it
    try:
        for k in range(steps):
            t = k * dt
            if stop.requested:
                raise KeyboardInterrupt
            obs = observe(k, t)
            if k == 0:
                ctrl.reset(obs)
            out = ctrl.step(obs)
            _check_torque(t, out.torque, np.abs(out.torque))
            _check_state(t, out)
            plant.command(out.torque)
            if recorded is None:  # saturation is computed for all periods at once after the loop
                traj.store(k, obs, out, plant.step_period(t), None)
            else:
                recorded.step(k, t, obs, out, traj)
                if stop.escape:
                    t = (k + 1) * dt  # period k is recorded whole: the run ends after it
                    raise KeyboardInterrupt
            if progress is not None and (k + 1) % progress_every == 0:
                progress((k + 1) * dt, cfg.sim.duration)
    except DivergenceError as exc:
        status, error, divergence = "diverged", *_diverged(exc, traj, plant.index)
    except KeyboardInterrupt:
        status, error = "interrupted", f"interrupted at t = {t:.4f} s ({stop.signal or 'KeyboardInterrupt'})"
    finally:
        stop.shield = 0
        plant.interrupt_check = None
        stop_guard.__exit__(None, None, None)
    wall = time.perf_counter() - wall0
    return _result(cfg, parts, traj, status, error, divergence, wall=wall, recorded=recorded is not None)


def _diverged(exc: DivergenceError, traj: Trajectory, index: FollowerIndex) -> tuple[str, dict]:
    """The error line of a divergence (with its likely cause, in the diverged follower's force unit,
    unless the torque itself exploded) and summary.json's ``divergence``: t [s], 1-based follower,
    quantity, value."""
    i = (exc.follower or 1) - 1
    joint_type = index.joint_types[i] if index.joint_types else index.joint_type
    cause = "" if exc.quantity == "control torque" else divergence_cause(traj, exc.follower, joint_type)
    return str(exc) + cause, {"t": exc.t, "follower": exc.follower, "quantity": exc.quantity, "value": exc.value}


def _result(
    cfg: RunConfig,
    parts: RunParts,
    traj: Trajectory,
    status: str,
    error: str,
    divergence: dict | None,
    *,
    wall: float,
    recorded: bool,
) -> RunResult:
    """The trajectory's filled rows (saturation for all periods at once if the loop did not record
    it per period) and their summary."""
    res = parts.resolution
    traj = traj.trimmed()
    if not recorded:
        traj.saturated[:] = saturated(traj.applied, traj.torque)
    summary = summarize(
        cfg,
        traj,
        parts.controller,
        parts.plant,
        status=status,
        error=error,
        warnings=res.notes + res.messages + parts.warnings,
        wall=wall,
        resolution=res,
    )
    if divergence is not None:
        summary["divergence"] = divergence  # t [s], 1-based follower, quantity, value
    return RunResult(config=cfg, trajectory=traj, summary=summary, status=status, error=error)


__all__ = ["simulate", "run_loop", "saturated", "U_EXPLODE"]
