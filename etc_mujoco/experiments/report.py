"""``report.md``: every table and figure of a reproduction, each claim with measured value and verdict."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..config import RunConfig
from .analysis import table_one
from .claims import CRITERIA, PAPER_KU_AVERAGE, PAPER_MEAN_RATE
from .formatting import fmt, pct, secs
from .variants import VARIANTS
from .verdicts import verdicts

#: Config fields that are interpretation choices (PAPER_NOTES "what the paper leaves open").
INTERPRETATION_FIELDS = (
    ("controller", "input_gain"), ("controller", "nominal_inertia"), ("controller", "switch"),
    ("controller", "dynamic_law"), ("controller", "feedforward"), ("controller", "lowpass_omega"),
    ("controller", "rbf_nodes"), ("controller", "rbf_width"), ("controller", "rbf_span"),
    ("controller", "w_actor0"), ("controller", "w_critic0"), ("controller", "w_identifier0"),
    ("controller", "zeta"), ("controller", "phi_c"), ("controller", "rho_bar"), ("controller", "H_g"),
    ("controller", "lam"), ("controller", "upsilon"),
    ("disturbance", "f_mode"), ("disturbance", "noise"), ("disturbance", "wiener_intensity"),
    ("disturbance", "fault"), ("scene", "theta_dot0"), ("metrics", "error"), ("metrics", "band"),
    ("metrics", "settle_after"), ("sim", "physics_dt"),
)



def _md_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    cell = lambda c: str(c).replace("|", "\\|")  # noqa: E731 - a literal | would split the cell
    lines = ["| " + " | ".join(map(cell, headers)) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)



def _table_one_md(fam: dict[str, Any]) -> str:
    rows = [(f"Follower {r['follower']}", r["static"], r["dynamic"], r["hybrid"], r["continuous"], pct(r["rate"]),
             "/".join(str(r[k]) if r[k] is not None else "–" for k in ("paper_static", "paper_dynamic", "paper_hybrid")),
             pct(r["paper_rate"]) if r["paper_rate"] is not None else "–",
             f"{100 * (r['rate'] - r['paper_rate']):+.2f} pp" if r["paper_rate"] is not None else "–")
            for r in table_one(fam)]
    return _md_table(("No.", "Static", "Dynamic", "Hybrid", "Continuous", "Rate", "paper S/D/H", "paper rate",
                      "ours − paper"), rows)


def _interpretation_md(families: dict[str, dict], configs: dict[str, RunConfig]) -> str:
    names = list(configs)
    rows = []
    for section, key in INTERPRETATION_FIELDS:
        vals = [getattr(getattr(configs[p], section), key) for p in names]
        vals = [("[" + ", ".join(f"{x:g}" for x in v) + "]") if isinstance(v, tuple) else v for v in vals]
        rows.append((f"`{section}.{key}`", *(f"`{v}`" for v in vals)))
    return _md_table(("setting", *names), rows)


def write_report(out_dir: Path, families: dict[str, dict], configs: dict[str, RunConfig], figures: dict[str, dict],
                 command: str, versions: dict[str, str], tradeoff_png: Path | None) -> Path:
    """``report.md``: every table and figure, each claim with measured value and verdict."""
    first = next(iter(configs.values()))
    seed = first.sim.seed
    rel = lambda p: os.path.relpath(p, out_dir)  # noqa: E731
    L: list[str] = []
    L.append("# Reproduction of the paper's Section IV on MuJoCo arms\n")
    L.append(f"Seed **{seed}**, duration {first.sim.duration:g} s, control period {first.sim.control_dt:g} s "
             f"({first.sim.n_steps} periods = the \"continuous counts\"), presets: {', '.join(configs)}.\n")
    L.append("Regenerate with:\n\n```bash\n" + command + "\n```\n")
    L.append("The same seed, initial state, stochastic disturbances and faults are used for every run "
             "(one Generator from the seed, identical draws per run). Errors e_i are "
             f"`metrics.error = {first.metrics.error!r}` (y: e = y_i − y_r). The tracking band for "
             f"'enter and stay' is ±{first.metrics.band:g} rad (`metrics.band`, the default). K terms: "
             f"α, β, γ = {first.metrics.alpha:g}, {first.metrics.beta:g}, {first.metrics.gamma:g}.\n")

    L.append("## Verdicts at a glance\n")
    vrows = []
    for p, fam in families.items():
        for v in verdicts(fam, configs[p].metrics.band):
            vrows.append((p, v["claim"], v["measured"], f"**{v['verdict']}**"))
    L.append(_md_table(("preset", "paper's claim", "ours (measured)", "verdict"), vrows) + "\n")
    L.append("Verdict rules (`CRITERIA` in etc_mujoco/experiments/claims.py; the same for every preset):\n")
    L += [f"- *{k}*: {v}" for k, v in CRITERIA.items()]
    L.append("")

    L.append("## Table I: triggering counts (method = optimal + hybrid ETC)\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        L.append(_table_one_md(fam) + "\n")
        cont = fam["variants"].get("continuous")
        if cont:
            L.append("The continuous benchmark run updated " + ", ".join(str(r["hybrid"]) for r in cont["followers"])
                     + " times (one per period).\n")

    L.append("## K_u: benchmark-normalised index (against the continuous run of the same preset)\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        rows = []
        for name, v in fam["variants"].items():
            if "K" not in v:
                continue
            for i, r in enumerate(v["followers"]):
                rows.append((name, f"F{r['follower']}", fmt(v["K"]["K_trigger"][i]), fmt(v["K"]["K_track"][i]),
                             fmt(v["K"]["K_control"][i]), f"**{fmt(v['K']['K_u'][i])}**",
                             fmt(v["K_u_late_mean"][i]), pct(v["K_u_band_fraction"][i], 0)))
            km = v["K_mean"]
            rows.append((name, "average", fmt(km["K_trigger"]), fmt(km["K_track"]), fmt(km["K_control"]),
                         f"**{fmt(km['K_u'])}**", fmt(v["K_u_late_mean_average"]),
                         pct(v["K_u_band_fraction_average"], 0)))
        L.append(_md_table(("variant", "follower", "K_trigger", "K_track", "K_control", "K_u (t = T)",
                            "mean K_u(t), t ≥ 5 s", "time in [0.9, 1.1], t ≥ 5 s"), rows) + "\n")
        L.append("For the `non-optimal` variant the benchmark is still the *optimal* continuous run, so its "
                 "K_track also carries the optimal-vs-non-optimal difference.\n")

    L.append("## Tracking (enter-and-stay band, RMS / max error), optimal vs non-optimal and ablations\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        rows = []
        for name, v in fam["variants"].items():
            for r in v["followers"]:
                rows.append((name, f"F{r['follower']}", secs(r["settling_time"]).removesuffix(" s"),
                             pct(r["in_band_after"], 0),
                             fmt(r["rms_after_settling"]),
                             fmt(r["max_after_settling"]), fmt(r["rms_transient"]), fmt(r["rms_error_after"]),
                             fmt(r["max_error_after"]), fmt(r["max_abs_torque"], 1)))
        L.append(_md_table(("variant", "follower", f"t in ±{configs[p].metrics.band:g} rad [s]",
                            "time in band after 2 s", "RMS e after it",
                            "max |e| after it", "RMS e, 0–2 s", "RMS e after 2 s", "max |e| after 2 s",
                            "max |torque| [N·m]"), rows) + "\n")

    L.append("## Inter-event times and ETC savings\n")
    for p, fam in families.items():
        L.append(f"### preset `{p}`\n")
        rows = []
        for name, v in fam["variants"].items():
            for r in v["followers"]:
                rows.append((name, f"F{r['follower']}", r["static"], r["dynamic"], r["hybrid"], pct(r["rate"]),
                             fmt(r["inter_event_min"]), fmt(r["inter_event_median"]), fmt(r["inter_event_mean"])))
        L.append(_md_table(("variant", "follower", "static", "dynamic", "events", "savings (rate)",
                            "min Δt [s]", "median Δt [s]", "mean Δt [s]"), rows) + "\n")
        L.append("A minimum inter-event time of one control period (0.01 s) is the smallest the sampled "
                 "implementation can show; it is not evidence of Zeno behaviour either way.\n")

    L.append("## Experiment set summary\n")
    rows = []
    for p, fam in families.items():
        for name, v in fam["variants"].items():
            km = v.get("K_mean", {})
            rows.append((p, name, next(x.label for x in VARIANTS if x.name == name), v["status"],
                         pct(float(np.mean([r["rate"] for r in v["followers"]]))),
                         fmt(float(np.mean([r["rms_error_after"] for r in v["followers"]]))),
                         fmt(km.get("K_u")), f"`{rel(v['run_dir'])}`" if v["run_dir"] else "–"))
    L.append(_md_table(("preset", "variant", "what", "status", "mean savings", "mean RMS e after 2 s [rad]",
                        "mean K_u (t = T)", "run directory"), rows) + "\n")

    L.append("## Figures\n")
    captions = {
        "fig2": "Fig. 2 — tracking of the leader by the three followers (method)",
        "fig3": "Fig. 3 — actor, critic, identifier weight norms and the actor–critic gap (method)",
        "fig4": "Fig. 4 — control signals under the hybrid ETC (method)",
        "fig5": "Fig. 5 — inter-event intervals per follower, static and dynamic regimes (method)",
        "fig5b": "Inter-event time histogram (method)",
        "fig6": "Fig. 6 — K_u(t) per follower and averaged, with the 0.9–1.1 band",
        "fig7": "Fig. 7 — tracking: optimal vs non-optimal",
        "fig8": "Fig. 8 — tracking errors: optimal vs non-optimal",
    }
    for p, figs in figures.items():
        L.append(f"### preset `{p}`\n")
        for key, path in figs.items():
            L.append(f"**{captions.get(key, key)}**\n\n![{key} {p}]({rel(path)})\n")
    if tradeoff_png is not None:
        L.append("### Trade-off across the experiment set and presets\n")
        L.append(f"![trade-off]({rel(tradeoff_png)})\n")

    L.append("## Interpretation choices in force\n")
    L.append("Everything the paper leaves open (PAPER_NOTES) and the values each preset runs with:\n")
    L.append(_interpretation_md(families, configs) + "\n")
    for p, fam in families.items():
        w = fam["variants"]["method"].get("warnings", [])
        if w:
            L.append(f"Warnings of preset `{p}`:\n")
            L += [f"- {x}" for x in w]
            L.append("")

    L.append("## Notes on the paper\n")
    L.append("- The published parameters break the paper's own conditions: φ_c = 15 > φ_u = 13 (needs "
             "φ_u > φ_c > φ_u/2) and ϱ̄ = 3 < λ*/(1 − ϱ) ≈ 4.44. The `paper` preset runs them as published "
             "(warnings above).")
    ku_needed = (PAPER_KU_AVERAGE - 0.3 * PAPER_MEAN_RATE)
    L.append(f"- Table I's mean saving is {100 * PAPER_MEAN_RATE:.2f} %, i.e. K_trigger ≈ {PAPER_MEAN_RATE:.3f}. "
             f"With K_track = K_control = 1 (ETC as good as continuous), K_u = 0.3·{PAPER_MEAN_RATE:.3f} + 0.7 = "
             f"{0.3 * PAPER_MEAN_RATE + 0.7:.3f}, not 1.05; an average of 1.05 needs 0.6 K_track + 0.1 K_control "
             f"≈ {ku_needed:.3f}, e.g. K_track = K_control ≈ {ku_needed / 0.7:.2f} — ETC ~{100 * (ku_needed / 0.7 - 1):.0f} % "
             "*worse* than continuous in ∫e² and ∫u². The text also says K_trigger 'converges close to 1', "
             "which Table I's rates (≈ 0.8) contradict.")
    L.append("- 'K_u ≈ 1 means good' mixes a quantity that is better when high (K_trigger) with two that "
             "are better when low (K_track, K_control): an ETC that saves nothing but tracks 50 % better "
             "(K = 0, 0.5, 0.5) scores 0.35, one that saves everything and tracks 2× worse (1, 2, 1) scores 1.6.")
    L.append("- The actor and critic laws (eqs. 12–13) contain no error term, so their decay is open-loop "
             "(a linear ODE in the weights driven only by ‖Q_J‖²), and zero initial weights stay zero: the "
             "paper's decaying-weights figure implies non-zero initial weights it does not state.")
    L.append("- The chirp leader needs up to ~190 rad/s² (≈ 2,000 N·m on a 10.5 kg·m² arm) by 15 s; with the "
             "published ζ = 1.2 on torque any reading tracks poorly (PAPER_NOTES feasibility).\n")

    L.append("## Versions\n")
    L.append(_md_table(("package", "version"), sorted(versions.items())) + "\n")
    path = out_dir / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path
