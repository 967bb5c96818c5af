"""The tables of ``report.md``: Table I, K_u, tracking, inter-event times, the set summary, the interpretation choices.

Each per-follower table is a list of columns (:data:`~.markdown.Column`: header and cell) turned
into rows by :func:`~.markdown.follower_table`, one section per preset by :func:`~.markdown.per_preset`."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis import table_one
from ..formatting import fmt, pct, secs
from ..variants import VARIANTS
from .markdown import Column, ReportInputs, follower_rows, follower_table, md_table, per_preset

#: Config fields that are interpretation choices (docs/paper-map.md#interpretation).
INTERPRETATION_FIELDS = (
    ("controller", "input_gain"),
    ("controller", "nominal_inertia"),
    ("controller", "switch"),
    ("controller", "dynamic_law"),
    ("controller", "feedforward"),
    ("controller", "lowpass_omega"),
    ("controller", "rbf_nodes"),
    ("controller", "rbf_width"),
    ("controller", "rbf_span"),
    ("controller", "rbf_inputs"),
    ("controller", "w_actor0"),
    ("controller", "w_critic0"),
    ("controller", "w_identifier0"),
    ("controller", "zeta"),
    ("controller", "phi_c"),
    ("controller", "rho_bar"),
    ("controller", "H_g"),
    ("controller", "lam"),
    ("controller", "upsilon"),
    ("disturbance", "f_mode"),
    ("disturbance", "noise"),
    ("disturbance", "wiener_intensity"),
    ("disturbance", "fault"),
    ("scene", "theta_dot0"),
    ("metrics", "error"),
    ("metrics", "band"),
    ("metrics", "settle_after"),
    ("sim", "physics_dt"),
)


def table_one_md(family: dict[str, Any]) -> str:
    rows = [
        (
            f"Follower {r['follower']}",
            r["static"],
            r["dynamic"],
            r["hybrid"],
            r["values_sent"],
            r["continuous"],
            pct(r["rate"]),
            pct(r["value_rate"]),
            "/".join(str(r[k]) if r[k] is not None else "–" for k in ("paper_static", "paper_dynamic", "paper_hybrid")),
            pct(r["paper_rate"]) if r["paper_rate"] is not None else "–",
            f"{100 * (r['value_rate'] - r['paper_rate']):+.2f} pp" if r["paper_rate"] is not None else "–",
        )
        for r in table_one(family)
    ]
    head = ("No.", "Static", "Dynamic", "Hybrid", "Values", "Continuous", "Event savings", "Value savings")
    return md_table((*head, "paper S/D/H", "paper rate", "value savings − paper"), rows)


#: What Table I's comparison means (printed under every Table I).
VALUE_NOTE = (
    "Event savings = 1 − events / periods; value savings = 1 − values sent / periods, where an event of a "
    "zero hold sends one value (κ) and one of a first-order hold two (κ and its slope). The paper sends one "
    "value per event, so its rate is compared with the value savings.\n"
)


def table_one_section(rep: ReportInputs) -> list[str]:
    """Table I beside the paper's, per preset."""

    def body(p: str, family: dict[str, Any]) -> list[str]:
        lines = [table_one_md(family) + "\n", VALUE_NOTE]
        cont = family["variants"].get("continuous")
        if cont:
            counts = ", ".join(str(r["hybrid"]) for r in cont["followers"])
            lines.append(f"The continuous benchmark run updated {counts} times (one per period).\n")
        return lines

    return per_preset("Table I: triggering counts (method = optimal + hybrid ETC)", rep, body)


def _k(term: str, bold: bool = False) -> Column:
    """The column of one K term at t = T (bold: the K_u column)."""
    header = "K_u (t = T)" if term == "K_u" else term
    if bold:
        return header, lambda v, i, r: f"**{fmt(v['K'][term][i])}**"
    return header, lambda v, i, r: fmt(v["K"][term][i])


_K_U_COLUMNS: tuple[Column, ...] = (
    _k("K_trigger"),
    _k("K_track"),
    _k("K_control"),
    _k("K_u", bold=True),
    ("mean K_u(t), t ≥ 5 s", lambda v, i, r: fmt(v["K_u_late_mean"][i])),
    ("time in [0.9, 1.1], t ≥ 5 s", lambda v, i, r: pct(v["K_u_band_fraction"][i], 0)),
)


def k_u_section(rep: ReportInputs) -> list[str]:
    """K_u and its three terms per variant against the preset's continuous run."""

    def body(p: str, family: dict[str, Any]) -> list[str]:
        rows = []
        for name, v in family["variants"].items():
            if "K" not in v:
                continue
            k_mean = v["K_mean"]
            rows += follower_rows(name, v, _K_U_COLUMNS)
            rows.append(
                (
                    name,
                    "average",
                    *(fmt(k_mean[k]) for k in ("K_trigger", "K_track", "K_control")),
                    f"**{fmt(k_mean['K_u'])}**",
                    fmt(v["K_u_late_mean_average"]),
                    pct(v["K_u_band_fraction_average"], 0),
                )
            )
        return [
            md_table(("variant", "follower", *(h for h, _ in _K_U_COLUMNS)), rows) + "\n",
            "For the `non-optimal` variant the benchmark is still the *optimal* continuous run, so its "
            "K_track also carries the optimal-vs-non-optimal difference.\n",
        ]

    return per_preset("K_u: benchmark-normalised index (against the continuous run of the same preset)", rep, body)


def _row(key: str, text: Any = fmt) -> Any:
    """A cell from the follower row's ``key``, formatted by ``text``."""
    return lambda v, i, r: text(r[key])


def tracking_section(rep: ReportInputs) -> list[str]:
    """Settling, in-band time, RMS and max errors per variant and follower."""
    unit, force = rep.unit, rep.force_unit  # the joint's units, as the figures use

    def body(p: str, family: dict[str, Any]) -> list[str]:
        columns: tuple[Column, ...] = (
            (
                f"t in ±{rep.configs[p].metrics.band:g} {unit} [s]",
                _row("settling_time", lambda x: secs(x).removesuffix(" s")),
            ),
            ("time in band after 2 s", _row("in_band_after", lambda x: pct(x, 0))),
            ("RMS e after it", _row("rms_after_settling")),
            ("max |e| after it", _row("max_after_settling")),
            ("RMS e, 0–2 s", _row("rms_transient")),
            ("RMS e after 2 s", _row("rms_error_after")),
            ("max |e| after 2 s", _row("max_error_after")),
            (f"max |torque| [{force}]", _row("max_abs_torque", lambda x: fmt(x, 1))),
        )
        return [follower_table(family, columns) + "\n"]

    return per_preset(
        "Tracking (enter-and-stay band, RMS / max error), optimal vs non-optimal and ablations", rep, body
    )


_INTER_EVENT_COLUMNS: tuple[Column, ...] = (
    ("static", _row("static", str)),
    ("dynamic", _row("dynamic", str)),
    ("events", _row("hybrid", str)),
    ("savings (rate)", _row("rate", pct)),
    ("min Δt [s]", _row("inter_event_min")),
    ("median Δt [s]", _row("inter_event_median")),
    ("mean Δt [s]", _row("inter_event_mean")),
)


def inter_event_section(rep: ReportInputs) -> list[str]:
    """Event counts, savings and inter-event times per variant and follower."""

    def body(p: str, family: dict[str, Any]) -> list[str]:
        return [
            follower_table(family, _INTER_EVENT_COLUMNS) + "\n",
            "A minimum inter-event time of one control period (0.01 s) is the smallest the sampled "
            "implementation can show; it is not evidence of Zeno behaviour either way.\n",
        ]

    return per_preset("Inter-event times and ETC savings", rep, body)


def set_summary_section(rep: ReportInputs) -> list[str]:
    """One row per run of the experiment set."""
    labels = {x.name: x.label for x in VARIANTS}
    rows = [
        (
            p,
            name,
            labels[name],
            v["status"],
            pct(float(np.mean([r["rate"] for r in v["followers"]]))),
            fmt(float(np.mean([r["rms_error_after"] for r in v["followers"]]))),
            fmt(v.get("K_mean", {}).get("K_u")),
            f"`{rep.rel(v['run_dir'])}`" if v["run_dir"] else "–",
        )
        for p, family in rep.families.items()
        for name, v in family["variants"].items()
    ]
    headers = ("preset", "variant", "what", "status", "mean savings", f"mean RMS e after 2 s [{rep.unit}]")
    table = md_table((*headers, "mean K_u (t = T)", "run directory"), rows)
    return ["## Experiment set summary\n", table + "\n"]


def _interpretation_md(configs: dict[str, Any]) -> str:
    names = list(configs)
    rows = []
    for section, key in INTERPRETATION_FIELDS:
        vals = [getattr(getattr(configs[p], section), key) for p in names]
        vals = [("[" + ", ".join(f"{x:g}" for x in v) + "]") if isinstance(v, tuple) else v for v in vals]
        rows.append((f"`{section}.{key}`", *(f"`{v}`" for v in vals)))
    return md_table(("setting", *names), rows)


def interpretation_section(rep: ReportInputs) -> list[str]:
    """The interpretation choices each preset runs with, and its condition warnings."""
    lines = [
        "## Interpretation choices in force\n",
        "Everything the paper leaves open (docs/paper-map.md#interpretation) and the values each preset runs with:\n",
        _interpretation_md(rep.configs) + "\n",
    ]
    for p, family in rep.families.items():
        w = family["variants"]["method"].get("warnings", [])
        if w:
            lines += [f"Warnings of preset `{p}`:\n", *(f"- {x}" for x in w), ""]
    return lines
