"""summary.json of a run: :func:`summarize` (per-follower metrics, counts, warnings, provenance),
:func:`tracking` (tracked or not, and the likely cause) and :func:`divergence_cause` (which torque
was largest when a follower diverged). Documented in README § summary.json."""

from __future__ import annotations

from datetime import datetime, timezone
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..config import RunConfig
from ..control.base import Controller
from ..plant.plant import Plant
from ..problem import metrics
from ..records import joint_units
from ..runtime.rundir import versions
from .trajectory import FloatArray, Trajectory

if TYPE_CHECKING:
    from ..plant.nominal import Resolution

BoolArray = npt.NDArray[np.bool_]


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
    # one row per follower: the per-follower numbers, then the controller's per-follower lists, then
    # "follower" (this key order is summary.json's); built column-wise with zip, not index by index
    columns: dict[str, object] = dict(per)
    columns.update({k: v for k, v in ctrl_summary.items() if isinstance(v, (list, tuple)) and len(v) == plant.n})
    columns["follower"] = range(1, plant.n + 1)
    keys = list(columns)
    followers = [dict(zip(keys, values)) for values in zip(*columns.values())]
    sat_warn = [
        f"follower {i + 1} was saturated {s:.2f} s ({100 * s / max(traj.length * dt, dt):.0f} % of the run)"
        for i, s in enumerate(per["saturated_time"])
        if s > 0.05 * max(traj.length * dt, dt)
    ]
    verdict = tracking(cfg, traj, per, status, plant, resolution)
    listed = {k: v for k, v in verdict.items() if isinstance(v, list)}
    for row, values in zip(followers, zip(*listed.values())):
        row.update(zip(listed, values))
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
    unit = joint_units(plant.index.joint_type)[0]
    if early:
        line = (
            f"tracking not judged: the run reached {t_reached:g} s, and RMS e is taken after metrics.settle_after "
            f"= {m.settle_after:g} s"
        )
    elif not bad:
        line = f"every follower tracked: RMS e after {m.settle_after:g} s within {band:.3g} {unit}"
    else:
        line = (
            f"not tracked (RMS e after {m.settle_after:g} s above {band:.3g} {unit} = {m.tracked_band:g} × "
            f"amplitude {amplitude:.3g}): {_causes(bad, sat, d_share, c_share, diverged, _context(plant, traj, m, need, resolution))}"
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


def _context(plant, traj: Trajectory, m, need: FloatArray, resolution) -> tuple[FloatArray, FloatArray, list[bool]]:
    """Per follower: the force the reference needs over the actuator's limit, the share of periods
    after the settle time with the joint at its range limit, whether other joints of its model move."""
    limit = resolution.force_limit if resolution is not None else np.full(plant.n, np.inf)
    need_share = np.where(np.isfinite(limit) & (limit > 0), need / np.where(limit > 0, limit, 1.0), 0.0)
    at_limit = np.zeros(plant.n)
    sel = traj.t[: traj.length] >= m.settle_after - 1e-12
    for i, j in enumerate(plant.index.joint_id):
        if plant.model.jnt_limited[j] and np.any(sel):
            lo, hi = plant.model.jnt_range[j]
            y = traj.y[: traj.length][sel, i]
            tol = 1e-3 * (hi - lo)  # within 0.1 % of the range's width of a limit
            at_limit[i] = float(np.mean((y <= lo + tol) | (y >= hi - tol)))
    return need_share, at_limit, [bool(p.moving) for p in plant.followers.plans]


def _causes(
    bad: list[int],
    sat: FloatArray,
    d_share: FloatArray,
    c_share: FloatArray,
    diverged: BoolArray,
    context: tuple[FloatArray, FloatArray, list[bool]],
) -> str:
    """The likely cause of each untracked follower (0-based ``bad``), followers of one cause together."""
    causes: dict[str, list[tuple[int, float]]] = {}
    d_known, c_known = np.nan_to_num(d_share), np.nan_to_num(c_share, nan=1.0)  # once, not per follower
    need_share, at_limit, others = context
    for i in bad:
        kind, value = metrics.likely_cause(
            float(sat[i]),
            float(d_known[i]),
            float(c_known[i]),
            bool(diverged[i]),
            need_share=float(need_share[i]),
            limit_share=float(at_limit[i]),
            others=others[i],
        )
        causes.setdefault(kind, []).append((i + 1, value))
    return "; ".join(
        f"{_who([i for i, _ in got])}: {metrics.say_cause(kind, [v for _, v in got])}" for kind, got in causes.items()
    )


def _who(ids: list[int]) -> str:
    if len(ids) == 1:
        return f"follower {ids[0]}"
    if len(ids) > 4:
        return f"{len(ids)} followers ({', '.join(map(str, ids[:3]))}, …)"
    return "followers " + ", ".join(map(str, ids))


def divergence_cause(traj: Trajectory, follower: int | None, joint_type: str) -> str:
    """Which torque was largest on the diverged follower in the last complete period (noise, fault,
    the paper's f, or the control), with the fix for it; ``joint_type``: that follower's joint."""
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
    force = joint_units(joint_type)[1]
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


__all__ = ["summarize", "tracking", "divergence_cause"]
