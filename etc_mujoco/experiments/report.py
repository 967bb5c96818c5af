"""``report.md``: every table and figure of a reproduction, each claim with measured value and verdict."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..config import RunConfig
from .analysis import table_one
from .claims import CRITERIA, PAPER_KU_AVERAGE, PAPER_MEAN_RATE, published_facts
from .formatting import fmt, pct, secs
from .variants import VARIANTS
from .verdicts import verdicts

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


def _md_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    cell = lambda c: str(c).replace("|", "\\|")  # noqa: E731 - a literal | would split the cell
    lines = ["| " + " | ".join(map(cell, headers)) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _table_one_md(family: dict[str, Any]) -> str:
    rows = [
        (
            f"Follower {r['follower']}",
            r["static"],
            r["dynamic"],
            r["hybrid"],
            r["continuous"],
            pct(r["rate"]),
            "/".join(str(r[k]) if r[k] is not None else "–" for k in ("paper_static", "paper_dynamic", "paper_hybrid")),
            pct(r["paper_rate"]) if r["paper_rate"] is not None else "–",
            f"{100 * (r['rate'] - r['paper_rate']):+.2f} pp" if r["paper_rate"] is not None else "–",
        )
        for r in table_one(family)
    ]
    return _md_table(
        ("No.", "Static", "Dynamic", "Hybrid", "Continuous", "Rate", "paper S/D/H", "paper rate", "ours − paper"), rows
    )


def _interpretation_md(families: dict[str, dict], configs: dict[str, RunConfig]) -> str:
    names = list(configs)
    rows = []
    for section, key in INTERPRETATION_FIELDS:
        vals = [getattr(getattr(configs[p], section), key) for p in names]
        vals = [("[" + ", ".join(f"{x:g}" for x in v) + "]") if isinstance(v, tuple) else v for v in vals]
        rows.append((f"`{section}.{key}`", *(f"`{v}`" for v in vals)))
    return _md_table(("setting", *names), rows)


@dataclass(frozen=True)
class _Report:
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


def _header_section(rep: _Report) -> list[str]:
    """Title, seed, the command that regenerates the report, the shared conditions."""
    unit = rep.unit  # the joint's, as the figures use
    first, configs, command = rep.first, rep.configs, rep.command
    seed = first.sim.seed
    lines: list[str] = []
    lines.append("# Reproduction of the paper's Section IV on MuJoCo arms\n")
    lines.append(
        f"Seed **{seed}**, duration {first.sim.duration:g} s, control period {first.sim.control_dt:g} s "
        f'({first.sim.n_steps} periods = the "continuous counts"), presets: {", ".join(configs)}.\n'
    )
    lines.append("Regenerate with:\n\n```bash\n" + command + "\n```\n")
    lines.append(
        "The same seed, initial state, stochastic disturbances and faults are used for every run "
        "(one Generator from the seed, identical draws per run). Errors e_i are "
        f"`metrics.error = {first.metrics.error!r}` (y: e = y_i − y_r). The tracking band for "
        f"'enter and stay' is ±{first.metrics.band:g} {unit} (`metrics.band`). K terms: "
        f"α, β, γ = {first.metrics.alpha:g}, {first.metrics.beta:g}, {first.metrics.gamma:g}.\n"
    )
    return lines


def _verdicts_section(rep: _Report) -> list[str]:
    """Every claim of every preset with the measured value and verdict, and the rules."""
    families = rep.families
    configs = rep.configs
    lines: list[str] = []
    lines.append("## Verdicts at a glance\n")
    vrows = []
    for p, family in families.items():
        for v in verdicts(family, configs[p].metrics.band):
            vrows.append((p, v["claim"], v["measured"], f"**{v['verdict']}**"))
    lines.append(_md_table(("preset", "paper's claim", "ours (measured)", "verdict"), vrows) + "\n")
    lines.append("Verdict rules (`CRITERIA` in etc_mujoco/experiments/claims.py; the same for every preset):\n")
    lines += [f"- *{k}*: {v}" for k, v in CRITERIA.items()]
    lines.append("")
    return lines


def _table_one_section(rep: _Report) -> list[str]:
    """Table I beside the paper's, per preset."""
    families = rep.families
    lines: list[str] = []
    lines.append("## Table I: triggering counts (method = optimal + hybrid ETC)\n")
    for p, family in families.items():
        lines.append(f"### preset `{p}`\n")
        lines.append(_table_one_md(family) + "\n")
        cont = family["variants"].get("continuous")
        if cont:
            lines.append(
                "The continuous benchmark run updated "
                + ", ".join(str(r["hybrid"]) for r in cont["followers"])
                + " times (one per period).\n"
            )
    return lines


def _k_u_section(rep: _Report) -> list[str]:
    """K_u and its three terms per variant against the preset's continuous run."""
    families = rep.families
    lines: list[str] = []
    lines.append("## K_u: benchmark-normalised index (against the continuous run of the same preset)\n")
    for p, family in families.items():
        lines.append(f"### preset `{p}`\n")
        rows = []
        for name, v in family["variants"].items():
            if "K" not in v:
                continue
            for i, r in enumerate(v["followers"]):
                rows.append(
                    (
                        name,
                        f"F{r['follower']}",
                        fmt(v["K"]["K_trigger"][i]),
                        fmt(v["K"]["K_track"][i]),
                        fmt(v["K"]["K_control"][i]),
                        f"**{fmt(v['K']['K_u'][i])}**",
                        fmt(v["K_u_late_mean"][i]),
                        pct(v["K_u_band_fraction"][i], 0),
                    )
                )
            k_mean = v["K_mean"]
            rows.append(
                (
                    name,
                    "average",
                    fmt(k_mean["K_trigger"]),
                    fmt(k_mean["K_track"]),
                    fmt(k_mean["K_control"]),
                    f"**{fmt(k_mean['K_u'])}**",
                    fmt(v["K_u_late_mean_average"]),
                    pct(v["K_u_band_fraction_average"], 0),
                )
            )
        lines.append(
            _md_table(
                (
                    "variant",
                    "follower",
                    "K_trigger",
                    "K_track",
                    "K_control",
                    "K_u (t = T)",
                    "mean K_u(t), t ≥ 5 s",
                    "time in [0.9, 1.1], t ≥ 5 s",
                ),
                rows,
            )
            + "\n"
        )
        lines.append(
            "For the `non-optimal` variant the benchmark is still the *optimal* continuous run, so its "
            "K_track also carries the optimal-vs-non-optimal difference.\n"
        )
    return lines


def _tracking_section(rep: _Report) -> list[str]:
    """Settling, in-band time, RMS and max errors per variant and follower."""
    unit, force = rep.unit, rep.force_unit  # the joint's units, as the figures use
    families = rep.families
    configs = rep.configs
    lines: list[str] = []
    lines.append("## Tracking (enter-and-stay band, RMS / max error), optimal vs non-optimal and ablations\n")
    for p, family in families.items():
        lines.append(f"### preset `{p}`\n")
        rows = []
        for name, v in family["variants"].items():
            for r in v["followers"]:
                rows.append(
                    (
                        name,
                        f"F{r['follower']}",
                        secs(r["settling_time"]).removesuffix(" s"),
                        pct(r["in_band_after"], 0),
                        fmt(r["rms_after_settling"]),
                        fmt(r["max_after_settling"]),
                        fmt(r["rms_transient"]),
                        fmt(r["rms_error_after"]),
                        fmt(r["max_error_after"]),
                        fmt(r["max_abs_torque"], 1),
                    )
                )
        lines.append(
            _md_table(
                (
                    "variant",
                    "follower",
                    f"t in ±{configs[p].metrics.band:g} {unit} [s]",
                    "time in band after 2 s",
                    "RMS e after it",
                    "max |e| after it",
                    "RMS e, 0–2 s",
                    "RMS e after 2 s",
                    "max |e| after 2 s",
                    f"max |torque| [{force}]",
                ),
                rows,
            )
            + "\n"
        )
    return lines


def _inter_event_section(rep: _Report) -> list[str]:
    """Event counts, savings and inter-event times per variant and follower."""
    families = rep.families
    lines: list[str] = []
    lines.append("## Inter-event times and ETC savings\n")
    for p, family in families.items():
        lines.append(f"### preset `{p}`\n")
        rows = []
        for name, v in family["variants"].items():
            for r in v["followers"]:
                rows.append(
                    (
                        name,
                        f"F{r['follower']}",
                        r["static"],
                        r["dynamic"],
                        r["hybrid"],
                        pct(r["rate"]),
                        fmt(r["inter_event_min"]),
                        fmt(r["inter_event_median"]),
                        fmt(r["inter_event_mean"]),
                    )
                )
        lines.append(
            _md_table(
                (
                    "variant",
                    "follower",
                    "static",
                    "dynamic",
                    "events",
                    "savings (rate)",
                    "min Δt [s]",
                    "median Δt [s]",
                    "mean Δt [s]",
                ),
                rows,
            )
            + "\n"
        )
        lines.append(
            "A minimum inter-event time of one control period (0.01 s) is the smallest the sampled "
            "implementation can show; it is not evidence of Zeno behaviour either way.\n"
        )
    return lines


def _set_summary_section(rep: _Report) -> list[str]:
    """One row per run of the experiment set."""
    unit = rep.unit  # the joint's, as the figures use
    families = rep.families
    rel = rep.rel
    lines: list[str] = []
    lines.append("## Experiment set summary\n")
    rows = []
    for p, family in families.items():
        for name, v in family["variants"].items():
            k_mean = v.get("K_mean", {})
            rows.append(
                (
                    p,
                    name,
                    next(x.label for x in VARIANTS if x.name == name),
                    v["status"],
                    pct(float(np.mean([r["rate"] for r in v["followers"]]))),
                    fmt(float(np.mean([r["rms_error_after"] for r in v["followers"]]))),
                    fmt(k_mean.get("K_u")),
                    f"`{rel(v['run_dir'])}`" if v["run_dir"] else "–",
                )
            )
    lines.append(
        _md_table(
            (
                "preset",
                "variant",
                "what",
                "status",
                "mean savings",
                f"mean RMS e after 2 s [{unit}]",
                "mean K_u (t = T)",
                "run directory",
            ),
            rows,
        )
        + "\n"
    )
    return lines


def _figures_section(rep: _Report) -> list[str]:
    """Every figure with its caption."""
    figures = rep.figures
    tradeoff_png = rep.tradeoff_png
    rel = rep.rel
    lines: list[str] = []
    lines.append("## Figures\n")
    captions = {
        "fig2": "Fig. 2 — tracking of the leader by the three followers (method)",
        "fig3": "Fig. 3 — actor, critic, identifier weight norms and the actor–critic gap (method)",
        "fig4": "Fig. 4 — control signals under the hybrid ETC (method)",
        "fig5": "Fig. 5 — inter-event intervals per follower, static and dynamic regimes (method)",
        "fig5b": "Inter-event time histogram (method)",
        "fig6": "Fig. 6 — K_u(t) per follower and averaged, with the 0.9–1.1 band",
        "fig7": "Fig. 7 — tracking: optimal vs non-optimal",
        "fig8": "Fig. 8 — tracking errors: optimal vs non-optimal",
        "fig10": "Identifier output ĥ_k = Ŵ_hᵀQ_h beside the true h*_k, and their relative RMS gap (method)",
    }
    for p, figs in figures.items():
        lines.append(f"### preset `{p}`\n")
        for key, path in figs.items():
            lines.append(f"**{captions.get(key, key)}**\n\n![{key} {p}]({rel(path)})\n")
    if tradeoff_png is not None:
        lines.append("### Trade-off across the experiment set and presets\n")
        lines.append(f"![trade-off]({rel(tradeoff_png)})\n")
    return lines


def _interpretation_section(rep: _Report) -> list[str]:
    """The interpretation choices each preset runs with, and its condition warnings."""
    families = rep.families
    configs = rep.configs
    lines: list[str] = []
    lines.append("## Interpretation choices in force\n")
    lines.append(
        "Everything the paper leaves open (docs/paper-map.md#interpretation) and the values each preset runs with:\n"
    )
    lines.append(_interpretation_md(families, configs) + "\n")
    for p, family in families.items():
        w = family["variants"]["method"].get("warnings", [])
        if w:
            lines.append(f"Warnings of preset `{p}`:\n")
            lines += [f"- {x}" for x in w]
            lines.append("")
    return lines


def _notes_section(rep: _Report) -> list[str]:
    """What the paper's own numbers imply (generated from the published values)."""
    lines: list[str] = []
    lines.append("## Notes on the paper\n")
    pub = published_facts()
    lines.append(
        f"- The published parameters break the paper's own conditions: φ_c = {pub.phi_c:g} > "
        f"φ_u = {pub.phi_u:g} (needs "
        f"φ_u > φ_c > φ_u/2) and ϱ̄ = {pub.rho_bar:g} < λ*/(1 − ϱ) ≈ {pub.rho_bar_needed:.2f}. The `paper` "
        "preset runs them as published (warnings above)."
    )
    ku_needed = PAPER_KU_AVERAGE - 0.3 * PAPER_MEAN_RATE
    lines.append(
        f"- Table I's mean saving is {100 * PAPER_MEAN_RATE:.2f} %, i.e. K_trigger ≈ {PAPER_MEAN_RATE:.3f}. "
        f"With K_track = K_control = 1 (ETC as good as continuous), K_u = 0.3·{PAPER_MEAN_RATE:.3f} + 0.7 = "
        f"{0.3 * PAPER_MEAN_RATE + 0.7:.3f}, not 1.05; an average of 1.05 needs 0.6 K_track + 0.1 K_control "
        f"≈ {ku_needed:.3f}, e.g. K_track = K_control ≈ {ku_needed / 0.7:.2f} — ETC ~{100 * (ku_needed / 0.7 - 1):.0f} % "
        "*worse* than continuous in ∫e² and ∫u². The text also says K_trigger 'converges close to 1', "
        "which Table I's rates (≈ 0.8) contradict."
    )
    lines.append(
        "- 'K_u ≈ 1 means good' mixes a quantity that is better when high (K_trigger) with two that "
        "are better when low (K_track, K_control): an ETC that saves nothing but tracks 50 % better "
        "(K = 0, 0.5, 0.5) scores 0.35, one that saves everything and tracks 2× worse (1, 2, 1) scores 1.6."
    )
    lines.append(
        "- The actor and critic laws (eqs. 12–13) contain no error term, so their decay is open-loop "
        "(a linear ODE in the weights driven only by ‖Q_J‖²), and zero initial weights stay zero: the "
        "paper's decaying-weights figure implies non-zero initial weights it does not state."
    )
    lines.append(
        f"- The chirp leader needs up to ~{round(pub.max_leader_acc, -1):.0f} rad/s² "
        f"(≈ {round(pub.max_leader_acc * pub.inertia, -2):,.0f} N·m on a {pub.inertia:g} kg·m² arm) by "
        f"{pub.duration:g} s; with the published ζ = {pub.zeta:g} on torque any reading tracks poorly "
        "(docs/paper-map.md#feasibility).\n"
    )
    return lines


def _versions_section(rep: _Report) -> list[str]:
    """The package versions the report came from."""
    versions = rep.versions
    lines: list[str] = []
    lines.append("## Versions\n")
    lines.append(_md_table(("package", "version"), sorted(versions.items())) + "\n")
    return lines


def _learning_section(rep: _Report) -> list[str]:
    """ "Does the learning matter?": the presets' own switch-offs, ĥ against h*, the learning ablation."""
    from . import ablation as abl_mod

    families, figures, ablation, unit, rel = rep.families, rep.figures, rep.ablation, rep.unit, rep.rel
    lines = ["## Does the learning matter?\n"]
    lines.append(
        "What the actor–critic and the identifier change, measured by switching them off in the same "
        "run (same seed, same noise): `non-optimal` drops the actor–critic terms, `no-identifier` the "
        "identifier laws. ĥ_k is compared with the true unknown h*_k of the paper's arm "
        "(docs/paper-map.md#identifier-target).\n"
    )
    rows = []
    for p, fam in families.items():
        vs = fam["variants"]
        m = vs["method"]["followers"]
        for name in ("non-optimal", "no-identifier"):
            if name in vs:
                o = vs[name]["followers"]
                rows.append(
                    (
                        p,
                        name,
                        " / ".join(fmt(a["rms_error_after"], 4) for a in m),
                        " / ".join(fmt(b["rms_error_after"], 4) for b in o),
                        " / ".join(str(a["hybrid"]) for a in m),
                        " / ".join(str(b["hybrid"]) for b in o),
                    )
                )
    if rows:
        lines.append(
            _md_table(
                (
                    "preset",
                    "switched off",
                    f"RMS e after 2 s, method [{unit}]",
                    f"… switched off [{unit}]",
                    "events, method",
                    "events, switched off",
                ),
                rows,
            )
            + "\n"
        )
    for p, fam in families.items():
        tgt = fam["variants"]["method"].get("identifier_target")
        if not tgt or not any(tgt.values()):
            continue
        parts = [
            f"step {step[-1]}, {w['from']:g}–{w['to']:g} s: RMS h* "
            + " / ".join(fmt(x, 3) for x in w["rms_true"])
            + ", RMS ĥ "
            + " / ".join(fmt(x, 3) for x in w["rms_hat"])
            for step, ws in tgt.items()
            for w in ws
        ]
        lines.append(
            f"Preset `{p}`, identifier against its target (units of ż_k: rad/s for step 1, rad/s² for "
            "step 2): " + "; ".join(parts) + ".\n"
        )
        if "fig10" in figures.get(p, {}):
            lines.append(f"![identifier {p}]({rel(figures[p]['fig10'])})\n")
    if ablation is None:
        return lines
    lines.append("### A scenario where learning has something to learn\n")
    lines.append(
        "The controller's nominal inertia is off by +50 % (15.75 kg·m²) and by −30 % (7.35 kg·m²) "
        "against the arm's 10.5 kg·m², nothing is fed forward (`feedforward = \"none\"`: the leader's "
        "and the neighbours' velocities and the virtual control's derivative are left to the "
        "identifiers), the fault starts at 10 s, and the networks' inputs are scaled onto their centres "
        '(`rbf_inputs = "scaled"`; with raw inputs the step-2 identifier is blind, '
        "docs/paper-map.md#rbf-inputs). Base gains: the `tuned` preset's (the project's only gains that "
        "track this chirp and satisfy the paper's conditions) with the published learning gains "
        "φ_u = 13, δ = σ = 1.5; nothing was tuned for this scenario. Variants: `full` (actor–critic and "
        "identifier), `identifier-only`, `actor-critic-only` (identifier laws off), `no-learning`; "
        f"{ablation.get('seeds')} seeds each (the same seeds in every variant), one batched MuJoCo model "
        "per variant. Per-follower means over the seeds; Δ is paired by seed "
        "(docs/paper-map.md#learning-ablation).\n"
    )
    if ablation.get("skipped"):
        lines.append(f"Not run: {ablation['skipped']}.\n")
        return lines
    entries = ablation["entries"]
    t0 = float(min(rep.first.per_follower("disturbance", "fault_t0")))
    lines.append(abl_mod.markdown(entries, unit, t0, rep.first.metrics.settle_after, _md_table, fmt) + "\n")
    lines.append("**Verdict.** " + abl_mod.verdict(entries, unit) + "\n")
    for scen, path in ablation.get("figures", {}).items():
        lines.append(
            f"**Identifier ĥ_k vs true h*_k, `full`, {scen}, first seed**\n\n![ablation {scen}]({rel(path)})\n"
        )
    return lines


def _beyond_section(rep: _Report) -> list[str]:
    """Trigger/hold variants beyond the paper and the ``dominant`` preset (:mod:`.beyond`); absent when not run."""
    from .beyond import section

    return section(rep.beyond, rep.rel) if rep.beyond is not None else []


#: The sections of report.md, in order.
_SECTIONS = (
    _header_section,
    _verdicts_section,
    _learning_section,
    _table_one_section,
    _k_u_section,
    _tracking_section,
    _inter_event_section,
    _set_summary_section,
    _beyond_section,
    _figures_section,
    _interpretation_section,
    _notes_section,
    _versions_section,
)


def write_report(
    out_dir: Path,
    families: dict[str, dict],
    configs: dict[str, RunConfig],
    figures: dict[str, dict],
    command: str,
    versions: dict[str, str],
    tradeoff_png: Path | None,
    beyond: dict[str, Any] | None = None,
    ablation: dict[str, Any] | None = None,
) -> Path:
    """``report.md``: every table and figure, each claim with measured value and verdict."""
    rep = _Report(out_dir, families, configs, figures, command, versions, tradeoff_png, beyond, ablation)
    lines: list[str] = []
    for section in _SECTIONS:
        lines += section(rep)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
