"""Where the package, its data (``models/``, ``controllers/``) and run logs are; path lookup."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent
#: Repository root of a checkout (the folder above the package).
ROOT = _PACKAGE.parent
#: Where ``models/`` and ``controllers/`` are: inside the package when it is installed from a wheel
#: (pyproject.toml maps the top-level folders into it as package data), else the checkout's root.
DATA_ROOT = _PACKAGE if (_PACKAGE / "models").is_dir() else ROOT
MODELS_DIR = DATA_ROOT / "models"
CONTROLLERS_DIR = DATA_ROOT / "controllers"
#: The Pareto fronts of ``etc-mujoco tune`` that ``reproduce``'s "Beyond the paper" reads: the
#: checkout's ``docs/tune/``, shipped in a wheel as the package data ``tune_fronts/``.
TUNE_FRONTS_DIR = DATA_ROOT / "tune_fronts" if DATA_ROOT == _PACKAGE else ROOT / "docs" / "tune"


def is_checkout() -> bool:
    """Whether the package runs from a source checkout (editable install or PYTHONPATH), not a wheel."""
    return DATA_ROOT == ROOT and (ROOT / "pyproject.toml").is_file()


def default_logs_dir() -> Path:
    """Where run directories go without ``--out``: the checkout's ``logs/`` (git-ignored), or
    ``./logs`` of the working directory for an installed package."""
    return ROOT / "logs" if is_checkout() else Path.cwd() / "logs"


def path_exists(path: Path) -> bool:
    """``path.exists()``, False for a name the OS cannot even look up (too long, NUL, ...)."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def resolve_path(path: str | Path, base: Path | None = None) -> Path:
    """An absolute path: as given if absolute, else relative to ``base`` if the file exists there,
    else relative to :data:`DATA_ROOT` (so ``models/arm.xml`` works from any directory, installed or not)."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    if base is not None and path_exists(base / p):
        return (base / p).resolve()
    if path_exists(Path.cwd() / p):
        return (Path.cwd() / p).resolve()
    return (DATA_ROOT / p).resolve()
