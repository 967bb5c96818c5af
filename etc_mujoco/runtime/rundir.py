"""Run directories and what goes into them: a new directory per run, atomic JSON, provenance.

:func:`new_run_dir` never reuses a directory; :func:`write_json_atomic` never leaves a half-written
file; :func:`versions` records the packages and the git commit a result came from.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import json
import logging
import os
import platform
import subprocess
import tomllib
from collections.abc import Iterator
from datetime import datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from ..config import ROOT
from ..errors import ConfigError


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on, and the git commit of this checkout
    (``"unknown"`` for an installed package: :func:`own_checkout`).

    Computed once per process (two git processes and six metadata lookups, not one set per run
    or sweep point); a checkout edited while a process runs keeps the state it started with.
    """
    return dict(_versions_once())


@functools.cache
def _versions_once() -> dict[str, str]:
    out = {"python": platform.python_version(), "etc-mujoco": _pkg_version("etc-mujoco")}
    for pkg in ("mujoco", "dm-control", "numpy", "rerun-sdk", "mcap"):
        out[pkg] = _pkg_version(pkg)
    out["git"] = _git_commit()
    return out


def own_checkout() -> Path | None:
    """This package's own source checkout, or None: the folder above the package when it holds
    ``.git`` and a pyproject.toml naming etc-mujoco (never a git repository that merely encloses an
    installed or copied package)."""
    try:
        with open(ROOT / "pyproject.toml", "rb") as fh:
            name = tomllib.load(fh).get("project", {}).get("name")
    except (OSError, tomllib.TOMLDecodeError, AttributeError):
        return None
    return ROOT if name == "etc-mujoco" and (ROOT / ".git").exists() else None


#: Git settings that would run a command of the repository's choosing on ``status``: off.
GIT_SAFE = ("-c", "core.fsmonitor=false", "-c", "core.hooksPath=/dev/null", "-c", "core.untrackedCache=false")


def _git_commit() -> str:
    """HEAD of :func:`own_checkout` (``+dirty`` when tracked files changed), or ``"unknown"``.

    Git is asked only about that checkout: ``GIT_CEILING_DIRECTORIES`` stops it from looking
    above it, the toplevel it reports must be it, the system config, fsmonitor and hooks are off,
    and no lock or index refresh is written (tests/system/test_hostile_security.py)."""
    root = own_checkout()
    if root is None:
        return "unknown"
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}
    env.update(GIT_CEILING_DIRECTORIES=str(root.parent), GIT_CONFIG_NOSYSTEM="1", GIT_OPTIONAL_LOCKS="0")

    def git(*args: str) -> str:
        cmd = ["git", *GIT_SAFE, "-C", str(root), *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=5, env=env, check=True).stdout

    try:
        top, commit = (git("rev-parse", "--show-toplevel", "HEAD").splitlines() + ["", ""])[:2]
        if Path(top).resolve() != root.resolve() or not commit:
            return "unknown"
        dirty = git("status", "--porcelain", "--untracked-files=no").strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def _pkg_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "unknown"


def new_run_dir(parent: Path, name: str) -> Path:
    """Create and return a new directory ``parent/<timestamp>-<name>`` (a suffix keeps it new).

    Never reuses an existing directory (``mkdir`` without ``exist_ok`` is the atomic test); a
    parent that cannot be created or written raises :class:`ConfigError` naming it.
    """
    created = _missing_ancestors(parent)
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty(created)
        raise ConfigError(
            f"--out {parent}: cannot create the folder for run directories: {exc.strerror or exc}"
        ) from None
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    # the name comes from the config (controller.preset): one safe path component, never "../x",
    # and short enough for any file system (255 bytes per name)
    name = "".join(c if c.isalnum() or c in "._-" else "_" for c in name).replace("..", "_")[:MAX_NAME] or "run"
    for k in range(1000):
        d = parent / (f"{stamp}-{name}" + (f"-{k}" if k else ""))
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
        except OSError as exc:
            _remove_empty(created)  # a refused run leaves no empty --out folder behind
            raise ConfigError(f"--out {parent}: cannot create run directory {d.name}: {exc.strerror or exc}") from None
    _remove_empty(created)
    raise ConfigError(f"cannot create a new run directory under {parent}")


#: Longest name part of a run directory (after the timestamp).
MAX_NAME = 120


def _missing_ancestors(path: Path) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, deepest first."""
    out = []
    p = path.absolute()
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def _remove_empty(dirs: list[Path]) -> None:
    for d in dirs:  # deepest first; only what this call created, only if still empty
        try:
            d.rmdir()
        except OSError:
            return


@contextlib.contextmanager
def result_directory(path: Path) -> Iterator[Path]:
    """The body fills ``path``, the new result directory of a many-run command (reproduce, sweep,
    montecarlo); if it raises — Ctrl-C, SIGTERM, a full disk, a lost Ray worker, a bug — the
    directory is renamed ``NAME.partial`` (a rename needs no free block), so nothing half-written
    looks complete, and the error names it: a ``KeyboardInterrupt`` says "partial results kept in
    DIR.partial", any other exception carries it as a note (printed with its one line or its
    traceback). tests/system/test_hostile_results.py checks each."""
    try:
        yield path
    except BaseException as exc:
        kept = path.with_name(path.name + PARTIAL)
        try:
            path.rename(kept)
        except OSError:
            kept = path
        if isinstance(exc, KeyboardInterrupt):
            raise KeyboardInterrupt(f"{str(exc) or 'interrupted'}; partial results kept in {kept}") from None
        exc.add_note(f"the unfinished result directory is kept as {kept}")
        raise


def write_json_atomic(path: Path, data: dict) -> None:
    """Write JSON to ``path`` via a temporary file and a rename: never a half-written file."""
    tmp = path.with_name(path.name + ".tmp")
    text = json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"  # fails before any file is touched
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class DiskWatch:
    """Notices, while a run writes, that the disk under its run directory is full.

    The recorders do not all raise on a failed write: the Foxglove MCAP sink logs a warning per
    message (logger ``foxglove``) and fails only at close, rerun's file sink logs from Rust. So the
    run asks :meth:`check` every few periods: it raises ``OSError(ENOSPC)`` once the file system
    has no block left for this process or the MCAP sink has reported a full disk (whose
    repeated warnings it swallows: the CLI prints one line instead).

    It also holds :data:`RESERVE_BYTES` of the disk in ``run_dir/.reserve`` (and
    :data:`RESERVE_FDS` file descriptors: ``ulimit -n``) while the run goes:
    freed (:meth:`release`) before summary.json is written, so a run that filled the disk can still
    say so in its summary.
    """

    def __init__(self, run_dir: Path, reserve: int | None = None) -> None:
        self.run_dir = run_dir
        self.full = False
        self.reserve = run_dir / RESERVE_NAME
        self._fds: list[int] = []
        with contextlib.suppress(OSError):  # descriptors kept for summary.json: a run may run out of them
            for _ in range(RESERVE_FDS):
                self._fds.append(os.open(os.devnull, os.O_RDONLY))
        try:
            with open(self.reserve, "wb") as fh:
                fh.write(bytes(RESERVE_BYTES if reserve is None else reserve))
        except OSError:  # no room even for that: no reserve
            self.reserve.unlink(missing_ok=True)
        # a logger's filter sees only records logged to it, not its children's: name the sink's own
        self._loggers = [logging.getLogger(name) for name in ("foxglove", "foxglove.log_sink_set")]
        for logger in self._loggers:
            logger.addFilter(self._filter)

    def _filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if "StorageFull" in text or "No space left on device" in text or "os error 28" in text:
            self.full = True
            return False
        # after the failure it reported, the sink refuses every later message with this error
        return not (self.full and "AttemptedWriteAfterFailure" in text)

    def disk_full(self) -> bool:
        if self.full:
            return True
        try:
            st = os.statvfs(self.run_dir)
        except OSError:
            return False
        self.full = st.f_bavail == 0
        return self.full

    def check(self) -> None:
        if self.disk_full():
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.run_dir))

    def release(self) -> None:
        """Give the reserved bytes and file descriptors back (before summary.json is written)."""
        self.reserve.unlink(missing_ok=True)
        while self._fds:
            os.close(self._fds.pop())

    def close(self) -> None:
        self.release()
        for logger in self._loggers:
            logger.removeFilter(self._filter)


#: Bytes a running run keeps reserved on its disk for summary.json (see :class:`DiskWatch`).
RESERVE_BYTES = 64 * 1024
RESERVE_NAME = ".reserve"
#: File descriptors a running run keeps in reserve for the same reason: summary.json and its
#: temporary file, and the one-line message's look at the run directory.
RESERVE_FDS = 3

#: Recordings a run directory may hold; on a full disk the ones not finished get :data:`PARTIAL`.
RECORDINGS = ("run.mcap", "run.rrd")
PARTIAL = ".partial"


def _mcap_finished(path: Path) -> bool:
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as fh:
            return make_reader(fh).get_summary() is not None
    except Exception:  # noqa: BLE001 - any reader error means: not a finished file
        return False


def mark_partial(run_dir: Path) -> list[str]:
    """Rename the recordings a full disk left unfinished to ``NAME.partial`` (so nothing half
    written looks complete); returns the new names. A finished run.mcap keeps its name; run.rrd
    cannot be checked cheaply and is renamed whenever the disk was full."""
    renamed = []
    for name in RECORDINGS:
        path = run_dir / name
        if not path.exists() or (name.endswith(".mcap") and _mcap_finished(path)):
            continue
        try:
            path.rename(path.with_name(name + PARTIAL))  # a rename needs no free block
            renamed.append(name + PARTIAL)
        except OSError:
            pass
    return renamed


def finish_failed(run_dir: Path, recorders, summary: dict, *, disk: DiskWatch | None = None) -> None:
    """Close whatever recorders exist (each finishes its file) and write ``summary`` atomically.

    A recorder that fails to close does not stop summary.json from being written; its error is
    appended to ``summary["error"]``. When ``disk`` says the disk is full, unfinished recordings
    are renamed (:func:`mark_partial`) and listed under ``summary["incomplete"]``. summary.json
    itself may then fail to be written: the ``OSError`` propagates, nothing half-written is left.
    """
    if recorders is not None:
        try:
            recorders.close(summary)
        except BaseException as exc:  # noqa: BLE001 - the summary must still be written
            summary["error"] += f"; closing the recordings failed: {type(exc).__name__}: {exc}"
    if disk is not None:
        if disk.disk_full():
            summary["incomplete"] = mark_partial(run_dir)
        disk.release()
    write_json_atomic(run_dir / "summary.json", summary)


__all__ = [
    "new_run_dir",
    "write_json_atomic",
    "versions",
    "own_checkout",
    "result_directory",
    "finish_failed",
    "DiskWatch",
    "mark_partial",
]


def jsonable(v: object) -> object:
    """``v`` with numpy values made plain and non-finite floats made ``None``: strict JSON.

    Every JSON this package writes (summary.json, the MCAP ``summary`` metadata, the rerun
    ``/summary`` document) goes through this and ``json.dumps(..., allow_nan=False)``, so no file
    holds a bare ``NaN``/``Infinity`` that strict parsers (JavaScript's ``JSON.parse``) reject.
    """
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if np.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, Path):
        return str(v)
    return v
