"""Batched Monte Carlo: M noise realisations of one scenario, for the paper's mean-square claims.

The theorem bounds the errors *in mean square* (SGUUB in m.s.: E[‖z‖²] is ultimately bounded);
one noisy run shows nothing about that. ``etc-mujoco montecarlo --seeds M`` runs M realisations
and estimates, at every control period t_k,

.. math::
    \\widehat{E}[e^2](t_k) = \\frac{1}{M}\\sum_{r=1}^{M} \\frac{1}{N}\\sum_{i=1}^{N} e_{r,i}(t_k)^2,\\qquad
    \\widehat{E}[z^2](t_k) = \\frac{1}{M}\\sum_{r} \\frac{1}{N}\\sum_{i} \\lVert z_{r,i}(t_k)\\rVert^2

with bands (5–95 % quantiles over replicas of the follower-mean, and the standard error of the
mean), the distributions of each follower's trigger rate and RMS error after the transient, and
the fraction of runs that stay within a bound after the transient.

**Batching.** Replicas are extra, physically independent arms in one MuJoCo model: a batch of
M_b replicas is one run with N·M_b followers, adjacency blockdiag(𝒜, …, 𝒜) = I_{M_b} ⊗ 𝒜 and
pinning (b, …, b) — no edge joins two replicas, so replica r's dynamics are exactly its own.

**Seeds.** Replica r (0-based) uses seed ``base_seed + r``: its Wiener increments come from
``default_rng(base_seed + r)`` (a :class:`~etc_mujoco.noise.NormalSource` block of its own) and,
with ``scene.theta0_spread > 0``, its θ(0) from ``default_rng([base_seed + r, 2])`` — exactly what
``etc-mujoco run --seed base_seed+r`` uses, so replica r *is* that single run, bit for bit:
every replica block sits at the single run's base positions (the layout repeats every N
followers; the blocks overlap, which only models without contacts allow — with contacts the
replicas are spaced apart and agree to rounding, ~1e-15 rad at first); tests/test_scale.py
checks it. The graph is the scenario's, built once from the base seed (a ``tree``
graph is the same tree in every replica).

**Determinism.** Per-replica results do not depend on the batch a replica ran in (elementwise
numpy and block-diagonal products give the same bits whatever the batch size) and the statistics
are reduced in replica order in the parent process, so the same base seed gives identical
statistics for any ``--workers`` and any ``--batch``.

A batch in which some replica diverges stops as a whole; its replicas are then rerun one by one,
so the diverged ones are identified and the others complete.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .config import ControllerConfig, RunConfig, default_logs_dir
from .errors import ParameterConditionWarning
from .executor import Executor, LocalExecutor

FloatArray = npt.NDArray[np.float64]

#: Followers per batch above which a batch is split further (the trajectory of one batch holds
#: ~35 float arrays of (K, N·M_b): 512 followers × 1500 periods ≈ 0.2 GB).
MAX_BATCH_FOLLOWERS = 512

#: Quantiles of the bands.
Q_LO, Q_HI = 0.05, 0.95


# --------------------------------------------------------------------------------------------
# Building a batch
# --------------------------------------------------------------------------------------------


def replica_config(cfg: RunConfig, r: int) -> RunConfig:
    """The single-run config of replica ``r``: ``cfg`` with seed ``cfg.sim.seed + r``."""
    return cfg.replace(sim=dataclasses.replace(cfg.sim, seed=cfg.sim.seed + r))


def batched_config(cfg: RunConfig, replicas: list[int], spacing: float = 0.0) -> RunConfig:
    """One config with the N followers of every replica in ``replicas`` (N·M_b followers).

    Per-follower tuples of length N are tiled; θ(0) is each replica's own (seeded spread
    included) and the spread is then 0. The graph section is left as is: the batch's controller
    is built from :func:`block_graph` (``sim.simulate`` does not build a graph when given one).

    MuJoCo computes the dynamics in world coordinates, so a base offset changes the rounding
    (~1e-16 rad per step, amplified by the event triggers): :func:`simulate_batch` builds the
    plant with the layout repeating every N followers, so every replica sits exactly where the
    single run's followers sit. Only for models that cannot collide (see :func:`_can_collide`).
    """
    from .sim import initial_positions

    n, m = cfg.scene.n_followers, len(replicas)

    def tile(v: tuple) -> tuple:
        return tuple(v) if len(v) <= 1 else tuple(v) * m

    theta0 = tuple(float(x) for r in replicas for x in initial_positions(replica_config(cfg, r)))
    sc = dataclasses.replace(
        cfg.scene,
        n_followers=n * m,
        theta0=theta0,
        theta0_spread=0.0,
        spacing=spacing,
        theta_dot0=tile(cfg.scene.theta_dot0),
        **{
            k: tile(getattr(cfg.scene, k))
            for k in ("models", "joints", "actuators")  # type: ignore[arg-type]
            if hasattr(cfg.scene, k)
        },
    )
    dist = dataclasses.replace(
        cfg.disturbance, fault_mu=tile(cfg.disturbance.fault_mu), fault_t0=tile(cfg.disturbance.fault_t0)
    )
    seed = cfg.sim.seed + replicas[0]
    return cfg.replace(scene=sc, disturbance=dist, sim=dataclasses.replace(cfg.sim, seed=seed))


def block_graph(adjacency: FloatArray, pinning: FloatArray, m: int) -> tuple[FloatArray, FloatArray]:
    """(I_m ⊗ 𝒜, (b, …, b)): m disconnected copies of the scenario graph, ``(N·m, N·m)``, ``(N·m,)``."""
    return np.kron(np.eye(m), adjacency).astype(float, copy=False), np.tile(pinning, m)


def simulate_batch(
    cfg: RunConfig, replicas: list[int], base: Path | None = None, *, controller: ControllerConfig | None = None
):
    """Run the replicas ``replicas`` of ``cfg`` as one batched MuJoCo model; a :class:`~etc_mujoco.sim.RunResult`.

    Followers ``r·N … r·N + N − 1`` of the result are replica ``replicas[r]``. A replica index may
    repeat (a batched sweep runs every point with the same seed). ``controller`` (per-follower
    ETC constants for all N·M_b followers) replaces ``cfg.controller`` in the batch: each replica
    block then runs with its own parameters.
    """
    from .control import make_controller
    from .control.scaling import run_input_ranges
    from .identifier_target import wrap_for_target
    from .noise import NormalSource
    from .plant import Plant
    from .reference import Reference
    from .sim import make_graph, nominal_model, prepare, simulate

    n, m = cfg.scene.n_followers, len(replicas)
    graph = make_graph(cfg, base)
    A, b = block_graph(graph.adjacency, graph.pinning, m)
    noise = NormalSource([np.random.default_rng(cfg.sim.seed + r) for r in replicas], [n] * m)
    # every replica block at the single run's positions (the layout repeats every N followers)
    bcfg = batched_config(cfg, replicas, spacing=cfg.scene.spacing)
    plant = Plant(bcfg, np.random.default_rng(bcfg.sim.seed), base, noise=noise, layout_period=n)
    if _can_collide(plant.model):  # overlapping replicas would touch: space them all apart
        plant = Plant(bcfg, np.random.default_rng(bcfg.sim.seed), base, noise=noise)
    ccfg = cfg.controller if controller is None else controller
    bcfg = bcfg.replace(controller=ccfg)
    res = prepare(bcfg, plant)  # model-derived settings ("auto"), the same for every replica
    ref = Reference(cfg.leader, amplitude=res.amplitude, offset=res.offset)
    ranges = run_input_ranges(cfg, ref) if cfg.controller.rbf_inputs == "scaled" else None
    ctrl = wrap_for_target(
        bcfg, make_controller(ccfg, A, b, cfg.sim.control_dt, ranges=ranges, nominal=nominal_model(res)), plant
    )
    return simulate(bcfg, base=base, controller=ctrl, plant=plant, resolution=res)


def _can_collide(model) -> bool:
    """Whether any two geoms of the compiled model could generate a contact."""
    import mujoco

    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT):
        return False
    return bool(np.any((model.geom_contype != 0) | (model.geom_conaffinity != 0)))


# --------------------------------------------------------------------------------------------
# Per-replica statistics
# --------------------------------------------------------------------------------------------


@dataclass
class BatchStats:
    """What the parent needs of a batch, per replica (row r ↔ ``replicas[r]``).

    Attributes:
        replicas: 0-based replica indices, ``(M_b,)``.
        e2, z2: follower-mean e² and ‖z‖² per period, ``(M_b, K)`` (NaN after a divergence).
        rate, rms: per-follower trigger rate and RMS error after the transient, ``(M_b, N)``.
        max_e: max |e_i(t)| over followers and t ≥ settle_after, ``(M_b,)`` (inf if diverged).
        diverged: ``(M_b,)`` bool; errors: one message per diverged replica.
    """

    replicas: npt.NDArray[np.int64]
    e2: FloatArray
    z2: FloatArray
    rate: FloatArray
    rms: FloatArray
    max_e: FloatArray
    diverged: npt.NDArray[np.bool_]
    errors: list[str]

    @staticmethod
    def concat(parts: list["BatchStats"]) -> "BatchStats":
        parts = sorted(parts, key=lambda p: int(p.replicas[0]))
        return BatchStats(
            *(
                np.concatenate([getattr(p, f) for p in parts])  # type: ignore[misc,arg-type]
                for f in ("replicas", "e2", "z2", "rate", "rms", "max_e", "diverged")
            ),
            errors=[e for p in parts for e in p.errors],
        )


def batch_stats(cfg: RunConfig, replicas: list[int], result) -> BatchStats:
    """Reduce a batched result to :class:`BatchStats` (per replica, nothing across replicas)."""
    n, m, steps = cfg.scene.n_followers, len(replicas), cfg.sim.n_steps
    tr = result.trajectory
    k = tr.length
    e = tr.error(cfg.metrics.error).reshape(k, m, n)  # (K, M_b, N)
    zz = np.sum(tr.z**2, axis=2).reshape(k, m, n)  # ‖z_i‖² = Σ_k z_{i,k}²
    e2 = np.full((m, steps), np.nan)
    z2 = np.full((m, steps), np.nan)
    e2[:, :k] = np.mean(e**2, axis=2).T
    z2[:, :k] = np.mean(zz, axis=2).T
    rows = result.summary["followers"]
    rate = np.array([row.get("rate", np.nan) for row in rows], float).reshape(m, n)
    rms = np.array(
        [np.nan if row.get("rms_error_after") is None else row["rms_error_after"] for row in rows], float
    ).reshape(m, n)
    after = tr.t >= cfg.metrics.settle_after
    max_e = np.abs(e[after]).max(axis=(0, 2)) if np.any(after) else np.zeros(m)
    diverged = np.full(m, result.status == "diverged")
    errors = [f"replica {r} (seed {cfg.sim.seed + r}): {result.error}" for r in replicas] if diverged.any() else []
    max_e = np.where(diverged, np.inf, max_e)
    return BatchStats(np.asarray(replicas, np.int64), e2, z2, rate, rms, max_e, diverged, errors)


def run_batch(job: tuple[RunConfig, list[int], Path | None]) -> BatchStats:
    """Simulate one batch and reduce it; a diverged batch is rerun replica by replica."""
    cfg, replicas, base = job
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterConditionWarning)
        result = simulate_batch(cfg, replicas, base)
        if result.status == "interrupted":  # Ctrl-C in this process: no statistics from a cut batch
            raise KeyboardInterrupt
        if result.status == "diverged" and len(replicas) > 1:
            return BatchStats.concat([run_batch((cfg, [r], base)) for r in replicas])
    return batch_stats(cfg, replicas, result)


def split(m: int, batch: int) -> list[list[int]]:
    """Replicas 0 … m−1 in consecutive batches of at most ``batch``."""
    return [list(range(s, min(m, s + batch))) for s in range(0, m, batch)]


def auto_batch(cfg: RunConfig, m: int, workers: int) -> int:
    """Replicas per batched model: ⌈m / workers⌉, at most MAX_BATCH_FOLLOWERS / N."""
    return max(1, min(math.ceil(m / workers), MAX_BATCH_FOLLOWERS // cfg.scene.n_followers))


def run_replicas(
    cfg: RunConfig,
    m: int,
    *,
    workers: int = 1,
    batch: int = 0,
    base: Path | None = None,
    progress: bool = False,
    executor: Executor | None = None,
    store: Path | None = None,
) -> BatchStats:
    """Run replicas 0 … m−1 of ``cfg`` (seeds base+r) through ``executor`` (default: the local pool
    with ``workers`` processes); stats in replica order.

    ``batch`` = replicas per batched model (0: :func:`auto_batch` for the executor's workers).
    **Streaming:** each batch's statistics are written into their rows as the batch finishes
    (no list of batches, no trajectory kept: a worker reduces its batch before returning it).
    With ``store`` (a folder) the two (M, K) arrays Ê[e²], Ê[z²] per replica are memory-mapped
    files there (``e2.f64``, ``z2.f64``), so memory stays bounded for any M (10,000 seeds × 1500
    periods: 240 MB on disk); the per-follower arrays (M, N) stay in memory.
    """
    if m < 1:
        raise ValueError(f"--seeds must be >= 1, got {m!r}")
    ex = executor if executor is not None else LocalExecutor(workers)
    if batch <= 0:
        batch = auto_batch(cfg, m, ex.workers)
    n, steps = cfg.scene.n_followers, cfg.sim.n_steps

    def rows(name: str) -> FloatArray:
        if store is None:
            return np.empty((m, steps))
        return np.lib.format.open_memmap(Path(store) / f"{name}.npy", mode="w+", dtype=np.float64, shape=(m, steps))

    st = BatchStats(
        np.arange(m, dtype=np.int64),
        rows("e2"),
        rows("z2"),
        np.empty((m, n)),
        np.empty((m, n)),
        np.empty(m),
        np.zeros(m, bool),
        [],
    )
    errors: dict[int, list[str]] = {}
    jobs = [(cfg, reps, base) for reps in split(m, batch)]
    for _, part in ex.imap(
        run_batch, jobs, "monte carlo", progress=progress, weights=[len(j[1]) for j in jobs], unit="seed"
    ):
        r = part.replicas
        for f in ("e2", "z2", "rate", "rms", "max_e", "diverged"):
            getattr(st, f)[r] = getattr(part, f)
        errors[int(r[0])] = part.errors
    st.errors = [e for k in sorted(errors) for e in errors[k]]
    return st


# --------------------------------------------------------------------------------------------
# Statistics across replicas and the verdict
# --------------------------------------------------------------------------------------------


#: Control periods per block when the statistics over replicas are computed: each block copies
#: (M, STAT_COLUMNS) values at most (10,000 seeds: 20 MB), whatever the horizon.
STAT_COLUMNS = 256


def statistics(cfg: RunConfig, st: BatchStats, bound: float, *, columns: int = STAT_COLUMNS) -> dict[str, Any]:
    """Mean, standard error and 5/50/95 % quantiles over replicas; the mean-square verdict.

    Computed ``columns`` periods at a time (every statistic is per period, so the blocks give
    the same bits as the whole array at once: tests/test_scale.py)."""
    dt, steps = cfg.sim.control_dt, cfg.sim.n_steps
    t = np.arange(steps) * dt
    ok = ~st.diverged
    out: dict[str, Any] = {"t": t}
    for name, arr in (("e2", st.e2), ("z2", st.z2)):
        res = {k: np.empty(steps) for k in ("mean", "sem", "q05", "q50", "q95")}
        for c0 in range(0, steps, max(1, columns)):
            sl = slice(c0, min(steps, c0 + max(1, columns)))
            a = np.asarray(arr[:, sl])[ok] if ok.any() else np.full((1, sl.stop - sl.start), np.nan)
            res["mean"][sl] = a.mean(axis=0)
            res["sem"][sl] = a.std(axis=0, ddof=1) / math.sqrt(a.shape[0]) if a.shape[0] > 1 else 0.0
            for q, key in ((Q_LO, "q05"), (0.5, "q50"), (Q_HI, "q95")):
                res[key][sl] = np.quantile(a, q, axis=0)
        out[name] = res
    T = cfg.metrics.settle_after
    after = t >= T
    # The growth test compares the two halves of the last stretch without a structural change:
    # after the transient, and after the fault onset plus one more transient if it falls inside.
    d = cfg.disturbance
    onsets = [x for x in cfg.per_follower("disturbance", "fault_t0") if x < cfg.sim.duration] if d.fault else []
    t_start = max([T] + [x + T for x in onsets])
    if t_start > cfg.sim.duration - 4 * dt:
        t_start = T
    mid = t_start + 0.5 * (cfg.sim.duration - t_start)
    w1, w2 = (t >= t_start) & (t < mid), t >= mid
    m = len(st.replicas)
    n_div = int(st.diverged.sum())
    v: dict[str, Any] = {
        "replicas": m,
        "diverged": n_div,
        "settle_after": T,
        "bound": bound,
        "growth_window": [float(t_start), float(mid), float(cfg.sim.duration)],
        "leader": cfg.leader.shape,
        "within_bound": float(np.mean(st.max_e <= bound)),
    }
    for name in ("e2", "z2"):
        mean = out[name]["mean"]
        v[f"sup_{name}_after"] = float(np.max(mean[after])) if after.any() else float("nan")
        v[f"mean_{name}_first_half"] = float(np.mean(mean[w1])) if w1.any() else float("nan")
        v[f"mean_{name}_second_half"] = float(np.mean(mean[w2])) if w2.any() else float("nan")
        v[f"growth_{name}"] = (
            v[f"mean_{name}_second_half"] / v[f"mean_{name}_first_half"]
            if v[f"mean_{name}_first_half"] > 0
            else float("nan")
        )
    v["rate"] = _dist(st.rate[ok])
    v["rms_error_after"] = _dist(st.rms[ok])
    v["rate_per_follower"] = [_dist(st.rate[ok][:, i]) for i in range(st.rate.shape[1])]
    v["rms_per_follower"] = [_dist(st.rms[ok][:, i]) for i in range(st.rms.shape[1])]
    v["verdict"] = verdict(v)
    out["verdict"] = v
    return out


def _dist(a: FloatArray) -> dict[str, float]:
    a = np.asarray(a, float).ravel()
    a = a[np.isfinite(a)]
    if not a.size:
        return {"mean": float("nan"), "q05": float("nan"), "q50": float("nan"), "q95": float("nan")}
    return {
        "mean": float(a.mean()),
        "q05": float(np.quantile(a, Q_LO)),
        "q50": float(np.quantile(a, 0.5)),
        "q95": float(np.quantile(a, Q_HI)),
    }


#: Second-half / first-half ratio of Ê[z²] after the transient above which we call it growing.
GROWTH_LIMIT = 2.0


def verdict(v: dict[str, Any]) -> str:
    """One honest sentence on mean-square boundedness from the numbers in ``v``."""
    m, n_div = v["replicas"], v["diverged"]
    horizon = "over the simulated horizon only (a finite run cannot prove *ultimate* boundedness)"
    if n_div:
        return f"AGAINST: {n_div} of {m} runs diverged, so E[z²] is not bounded for this scenario."
    g = v["growth_z2"]
    w = v["growth_window"]
    chirp = (
        " Note: the leader is a chirp (its frequency grows with t), so a growing error need not mean "
        "instability, and the theorem's bounded-reference assumption holds only on a finite horizon."
        if v["leader"] in ("paper", "chirp")
        else ""
    )
    rms = math.sqrt(v["sup_e2_after"]) if v["sup_e2_after"] >= 0 else float("nan")
    if not math.isfinite(g) or g > GROWTH_LIMIT:
        return (
            f"INCONCLUSIVE/AGAINST: no run diverged, but Ê[z²] grows {g:.2f}× from [{w[0]:g}, {w[1]:g}) s "
            f"to [{w[1]:g}, {w[2]:g}] s (limit {GROWTH_LIMIT:g}×) {horizon}.{chirp}"
        )
    small = "small" if rms <= v["bound"] else "NOT small"
    return (
        f"CONSISTENT with boundedness in mean square {horizon}: all {m} runs stayed finite, "
        f"sup_(t≥{v['settle_after']:g} s) Ê[z²] = {v['sup_z2_after']:.4g}, Ê[z²] on [{w[1]:g}, {w[2]:g}] s / "
        f"[{w[0]:g}, {w[1]:g}) s = {g:.2f}; "
        f"the bound is {small}: sup √Ê[e²] = {rms:.3g} rad vs the {v['bound']:g} rad bound, "
        f"{100 * v['within_bound']:.0f} % of runs stayed within it after the transient.{chirp}"
    )


# --------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------


def write_outputs(
    run_dir: Path, cfg: RunConfig, st: BatchStats, stats: dict[str, Any], *, workers: int, batch: int, wall: float
) -> None:
    """montecarlo.csv, followers.csv, montecarlo.png, summary.md, summary.json, config.toml."""
    from .rundir import versions, write_json_atomic

    (run_dir / "config.toml").write_text(cfg.to_toml())
    t = stats["t"]
    cols = ["t"] + [f"{q}_{s}" for q in ("e2", "z2") for s in ("mean", "sem", "q05", "q50", "q95")]
    data = np.column_stack([t] + [stats[q][s] for q in ("e2", "z2") for s in ("mean", "sem", "q05", "q50", "q95")])
    np.savetxt(run_dir / "montecarlo.csv", data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    n = st.rate.shape[1]
    rows = [
        [int(r), int(r) + cfg.sim.seed, i + 1, st.rate[k, i], st.rms[k, i], st.max_e[k], int(st.diverged[k])]
        for k, r in enumerate(st.replicas)
        for i in range(n)
    ]
    np.savetxt(
        run_dir / "followers.csv",
        np.array(rows, float),
        delimiter=",",
        comments="",
        fmt="%.10g",
        header="replica,seed,follower,rate,rms_error_after,max_abs_e_after_replica,diverged",
    )
    from . import figures

    figures.montecarlo(run_dir / "montecarlo.png", cfg, st, stats)
    v = stats["verdict"]
    summary = {
        "kind": "montecarlo",
        "preset": cfg.controller.preset,
        "n_followers": n,
        "base_seed": cfg.sim.seed,
        "seeds": f"{cfg.sim.seed} … {cfg.sim.seed + len(st.replicas) - 1}",
        "workers": workers,
        "batch": batch,
        "wall_time": wall,
        "config_hash": cfg.digest(),
        "verdict": v,
        "errors": st.errors,
        "versions": versions(),
    }
    write_json_atomic(run_dir / "summary.json", summary)
    (run_dir / "summary.md").write_text(_markdown(cfg, st, v, workers, batch, wall))


def _markdown(cfg: RunConfig, st: BatchStats, v: dict[str, Any], workers: int, batch: int, wall: float) -> str:
    m, n = len(st.replicas), st.rate.shape[1]
    lines = [
        f"# Monte Carlo: {cfg.controller.preset}, N = {n}, M = {m} realisations",
        "",
        f"Seeds {cfg.sim.seed} … {cfg.sim.seed + m - 1} (replica r uses seed base + r), "
        f"{cfg.sim.duration:g} s, graph `{cfg.graph.kind}`, noise {'on' if cfg.disturbance.noise else 'off'}, "
        f"fault {'on' if cfg.disturbance.fault else 'off'}; {workers} worker(s), batches of {batch}, "
        f"wall {wall:.1f} s.",
        "",
        "## Verdict (SGUUB in mean square)",
        "",
        v["verdict"],
        "",
        "## Numbers",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| runs diverged | {v['diverged']} / {m} |",
        f"| sup over t ≥ {v['settle_after']:g} s of Ê[e²] [rad²] | {v['sup_e2_after']:.4g} |",
        f"| sup over t ≥ {v['settle_after']:g} s of Ê[‖z‖²] | {v['sup_z2_after']:.4g} |",
        f"| Ê[e²] mean on [{v['growth_window'][0]:g}, {v['growth_window'][1]:g}) / "
        f"[{v['growth_window'][1]:g}, {v['growth_window'][2]:g}] s [rad²] | "
        f"{v['mean_e2_first_half']:.4g} / {v['mean_e2_second_half']:.4g} (×{v['growth_e2']:.2f}) |",
        f"| Ê[‖z‖²] mean, same windows | {v['mean_z2_first_half']:.4g} / "
        f"{v['mean_z2_second_half']:.4g} (×{v['growth_z2']:.2f}) |",
        f"| runs with max |e_i(t)| ≤ {v['bound']:g} rad for t ≥ {v['settle_after']:g} s | "
        f"{100 * v['within_bound']:.1f} % |",
        "",
        "## Per follower (over realisations: mean [5 %, 50 %, 95 %])",
        "",
        "| follower | trigger rate | RMS error after transient [rad] |",
        "|---|---|---|",
    ]
    for i, (r, e) in enumerate(zip(v["rate_per_follower"], v["rms_per_follower"])):
        if i >= 20:
            lines.append(f"| … ({n - 20} more in followers.csv) | | |")
            break
        lines.append(
            f"| {i + 1} | {100 * r['mean']:.2f} % [{100 * r['q05']:.2f}, {100 * r['q50']:.2f}, "
            f"{100 * r['q95']:.2f}] | {e['mean']:.4f} [{e['q05']:.4f}, {e['q50']:.4f}, {e['q95']:.4f}] |"
        )
    lines += [
        "",
        "Files: `montecarlo.csv` (Ê[e²], Ê[‖z‖²]: mean, standard error, 5/50/95 % quantiles over "
        "realisations of the follower-mean, per control period), `followers.csv` (per realisation and "
        "follower), `montecarlo.png`, `summary.json`, `config.toml` (the scenario; `--config` on it with "
        "`--seed s` reproduces realisation s − base as a single run).",
    ]
    if st.errors:
        lines += ["", "## Diverged", ""] + [f"- {e}" for e in st.errors[:20]]
    return "\n".join(lines) + "\n"


def montecarlo(
    cfg: RunConfig,
    m: int,
    *,
    workers: int = 1,
    batch: int = 0,
    bound: float = 0.5,
    base: Path | None = None,
    out: Path | None = None,
    progress: bool = False,
    executor: Executor | None = None,
) -> tuple[Path, dict]:
    """Run, reduce and write a Monte Carlo study; (run directory, statistics)."""
    import time

    from .rundir import new_run_dir

    ex = executor if executor is not None else LocalExecutor(workers)
    workers = ex.workers
    if batch <= 0:
        batch = auto_batch(cfg, m, workers)
    import tempfile

    parent = Path(out) if out is not None else default_logs_dir()
    wall0 = time.perf_counter()
    # Above STORE_ABOVE replica-periods the per-replica rows live in memory-mapped files in a
    # temporary folder (removed afterwards, also after Ctrl-C): bounded memory for any --seeds.
    with tempfile.TemporaryDirectory(prefix="etc-mc-") as tmp:
        store = Path(tmp) if m * cfg.sim.n_steps > STORE_ABOVE else None
        st = run_replicas(cfg, m, batch=batch, base=base, progress=progress, executor=ex, store=store)
        wall = time.perf_counter() - wall0
        stats = statistics(cfg, st, bound)
        run_dir = new_run_dir(parent, f"mc-{cfg.controller.preset}-s{cfg.sim.seed}-M{m}")
        write_outputs(run_dir, cfg, st, stats, workers=workers, batch=batch, wall=wall)
        del st  # close the maps before the folder goes
    return run_dir, stats


#: Replica × period count above which :func:`montecarlo` keeps Ê[e²], Ê[z²] per replica in
#: memory-mapped files instead of memory (2 × 8 bytes each: 10⁶ ≈ 16 MB).
STORE_ABOVE = 1_000_000


__all__ = ["simulate_batch", "run_replicas", "statistics", "montecarlo", "batched_config", "block_graph"]
