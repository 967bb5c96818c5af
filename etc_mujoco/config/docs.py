"""The configuration reference table (``etc-mujoco config --doc``, docs/config.md)."""

from __future__ import annotations

import dataclasses

from .run import SECTION_TYPES, plain_value, toml_value


def field_docs() -> list[tuple[str, str, str, str, str]]:
    """(``section.key``, default, unit, symbol, doc) for every field: the documentation table."""
    rows = []
    for name, cls in SECTION_TYPES.items():
        for f in dataclasses.fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
            rows.append(
                (
                    f"{name}.{f.name}",
                    toml_value(plain_value(default)),
                    f.metadata.get("unit", ""),
                    f.metadata.get("symbol", ""),
                    f.metadata.get("doc", ""),
                )
            )
    return rows


def field_docs_markdown() -> str:
    """docs/config.md: every field as a markdown table (kept in sync by a test)."""
    lines = [
        "# Configuration reference",
        "",
        "Generated from `etc_mujoco/config/` (the section dataclasses) (`etc-mujoco config --doc --markdown`); a test keeps it in sync.",
        "Defaults are the paper's Section IV scenario; the `[controller]` defaults are the `paper` preset.",
        "",
        "| key | default | unit | paper symbol | meaning |",
        "|---|---|---|---|---|",
    ]
    for key, default, unit, symbol, doc in field_docs():
        cell = lambda x: x.replace("|", "\\|")  # noqa: E731
        lines.append(f"| `{key}` | `{cell(default)}` | {cell(unit)} | {cell(symbol)} | {cell(doc)} |")
    return "\n".join(lines) + "\n"
