"""``report.md``: every table and figure of a reproduction, each claim with measured value and verdict.

One function per section (:data:`_SECTIONS`, in order), each reading a :class:`~.markdown.ReportInputs`:
the prose sections here, the tables in :mod:`.tables`, "Does the learning matter?" in
:mod:`.learning`, "Beyond the paper" in :mod:`.beyond`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...config import RunConfig
from ..claims import CRITERIA, PAPER_KU_AVERAGE, PAPER_MEAN_RATE, published_facts
from ..verdicts import verdicts
from .beyond import beyond_section
from .learning import learning_section
from .markdown import ReportInputs, md_table
from .tables import (
    inter_event_section,
    interpretation_section,
    k_u_section,
    set_summary_section,
    table_one_section,
    tracking_section,
)


def _header_section(rep: ReportInputs) -> list[str]:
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


def _verdicts_section(rep: ReportInputs) -> list[str]:
    """Every claim of every preset with the measured value and verdict, and the rules."""
    families = rep.families
    configs = rep.configs
    lines: list[str] = []
    lines.append("## Verdicts at a glance\n")
    vrows = []
    for p, family in families.items():
        for v in verdicts(family, configs[p].metrics.band):
            vrows.append((p, v["claim"], v["measured"], f"**{v['verdict']}**"))
    lines.append(md_table(("preset", "paper's claim", "ours (measured)", "verdict"), vrows) + "\n")
    lines.append("Verdict rules (`CRITERIA` in etc_mujoco/experiments/claims.py; the same for every preset):\n")
    lines += [f"- *{k}*: {v}" for k, v in CRITERIA.items()]
    lines.append(
        "- a claim about a window the runs do not reach (t ≥ 2 s, t ≥ 5 s, Table I's 1500 periods) is "
        "*not judged*, whatever its numbers say"
    )
    lines.append("")
    return lines


def _figures_section(rep: ReportInputs) -> list[str]:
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


def _notes_section(rep: ReportInputs) -> list[str]:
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


def _versions_section(rep: ReportInputs) -> list[str]:
    """The package versions the report came from."""
    versions = rep.versions
    lines: list[str] = []
    lines.append("## Versions\n")
    lines.append(md_table(("package", "version"), sorted(versions.items())) + "\n")
    return lines


#: The sections of report.md, in order.
_SECTIONS = (
    _header_section,
    _verdicts_section,
    learning_section,
    table_one_section,
    k_u_section,
    tracking_section,
    inter_event_section,
    set_summary_section,
    beyond_section,
    _figures_section,
    interpretation_section,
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
    rep = ReportInputs(out_dir, families, configs, figures, command, versions, tradeoff_png, beyond, ablation)
    lines: list[str] = []
    for section in _SECTIONS:
        lines += section(rep)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


__all__ = ["write_report"]
