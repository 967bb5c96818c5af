"""Each follower model as a run uses it: the user's file compiled alone, adapted (:mod:`.adapt`).

:class:`Followers` holds one :class:`AdaptedFollower` per distinct (file, joint, actuator) of a
scene: its plan, the adapted model compiled alone (the dry runs' model) and its home pose. It
gives the plant the scene's spec edits (:meth:`Followers.adapter`), the resolved joint and
actuator names, and the scene's home pose and held ctrl (:meth:`Followers.home`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from ..config import SceneConfig
from ..errors import ModelError
from .adapt import Plan, Settings, apply_plan, held_ctrl, home_qpos, plan_follower
from .follower_index import object_name, resolve_follower

FloatArray = npt.NDArray[np.float64]


@dataclass
class AdaptedFollower:
    """One follower model (file, joint, actuator) as the run uses it: the plan and the adapted
    model compiled alone (the dry runs' model), its follower joint and actuator, its home pose."""

    plan: Plan
    model: mujoco.MjModel
    joint: str  #: the follower joint's name in the user's file
    actuator: str  #: the follower actuator's name in the user's file
    joint_id: int  #: in :attr:`model`
    qpos: FloatArray  #: home pose of :attr:`model`, ``(nq,)``


def adapt_follower(
    path: Path, joint: str, actuator: str, settings: Settings, compile_alone: Callable[[Path], mujoco.MjModel]
) -> AdaptedFollower:
    """Compile the user's file alone (``compile_alone``: its errors name the file and line),
    resolve its follower, plan the changes, make them on a spec of the file and compile that."""
    m0 = compile_alone(path)
    jid, aid = resolve_follower(m0, "", joint, actuator, str(path), servo=settings.servo)
    spec = mujoco.MjSpec.from_file(str(path))
    plan = plan_follower(m0, spec, jid, aid, settings, path.name)
    jname = object_name(m0, mujoco.mjtObj.mjOBJ_JOINT, jid)
    aname = object_name(m0, mujoco.mjtObj.mjOBJ_ACTUATOR, aid)
    m = m0
    if plan.changes:
        apply_plan(spec, plan)
        try:
            m = spec.compile()
        except ValueError as exc:
            what = " ".join(str(exc).split())
            raise ModelError(f"model {path} does not compile once adapted ({'; '.join(plan.notes)}): {what}") from None
    qpos = m.qpos0.copy()
    home_qpos(m, plan, "", qpos)
    return AdaptedFollower(plan, m, jname, aname, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jname), qpos)


class Followers:
    """The adapted follower models of a scene, one per distinct (file, joint, actuator).

    Args:
        paths: each follower's MJCF file, ``(N,)``.
        scene: the run's ``scene`` section (joints, actuators, ``servo``, ``others``, ``base``).
        compile_alone: compiles a user's file, errors naming the file and line.
    """

    def __init__(
        self, paths: tuple[Path, ...], scene: SceneConfig, compile_alone: Callable[[Path], mujoco.MjModel]
    ) -> None:
        settings = Settings(servo=scene.servo, others=scene.others, base=scene.base)
        self.keys = list(zip(paths, scene.follower_joints(), scene.follower_actuators()))
        self.models = {k: adapt_follower(k[0], k[1], k[2], settings, compile_alone) for k in dict.fromkeys(self.keys)}
        self.plans = [self.models[k].plan for k in self.keys]

    @property
    def joints(self) -> list[str]:
        """Each follower's joint name in its file (found when not given; as given when unnamed)."""
        return [k[1] if self.models[k].joint.startswith("#") else self.models[k].joint for k in self.keys]

    @property
    def actuators(self) -> list[str]:
        """Each follower's actuator name in its file (found when not given; as given when unnamed)."""
        return [k[2] if self.models[k].actuator.startswith("#") else self.models[k].actuator for k in self.keys]

    @property
    def notes(self) -> list[str]:
        """What the adaptation changed, one line each, each line once."""
        return list(dict.fromkeys(n for p in self.plans for n in p.notes))

    def adapter(self) -> Callable[[mujoco.MjSpec], None] | None:
        """Every follower's changes on the composed scene's spec (follower i under ``f<i>/``);
        None when no plan changes anything (the scene then compiles exactly as written)."""
        if not any(p.changes for p in self.plans):
            return None

        def adapt(spec: mujoco.MjSpec) -> None:
            for i, plan in enumerate(self.plans):
                if plan.changes:
                    apply_plan(spec, plan, f"f{i + 1}/")

        return adapt

    def home(self, m: mujoco.MjModel) -> tuple[FloatArray, FloatArray]:
        """(qpos ``(nq,)``, ctrl ``(nu,)``) the compiled scene ``m`` starts from: every follower at its
        home pose, the held servos at their setpoints (``qpos0`` and 0 elsewhere)."""
        qpos, ctrl = m.qpos0.copy(), np.zeros(m.nu)
        for i, plan in enumerate(self.plans):
            home_qpos(m, plan, f"f{i + 1}/", qpos)
            held_ctrl(m, plan, f"f{i + 1}/", ctrl)
        return qpos, ctrl

    def alone(self, path: Path, joint: str) -> tuple[mujoco.MjModel, int, FloatArray] | None:
        """(adapted model alone, its follower joint id, its home qpos) of that file and joint."""
        for (p, _, _), f in self.models.items():
            if p == path and f.joint == joint:
                return f.model, f.joint_id, f.qpos
        return None


__all__ = ["AdaptedFollower", "Followers", "adapt_follower"]
