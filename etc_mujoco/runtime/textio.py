"""Text output that survives the streams it is given.

* A stream whose encoding cannot hold the symbols the tables print (``τ``, ``Δ``, ``·``: with
  ``PYTHONIOENCODING=ascii`` or ``LANG=C LC_ALL=C PYTHONUTF8=0``) gets the ASCII spellings of
  :data:`ASCII` instead of raising ``UnicodeEncodeError`` after the run has finished.
* A stdout that cannot be written (``> /dev/full``, a closed pipe) is abandoned — pointed at
  ``/dev/null`` so that the interpreter's final flush cannot fail either — and the caller says so
  on stderr instead of crashing.
* OS errors (disk full, read-only folder) are described in one line naming the file.
"""

from __future__ import annotations

import codecs
import errno
import os
import sys
import unicodedata
from pathlib import Path
from typing import TextIO

#: ASCII spellings of the non-ASCII symbols etc-mujoco prints (the rest: their Unicode name).
ASCII = {
    "τ": "tau",
    "Δ": "D",
    "·": "*",
    "θ": "theta",
    "η": "eta",
    "λ": "lambda",
    "ϱ": "rho",
    "φ": "phi",
    "ζ": "zeta",
    "κ": "kappa",
    "ε": "eps",
    "Υ": "Upsilon",
    "ξ": "xi",
    "μ": "mu",
    "σ": "sigma",
    "ω": "omega",
    "δ": "delta",
    "π": "pi",
    "χ": "chi",
    "γ": "gamma",
    "α": "alpha",
    "β": "beta",
    "ρ": "rho",
    "−": "-",
    "–": "-",
    "—": "--",
    "…": "...",
    "≥": ">=",
    "≤": "<=",
    "≠": "!=",
    "±": "+-",
    "≈": "~",
    "×": "x",
    "→": "->",
    "←": "<-",
    "√": "sqrt",
    "∞": "inf",
    "²": "^2",
    "³": "^3",
    "½": "^1/2",
    "⁻": "^-",
    "¹": "^1",
    "°": "deg",
    "’": "'",
    "‘": "'",
    "“": '"',
    "”": '"',
    "\u0304": "_bar",
    "\u0307": "_dot",
    "\u0302": "_hat",
    "Ê": "E",
    "𝓗": "H",
    "𝓘": "I",
    "ℒ": "L",
    "ℬ": "B",
    "𝒜": "A",
    "𝒟": "D",
    "𝒥": "J",
    "𝒢": "G",
    "Σ": "Sum",
    "∈": " in ",
    "‖": "||",
    "ŵ": "w_hat",
    "Ŵ": "W_hat",
    "û": "u_hat",
}

_HANDLER = "etc_mujoco_ascii"


def _ascii_replace(err: UnicodeError) -> tuple[str, int]:
    if not isinstance(err, UnicodeEncodeError):
        raise err
    out = []
    for ch in err.object[err.start : err.end]:
        if ch in ASCII:
            out.append(ASCII[ch])
            continue
        base = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
        out.append(base or "?")
    return "".join(out), err.end


codecs.register_error(_HANDLER, _ascii_replace)


def make_streams_safe(streams: tuple[TextIO, ...] | None = None) -> None:
    """Give stdout/stderr the ASCII fallback when their encoding cannot write ``τ·Δ``."""
    for stream in streams if streams is not None else (sys.stdout, sys.stderr):
        encoding = getattr(stream, "encoding", None)
        if not encoding or not hasattr(stream, "reconfigure"):
            continue
        try:
            "τ·Δ−".encode(encoding)
        except (UnicodeEncodeError, LookupError):
            try:
                stream.reconfigure(errors=_HANDLER)
            except (ValueError, OSError):  # a detached or closed stream: nothing to fix
                pass


def abandon_stdout() -> None:
    """Stop writing to a broken stdout: drop what is buffered and point fd 1 at /dev/null."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
    try:
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives until the interpreter exits
    except OSError:
        pass


#: errnos that mean the output location is unusable, not that the program has a bug.
STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EACCES, errno.EPERM, errno.EFBIG}


def os_error_in_chain(exc: BaseException | None) -> OSError | None:
    """The first storage :class:`OSError` (disk full, quota, read-only, I/O) in ``exc``'s cause chain."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OSError) and exc.errno in STORAGE_ERRNOS:
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def describe_os_error(exc: OSError) -> str:
    """One line: what went wrong and where (``disk full writing /x/run.rrd: No space left on device``)."""
    full = exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
    where = f" {exc.filename}" if exc.filename else ""
    what = f"disk full writing{where}" if full else f"cannot use{where}"
    if exc.errno in (errno.EMFILE, errno.ENFILE):
        import resource

        what = f"too many open files (ulimit -n {resource.getrlimit(resource.RLIMIT_NOFILE)[0]}; raise it){where}"
    run_dir = getattr(exc, "etc_run_dir", None)
    tail = ""
    if run_dir:
        try:  # may itself need a file descriptor the process does not have
            summary = Path(run_dir) / "summary.json"
            tail = (
                f"; {summary} says status failed"
                if summary.exists()
                else f"; {run_dir} has no summary.json (no room for it)"
            )
            partial = sorted(p.name for p in Path(run_dir).glob("*.partial"))
        except OSError:
            partial = []
        if partial:
            tail += f"; unfinished recordings kept as {', '.join(partial)}"
    return f"{what}: {exc.strerror or exc}{tail}"


#: Longest message the CLI prints as its one line (a 2·10⁶-entry list would be megabytes).
MAX_MESSAGE_CHARS = 1000


def one_line(message: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``message`` as one line of at most about ``limit`` characters: line breaks and other control
    characters escaped (a name from a model cannot forge a line), the middle of a long one cut."""
    if not message.isprintable():
        message = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)
    if len(message) > limit:
        cut = len(message) - limit
        message = f"{message[: limit // 2]} … ({cut} characters cut) … {message[-limit // 2 :]}"
    return message


__all__ = ["ASCII", "abandon_stdout", "describe_os_error", "make_streams_safe", "one_line", "os_error_in_chain"]
