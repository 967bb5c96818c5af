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

Every variant runs ``seeds`` realisations as one batched MuJoCo model
(:func:`etc_mujoco.montecarlo.simulate_batch`), with ``record.identifier_target`` on so that the
identifiers' ĥ_k can be compared with the true h*_k.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import RunConfig, from_dict, load_preset, to_dict
from ..errors import ParameterConditionWarning
from ..runtime.executor import Executor, LocalExecutor

#: The true inertia of the paper's arm [kg·m²] (models/arm.xml).
ARM_INERTIA = 10.5

#: (scenario name, nominal inertia / true inertia).
SCENARIOS: tuple[tuple[str, float], ...] = (("inertia +50 %", 1.5), ("inertia -30 %", 0.7))


@dataclass(frozen=True)
class AblationVariant:
    name: str
    kind: str
    identifier: bool


ABLATION_VARIANTS: tuple[AblationVariant, ...] = (
    AblationVariant("full", "optimal", True),
    AblationVariant("identifier-only", "non-optimal", True),
    AblationVariant("actor-critic-only", "optimal", False),
    AblationVariant("no-learning", "non-optimal", False),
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


def scenario_config(base: RunConfig, inertia_ratio: float, variant: AblationVariant) -> RunConfig:
    """``base``'s sim, scene, graph, leader and disturbance with the ``tuned`` controller and the scenario's changes."""
    data = to_dict(base)
    data["controller"] = load_preset("tuned")
    data["record"] = {**data["record"], "mcap": False, "rerun": False}
    cfg = from_dict(data)
    return cfg.with_overrides(
        {
            "controller.feedforward": "none",
            "controller.nominal_inertia": ARM_INERTIA * inertia_ratio,
            "controller.rbf_inputs": "scaled",
            "controller.kind": variant.kind,
            "controller.identifier": variant.identifier,
            "record.identifier_target": True,
            "disturbance.fault": True,
        }
    )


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
    e = tr.error(cfg.metrics.error).reshape(k, seeds, n)
    t = tr.t

    def rms(x: np.ndarray, sel: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(x[sel] ** 2, axis=0)) if sel.any() else np.full(x.shape[1:], np.nan)

    after, fault = t >= cfg.metrics.settle_after, t >= fault_t0
    w = tr.weights
    h_err = {f"step_{j}": rms((w[f"h_hat_{j}"] - w[f"h_true_{j}"]).reshape(k, seeds, n), after) for j in (1, 2)}
    h_true = {f"step_{j}": rms(w[f"h_true_{j}"].reshape(k, seeds, n), after) for j in (1, 2)}
    events = tr.triggered.sum(axis=0).reshape(seeds, n)
    first = {name: w[name][:, :n].copy() for name in ("h_true_1", "h_hat_1", "h_true_2", "h_hat_2")}  # seed 0
    return {
        "status": res.status,
        "rms_error_after": rms(e, after),
        "rms_error_after_fault": rms(e, fault),
        "events": events,
        "rate": (k - events) / k,
        "h_error": h_err,
        "h_true": h_true,
        "periods": k,
        "t": t.copy(),
        "first_seed": first,
    }


def run_ablation(
    base: RunConfig, *, seeds: int = DEFAULT_SEEDS, executor: Executor | None = None, progress: bool = False
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every variant × scenario over ``seeds`` realisations; one entry each (per-follower lists), and
    the first seed's ĥ_k and h*_k series of every ``full`` run (``{scenario: {"t", "h_true_1", ...}}``).

    Entry keys: ``variant``, ``scenario``, ``seeds``, ``rms_error_after`` (mean over seeds of RMS e
    after ``metrics.settle_after``), ``rms_error_after_fault`` (after T_0), ``events``, ``rate``,
    their ``*_q05``/``*_q95`` over seeds, ``identifier_error`` (RMS ĥ_k − h*_k after the transient
    over RMS h*_k, mean over seeds, per step), ``diff_vs_no_learning`` (paired over seeds: mean and
    standard error of this variant's RMS e after the transient minus no-learning's).
    """
    fault_t0 = float(min(base.per_follower("disturbance", "fault_t0")))
    jobs, keys = [], []
    for scen, ratio in SCENARIOS:
        for v in ABLATION_VARIANTS:
            jobs.append((scenario_config(base, ratio, v), seeds, fault_t0))
            keys.append((v.name, scen))
    ex = executor if executor is not None else LocalExecutor(1)
    results = ex.map(_job, jobs, "ablation", progress=progress)
    raw = dict(zip(keys, results))
    entries = []
    for (name, scen), r in raw.items():
        ref = raw[("no-learning", scen)]["rms_error_after"]
        d = r["rms_error_after"] - ref  # (seeds, N), paired by seed
        se = d.std(axis=0, ddof=1) / np.sqrt(seeds) if seeds > 1 else np.zeros(d.shape[1])

        def q(a: np.ndarray, p: float) -> list[float]:
            return np.quantile(a, p, axis=0).tolist()

        entries.append(
            {
                "variant": name,
                "scenario": scen,
                "seeds": seeds,
                "status": r["status"],
                "rms_error_after": r["rms_error_after"].mean(axis=0).tolist(),
                "rms_error_after_q05": q(r["rms_error_after"], 0.05),
                "rms_error_after_q95": q(r["rms_error_after"], 0.95),
                "rms_error_after_fault": r["rms_error_after_fault"].mean(axis=0).tolist(),
                "events": r["events"].mean(axis=0).tolist(),
                "rate": r["rate"].mean(axis=0).tolist(),
                "identifier_error": {s: (r["h_error"][s] / r["h_true"][s]).mean(axis=0).tolist() for s in r["h_error"]},
                "diff_vs_no_learning": {"mean": d.mean(axis=0).tolist(), "sem": se.tolist()},
            }
        )
    series = {scen: {"t": r["t"], **r["first_seed"]} for (name, scen), r in raw.items() if name == "full"}
    return entries, series


def verdict(entries: list[dict[str, Any]], unit: str) -> str:
    """One sentence per scenario: does the full controller beat no-learning, by how much, outside the noise?"""
    out = []
    for scen in dict.fromkeys(e["scenario"] for e in entries):
        full = next(e for e in entries if e["scenario"] == scen and e["variant"] == "full")
        none = next(e for e in entries if e["scenario"] == scen and e["variant"] == "no-learning")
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
            f"{scen}: learning {word} — full minus no-learning RMS e after the transient "
            + ", ".join(
                f"F{i + 1} {x:+.4f} ± {s:.4f} {unit} ({100 * r:+.1f} %)" for i, (x, s, r) in enumerate(zip(d, se, rel))
            )
            + f" (mean ± s.e. over {full['seeds']} paired seeds); the identifiers' ĥ_2 misses h*_2 by "
            + ", ".join(f"{100 * x:.1f} %" for x in full["identifier_error"]["step_2"])
            + " (RMS, relative)."
        )
    return " ".join(out)


def markdown(
    entries: list[dict[str, Any]], unit: str, fault_t0: float, settle_after: float, md_table: Any, fmt: Any
) -> str:
    """The report section's table and verdict."""
    rows = []
    for e in entries:
        rows.append(
            (
                e["scenario"],
                e["variant"],
                " / ".join(fmt(x, 4) for x in e["rms_error_after"]),
                " / ".join(fmt(x, 4) for x in e["rms_error_after_fault"]),
                " / ".join(f"{x:.1f}" for x in e["events"]),
                " / ".join(f"{100 * x:.1f} %" for x in e["rate"]),
                " / ".join(f"{x:+.4f}" for x in e["diff_vs_no_learning"]["mean"]),
                " / ".join(f"{100 * x:.1f} %" for x in e["identifier_error"]["step_2"]),
            )
        )
    table = md_table(
        (
            "scenario",
            "variant",
            f"RMS e after {settle_after:g} s [{unit}]",
            f"RMS e after the fault (t ≥ {fault_t0:g} s) [{unit}]",
            "events",
            "savings (rate)",
            f"Δ RMS vs no-learning [{unit}]",
            "‖ĥ_2 − h*_2‖ / ‖h*_2‖",
        ),
        rows,
    )
    return table


__all__ = [
    "ABLATION_VARIANTS",
    "DEFAULT_SEEDS",
    "SCENARIOS",
    "available",
    "markdown",
    "run_ablation",
    "scenario_config",
    "verdict",
]
