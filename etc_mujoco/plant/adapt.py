"""Real robots as followers: the follower model adapted at compile time through MuJoCo's ``MjSpec``.

The user's file is never edited. From the model compiled alone, :func:`plan_follower` decides,
by the settings ``scene.servo``, ``scene.others`` and ``scene.base`` (docs/models.md, "Real
robots"), what happens to each part of one follower model; :func:`apply_plan` makes those
changes on a spec — the model alone (for the dry runs) or the composed scene, under a follower's
name prefix — and :func:`home_qpos` gives the pose the adapted model starts in:

* the follower joint's **servo** (a position or velocity servo: affine bias or integrator
  dynamics) becomes a torque motor, ctrl = force, whose range is the servo's force range, or
  else what its gain and ctrl range imply;
* the **other joints** that an actuator drives (directly or through a tendon) are *locked* at the
  home pose (their degrees of freedom removed, the body frames moved to where those joints held
  them), *held* there by their own servos, or left *passive* with their actuators removed;
  joints no actuator drives stay passive, as written;
* a **floating base** (a free joint, or the undriven joints of a world-attached body that can
  slide: dm_control's planar walkers) is fixed at the home pose, or kept free;
* the **home pose** is the keyframe ``home``, else the first keyframe, else ``qpos0``; the
  follower joint's home value is moved inside its range when it lies outside or too near a limit
  (:func:`follower_home`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt

from ..errors import ModelError
from .follower_index import is_servo

FloatArray = npt.NDArray[np.float64]

_JOINT, _ACT, _TENDON = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_TENDON
_FREE, _BALL, _SLIDE, _HINGE = (
    int(t)
    for t in (
        mujoco.mjtJoint.mjJNT_FREE,
        mujoco.mjtJoint.mjJNT_BALL,
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_HINGE,
    )
)
_JOINT_TRN = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))

#: A follower joint's home value is kept at least this share of its range's width from either limit ...
HOME_MARGIN_SHARE = 0.25
#: ... or this far [rad or m] when that is less.
HOME_MARGIN_MAX = 0.5

OTHERS = ("lock", "hold", "passive")
BASES = ("fixed", "free")
SERVOS = ("replace", "refuse")


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(m, obj, i) or ""


def servo_force_range(m: mujoco.MjModel, a: int) -> float:
    """The largest force a servo gives: its force range, else gain × the span its ctrl range allows
    (kp·(hi − lo) for a position servo, kv·max|ctrl| for a velocity servo); inf when unlimited."""
    if m.actuator_forcelimited[a]:
        return float(min(abs(m.actuator_forcerange[a, 0]), abs(m.actuator_forcerange[a, 1])))
    if not m.actuator_ctrllimited[a]:
        return float("inf")
    lo, hi = (float(x) for x in m.actuator_ctrlrange[a])
    kp = -float(m.actuator_biasprm[a, 1])
    gain = abs(float(m.actuator_gainprm[a, 0]))
    return gain * (hi - lo) if kp != 0 else gain * max(abs(lo), abs(hi))


@dataclass
class Plan:
    """What :func:`apply_plan` does to one follower model; names are those of the user's file.

    Attributes:
        motor: the follower's servo replaced by a torque motor, with ±``motor_force``; '' = none,
            ``@joint`` = the unnamed servo of that joint.
        locked: joints removed (their dofs gone), in model order.
        frames: body → its frame (pos, quat in the parent's frame) with its locked joints at home.
        constrained: joints locked by an equality constraint instead (a frame or joint order that
            a moved body frame cannot express), with their home value.
        removed_actuators, removed_tendons: named elements that went with them (sensors and
            equality constraints on removed elements go too, found by what they refer to).
        held: actuator name → the ctrl that holds it at home (its servo's setpoint).
        moving: the other driven joints that still move (held by servos, or passive).
        free_base: the free joint's body → its home (pos, quat); the joint is removed.
        excludes: body pairs whose contacts MuJoCo filtered as parent and child, excluded
            explicitly: a locked chain is welded to the world, where that filter no longer applies.
        ground_off: the base is fixed, so the model hangs: the geoms of its worldbody (the ground
            it would stand on) stay drawn but no longer collide.
        home: joint name → its home qpos values in the adapted model.
        notes: one line per change, for the run to print.
    """

    motor: str = ""
    motor_force: float = float("inf")
    locked: list[str] = field(default_factory=list)
    frames: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    constrained: list[tuple[str, float]] = field(default_factory=list)
    removed_actuators: list[str] = field(default_factory=list)
    removed_tendons: list[str] = field(default_factory=list)
    held: dict[str, float] = field(default_factory=dict)
    moving: list[str] = field(default_factory=list)
    free_base: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    excludes: list[tuple[str, str]] = field(default_factory=list)
    ground_off: bool = False
    home: dict[str, FloatArray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def changes(self) -> bool:
        """Whether the adapted model differs from the user's at all."""
        return bool(
            self.motor
            or self.locked
            or self.constrained
            or self.removed_actuators
            or self.held
            or self.free_base
            or self.ground_off
        )


def home_key(m: mujoco.MjModel) -> int:
    """The keyframe the home pose comes from: ``home``, else the first; -1 when there is none."""
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    return int(k) if k >= 0 else (0 if m.nkey > 0 else -1)


def _home_vector(m: mujoco.MjModel) -> FloatArray:
    k = home_key(m)
    return (m.key_qpos[k] if k >= 0 else m.qpos0).astype(float).copy()


def follower_home(m: mujoco.MjModel, jid: int, value: float) -> float:
    """``value`` moved inside the joint's range, at least min(HOME_MARGIN_SHARE × width,
    HOME_MARGIN_MAX) from either limit (unchanged when it already is, or when unlimited)."""
    if not m.jnt_limited[jid]:
        return value
    lo, hi = (float(x) for x in m.jnt_range[jid])
    margin = min(HOME_MARGIN_SHARE * (hi - lo), HOME_MARGIN_MAX)
    return float(min(max(value, lo + margin), hi - margin))


def drives(m: mujoco.MjModel) -> dict[int, list[int]]:
    """joint id → the actuators that drive it, directly or through a fixed tendon that holds it."""
    out: dict[int, list[int]] = {}
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) in _JOINT_TRN:
            out.setdefault(int(m.actuator_trnid[a, 0]), []).append(a)
        elif int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON):
            for j in tendon_joints(m, int(m.actuator_trnid[a, 0])):
                out.setdefault(j, []).append(a)
    return out


def tendon_joints(m: mujoco.MjModel, t: int) -> list[int]:
    """The joints a fixed tendon is made of (none for a spatial tendon)."""
    adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
    return [
        int(m.wrap_objid[w]) for w in range(adr, adr + num) if int(m.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT)
    ]


def base_joints(m: mujoco.MjModel, driven: dict[int, list[int]]) -> list[int]:
    """A floating base: every free joint, and the joints of a body attached to the world that has
    a slide joint and no driven joint (dm_control's planar walkers: rootx, rootz, rooty)."""
    out = [j for j in range(m.njnt) if int(m.jnt_type[j]) == _FREE]
    for b in range(1, m.nbody):
        if int(m.body_parentid[b]) != 0:
            continue
        js = list(range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])))
        if any(int(m.jnt_type[j]) == _SLIDE for j in js) and not any(j in driven for j in js):
            out += [j for j in js if j not in out]
    return sorted(out)


def _decide(
    m: mujoco.MjModel, jid: int, aid: int, others: str, base: str, where: str
) -> tuple[list[int], list[int], list[int], list[int]]:
    """(joints to lock, joints whose servos hold them, actuators to remove, free joints to fix)."""
    driven = drives(m)
    bases = base_joints(m, driven)
    lock: list[int] = []
    hold: list[int] = []
    remove: list[int] = []
    free: list[int] = []
    for j in range(m.njnt):
        if j == jid:
            continue
        if j in bases:
            if base == "free" and int(m.jnt_type[j]) == _FREE:
                raise ModelError(
                    f"{where}: scene.base = 'free' cannot keep the free joint {_name(m, _JOINT, j)!r}: each follower "
                    "sits in its own frame of the scene, where MuJoCo allows no free joint; use scene.base=fixed"
                )
            if base == "fixed":
                (free if int(m.jnt_type[j]) == _FREE else lock).append(j)
            continue
        acts = [a for a in driven.get(j, []) if a != aid]
        if not acts:
            continue  # no actuator drives it: passive, as written
        if others == "passive":
            remove += [a for a in acts if a not in remove]
            hold.append(j)  # not held: moving, like a held one (the caller tells them apart)
        elif others == "hold" and all(is_servo(m, a) for a in acts):
            hold.append(j)
        else:
            lock.append(j)
    return lock, hold, remove, free


def _quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def _rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, v, q)
    return out


def folded_frame(m: mujoco.MjModel, body: int, joints: list[int], home: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The body frame (pos, quat in its parent's frame) in which ``joints`` — the first joints of
    ``body``, in order — sit at their ``home`` values, as MuJoCo's kinematics moves it:
    a hinge turns the frame about its anchor p by q − ref (quat ⊗ axisangle(axis, q − ref),
    pos = anchor − R·p), a slide shifts it by axis·(q − ref), a ball turns it by its quaternion."""
    pos, quat = m.body_pos[body].astype(float).copy(), m.body_quat[body].astype(float).copy()
    for j in joints:
        adr, kind = int(m.jnt_qposadr[j]), int(m.jnt_type[j])
        p, axis = m.jnt_pos[j].astype(float), m.jnt_axis[j].astype(float)
        if kind == _SLIDE:
            pos = pos + _rotate(quat, axis) * (home[adr] - m.qpos0[adr])
            continue
        if kind == _HINGE:
            qloc = np.zeros(4)
            mujoco.mju_axisAngle2Quat(qloc, axis, float(home[adr] - m.qpos0[adr]))
        else:  # ball: qpos is the rotation itself (qpos0 is the identity)
            qloc = home[adr : adr + 4] / np.linalg.norm(home[adr : adr + 4])
        anchor = pos + _rotate(quat, p)
        quat = _quat_mul(quat, qloc)
        pos = anchor - _rotate(quat, p)
    return pos, quat / np.linalg.norm(quat)


@dataclass(frozen=True)
class Settings:
    """``scene.servo``, ``scene.others`` and ``scene.base`` (docs/models.md, "Real robots")."""

    servo: str = "replace"
    others: str = "lock"
    base: str = "fixed"


def plan_follower(m: mujoco.MjModel, spec: mujoco.MjSpec, jid: int, aid: int, settings: Settings, where: str) -> Plan:
    """What to change in the follower model ``m`` (compiled alone from ``spec``, the user's file)
    whose follower is joint ``jid`` driven by actuator ``aid``; ``where`` names it in messages."""
    plan = Plan()
    home = _home_vector(m)
    adr = int(m.jnt_qposadr[jid])
    home[adr] = follower_home(m, jid, float(home[adr]))
    if is_servo(m, aid):
        # an unnamed servo is found by its joint (names in a composed scene are the file's, prefixed)
        plan.motor, plan.motor_force = _name(m, _ACT, aid) or f"@{_name(m, _JOINT, jid)}", servo_force_range(m, aid)
        plan.notes.append(
            f"{where}: the servo {plan.motor!r} on the follower joint is replaced by a torque motor of "
            f"±{plan.motor_force:.4g} (its force range){'' if m.actuator_forcelimited[aid] else ' from its gain and ctrl range'}"
            " (scene.servo=refuse keeps the model's servo and refuses it)"
        )
    lock, hold, remove, free = _decide(m, jid, aid, settings.others, settings.base, where)
    _plan_locks(m, spec, lock, home, plan)
    _plan_removals(m, plan)
    plan.removed_actuators += [_name(m, _ACT, a) for a in remove if _name(m, _ACT, a) not in plan.removed_actuators]
    for j in free:
        b = int(m.jnt_bodyid[j])
        a0 = int(m.jnt_qposadr[j])
        plan.free_base[_name(m, mujoco.mjtObj.mjOBJ_BODY, b)] = (home[a0 : a0 + 3].copy(), home[a0 + 3 : a0 + 7].copy())
    key = home_key(m)
    plan.moving = [_name(m, _JOINT, j) or f"#{j}" for j in hold]
    hold = [] if settings.others == "passive" else hold
    for j in hold:
        for a in drives(m)[j]:
            if a == aid:
                continue
            kp = -float(m.actuator_biasprm[a, 1])
            joint_servo = int(m.actuator_trntype[a]) in _JOINT_TRN
            value = (
                home[int(m.jnt_qposadr[j])]
                if joint_servo and kp != 0
                else 0.0
                if joint_servo
                else (float(m.key_ctrl[key, a]) if key >= 0 else 0.0)
            )
            plan.held[_name(m, _ACT, a)] = float(value)
    gone = {mujoco.mj_name2id(m, _JOINT, n) for n in plan.locked} | set(free)
    plan.home = {
        _name(m, _JOINT, j): home[int(m.jnt_qposadr[j]) : int(m.jnt_qposadr[j]) + _width(m, j)].copy()
        for j in range(m.njnt)
        if j not in gone
    }
    plan.excludes = parent_pairs(m) if plan.locked or free else []
    plan.ground_off = bool(free) or any(j in base_joints(m, drives(m)) for j in lock)
    _plan_notes(m, plan, lock, hold, remove, free, where)
    return plan


def parent_pairs(m: mujoco.MjModel) -> list[tuple[str, str]]:
    """The named body pairs whose contacts MuJoCo's parent filter drops in ``m``: x and y where
    y's weld body has a parent whose weld body is x's, neither welded to the world."""
    weld, parent = m.body_weldid, m.body_parentid
    out = []
    for y in range(1, m.nbody):
        w = int(weld[y])
        pw = int(weld[parent[w]]) if w != 0 else 0
        if w == 0 or pw == 0:
            continue
        for x in np.flatnonzero(weld == pw):
            nx, ny = _name(m, mujoco.mjtObj.mjOBJ_BODY, int(x)), _name(m, mujoco.mjtObj.mjOBJ_BODY, y)
            if nx and ny:
                out.append((nx, ny))
    return out


def _width(m: mujoco.MjModel, j: int) -> int:
    return {_FREE: 7, _BALL: 4}.get(int(m.jnt_type[j]), 1)


def _plan_locks(m: mujoco.MjModel, spec: mujoco.MjSpec, lock: list[int], home: FloatArray, plan: Plan) -> None:
    """Locked joints that lead their body's joint list are folded into the body frame (dofs
    removed); a locked hinge/slide after a kept joint, or on a body in a ``<frame>``, is held by
    an equality constraint q = home instead; a ball there stays passive."""
    by_body: dict[int, list[int]] = {}
    for j in lock:
        by_body.setdefault(int(m.jnt_bodyid[j]), []).append(j)
    for b, js in by_body.items():
        first = int(m.body_jntadr[b])
        bname = _name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        sb = spec.body(bname) if bname else None
        lead = 0
        while lead < len(js) and js[lead] == first + lead:
            lead += 1
        if sb is None or sb.frame is not None or not all(_name(m, _JOINT, j) for j in js[:lead]):
            lead = 0
        if lead:
            plan.frames[bname] = folded_frame(m, b, js[:lead], home)
            plan.locked += [_name(m, _JOINT, j) for j in js[:lead]]
        for j in js[lead:]:
            if int(m.jnt_type[j]) in (_HINGE, _SLIDE) and _name(m, _JOINT, j):
                plan.constrained.append((_name(m, _JOINT, j), float(home[int(m.jnt_qposadr[j])])))
            else:
                plan.notes.append(f"joint #{j} {_name(m, _JOINT, j)!r} cannot be locked here and stays passive")


def _plan_removals(m: mujoco.MjModel, plan: Plan) -> None:
    """The named actuators and fixed tendons that lose a joint with :attr:`Plan.locked`."""
    locked = {mujoco.mj_name2id(m, _JOINT, n) for n in plan.locked}
    tendons = [t for t in range(m.ntendon) if set(tendon_joints(m, t)) & locked]
    for t in tendons:
        if not _name(m, _TENDON, t):
            raise ModelError(
                "an unnamed tendon holds a joint to be locked: name it, or use scene.others=hold or passive"
            )
    plan.removed_tendons = [_name(m, _TENDON, t) for t in tendons]
    for a in range(m.nu):
        trn, target = int(m.actuator_trntype[a]), int(m.actuator_trnid[a, 0])
        if (trn in _JOINT_TRN and target in locked) or (trn == int(mujoco.mjtTrn.mjTRN_TENDON) and target in tendons):
            if _name(m, _ACT, a):  # an unnamed one goes by its target (apply_plan)
                plan.removed_actuators.append(_name(m, _ACT, a))


def _names(m: mujoco.MjModel, obj: mujoco.mjtObj, ids: list[int]) -> str:
    shown = [_name(m, obj, i) or f"#{i}" for i in ids]
    return ", ".join(shown[:4]) + (f" and {len(shown) - 4} more" if len(shown) > 4 else "")


def _plan_notes(
    m: mujoco.MjModel, plan: Plan, lock: list[int], hold: list[int], remove: list[int], free: list[int], where: str
) -> None:
    """One line per kind of change, naming the setting that chooses it."""
    bases = [j for j in lock if j in base_joints(m, drives(m))]
    others = [j for j in lock if j not in bases]
    if free or bases:
        plan.notes.append(
            f"{where}: the floating base ({_names(m, _JOINT, free + bases)}) is fixed at the home pose, "
            "hanging (the ground of its worldbody collides no more; scene.base=free keeps it free)"
        )
    if others:
        plan.notes.append(
            f"{where}: {len(others)} other driven joint(s) locked at the home pose ({_names(m, _JOINT, others)}; "
            "scene.others=hold or passive)"
        )
    if hold:
        plan.notes.append(
            f"{where}: {len(hold)} other joint(s) held at the home pose by their servos ({_names(m, _JOINT, hold)})"
        )
    if remove:
        plan.notes.append(f"{where}: the other actuators are removed, their joints passive ({_names(m, _ACT, remove)})")


def apply_plan(spec: mujoco.MjSpec, plan: Plan, prefix: str = "") -> None:
    """Make ``plan``'s changes on ``spec``: the model alone (``prefix`` '') or a composed scene in
    which this follower's names start with ``prefix``. Keyframes are removed when joints or
    actuators are (their sizes would no longer match: the run starts from :func:`home_qpos`)."""
    p = prefix
    for b1, b2 in plan.excludes:
        spec.add_exclude(bodyname1=p + b1, bodyname2=p + b2)
    if plan.ground_off:
        for g in (spec.worldbody if not p else spec.body(p)).geoms:
            g.contype, g.conaffinity = 0, 0
    if plan.motor:
        act = (
            spec.actuator(p + plan.motor)
            if not plan.motor.startswith("@")
            else next(a for a in spec.actuators if a.target == p + plan.motor[1:])
        )
        force = plan.motor_force
        forcerange = np.array(act.forcerange, float).copy()
        act.set_to_motor()  # ctrl = force: gain 1, no bias, no dynamics
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE if np.isfinite(force) else mujoco.mjtLimited.mjLIMITED_FALSE
        if np.isfinite(force):
            act.ctrlrange = [-force, force]
        act.forcerange = forcerange
    for body, (pos, quat) in plan.frames.items():
        _set_frame(spec.body(p + body), pos, quat)
    for body, (pos, quat) in plan.free_base.items():
        b = spec.body(p + body)
        _set_frame(b, pos, quat)
        for j in [j for j in spec.joints if j.parent.name == b.name and j.type == mujoco.mjtJoint.mjJNT_FREE]:
            spec.delete(j)
    joints = {p + n for n in plan.locked}
    tendons = {p + n for n in plan.removed_tendons}
    acts = {p + n for n in plan.removed_actuators}
    acts |= {a.name for a in spec.actuators if a.target in joints | tendons and a.name}
    _delete_dependents(spec, joints, tendons, acts)
    for name, value in plan.constrained:
        eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=p + name)
        eq.data[:5] = [value, 0.0, 0.0, 0.0, 0.0]
    if joints or acts or plan.free_base:
        for key in list(spec.keys):
            spec.delete(key)


def _set_frame(body, pos: FloatArray, quat: FloatArray) -> None:
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    body.pos = pos
    body.quat = quat


def _delete_dependents(spec: mujoco.MjSpec, joints: set[str], tendons: set[str], acts: set[str]) -> None:
    """Delete the joints, tendons and actuators named, and every actuator, sensor and equality
    constraint that refers to one of them."""
    gone = joints | tendons | acts
    doomed = [a for a in spec.actuators if a.name in acts or a.target in joints | tendons]
    doomed += [s for s in spec.sensors if s.objname in gone or s.refname in gone]
    doomed += [e for e in spec.equalities if e.name1 in gone or e.name2 in gone]
    doomed += [t for t in spec.tendons if t.name in tendons]
    doomed += [j for j in spec.joints if j.name in joints]
    for el in doomed:
        spec.delete(el)


def home_qpos(m: mujoco.MjModel, plan: Plan, prefix: str, qpos: FloatArray) -> None:
    """Write the plan's home pose into ``qpos`` ``(nq,)`` of the compiled adapted model ``m``
    (the pose a run starts from; joints not in the plan keep their values). Not into
    ``m.qpos0``: MuJoCo turns a hinge by q − qpos0, so that would move every body."""
    for name, values in plan.home.items():
        j = mujoco.mj_name2id(m, _JOINT, prefix + name)
        if j >= 0:
            adr = int(m.jnt_qposadr[j])
            qpos[adr : adr + values.size] = values


def held_ctrl(m: mujoco.MjModel, plan: Plan, prefix: str, ctrl: FloatArray) -> None:
    """Set the held servos' setpoints in ``ctrl`` ``(nu,)``."""
    for name, value in plan.held.items():
        a = mujoco.mj_name2id(m, _ACT, prefix + name)
        if a >= 0:
            ctrl[a] = value
