"""Reading a file the user names: regular files only, of bounded size, never blocking.

Every file a user names (``--config``, a controller or reference preset, ``--graph file:``,
``--model`` and what an MJCF includes or loads) goes through :func:`check_user_file` or
:func:`read_user_file`. A device (``/dev/zero``, ``/dev/urandom``), a FIFO, a socket, a
directory, a symlink loop or a file larger than the limit is one :class:`ConfigError` line naming
the file; nothing is read from it (tests/system/test_hostile_limits.py,
``test_hostile_file_or_setting_is_refused_with_one_line``).
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from ..errors import ConfigError
from .checks import show

#: Largest TOML file read (config, presets, graph files): a 3000-follower graph file is ~40 MB.
MAX_TOML_BYTES = 64 * 2**20

#: Largest MJCF or asset file read (a model, what it includes, its meshes, textures, height fields).
MAX_MODEL_BYTES = 512 * 2**20

_KINDS = (
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


def _named(path: Path | str) -> str:
    return show(str(path))[1:-1]


def _size(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} B"


def _refuse_stat(st: os.stat_result, path: Path | str, what: str, limit: int, error: type[ConfigError]) -> None:
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} is a directory, not a file: {_named(path)}")
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a file")
        raise error(f"{what} {_named(path)} is not a regular file ({kind}); only regular files are read")
    if st.st_size > limit:
        raise error(f"{what} {_named(path)} is {_size(st.st_size)}, more than the {_size(limit)} such a file may have")


def _os_error(exc: OSError | ValueError, path: Path | str, what: str, error: type[ConfigError]) -> ConfigError:
    if isinstance(exc, FileNotFoundError):
        return error(f"{what} not found: {_named(path)}")
    if isinstance(exc, OSError) and exc.errno == errno.ELOOP:
        return error(f"{what} {_named(path)} is a symlink loop")
    reason = getattr(exc, "strerror", None) or str(exc)  # name too long, permission denied, NUL in the name
    return error(f"{what} {_named(path)} cannot be read: {reason}")


def check_user_file(
    path: Path | str, what: str, limit: int = MAX_MODEL_BYTES, *, error: type[ConfigError] = ConfigError
) -> None:
    """Raise ``error`` (one line naming ``what`` and ``path``) unless ``path`` is a regular file of
    at most ``limit`` bytes; for files a library opens itself (MuJoCo, dm_control)."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:
        raise _os_error(exc, path, what, error) from None
    _refuse_stat(st, path, what, limit, error)


def read_user_file(
    path: Path | str, what: str, limit: int = MAX_TOML_BYTES, *, error: type[ConfigError] = ConfigError
) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``), or ``error`` naming ``what``.

    The file is opened non-blocking (a FIFO without a writer would block ``open``) and checked on
    the open descriptor, so what is read is the file that was checked.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except (OSError, ValueError) as exc:
        raise _os_error(exc, path, what, error) from None
    try:
        _refuse_stat(os.fstat(fd), path, what, limit, error)
    except ConfigError:
        os.close(fd)
        raise
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(limit + 1)
        except OSError as exc:
            raise _os_error(exc, path, what, error) from None
    if len(data) > limit:  # it grew while being read
        raise error(f"{what} {_named(path)} is more than the {_size(limit)} such a file may have")
    return data


def absolute(path: Path | str, what: str) -> Path:
    """``path`` made absolute with symlinks resolved; a symlink loop is a ConfigError naming ``what``."""
    try:
        return Path(path).expanduser().resolve()
    except RuntimeError:  # Python < 3.13 raises RuntimeError("Symlink loop from ...") from resolve()
        raise ConfigError(f"{what} {_named(path)} is a symlink loop") from None
    except OSError as exc:
        raise _os_error(exc, path, what, ConfigError) from None
