"""The MuJoCo scene: follower MJCFs composed into one model and compiled.

:func:`compose_scene` attaches every follower's MJCF under the prefix ``f<i>/`` — with
``dm_control.mjcf`` once per distinct file, then replicated in linear time
(:func:`replicate_scene`); :func:`compile_scene` compiles it. Each follower's actuated joint is
found by name in :mod:`etc_mujoco.plant.follower_index`. docs/models.md says what a follower model needs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ..config import (
    BYTES_PER_FOLLOWER_SCENE,
    DATA_ROOT,
    MODELS_DIR,
    RunConfig,
    check_work,
    path_exists,
    resolve_path,
    show,
)
from ..errors import ModelError
from .mjcf_files import check_model_files
from .model_checks import check_finite_physics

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

    _check_file(path)
    try:
        return mjcf.from_path(str(path))
    except FileNotFoundError as exc:
        found = re.search(r"No such file or directory: '([^']+)'", str(exc))
        what = exc.filename or (found.group(1) if found else _first_line(exc))
        what = str(path.parent / what) if not Path(what).is_absolute() and found is None else what
        raise ModelError(f"model {path}: a file it refers to cannot be found: {what}") from None
    except Exception as exc:  # lxml syntax errors, schema errors, bad attributes
        raise ModelError(f"model {path} cannot be parsed: {_first_line(exc)}") from None


def _check_file(path: Path) -> None:
    """A ModelError unless ``path`` and every file it includes or loads are regular files of bounded
    size (a name too long to look up counts as missing): :func:`~etc_mujoco.plant.mjcf_files.check_model_files`."""
    check_model_files(path)


def _first_line(exc: BaseException) -> str:
    """MuJoCo and dm_control messages span several lines ("Error: …", "Element …, line 13"): join them."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    return "; ".join(lines).removeprefix("Error: ") if lines else type(exc).__name__


#: ``<option>`` fields that followers sharing one scene must agree on (MuJoCo has one per model).
_SHARED_OPTIONS = (
    "timestep",
    "integrator",
    "gravity",
    "wind",
    "magnetic",
    "density",
    "viscosity",
    "cone",
    "jacobian",
    "solver",
    "iterations",
    "tolerance",
    "impratio",
    "disableflags",
    "enableflags",
)


def _option_value(m: mujoco.MjModel, name: str) -> object:
    v = getattr(m.opt, name)
    if name == "integrator":
        return mujoco.mjtIntegrator(int(v)).name.removeprefix("mjINT_")
    return tuple(float(x) for x in v) if isinstance(v, np.ndarray) else v


def compile_alone(path: Path) -> mujoco.MjModel:
    """Compile one follower MJCF file on its own with MuJoCo: errors name the file and the line in
    it (not in dm_control's re-export), and its effective options show."""
    from absl import logging as absl_logging  # dm_control routes MuJoCo's warnings to absl

    # MuJoCo warns "XML contains a 'NaN'" while parsing; here the options are checked right after
    # (a NaN timestep gets its own message) and the composed scene is compiled again, unmuted
    verbosity = absl_logging.get_verbosity()
    absl_logging.set_verbosity(absl_logging.ERROR)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        raise ModelError(f"model {path} does not compile: {_first_line(exc)}") from None
    finally:
        absl_logging.set_verbosity(verbosity)


#: Bytes a composed scene holds per byte of a follower's model compiled alone (``MjModel.nbuffer``):
#: the replicated MJCF, its spec and the compiled copy (measured: 3.5 for the paper arm, 39.5 kB per
#: follower at nbuffer 11 kB; 3.1 for an arm with a 200k-face mesh, 110 MB at 36 MB).
SCENE_BYTES_PER_MODEL_BYTE = 4


def scene_work(cfg: RunConfig, model_paths: tuple[Path, ...], *, force: bool = False) -> float:
    """The composed scene's bytes, estimated from each distinct model parsed and compiled alone (per
    follower ``SCENE_BYTES_PER_MODEL_BYTE`` × nbuffer, at least ``BYTES_PER_FOLLOWER_SCENE``), after
    :func:`~etc_mujoco.config.check_work` refused a scene that cannot fit (``force`` lifts it)."""
    per_file = {}
    for path in dict.fromkeys(model_paths):
        _load_mjcf(path)  # its files checked, parsed; dm_control routes MuJoCo's warnings from here on
        nbuffer = float(compile_alone(path).nbuffer)
        per_file[path] = max(BYTES_PER_FOLLOWER_SCENE, SCENE_BYTES_PER_MODEL_BYTE * nbuffer)
    total = sum(per_file[p] for p in model_paths)
    check_work(cfg, force=force, scene_bytes=total, models=", ".join(map(str, per_file)))
    return total


def compose_scene(model_paths: list[Path], spacing: float, *, physics_dt: float = 0.0, period: int = 0):
    """The scene of :func:`attach_scene`, built in linear time when it can be (:func:`replicate_scene`).

    ``period`` > 0 repeats the layout every ``period`` followers (follower i at x = (i mod period)
    · spacing): batched replicas then sit exactly where the single run's followers sit, so their
    world-frame arithmetic, and so their bits, are the single run's (only for models without
    contacts: the blocks overlap).

    dm_control's ``attach`` is quadratic in the number of attached models (its revision counter
    recurses into every attached model on each change: 3000 arms took ~45 s to compose). The
    result is the same MJCF either way: same names, same order, same numbers
    (tests/test_plant.py compares the compiled models field by field and a run's trajectories).
    """
    if len(model_paths) > 1:
        scene = replicate_scene(model_paths, spacing, physics_dt=physics_dt, period=period)
        if scene is not None:
            return scene
    return attach_scene(model_paths, spacing, physics_dt=physics_dt, period=period)


#: Top-level MJCF sections a replicated scene knows how to build: once for the scene, or one
#: copy of the template's children per follower. Anything else (keyframes, custom, size …)
#: makes :func:`replicate_scene` give way to dm_control.
_ONCE = ("compiler", "option")
_PER_FOLLOWER = ("default", "asset", "worldbody", "actuator", "sensor", "tendon", "equality", "contact")
_TEMPLATE_PREFIX = "f1/"


#: Followers per MJCF chunk when compiling a replicated scene: MuJoCo's XML reader is
#: superlinear in the size of one file (1000 arms 1.7 s, 2000 arms 17 s to parse), so the scene
#: is parsed in chunks of this many followers and the chunks are attached with ``MjSpec.attach``,
#: which with few large attaches is linear (3000 arms, one loaded moment: chunks of 50 / 100 /
#: 250 / 500 / 1000 took 10.7 / 9.4–10.9 / 6.9–8.9 / 7.3 / 16.0 s to build). A later chunk
#: names follower i "<i>/…" and is attached with the prefix "f", so every name is the same
#: f<i>/… as in the whole MJCF.
CHUNK_FOLLOWERS = 250


class ReplicatedScene:
    """A composed scene: the whole MJCF (:meth:`to_xml_string`), and per chunk of followers the
    MJCF :meth:`compile` parses (what :func:`compile_scene` needs of an arena)."""

    def __init__(self, whole: Callable[[], str], assets: dict[str, bytes], chunks: list[str]) -> None:
        self._whole = whole  # written on demand: compiling needs only the chunks
        self.assets = assets
        self.chunks = chunks

    def to_xml_string(self) -> str:
        return self._whole()

    def get_assets(self) -> dict[str, bytes]:
        return self.assets

    def compile(self, adapt: Callable[[mujoco.MjSpec], None] | None = None) -> mujoco.MjModel:
        """Parse the first chunk, attach the others at the world origin, ``adapt`` the spec, compile."""
        spec = mujoco.MjSpec.from_string(self.chunks[0], assets=self.assets)
        for text in self.chunks[1:]:  # names there are "<i>/…": attach's prefix "f" makes them f<i>/…
            spec.attach(
                mujoco.MjSpec.from_string(text, assets=self.assets), prefix="f", frame=spec.worldbody.add_frame()
            )
        if adapt is not None:
            adapt(spec)
        return spec.compile()


#: Attributes that name a default class: every copy keeps the template's class (one class per
#: file instead of one per follower; MuJoCo resolves classes while compiling, and looking a class
#: up among N of them made the compile quadratic: 3000 arms 46 s → see docs/performance.md).
_CLASS_ATTRS = ("class", "childclass")


def _rename(el, prefix: str, class_prefix: str) -> None:
    """Every name token that starts with the template's ``f1/`` gets ``prefix`` instead, class
    names ``class_prefix`` (in place)."""
    for node in el.iter():
        for key, value in node.attrib.items():
            if _TEMPLATE_PREFIX in value:
                new = class_prefix if key in _CLASS_ATTRS else prefix
                node.attrib[key] = " ".join(
                    new + t[len(_TEMPLATE_PREFIX) :] if t.startswith(_TEMPLATE_PREFIX) else t for t in value.split(" ")
                )


def replicate_scene(
    model_paths: list[Path], spacing: float, *, physics_dt: float = 0.0, period: int = 0
) -> ReplicatedScene | None:
    """:func:`attach_scene`'s MJCF written in linear time, or None when this cannot promise that.

    Each distinct file is composed alone once by :func:`attach_scene` (as follower 1, so the
    option checks, include resolution, default classes, assets and error messages are
    dm_control's); follower i is then a copy of its file's template with every ``f1/`` name
    token renamed ``f<i>/`` and its frame moved to x = (i − 1)·spacing, appended section by
    section in follower order — which is the order dm_control writes. None (use dm_control)
    when a template has a section outside :data:`_ONCE` and :data:`_PER_FOLLOWER`, when two
    files' once-only sections differ, or when a name in the template does not carry the prefix.
    """
    attach_scene(list(dict.fromkeys(model_paths)), 0.0, physics_dt=physics_dt)  # every check, every error
    t = _templates(model_paths, physics_dt)
    if t is None:
        return None

    def write(size: int) -> list[str]:
        return _write_chunks(model_paths, t, spacing, period, size)

    return ReplicatedScene(lambda: write(len(model_paths))[0], t.assets, write(CHUNK_FOLLOWERS))


@dataclass
class _Templates:
    """What :func:`replicate_scene` copies: per distinct file its per-follower sections' children
    (named ``f1/…``), the once-only sections all files share (as MJCF text), every asset."""

    sections: dict[Path, dict[str, list]]
    once: dict[str, str]
    assets: dict[str, bytes]

    @property
    def tags(self) -> list[str]:
        """The per-follower sections some file has, in :data:`_PER_FOLLOWER` order."""
        return [tag for tag in _PER_FOLLOWER if any(self.sections[p].get(tag) for p in self.sections)]


def _templates(model_paths: list[Path], physics_dt: float) -> _Templates | None:
    """Each distinct file composed alone as follower 1 and cut into its sections; None when one
    cannot be replicated (:func:`_template`) or two files' once-only sections differ."""
    import xml.etree.ElementTree as ET

    sections: dict[Path, dict[str, list]] = {}
    once: dict[str, str] | None = None
    assets: dict[str, bytes] = {}
    for path in dict.fromkeys(model_paths):
        arena = attach_scene([path], 0.0, physics_dt=physics_dt)
        root = ET.fromstring(arena.to_xml_string())
        assets.update(arena.get_assets())
        cut = _template(root)
        if cut is None or (once is not None and once != cut[0]):
            return None
        once, sections[path] = cut
    assert once is not None
    return _Templates(sections, once, assets)


def _template(root: Any) -> tuple[dict[str, str], dict[str, list]] | None:
    """One file's scene (follower 1 alone) as (once-only sections as text, per-follower sections'
    children); None for a section outside both lists, a default class or a name without the
    ``f1/`` prefix, or a worldbody that is not the one follower frame."""
    import xml.etree.ElementTree as ET

    sections: dict[str, list] = {}
    mine: dict[str, str] = {}
    for child in root:
        if child.tag in _ONCE:
            mine[child.tag] = ET.tostring(child, encoding="unicode")
        elif child.tag in _PER_FOLLOWER:
            kids = [k for k in child if not (child.tag == "default" and k.get("class") == "/" and not len(k))]
            if child.tag == "default" and len(kids) != len(child) - 1:
                return None
            sections[child.tag] = kids
        else:
            return None
    for el in (e for kids in sections.values() for k in kids for e in k.iter()):
        name = el.get("name", el.get("class"))
        if name is not None and not name.startswith(_TEMPLATE_PREFIX):
            return None
    if [k.get("name") for k in sections.get("worldbody", [])] != [_TEMPLATE_PREFIX]:
        return None
    return mine, sections


def _new_root(name: str, t: _Templates) -> tuple[Any, dict[str, Any]]:
    """An empty scene MJCF: the once-only sections, then one empty element per per-follower section."""
    import xml.etree.ElementTree as ET

    root = ET.Element("mujoco", {"model": name})
    for tag in _ONCE:
        if tag in t.once:
            root.append(ET.fromstring(t.once[tag]))
    out = {tag: ET.SubElement(root, tag) for tag in t.tags}
    if "default" in out:
        ET.SubElement(out["default"], "default", {"class": "/"})
    return root, out


def _finish(root: Any, out: dict[str, Any]) -> str:
    """The MJCF text of a chunk, without the sections it left empty."""
    import xml.etree.ElementTree as ET

    for el in out.values():
        if not len(el):
            root.remove(el)
    return ET.tostring(root, encoding="unicode")


def _write_chunks(model_paths: list[Path], t: _Templates, spacing: float, period: int, size: int) -> list[str]:
    """The scene as MJCF chunks of ``size`` followers (one chunk: the whole MJCF)."""
    import copy

    chunks: list[str] = []
    chunk_out: dict[Any, Any] = {}
    chunk = None
    first: dict[Path, int] = {}  # every follower of a file uses the default classes of the
    for i, path in enumerate(model_paths):  # chunk's first follower of that file
        if i % size == 0:
            if chunk is not None:
                chunks.append(_finish(chunk, chunk_out))
            chunk, chunk_out = _new_root("etc_scene" if i == 0 else f"etc_scene_{i}", t)
            first = {}
        cut = 1 if chunks else 0  # chunks after the first are attached with the prefix "f"
        prefix = f"f{i + 1}/"[cut:]
        cls = f"f{first.setdefault(path, i) + 1}/"[cut:]
        for tag, kids in t.sections[path].items():
            if tag == "default" and first[path] != i:
                continue  # the file's classes are already there
            for k in kids:
                el = copy.deepcopy(k)
                if prefix != _TEMPLATE_PREFIX or cls != _TEMPLATE_PREFIX:
                    _rename(el, prefix, cls)
                if tag == "worldbody":
                    el.set("pos", f"{(i % period if period > 0 else i) * spacing:.17g} 0 0")
                chunk_out[tag].append(el)
    chunks.append(_finish(chunk, chunk_out))
    return chunks


def attach_scene(model_paths: list[Path], spacing: float, *, physics_dt: float = 0.0, period: int = 0):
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
            alone = compile_alone(path)
            check_finite_physics(alone, path)
            ts = float(alone.opt.timestep)
            if physics_dt <= 0 and not (math.isfinite(ts) and ts > 0):
                raise ModelError(
                    f"model {path}: <option timestep> = {ts!r} must be a finite number > 0 (or pass --physics-dt)"
                )
            options[path] = {k: _option_value(alone, k) for k in _SHARED_OPTIONS if k != "timestep" or physics_dt <= 0}
            first = next(iter(options))
            for key, value in options[path].items():
                if value != options[first][key]:
                    raise ModelError(
                        f"models {first} and {path} disagree on <option {key}>: {options[first][key]} "
                        f"vs {value}; followers in one scene share one <option> — make them equal"
                        + ("" if key != "timestep" else " or pass --physics-dt")
                    )
        if physics_dt > 0:
            follower.option.timestep = None  # the run's physics_dt replaces every model's own
        follower.model = f"f{i + 1}"
        try:
            frame = arena.attach(follower)
        except Exception as exc:
            raise ModelError(f"model {path} cannot be attached as follower {i + 1}: {_first_line(exc)}") from None
        frame.pos = [(i % period if period > 0 else i) * spacing, 0.0, 0.0]
    return arena


def compile_scene(arena, adapt: Callable[[mujoco.MjSpec], None] | None = None) -> mujoco.MjModel:
    """Compile a composed scene, with ``adapt``'s edits on its spec when given (the followers'
    plans, :mod:`.followers`); compile errors become one-line ModelErrors."""
    if isinstance(arena, ReplicatedScene):
        try:
            return arena.compile(adapt)
        except ValueError as exc:
            raise ModelError(f"scene does not compile: {_first_line(exc)}") from None
    try:
        xml = arena.to_xml_string()
        assets = arena.get_assets()
    except Exception as exc:
        raise ModelError(f"scene cannot be exported: {_first_line(exc)}") from None
    try:
        if adapt is None:
            return mujoco.MjModel.from_xml_string(xml, assets)
        spec = mujoco.MjSpec.from_string(xml, assets=assets)
        adapt(spec)
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"scene does not compile: {_first_line(exc)}") from None


def model_file(given: str, base: Path | None = None) -> Path:
    """The follower MJCF ``given`` names (see :func:`~etc_mujoco.config.resolve_path`); a ModelError
    naming every place looked in when it exists nowhere."""
    path = resolve_path(given, base)
    if not path_exists(path) and not Path(given).expanduser().is_absolute():
        places = [str(b) for b in ((base,) if base is not None else ()) + (Path.cwd(), DATA_ROOT)]
        raise ModelError(f"model file not found: {show(given)[1:-1]} (looked in {', '.join(dict.fromkeys(places))})")
    return path


def model_files(given: tuple[str, ...], base: Path | None = None) -> tuple[Path, ...]:
    """:func:`model_file` of every name in ``given``, each distinct name resolved once (3000 followers
    of one model: one lookup, not 3000)."""
    found = {name: model_file(name, base) for name in dict.fromkeys(given)}
    return tuple(found[name] for name in given)


def is_paper_arm(path: Path) -> bool:
    """Whether ``path`` is the paper's arm, ``models/arm.xml`` (``disturbance.paper_terms = "auto"``)."""
    try:
        return path.samefile(PAPER_ARM)
    except OSError:
        return False


__all__ = [
    "compose_scene",
    "compile_alone",
    "compile_scene",
    "model_file",
    "model_files",
    "is_paper_arm",
    "PAPER_ARM",
    "quiet_mujoco_log",
]
