"""The ``etc-mujoco`` command: parse, build the config, call the library, map errors to exit codes.

Exit codes: 0 success; 2 bad usage, config or model (one line on stderr, no traceback unless
``--debug``); 3 divergence; 130 interrupted (Ctrl-C or SIGTERM); 1 an unexpected error (a bug: the
traceback is shown). See docs/failure-modes.md.

The parsers and ``cmd_*`` live in :mod:`.run` (run, config, view) and :mod:`.experiments` (reproduce,
sweep, montecarlo, tune, bench); what they share (exit codes, parser class, scenario flags, the
summary table) in :mod:`.common`. This module builds the top parser and maps errors to exit codes.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import traceback
from typing import Any, Callable, Sequence

from ..errors import ConfigError, DivergenceError, EtcError
from ..runtime import textio
from ..runtime.environment import check_open_files, check_render_env
from . import experiments as _experiments, run as _run
from .common import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    MAX_TABLE_ROWS,
    ArgumentParser,
    DefaultsFormatter,
    add_common_args,
    add_scenario_args,
    out_path,
    print_summary,
    table_row,
)
from .experiments import cmd_bench, cmd_montecarlo, cmd_reproduce, cmd_sweep, cmd_tune
from .run import cmd_config, cmd_run, cmd_view

__all__ = [
    "COMMANDS",
    "EXIT_DIVERGED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "MAX_TABLE_ROWS",
    "ArgumentParser",
    "DefaultsFormatter",
    "add_common_args",
    "add_scenario_args",
    "build_parser",
    "cmd_bench",
    "cmd_config",
    "cmd_montecarlo",
    "cmd_reproduce",
    "cmd_run",
    "cmd_sweep",
    "cmd_tune",
    "cmd_view",
    "main",
    "out_path",
    "print_summary",
    "register",
    "table_row",
]


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("etc-mujoco")
    except metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def register(sub: Any) -> None:
    """Add every sub-command's parser, in the order ``--help`` lists them (``sub``: what
    ``ArgumentParser.add_subparsers`` returns)."""
    _run.add_parsers(sub)
    _experiments.add_parsers(sub)


#: What ``etc-mujoco --help`` says the program is (for its users, not the module's readers).
DESCRIPTION = (
    "The paper's optimal event-triggered distributed controller on MuJoCo followers: run a scenario, "
    "record it to MCAP and rerun, reproduce the paper's experiments. 'etc-mujoco COMMAND --help' for each command."
)


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="etc-mujoco", description=DESCRIPTION)
    p.add_argument("--version", action="version", version=f"etc-mujoco {_version()}")
    p.add_argument(
        "--debug",
        action="store_true",
        help="also print the traceback of an error (the exit code stays the same); accepted after the command too",
    )
    sub = p.add_subparsers(dest="command", parser_class=ArgumentParser, required=True)
    register(sub)
    return p


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {**_run.COMMANDS, **_experiments.COMMANDS}


def _sigterm(signum, frame):  # SIGTERM (and SIGHUP) behave like Ctrl-C: recorders close, summary says so
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the command; every way out is one of the documented exit codes."""
    textio.make_streams_safe()  # a stream that cannot encode τ, Δ, · gets ASCII instead of a crash
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        check_open_files()  # before rerun's import (it panics with too few) or a pool
        check_render_env()  # MUJOCO_GL / PYOPENGL_PLATFORM the renderer imports would trip over
        parser = build_parser()
        args = parser.parse_args(argv)
        try:
            signal.signal(signal.SIGTERM, _sigterm)
            if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:  # nohup: the run goes on
                signal.signal(signal.SIGHUP, _sigterm)
        except ValueError:  # not in the main thread
            pass
        return COMMANDS[args.command](args)
    except KeyboardInterrupt as exc:
        with contextlib.suppress(OSError):  # after a hangup the terminal may be gone
            print(f"etc-mujoco: {exc}" if str(exc) else "etc-mujoco: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except DivergenceError as exc:
        return _fail(str(exc), EXIT_DIVERGED, debug)
    except (ConfigError, EtcError) as exc:  # documented: --debug adds the traceback, the exit code stays
        return _fail(f"error: {exc}", exc.exit_code if isinstance(exc, EtcError) else EXIT_USAGE, debug)
    except BrokenPipeError:
        textio.abandon_stdout()
        return EXIT_OK
    except OSError as exc:  # the environment, not a bug: disk full, read-only folder, I/O error
        return _fail(f"error: {textio.describe_os_error(exc)}", 1, debug)
    except MemoryError:
        return _fail(f"error: out of memory ({_memory_hint()})", 1, debug)
    except Exception as exc:  # a failure caused by a full disk is one line too; anything else is a bug
        return _environment_failure(exc, debug)


def _address_space_limit() -> int | None:
    """The process's address-space limit in KiB (``ulimit -v``), None when unlimited."""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return None if soft == resource.RLIM_INFINITY else soft // 1024


def _memory_hint() -> str:
    limit = _address_space_limit()
    where = "" if limit is None else f"ulimit -v {limit} limits this process; raise it, or "
    return where + "reduce what the command asks for"


def _environment_failure(exc: Exception, debug: bool) -> int:
    """One line for what the environment caused (a full disk; memory: MuJoCo's allocation failure,
    a library that cannot be loaded under ``ulimit -v``); anything else is a bug: re-raised."""
    disk = textio.os_error_in_chain(exc)
    if disk is not None:
        return _fail(f"error: {textio.describe_os_error(disk)}", 1, debug)
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if type(exc).__name__ == "FatalError" and "allocate" in text:  # mujoco.FatalError
        return _fail(f"error: out of memory: MuJoCo: {text} ({_memory_hint()})", 1, debug)
    limit = _address_space_limit()
    if isinstance(exc, ImportError) and limit is not None:  # "failed to map segment", an EGL that cannot start
        return _fail(
            f"error: out of memory: a library cannot be loaded ({text}); ulimit -v {limit} limits this "
            "process: raise it",
            1,
            debug,
        )
    raise exc


def _fail(message: str, code: int, debug: bool) -> int:
    """In an ``except`` block: the traceback (with ``--debug``), one line ``etc-mujoco: message``
    (its notes appended, control characters escaped, cut to :data:`~etc_mujoco.runtime.textio.MAX_MESSAGE_CHARS`),
    the exit code — also when stderr cannot be written (``2> /dev/full``)."""
    notes = getattr(sys.exc_info()[1], "__notes__", ())  # e.g. where an unfinished result directory is
    try:
        if debug:
            traceback.print_exc()
        print(f"etc-mujoco: {textio.one_line(message + ''.join(f'; {n}' for n in notes))}", file=sys.stderr, flush=True)
    except OSError:
        pass
    return code
