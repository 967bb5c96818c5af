"""``etc-mujoco tune``: a multi-objective Optuna search over the trigger/hold variants and their constants.

One study per variant (trigger × hold: ``hybrid``, ``dynamic``, ``self`` × ``zero``, ``first-order``,
docs/paper-map.md#variants), all in one SQLite file ``<out>/study.db``, so an interrupted search
resumes where it stopped. Every trial is one in-memory 15-s run (no recordings) of the base preset
with the trial's constants, on seeds ``seed … seed + eval_seeds − 1``.

Objectives (``--objectives``):

* ``worst`` (default): maximise the worst follower's value-savings margin over the paper's Table I,
  min_i (S_i − S_i^paper) [percentage points], and minimise the worst follower's RMS tracking
  error after the transient, max_i RMS_i [rad] — dominating Table I means both bounds at once.
* ``per-follower``: maximise each follower's value savings S_i, minimise max_i RMS_i (N + 1 objectives).

S_i is the *value* savings 1 − values sent / periods (an event of a first-order hold sends two
values; the paper's one), the paper's basis of comparison; each trial also records the event
savings 1 − events / periods (``savings``). With several evaluation seeds, S_i is the mean over
seeds and RMS_i the largest.

Constraints: the paper's own conditions (:func:`~etc_mujoco.control.conditions.check_conditions`:
φ_u > 1/2, φ_u > φ_c > φ_u/2, 0 < ϱ < 1, ϱ̄ > λ*/(1 − ϱ) per follower, positive constants) and,
for the dynamic rule, θ e^{−βh} ≥ h; as margins ≤ 0 when satisfied (Optuna's constrained
domination). A trial that breaks one is recorded without being simulated.

Search space: ζ (both steps), λ and λ* per follower, ϱ, ϱ̄ (sampled as a factor 0.9–4 times
λ*/(1 − ϱ), so the relative condition is a live constraint near its boundary), 𝓗_g, Υ, λ̄, and per
variant β, θ (dynamic) or g, τ_max (self). φ_u, φ_c and the rest come from the base preset.

Reproducibility: the sampler is re-seeded before every batch from (``--seed``, variant, number
of finished trials), and a batch is evaluated in job order (through the executor: local pool or Ray), so the same command gives the same
trials for any ``--workers``; a resumed study continues from its finished trials (trials cut by an
interruption are marked failed and re-asked).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...config import ControllerConfig, RunConfig, without_recording
from ...errors import ConfigError
from ...runtime.executor import Executor, LocalExecutor
from .outputs import front, write_outputs
from .space import (
    ALL_VARIANTS,
    BAD_MARGIN,
    BAD_RMS,
    CONSTRAINT_NAMES,
    HOLD_NAMES,
    OBJECTIVES,
    TRIGGERS,
    constraint_margins,
    suggest,
)


def paper_rates() -> list[float]:
    """Table I's savings per follower [%] (86.53, 81.20, 79.80)."""
    from ..claims import PAPER_TABLE_I

    return [100.0 * r["rate"] for r in PAPER_TABLE_I]


# --------------------------------------------------------------------------------------------
# One trial's runs (in a pool worker)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrialJob:
    """What a worker needs: the resolved configs of one trial (one per evaluation seed)."""

    key: tuple[str, int]
    configs: tuple[RunConfig, ...]


def evaluate(job: TrialJob) -> dict[str, Any]:
    """Run every config of the trial in memory; per-follower savings [%], RMS after [rad], min gap [s]."""
    from ... import sim
    from ...errors import ParameterConditionWarning

    rates, values, rms, gaps, status = [], [], [], [], "ok"
    for cfg in job.configs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ParameterConditionWarning)
            res = sim.simulate(cfg)
        if res.status != "ok":
            status = res.status
            break
        fol = res.summary["followers"]
        rates.append([100.0 * f["rate"] for f in fol])
        values.append([100.0 * f["value_rate"] for f in fol])
        rms.append([f["rms_error_after"] for f in fol])
        gaps.append([f["min_inter_event"] if f["min_inter_event"] is not None else math.inf for f in fol])
    if status != "ok" or not rates:
        return {"key": job.key, "status": status}
    r, v, e = np.asarray(rates), np.asarray(values), np.asarray(rms)
    ok = bool(np.all(np.isfinite(e)))
    return {
        "key": job.key,
        "status": "ok" if ok else "nan",
        "savings": r.mean(axis=0).tolist(),
        "value_savings": v.mean(axis=0).tolist(),
        "rms": e.max(axis=0).tolist(),
        "savings_min": r.min(axis=0).tolist(),
        "value_savings_min": v.min(axis=0).tolist(),
        "min_inter_event": np.min(np.asarray(gaps), axis=0).tolist(),
    }


#: What a trial records per follower (user attributes; ``trials.csv`` columns ``<key>_<i>``).
RESULT_KEYS = ("savings", "value_savings", "rms", "savings_min", "value_savings_min", "min_inter_event")


def objective_values(res: dict[str, Any], objectives: str, paper: list[float]) -> list[float]:
    """The Optuna objective vector of one evaluated (or skipped) trial."""
    n = len(paper)
    if res.get("status") != "ok":
        return [BAD_MARGIN, BAD_RMS] if objectives == "worst" else [0.0] * n + [BAD_RMS]
    s, e = res["value_savings"], res["rms"]  # the paper's one value per event: compared on values
    if objectives == "worst":
        return [min(si - pi for si, pi in zip(s, paper)), max(e)]
    return [*s, max(e)]


def directions(objectives: str, n: int) -> list[str]:
    return ["maximize", "minimize"] if objectives == "worst" else ["maximize"] * n + ["minimize"]


def _sampler(kind: str, seed: int, variant: str, done: int) -> Any:
    """A sampler seeded from (seed, variant, finished trials); constraints come from each trial's set_constraint."""
    import optuna

    digest = hashlib.sha256(f"{seed}/{variant}/{done}".encode()).digest()
    s = int.from_bytes(digest[:4], "little")
    if kind == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=s, population_size=16)
    return optuna.samplers.TPESampler(seed=s, n_startup_trials=16)


def _check_arguments(variants: tuple[str, ...], objectives: str, sampler: str, **counts: int) -> None:
    """A ConfigError naming the first bad argument of :func:`tune` (before anything is written)."""
    for v in variants:
        if v not in ALL_VARIANTS:
            raise ConfigError(f"--variants: unknown variant {v!r} (known: {', '.join(ALL_VARIANTS)})")
    if objectives not in OBJECTIVES:
        raise ConfigError(f"--objectives must be one of {', '.join(OBJECTIVES)}; got {objectives!r}")
    if sampler not in ("tpe", "nsga2"):
        raise ConfigError(f"--sampler must be tpe or nsga2; got {sampler!r}")
    for name, value in counts.items():
        if value < 1:
            raise ConfigError(f"--{name.replace('_', '-')} must be >= 1, got {value!r}")


def _finished(study: Any) -> int:
    from optuna.trial import TrialState

    return sum(t.state == TrialState.COMPLETE for t in study.get_trials(deepcopy=False))


def _flat(toml_text: str) -> dict[str, Any]:
    """``{"section.key": value}`` of a config's TOML."""
    import tomllib

    return {f"{s}.{k}": v for s, table in tomllib.loads(toml_text).items() for k, v in table.items()}


def check_resumable(storage: str, out: Path, scenario: dict[str, str]) -> None:
    """Refuse (a :class:`ConfigError` naming the differences, before anything is written) to add
    trials to the studies in ``storage`` when one was made for another scenario: the trials of
    both would share one front, and the study would say it was the new one's.

    ``scenario``: the user attributes every study records (``base_config``: the base config's
    TOML, ``around``, ``eval_seeds``); an attribute a study lacks is not compared."""
    import optuna

    for summary in optuna.get_all_study_summaries(storage, include_best_trial=False):
        had = summary.user_attrs
        diffs = [
            f"--{k.replace('_', '-')} {had[k] or 'none'} in the study, {v or 'none'} now"
            for k, v in scenario.items()
            if k != "base_config" and k in had and str(had[k]) != v
        ]
        if "base_config" in had:
            old, new = _flat(had["base_config"]), _flat(scenario["base_config"])
            keys = sorted(
                {*old, *new} - {k for k in old if old.get(k) == new.get(k)}, key=lambda k: ("preset" not in k, k)
            )
            diffs = [f"{k} {old.get(k)!r} in the study, {new.get(k)!r} now" for k in keys] + diffs
        if diffs:
            more = f" and {len(diffs) - 3} more" if len(diffs) > 3 else ""
            raise ConfigError(
                f"{out / 'study.db'} holds {summary.study_name}, a study of another scenario "
                f"({'; '.join(diffs[:3])}{more}): resume it with its own settings, or use another --out"
            )


def _open_studies(
    out: Path,
    storage: str,
    variants: tuple[str, ...],
    objectives: str,
    base: RunConfig,
    scenario: dict[str, str],
) -> dict[str, str]:
    """Create or resume one study per variant in ``storage`` (each records ``scenario``, see
    :func:`check_resumable`); trials an interruption cut are marked failed."""
    import optuna
    from optuna.trial import TrialState

    studies = {}
    for v in variants:
        name = f"tune-{v.replace('/', '-')}"
        st = optuna.create_study(
            study_name=name,
            storage=storage,
            directions=directions(objectives, base.scene.n_followers),  # type: ignore[arg-type]
            load_if_exists=True,
        )
        if st.user_attrs and st.user_attrs.get("objectives", objectives) != objectives:
            raise ConfigError(
                f"{out / 'study.db'} holds study {name} with objectives "
                f"{st.user_attrs['objectives']!r}, not {objectives!r}; use another --out"
            )
        st.set_user_attr("objectives", objectives)
        for key, value in scenario.items():
            st.set_user_attr(key, value)
        for t in st.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
            st.tell(t.number, state=TrialState.FAIL)  # cut by an interruption: asked again
        studies[v] = name
    return studies


def _ask(
    study: Any, variant: str, count: int, base: RunConfig, seeds: list[int], around: ControllerConfig | None
) -> tuple[list[Any], list[TrialJob]]:
    """Ask ``count`` trials; record their overrides and constraint margins; the jobs of those that satisfy them."""
    asked, jobs = [], []
    for _ in range(count):
        trial = study.ask()
        over = suggest(trial, variant, base.scene.n_followers, around)
        try:
            cfg = without_recording(base.with_overrides(over))
            margins = constraint_margins(cfg)
        except ConfigError as exc:
            cfg, margins = None, [1.0] * 6
            trial.set_user_attr("config_error", str(exc))
        trial.set_user_attr("constraints", margins)
        for cname, value in zip(CONSTRAINT_NAMES, margins):
            trial.set_constraint(cname, value)
        trial.set_user_attr("overrides", over)
        asked.append(trial)
        if cfg is not None and max(margins) <= 0:
            configs = tuple(cfg.replace(sim=dataclasses.replace(cfg.sim, seed=s)) for s in seeds)
            jobs.append(TrialJob((variant, trial.number), configs))
    return asked, jobs


def _tell(study: Any, trial: Any, res: dict[str, Any], objectives: str, paper: list[float]) -> None:
    """Store one trial's results (or its status) and its objective vector."""
    for key in RESULT_KEYS:
        if key in res:
            trial.set_user_attr(key, res[key])
    trial.set_user_attr("status", res["status"])
    study.tell(trial, objective_values(res, objectives, paper))


def tune(
    base: RunConfig,
    out: Path,
    *,
    variants: tuple[str, ...] = ALL_VARIANTS,
    trials: int = 60,
    seed: int = 0,
    eval_seeds: int = 1,
    objectives: str = "worst",
    sampler: str = "tpe",
    executor: Executor | None = None,
    batch: int = 8,
    progress: bool = True,
    plot: bool = True,
    mark_presets: bool = True,
    around: ControllerConfig | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run (or resume) the studies in ``out/study.db`` until each variant has ``trials`` finished trials;
    write ``trials.csv``, ``front_<variant>.csv`` and ``pareto.png``. Returns the front rows per variant.
    ``around``: search locally around this controller's constants (:func:`suggest`)."""
    import optuna
    from tqdm import tqdm

    _check_arguments(variants, objectives, sampler, trials=trials, eval_seeds=eval_seeds, batch=batch)
    out.mkdir(parents=True, exist_ok=True)
    storage = f"sqlite:///{(out / 'study.db').resolve()}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    n = base.scene.n_followers
    paper = paper_rates()
    if len(paper) != n:
        paper = [paper[i % len(paper)] for i in range(n)]
    ex = executor if executor is not None else LocalExecutor()
    seeds = [seed + j for j in range(eval_seeds)]
    scenario = {
        "base_config": base.to_toml(),
        "around": "" if around is None else around.preset,
        "eval_seeds": str(eval_seeds),
    }
    if (out / "study.db").is_file():
        check_resumable(storage, out, scenario)
    studies = _open_studies(out, storage, variants, objectives, base, scenario)
    todo = {v: max(0, trials - _finished(optuna.load_study(study_name=studies[v], storage=storage))) for v in variants}
    bar = tqdm(
        total=sum(todo.values()), desc="tune", unit="trial", file=sys.stderr, disable=not progress, dynamic_ncols=True
    )
    try:
        for v in variants:
            while todo[v] > 0:
                study = optuna.load_study(study_name=studies[v], storage=storage)
                study.sampler = _sampler(sampler, seed, v, _finished(study))
                asked, jobs = _ask(study, v, min(batch, todo[v]), base, seeds, around)
                results = {r["key"][1]: r for r in ex.map(evaluate, jobs, f"tune {v}", progress=False)}
                for trial in asked:
                    _tell(study, trial, results.get(trial.number, {"status": "skipped"}), objectives, paper)
                    todo[v] -= 1
                    bar.update(1)
    finally:
        bar.close()
    return write_outputs(out, studies, storage, base, paper, objectives, plot=plot, mark_presets=mark_presets)


__all__ = [
    "ALL_VARIANTS",
    "HOLD_NAMES",
    "TRIGGERS",
    "constraint_margins",
    "evaluate",
    "front",
    "paper_rates",
    "suggest",
    "tune",
    "write_outputs",
]
