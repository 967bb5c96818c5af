"""``python -m etc_mujoco``: the CLI, plus what must hold before the first heavy import.

* Ctrl-C (or SIGTERM, SIGHUP) while Python is still importing numpy/mujoco/dm_control ends with exit 130
  and one line, not a traceback. An interrupted C-extension import surfaces as e.g.
  ``ImportError: initialization failed`` with the ``KeyboardInterrupt`` as its context; both count.
* The exit status after an interrupt is 130 even when the ``KeyboardInterrupt`` was raised inside
  Python code a C extension ran through ``PyRun_String`` (MuJoCo's ``_callbacks`` module does so
  while it is imported): CPython then marks the interrupt "unhandled" and, although it was caught,
  would end the process by re-raising SIGINT after finalisation (exit status -2 instead of 130).
  :func:`_forget_unhandled_interrupt` clears that mark.
* ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` values the rendering stack cannot import with are refused
  with one line naming the variable (exit 2) before anything imports it.
* ``MUJOCO_GL`` (egl), ``RUST_LOG`` and ``NUMPY_MADVISE_HUGEPAGE`` (0, :data:`NO_HUGEPAGES`) default to
  :data:`PROCESS_ENV`, here only (tests/test_layering.py::test_no_library_module_sets_the_environment).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys

#: numpy's madvise(MADV_HUGEPAGE) on its arrays of 4 MB and more: off for the CLI's processes unless
#: the variable is set (the kernel compacts memory for every fresh trajectory otherwise;
#: docs/performance.md, "numpy's huge pages off in the CLI", has the measurements).
NO_HUGEPAGES = ("NUMPY_MADVISE_HUGEPAGE", "0")

#: What the CLI's process sets (unless already set) before the first heavy import; library modules set
#: no environment variable. MUJOCO_GL: headless rendering (EGL); RUST_LOG: rerun's file sink reports a
#: failed write from Rust, once per attempt, on stderr — the run notices a full disk itself and says so
#: in one line (docs/failure-modes.md); other Rust warnings stay on; EGL_LOG_LEVEL: Mesa's EGL prints its
#: own warnings (a driver it cannot open under ``ulimit -v``) beside the one line; NO_HUGEPAGES before
#: numpy is imported (it reads it once, at import).
PROCESS_ENV = (
    ("MUJOCO_GL", "egl"),
    ("RUST_LOG", "warn,re_log_encoding=off,re_sdk::recording_stream=off"),
    ("EGL_LOG_LEVEL", "fatal"),
    NO_HUGEPAGES,
)


def _caused_by_interrupt(exc: BaseException | None) -> bool:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _forget_unhandled_interrupt() -> None:
    """Clear CPython's "unhandled KeyboardInterrupt" mark so the exit status is the one returned.

    ``PyRun_String`` sets the mark when the code it runs raises ``KeyboardInterrupt``, and nothing
    clears it when the exception is caught later; ``Py_RunMain`` then kills the process with SIGINT
    at exit. Every ``PyRun_*`` evaluation starts by resetting the mark, so evaluating ``pass``
    through the public C API clears it. Outside CPython there is no such mark: nothing to do.
    """
    if sys.implementation.name != "cpython":
        return
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"pass")


def _sigterm(signum: int, frame: object) -> None:  # like Ctrl-C, also while importing
    raise KeyboardInterrupt


def entry() -> int:
    """Run the CLI; an interrupt at any point of start-up gives exit 130 and one line."""
    try:
        for sig in (signal.SIGTERM, signal.SIGHUP):  # a hangup too; one ignored (nohup) stays ignored
            if signal.getsignal(sig) is signal.SIG_DFL:
                signal.signal(sig, _sigterm)
        for name, value in PROCESS_ENV:  # the program's choices, made once, before anything reads them
            os.environ.setdefault(name, value)  # before numpy is imported (it reads it once, at import)
        from .errors import ConfigError
        from .runtime.environment import check_open_files, check_render_env

        try:
            check_render_env()
            check_open_files()
        except ConfigError as exc:
            print(f"etc-mujoco: error: {exc}", file=sys.stderr)
            return 2
        from .cli import main

        code = main()
        if code == 130:  # main caught the interrupt; it may have been raised inside PyRun_String
            _forget_unhandled_interrupt()
        return code
    except SystemExit:
        raise
    except BaseException as exc:
        if not _caused_by_interrupt(exc):
            raise
        with contextlib.suppress(BaseException):  # a second signal while printing: still exit 130
            print("etc-mujoco: interrupted", file=sys.stderr)
        _forget_unhandled_interrupt()
        return 130


if __name__ == "__main__":
    raise SystemExit(entry())
