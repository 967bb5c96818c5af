"""The study directory of ``tune``: one tune at a time, a ``study.db`` that is a study, a full disk.

:func:`study_guard` wraps a :func:`~etc_mujoco.experiments.tune.tune` call: a second ``tune`` on the
same ``--out`` is refused while the first holds the folder's lock; an existing ``study.db`` that is
not an SQLite database optuna can resume (random bytes, truncated, a folder) is refused naming the
file and left as it is; SQLite's "database or disk is full" becomes the ``OSError`` of a full disk
(one line from the CLI). tests/system/test_hostile_limits.py checks all three.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import sqlite3
from collections.abc import Iterator
from pathlib import Path

from ...errors import ConfigError


def check_study_db(db: Path) -> None:
    """ConfigError unless ``db`` is missing, empty, or an SQLite database with optuna's tables
    that passes SQLite's own ``quick_check`` (read only: the file is not changed)."""
    if not (db.exists() or db.is_symlink()):
        return
    if not db.is_file():
        raise ConfigError(f"{db} is not a file: move it away or use another --out")
    if db.stat().st_size == 0:
        return  # optuna creates its tables in an empty file
    try:
        with contextlib.closing(sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)) as con:
            verdict = con.execute("PRAGMA quick_check").fetchone()[0]
            con.execute("SELECT count(*) FROM studies").fetchone()
    except sqlite3.DatabaseError as exc:
        raise ConfigError(f"{db} is not an optuna study database ({exc}): move it away or use another --out") from None
    if verdict != "ok":
        raise ConfigError(f"{db} is damaged (SQLite quick_check: {verdict}): move it away or use another --out")


def _sqlite_full(exc: BaseException | None) -> sqlite3.Error | None:
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, sqlite3.Error) and getattr(exc, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL:
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


@contextlib.contextmanager
def study_guard(out: Path) -> Iterator[None]:
    """Create ``out``, hold its lock while the block runs (ConfigError if another tune holds it),
    check its ``study.db`` first, and turn SQLite's full-disk error into ``OSError(ENOSPC)``; a
    ConfigError from the block removes ``out`` again if this created it and it is still empty."""
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"another tune is using {out / 'study.db'}: wait for it, or use another --out") from None
        check_study_db(out / "study.db")
        try:
            yield
        except Exception as exc:
            if created and isinstance(exc, ConfigError) and not any(out.iterdir()):
                out.rmdir()  # a refusal leaves nothing behind
            full = _sqlite_full(exc)
            if full is None:
                raise
            raise OSError(errno.ENOSPC, f"No space left on device (SQLite: {full})", str(out / "study.db")) from exc
    finally:
        os.close(fd)


__all__ = ["check_study_db", "study_guard"]
