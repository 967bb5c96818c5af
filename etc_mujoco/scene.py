"""The MuJoCo scene: follower MJCFs composed into one model, and each follower's actuated joint found by name.

:func:`compose_scene` attaches every follower's MJCF under the prefix ``f<i>/`` with
``dm_control.mjcf``; :func:`compile_scene` compiles it; :func:`resolve_follower` finds a
follower's hinge/slide joint and its plain-motor actuator, with errors that list the candidates.
docs/models.md says what a follower model needs.
"""

from __future__ import annotations

import os
import re

os.environ.setdefault("MUJOCO_GL", "egl")

from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from .config import MODELS_DIR, ROOT, resolve_path  # noqa: E402
from .errors import ModelError  # noqa: E402

FloatArray = npt.NDArray[np.float64]

#: The paper's arm: the one model ``disturbance.paper_terms = "auto"`` gives f and the fault to.
PAPER_ARM = MODELS_DIR / "arm.xml"


def quiet_mujoco_log() -> None:
    """Stop MuJoCo writing ``MUJOCO_LOG.TXT`` into the working directory (warnings still reach us)."""
    cfg = mujoco.MjLogConfig.get()
    cfg.logto_file = False
    cfg.set()


quiet_mujoco_log()


# --------------------------------------------------------------------------------------------
# Scene composition
# --------------------------------------------------------------------------------------------


def _load_mjcf(path: Path):
    """Parse one follower MJCF with dm_control, turning every failure into a one-line ModelError.

    ``<include>``, meshes, textures and other asset files resolve relative to the model's own
    folder (and its ``<compiler meshdir/texturedir/assetdir>``), never to the working directory.
    """
    from dm_control import mjcf  # imported here: dm_control is slow to import

    if not path.exists():
        raise ModelError(f"model file not found: {path}")
    if path.is_dir():
        raise ModelError(f"model path is a directory, not an MJCF file: {path}")
    try:
        return mjcf.from_path(str(path))
    except FileNotFoundError as exc:
        found = re.search(r"No such file or directory: '([^']+)'", str(exc))
        what = exc.filename or (found.group(1) if found else _first_line(exc))
        what = str(path.parent / what) if not Path(what).is_absolute() and found is None else what
        raise ModelError(f"model {path}: a file it refers to cannot be found: {what}") from None
    except Exception as exc:  # lxml syntax errors, schema errors, bad attributes
        raise ModelError(f"model {path} cannot be parsed: {_first_line(exc)}") from None


def _first_line(exc: BaseException) -> str:
    """MuJoCo and dm_control messages span several lines ("Error: …", "Element …, line 13"): join them."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    return "; ".join(lines).removeprefix("Error: ") if lines else type(exc).__name__


#: ``<option>`` fields that followers sharing one scene must agree on (MuJoCo has one per model).
_SHARED_OPTIONS = ("timestep", "integrator", "gravity", "wind", "magnetic", "density", "viscosity", "cone",
                   "jacobian", "solver", "iterations", "tolerance", "impratio", "disableflags", "enableflags")


def _option_value(m: mujoco.MjModel, name: str) -> object:
    v = getattr(m.opt, name)
    if name == "integrator":
        return mujoco.mjtIntegrator(int(v)).name.removeprefix("mjINT_")
    return tuple(float(x) for x in v) if isinstance(v, np.ndarray) else v


def _compile_alone(path: Path) -> mujoco.MjModel:
    """Compile one follower MJCF file on its own with MuJoCo: errors name the file and the line in
    it (not in dm_control's re-export), and its effective options show."""
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        raise ModelError(f"model {path} does not compile: {_first_line(exc)}") from None


def compose_scene(model_paths: list[Path], spacing: float, *, physics_dt: float = 0.0):
    """One MJCF root with follower *i* (1-based) attached under the name prefix ``f<i>/``.

    The scene is composed with ``dm_control.mjcf`` (attach, not copy-paste): each follower's own
    ``<option>``, ``<compiler>``, defaults and assets come along; followers sit ``spacing`` metres
    apart along x. Followers may come from different files (heterogeneous followers), but one
    MuJoCo model has one ``<option>``: every distinct file is compiled alone first and their
    effective options (timestep, integrator, gravity, flags, ...) must agree, else a ModelError
    names both files, the option and both values. With ``physics_dt`` > 0 the timestep is
    overridden anyway, so only it may differ.
    """
    from dm_control import mjcf

    arena = mjcf.RootElement(model="etc_scene")
    options: dict[Path, dict[str, object]] = {}
    for i, path in enumerate(model_paths):
        follower = _load_mjcf(path)
        if path not in options:
            alone = _compile_alone(path)
            options[path] = {k: _option_value(alone, k) for k in _SHARED_OPTIONS if k != "timestep" or physics_dt <= 0}
            first = next(iter(options))
            for key, value in options[path].items():
                if value != options[first][key]:
                    raise ModelError(f"models {first} and {path} disagree on <option {key}>: {options[first][key]} "
                                     f"vs {value}; followers in one scene share one <option> — make them equal"
                                     + ("" if key != "timestep" else " or pass --physics-dt"))
        if physics_dt > 0:
            follower.option.timestep = None  # the run's physics_dt replaces every model's own
        follower.model = f"f{i + 1}"
        try:
            frame = arena.attach(follower)
        except Exception as exc:
            raise ModelError(f"model {path} cannot be attached as follower {i + 1}: {_first_line(exc)}") from None
        frame.pos = [i * spacing, 0.0, 0.0]
    return arena


def compile_scene(arena) -> mujoco.MjModel:
    """Compile a composed scene; compile errors become one-line ModelErrors."""
    try:
        xml = arena.to_xml_string()
        assets = arena.get_assets()
    except Exception as exc:
        raise ModelError(f"scene cannot be exported: {_first_line(exc)}") from None
    try:
        return mujoco.MjModel.from_xml_string(xml, assets)
    except ValueError as exc:
        raise ModelError(f"scene does not compile: {_first_line(exc)}") from None


def model_file(given: str, base: Path | None = None) -> Path:
    """The follower MJCF ``given`` names (see :func:`~etc_mujoco.config.resolve_path`); a ModelError
    naming every place looked in when it exists nowhere."""
    path = resolve_path(given, base)
    if not path.exists() and not Path(given).expanduser().is_absolute():
        places = [str(b) for b in ((base,) if base is not None else ()) + (Path.cwd(), ROOT)]
        raise ModelError(f"model file not found: {given} (looked in {', '.join(dict.fromkeys(places))})")
    return path


def is_paper_arm(path: Path) -> bool:
    """Whether ``path`` is the paper's arm, ``models/arm.xml`` (``disturbance.paper_terms = "auto"``)."""
    try:
        return path.samefile(PAPER_ARM)
    except OSError:
        return False


# --------------------------------------------------------------------------------------------
# Index
# --------------------------------------------------------------------------------------------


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
    for slot, (obj, count) in enumerate(((mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
                                         (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu))):
        for k in range(count):
            name = object_name(model, obj, k)
            cut = name.find("/")
            out.setdefault(name[:cut + 1] if cut >= 0 else "", ([], []))[slot].append(k)
    return out


def resolve_follower(model: mujoco.MjModel, prefix: str, joint: str = "", actuator: str = "",
                     source: str = "", *, names: dict[str, tuple[list[int], list[int]]] | None = None
                     ) -> tuple[int, int]:
    """(joint id, actuator id) of the follower whose names start with ``prefix``.

    With ``joint`` empty the follower must have exactly one actuated hinge or slide joint; with
    several, the error lists them. ``actuator`` empty picks the actuator whose transmission is that
    joint. Raises :class:`ModelError` with the candidates when something is missing or ambiguous.
    ``names``: :func:`names_by_prefix` of the model, when resolving many followers (``prefix``
    must then be one name part and its ``/``, like ``"f1/"``).
    """
    where = f" in {source}" if source else ""
    if names is not None and prefix.count("/") == 1 and prefix.endswith("/"):
        joints, acts = names.get(prefix, ([], []))
    else:
        joints = [j for j in range(model.njnt) if object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j).startswith(prefix)]
        acts = [a for a in range(model.nu) if object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a).startswith(prefix)]
    joint_acts: dict[int, list[int]] = {}
    for a in acts:
        if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            joint_acts.setdefault(int(model.actuator_trnid[a, 0]), []).append(a)
    strip = len(prefix)
    ok_types = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    jname = lambda j: object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)[strip:]  # noqa: E731
    kind = lambda j: mujoco.mjtJoint(model.jnt_type[j]).name.removeprefix("mjJNT_").lower()  # noqa: E731
    actuated = [j for j in joints if j in joint_acts]
    usable = [j for j in actuated if int(model.jnt_type[j]) in ok_types]
    listing = ", ".join(f"{jname(j)} ({kind(j)})" for j in usable) or "none"
    if joint:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + joint)
        if jid < 0 or jid not in joints:
            raise ModelError(f"joint {joint!r} not found{where}; actuated hinge/slide joints: {listing}; "
                             f"all joints: {', '.join(jname(j) for j in joints) or 'none'}")
        if int(model.jnt_type[jid]) not in ok_types:
            raise ModelError(f"joint {joint!r}{where} is a {kind(jid)} joint; only hinge and slide joints can be "
                             f"followers (actuated hinge/slide joints: {listing})")
    else:
        if not actuated:
            raise ModelError(f"no actuated joint{where}: the follower needs a motor on one hinge or slide joint "
                             f"(joints: {', '.join(jname(j) for j in joints) or 'none'}; actuators: "
                             f"{', '.join(object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)[strip:] for a in acts) or 'none'})")
        if not usable:
            kinds = {kind(j) for j in actuated}
            raise ModelError(f"the actuated joint{where} is {'/'.join(sorted(kinds))}; "
                             "only hinge and slide joints can be followers")
        if len(usable) > 1:
            raise ModelError(f"several actuated joints{where}: {listing}; choose one with --joint")
        jid = usable[0]
    if actuator:
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + actuator)
        if aid < 0:
            names = [object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)[strip:] for a in acts]
            raise ModelError(f"actuator {actuator!r} not found{where}; actuators: {', '.join(names) or 'none'}")
        if int(model.actuator_trntype[aid]) != int(mujoco.mjtTrn.mjTRN_JOINT) or model.actuator_trnid[aid, 0] != jid:
            raise ModelError(f"actuator {actuator!r}{where} does not drive joint "
                             f"{object_name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)[strip:]!r}")
    else:
        cands = joint_acts.get(jid, [])
        if not cands:
            raise ModelError(f"joint {jname(jid)!r}{where} has no actuator; actuated hinge/slide joints: {listing}")
        if len(cands) > 1:
            names = [object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)[strip:] for a in cands]
            raise ModelError(f"several actuators drive the joint{where}: {', '.join(names)}; choose one with --actuator")
        aid = cands[0]
    if (int(model.actuator_gaintype[aid]) != int(mujoco.mjtGain.mjGAIN_FIXED)
            or int(model.actuator_biastype[aid]) != int(mujoco.mjtBias.mjBIAS_NONE)
            or int(model.actuator_dyntype[aid]) != int(mujoco.mjtDyn.mjDYN_NONE)):
        raise ModelError(f"actuator {object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, aid)[strip:]!r}{where} is not a "
                         "plain motor (fixed gain, no bias, no dynamics); the controller commands a torque/force")
    return int(jid), int(aid)


__all__ = ["compose_scene", "compile_scene", "model_file", "is_paper_arm", "FollowerIndex", "names_by_prefix",
           "resolve_follower", "object_name", "PAPER_ARM", "quiet_mujoco_log"]
