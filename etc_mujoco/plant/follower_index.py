"""Each follower's actuated joint and its motor, found by name in the composed scene.

:func:`resolve_follower` finds a follower's hinge/slide joint and its plain-motor actuator, with
errors that list the candidates; :func:`names_by_prefix` groups every name once so that N
followers resolve in O(N); :class:`FollowerIndex` holds the result (the plant's addresses).
docs/models.md says what a follower model needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from ..config import show
from ..errors import ModelError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FollowerIndex:
    """Addresses of each follower's actuated joint, resolved by name once.

    Attributes (all ``(N,)`` int arrays, 0-based MuJoCo ids/addresses):
        joint_id, qpos_adr, dof_adr, actuator_id.
        joint_names, actuator_names: full (prefixed) names, for messages.
        joint_type: ``"hinge"`` or ``"slide"`` when every follower's joint is of that type, else
            ``"mixed"`` (heterogeneous followers; see ``joint_types``).
        gear: actuator gear[0] per follower (torque = gear · actuator force).
        joint_types: ``"hinge"`` / ``"slide"`` per follower, ``(N,)``.
    """

    joint_id: npt.NDArray[np.int64]
    qpos_adr: npt.NDArray[np.int64]
    dof_adr: npt.NDArray[np.int64]
    actuator_id: npt.NDArray[np.int64]
    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    joint_type: str
    gear: FloatArray
    joint_types: tuple[str, ...] = ()


def object_name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    """The name of MuJoCo object ``i`` of type ``obj``, or ``#i`` when it has none."""
    return mujoco.mj_id2name(model, obj, i) or f"#{i}"


def names_by_prefix(model: mujoco.MjModel) -> dict[str, tuple[list[int], list[int]]]:
    """Joint and actuator ids grouped by the first part of their name (``"f3/"`` for ``"f3/arm/hinge"``).

    One pass over the model, so that resolving N followers is O(N) name lookups, not O(N²).
    """
    out: dict[str, tuple[list[int], list[int]]] = {}
    for slot, (obj, count) in enumerate(
        ((mujoco.mjtObj.mjOBJ_JOINT, model.njnt), (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu))
    ):
        for k in range(count):
            name = object_name(model, obj, k)
            cut = name.find("/")
            out.setdefault(name[: cut + 1] if cut >= 0 else "", ([], []))[slot].append(k)
    return out


def printable(name: str) -> str:
    """A name from the model as a message may show it: control characters (a newline would forge a
    line of its own) escaped as ``--set`` values are (tests/system/test_hostile_limits.py)."""
    return name if name.isprintable() else show(name)[1:-1]


_JOINT, _ACTUATOR = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
_FOLLOWER_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass
class _Candidates:
    """One follower's joints and actuators (ids), and the names and listings its errors show."""

    model: mujoco.MjModel
    prefix: str
    where: str
    joints: list[int]
    acts: list[int]
    joint_acts: dict[int, list[int]]  #: joint id → actuators whose transmission is that joint

    def jname(self, j: int) -> str:
        return printable(object_name(self.model, _JOINT, j)[len(self.prefix) :])

    def aname(self, a: int) -> str:
        return printable(object_name(self.model, _ACTUATOR, a)[len(self.prefix) :])

    def kind(self, j: int) -> str:
        return mujoco.mjtJoint(self.model.jnt_type[j]).name.removeprefix("mjJNT_").lower()

    @property
    def actuated(self) -> list[int]:
        return [j for j in self.joints if j in self.joint_acts]

    @property
    def usable(self) -> list[int]:
        return [j for j in self.actuated if int(self.model.jnt_type[j]) in _FOLLOWER_JOINTS]

    @property
    def listing(self) -> str:
        return ", ".join(f"{self.jname(j)} ({self.kind(j)})" for j in self.usable) or "none"


def _candidates(
    model: mujoco.MjModel, prefix: str, source: str, names: dict[str, tuple[list[int], list[int]]] | None
) -> _Candidates:
    if names is not None and prefix.count("/") == 1 and prefix.endswith("/"):
        joints, acts = names.get(prefix, ([], []))
    else:
        joints = [j for j in range(model.njnt) if object_name(model, _JOINT, j).startswith(prefix)]
        acts = [a for a in range(model.nu) if object_name(model, _ACTUATOR, a).startswith(prefix)]
    joint_acts: dict[int, list[int]] = {}
    for a in acts:
        if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            joint_acts.setdefault(int(model.actuator_trnid[a, 0]), []).append(a)
    return _Candidates(model, prefix, f" in {source}" if source else "", joints, acts, joint_acts)


def _pick_joint(c: _Candidates, joint: str) -> int:
    """The named joint, or the only actuated hinge/slide joint; ModelError listing candidates."""
    model, where, listing = c.model, c.where, c.listing
    if joint:
        jid = mujoco.mj_name2id(model, _JOINT, c.prefix + joint)
        if jid < 0 or jid not in c.joints:
            raise ModelError(
                f"joint {joint!r} not found{where}; actuated hinge/slide joints: {listing}; "
                f"all joints: {', '.join(c.jname(j) for j in c.joints) or 'none'}"
            )
        if int(model.jnt_type[jid]) not in _FOLLOWER_JOINTS:
            raise ModelError(
                f"joint {joint!r}{where} is a {c.kind(jid)} joint; only hinge and slide joints can be "
                f"followers (actuated hinge/slide joints: {listing})"
            )
        return int(jid)
    if not c.actuated:
        raise ModelError(
            f"no actuated joint{where}: the follower needs a motor on one hinge or slide joint "
            f"(joints: {', '.join(c.jname(j) for j in c.joints) or 'none'}; actuators: "
            f"{', '.join(c.aname(a) for a in c.acts) or 'none'})"
        )
    usable = c.usable
    if not usable:
        kinds = {c.kind(j) for j in c.actuated}
        raise ModelError(
            f"the actuated joint{where} is {'/'.join(sorted(kinds))}; only hinge and slide joints can be followers"
        )
    motors = [j for j in usable if any(is_motor(model, a) for a in c.joint_acts[j])]
    if len(motors) == 1:  # one plain motor among servos: the motor's joint is the follower
        return motors[0]
    if len(usable) > 1:
        raise ModelError(f"several actuated joints{where}: {listing}; choose one with --joint")
    return usable[0]


def is_motor(model: mujoco.MjModel, a: int) -> bool:
    """A plain motor: fixed gain, no bias, no dynamics (ctrl · gain · gear is the joint force)."""
    return (
        int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        and int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        and int(model.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
    )


def is_servo(model: mujoco.MjModel, a: int) -> bool:
    """A position/velocity servo: a fixed gain with an affine bias (kp, kv) or integrator dynamics."""
    fixed = int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
    affine = int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
    return fixed and (affine or int(model.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_INTEGRATOR))


def _pick_actuator(c: _Candidates, jid: int, actuator: str, servo: str = "refuse") -> int:
    """The named actuator (it must drive ``jid``), or the only one that does; then: a plain motor,
    or a servo when ``servo`` is "replace" (the plant replaces it by a motor)."""
    model, where = c.model, c.where
    if actuator:
        aid = mujoco.mj_name2id(model, _ACTUATOR, c.prefix + actuator)
        if aid < 0:
            act_names = [c.aname(a) for a in c.acts]
            raise ModelError(f"actuator {actuator!r} not found{where}; actuators: {', '.join(act_names) or 'none'}")
        if int(model.actuator_trntype[aid]) != int(mujoco.mjtTrn.mjTRN_JOINT) or model.actuator_trnid[aid, 0] != jid:
            raise ModelError(f"actuator {actuator!r}{where} does not drive joint {c.jname(jid)!r}")
    else:
        cands = c.joint_acts.get(jid, [])
        if not cands:
            raise ModelError(f"joint {c.jname(jid)!r}{where} has no actuator; actuated hinge/slide joints: {c.listing}")
        if len(cands) > 1:
            raise ModelError(
                f"several actuators drive the joint{where}: {', '.join(c.aname(a) for a in cands)}; "
                "choose one with --actuator"
            )
        aid = cands[0]
    if is_motor(model, aid) or (servo == "replace" and is_servo(model, aid)):
        return int(aid)
    if is_servo(model, aid):
        raise ModelError(
            f"actuator {c.aname(aid)!r}{where} is a position/velocity servo and scene.servo = 'refuse'; the "
            "controller commands a torque: --set scene.servo=replace swaps it for a torque motor of its force "
            "range at compile time, or give the joint a <motor> in the model"
        )
    raise ModelError(
        f"actuator {c.aname(aid)!r}{where} is not a plain motor (fixed gain, no bias, no dynamics) nor a "
        "position/velocity servo; the controller commands a torque/force: give the joint a <motor> in the model"
    )


def resolve_follower(
    model: mujoco.MjModel,
    prefix: str,
    joint: str = "",
    actuator: str = "",
    source: str = "",
    *,
    names: dict[str, tuple[list[int], list[int]]] | None = None,
    servo: str = "refuse",
) -> tuple[int, int]:
    """(joint id, actuator id) of the follower whose names start with ``prefix``.

    With ``joint`` empty the follower must have exactly one actuated hinge or slide joint; with
    several, the error lists them. ``actuator`` empty picks the actuator whose transmission is that
    joint. Raises :class:`ModelError` with the candidates when something is missing or ambiguous.
    ``names``: :func:`names_by_prefix` of the model, when resolving many followers (``prefix``
    must then be one name part and its ``/``, like ``"f1/"``). ``servo = "replace"`` accepts a
    position/velocity servo (:func:`is_servo`), which the plant then replaces by a motor.
    """
    c = _candidates(model, prefix, source, names)
    jid = _pick_joint(c, joint)
    return jid, _pick_actuator(c, jid, actuator, servo)


__all__ = ["FollowerIndex", "names_by_prefix", "resolve_follower", "object_name", "is_motor", "is_servo"]
