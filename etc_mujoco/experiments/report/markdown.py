"""Markdown building blocks of ``report.md``: a table, the per-preset sections, the inputs every section reads."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from ...config import RunConfig


def md_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A markdown table; a literal ``|`` in a cell is escaped (it would split the cell)."""
    cell = lambda c: str(c).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(map(cell, headers)) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


@dataclass(frozen=True)
class ReportInputs:
    """What every section of ``report.md`` is drawn from."""

    out_dir: Path
    families: dict[str, dict]
    configs: dict[str, RunConfig]
    figures: dict[str, dict]
    command: str
    versions: dict[str, str]
    tradeoff_png: Path | None
    beyond: dict[str, Any] | None = None
    ablation: dict[str, Any] | None = None

    @property
    def first(self) -> RunConfig:
        return next(iter(self.configs.values()))

    @property
    def unit(self) -> str:
        """The joints' length unit (rad for hinges, m for slides), as the figures use."""
        return str(next(iter(self.families.values())).get("unit", "rad"))

    @property
    def force_unit(self) -> str:
        return str(next(iter(self.families.values())).get("force_unit", "N·m"))

    def rel(self, path: Path | str) -> str:
        return os.path.relpath(path, self.out_dir)


def per_preset(title: str, rep: ReportInputs, body: Callable[[str, dict[str, Any]], list[str]]) -> list[str]:
    """A section: ``## title``, then ``### preset `p``` and ``body(p, family)`` for every preset."""
    lines = [f"## {title}\n"]
    for p, family in rep.families.items():
        lines += [f"### preset `{p}`\n", *body(p, family)]
    return lines


#: A column of a per-follower table: header, and the cell of (variant result, follower index, follower row).
Column = tuple[str, Callable[[dict[str, Any], int, dict[str, Any]], Any]]


def follower_rows(name: str, v: dict[str, Any], columns: Sequence[Column]) -> list[tuple]:
    """One row per follower of variant ``name``: the variant, ``F<i>``, then every column's cell."""
    return [(name, f"F{r['follower']}", *(cell(v, i, r) for _, cell in columns)) for i, r in enumerate(v["followers"])]


def follower_table(family: dict[str, Any], columns: Sequence[Column]) -> str:
    """The table of every variant × follower of one preset, headed ``variant | follower | <columns>``."""
    rows = [row for name, v in family["variants"].items() for row in follower_rows(name, v, columns)]
    return md_table(("variant", "follower", *(h for h, _ in columns)), rows)
