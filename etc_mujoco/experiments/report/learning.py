"""``report.md``'s "Does the learning matter?": the presets' own switch-offs, ĥ against h*, the learning ablation."""

from __future__ import annotations

from typing import Any

from .. import ablation as abl_mod
from ..formatting import fmt
from .markdown import ReportInputs, md_table

_ABLATION_SCENARIO = (
    "The controller's nominal inertia is off by +50 % (15.75 kg·m²) and by −30 % (7.35 kg·m²) "
    "against the arm's 10.5 kg·m², nothing is fed forward (`feedforward = \"none\"`: the leader's "
    "and the neighbours' velocities and the virtual control's derivative are left to the "
    "identifiers), the fault starts at 10 s, and the networks' inputs are scaled onto their centres "
    '(`rbf_inputs = "scaled"`; with raw inputs the step-2 identifier is blind, '
    "docs/paper-map.md#rbf-inputs). Base gains: the `tuned` preset's (the project's only gains that "
    "track this chirp and satisfy the paper's conditions) with the published learning gains "
    "φ_u = 13, δ = σ = 1.5; nothing was tuned for this scenario. Variants: `full` (actor–critic and "
    "identifier), `identifier-only`, `actor-critic-only` (identifier laws off), `no-learning`; then "
    "the learning study, each row one change of the learning only: eq. (14) with δ = 100, σ = 0.001; "
    "the gradient law δ(φ z − σŴ) (δ = 100, σ = 0.001) on the RBF nodes, on a linear basis (a "
    "constant and the network inputs) and on both; the prediction law with a constant and a learned "
    "input gain (the `learning` preset's identifier, δ = 30); the actor–critic with φ_u = 1.3, "
    "φ_c = 1.0. Last, the `learning` preset in the paper scenario (its own feed-forward and gains) with "
    'its nominal inertia ×1.5 and ×0.7 of the arm\'s, learning on and off (`kind = "non-optimal"`, '
    "`identifier = false`). {seeds} seeds each (seeds {first}–{last}, the same in every variant), one "
    "batched MuJoCo model per variant. Per-follower means over the seeds (the 95 % column: the "
    "95th percentile), peak torque the largest over the seeds; values sent = events (every variant "
    "holds one value per event); h*_2 explained = 1 − var(h*_2 − ĥ_2)/var(h*_2) after 2 s; Δ is "
    "paired by seed against `no-learning` (the preset: against `learning off`) "
    "(docs/paper-map.md#learning-ablation, #learning-study).\n"
)


def _switch_off_table(rep: ReportInputs) -> list[str]:
    """Method against its `non-optimal` / `no-identifier` runs: RMS e and events per follower."""
    rows = []
    for p, fam in rep.families.items():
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
    if not rows:
        return []
    unit = rep.unit
    headers = ("preset", "switched off", f"RMS e after 2 s, method [{unit}]", f"… switched off [{unit}]")
    return [md_table((*headers, "events, method", "events, switched off"), rows) + "\n"]


def _identifier_target_lines(rep: ReportInputs) -> list[str]:
    """Per preset whose method run logged h*: RMS of h* and ĥ per window, and Fig. 10."""
    lines = []
    for p, fam in rep.families.items():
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
        if "fig10" in rep.figures.get(p, {}):
            lines.append(f"![identifier {p}]({rep.rel(rep.figures[p]['fig10'])})\n")
    return lines


def _ablation_lines(rep: ReportInputs, ablation: dict[str, Any]) -> list[str]:
    """The learning ablation's scenario, table, verdict and figures (or why it did not run)."""
    lines = [
        "### A scenario where learning has something to learn\n",
        _ABLATION_SCENARIO.format(
            seeds=ablation.get("seeds"),
            first=rep.first.sim.seed,
            last=rep.first.sim.seed + max(int(ablation.get("seeds") or 1), 1) - 1,
        ),
    ]
    if ablation.get("skipped"):
        return lines + [f"Not run: {ablation['skipped']}.\n"]
    entries = ablation["entries"]
    t0 = float(min(rep.first.per_follower("disturbance", "fault_t0")))
    lines.append(abl_mod.markdown(entries, rep.unit, t0, rep.first.metrics.settle_after, md_table, fmt) + "\n")
    lines.append("**Does the learning matter?** " + abl_mod.answer(entries) + "\n")
    lines.append("**The paper's learning.** " + abl_mod.verdict(entries, rep.unit) + "\n")
    for scen, path in ablation.get("figures", {}).items():
        lines.append(
            f"**Identifier ĥ_k vs true h*_k, `full`, {scen}, first seed**\n\n![ablation {scen}]({rep.rel(path)})\n"
        )
    return lines


def learning_section(rep: ReportInputs) -> list[str]:
    """ "Does the learning matter?": the presets' own switch-offs, ĥ against h*, the learning ablation."""
    lines = [
        "## Does the learning matter?\n",
        "What the actor–critic and the identifier change, measured by switching them off in the same "
        "run (same seed, same noise): `non-optimal` drops the actor–critic terms, `no-identifier` the "
        "identifier laws. ĥ_k is compared with the true unknown h*_k of the paper's arm "
        "(docs/paper-map.md#identifier-target).\n",
    ]
    lines += _switch_off_table(rep)
    lines += _identifier_target_lines(rep)
    if rep.ablation is not None:
        lines += _ablation_lines(rep, rep.ablation)
    return lines
