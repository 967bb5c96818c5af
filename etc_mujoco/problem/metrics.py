"""Scores of a run (paper Sec. IV): counts, rates, integrals, settling, K_u.

All integrals are left Riemann sums over the control periods, ∫ x² dt ≈ Σ_k x_k² Δt, which is
exact for the zero-order-held control u and first-order for the sampled error.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def integral_sq(x: FloatArray, dt: float) -> FloatArray:
    """∫_0^T x(t)² dt per column, ``(K, N)`` → ``(N,)``."""
    return (np.asarray(x) ** 2).sum(axis=0) * dt


def rms_after(t: FloatArray, e: FloatArray, after: float) -> FloatArray:
    """RMS of e over t ≥ ``after`` per column (NaN when no sample is that late)."""
    sel = np.asarray(t) >= after - 1e-12
    if not np.any(sel):
        return np.full(np.shape(e)[1], np.nan)
    return np.sqrt(np.mean(np.asarray(e)[sel] ** 2, axis=0))


def max_abs_after(t: FloatArray, e: FloatArray, after: float) -> FloatArray:
    sel = np.asarray(t) >= after - 1e-12
    if not np.any(sel):
        return np.full(np.shape(e)[1], np.nan)
    return np.abs(np.asarray(e)[sel]).max(axis=0)


def settling_time(t: FloatArray, e: FloatArray, band: float) -> FloatArray:
    """First time after which |e| stays within ``band`` to the end, per column (NaN: never).

    .. math:: t_s = \\min\\{τ : |e(t)| ≤ \\text{band}\\ \\forall t ≥ τ\\}
    """
    t = np.asarray(t)
    out = np.full(np.shape(e)[1], np.nan)
    outside = ~(np.abs(np.asarray(e)) <= band)  # (K, N); NaN counts as outside
    if outside.shape[0] == 0:
        return out
    ever = outside.any(axis=0)
    after = outside.shape[0] - np.argmax(outside[::-1], axis=0)  # one past each column's last outside row
    out[~ever] = t[0] if t.size else np.nan
    ok = ever & (after < t.size)
    out[ok] = t[after[ok]]
    return out


def per_follower(
    t: FloatArray, e: FloatArray, u: FloatArray, *, dt: float, settle_after: float, band: float
) -> dict[str, list[float]]:
    """The per-follower tracking and effort numbers of ``summary.json``."""
    n = np.shape(e)[1]
    if np.size(t) == 0:
        nan = [float("nan")] * n
        return {
            k: nan for k in ("rms_error_after", "max_error_after", "int_e2", "int_u2", "max_abs_u", "settling_time")
        }
    return {
        "rms_error_after": rms_after(t, e, settle_after).tolist(),
        "max_error_after": max_abs_after(t, e, settle_after).tolist(),
        "int_e2": integral_sq(e, dt).tolist(),
        "int_u2": integral_sq(u, dt).tolist(),
        "max_abs_u": np.abs(u).max(axis=0).tolist(),
        "settling_time": settling_time(t, e, band).tolist(),
    }


# --------------------------------------------------------------------------------------------
# Event statistics and the paper's benchmark-normalised index K_u (Sec. IV, Table I)
# --------------------------------------------------------------------------------------------


def _ratio(num: npt.ArrayLike, den: npt.ArrayLike) -> FloatArray:
    """num / den elementwise, NaN where den = 0."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    out = np.full(np.broadcast(num, den).shape, np.nan)
    np.divide(num, den, out=out, where=den != 0)
    return out


def rate(events: npt.ArrayLike, continuous: npt.ArrayLike) -> FloatArray:
    """Saved fraction of controller updates (Table I's rate, also K_trigger).

    .. math:: \\text{Rate} = \\frac{\\text{continuous counts} - \\text{hybrid counts}}{\\text{continuous counts}}

    A fraction in [0, 1] (the paper prints it ×100 %); NaN where continuous = 0.
    """
    events, continuous = np.asarray(events, float), np.asarray(continuous, float)
    return _ratio(continuous - events, continuous)


def cumulative_integral_sq(x: FloatArray, dt: float) -> FloatArray:
    """Running ∫_0^{t_k+Δt} x² dt per column, ``(K, N)`` → ``(K, N)``; the last row is :func:`integral_sq`.

    .. math:: I_k = \\sum_{j \\le k} x_j^2 \\, Δt
    """
    return np.cumsum(np.asarray(x, float) ** 2, axis=0) * dt


def k_terms(
    *,
    events: npt.ArrayLike,
    continuous: npt.ArrayLike,
    int_e2: npt.ArrayLike,
    int_e2_continuous: npt.ArrayLike,
    int_u2: npt.ArrayLike,
    int_u2_continuous: npt.ArrayLike,
    alpha: float,
    beta: float,
    gamma: float,
) -> dict[str, FloatArray]:
    """The paper's K terms of an ETC run against the continuous benchmark, per follower.

    .. math::
        K_\\text{trigger} = \\frac{n_\\text{cont} - n_\\text{ETC}}{n_\\text{cont}}, \\quad
        K_\\text{track} = \\frac{\\int e^2|_\\text{ETC}}{\\int e^2|_\\text{cont}}, \\quad
        K_\\text{control} = \\frac{\\int u^2|_\\text{ETC}}{\\int u^2|_\\text{cont}}, \\\\
        K_u = α K_\\text{trigger} + β K_\\text{track} + γ K_\\text{control}

    All arguments broadcast (scalars or ``(N,)``); a zero denominator gives NaN.
    """
    kt = rate(events, continuous)
    ktr = _ratio(int_e2, int_e2_continuous)
    kc = _ratio(int_u2, int_u2_continuous)
    return {"K_trigger": kt, "K_track": ktr, "K_control": kc, "K_u": alpha * kt + beta * ktr + gamma * kc}


def k_u_series(
    *,
    triggered: npt.ArrayLike,
    e: FloatArray,
    u: FloatArray,
    e_continuous: FloatArray,
    u_continuous: FloatArray,
    dt: float,
    alpha: float,
    beta: float,
    gamma: float,
    triggered_continuous: npt.ArrayLike | None = None,
) -> dict[str, FloatArray]:
    """The time-varying K terms from cumulative counts and integrals, each ``(K, N)``.

    Row k uses everything up to and including period k:

    .. math::
        K_\\text{trigger}(t_k) = \\frac{n_\\text{cont}(t_k) - n_\\text{ETC}(t_k)}{n_\\text{cont}(t_k)},\\quad
        K_\\text{track}(t_k) = \\frac{\\sum_{j\\le k} e_j^2|_\\text{ETC}}{\\sum_{j\\le k} e_j^2|_\\text{cont}},\\ \\ldots

    with n(t_k) the events in periods 0…k; without ``triggered_continuous`` the benchmark counts
    one update per period, n_cont(t_k) = k + 1. The last row equals :func:`k_terms` of the totals.
    """
    trig = np.asarray(triggered, bool)
    n_etc = np.cumsum(trig, axis=0)
    if triggered_continuous is None:
        n_cont = np.broadcast_to(np.arange(1, trig.shape[0] + 1)[:, None], trig.shape)
    else:
        n_cont = np.cumsum(np.asarray(triggered_continuous, bool), axis=0)
    return k_terms(
        events=n_etc,
        continuous=n_cont,
        int_e2=cumulative_integral_sq(e, dt),
        int_e2_continuous=cumulative_integral_sq(e_continuous, dt),
        int_u2=cumulative_integral_sq(u, dt),
        int_u2_continuous=cumulative_integral_sq(u_continuous, dt),
        alpha=alpha,
        beta=beta,
        gamma=gamma,
    )


def fraction_in_band(t: FloatArray, x: FloatArray, lo: float, hi: float, after: float) -> FloatArray:
    """Fraction of the samples with t ≥ ``after`` where lo ≤ x ≤ hi, per column (NaN: no sample).

    For K_u(t) the paper's band is [0.9, 1.1] after about 5 s. NaN samples count as outside.
    """
    t, x = np.asarray(t), np.asarray(x, float)
    sel = t >= after - 1e-12
    if x.ndim == 1:
        x = x[:, None]
    if not np.any(sel):
        return np.full(x.shape[1], np.nan)
    inside = (x[sel] >= lo) & (x[sel] <= hi)
    return inside.mean(axis=0)


def min_gaps(times: list[float], fired: list[npt.NDArray[np.bool_]], n: int) -> list[float | None]:
    """The shortest time between two events of each of ``n`` followers [s] (None: fewer than two),
    from the period times and each period's ``(N,)`` event mask: every follower's consecutive
    differences in one subtraction (the doubles np.diff of its event times gives) and their minimum
    per follower (exact), without a loop over followers."""
    out: list[float | None] = [None] * n
    if not fired:
        return out
    who, when = np.nonzero(np.asarray(fired).T)  # follower-major, times ascending
    t_ev = np.asarray(times)[when]
    same = who[1:] == who[:-1]
    gaps = np.full(n, np.inf)
    np.minimum.at(gaps, who[1:][same], (t_ev[1:] - t_ev[:-1])[same])
    for i in np.flatnonzero(np.bincount(who, minlength=n) > 1).tolist():
        out[i] = float(gaps[i])
    return out


def inter_event_intervals(event_times: npt.ArrayLike) -> FloatArray:
    """Gaps t_{s+1} − t_s between consecutive events of one follower [s], ``(n_events − 1,)``."""
    return np.diff(np.asarray(event_times, float))


def inter_event_stats(event_times: npt.ArrayLike) -> dict[str, float]:
    """Minimum, median, mean and maximum inter-event time of one follower [s] (NaN: < 2 events).

    A positive minimum over a run is the simulation-side evidence against Zeno behaviour.
    """
    gaps = inter_event_intervals(event_times)
    if gaps.size == 0:
        nan = float("nan")
        return {"min": nan, "median": nan, "mean": nan, "max": nan, "n_intervals": 0}
    return {
        "min": float(gaps.min()),
        "median": float(np.median(gaps)),
        "mean": float(gaps.mean()),
        "max": float(gaps.max()),
        "n_intervals": int(gaps.size),
    }


def errors_after_settling(t: FloatArray, e: FloatArray, band: float) -> dict[str, FloatArray]:
    """Settling time into ``band`` (enter and stay) and the RMS / max |e| from then on, per column.

    All three are NaN for a follower that never stays inside the band.
    """
    t, e = np.asarray(t), np.asarray(e, float)
    ts = settling_time(t, e, band)
    rms = np.full(e.shape[1], np.nan)
    mx = np.full(e.shape[1], np.nan)
    for i, tsi in enumerate(ts):
        if np.isfinite(tsi):
            sel = t >= tsi - 1e-12
            rms[i] = np.sqrt(np.mean(e[sel, i] ** 2))
            mx[i] = np.abs(e[sel, i]).max()
    return {"settling_time": ts, "rms_after_settling": rms, "max_after_settling": mx}


def pareto_front(cost: npt.ArrayLike, benefit: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Mask of the non-dominated points when ``cost`` is minimised and ``benefit`` maximised.

    Point p is dominated when some q has cost_q ≤ cost_p and benefit_q ≥ benefit_p with at least
    one strict. Non-finite points are never on the front. (Here cost = RMS tracking error,
    benefit = event savings.)
    """
    c, b = np.asarray(cost, float), np.asarray(benefit, float)
    ok = np.isfinite(c) & np.isfinite(b)
    on = ok.copy()
    for i in np.flatnonzero(ok):
        better = ok & (c <= c[i]) & (b >= b[i]) & ((c < c[i]) | (b > b[i]))
        if np.any(better):
            on[i] = False
    return on


# --------------------------------------------------------------------------------------------
# Did it track? (summary.json "tracked", the run's closing line)
# --------------------------------------------------------------------------------------------

#: Above this share of the run saturated, saturation is named as the likely cause of not tracking.
SATURATION_CAUSE = 0.2
#: Above this ratio of RMS injected disturbance to the peak force the reference needs, the disturbance is named.
DISTURBANCE_CAUSE = 0.5


def reference_amplitude(t: FloatArray, y_r: FloatArray, after: float) -> float:
    """Half the peak-to-peak of y_r over t ≥ ``after`` (all of it when nothing is that late); 0 if empty."""
    t, y_r = np.asarray(t), np.asarray(y_r)
    sel = t >= after - 1e-12
    y = y_r[sel] if np.any(sel) else y_r
    return float(0.5 * (np.max(y) - np.min(y))) if y.size else 0.0


def tracking_verdict(
    rms: npt.ArrayLike, amplitude: float, rel_band: float, abs_band: float, diverged: npt.ArrayLike
) -> tuple[list[bool], float]:
    """Per follower: tracked ⇔ not diverged and RMS e after the settle time ≤ rel_band · A (A the
    reference amplitude; ``abs_band`` when the reference is constant). Returns (tracked, band)."""
    band = rel_band * amplitude if amplitude > 1e-12 else abs_band
    rms = np.asarray(rms, float)
    ok = np.isfinite(rms) & (rms <= band) & ~np.asarray(diverged, bool)
    return [bool(x) for x in ok], float(band)


def rms_after_cols(t: FloatArray, x: FloatArray, after: float) -> FloatArray:
    """RMS per column over t ≥ ``after`` (all rows when none is that late)."""
    t, x = np.asarray(t), np.asarray(x)
    sel = t >= after - 1e-12
    rows = x[sel] if np.any(sel) else x
    return np.sqrt(np.mean(rows**2, axis=0)) if rows.size else np.zeros(np.shape(x)[1])


#: Below this ratio of the peak applied control force to the peak force the reference needs, the
#: controller's output is named as too small.
CONTROL_CAUSE = 0.1


#: Above this share of the periods after the settle time at the joint's range limit, the limit is named.
LIMIT_CAUSE = 0.05


def likely_cause(
    saturated_share: float,
    disturbance_share: float,
    control_share: float,
    diverged: bool,
    *,
    need_share: float = 0.0,
    limit_share: float = 0.0,
    others: bool = False,
) -> tuple[str, float]:
    """The most likely reason a follower did not track: (kind, its number). In this order: it
    diverged; the reference needs more than the actuator's force limit (``need_share`` > 1: the
    pre-run check said so); it was saturated more than SATURATION_CAUSE of the time; its peak
    control force stayed below CONTROL_CAUSE of the peak force the reference needs; the injected
    disturbance (RMS) exceeds DISTURBANCE_CAUSE of that force; the joint sat at its range limit
    more than LIMIT_CAUSE of the time; other joints of its model move with it (``others``);
    else the controller's gains or thresholds. :data:`CAUSES` words them (tests/test_diagnosis.py
    provokes each)."""
    checks = (
        ("diverged", diverged, 0.0),
        ("actuator", need_share > 1.0, need_share),
        ("saturated", saturated_share > SATURATION_CAUSE, saturated_share),
        ("weak", control_share < CONTROL_CAUSE, control_share),
        ("disturbance", disturbance_share > DISTURBANCE_CAUSE, disturbance_share),
        ("limit", limit_share > LIMIT_CAUSE, limit_share),
        ("others", others, 0.0),
    )
    return next(((kind, value) for kind, hit, value in checks if hit), ("gains", 0.0))


#: How each kind of :func:`likely_cause` is said; ``{v}`` is the share(s) in per cent.
CAUSES = {
    "diverged": "diverged",
    "actuator": "the reference needs {v} % of the actuator's force limit (the actuator is too weak for it: "
    "lower leader.amplitude or leader.frequency)",
    "saturated": "saturated {v} % of the time (the actuator is too weak for this reference: lower leader.amplitude)",
    "weak": "the control force peaks at {v} % of the force the reference needs (the gains are far too small "
    "for this model)",
    "disturbance": "the injected disturbance (RMS) is {v} % of the force the reference needs (--set "
    "disturbance.wiener_intensity=<smaller> or --no-noise)",
    "limit": "the joint sat at its range limit {v} % of the time (lower leader.amplitude or move leader.offset "
    "away from the limit)",
    "others": "other joints of the model move with it and load it (scene.others = hold or passive): "
    "--set scene.others=lock",
    "gains": "neither saturated, diverged, overwhelmed by the disturbance, at a joint limit nor moved by other "
    "joints: the controller's gains or thresholds",
}


def say_cause(kind: str, values: list[float]) -> str:
    """:data:`CAUSES` with the per-follower shares as one number or a range."""
    pct = sorted(100 * v for v in values)
    v = f"{pct[0]:.2g}" if pct[-1] - pct[0] < 0.05 * max(abs(pct[-1]), 1e-9) else f"{pct[0]:.2g}–{pct[-1]:.2g}"
    return CAUSES[kind].format(v=v)
