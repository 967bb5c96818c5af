"""Number formatting shared by the verdicts, the report and the CLI tables."""

from __future__ import annotations

from typing import Any

import numpy as np


def fmt(x: Any, nd: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not np.isfinite(x):
        return "–" if np.isnan(x) else str(x)
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 10 ** (-nd)):
        return f"{x:.{nd}g}"
    return f"{x:.{nd}f}"


def secs(x: float) -> str:
    return "never" if x is None or not np.isfinite(x) else f"{x:.2f} s"


def pct(x: float, nd: int = 2) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.{nd}f} %"
