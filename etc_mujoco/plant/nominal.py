"""The nominal model: what the MJCF itself says about each follower joint, for the controller and checks.

The *nominal model* is the follower's MJCF without the injected disturbances (no f, fault or
Wiener torque). From it, with MuJoCo's own functions, this module derives (docs/models.md):

* the joint's **effective inertia** 𝓘 = 1/(M⁻¹)_jj — the inertia the actuator feels when every
  other joint of the model is free (for a lone joint it is M_jj; a passive elbow lowers it);
* the **bias feed-forward** b = 𝓘 (M⁻¹ h)_j − qfrc_damper_j with h = qfrc_bias − qfrc_passive +
  qfrc_damper (gravity, Coriolis/centrifugal, springs; every passive force but the dampers): the
  force that makes the joint's acceleration equal the commanded one, τ = 𝓘 u + b, when the other
  joints move freely, plus the joint's own damping at its measured velocity. The other joints'
  dampers are left out: reflected through M⁻¹ from a velocity sampled once per period, a stiff
  damper on a light passive joint (dm_control's finger) turns the feed-forward unstable;
* the **actuator's force limit** along MuJoCo's clipping chain (ctrlrange·gain·gear, forcerange·gear,
  the joint's actuatorfrcrange), symmetric: min(|lower|, |upper|);
* the **force the reference needs** (:func:`required_force`): a dry run of the nominal model in which
  the follower joint moves exactly as y_r and every other joint moves freely;
* the **pre-run check** (:func:`prerun_check`): one line per problem, before anything runs, when
  the noise or the reference's force exceeds the actuator, naming the numbers and the fix;
* ``leader.amplitude = "auto"`` and ``disturbance.wiener_intensity = "auto"`` resolved from these.

The controller package never imports this (it is numpy only): the loop hands it the numbers
(:class:`~etc_mujoco.control.base.NominalModel` and the per-period fields of the Observation).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from ..config import LeaderConfig, RunConfig
from ..problem.reference import Reference
from ..records import joint_units
from .ranges import check_ranges

FloatArray = npt.NDArray[np.float64]

#: ``leader.amplitude = "auto"`` on a shape other than 'paper': at most this [rad or m] ...
AUTO_AMPLITUDE_MAX = 0.25
#: ... at most this fraction of the half-width of a limited joint's range ...
AUTO_AMPLITUDE_RANGE = 0.25
#: ... and the reference may need at most this fraction of the actuator's force limit.
AUTO_FORCE_SHARE = 0.5
#: A wiener torque whose period-mean standard deviation exceeds this share of the limit is reported.
NOISE_WARN_SHARE = 0.25
#: The dry run of the reference covers at most this much simulated time [s].
DRY_RUN_MAX = 10.0


def force_limit(m: mujoco.MjModel, actuator_id: npt.ArrayLike, joint_id: npt.ArrayLike) -> FloatArray:
    """Largest joint force each actuator can apply in both directions, ``(N,)`` (inf: unlimited).

    MuJoCo's chain for a plain motor: ctrl clipped to ctrlrange, × gain, clipped to forcerange,
    × gear, clipped to the joint's actuatorfrcrange; each clip only where that range is limited.
    """
    aid = np.atleast_1d(np.asarray(actuator_id, int))
    jid = np.atleast_1d(np.asarray(joint_id, int))
    gain = m.actuator_gainprm[aid, 0]
    gear = m.actuator_gear[aid, 0]
    out = np.full(aid.shape, np.inf)
    clampctrl = not int(m.opt.disableflags) & int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    for k, (a, j) in enumerate(zip(aid, jid)):
        lim = np.inf
        if clampctrl and m.actuator_ctrllimited[a]:
            lim = min(abs(m.actuator_ctrlrange[a, 0]), abs(m.actuator_ctrlrange[a, 1])) * abs(gain[k])
        if m.actuator_forcelimited[a]:
            lim = min(lim, min(abs(m.actuator_forcerange[a, 0]), abs(m.actuator_forcerange[a, 1])))
        lim *= abs(gear[k])
        if m.jnt_actfrclimited[j]:
            lim = min(lim, min(abs(m.jnt_actfrcrange[j, 0]), abs(m.jnt_actfrcrange[j, 1])))
        out[k] = lim
    return out


class NominalTerms:
    """Effective inertia and bias feed-forward of the follower joints of a compiled scene.

    Works on a scratch ``MjData`` (the simulation's own data is never touched): the state is copied
    in, MuJoCo's ``mj_fwdPosition`` and ``mj_fwdVelocity`` compute the mass matrix, ``qfrc_bias``
    and ``qfrc_passive``, and ``mj_solveM`` applies M⁻¹. Followers are separate kinematic trees,
    so M is block diagonal between followers and one solve with a vector holding 1 at every
    follower dof yields every (M⁻¹)_jj at once.
    """

    def __init__(self, model: mujoco.MjModel, dof_adr: npt.ArrayLike) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.dof = np.asarray(dof_adr, int)
        self._unit = np.zeros((1, model.nv))
        self._unit[0, self.dof] = 1.0
        self._x = np.zeros((1, model.nv))
        self._h = np.zeros((1, model.nv))

    def evaluate(self, qpos: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(effective inertia 𝓘, bias feed-forward b), each ``(N,)``, at the state (qpos, qvel)."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_solveM(m, d, self._x, self._unit)
        inertia = 1.0 / self._x[0, self.dof]
        # h = qfrc_bias − (qfrc_passive − qfrc_damper): every force but the dampers, reflected through M⁻¹
        np.subtract(d.qfrc_bias, d.qfrc_passive, out=self._h[0])
        np.add(self._h[0], d.qfrc_damper, out=self._h[0])
        mujoco.mj_solveM(m, d, self._x, self._h)
        return inertia, inertia * self._x[0, self.dof] - d.qfrc_damper[self.dof]

    def evaluate_first(self, qpos: FloatArray, qvel: FloatArray) -> tuple[float, float]:
        """:meth:`evaluate` of the first dof only, as Python floats (the same operations on the same
        doubles, so the same bits): the dry run's per-step call, without numpy's per-call cost."""
        m, d, x, h = self.model, self.data, self._x, self._h[0]
        dof = int(self.dof[0])
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_solveM(m, d, x, self._unit)
        inertia = 1.0 / float(x[0, dof])
        np.subtract(d.qfrc_bias, d.qfrc_passive, out=h)
        np.add(h, d.qfrc_damper, out=h)
        mujoco.mj_solveM(m, d, x, self._h)
        return inertia, inertia * float(x[0, dof]) - float(d.qfrc_damper[dof])


@dataclass(frozen=True)
class DryRun:
    """What the reference asks of one follower model (:func:`required_force`).

    Attributes:
        peak_force: max |τ| the joint needs to follow y_r exactly [N·m or N].
        hold_force: |τ| to hold the joint still at the reference's offset.
        peak_time: when the peak occurs [s].
    """

    peak_force: float
    hold_force: float
    peak_time: float


def required_force(
    m: mujoco.MjModel,
    joint_id: int,
    leader: LeaderConfig,
    amplitude: float,
    offset: float,
    duration: float,
    physics_dt: float,
    home: FloatArray | None = None,
) -> DryRun:
    """Dry run of the nominal model: the joint moves exactly as y_r, every other joint freely.

    From the model's ``qpos0`` with the joint at y_r(0), ẏ_r(0), each physics step applies to the
    joint the force that gives it the acceleration ÿ_r while the others move freely,
    τ = 𝓘 (ÿ_r + (M⁻¹ h)_j) (:class:`NominalTerms`), steps MuJoCo (its own integrator, implicit
    damping, contacts and limits of the other joints) and puts the joint back on y_r, ẏ_r.
    No disturbance is injected; the actuators stay at ctrl = 0.
    """
    m.opt.timestep = physics_dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    d = mujoco.MjData(m)
    qadr, dof = int(m.jnt_qposadr[joint_id]), int(m.jnt_dofadr[joint_id])
    terms = NominalTerms(m, [dof])
    ref = Reference(leader, amplitude=amplitude, offset=offset)
    steps = round(min(duration, DRY_RUN_MAX) / physics_dt)
    t = np.arange(steps + 1) * physics_dt
    yr, yrd, yrdd = (np.broadcast_to(np.asarray(v, float), t.shape) for v in ref(t))
    qpos = (m.qpos0 if home is None else home).copy()
    qpos[qadr] = offset
    _, bias = terms.evaluate(qpos, np.zeros(m.nv))
    d.qpos[:] = qpos
    hold = abs(float(bias[0]))
    qpos, qvel, frc = d.qpos, d.qvel, d.qfrc_applied
    qpos[qadr], qvel[dof] = yr[0], yrd[0]
    peak, when = 0.0, 0.0
    # Python floats and scalar finiteness tests per step (the same doubles as numpy's: the same bits)
    y_list, yd_list, ydd_list = yr.tolist(), yrd.tolist(), yrdd.tolist()
    one_dof = m.nv == 1
    step, evaluate = mujoco.mj_step, terms.evaluate_first
    for k in range(steps + 1):
        inertia_k, bias_k = evaluate(qpos, qvel)
        tau = inertia_k * ydd_list[k] + bias_k
        finite = math.isfinite(qvel[0]) if one_dof else bool(np.isfinite(qvel).all())
        if not (math.isfinite(tau) and finite):
            return DryRun(math.inf, hold, float(t[k]))
        if abs(tau) > peak:
            peak, when = abs(tau), float(t[k])
        if k == steps:
            break
        frc[dof] = tau
        step(m, d)
        qpos[qadr], qvel[dof] = y_list[k + 1], yd_list[k + 1]
    return DryRun(peak, hold, when)


@dataclass
class Resolution:
    """Everything ``"auto"`` resolved to, and what the pre-run check found."""

    amplitude: float
    offset: float
    wiener: FloatArray  #: σ_w per follower
    force_limit: FloatArray  #: per follower [N·m or N]
    inertia0: FloatArray  #: effective inertia at the initial pose, per follower
    required: FloatArray  #: peak force the reference needs, per follower
    hold: FloatArray  #: force to hold the reference's offset, per follower
    messages: list[str]  #: pre-run warnings, one line each
    notes: list[str]  #: what was adapted (the physics step, ...), one line each
    #: computes ``required`` after the run where the pre-run check skipped it (unlimited actuators)
    late: Callable[[], FloatArray] | None = None

    def reference(self, leader: LeaderConfig) -> Reference:
        """The run's leader with the amplitude and offset resolved here."""
        return Reference(leader, amplitude=self.amplitude, offset=self.offset)

    def required_force(self) -> FloatArray:
        """The peak force the reference needs per follower, computing it now if it was skipped."""
        if self.late is not None and not np.all(self.required > 0):
            self.required = np.where(self.required > 0, self.required, self.late())
            self.late = None
        return self.required

    def summary(self) -> dict[str, object]:
        return {
            "amplitude": self.amplitude,
            "offset": self.offset,
            "wiener_intensity": self.wiener.tolist(),
            "force_limit": [None if not math.isfinite(x) else float(x) for x in self.force_limit],
            "effective_inertia": self.inertia0.tolist(),
            "required_force": self.required.tolist(),
            "hold_force": self.hold.tolist(),
        }


def resolve(cfg: RunConfig, plant, y0: FloatArray) -> Resolution:
    """Resolve ``leader.amplitude = "auto"`` and ``wiener_intensity = "auto"`` and run the pre-run check.

    ``plant`` is the run's :class:`~etc_mujoco.plant.plant.Plant` (after ``reset`` to ``y0`` or not: the
    initial-pose inertia is computed from ``y0`` on a scratch copy). The reference's force is a
    dry run of each distinct follower model alone (:func:`required_force`).
    """
    idx, m = plant.index, plant.model
    limit = force_limit(m, idx.actuator_id, idx.joint_id)
    qpos = plant.qpos_home.copy()
    qpos[idx.qpos_adr] = y0
    inertia0, hold0 = NominalTerms(m, idx.dof_adr).evaluate(qpos, np.zeros(m.nv))
    leader = cfg.leader
    offset = float(plant.qpos_home[idx.qpos_adr[0]]) if isinstance(leader.offset, str) else float(leader.offset)
    models = _FollowerModels(plant, leader, offset, cfg.sim.duration)
    amplitude, runs = _amplitude(cfg, plant, models, limit)
    required, hold = models.per_follower(runs)
    wiener = _wiener(cfg, limit, required, plant.is_paper_arm)

    def late() -> FloatArray:  # the dry run the check skipped, at the control period (an estimate)
        return models.per_follower(models.dry(amplitude, cfg.sim.control_dt))[0]

    res = Resolution(
        amplitude=amplitude,
        offset=offset,
        late=late,
        wiener=np.asarray(wiener, float),
        force_limit=limit,
        inertia0=inertia0,
        required=required,
        hold=hold,
        messages=[],
        notes=list(plant.notes),
    )
    check_ranges(plant, res.reference(leader), y0, cfg.sim.duration, cfg.sim.control_dt)
    res.messages += prerun_check(cfg, plant, models, runs, res, hold0, y0)
    return res


class _FollowerModels:
    """The distinct follower models of a scene — one per (model file, joint): followers of one file
    share it — each compiled alone for the dry runs (None where the joint is not found alone)."""

    def __init__(self, plant, leader: LeaderConfig, offset: float, duration: float) -> None:
        idx = plant.index
        self.groups: dict[tuple[str, str], list[int]] = {}  #: (file, joint) → 0-based followers
        for i in range(plant.n):
            self.groups.setdefault((str(plant.model_paths[i]), idx.joint_names[i].split("/", 1)[-1]), []).append(i)
        self.alone = {key: plant.followers.alone(Path(key[0]), key[1]) for key in self.groups}
        self.n, self.leader, self.offset, self.duration = plant.n, leader, offset, duration

    def dry(self, amplitude: float, dt: float) -> dict[tuple[str, str], DryRun]:
        """:func:`required_force` of every model at ``amplitude`` with step ``dt`` (zeros where not found)."""
        out = {}
        for key, found in self.alone.items():
            if found is None:
                out[key] = DryRun(0.0, 0.0, 0.0)
                continue
            out[key] = required_force(
                found[0], found[1], self.leader, amplitude, self.offset, self.duration, dt, home=found[2]
            )
        return out

    def per_follower(self, runs: dict[tuple[str, str], DryRun]) -> tuple[FloatArray, FloatArray]:
        """Peak and hold force per follower, ``(N,)`` each (0 where ``runs`` has no dry run)."""
        required = np.zeros(self.n)
        hold = np.zeros(self.n)
        for key, members in self.groups.items():
            if key in runs:
                required[members] = runs[key].peak_force
                hold[members] = runs[key].hold_force
        return required, hold

    def amplitude_cap(self) -> float:
        """AUTO_AMPLITUDE_MAX, or less where a limited joint leaves less room around the offset."""
        cap = AUTO_AMPLITUDE_MAX
        for found in self.alone.values():
            if found is not None and found[0].jnt_limited[found[1]]:
                lo, hi = found[0].jnt_range[found[1]]
                room = min(hi - self.offset, self.offset - lo)
                cap = min(cap, AUTO_AMPLITUDE_RANGE * max(room, 0.0))
        return cap


def _amplitude(cfg: RunConfig, plant, models: _FollowerModels, limit: FloatArray) -> tuple[float, dict]:
    """``leader.amplitude`` ("auto" resolved) and the dry runs at it ({} when nothing needs them)."""

    def dry(amplitude: float) -> dict[tuple[str, str], DryRun]:
        return models.dry(amplitude, plant.physics_dt)

    # the dry run is needed for a limited actuator (the check), and for "auto" noise on an unlimited one
    # that is not the paper's arm; the paper's scenario needs neither
    need_dry = bool(np.isfinite(limit).any()) or (
        cfg.disturbance.wiener_intensity == "auto" and not bool(np.all(plant.is_paper_arm))
    )
    if not isinstance(cfg.leader.amplitude, str):
        amplitude = float(cfg.leader.amplitude)
    elif cfg.leader.shape == "paper":
        amplitude = 1.0
    else:  # "auto" on another shape
        return _fit_amplitude(models.amplitude_cap(), dry, models.groups, limit)
    return amplitude, (dry(amplitude) if need_dry else {})


def _wiener(cfg: RunConfig, limit: FloatArray, required: FloatArray, is_paper_arm: npt.ArrayLike) -> FloatArray:
    """σ_w per follower: "auto" = 1 N·m·s^½ on the paper's arm, else relative to the force limit."""
    d = cfg.disturbance
    if isinstance(d.wiener_intensity, str):
        basis = np.where(np.isfinite(limit), limit, np.maximum(required, 1e-9))
        return np.where(is_paper_arm, 1.0, d.wiener_relative * basis)
    return np.full(limit.shape[0], float(d.wiener_intensity))


def prerun_check(
    cfg: RunConfig,
    plant,
    models: _FollowerModels,
    runs: dict[tuple[str, str], DryRun],
    res: Resolution,
    hold0: FloatArray,
    y0: FloatArray,
) -> list[str]:
    """The pre-run check: one line per problem of a limited actuator, with the numbers and the fix —
    the reference's peak (``runs``) or offset, the initial pose ``y0`` (hold forces ``hold0``), the noise."""
    idx, n, d = plant.index, plant.n, cfg.disturbance
    noise_on = d.noise and d.f_mode in ("deterministic", "wiener")
    amplitude, wiener = res.amplitude, res.wiener
    messages: list[str] = []
    for key, members in models.groups.items():
        i = members[0]
        lim = res.force_limit[i]
        if not math.isfinite(lim):
            continue
        pos_u, force_u = joint_units(idx.joint_types[i] if idx.joint_types else idx.joint_type)
        who = f"{Path(key[0]).name} joint {key[1]!r}" + (f" (followers {_span(members)})" if n > 1 else "")
        if key in runs and runs[key].peak_force > lim:
            r = runs[key]
            messages.append(
                f"{who}: the reference needs up to {r.peak_force:.3g} {force_u} (at t = {r.peak_time:.2f} s) "
                f"but the actuator gives ±{lim:.3g} {force_u}: lower leader.amplitude "
                f"(now {amplitude:.3g} {pos_u}) or leader.frequency, or use a stronger actuator"
            )
        elif key in runs and runs[key].hold_force > lim:
            messages.append(
                f"{who}: holding the reference's offset {res.offset:g} {pos_u} needs "
                f"{runs[key].hold_force:.3g} {force_u} but the actuator gives ±{lim:.3g} {force_u}: "
                "move leader.offset to a pose the actuator can hold"
            )
        starts = [k for k in members if abs(hold0[k]) > lim]
        if starts:
            k = starts[0]
            messages.append(
                f"{who}: holding the initial pose θ0 = {y0[k]:g} {pos_u} of follower {k + 1} needs "
                f"{abs(hold0[k]):.3g} {force_u} but the actuator gives ±{lim:.3g} {force_u}: set "
                "scene.theta0 closer to a pose the actuator can hold"
            )
        if noise_on and wiener[i] > 0:
            per_period = wiener[i] / math.sqrt(cfg.sim.control_dt)
            if per_period > NOISE_WARN_SHARE * lim:
                messages.append(
                    f"{who}: the Wiener torque (σ_w = {wiener[i]:.3g}) averages ±{per_period:.3g} "
                    f"{force_u} (1σ) over a {cfg.sim.control_dt:g} s period, "
                    f"{100 * per_period / lim:.0f} % of the actuator's ±{lim:.3g} {force_u}: "
                    "--set disturbance.wiener_intensity=auto (relative to the actuator) or a smaller "
                    "number, or --no-noise"
                )
    return messages


def _fit_amplitude(cap: float, dry, groups: dict, limit: FloatArray) -> tuple[float, dict]:
    """The largest amplitude ≤ ``cap`` whose dry run needs at most the target share of every limit:
    s₀ + AUTO_FORCE_SHARE · (1 − s₀), s₀ the share a small reference (cap/64) already needs.

    s₀ is what loads the joint whatever the amplitude — holding it against gravity (a leg held
    out, dm_control's cheetah thigh: 0.5 of its limit), a passive link falling — so the reference's
    own motion gets half of what s₀ leaves (AUTO_FORCE_SHARE when s₀ ≈ 0). A bisection on log A
    (six dry runs) finds it.
    """

    def worst(runs: dict) -> float:  # max over the follower models of F / limit
        return max((runs[key].peak_force / limit[members[0]] for key, members in groups.items()), default=0.0)

    runs = dry(cap)
    if worst(runs) <= AUTO_FORCE_SHARE or cap <= 0:
        return cap, runs
    lo = cap / 64
    runs_lo = dry(lo)
    small = worst(runs_lo)
    target = small + AUTO_FORCE_SHARE * max(1.0 - small, 0.0)
    if worst(runs) <= target:
        return cap, runs
    if small >= target:
        return lo, runs_lo
    hi = cap
    for _ in range(6):
        mid = math.sqrt(lo * hi)
        runs_mid = dry(mid)
        if worst(runs_mid) <= target:
            lo, runs_lo = mid, runs_mid
        else:
            hi = mid
    return lo, runs_lo


def _span(members: list[int]) -> str:
    ids = [k + 1 for k in members]
    return (
        f"{ids[0]}–{ids[-1]}" if len(ids) > 2 and ids == list(range(ids[0], ids[-1] + 1)) else ", ".join(map(str, ids))
    )


__all__ = ["DryRun", "NominalTerms", "Resolution", "force_limit", "required_force", "resolve", "prerun_check"]
