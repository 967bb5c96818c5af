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
    inside = np.abs(np.asarray(e)) <= band
    for i in range(inside.shape[1]):
        outside = np.flatnonzero(~inside[:, i])
        if outside.size == 0:
            out[i] = t[0] if t.size else np.nan
        elif outside[-1] + 1 < t.size:
            out[i] = t[outside[-1] + 1]
    return out


def per_follower(t: FloatArray, e: FloatArray, u: FloatArray, *, dt: float, settle_after: float,
                 band: float) -> dict[str, list[float]]:
    """The per-follower tracking and effort numbers of ``summary.json``."""
    n = np.shape(e)[1]
    if np.size(t) == 0:
        nan = [float("nan")] * n
        return {k: nan for k in ("rms_error_after", "max_error_after", "int_e2", "int_u2", "max_abs_u",
                                 "settling_time")}
    return {
        "rms_error_after": rms_after(t, e, settle_after).tolist(),
        "max_error_after": max_abs_after(t, e, settle_after).tolist(),
        "int_e2": integral_sq(e, dt).tolist(),
        "int_u2": integral_sq(u, dt).tolist(),
        "max_abs_u": np.abs(u).max(axis=0).tolist(),
        "settling_time": settling_time(t, e, band).tolist(),
    }
