"""``report.md``'s "Beyond the paper": the variants' best front designs, ``dominant`` beside Table I, its Monte Carlo band.

Reads what :func:`.beyond.beyond` measured; absent from the report when that did not run."""

from __future__ import annotations

import math
from typing import Any, Callable

from ..beyond import RMS_BOUND
from ..claims import PAPER_TABLE_I
from .markdown import ReportInputs, md_table


def _decimals(x: float | None, nd: int = 4) -> str:
    """``x`` with ``nd`` decimals; "–" for a missing or non-finite number."""
    return "–" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def _variants_lines(b: dict[str, Any], rel: Callable[[Any], str]) -> list[str]:
    """Where the fronts come from, their figure, and each variant's best design run again on the seed."""
    lines = [
        "Variants (docs/paper-map.md#variants): Girard's dynamic rule on eq. (17)'s thresholds, "
        "self-triggered (next event from a bound, nothing monitored in between), and a first-order "
        "hold; each with the zero-order hold of the paper or the first-order hold. One event = one "
        "transmission; a zero-hold event sends one value (κ), a first-order-hold event two (κ and its "
        "slope), and the comparison with the paper (one value per event) is on value savings. Fronts from "
        f"`{b['tune_command'] or 'etc-mujoco tune'}` (docs/tune/).\n"
    ]
    if "figure" in b:
        lines.append(f"![Pareto fronts per variant]({rel(b['figure'])})\n")
    rows = []
    for v in b["variants"]:
        h, fr = v["here"], v["front"]
        gaps = [g for g in h["min_inter_event"] if g is not None]
        rows.append(
            (
                v["variant"],
                v["trial"],
                " / ".join(f"{s:.2f}" for s in h["value_savings"]) if h["status"] == "ok" else h["status"],
                " / ".join(f"{s:.2f}" for s in h["savings"]) if h["status"] == "ok" else "–",
                " / ".join(_decimals(e) for e in h["rms"]) if h["status"] == "ok" else "–",
                _decimals(min(gaps), 2) if gaps else "–",
                f"{fr['worst_margin']:+.2f} pp, {fr['worst_rms']:.4f} rad",
            )
        )
    lines.append(
        f"Each variant's best front design run again on seed {b['seed']} (value and event savings and RMS "
        "e after the transient per follower, the minimum inter-event time over followers), beside what "
        "the study recorded (worst follower's value savings − paper, worst RMS; a local study's values "
        "are the mean savings and largest RMS over its evaluation seeds):\n"
    )
    headers = ["variant", "trial", "value savings F1/F2/F3 [%]", "event savings [%]", "RMS F1/F2/F3 [rad]"]
    headers += ["min Δt [s]", "front"]
    lines.append(md_table(headers, rows) + "\n")
    return lines


def _dominant_lines(b: dict[str, Any]) -> list[str]:
    """``dominant`` on the seed as Table I beside the paper's, and the parameter conditions it breaks."""
    d, paper = b["dominant"], b["paper"]
    rows = []
    for i in range(len(paper)):
        p = PAPER_TABLE_I[i] if i < len(PAPER_TABLE_I) else None
        rows.append(
            (
                f"Follower {i + 1}",
                d["static"][i],
                d["dynamic"][i],
                d["events"][i],
                d["values"][i],
                d["continuous"][i],
                f"{d['savings'][i]:.2f} %",
                f"{d['value_savings'][i]:.2f} %",
                _decimals(d["rms"][i]),
                f"{p['static']}/{p['dynamic']}/{p['hybrid']}" if p else "–",
                f"{paper[i]:.2f} %",
                f"{d['value_savings'][i] - paper[i]:+.2f} pp",
                judged(b["seed_ok"][i]),
            )
        )
    headers = ["No.", "Static", "Dynamic", "Hybrid", "Values", "Continuous", "Event savings", "Value savings"]
    headers += ["RMS e [rad]", "paper S/D/H", "paper rate", "value savings − paper"]
    headers += [f"beats Table I (value savings ≥ paper, RMS ≤ {RMS_BOUND:g})"]
    warns = [w for w in d["warnings"] if "breaks" in w]
    return [
        f"### `dominant` beside Table I (seed {b['seed']})\n",
        md_table(headers, rows) + "\n",
        "Parameter conditions: all of the paper's hold (no warning).\n"
        if not warns
        else "Parameter conditions broken: " + "; ".join(warns) + "\n",
    ]


def judged(ok: bool | None) -> str:
    """A table cell: yes, **no**, or not judged (no data)."""
    return "not judged" if ok is None else "yes" if ok else "**no**"


def _band_lines(b: dict[str, Any]) -> list[str]:
    """The Monte Carlo band of ``dominant`` per follower and the section's verdict."""
    bd, paper, n = b["band"], b["paper"], len(b["paper"])
    rows = [
        (
            f"Follower {i + 1}",
            f"{bd['mean'][i]:.2f} %",
            f"{bd['q05'][i]:.2f}–{bd['q95'][i]:.2f} %",
            f"{bd['event_mean'][i]:.2f} %",
            f"{paper[i]:.2f} %",
            _decimals(bd["rms_mean"][i]),
            _decimals(bd["rms_q95"][i]),
            _decimals(bd["rms_max"][i]),
            judged(bd["ok"][i]),
        )
        for i in range(n)
    ]
    headers = ["No.", "mean value savings", "5–95 % value savings", "mean event savings", "paper"]
    headers += ["mean RMS [rad]", "95 % RMS [rad]", "max RMS [rad]", "mean and 5 % ≥ paper, 95 % RMS ≤ 0.05"]
    every = [*b["seed_ok"], *bd["ok"]]
    verdict = "not judged" if None in every else "yes" if all(every) else "no"
    return [
        f"### Monte Carlo band of `dominant` ({b['seeds']} seeds, {bd['first_seed']} … "
        f"{bd['first_seed'] + b['seeds'] - 1}; {bd['diverged']} diverged)\n",
        md_table(headers, rows) + "\n",
        f"**Dominates Table I on every follower: {verdict}** (seed {b['seed']}: "
        f"{sum(x is True for x in b['seed_ok'])}/{n} followers; over the seeds: {sum(x is True for x in bd['ok'])}/{n}).\n",
    ]


def section(b: dict[str, Any] | None, rel: Callable[[Any], str]) -> list[str]:
    """The markdown of the section (``rel`` makes a path relative to the report)."""
    lines = ["## Beyond the paper: trigger and hold variants, the `dominant` preset\n"]
    if b is None:
        return lines + ["`controllers/dominant.toml` is not shipped: nothing to show.\n"]
    lines += _variants_lines(b, rel) + _dominant_lines(b)
    if "band" in b:
        lines += _band_lines(b)
    return lines


def beyond_section(rep: ReportInputs) -> list[str]:
    """Trigger/hold variants beyond the paper and the ``dominant`` preset; absent when not run."""
    return section(rep.beyond, rep.rel) if rep.beyond is not None else []
