"""Every file an MJCF model makes MuJoCo or dm_control read, checked before they read it.

:func:`check_model_files` walks a follower model as both parsers will: the file itself, each
``<include file>`` (recursively, relative to the including file's folder or the model's), and each
asset file (``file``, ``fileright`` … attributes: meshes, textures, height fields, skins, relative to
``<compiler meshdir/texturedir/assetdir>`` or the model's folder). Each must be a regular file of at
most :data:`~etc_mujoco.config.MAX_MODEL_BYTES` (:func:`~etc_mujoco.config.check_user_file`); an
include that is not MJCF names the file, an include cycle names the chain (tests/system/test_hostile_limits.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..config import MAX_MODEL_BYTES, check_user_file, read_user_file, show
from ..errors import ModelError

#: Deepest chain of ``<include>`` followed (a model that includes itself is refused before).
MAX_INCLUDE_DEPTH = 32

_DIRS = ("meshdir", "texturedir", "assetdir")


@dataclass
class _Walk:
    """What the walk of one model found: its compiler folders and asset references (folder, name)."""

    model: Path
    dirs: dict[str, str] = field(default_factory=dict)
    assets: list[tuple[Path, str]] = field(default_factory=list)


def check_model_files(path: Path) -> None:
    """ModelError (one line naming the file) unless every file ``path`` makes a parser read is a
    regular file of bounded size, no include is circular and every include is XML."""
    walk = _Walk(path)
    _visit(path, walk, (_resolved(path, "model file"),))
    for folder, name in walk.assets:
        for place in _asset_places(walk, folder, name):
            if place.exists():
                check_user_file(place, f"model {walk.model}: asset file", MAX_MODEL_BYTES, error=ModelError)


def _visit(path: Path, walk: _Walk, chain: tuple[Path, ...]) -> None:
    from lxml import etree  # dm_control's parser

    main = len(chain) == 1
    what = "model file" if main else f"model {walk.model}: included file"
    raw = read_user_file(path, what, MAX_MODEL_BYTES, error=ModelError)
    try:
        root = etree.fromstring(raw, etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        if main:
            return  # dm_control says where the syntax error is, in its own words
        raise ModelError(f"model {walk.model}: included file {path} is not MJCF XML: {exc}") from None
    if root is None or not isinstance(root.tag, str) or (not main and root.tag != "mujoco"):
        raise ModelError(f"model {walk.model}: included file {path} is not MJCF (its root is not <mujoco>)")
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue  # comments, processing instructions
        if el.tag == "compiler":
            walk.dirs.update({k: el.get(k) for k in _DIRS if el.get(k)})
        if el.tag == "include" and el.get("file"):
            _include(path, el.get("file"), walk, chain)
        elif el.tag != "include":
            walk.assets.extend((path.parent, v) for k, v in el.attrib.items() if k.startswith("file") and v)


def _include(path: Path, name: str, walk: _Walk, chain: tuple[Path, ...]) -> None:
    """Follow ``<include file=name>`` of ``path`` where a parser would find it (missing: the parser says so)."""
    for place in dict.fromkeys((path.parent / name, walk.model.parent / name)):
        found = _resolved(place, f"model {walk.model}: included file")
        if found in chain:
            names = " includes ".join(p.name for p in (*chain[chain.index(found) :], found))
            raise ModelError(f"model {walk.model}: {found.name} includes itself ({names})")
        if len(chain) > MAX_INCLUDE_DEPTH:
            raise ModelError(f"model {walk.model}: <include> nests more than {MAX_INCLUDE_DEPTH} files deep")
        if place.exists() or place.is_symlink():
            _visit(place, walk, (*chain, found))
            return


def _resolved(path: Path, what: str) -> Path:
    try:
        return path.resolve()
    except RuntimeError:  # a symlink loop (Python < 3.13 raises it from resolve())
        raise ModelError(f"{what} {show(str(path))[1:-1]} is a symlink loop") from None


def _asset_places(walk: _Walk, folder: Path, name: str) -> list[Path]:
    """Where MuJoCo or dm_control may look for asset ``name`` referred to from a file in ``folder``."""
    bases = [walk.model.parent / walk.dirs[d] for d in _DIRS if d in walk.dirs]
    return list(dict.fromkeys([*(b / name for b in bases), walk.model.parent / name, folder / name]))
