"""Environment variables that decide whether MuJoCo and dm_control can be imported at all.

``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` are read by ``mujoco`` and ``dm_control`` *at import time*;
a value they do not accept makes the import raise (a 20–30-line traceback from deep inside the
packages). :func:`check_render_env` checks both before anything imports them and raises a
one-line :class:`~etc_mujoco.errors.ConfigError` naming the variable (exit 2).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

from ..errors import ConfigError

#: Values of MUJOCO_GL both mujoco (which lower-cases them) and dm_control (exact match) accept,
#: grouped by the backend they select (dm_control._render.constants).
MUJOCO_GL_VALUES: dict[str, tuple[str, ...]] = {
    "egl": ("egl",),
    "osmesa": ("osmesa",),
    "glfw": ("glfw", "on", "enable", "enabled", "true", "1", ""),
    "off": ("off", "disable", "disabled", "false", "0"),
}


def check_render_env(environ: Mapping[str, str] | None = None) -> None:
    """Raise :class:`ConfigError` unless ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` can be imported with.

    Checks (the rules of mujoco 3–4 and dm_control 1.0 on Linux):

    * ``MUJOCO_GL``, when set, is one of :data:`MUJOCO_GL_VALUES`;
    * with the ``egl`` or ``osmesa`` backend, ``PYOPENGL_PLATFORM`` is unset, empty or the same
      backend (``mujoco.egl`` / ``mujoco.osmesa`` refuse anything else).
    """
    env = os.environ if environ is None else environ
    gl = env.get("MUJOCO_GL")
    backend = "glfw"
    if gl is not None:
        found = [name for name, values in MUJOCO_GL_VALUES.items() if gl in values]
        if not found:
            allowed = sorted({v for values in MUJOCO_GL_VALUES.values() for v in values if v})
            raise ConfigError(
                f"environment variable MUJOCO_GL = {gl[:40]!r} is not a rendering backend MuJoCo "
                f"accepts; use one of {', '.join(allowed)} (egl for headless runs)"
            )
        backend = found[0]
    platform = env.get("PYOPENGL_PLATFORM", "")
    if backend in ("egl", "osmesa") and platform and platform.lower() != backend:
        raise ConfigError(
            f"environment variable PYOPENGL_PLATFORM = {platform[:40]!r} conflicts with "
            f"MUJOCO_GL = {gl!r}: unset it or set it to {backend!r}"
        )


#: Fewest open files a command may be limited to (``ulimit -n``): below it the imports themselves
#: fail (measured: rerun's Rust runtime panics with SIGABRT at 8, its package cannot be read at 9).
#: From 10 on, a run that runs out of descriptors says so in one line and its summary.json. A run
#: with both recorders and the recorder process needs about 20.
MIN_OPEN_FILES = 10


def check_open_files() -> None:
    """Raise :class:`ConfigError` when the open-file limit is below :data:`MIN_OPEN_FILES`
    (before rerun, MuJoCo or a pool need them: tests/system/test_hostile_limits.py)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY and soft < MIN_OPEN_FILES:
        raise ConfigError(
            f"this process may open only {soft} files (ulimit -n {soft}), too few to import the recorders "
            f"(at least {MIN_OPEN_FILES}; a recorded run needs about 20): raise it with ulimit -n 1024"
            + (f" (its hard limit is {hard}: raise that first)" if hard < MIN_OPEN_FILES else "")
        )


__all__ = ["MIN_OPEN_FILES", "MUJOCO_GL_VALUES", "check_open_files", "check_render_env"]


def has_display() -> bool:
    """Whether a GUI can open: always on macOS/Windows, on Linux only with X11 or Wayland."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
