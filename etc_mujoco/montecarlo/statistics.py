"""Statistics across replicas (mean, standard error, quantiles per period, computed in blocks of
periods) and the mean-square verdict."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import RunConfig
from .replicas import BatchStats

FloatArray = npt.NDArray[np.float64]

#: Quantiles of the bands.
Q_LO, Q_HI = 0.05, 0.95


#: Control periods per block when the statistics over replicas are computed: each block copies
#: (M, STAT_COLUMNS) values at most (10,000 seeds: 20 MB), whatever the horizon.
STAT_COLUMNS = 256


def statistics(cfg: RunConfig, st: BatchStats, bound: float, *, columns: int = STAT_COLUMNS) -> dict[str, Any]:
    """Mean, standard error and 5/50/95 % quantiles over replicas; the mean-square verdict.

    Computed ``columns`` periods at a time (every statistic is per period, so the blocks give
    the same bits as the whole array at once: tests/system/test_scale.py)."""
    steps = cfg.sim.n_steps
    t = np.arange(steps) * cfg.sim.control_dt
    ok = ~st.diverged
    out: dict[str, Any] = {"t": t}
    for name, arr in (("e2", st.e2), ("z2", st.z2)):
        out[name] = _per_period(arr, ok, steps, max(1, columns))
    T = cfg.metrics.settle_after
    after = t >= T
    window, w1, w2 = _growth_window(cfg, t)
    m = len(st.replicas)
    n_div = int(st.diverged.sum())
    v: dict[str, Any] = {
        "replicas": m,
        "diverged": n_div,
        "settle_after": T,
        "bound": bound,
        "growth_window": window,
        "duration": cfg.sim.duration,
        "samples_after": int(after.sum()),
        "leader": cfg.leader.shape,
        "within_bound": float(np.mean(st.max_e <= bound)) if after.any() else float("nan"),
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
    v["value_rate"] = _dist(st.value_rate[ok])
    v["rms_error_after"] = _dist(st.rms[ok])
    v["rate_per_follower"] = [_dist(st.rate[ok][:, i]) for i in range(st.rate.shape[1])]
    v["value_rate_per_follower"] = [_dist(st.value_rate[ok][:, i]) for i in range(st.rate.shape[1])]
    v["rms_per_follower"] = [_dist(st.rms[ok][:, i]) for i in range(st.rms.shape[1])]
    v["verdict"] = verdict(v)
    out["verdict"] = v
    return out


def _per_period(arr: Any, ok: npt.NDArray[np.bool_], steps: int, columns: int) -> dict[str, FloatArray]:
    """Mean, standard error and quantiles over the replicas that did not diverge, per period,
    ``columns`` periods at a time."""
    res = {k: np.empty(steps) for k in ("mean", "sem", "q05", "q50", "q95")}
    for c0 in range(0, steps, columns):
        sl = slice(c0, min(steps, c0 + columns))
        a = np.asarray(arr[:, sl])[ok] if ok.any() else np.full((1, sl.stop - sl.start), np.nan)
        res["mean"][sl] = a.mean(axis=0)
        res["sem"][sl] = a.std(axis=0, ddof=1) / math.sqrt(a.shape[0]) if a.shape[0] > 1 else 0.0
        for q, key in ((Q_LO, "q05"), (0.5, "q50"), (Q_HI, "q95")):
            res[key][sl] = np.quantile(a, q, axis=0)
    return res


def _growth_window(
    cfg: RunConfig, t: npt.NDArray[np.floating]
) -> tuple[list[float], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """The growth test's window [start, mid, end] and its two halves as masks over ``t``.

    It compares the two halves of the last stretch without a structural change: after the
    transient, and after the fault onset plus one more transient if it falls inside. Fewer than 4
    periods after the transient: no window (it would run backwards), empty halves, no verdict."""
    dt, T, duration = cfg.sim.control_dt, cfg.metrics.settle_after, cfg.sim.duration
    onsets = [x for x in cfg.per_follower("disturbance", "fault_t0") if x < duration] if cfg.disturbance.fault else []
    t_start = max([T] + [x + T for x in onsets])
    if t_start > duration - 4 * dt:
        t_start = T
    mid = t_start + 0.5 * (duration - t_start)
    if t_start > duration - 4 * dt:
        empty = np.zeros(t.shape, bool)
        return [], empty, empty
    return [float(t_start), float(mid), float(duration)], (t >= t_start) & (t < mid), t >= mid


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
    """One honest sentence on mean-square boundedness from the numbers in ``v``; "NOT JUDGED"
    when the horizon leaves no window after the transient (tests/system/test_hostile_results.py)."""
    m, n_div = v["replicas"], v["diverged"]
    horizon = "over the simulated horizon only (a finite run cannot prove *ultimate* boundedness)"
    if n_div:
        return f"AGAINST: {n_div} of {m} runs diverged, so E[z²] is not bounded for this scenario."
    g = v["growth_z2"]
    w = v["growth_window"]
    if not w:
        return (
            f"NOT JUDGED: the runs end at {v['duration']:g} s with {v['samples_after']} control period(s) after "
            f"the transient (t ≥ {v['settle_after']:g} s, metrics.settle_after); at least 4 are needed to "
            "judge boundedness in mean square. Run longer, or lower metrics.settle_after."
        )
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


__all__ = ["statistics", "verdict", "STAT_COLUMNS", "GROWTH_LIMIT", "Q_LO", "Q_HI"]
