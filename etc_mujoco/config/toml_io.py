"""Reading TOML safely: nesting depth, config files, ``--set`` values."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .checks import MAX_NESTING, show
from .user_files import MAX_TOML_BYTES, read_user_file


def nesting_depth(text: str) -> int:
    """Deepest bracket/brace nesting of TOML text, ignoring brackets inside strings and comments.

    A cheap linear scan run before :mod:`tomllib`, whose recursive parser would otherwise hit
    Python's recursion limit on input like 5000 nested arrays (a RecursionError, not a message).
    """
    depth = deepest = 0
    quote = ""
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth -= 1
        i += 1
    return deepest


def parse_value(text: str, key: str = "value") -> Any:
    """Parse the right-hand side of ``--set key=value`` as one TOML value; a bare word is a string.

    Raises :class:`ConfigError` naming ``key`` for text nested deeper than :data:`MAX_NESTING` or
    text that is more than one value (``1\n[bogus]\nx=1`` would otherwise add a table).
    """
    depth = nesting_depth(text)
    if depth > MAX_NESTING:
        raise ConfigError(f"--set {key}: the value is nested {depth} levels deep (at most {MAX_NESTING})")
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        if "\n" in text or "\r" in text:
            raise ConfigError(
                f"--set {key}: the value spans several lines and is not one TOML value: {show(text)}"
            ) from None
        return text
    if set(parsed) != {"v"}:
        raise ConfigError(
            f"--set {key}: the value must be one TOML value, got extra keys or tables "
            f"({', '.join(map(show, sorted(set(parsed) - {'v'})))}) in {show(text)}"
        )
    return parsed["v"]


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["sim.seed=3", ...]`` → ``{"sim.seed": 3, ...}``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects section.key=value, got {show(item)}")
        out[key.strip()] = parse_value(text.strip(), key.strip())
    return out


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML table in ``path``; any failure is one ConfigError naming ``what`` and the file
    (missing, not a regular file, larger than :data:`MAX_TOML_BYTES`, unreadable, not UTF-8, nested
    deeper than :data:`MAX_NESTING`, not TOML)."""
    raw = read_user_file(path, what, MAX_TOML_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path} is not UTF-8 text") from None
    depth = nesting_depth(text)
    if depth > MAX_NESTING:
        raise ConfigError(f"{what} {path} nests arrays/tables {depth} levels deep (at most {MAX_NESTING})")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from None
    except RecursionError:  # pragma: no cover - nesting_depth refuses such input first
        raise ConfigError(f"{what} {path} is nested too deeply") from None
