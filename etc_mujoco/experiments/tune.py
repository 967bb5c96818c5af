"""``etc-mujoco tune``: a multi-objective Optuna search over the trigger/hold variants and their constants.

One study per variant (trigger × hold: ``hybrid``, ``dynamic``, ``self`` × ``zero``, ``first-order``,
docs/paper-map.md#variants), all in one SQLite file ``<out>/study.db``, so an interrupted search
resumes where it stopped. Every trial is one in-memory 15-s run (no recordings) of the base preset
with the trial's constants, on seeds ``seed … seed + eval_seeds − 1``.

Objectives (``--objectives``):

* ``worst`` (default): maximise the worst follower's savings margin over the paper's Table I,
  min_i (S_i − S_i^paper) [percentage points], and minimise the worst follower's RMS tracking
  error after the transient, max_i RMS_i [rad] — dominating Table I means both bounds at once.
* ``per-follower``: maximise each follower's savings S_i, minimise max_i RMS_i (N + 1 objectives).

With several evaluation seeds, S_i is the mean over seeds and RMS_i the largest.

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

import csv
import dataclasses
import hashlib
import json
import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import CONTROLLERS_DIR, ControllerConfig, RunConfig
from ..errors import ConfigError
from ..executor import Executor, LocalExecutor

TRIGGERS = ("hybrid", "dynamic", "self")
HOLD_NAMES = ("zero", "first-order")
#: Every variant, ``"trigger/hold"``.
ALL_VARIANTS = tuple(f"{t}/{h}" for t in TRIGGERS for h in HOLD_NAMES)
OBJECTIVES = ("worst", "per-follower")
#: RMS [rad] and margin [pp] recorded for a run that diverged or was not simulated (a constraint broke).
BAD_RMS, BAD_MARGIN = 10.0, -100.0


def paper_rates() -> list[float]:
    """Table I's savings per follower [%] (86.53, 81.20, 79.80)."""
    from .claims import PAPER_TABLE_I

    return [100.0 * r["rate"] for r in PAPER_TABLE_I]


# --------------------------------------------------------------------------------------------
# Search space and constraints
# --------------------------------------------------------------------------------------------


#: ``--around``: every constant is searched within [c/AROUND, c·AROUND] of the preset's value c (log scale).
AROUND = 1.5


def suggest(trial: Any, variant: str, n: int, around: ControllerConfig | None = None) -> dict[str, Any]:
    """The trial's ``controller.*`` overrides for ``variant`` and ``n`` followers (Optuna's define-by-run).

    Global search (``around = None``): the ranges below. Local search: every constant within a factor
    :data:`AROUND` of ``around``'s value (per follower for the ETC constants; ϱ kept below 0.95).
    A first-order-hold variant takes ``around``'s ``hold_slope``/``hold_slope_terms`` (fixed).
    """
    trigger, hold = variant.split("/")

    def num(name: str, lo: float, hi: float, i: int | None = None, *, cap: float = math.inf) -> float:
        key = name if i is None else f"{name}_{i + 1}"
        if around is None:
            return trial.suggest_float(key, lo, hi, log=True)
        v = getattr(around, name)
        c = (
            float(v[0] if name == "zeta" else around.per_follower(name, n)[i or 0])
            if isinstance(v, tuple)
            else float(v)
        )
        return trial.suggest_float(key, c / AROUND, min(c * AROUND, cap), log=True)

    lam = [num("lam", 10.0, 200.0, i) for i in range(n)]
    lam_star = [num("lam_star", 2.0, 80.0, i) for i in range(n)]
    rho = num("rho", 0.05, 0.7, cap=0.95)
    if around is None:
        rho_bar = trial.suggest_float("rho_bar_factor", 0.9, 4.0, log=True) * max(lam_star) / (1.0 - rho)
    else:
        rho_bar = num("rho_bar", 0.0, 0.0)
    over: dict[str, Any] = {
        "controller.trigger": trigger,
        "controller.hold": hold,
        "controller.zeta": [num("zeta", 10.0, 32.0)],
        "controller.lam": lam,
        "controller.lam_star": lam_star,
        "controller.rho": rho,
        "controller.rho_bar": rho_bar,
        "controller.H_g": num("H_g", 10.0, 400.0),
        "controller.upsilon": num("upsilon", 0.5, 15.0),
        "controller.lam_bar": num("lam_bar", 0.3, 15.0),
    }
    if trigger == "dynamic":
        over["controller.dyn_beta"] = [num("dyn_beta", 0.5, 100.0, i) for i in range(n)]
        over["controller.dyn_theta"] = [num("dyn_theta", 0.02, 20.0, i) for i in range(n)]
    if hold == "first-order" and around is not None and around.hold_slope != "kappa" and trigger != "self":
        # the first-order hold's slope rule is the centre's (fixed, not searched)
        over["controller.hold_slope"] = around.hold_slope
        over["controller.hold_slope_terms"] = around.hold_slope_terms
    if trigger == "self":
        over["controller.self_gain"] = num("self_gain", 0.05, 1.0, cap=1.0)
        over["controller.self_tau_max"] = num("self_tau_max", 0.02, 0.3)
    return over


def constraint_margins(cfg: RunConfig) -> list[float]:
    """The paper's conditions (and the sampled dynamic rule's) as margins, each ≤ 0 when it holds.

    [φ_c − φ_u, φ_u/2 − φ_c, 1/2 − φ_u, max_i (λ*_i/(1 − ϱ_i) − ϱ̄_i), max_i (h − θ_i e^{−β_i h}),
    number of other broken conditions]; strict inequalities get a 1e-9 margin.
    """
    from ..control.conditions import check_conditions

    c = cfg.controller
    n, h = cfg.scene.n_followers, cfg.sim.control_dt
    eps = 1e-9
    arr = lambda name: np.asarray(c.per_follower(name, n), float)  # noqa: E731
    rho, rho_bar, lam_star = arr("rho"), arr("rho_bar"), arr("lam_star")
    rel = float(np.max(np.where(rho < 1, lam_star / np.maximum(1 - rho, eps), np.inf) - rho_bar)) + eps
    dyn = float(np.max(h - arr("dyn_theta") * np.exp(-arr("dyn_beta") * h))) if c.trigger == "dynamic" else -1.0
    named = (rel, c.phi_c - c.phi_u + eps, c.phi_u / 2 - c.phi_c + eps, 0.5 - c.phi_u + eps)
    others = [w for w in check_conditions(c) if "rho_bar" not in w and "phi_" not in w]
    if c.kind != "optimal":
        named = (rel, -1.0, -1.0, -1.0)
    return [named[1], named[2], named[3], named[0], dyn, float(len(others))]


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
    from .. import sim
    from ..errors import ParameterConditionWarning

    rates, rms, gaps, status = [], [], [], "ok"
    for cfg in job.configs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ParameterConditionWarning)
            res = sim.simulate(cfg)
        if res.status != "ok":
            status = res.status
            break
        fol = res.summary["followers"]
        rates.append([100.0 * f["rate"] for f in fol])
        rms.append([f["rms_error_after"] for f in fol])
        gaps.append([f["min_inter_event"] if f["min_inter_event"] is not None else math.inf for f in fol])
    if status != "ok" or not rates:
        return {"key": job.key, "status": status}
    r, e = np.asarray(rates), np.asarray(rms)
    ok = bool(np.all(np.isfinite(e)))
    return {
        "key": job.key,
        "status": "ok" if ok else "nan",
        "savings": r.mean(axis=0).tolist(),
        "rms": e.max(axis=0).tolist(),
        "savings_min": r.min(axis=0).tolist(),
        "min_inter_event": np.min(np.asarray(gaps), axis=0).tolist(),
    }


def objective_values(res: dict[str, Any], objectives: str, paper: list[float]) -> list[float]:
    """The Optuna objective vector of one evaluated (or skipped) trial."""
    n = len(paper)
    if res.get("status") != "ok":
        return [BAD_MARGIN, BAD_RMS] if objectives == "worst" else [0.0] * n + [BAD_RMS]
    s, e = res["savings"], res["rms"]
    if objectives == "worst":
        return [min(si - pi for si, pi in zip(s, paper)), max(e)]
    return [*s, max(e)]


def directions(objectives: str, n: int) -> list[str]:
    return ["maximize", "minimize"] if objectives == "worst" else ["maximize"] * n + ["minimize"]


# --------------------------------------------------------------------------------------------
# The search
# --------------------------------------------------------------------------------------------


#: Names of :func:`constraint_margins`' entries (Optuna constraint keys).
CONSTRAINT_NAMES = (
    "phi_u>phi_c",
    "phi_c>phi_u/2",
    "phi_u>1/2",
    "rho_bar>lam_star/(1-rho)",
    "theta*exp(-beta*h)>=h",
    "other_conditions",
)


def _sampler(kind: str, seed: int, variant: str, done: int) -> Any:
    """A sampler seeded from (seed, variant, finished trials); constraints come from each trial's set_constraint."""
    import optuna

    digest = hashlib.sha256(f"{seed}/{variant}/{done}".encode()).digest()
    s = int.from_bytes(digest[:4], "little")
    if kind == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=s, population_size=16)
    return optuna.samplers.TPESampler(seed=s, n_startup_trials=16)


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
    from optuna.trial import TrialState
    from tqdm import tqdm

    for v in variants:
        if v not in ALL_VARIANTS:
            raise ConfigError(f"--variants: unknown variant {v!r} (known: {', '.join(ALL_VARIANTS)})")
    if objectives not in OBJECTIVES:
        raise ConfigError(f"--objectives must be one of {', '.join(OBJECTIVES)}; got {objectives!r}")
    if sampler not in ("tpe", "nsga2"):
        raise ConfigError(f"--sampler must be tpe or nsga2; got {sampler!r}")
    for name, value in (("trials", trials), ("eval-seeds", eval_seeds), ("batch", batch)):
        if value < 1:
            raise ConfigError(f"--{name} must be >= 1, got {value!r}")
    out.mkdir(parents=True, exist_ok=True)
    storage = f"sqlite:///{(out / 'study.db').resolve()}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    n = base.scene.n_followers
    paper = paper_rates()
    if len(paper) != n:
        paper = [paper[i % len(paper)] for i in range(n)]
    dirs = directions(objectives, n)
    ex = executor if executor is not None else LocalExecutor()
    seeds = [seed + j for j in range(eval_seeds)]

    def finished(study: Any) -> int:
        return sum(t.state == TrialState.COMPLETE for t in study.get_trials(deepcopy=False))

    studies = {}
    for v in variants:
        name = f"tune-{v.replace('/', '-')}"
        st = optuna.create_study(
            study_name=name,
            storage=storage,
            directions=dirs,  # type: ignore[arg-type]
            load_if_exists=True,
        )
        if st.user_attrs and st.user_attrs.get("objectives", objectives) != objectives:
            raise ConfigError(
                f"{out / 'study.db'} holds study {name} with objectives "
                f"{st.user_attrs['objectives']!r}, not {objectives!r}; use another --out"
            )
        st.set_user_attr("objectives", objectives)
        st.set_user_attr("base_config", base.to_toml())
        st.set_user_attr("around", "" if around is None else around.preset)
        for t in st.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
            st.tell(t.number, state=TrialState.FAIL)  # cut by an interruption: asked again
        studies[v] = name
    todo = {v: max(0, trials - finished(optuna.load_study(study_name=studies[v], storage=storage))) for v in variants}
    bar = tqdm(
        total=sum(todo.values()), desc="tune", unit="trial", file=sys.stderr, disable=not progress, dynamic_ncols=True
    )
    try:
        for v in variants:
            while todo[v] > 0:
                study = optuna.load_study(study_name=studies[v], storage=storage)
                study.sampler = _sampler(sampler, seed, v, finished(study))
                asked, jobs = [], []
                for _ in range(min(batch, todo[v])):
                    trial = study.ask()
                    over = suggest(trial, v, n, around)
                    try:
                        cfg = base.with_overrides({**over, "record.mcap": False, "record.rerun": False})
                        margins = constraint_margins(cfg)
                    except ConfigError as exc:
                        cfg, margins = None, [1.0] * 6
                        trial.set_user_attr("config_error", str(exc))
                    trial.set_user_attr("constraints", margins)
                    for cname, value in zip(CONSTRAINT_NAMES, margins):  # type: ignore[assignment]
                        trial.set_constraint(cname, value)
                    trial.set_user_attr("overrides", over)
                    asked.append((trial, cfg, margins))
                    if cfg is not None and max(margins) <= 0:
                        jobs.append(
                            TrialJob(
                                (v, trial.number),
                                tuple(cfg.replace(sim=dataclasses.replace(cfg.sim, seed=s)) for s in seeds),
                            )
                        )
                results = {r["key"][1]: r for r in ex.map(evaluate, jobs, f"tune {v}", progress=False)}
                for trial, _cfg, _m in asked:
                    res = results.get(trial.number, {"status": "skipped"})
                    for key in ("savings", "rms", "savings_min", "min_inter_event"):
                        if key in res:
                            trial.set_user_attr(key, res[key])
                    trial.set_user_attr("status", res["status"])
                    study.tell(trial, objective_values(res, objectives, paper))
                    todo[v] -= 1
                    bar.update(1)
    finally:
        bar.close()
    fronts = write_outputs(out, studies, storage, base, paper, objectives, plot=plot, mark_presets=mark_presets)
    return fronts


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------


def trial_rows(study: Any, variant: str) -> list[dict[str, Any]]:
    """One flat row per finished trial (params, per-follower results, constraints)."""
    from optuna.trial import TrialState

    rows = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        ua = t.user_attrs
        row: dict[str, Any] = {
            "variant": variant,
            "trial": t.number,
            "status": ua.get("status", ""),
            "feasible": max(ua.get("constraints", [1.0])) <= 0,
        }
        row.update({f"p_{k}": v for k, v in sorted(t.params.items())})
        row["rho_bar"] = ua.get("overrides", {}).get("controller.rho_bar")
        row["overrides"] = json.dumps(ua.get("overrides", {}), sort_keys=True)
        for key in ("savings", "rms", "savings_min", "min_inter_event"):
            for i, x in enumerate(ua.get(key, [])):
                row[f"{key}_{i + 1}"] = x
        row.update({f"objective_{i}": x for i, x in enumerate(t.values)})
        rows.append(row)
    return rows


def front(rows: list[dict[str, Any]], paper: list[float]) -> list[dict[str, Any]]:
    """The feasible, simulated rows not dominated in (worst savings margin ↑, worst RMS ↓)."""
    ok = [r for r in rows if r["feasible"] and r["status"] == "ok"]
    n = len(paper)
    pts = [
        (min(r[f"savings_{i + 1}"] - paper[i] for i in range(n)), max(r[f"rms_{i + 1}"] for i in range(n))) for r in ok
    ]
    keep = []
    for r, (m, e) in zip(ok, pts):
        if not any((m2 >= m and e2 <= e) and (m2 > m or e2 < e) for m2, e2 in pts):
            keep.append({**r, "worst_margin": m, "worst_rms": e, "dominates_table_i": bool(m >= 0 and e <= 0.05)})
    return sorted(keep, key=lambda r: r["worst_rms"])


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def preset_points(base: RunConfig, seed: int) -> list[dict[str, Any]]:
    """Every shipped preset in controllers/ on the tune's scenario: per-follower savings and RMS."""
    from .. import sim
    from ..config import from_dict, load_preset
    from ..errors import ParameterConditionWarning

    pts: list[dict[str, Any]] = []
    for path in sorted(CONTROLLERS_DIR.glob("*.toml")):
        try:
            ctrl = from_dict({"controller": load_preset(path.stem)}).controller
            cfg = base.replace(controller=ctrl).with_overrides(
                {"sim.seed": seed, "record.mcap": False, "record.rerun": False}
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ParameterConditionWarning)
                res = sim.simulate(cfg)
        except (ConfigError, ValueError) as exc:
            pts.append({"preset": path.stem, "status": f"not run: {exc}"})
            continue
        fol = res.summary["followers"]
        pts.append(
            {
                "preset": path.stem,
                "status": res.status,
                "savings": [100 * f["rate"] for f in fol],
                "rms": [f["rms_error_after"] for f in fol],
            }
        )
    return pts


def write_outputs(
    out: Path,
    studies: dict[str, str],
    storage: str,
    base: RunConfig,
    paper: list[float],
    objectives: str,
    *,
    plot: bool = True,
    mark_presets: bool = True,
) -> dict[str, list[dict]]:
    import optuna

    all_rows, fronts = [], {}
    for v, name in studies.items():
        rows = trial_rows(optuna.load_study(study_name=name, storage=storage), v)
        all_rows += rows
        fronts[v] = front(rows, paper)
        _write_csv(out / f"front_{v.replace('/', '-')}.csv", fronts[v])
    _write_csv(out / "trials.csv", all_rows)
    if plot:
        presets = preset_points(base, base.sim.seed) if mark_presets else []
        _write_csv(
            out / "presets.csv",
            [
                {
                    "preset": p["preset"],
                    "status": p["status"],
                    **{f"savings_{i + 1}": s for i, s in enumerate(p.get("savings", []))},
                    **{f"rms_{i + 1}": e for i, e in enumerate(p.get("rms", []))},
                }
                for p in presets
            ],
        )
        figure(out / "pareto.png", fronts, paper, presets, base.metrics.settle_after)
    return fronts


def _log_ticks(ax: Any, ticker: Any) -> None:
    """Plain decimal tick labels on a log axis; minor labels only when it spans about a decade."""
    ax.xaxis.set_major_formatter(ticker.FormatStrFormatter("%.2g"))
    lo, hi = ax.get_xlim()
    ax.xaxis.set_minor_formatter(ticker.FormatStrFormatter("%.2g") if hi / lo < 12 else ticker.NullFormatter())


def figure(
    path: Path, fronts: dict[str, list[dict]], paper: list[float], presets: list[dict], settle_after: float
) -> None:
    """Per follower: savings against RMS e after the transient of every front point, the paper's
    Table I saving (RMS not published: drawn at the 0.05 rad band), every shipped preset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    n = len(paper)
    fig, axes = plt.subplots(1, n + 1, figsize=(4.2 * (n + 1), 4.2), constrained_layout=True)
    markers = dict(zip(ALL_VARIANTS, "os^vDP"))
    for i in range(n):
        ax = axes[i]
        for v, rows in fronts.items():
            if rows:
                ax.plot(
                    [r[f"rms_{i + 1}"] for r in rows],
                    [r[f"savings_{i + 1}"] for r in rows],
                    markers[v],
                    ms=5,
                    alpha=0.8,
                    label=v,
                )
        ax.axhline(paper[i], color="k", lw=0.8, ls="--")
        ax.axvline(0.05, color="k", lw=0.8, ls=":")
        ax.plot([0.05], [paper[i]], "k*", ms=14, label="paper Table I (RMS not published; 0.05 rad band)")
        for p in presets:
            if p.get("savings") and p["status"] == "ok" and p["rms"][i] < 1.0:
                ax.plot([p["rms"][i]], [p["savings"][i]], "kx", ms=8)
                ax.annotate(
                    p["preset"], (p["rms"][i], p["savings"][i]), fontsize=7, xytext=(3, 3), textcoords="offset points"
                )
        ax.set_xscale("log")
        _log_ticks(ax, ticker)
        ax.set_xlabel(f"RMS e after {settle_after:g} s, follower {i + 1} [rad]")
        ax.set_ylabel(f"savings, follower {i + 1} [%]")
        ax.set_title(f"follower {i + 1}")
        ax.grid(alpha=0.3)
    ax = axes[n]
    for v, rows in fronts.items():
        if rows:
            ax.plot([r["worst_rms"] for r in rows], [r["worst_margin"] for r in rows], markers[v] + "-", ms=5, label=v)
    for p in presets:
        if p.get("savings") and p["status"] == "ok" and max(p["rms"]) < 1.0:
            m = min(s - q for s, q in zip(p["savings"], paper))
            ax.plot([max(p["rms"])], [m], "kx", ms=8)
            ax.annotate(p["preset"], (max(p["rms"]), m), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axhline(0, color="k", lw=0.8, ls="--")
    ax.axvline(0.05, color="k", lw=0.8, ls=":")
    ax.plot([0.05], [0.0], "k*", ms=14)
    ax.set_xscale("log")
    _log_ticks(ax, ticker)
    ax.set_xlabel("worst follower's RMS e [rad]")
    ax.set_ylabel("worst follower's savings − paper [pp]")
    ax.set_title("worst follower (up-left of ★ beats Table I)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.savefig(path.with_suffix(".png.tmp.png"), dpi=110)
    plt.close(fig)
    path.with_suffix(".png.tmp.png").replace(path)


__all__ = ["ALL_VARIANTS", "constraint_margins", "evaluate", "front", "paper_rates", "suggest", "tune"]
