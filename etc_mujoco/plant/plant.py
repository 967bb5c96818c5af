"""The MuJoCo plant: state I/O, actuation and disturbance injection on a composed scene.

The scene itself is :mod:`etc_mujoco.plant.scene` (composition) and :mod:`etc_mujoco.plant.follower_index`
(name → index). The physics of a follower is whatever its MJCF says (inertia, damping, gravity,
limits); the paper's extra terms are injected as generalized forces in ``qfrc_applied`` at
**every physics step** (docs/paper-map.md#disturbance, eq. 32):

.. math::
    τ_{\\text{dist}} = -f(θ, θ̇, t) \\;-\\; c_i(t)\\, ξ(θ, θ̇, u) \\;+\\; σ_w \\frac{ΔW}{Δt}

with f = θ̇² sin θ + 0.1 sin t cos(θ θ̇), c_i(t) = 1 − e^{−μ (t − T_0)} for t ≥ T_0 (else 0),
ξ = 10 (θ θ̇ + sin u) + 8 where u is the joint torque actually applied, and ΔW ~ N(0, Δt) per
physics step (Euler–Maruyama: MuJoCo's velocity update adds Δt·τ/I, so the velocity receives
σ_w ΔW / I, variance ∝ Δt). ``f_mode = "diffusion"`` applies −f ΔW/Δt instead of −f.

f and the fault belong to the paper's arm: with ``disturbance.paper_terms = "auto"`` only followers
whose model file is ``models/arm.xml`` receive them (:attr:`Plant.paper_mask`). Any MJCF whose
follower has one actuated hinge or slide joint (a plain motor) can be a follower; scenes may mix
models (``scene.models``) when their ``<option>`` agree. docs/models.md says what is required.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from ..config import RunConfig, accepts, check_divides, check_work
from ..errors import DivergenceError, ModelError
from .follower_index import FollowerIndex, names_by_prefix, object_name, resolve_follower
from .followers import Followers
from .geoms import drawing_extra, geom_meshes, visible_geoms
from .noise import NormalSource
from .period_times import TimeTable
from .physics_steps import BADCTRL, BADQACC, field_view, raise_divergence
from .scene import compile_alone, compile_scene, compose_scene, is_paper_arm, model_files, scene_work

if TYPE_CHECKING:
    from ..records import MeshData
    from .nominal import NominalTerms

FloatArray = npt.NDArray[np.float64]

#: Physics steps between two polls of :attr:`Plant.interrupt_check` inside one control period.
POLL_SUBSTEPS = 1024
_BADQACC, _BADCTRL = BADQACC, BADCTRL


class _Constants(NamedTuple):
    """The period's physics-step times and :class:`_Period`."""

    ts: npt.NDArray[np.floating]  #: (n_sub,) t_k of the period's physics steps
    period: "_Period"


class _Period(NamedTuple):
    """What :meth:`Plant.step_period` computes once per control period (see ``_period_constants``)."""

    draws: FloatArray  #: (n_sub, N) standard normal draws, or (0, N) when no term uses them
    fault: bool  #: some follower's fault has started by the period's last step
    neg_c: FloatArray  #: (n_sub, N) −c_i(t_k) when ``fault``
    sin_u: FloatArray  #: (N,) sin of the held applied torque when ``fault``
    need_f: bool  #: f is computed (deterministic or diffusion mode)
    st: list[float]  #: 0.1 sin t_k per step when ``need_f``


# --------------------------------------------------------------------------------------------
# Plant
# --------------------------------------------------------------------------------------------


class Plant:
    """N follower joints in one compiled MuJoCo model, with the paper's disturbances.

    Args:
        cfg: the run configuration (``scene``, ``sim``, ``disturbance`` sections are used).
        rng: the run's random generator (Wiener increments are drawn from it).
        base: folder relative model paths resolve against (the config file's), if any.
        noise: replaces ``rng`` as the source of the increments (batched replicas: one
            Generator per block of followers, see :mod:`etc_mujoco.plant.noise`).
        force: skip the work limits of :func:`~etc_mujoco.config.check_work` (``--force``); they
            are checked here again with the physics step the model really has.

    Attributes:
        interrupt_check: called every :data:`POLL_SUBSTEPS` physics steps inside a control period
            that has more of them; when it returns True, :meth:`step_period` raises
            ``KeyboardInterrupt`` (a period of 10⁷ physics steps must not make a Ctrl-C wait).
    """

    def __init__(
        self,
        cfg: RunConfig,
        rng: np.random.Generator,
        base: Path | None = None,
        *,
        noise: NormalSource | None = None,
        force: bool = False,
        layout_period: int = 0,
    ) -> None:
        self.cfg = cfg
        n = cfg.scene.n_followers
        #: where the Wiener increments come from: one stream, or one per Monte Carlo replica block
        self.noise = noise if noise is not None else NormalSource([rng], [n])
        sc = cfg.scene
        #: each follower's MJCF file, ``(N,)`` (all equal unless ``scene.models`` mixes models)
        self.model_paths = model_files(sc.follower_models(), base)
        self.model_path = self.model_paths[0]
        self._scene_bytes = scene_work(cfg, self.model_paths, force=force)  # before N copies exist
        self.arena = compose_scene(
            list(self.model_paths), sc.spacing, physics_dt=cfg.sim.physics_dt, period=layout_period
        )
        #: each follower's model adapted alone (servo replaced, other joints locked, ...: .adapt)
        self.followers = Followers(self.model_paths, sc, compile_alone)
        self.model = compile_scene(self.arena, self.followers.adapter())
        #: what the plant adapted on its own (one line each; the run prints them before it starts)
        self.notes: list[str] = self.followers.notes
        self._set_physics_step(force)
        self.interrupt_check: Callable[[], bool] | None = None
        self.data = mujoco.MjData(self.model)
        self.index = self._index_followers()
        self._gain = self.model.actuator_gainprm[self.index.actuator_id, 0] * self.index.gear  # force per unit ctrl
        if np.any(self._gain == 0):
            i = int(np.flatnonzero(self._gain == 0)[0])
            raise ModelError(
                f"actuator {self.index.actuator_names[i]!r} in {self.model_paths[i]} has gear · gain = 0: "
                "it cannot apply any force"
            )
        self._disturbance_settings()
        #: the pose a run starts from, ``(nq,)``, and the ctrl holding the held servos there, ``(nu,)``
        self.qpos_home, self.ctrl_home = self.followers.home(self.model)
        self._ctrl = np.zeros(n)
        self._nominal: NominalTerms | None = None
        self.geom_ids, self.geoms = visible_geoms(self.model, self.index.joint_id)
        self._meshes: tuple[MeshData | None, ...] | None = None
        self._prepare_period_loop()

    def _set_physics_step(self, force: bool) -> None:
        """MuJoCo's step: ``sim.physics_dt``, else the model's ``<option timestep>`` (the control
        period when that is longer); no auto-reset; the work it implies checked before any buffer."""
        cfg, m = self.cfg, self.model
        # A diverged run must stop, not be reset silently by MuJoCo.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        if cfg.sim.physics_dt <= 0 and not (np.isfinite(m.opt.timestep) and m.opt.timestep > 0):
            raise ModelError(
                f"model {self.model_path}: <option timestep> = {float(m.opt.timestep)!r} must be a finite "
                "number > 0 (or pass --physics-dt)"
            )
        model_dt, control_dt = float(m.opt.timestep), cfg.sim.control_dt
        self.physics_dt = cfg.sim.physics_dt if cfg.sim.physics_dt > 0 else model_dt
        if cfg.sim.physics_dt <= 0 and model_dt > control_dt:
            # a step longer than the control period can never divide it: step at the control period
            self.physics_dt = control_dt
            keep = f", or --set sim.control_dt={model_dt:g} to keep the model's"  # only if the limits accept it
            self.notes.append(
                f"the <option timestep> {model_dt:g} s of {self.model_path.name} is longer than the "
                f"control period {control_dt:g} s: MuJoCo steps at {control_dt:g} s (--physics-dt "
                f"to choose the step{keep if accepts(cfg, {'sim.control_dt': model_dt}) else ''})"
            )
        where = f" (<option timestep> of {self.model_path})" if cfg.sim.physics_dt <= 0 else ""
        self.n_substeps = check_divides(control_dt, self.physics_dt, where)
        check_work(cfg, self.physics_dt, force=force, scene_bytes=self._scene_bytes)  # before the period buffers
        m.opt.timestep = self.physics_dt

    def _index_followers(self) -> FollowerIndex:
        """Each follower's joint and actuator in the compiled scene (``f<i>/`` prefixes)."""
        m, n = self.model, self.cfg.scene.n_followers
        joints, actuators = self.followers.joints, self.followers.actuators
        names = names_by_prefix(m)
        ids = [
            resolve_follower(m, f"f{i + 1}/", joints[i], actuators[i], str(self.model_paths[i]), names=names)
            for i in range(n)
        ]
        jid = np.array([j for j, _ in ids])
        aid = np.array([a for _, a in ids])
        jtypes = tuple("hinge" if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) else "slide" for j in jid)
        return FollowerIndex(
            joint_id=jid,
            qpos_adr=m.jnt_qposadr[jid].astype(np.int64),
            dof_adr=m.jnt_dofadr[jid].astype(np.int64),
            actuator_id=aid,
            joint_names=tuple(object_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in jid),
            actuator_names=tuple(object_name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in aid),
            joint_type=jtypes[0] if len(set(jtypes)) == 1 else "mixed",
            gear=m.actuator_gear[aid, 0].copy(),
            joint_types=jtypes,
        )

    def _disturbance_settings(self) -> None:
        """Who gets the paper arm's f and fault, σ_w per follower, the fault's μ and onset."""
        cfg, d = self.cfg, self.cfg.disturbance
        #: which followers receive the paper arm's f and fault, ``(N,)`` bool (``disturbance.paper_terms``)
        arm = {p: is_paper_arm(p) for p in set(self.model_paths)}  # one file test per distinct model
        self.paper_mask = np.array(
            [d.paper_terms == "on" or (d.paper_terms == "auto" and arm[p]) for p in self.model_paths]
        )
        self.any_paper_terms = bool(self.paper_mask.any())  #: some follower gets f and the fault
        #: which followers are the paper's arm, ``(N,)`` bool (``wiener_intensity = "auto"`` gives them 1 N·m·s^½)
        self.is_paper_arm = np.array([arm[p] for p in self.model_paths])
        #: σ_w per follower, ``(N,)``: a number for all, or "auto" (1 on the paper's arm, else relative to the
        #: actuator's force limit; :func:`etc_mujoco.plant.nominal.resolve` completes unlimited actuators)
        self.wiener = self._default_wiener()
        self.fault_mu = np.asarray(cfg.per_follower("disturbance", "fault_mu"))
        self.fault_t0 = np.asarray(cfg.per_follower("disturbance", "fault_t0"))

    def _default_wiener(self) -> FloatArray:
        d = self.cfg.disturbance
        if not isinstance(d.wiener_intensity, str):
            return np.full(self.n, float(d.wiener_intensity))
        from .nominal import force_limit

        limit = force_limit(self.model, self.index.actuator_id, self.index.joint_id)
        relative = np.where(np.isfinite(limit), d.wiener_relative * np.where(np.isfinite(limit), limit, 0.0), 0.0)
        return np.where(self.is_paper_arm, 1.0, relative)

    def set_wiener(self, sigma: npt.ArrayLike) -> None:
        """Replace σ_w per follower (``(N,)``) before the run starts."""
        self.wiener = np.broadcast_to(np.asarray(sigma, float), (self.n,)).copy()
        self._prepare_period_loop()

    # ----------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.index.joint_id.shape[0])

    @property
    def home_y(self) -> FloatArray:
        """Each follower joint's home position, ``(N,)``: ``scene.theta0`` is added to it."""
        return self.qpos_home[self.index.qpos_adr].copy()

    def reset(self, y0: npt.ArrayLike, y_dot0: npt.ArrayLike) -> None:
        """The home pose (keyframe or qpos0, :mod:`.adapt`) and the held servos' ctrl, then each
        follower joint set to (y0, ẏ0)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.qpos_home
        self.data.qpos[self.index.qpos_adr] = np.asarray(y0, dtype=float)
        self.data.qvel[self.index.dof_adr] = np.asarray(y_dot0, dtype=float)
        self.data.ctrl[:] = self.ctrl_home
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def observe(self) -> tuple[FloatArray, FloatArray]:
        """(y, ẏ): follower joint positions and velocities, fresh copies, shape ``(N,)``."""
        yv, ydv = self._y_view, self._yd_view
        if yv is not None and ydv is not None:
            return yv.copy(), ydv.copy()
        return self.data.qpos[self.index.qpos_adr].copy(), self.data.qvel[self.index.dof_adr].copy()

    def command(self, torque: FloatArray) -> None:
        """Hold ``torque`` (joint generalized force) on the actuators: ctrl = torque / (gain · gear)."""
        np.divide(torque, self._gain, self._ctrl)
        if self._ctrl_view is not None:
            self._ctrl_view[...] = self._ctrl
        else:
            self.data.ctrl[self.index.actuator_id] = self._ctrl

    # ----------------------------------------------------------------------------------------
    def _prepare_period_loop(self) -> None:
        """Everything :meth:`step_period` can decide once: which terms are on, views, buffers.

        The follower joints' ``qpos``/``qvel``/``qfrc_applied`` entries are held as numpy *views*
        into MjData when their addresses are evenly spaced (one joint per follower: always), so
        the physics-step loop reads and writes them without gathering.
        """
        dta, idx, d = self.data, self.index, self.cfg.disturbance
        n, n_sub = self.n, self.n_substeps
        mask = self.paper_mask
        #: which disturbance terms are on (tests/conftest.py::paper_disturbance is the plain oracle of step_period)
        self._f_det = self.any_paper_terms and d.f_mode == "deterministic"
        self._f_diffusion = self.any_paper_terms and d.f_mode == "diffusion" and d.noise
        self._fault_on = self.any_paper_terms and d.fault
        self._wiener = d.noise and d.f_mode in ("deterministic", "wiener") and bool(np.any(self.wiener > 0))
        self._all_paper = bool(mask.all())
        #: no follower's fault has started before this time [s] (c_i(t) = 0 for t < T_0,i)
        self._fault_start = float(np.min(self.fault_t0[mask])) if self.any_paper_terms else np.inf
        self._sqrt_dt = np.sqrt(self.physics_dt)
        self._sub_t = np.arange(n_sub) * self.physics_dt  # t_k − t_0 of the period's physics steps
        # (deterministic, fault, noise) of every physics step of a period; never-written entries stay 0
        self._terms = np.zeros((n_sub, 3, n))
        self._rows = [tuple(self._terms[k]) for k in range(n_sub)]
        self._scratch = np.zeros((4, n))
        self._times = TimeTable(
            self.cfg.sim.control_dt,
            self._sub_t,
            self.fault_t0,
            -self.fault_mu,
            fault_on=self._fault_on,
            fault_start=self._fault_start,
            need_f=bool(self._f_det or self._f_diffusion),
        )
        self._y_view = field_view(dta.qpos, idx.qpos_adr)
        self._yd_view = field_view(dta.qvel, idx.dof_adr)
        self._qfrc_view = field_view(dta.qfrc_applied, idx.dof_adr)
        self._ctrl_view = field_view(dta.ctrl, idx.actuator_id)
        self._no_draws = np.zeros((0, n))
        self._fault_rows_zero = True  # the fault rows of _terms hold zeros (no fault period written yet)
        self._warnings = dta.warning.number  # MjData's warning counters (a live view)

    def step_period(self, t0: float) -> dict[str, FloatArray]:
        """Advance one control period (``n_substeps`` physics steps) with the held control.

        Disturbances are re-evaluated from the state at every physics step (the module docstring has
        the formulas), with everything that is constant over the period done once per period: sin t_k
        and the fault factor c_i(t_k) of all its steps, sin u of the held torque, the period's Wiener
        draws (one block of the same stream). tests/test_plant.py::test_fast_step_period_equals_per_step_disturbance
        compares it with the plain per-step oracle tests/conftest.py::paper_disturbance.

        Args:
            t0: the period's start time t_k [s].

        Returns:
            The period's mean injected torques ``{"deterministic", "fault", "noise"}`` and
            ``"applied"`` (the actuator joint force MuJoCo applied, after its own clipping; constant
            over the period), each ``(N,)``.

        Raises:
            DivergenceError: a non-finite state or MuJoCo's bad-acceleration warning.
        """
        applied = self._applied_force()  # ctrl is held over the period: the same force every substep
        c = self._period_constants(t0, applied)
        self._physics_steps(c.ts, c.period)
        self.check_finite()
        mean = np.add.reduce(self._terms, axis=0)  # Σ_k over the period, in step order
        mean /= self.n_substeps
        return {"deterministic": mean[0], "fault": mean[1], "noise": mean[2], "applied": applied}

    def _period_constants(self, t0: float, applied: FloatArray) -> "_Constants":
        """What is constant over the period from ``t0``: the Wiener torques of every step (written
        into the noise rows), the time-only constants (:class:`~.period_times.TimeTable`: t_k,
        −c_i(t_k), 0.1 sin t_k), sin u of the held torque."""
        terms = self._terms
        draws = self.noise.draw_block(self.n_substeps) if (self._wiener or self._f_diffusion) else self._no_draws
        if self._wiener:  # σ_w ΔW/Δt with ΔW ~ N(0, Δt)  →  σ_w N(0,1)/√Δt, for every step at once
            noise = terms[:, 2]
            np.multiply(self.wiener, draws, out=noise)
            np.divide(noise, self._sqrt_dt, out=noise)
        times = self._times.period(t0)
        sin_u = self._no_draws
        if times.fault:
            sin_u = np.sin(applied)
            self._fault_rows_zero = False
        elif not self._fault_rows_zero:
            terms[:, 1] = 0.0
            self._fault_rows_zero = True
        need_f = bool(self._f_det or self._f_diffusion)
        period = _Period(draws=draws, fault=times.fault, neg_c=times.neg_c, sin_u=sin_u, need_f=need_f, st=times.st)
        return _Constants(times.ts, period)

    def _physics_steps(self, ts: npt.NDArray[np.floating], c: _Period) -> None:
        """The period's physics steps: the disturbance terms from the state of each step into
        ``qfrc_applied`` (and the period's rows of :attr:`_terms`), then ``mj_step``."""
        m, dta = self.model, self.data
        rows = self._rows
        draws, fault, neg_c, sin_u, need_f, st = c.draws, c.fault, c.neg_c, c.sin_u, c.need_f, c.st
        mask = None if self._all_paper else self.paper_mask
        yv, ydv, qv = self._y_view, self._yd_view, self._qfrc_view
        idx = self.index
        yyd, f, cos_t, tmp = self._scratch  # θθ̇, f, 0.1 sin t cos(θθ̇), scratch
        # BADQACC: bad acceleration; BADCTRL: |ctrl| > 1e10 or NaN (MuJoCo zeroes it)
        warn, iq, ic = self._warnings, _BADQACC, _BADCTRL
        warn_before, ctrl_before = int(warn[iq]), int(warn[ic])
        mj_step = mujoco.mj_step
        n_sub = self.n_substeps
        poll = self.interrupt_check if n_sub > POLL_SUBSTEPS else None
        gather = yv is None or ydv is None
        y, yd = (yv, ydv) if yv is not None and ydv is not None else (dta.qpos[:0], dta.qvel[:0])
        for k in range(n_sub):
            if poll is not None and k % POLL_SUBSTEPS == POLL_SUBSTEPS - 1 and poll():
                raise KeyboardInterrupt  # the loop ends the run at t0: this period is not recorded
            if gather:
                y, yd = dta.qpos[idx.qpos_adr], dta.qvel[idx.dof_adr]
            det_k, fault_k, noise_k = rows[k]
            np.multiply(y, yd, yyd)  # θ θ̇
            if need_f:  # f = θ̇² sin θ + 0.1 sin t cos(θ θ̇)
                np.cos(yyd, cos_t)
                np.multiply(st[k], cos_t, cos_t)
                np.multiply(yd, yd, f)
                np.sin(y, tmp)
                np.multiply(f, tmp, f)
                np.add(f, cos_t, f)
                if self._f_det:  # deterministic = −f
                    np.negative(f, out=det_k) if mask is None else np.negative(f, out=det_k, where=mask)
                else:  # diffusion: −f ΔW/Δt
                    np.negative(f, f)
                    np.multiply(f, draws[k], f)
                    if mask is None:
                        np.divide(f, self._sqrt_dt, noise_k)
                    else:
                        np.divide(f, self._sqrt_dt, out=noise_k, where=mask)
            if fault:  # fault = −c ξ, ξ = 10 (θ θ̇ + sin u) + 8
                np.add(yyd, sin_u, tmp)
                np.multiply(10.0, tmp, tmp)
                np.add(tmp, 8.0, tmp)
                if mask is None:
                    np.multiply(neg_c[k], tmp, fault_k)
                else:
                    np.multiply(neg_c[k], tmp, out=fault_k, where=mask)
            if qv is not None:
                np.add(det_k, fault_k, qv)
                np.add(qv, noise_k, qv)
            else:
                dta.qfrc_applied[idx.dof_adr] = det_k + fault_k + noise_k
            mj_step(m, dta)
            if warn[iq] != warn_before or warn[ic] != ctrl_before:
                raise_divergence(
                    warn, self.data.qvel[self.index.dof_adr], self._ctrl, float(ts[k]), warn_before, ctrl_before
                )

    def _applied_force(self) -> FloatArray:
        """Joint force the actuators apply for the held ctrl, ``(N,)``: MuJoCo's own ``qfrc_actuator``.

        ``mj_fwdActuation`` clips as MuJoCo does in ``mj_step`` (ctrlrange unless clampctrl is
        disabled, forcerange, gear, the joint's actuatorfrcrange; zero with actuation disabled);
        for a hinge/slide transmission the moment is the constant gear, so computing it before the
        period's steps gives the force every one of them applies. tests/test_models.py keeps the
        clipping chain written out by hand as its oracle.
        """
        mujoco.mj_fwdActuation(self.model, self.data)
        return self.data.qfrc_actuator[self.index.dof_adr]

    def check_finite(self) -> None:
        """Raise :class:`DivergenceError` if any follower's position or velocity is non-finite or huge."""
        y, yd = self._y_view, self._yd_view  # no copies for the common case
        if y is None or yd is None:
            y, yd = self.observe()
        top = np.maximum.reduce  # ndarray.max without its Python wrapper
        if top(np.abs(y)) <= 1e6 and top(np.abs(yd)) <= 1e6:  # one test for the common case (NaN fails it)
            return
        y, yd = self.observe()
        bad = ~np.isfinite(y) | ~np.isfinite(yd) | (np.abs(yd) > 1e6) | (np.abs(y) > 1e6)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            q = "qvel" if not np.isfinite(yd[i]) or abs(yd[i]) > 1e6 else "qpos"
            raise DivergenceError(self.time, i + 1, q, float(yd[i] if q == "qvel" else y[i]))

    # ----------------------------------------------------------------------------------------
    def geom_poses(self) -> tuple[FloatArray, FloatArray]:
        """World positions ``(G, 3)`` and row-major rotation matrices ``(G, 9)`` of the visible geoms."""
        return self.data.geom_xpos[self.geom_ids].copy(), self.data.geom_xmat[self.geom_ids].copy()

    def drawing_extra(self) -> dict[str, object]:
        """Joint anchors, axes and reach of each follower (:func:`etc_mujoco.plant.geoms.drawing_extra`)."""
        return drawing_extra(self.model, self.index, self.geom_ids, self.geoms)

    def geom_meshes(self) -> tuple[MeshData | None, ...]:
        """The triangles of the visible mesh geoms (:func:`etc_mujoco.plant.geoms.geom_meshes`),
        read on the first call: only a recording run needs them."""
        if self._meshes is None:
            self._meshes = geom_meshes(self.model, self.geom_ids)
        return self._meshes

    def nominal_terms(self) -> tuple[FloatArray, FloatArray]:
        """(effective inertia 1/(M⁻¹)_jj, bias feed-forward 𝓘 (M⁻¹(qfrc_bias − qfrc_passive))_j) of every
        follower joint at the current state, ``(N,)`` each (:class:`etc_mujoco.plant.nominal.NominalTerms`;
        the simulation's data is not touched)."""
        if self._nominal is None:
            from .nominal import NominalTerms

            self._nominal = NominalTerms(self.model, self.index.dof_adr)
        return self._nominal.evaluate(self.data.qpos, self.data.qvel)

    def inertia(self) -> FloatArray:
        """Diagonal of the joint-space mass matrix at each follower's dof, ``(N,)``."""
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[self.index.dof_adr, self.index.dof_adr].copy()

    def damping(self) -> FloatArray:
        return self.model.dof_damping[self.index.dof_adr].copy()
