"""Does the learning matter? The actor–critic–identifier ablation of ``etc-mujoco reproduce``.

In every preset that tracks, the known feed-forward and ζ = 15 do the work and the networks have
nothing left to learn (docs/paper-map.md#learning-ablation). This scenario gives them something:

* **model mismatch**: the controller's nominal inertia is off by +50 % (15.75 kg·m²) or −30 %
  (7.35 kg·m²) against the arm's 10.5 kg·m² — with ``input_gain = "inertia"`` the torque is
  𝓘_nom·u, so the loop gain is wrong by that factor;
* **no known feed-forward** (``feedforward = "none"``): v_i, its derivative and the leader's
  velocity are left to the identifiers (h*_1 = −η_i v_i, docs/paper-map.md#identifier-target);
* **the fault** c_i ξ from 10 s (the paper's T_0), the default disturbance otherwise;
* the networks' inputs **scaled** onto their centres (``rbf_inputs = "scaled"``), else the step-2
  identifier is blind (docs/paper-map.md#rbf-inputs) and the ablation would test nothing.

Base gains: the ``tuned`` preset's (ζ = 15, 𝓗_g = 30, λ = 15, Υ = 3, signed eq. 19, φ_c = 10,
ϱ̄ = 5: the only gains of the project that track this chirp and satisfy the paper's conditions),
with the published learning gains φ_u = 13, δ = σ = 1.5 — nothing was tuned for this scenario.

Variants (same seeds, so the same noise realisation per seed in every variant):

=====================  =========================  ==========================================
variant                ``controller.kind``        ``controller.identifier``
=====================  =========================  ==========================================
full                   optimal                    on
identifier-only        non-optimal (no actor)     on
actor-critic-only      optimal                    off (Ŵ_h stays 0)
no-learning            non-optimal                off
=====================  =========================  ==========================================

**The learning study** adds, in the same two scenarios, variants that change only the learning
(:data:`STUDY_VARIANTS`, docs/paper-map.md#learning-study): eq. (14) with a large δ and a small σ
(its equilibrium ĥ = ‖Q‖²z³/σ, so σ sets ĥ's size), the gradient law δ(φ z − σŴ) on the RBF nodes,
on a linear basis (a constant and the network inputs) and on both, the prediction law with a
learned input gain (the ``learning`` preset's identifier), and slower actor–critic gains. And it
runs the ``learning`` preset itself (:data:`PRESET_SCENARIOS`: the paper scenario with its nominal
inertia ×1.5 and ×0.7 of the arm's) with learning on and off (``kind = "non-optimal"``,
``identifier = false``).

Every variant runs ``seeds`` realisations as one batched MuJoCo model
(:func:`etc_mujoco.montecarlo.simulate_batch`), with ``record.identifier_target`` on so that the
identifiers' ĥ_k can be compared with the true h*_k.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import RunConfig, from_dict, load_preset, to_dict, without_recording
from ..control.trigger.hold import values_per_event
from ..errors import ParameterConditionWarning
from ..runtime.executor import Executor, LocalExecutor

#: The true inertia of the paper's arm [kg·m²] (models/arm.xml).
ARM_INERTIA = 10.5

#: (scenario name, nominal inertia / true inertia).
SCENARIOS: tuple[tuple[str, float], ...] = (("inertia +50 %", 1.5), ("inertia -30 %", 0.7))
#: The ``learning`` preset in the paper scenario, its nominal inertia off by these factors.
PRESET_SCENARIOS: tuple[tuple[str, float], ...] = (
    ("learning preset, inertia x1.5", 1.5),
    ("learning preset, inertia x0.7", 0.7),
)
#: The preset those scenarios run.
LEARNING_PRESET = "learning"


@dataclass(frozen=True)
class AblationVariant:
    """A variant: ``controller.kind``, ``controller.identifier`` and further controller settings."""

    name: str
    kind: str
    identifier: bool
    settings: tuple[tuple[str, Any], ...] = ()


ABLATION_VARIANTS: tuple[AblationVariant, ...] = (
    AblationVariant("full", "optimal", True),
    AblationVariant("identifier-only", "non-optimal", True),
    AblationVariant("actor-critic-only", "optimal", False),
    AblationVariant("no-learning", "non-optimal", False),
)

#: The learning study: the same scenario, only the learning changed (docs/paper-map.md#learning-study).
STUDY_VARIANTS: tuple[AblationVariant, ...] = (
    AblationVariant("eq14 delta=100 sigma=0.001", "optimal", True, (("delta", 100.0), ("sigma", 0.001))),
    AblationVariant(
        "gradient rbf", "optimal", True, (("identifier_law", "gradient"), ("delta", 100.0), ("sigma", 0.001))
    ),
    AblationVariant(
        "gradient linear",
        "optimal",
        True,
        (("identifier_law", "gradient"), ("identifier_basis", "linear"), ("delta", 100.0), ("sigma", 0.001)),
    ),
    AblationVariant(
        "gradient rbf+linear",
        "optimal",
        True,
        (("identifier_law", "gradient"), ("identifier_basis", "rbf+linear"), ("delta", 100.0), ("sigma", 0.001)),
    ),
    AblationVariant(
        "prediction bias+gain",
        "optimal",
        True,
        (
            ("identifier_law", "prediction"),
            ("identifier_basis", "bias"),
            ("identifier_steps", "last"),
            ("identifier_gain", True),
            ("delta", 30.0),
            ("sigma", 0.0),
        ),
    ),
    AblationVariant("slow actor-critic", "optimal", True, (("phi_u", 1.3), ("phi_c", 1.0))),
)

#: The ``learning`` preset on and with its learning switched off.
PRESET_VARIANTS: tuple[AblationVariant, ...] = (
    AblationVariant("learning", "optimal", True),
    AblationVariant("learning off", "non-optimal", False),
)

#: Default realisations per variant and scenario.
DEFAULT_SEEDS = 20


def available(cfg: RunConfig) -> str:
    """'' when the scene is the paper's arm with its f and fault (the scenario is defined for it), else why not."""
    from ..plant.scene import is_paper_arm, model_file

    try:
        paths = [model_file(m) for m in cfg.scene.follower_models()]
    except Exception as exc:  # noqa: BLE001 - reported in the report, never fatal
        return f"the scene cannot be resolved: {exc}"
    if cfg.disturbance.paper_terms == "off" or not all(is_paper_arm(p) for p in paths):
        return "the ablation scenario is defined for the paper's arm (models/arm.xml) with its f and fault"
    return ""


def scenario_config(
    base: RunConfig, inertia_ratio: float, variant: AblationVariant, preset: str = "tuned"
) -> RunConfig:
    """``base``'s sim, scene, graph, leader and disturbance with ``preset``'s controller and the scenario's
    changes: for ``tuned`` (the ablation) no feed-forward and scaled inputs; for every preset the
    nominal inertia ×``inertia_ratio`` of its own, the variant's switches and settings, the fault on."""
    data = to_dict(base)
    data["controller"] = load_preset(preset)
    cfg = without_recording(from_dict(data))
    changes: dict[str, Any] = {}
    if preset == "tuned":
        changes = {"controller.feedforward": "none", "controller.rbf_inputs": "scaled"}
    nominal = cfg.controller.nominal_inertia
    inertia = ARM_INERTIA if isinstance(nominal, str) else float(nominal)
    changes |= {
        "controller.nominal_inertia": inertia * inertia_ratio,
        "controller.kind": variant.kind,
        "controller.identifier": variant.identifier,
        "record.identifier_target": True,
        "disturbance.fault": True,
    }
    changes |= {f"controller.{k}": v for k, v in variant.settings}
    return cfg.with_overrides(changes)


def _rms(x: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """RMS over the selected rows (time), per remaining index; NaN when nothing is selected."""
    return np.sqrt(np.mean(x[sel] ** 2, axis=0)) if sel.any() else np.full(x.shape[1:], np.nan)


def _explained(h_true: np.ndarray, h_hat: np.ndarray) -> np.ndarray:
    """1 − var(h* − ĥ)/var(h*) over the rows (time), ``(seeds, N)``; NaN where h* does not vary."""
    v = np.var(h_true, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(v > 0, 1.0 - np.var(h_true - h_hat, axis=0) / np.where(v > 0, v, 1.0), np.nan)


def _job(job: tuple[RunConfig, int, float]) -> dict[str, Any]:
    """Worker: one variant × scenario, all seeds in one batched model; per replica × follower numbers."""
    from ..montecarlo import simulate_batch

    cfg, seeds, fault_t0 = job
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        res = simulate_batch(cfg, list(range(seeds)))
    if res.status == "interrupted":
        raise KeyboardInterrupt
    tr = res.trajectory
    n, k = cfg.scene.n_followers, tr.length
    per = lambda a: a[:k].reshape(k, seeds, n)  # noqa: E731 - (time, seed, follower)
    e, t = per(tr.error(cfg.metrics.error)), tr.t[:k]
    after, fault = t >= cfg.metrics.settle_after, t >= fault_t0
    w = tr.weights
    h_err = {f"step_{j}": _rms(per(w[f"h_hat_{j}"]) - per(w[f"h_true_{j}"]), after) for j in (1, 2)}
    h_true = {f"step_{j}": _rms(per(w[f"h_true_{j}"]), after) for j in (1, 2)}
    h_expl = {f"step_{j}": _explained(per(w[f"h_true_{j}"])[after], per(w[f"h_hat_{j}"])[after]) for j in (1, 2)}
    events = tr.triggered[:k].sum(axis=0).reshape(seeds, n)
    first = {name: w[name][:k, :n].copy() for name in ("h_true_1", "h_hat_1", "h_true_2", "h_hat_2")}  # seed 0
    return {
        "status": res.status,
        "rms_error_after": _rms(e, after),
        "rms_error_after_fault": _rms(e, fault),
        "events": events,
        "values_sent": events * values_per_event(cfg.controller.hold),
        "peak_torque": np.abs(per(tr.torque)).max(axis=0),
        "h_error": h_err,
        "h_true": h_true,
        "h_explained": h_expl,
        "periods": k,
        "t": t.copy(),
        "first_seed": first,
    }


def _jobs(
    base: RunConfig,
    seeds: int,
    study: bool,
    only: tuple[str, ...] | None = None,
    scenarios: tuple[str, ...] | None = None,
) -> tuple[list[tuple[RunConfig, int, float]], list[tuple[str, str]]]:
    """(job, (variant, scenario)) of every run: the ablation, then (``study``) the learning study and the
    preset; ``only``/``scenarios``: just these variants (and the references they are paired with) and
    scenarios."""
    fault_t0 = float(min(base.per_follower("disturbance", "fault_t0")))
    plan = [(SCENARIOS, ABLATION_VARIANTS + (STUDY_VARIANTS if study else ()), "tuned")]
    if study:
        plan.append((PRESET_SCENARIOS, PRESET_VARIANTS, LEARNING_PRESET))
    jobs, keys = [], []
    for scens, variants, preset in plan:
        for scen, ratio in scens:
            if scenarios is not None and scen not in scenarios:
                continue
            for v in variants:
                if only is not None and v.name not in only + ("no-learning", "learning off"):
                    continue
                jobs.append((scenario_config(base, ratio, v, preset), seeds, fault_t0))
                keys.append((v.name, scen))
    return jobs, keys


def _entry(name: str, scen: str, r: dict[str, Any], ref: np.ndarray, seeds: int) -> dict[str, Any]:
    """One results.json entry: per-follower means over the seeds (and quantiles, the paired Δ)."""
    d = r["rms_error_after"] - ref  # (seeds, N), paired by seed
    se = d.std(axis=0, ddof=1) / np.sqrt(seeds) if seeds > 1 else np.zeros(d.shape[1])

    def q(a: np.ndarray, p: float) -> list[float]:
        return np.quantile(a, p, axis=0).tolist()

    def nanmean(a: np.ndarray) -> list[float | None]:
        return [None if np.all(np.isnan(c)) else float(np.nanmean(c)) for c in a.T]

    k = r["periods"]
    with np.errstate(invalid="ignore", divide="ignore"):  # h*_1 ≡ 0 under the known feed-forward: NaN (JSON null)
        h_rel = {s: (r["h_error"][s] / r["h_true"][s]).mean(axis=0).tolist() for s in r["h_error"]}
    return {
        "variant": name,
        "scenario": scen,
        "seeds": seeds,
        "status": r["status"],
        "rms_error_after": r["rms_error_after"].mean(axis=0).tolist(),
        "rms_error_after_q05": q(r["rms_error_after"], 0.05),
        "rms_error_after_q95": q(r["rms_error_after"], 0.95),
        "rms_error_after_fault": r["rms_error_after_fault"].mean(axis=0).tolist(),
        "events": r["events"].mean(axis=0).tolist(),
        "rate": ((k - r["events"]) / k).mean(axis=0).tolist(),
        "values_sent": r["values_sent"].mean(axis=0).tolist(),
        "value_rate": ((k - r["values_sent"]) / k).mean(axis=0).tolist(),
        "value_rate_q05": q((k - r["values_sent"]) / k, 0.05),
        "peak_torque": r["peak_torque"].max(axis=0).tolist(),
        "identifier_error": h_rel,
        "h_explained": {s: nanmean(v) for s, v in r["h_explained"].items()},
        "diff_vs_no_learning": {"mean": d.mean(axis=0).tolist(), "sem": se.tolist()},
    }


def run_ablation(
    base: RunConfig,
    *,
    seeds: int = DEFAULT_SEEDS,
    executor: Executor | None = None,
    progress: bool = False,
    study: bool = True,
    only: tuple[str, ...] | None = None,
    scenarios: tuple[str, ...] | None = None,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every variant × scenario over ``seeds`` realisations; one entry each (per-follower lists), and
    the first seed's ĥ_k and h*_k series of every ``full`` run (``{scenario: {"t", "h_true_1", ...}}``).

    Entry keys: ``variant``, ``scenario``, ``seeds``, ``rms_error_after`` (mean over seeds of RMS e
    after ``metrics.settle_after``), ``rms_error_after_fault`` (after T_0), ``events``, ``rate``,
    ``values_sent`` and ``value_rate`` (1 − values sent / periods), ``peak_torque`` (largest |torque|
    over the seeds), their ``*_q05``/``*_q95`` over seeds, ``identifier_error`` (RMS ĥ_k − h*_k after
    the transient over RMS h*_k, mean over seeds, per step), ``h_explained`` (1 − var(h*_k − ĥ_k)/var(h*_k)
    after the transient, mean over seeds; ``None`` where h*_k is 0), ``diff_vs_no_learning`` (paired
    over seeds: mean and standard error of this variant's RMS e after the transient minus the
    scenario's no-learning run's: ``no-learning``, or ``learning off`` for the preset).
    ``study = False`` runs only the four ablation variants; ``only`` names the variants to run (each
    scenario's reference always runs), ``scenarios`` the scenarios.
    """
    jobs, keys = _jobs(base, seeds, study, only, scenarios)
    ex = executor if executor is not None else LocalExecutor(1)
    results = ex.map(_job, jobs, "ablation", progress=progress)
    raw = dict(zip(keys, results))
    entries = []
    for (name, scen), r in raw.items():
        ref = raw[("no-learning", scen)] if ("no-learning", scen) in raw else raw[("learning off", scen)]
        entries.append(_entry(name, scen, r, ref["rms_error_after"], seeds))
    series = {scen: {"t": r["t"], **r["first_seed"]} for (name, scen), r in raw.items() if name == "full"}
    return entries, series


def _pair(entries: list[dict[str, Any]], scen: str, name: str) -> dict[str, Any] | None:
    return next((e for e in entries if e["scenario"] == scen and e["variant"] == name), None)


def verdict(entries: list[dict[str, Any]], unit: str) -> str:
    """One sentence per ablation scenario: does ``full`` (the paper's law and gains) beat no-learning, by how much?"""
    out = []
    for scen in dict.fromkeys(e["scenario"] for e in entries if _pair(entries, e["scenario"], "no-learning")):
        full, none = _pair(entries, scen, "full"), _pair(entries, scen, "no-learning")
        assert full is not None and none is not None
        d, se = np.asarray(full["diff_vs_no_learning"]["mean"]), np.asarray(full["diff_vs_no_learning"]["sem"])
        if not np.all(np.isfinite(d)):
            out.append(f"{scen}: no period after the transient (the run is too short to tell).")
            continue
        rel = d / np.asarray(none["rms_error_after"])
        significant = (d < 0) & (np.abs(d) > 2 * se)  # better than no-learning beyond 2 standard errors
        if np.all(significant) and np.all(rel < -0.05):
            word = "helps"
        elif np.any(significant):
            word = (
                f"helps measurably but negligibly (at most {100 * float(np.max(-rel)):.1f} % smaller RMS error; "
                f"beyond 2 s.e. for {int(significant.sum())} of {len(d)} followers)"
            )
        else:
            word = "does not measurably help"
        out.append(
            f"{scen}: the paper's learning (`full`) {word} — full minus no-learning RMS e after the transient "
            + ", ".join(
                f"F{i + 1} {x:+.4f} ± {s:.4f} {unit} ({100 * r:+.1f} %)" for i, (x, s, r) in enumerate(zip(d, se, rel))
            )
            + f" (mean ± s.e. over {full['seeds']} paired seeds); the identifiers' ĥ_2 misses h*_2 by "
            + ", ".join(f"{100 * x:.1f} %" for x in full["identifier_error"]["step_2"])
            + " (RMS, relative)."
        )
    return " ".join(out)


def _gain(e: dict[str, Any], none: dict[str, Any]) -> tuple[np.ndarray, bool]:
    """(relative RMS change against no learning per follower, better beyond 2 s.e. on every follower)."""
    d, se = (np.asarray(e["diff_vs_no_learning"][k], float) for k in ("mean", "sem"))
    return d / np.asarray(none["rms_error_after"], float), bool(np.all((d < 0) & (-d > 2 * se)))


def answer(entries: list[dict[str, Any]]) -> str:
    """The one-sentence answer to "Does the learning matter?", from the entries' own numbers: the
    best variant of each ablation scenario against no learning, and ``full`` (the paper's law) beside it."""
    parts, best_any = [], 0.0
    for scen in dict.fromkeys(e["scenario"] for e in entries if _pair(entries, e["scenario"], "no-learning")):
        none = _pair(entries, scen, "no-learning")
        full = _pair(entries, scen, "full")
        assert none is not None and full is not None
        cands = [e for e in entries if e["scenario"] == scen and e["variant"] != "no-learning"]
        if not all(np.all(np.isfinite(np.asarray(e["rms_error_after"], float))) for e in cands):  # null in JSON
            return "The runs are too short to tell (no period after the transient)."
        best = min(cands, key=lambda e: float(np.max(e["rms_error_after"])))
        rel, sig = _gain(best, none)
        rel_full, _ = _gain(full, none)
        h2 = [x for x in best["h_explained"]["step_2"] if x is not None]
        best_any = max(best_any, float(-rel.max()) if sig else 0.0)  # the least gain over the followers
        span = lambda a: f"{100 * float(np.min(a)):+.1f} to {100 * float(np.max(a)):+.1f} %"  # noqa: E731
        parts.append(
            f"{scen}: `{best['variant']}` changes the RMS error by {span(rel)}"
            + ("" if sig else " (not beyond 2 s.e. on every follower)")
            + (f" and explains {100 * min(h2):.0f} to {100 * max(h2):.0f} % of h*_2" if h2 else "")
            + f", the paper's law (`full`) by {span(rel_full)}"
        )
    if best_any > 0.05:  # some variant is > 5 % better on every follower, beyond 2 s.e.
        word = "Yes, with a law and basis that can learn the unknown"
    elif best_any > 0:
        word = "Barely: no variant is 5 % better on every follower"
    else:
        word = "No, not measurably"
    out = f"{word} — " + "; ".join(parts) + " (RMS e after the transient against no learning, paired seeds)."
    return out + _preset_sentence(entries)


def _preset_sentence(entries: list[dict[str, Any]]) -> str:
    """' The `learning` preset: …' — its worst follower with the learning off against on, per scenario."""
    parts = []
    for scen, _ in PRESET_SCENARIOS:
        on, off = _pair(entries, scen, "learning"), _pair(entries, scen, "learning off")
        if on is None or off is None:
            continue
        worst_on, worst_off = (float(np.max(np.asarray(e["rms_error_after"], float))) for e in (on, off))
        if np.isfinite(worst_on) and np.isfinite(worst_off) and worst_on > 0:
            parts.append(f"{scen.split(', ')[-1]}: {worst_off / worst_on:.1f}× ({worst_off:.4f} vs {worst_on:.4f} rad)")
    if not parts:
        return ""
    return " With the learning off, the `learning` preset's worst follower is worse by " + "; ".join(parts) + "."


def markdown(
    entries: list[dict[str, Any]], unit: str, fault_t0: float, settle_after: float, md_table: Any, fmt: Any
) -> str:
    """The report section's (and docs/reproduction.md's) table: one row per variant × scenario."""
    rows = []
    for e in entries:
        h2 = e["h_explained"]["step_2"]
        rows.append(
            (
                e["scenario"],
                e["variant"],
                " / ".join(fmt(x, 4) for x in e["rms_error_after"]),
                " / ".join(fmt(x, 4) for x in e["rms_error_after_q95"]),
                " / ".join(fmt(x, 4) for x in e["rms_error_after_fault"]),
                " / ".join(f"{x:.1f}" for x in e["values_sent"]),
                " / ".join(f"{100 * x:.1f} %" for x in e["value_rate"]),
                " / ".join(f"{x:.0f}" for x in e["peak_torque"]),
                " / ".join(f"{x:+.4f}" for x in e["diff_vs_no_learning"]["mean"]),
                " / ".join("–" if x is None else f"{100 * x:.0f} %" for x in h2),
            )
        )
    return md_table(
        (
            "scenario",
            "variant",
            f"RMS e after {settle_after:g} s [{unit}]",
            f"95 % RMS e [{unit}]",
            f"RMS e after the fault (t ≥ {fault_t0:g} s) [{unit}]",
            "values sent",
            "value savings",
            "peak torque [N·m]",
            f"Δ RMS vs no learning [{unit}]",
            "h*_2 explained",
        ),
        rows,
    )


__all__ = [
    "ABLATION_VARIANTS",
    "DEFAULT_SEEDS",
    "PRESET_SCENARIOS",
    "PRESET_VARIANTS",
    "SCENARIOS",
    "STUDY_VARIANTS",
    "answer",
    "available",
    "markdown",
    "run_ablation",
    "scenario_config",
    "verdict",
]
