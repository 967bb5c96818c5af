"""The one simulation loop: observe → control → actuate → step → record.

:func:`simulate` runs a configured scene in memory and returns a :class:`RunResult` (trajectory
arrays and the summary); :func:`run` does the same inside a new run directory with
``config.toml``, ``summary.json`` and the recordings (directories: :mod:`etc_mujoco.rundir`;
deferred Ctrl-C: :mod:`etc_mujoco.interrupts`).

Timing: the controller runs at ``t_k = k · control_dt``, k = 0 … K−1 (K = duration / control_dt,
the paper's 1500 "continuous counts"); its torque is held (zero-order hold) for the
``control_dt / physics_dt`` physics steps of the period. Row k of the trajectory is the state the
controller saw at ``t_k`` and what it decided.
"""

from __future__ import annotations

import errno
import os
import time
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import numpy.typing as npt

from . import metrics
from .config import RunConfig, default_logs_dir
from .control.base import Controller, ControlOutput, Observation, non_finite_state
from .errors import ConfigError, DivergenceError, EtcError, ParameterConditionWarning
from .graph import Graph, build as build_graph
from .interrupts import deferred_interrupts
from .plant import Plant
from .records import RunMeta, StepRecord
from .reference import Reference
from .rundir import DiskWatch, finish_failed, new_run_dir, versions, write_json_atomic

FloatArray = npt.NDArray[np.float64]

if TYPE_CHECKING:  # the recorders pull in mcap and rerun: imported only where a run writes files
    from .control import NominalModel
    from .nominal import Resolution
    from .recording import Recorder
    from .recording_live import Live

#: Periods between two checks for a full disk while a run records (one statvfs call each).
DISK_CHECK_PERIODS = 8

#: |u| above which a controller output counts as exploding [controller units].
U_EXPLODE = 1e9


@dataclass
class Trajectory:
    """Every control period of a run; row k is time ``t[k]``. Shapes: ``(K,)`` or ``(K, N)``.

    ``z`` is ``(K, N, n)``; ``weights`` and ``disturbance`` map names to ``(K, N)`` arrays.
    Only the first ``length`` rows are filled when a run stopped early.
    """

    t: FloatArray
    y: FloatArray
    y_dot: FloatArray
    y_r: FloatArray
    y_r_dot: FloatArray
    u: FloatArray
    torque: FloatArray
    applied: FloatArray
    u_star: FloatArray
    kappa: FloatArray
    u_f: FloatArray
    z: FloatArray
    triggered: npt.NDArray[np.bool_]
    mode: npt.NDArray[np.int8]
    saturated: npt.NDArray[np.bool_]
    weights: dict[str, FloatArray]
    disturbance: dict[str, FloatArray]
    length: int = 0

    @classmethod
    def empty(cls, k: int, n: int, order: int, weight_names: tuple[str, ...]) -> "Trajectory":
        z = lambda: np.zeros((k, n))  # noqa: E731
        return cls(
            t=np.zeros(k),
            y=z(),
            y_dot=z(),
            y_r=np.zeros(k),
            y_r_dot=np.zeros(k),
            u=z(),
            torque=z(),
            applied=z(),
            u_star=z(),
            kappa=z(),
            u_f=z(),
            z=np.zeros((k, n, order)),
            triggered=np.zeros((k, n), bool),
            mode=np.zeros((k, n), np.int8),
            saturated=np.zeros((k, n), bool),
            weights={w: z() for w in weight_names},
            disturbance={d: z() for d in ("deterministic", "fault", "noise")},
        )

    def store(
        self,
        k: int,
        obs: Observation,
        out: ControlOutput,
        dist: dict[str, FloatArray],
        saturated: npt.NDArray[np.bool_] | None,
    ) -> None:
        """Fill row ``k`` (``saturated=None``: left for the caller to fill in bulk)."""
        self.t[k] = obs.t
        self.y[k], self.y_dot[k] = obs.y, obs.y_dot
        self.y_r[k], self.y_r_dot[k] = obs.y_r, obs.y_r_dot
        self.u[k], self.torque[k], self.applied[k] = out.u, out.torque, dist["applied"]
        self.u_star[k], self.kappa[k], self.u_f[k] = out.u_star, out.kappa, out.u_f
        self.z[k] = out.z
        self.triggered[k], self.mode[k] = out.triggered, out.mode
        if saturated is not None:
            self.saturated[k] = saturated
        for name, arr in self.weights.items():
            arr[k] = out.weights[name]
        for name, arr in self.disturbance.items():
            arr[k] = dist[name]
        self.length = k + 1

    def trimmed(self) -> "Trajectory":
        """A view holding only the filled rows."""
        k = self.length
        cut = lambda a: a[:k]  # noqa: E731
        return Trajectory(
            **{
                name: (
                    cut(v)
                    if isinstance(v, np.ndarray)
                    # type: ignore[arg-type]
                    else {kk: cut(vv) for kk, vv in v.items()}
                    if isinstance(v, dict)
                    else v
                )
                for name, v in self.__dict__.items()
            }
        )

    def error(self, kind: str = "y") -> FloatArray:
        """Tracking error e_i: ``"y"`` → y_i − y_r; ``"z1"`` → z_{i,1} (docs/paper-map.md#error-metric)."""
        return self.y - self.y_r[:, None] if kind == "y" else self.z[:, :, 0]


@dataclass
class RunResult:
    """What a run produced: status ``"ok"``, ``"diverged"`` or ``"interrupted"``."""

    config: RunConfig
    trajectory: Trajectory
    summary: dict
    status: str = "ok"
    run_dir: Path | None = None
    error: str = ""


# --------------------------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------------------------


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
    also reports the true h* (:mod:`etc_mujoco.identifier_target`; needs ``plant``). ``resolution``
    (:func:`prepare`) carries the model-derived numbers that ``nominal_inertia = "auto"``,
    ``bias_feedforward = "model"`` and ``scale = "auto"`` need."""
    from .control import make_controller
    from .control.scaling import run_input_ranges
    from .identifier_target import wrap_for_target

    ref = (
        None if resolution is None else Reference(cfg.leader, amplitude=resolution.amplitude, offset=resolution.offset)
    )
    ranges = run_input_ranges(cfg, ref) if cfg.controller.rbf_inputs == "scaled" else None
    ctrl = make_controller(
        cfg.controller,
        graph.adjacency,
        graph.pinning,
        cfg.sim.control_dt,
        ranges=ranges,
        nominal=nominal_model(resolution),
    )
    return wrap_for_target(cfg, ctrl, plant)


def nominal_model(resolution: "Resolution | None") -> "NominalModel | None":
    """What the controller gets of :func:`prepare`'s result (numpy arrays only)."""
    from .control import NominalModel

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
    """Resolve the model-derived settings ("auto") and run the pre-run check (:mod:`etc_mujoco.nominal`);
    the plant's Wiener intensities are set to the resolved ones."""
    from .nominal import resolve

    res = resolve(cfg, plant, initial_positions(cfg))
    if not np.array_equal(res.wiener, plant.wiener):
        plant.set_wiener(res.wiener)
    return res


def condition_warnings(cfg: RunConfig) -> list[str]:
    """The paper's parameter conditions that ``cfg.controller`` breaks (docs/paper-map.md#conditions); none for PD."""
    from .control import check_conditions

    return list(check_conditions(cfg.controller)) if cfg.controller.kind != "pd" else []


def saturated(applied: FloatArray, torque: FloatArray) -> npt.NDArray[np.bool_]:
    """Where the joint force MuJoCo applied differs from the commanded one (actuator/joint limits)."""
    return np.abs(applied - torque) > 1e-9 * np.maximum(1.0, np.abs(torque))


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


# --------------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------------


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

    Divergence (non-finite or exploding torque, non-finite controller state z/u*/κ/u_f/weights,
    non-finite or huge joint state, MuJoCo's warnings) and Ctrl-C stop the loop; the partial trajectory and a summary with
    ``status`` ``"diverged"``/``"interrupted"`` come back in the result (nothing is lost).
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
    ref = Reference(cfg.leader, amplitude=res.amplitude, offset=res.offset)
    values = ref(np.arange(steps) * cfg.sim.control_dt)
    yr, yrd, yrdd = (np.broadcast_to(np.asarray(a, float), (steps,)) for a in values)
    return yr, yrd, yrdd


def _leader_jerk(cfg: RunConfig, res: "Resolution") -> FloatArray:
    """y⃛_r at every t_k, ``(K,)`` (read only by ``controller.hold_slope = "feedforward"``)."""
    steps = cfg.sim.n_steps
    ref = Reference(cfg.leader, amplitude=res.amplitude, offset=res.offset)
    return np.broadcast_to(np.asarray(ref.jerk(np.arange(steps) * cfg.sim.control_dt), float), (steps,))


def _check_torque(t: float, torque: FloatArray, abs_torque: FloatArray) -> None:
    """:class:`DivergenceError` naming the first follower whose torque is non-finite or above U_EXPLODE."""
    if not abs_torque.max() <= U_EXPLODE:  # one reduction; NaN compares False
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
        self.inertia_period = c.kind != "pd" and c.nominal_inertia == "auto-period"  # the model's, every period
        self.bias_on = c.kind != "pd" and c.bias_feedforward == "model"
        self.inertia_const = res.inertia0 if c.kind != "pd" and c.nominal_inertia == "auto" else None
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


def run_loop(
    cfg: RunConfig,
    parts: RunParts,
    *,
    recorder: "Recorder | None" = None,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """The loop of :func:`simulate` and :func:`run`: observe → control → actuate → step → record."""
    plant, ctrl = parts.plant, parts.controller
    plant.reset(initial_positions(cfg), np.asarray(cfg.per_follower("scene", "theta_dot0")))
    steps, dt = cfg.sim.n_steps, cfg.sim.control_dt
    res = parts.resolution
    observe = _Observer(cfg, parts)
    traj = Trajectory.empty(steps, plant.n, ctrl.order, tuple(ctrl.weight_names))
    progress_every = max(1, int(round(1.0 / dt)))
    status, error = "ok", ""
    divergence: dict | None = None
    wall0 = time.perf_counter()
    flush = _FlushClock(cfg)
    t = 0.0
    stop_guard = deferred_interrupts()  # SIGINT/SIGTERM stop the loop between periods, files intact
    stop = stop_guard.__enter__()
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
            if recorder is None:  # saturation is computed for all periods at once after the loop
                traj.store(k, obs, out, plant.step_period(t), None)
            else:
                gpos, gmat = plant.geom_poses()
                dist = plant.step_period(t)
                sat = saturated(dist["applied"], out.torque)
                traj.store(k, obs, out, dist, sat)
                stop.shield += 1  # a second Ctrl-C waits until the period is recorded whole
                recorder.record(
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
                if flush.due(k):
                    recorder.flush()
                    flush.flushed()
                stop.shield -= 1
                if stop.escape:
                    t = (k + 1) * dt  # period k is recorded whole: the run ends after it
                    raise KeyboardInterrupt
            if progress is not None and (k + 1) % progress_every == 0:
                progress((k + 1) * dt, cfg.sim.duration)
    except DivergenceError as exc:
        cause = "" if exc.quantity == "control torque" else divergence_cause(traj, exc.follower, plant.index.joint_type)
        status, error = "diverged", str(exc) + cause
        divergence = {"t": exc.t, "follower": exc.follower, "quantity": exc.quantity, "value": exc.value}
    except KeyboardInterrupt:
        status, error = "interrupted", f"interrupted at t = {t:.4f} s ({stop.signal or 'KeyboardInterrupt'})"
    finally:
        stop.shield = 0
        plant.interrupt_check = None
        stop_guard.__exit__(None, None, None)
    wall = time.perf_counter() - wall0
    traj = traj.trimmed()
    if recorder is None:
        traj.saturated[:] = saturated(traj.applied, traj.torque)
    summary = summarize(
        cfg,
        traj,
        ctrl,
        plant,
        status=status,
        error=error,
        warnings=res.notes + res.messages + parts.warnings,
        wall=wall,
        resolution=res,
    )
    if divergence is not None:
        summary["divergence"] = divergence  # t [s], 1-based follower, quantity, value
    return RunResult(config=cfg, trajectory=traj, summary=summary, status=status, error=error)


def summarize(
    cfg: RunConfig,
    traj: Trajectory,
    ctrl: Controller,
    plant: Plant,
    *,
    status: str,
    error: str,
    warnings: list[str],
    wall: float,
    resolution: "Resolution | None" = None,
) -> dict:
    """The machine-readable result of a run (documented in README § summary.json)."""
    dt = cfg.sim.control_dt
    e = traj.error(cfg.metrics.error)
    per = metrics.per_follower(traj.t, e, traj.u, dt=dt, settle_after=cfg.metrics.settle_after, band=cfg.metrics.band)
    per["saturated_time"] = (traj.saturated.sum(axis=0) * dt).tolist()
    per["max_abs_torque"] = (np.abs(traj.applied).max(axis=0) if traj.length else np.zeros(plant.n)).tolist()
    ctrl_summary = ctrl.summary()
    followers = []
    for i in range(plant.n):
        row = {k: v[i] for k, v in per.items()}
        for key, val in ctrl_summary.items():
            if isinstance(val, (list, tuple)) and len(val) == plant.n:
                row[key] = val[i]
        row["follower"] = i + 1
        followers.append(row)
    sat_warn = [
        f"follower {i + 1} was saturated {s:.2f} s ({100 * s / max(traj.length * dt, dt):.0f} % of the run)"
        for i, s in enumerate(per["saturated_time"])
        if s > 0.05 * max(traj.length * dt, dt)
    ]
    verdict = tracking(cfg, traj, per, status, plant, resolution)
    for i, row in enumerate(followers):
        row.update({k: v[i] for k, v in verdict.items() if isinstance(v, list)})
    return {
        "status": status,
        "error": error,
        "t_reached": float(traj.length * dt),
        "duration": cfg.sim.duration,
        "seed": cfg.sim.seed,
        "config_hash": cfg.digest(),
        "controller": {"preset": cfg.controller.preset, "kind": cfg.controller.kind, "trigger": cfg.controller.trigger},
        "n_followers": plant.n,
        "joint_type": plant.index.joint_type,
        "control_dt": dt,
        "physics_dt": plant.physics_dt,
        "continuous_count": cfg.sim.n_steps,
        "error_definition": cfg.metrics.error,
        "followers": followers,
        "tracking": {"band": verdict["band"], "amplitude": verdict["amplitude"], "line": verdict["line"]},
        "reference": resolution.summary() if resolution is not None else {},
        "mean": {k: float(np.mean(v)) for k, v in per.items() if len(v)},
        "warnings": list(warnings) + sat_warn,
        "prerun": (resolution.notes + resolution.messages) if resolution is not None else [],
        "versions": versions(),
        "wall_time": wall,
        "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def tracking(
    cfg: RunConfig, traj: Trajectory, per: dict, status: str, plant: Plant, resolution: "Resolution | None" = None
) -> dict:
    """Per follower ``tracked``, ``saturated_share``, ``disturbance_share``, ``control_share`` and the closing line
    (``metrics.tracked_band``; README § summary.json). ``tracked`` is ``None`` for a run stopped
    before ``metrics.settle_after``."""
    m, dt, n = cfg.metrics, cfg.sim.control_dt, plant.n
    t_reached = traj.length * dt
    amplitude = metrics.reference_amplitude(traj.t, traj.y_r, m.settle_after)
    diverged = np.zeros(n, bool)
    if status == "diverged":
        diverged[:] = True  # a diverged scene tracks nowhere: its state stopped at the divergence
    tracked, band = metrics.tracking_verdict(per["rms_error_after"], amplitude, m.tracked_band, m.band, diverged)
    early = t_reached < m.settle_after + dt - 1e-9 and status != "diverged"
    sat = np.asarray(per["saturated_time"], float) / max(t_reached, dt)
    bad = [i for i in range(n) if not tracked[i] and not early]
    dist = traj.disturbance["deterministic"] + traj.disturbance["fault"] + traj.disturbance["noise"]
    d_rms = metrics.rms_after_cols(traj.t, dist, m.settle_after) if traj.length else np.zeros(n)
    u_peak = np.abs(traj.applied).max(axis=0) if traj.length else np.zeros(n)
    need = (resolution.required_force() if bad else resolution.required) if resolution is not None else np.zeros(n)
    ok_need = need > 0
    safe = np.where(ok_need, need, 1.0)
    d_share = np.where(ok_need, d_rms / safe, np.nan)
    c_share = np.where(ok_need, u_peak / safe, np.nan)
    unit = {"hinge": "rad", "slide": "m"}.get(plant.index.joint_type, "rad or m")
    if early:
        line = (
            f"tracking not judged: the run reached {t_reached:g} s, and RMS e is taken after metrics.settle_after "
            f"= {m.settle_after:g} s"
        )
    elif not bad:
        line = f"every follower tracked: RMS e after {m.settle_after:g} s within {band:.3g} {unit}"
    else:
        causes: dict[str, list[tuple[int, float]]] = {}
        for i in bad:
            kind, value = metrics.likely_cause(
                float(sat[i]),
                float(np.nan_to_num(d_share[i])),
                float(np.nan_to_num(c_share[i], nan=1.0)),
                bool(diverged[i]),
            )
            causes.setdefault(kind, []).append((i + 1, value))
        shown = "; ".join(
            f"{_who([i for i, _ in got])}: {metrics.say_cause(kind, [v for _, v in got])}"
            for kind, got in causes.items()
        )
        line = (
            f"not tracked (RMS e after {m.settle_after:g} s above {band:.3g} {unit} = {m.tracked_band:g} × "
            f"amplitude {amplitude:.3g}): {shown}"
        )
        if cfg.controller.preset == "paper" and bool(np.all(plant.is_paper_arm)):
            line += (
                "; the published parameters do not track this arm (u is read as the motor torque): "
                "--controller tuned does"
            )
    return {
        "tracked": [None if early else x for x in tracked],
        "saturated_share": sat.tolist(),
        "disturbance_share": [float(x) if np.isfinite(x) else None for x in d_share],
        "control_share": [float(x) if np.isfinite(x) else None for x in c_share],
        "band": band,
        "amplitude": amplitude,
        "line": line,
    }


def _who(ids: list[int]) -> str:
    if len(ids) == 1:
        return f"follower {ids[0]}"
    if len(ids) > 4:
        return f"{len(ids)} followers ({', '.join(map(str, ids[:3]))}, …)"
    return "followers " + ", ".join(map(str, ids))


def divergence_cause(traj: Trajectory, follower: int | None, joint_type: str) -> str:
    """Which torque was largest on the diverged follower in the last complete period (noise, fault,
    the paper's f, or the control), with the fix for it."""
    if traj.length == 0 or follower is None:
        return ""
    k, i = traj.length - 1, follower - 1
    parts = {
        "noise": traj.disturbance["noise"][k, i],
        "fault": traj.disturbance["fault"][k, i],
        "f": traj.disturbance["deterministic"][k, i],
        "control": traj.applied[k, i],
    }
    name, value = max(parts.items(), key=lambda kv: abs(kv[1]) if np.isfinite(kv[1]) else np.inf)
    if not abs(value) > 0:
        return ""
    force = "N" if joint_type == "slide" else "N·m"
    fix = {
        "noise": "--set disturbance.wiener_intensity=auto (relative to the actuator), a smaller number, or --no-noise",
        "fault": "--set disturbance.fault=false",
        "f": "--set disturbance.paper_terms=off",
        "control": "smaller gains (controller.zeta) or --controller generic",
    }[name]
    others = ", ".join(f"{k} {abs(v):.3g}" for k, v in parts.items() if k != name)
    return (
        f"; the largest torque on follower {follower} in the last period was {name} {abs(value):.3g} {force} "
        f"({others}): {fix}"
    )


def run_meta(cfg: RunConfig, plant: Plant, graph: Graph, ctrl: Controller) -> RunMeta:
    """What the recorders are told about a run before its first period."""
    return RunMeta(
        config_toml=cfg.to_toml(),
        config_hash=cfg.digest(),
        versions=versions(),
        n_followers=plant.n,
        order=ctrl.order,
        weight_names=tuple(ctrl.weight_names),
        control_dt=cfg.sim.control_dt,
        duration=cfg.sim.duration,
        joint_type=plant.index.joint_type,
        geoms=plant.geoms,
        adjacency=graph.adjacency,
        pinning=graph.pinning,
        extra=plant.drawing_extra(),
        record_every=cfg.record.every,
    )


class _Counting:
    """The recorders, counting the periods handed to them whole: when a second Ctrl-C ends a run
    before the loop returns, summary.json still says how far the recordings go."""

    def __init__(self, inner: Recorder, disk: DiskWatch | None = None) -> None:
        self.inner = inner
        self.periods = 0
        self.disk = disk

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        self.inner.open(run_dir, meta)

    def record(self, rec: StepRecord) -> None:
        self.inner.record(rec)
        self.periods += 1
        if self.disk is not None and self.periods % DISK_CHECK_PERIODS == 0:
            self.disk.check()  # a full disk ends the run (OSError ENOSPC) instead of losing every period after

    def flush(self) -> None:
        self.inner.flush()

    def close(self, summary: dict | None = None) -> None:
        self.inner.close(summary)


def run(
    cfg: RunConfig,
    *,
    out: Path | None = None,
    base: Path | None = None,
    strict: bool = False,
    name: str | None = None,
    progress: Callable[[float, float], None] | None = None,
    live: Live | None = None,
    force: bool = False,
    on_start: Callable[[Path, list[str]], None] | None = None,
) -> RunResult:
    """Run ``cfg`` into a new run directory under ``out`` (default :func:`~etc_mujoco.config.default_logs_dir`).

    Everything that can be checked is checked before the directory exists (config, graph, model,
    controller), so a bad input leaves nothing behind. The directory then receives
    ``config.toml`` at once, the recordings while running, and ``summary.json`` (atomically) at
    the end — also after a divergence or Ctrl-C, with the status in it. ``live``: the live streams
    of ``--live`` (:func:`etc_mujoco.recording_live.open_live`), fed by the same recorders.
    ``on_start(run_dir, notes)`` is called once the directory exists, before the loop starts, with
    the pre-run check's lines (:func:`prepare`).
    """
    from .recording import make_recorders

    parts = build_run(cfg, base=base, strict=strict, force=force)  # validates model, graph, controller, work
    plant, ctrl, graph = parts.plant, parts.controller, parts.graph
    assert graph is not None
    toml = cfg.to_toml()
    meta = run_meta(cfg, plant, graph, ctrl)
    parent = Path(out) if out is not None else default_logs_dir()
    with deferred_interrupts() as stop:  # from here a signal stops the loop; it never cuts a file short
        run_dir = new_run_dir(parent, name or f"{Path(cfg.controller.preset).stem}-s{cfg.sim.seed}")
        # The directory exists: every way out of here leaves summary.json saying how the run ended.
        recorders: _Counting | None = None
        result: RunResult | None = None
        disk = DiskWatch(run_dir)
        try:
            (run_dir / "config.toml").write_text(toml)
            if on_start is not None:  # before anything runs: where, and what the pre-run check found
                on_start(run_dir, parts.resolution.notes + parts.resolution.messages)
            recorders = _Counting(
                make_recorders(run_dir, mcap=cfg.record.mcap, rerun=cfg.record.rerun, live=live), disk
            )
            recorders.open(run_dir, meta)
            # The same parts and loop as simulate(cfg), so the run equals simulate(cfg).
            result = run_loop(cfg, parts, recorder=recorders, progress=progress)  # type: ignore[arg-type]
            recorders.close(result.summary)
            if disk.full:  # the MCAP sink lost messages to a full disk without raising
                disk.check()
        except BaseException as exc:
            reached = (
                result.summary["t_reached"]
                if result
                else (recorders.periods * cfg.sim.control_dt if recorders else 0.0)
            )
            if isinstance(exc, KeyboardInterrupt):
                how = f"{stop.signal or 'KeyboardInterrupt'}, then another signal"
                status, error = (
                    "interrupted",
                    (
                        f"interrupted while closing the recordings ({how})"
                        if result is not None
                        else f"interrupted at t = {reached:.4f} s ({how}; no metrics)"
                    ),
                )
            else:
                status = "failed"
                error = str(exc) if isinstance(exc, EtcError) else f"{type(exc).__name__}: {exc}"
            stop.shield += 1  # the summary is written whole: further signals wait for it
            try:
                finish_failed(
                    run_dir,
                    recorders,
                    {
                        "status": status,
                        "error": error,
                        "t_reached": reached,
                        "duration": cfg.sim.duration,
                        "seed": cfg.sim.seed,
                        "config_hash": meta.config_hash,
                        "versions": meta.versions,
                        "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    },
                    disk=disk,
                )
            except OSError as summary_exc:  # a full disk may refuse summary.json too: say so, keep the cause
                error += f"; summary.json could not be written: {summary_exc.strerror or summary_exc}"
            finally:
                stop.shield -= 1
                disk.close()
            if isinstance(exc, KeyboardInterrupt):
                raise KeyboardInterrupt(f"{error}; partial results kept in {run_dir}") from None
            if disk.full and not isinstance(exc, OSError):  # e.g. the MCAP sink's RuntimeError at close
                full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(run_dir))
                full.etc_run_dir = run_dir  # type: ignore[attr-defined]  # the CLI's one line names it
                raise full from exc
            if isinstance(exc, OSError):
                exc.etc_run_dir = run_dir  # type: ignore[attr-defined]
            raise
        disk.close()  # the reserve goes before the listing below
        result.summary["files"] = sorted(p.name for p in run_dir.iterdir()) + ["summary.json"]
        write_json_atomic(run_dir / "summary.json", result.summary)
    result.run_dir = run_dir
    return result


__all__ = ["simulate", "run", "build_run", "run_loop", "RunParts", "RunResult", "Trajectory"]
