"""Pure formulas of the paper: errors, control laws, weight-update laws and their exact flows.

Every function is vectorized over followers (axis 0 of ``(N,)`` and ``(N, p)``; the flows and
weight laws also broadcast over leading axes, e.g. the backstepping step) and has no state. The *rates* (``*_rate``)
are the paper's right-hand sides, returned as derivatives; the *flows* (``*_flow``) advance the
same linear ODEs exactly over one control period Δt with the inputs (Q, z, u) frozen — the
controller integrates through the flows only (docs/paper-map.md#integration), never by explicit Euler.

Why exact flows: with frozen Q the actor–critic laws are linear with a *scalar* rate
s = QᵀQ ≥ 0, so

.. math::
    \\hat W_c(t+Δt) = e^{-φ_c s Δt}\\,\\hat W_c(t),\\qquad
    (\\hat W_u - \\hat W_c)(t+Δt) = e^{-φ_u s Δt}\\,(\\hat W_u - \\hat W_c)(t)

(the gap g = Ŵ_u − Ŵ_c obeys ġ = −φ_u s g, derived in :func:`actor_critic_flow`), which is
bounded for every node count, whereas explicit Euler multiplies by (1 − φ s Δt) and blows up as
soon as φ s Δt > 2 (e.g. φ_c = 15, Δt = 0.01 and s > 13.3, i.e. a few dozen active nodes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .base import FloatArray

#: ε* of Lemma 1: the root of ε = e^{−(ε+1)} (≈ 0.2785).
EPS_STAR = 0.0
for _ in range(200):  # fixed-point iteration, a contraction (|d/dε e^{−(ε+1)}| < 0.37)
    EPS_STAR = math.exp(-(EPS_STAR + 1.0))
del _


# ------------------------------------------------------------------------------------------
# Errors, eq. (2)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Neighbours:
    """The adjacency 𝒜 as an edge list, built once: neighbour sums Σ_j a_ij x_j in O(E), not O(N²).

    Edge e says follower ``rows[e]`` hears follower ``cols[e]`` with weight ``weights[e]`` = a_ij;
    edges are sorted by receiver, then by sender (``np.nonzero`` order), so each follower's sum
    is accumulated sequentially over its own neighbours in ascending j — the same additions
    whether the graph stands alone or is one block of a block-diagonal (batched) graph.

    Every function below that takes ``adjacency`` accepts either this or the dense ``(N, N)``
    matrix (the dense path is ``A @ x``; both agree to rounding, tests/test_control_laws.py).
    """

    n: int
    rows: npt.NDArray[np.intp]  #: receiver i of each edge, ``(E,)``
    cols: npt.NDArray[np.intp]  #: sender j of each edge, ``(E,)``
    weights: FloatArray  #: a_ij of each edge, ``(E,)``
    unit: bool  #: every a_ij = 1 (the product a_ij x_j is skipped: it is exactly x_j)

    @classmethod
    def from_dense(cls, adjacency: FloatArray) -> "Neighbours":
        """The non-zero entries of a dense ``(N, N)`` adjacency."""
        A = np.asarray(adjacency, float)
        rows, cols = np.nonzero(A != 0)  # the indices of np.nonzero(A), in half its time on a float array
        weights = A[rows, cols]
        return cls(
            n=int(A.shape[0]),
            rows=rows.astype(np.intp),
            cols=cols.astype(np.intp),
            weights=weights,
            unit=bool(np.all(weights == 1.0)),
        )

    def in_degree(self) -> FloatArray:
        """Σ_j a_ij, ``(N,)``."""
        return np.bincount(self.rows, weights=self.weights, minlength=self.n).astype(float, copy=False)

    def sum(self, x: FloatArray) -> FloatArray:
        """Σ_j a_ij x_j for every follower i, ``(N,)`` (x is ``(N,)``)."""
        xj = x[self.cols]
        if not self.unit:
            xj *= self.weights
        return np.bincount(self.rows, weights=xj, minlength=self.n).astype(float, copy=False)

    def sum_both(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(:meth:`sum` of x, :meth:`sum` of y) from one gather and one bincount over the edge list
        doubled (y's edges into bins n … 2n − 1): every bin adds the same terms in the same order."""
        rows2, cols2, weights2 = self._doubled()
        xy = np.concatenate((x, y))[cols2]
        if not self.unit:
            xy *= weights2
        both = np.bincount(rows2, weights=xy, minlength=2 * self.n).astype(float, copy=False)
        return both[: self.n], both[self.n :]

    def _doubled(self) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], FloatArray]:
        doubled = self.__dict__.get("_doubled_edges")
        if doubled is None:
            doubled = (
                np.concatenate((self.rows, self.rows + self.n)),
                np.concatenate((self.cols, self.cols + self.n)),
                np.concatenate((self.weights, self.weights)),
            )
            object.__setattr__(self, "_doubled_edges", doubled)  # a cache on the frozen edge list
        return doubled


def neighbour_sum(adjacency: "FloatArray | Neighbours", x: FloatArray) -> FloatArray:
    """Σ_j a_ij x_j, ``(N,)``, from a :class:`Neighbours` or a dense ``(N, N)`` adjacency."""
    if isinstance(adjacency, Neighbours):
        return adjacency.sum(np.asarray(x, float))
    return np.asarray(adjacency, float) @ np.asarray(x, float)


def in_degree_plus_pinning(adjacency: "FloatArray | Neighbours", pinning: FloatArray) -> FloatArray:
    """η_i = Σ_j a_ij + b_i (below eq. 3), ``(N,)``."""
    if isinstance(adjacency, Neighbours):
        return adjacency.in_degree() + np.asarray(pinning, float)
    return np.asarray(adjacency, float).sum(axis=1) + np.asarray(pinning, float)


def consensus_error(
    y: FloatArray, y_r: float, adjacency: "FloatArray | Neighbours", pinning: FloatArray, eta: FloatArray | None = None
) -> FloatArray:
    """Graph-based tracking error, eq. (2):

    .. math:: z_{i,1} = \\sum_j a_{ij}(y_i - y_j) + b_i (y_i - y_r) = η_i y_i - \\sum_j a_{ij} y_j - b_i y_r

    Args:
        y: follower outputs ``(N,)``; y_r: leader output; adjacency: dense ``(N, N)`` or
            :class:`Neighbours`; pinning ``(N,)``; eta: η (:func:`in_degree_plus_pinning`), if
            already known (it is constant: controllers compute it once).

    Returns:
        z_{i,1}, ``(N,)``. Applied to velocities (ẏ, ẏ_r) it gives ż_{i,1}.
    """
    y = np.asarray(y, float)
    if eta is None:
        eta = in_degree_plus_pinning(adjacency, pinning)
    return eta * y - neighbour_sum(adjacency, y) - pinning * y_r


def neighbourhood_velocity(
    y_dot: FloatArray,
    y_r_dot: float,
    adjacency: "FloatArray | Neighbours",
    pinning: FloatArray,
    eta: FloatArray | None = None,
) -> FloatArray:
    """v_i = (Σ_j a_ij ẏ_j + b_i ẏ_r)/η_i: the velocity follower i's neighbourhood asks for, ``(N,)``.

    It is the known part of ż_{i,1} = η_i ẏ_i − Σ_j a_ij ẏ_j − b_i ẏ_r = η_i (ẏ_i − v_i) (eq. 3
    without h and f). ``adjacency`` and ``eta`` as in :func:`consensus_error`.
    """
    if eta is None:
        eta = in_degree_plus_pinning(adjacency, pinning)
    return (neighbour_sum(adjacency, y_dot) + pinning * y_r_dot) / eta


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Σ_l a_l b_l over the last axis (the RBF nodes l = 1..p), one value per follower.

    An elementwise product and a reduction, so it keeps the memory layout of its inputs: the
    controller stores weights and bases node-major (physically ``(p, N)``, exposed as ``(N, p)``
    views), and there this is p − 1 vector additions over all followers at once.
    """
    return np.add.reduce(a * b, axis=-1)


# ------------------------------------------------------------------------------------------
# Control laws, eqs. (12), (16), (18), (19)
# ------------------------------------------------------------------------------------------


def virtual_control(
    z1: FloatArray,
    eta: FloatArray,
    zeta1: float,
    W_h: FloatArray,
    Q_h: FloatArray,
    W_u: FloatArray | None,
    Q_J: FloatArray | None,
) -> FloatArray:
    """Optimal virtual control, eq. (12):

    .. math:: \\hat u^*_{i,1} = -\\frac{1}{η_i}\\left(ζ_{i,1} z_{i,1} + \\hat W_{h_{i,1}}^T Q_{h_{i,1}}
              + \\tfrac12 \\hat W_{u_{i,1}}^T Q_{J_{i,1}}\\right)

    Args:
        z1, eta: ``(N,)``; W_h, Q_h: ``(N, p)``; W_u, Q_J: ``(N, p)``, or ``None`` to drop the
        actor term (the non-optimal baseline).
    """
    if W_u is not None:
        assert Q_J is not None, "the actor term needs Q_J"
    return virtual_control_of(z1, eta, zeta1, _dot(W_h, Q_h), None if W_u is None else _dot(W_u, Q_J))  # type: ignore[arg-type]


def virtual_control_of(
    z1: FloatArray, eta: FloatArray, zeta1: float, h: FloatArray, actor: FloatArray | None
) -> FloatArray:
    """Eq. (12) from the network outputs h = Ŵ_hᵀQ_h and actor = Ŵ_uᵀQ_J (``None``: no actor term),
    ``(N,)`` each — :func:`virtual_control` with the dot products already taken (the same bits)."""
    inner = zeta1 * z1 + h
    if actor is not None:
        inner = inner + 0.5 * actor
    return -inner / eta


def optimal_control(
    zn: FloatArray, zeta_n: float, W_h: FloatArray, Q_h: FloatArray, W_u: FloatArray | None, Q_J: FloatArray | None
) -> FloatArray:
    """Optimal control of the last step, eq. (16):

    .. math:: u_i^* = -ζ_{i,n} z_{i,n} - \\hat W_{h_{i,n}}^T Q_{h_{i,n}} - \\tfrac12 \\hat W_{u_{i,n}}^T Q_{J_{i,n}}

    ``W_u = None`` drops the actor term (non-optimal baseline). Shapes as :func:`virtual_control`.
    """
    if W_u is not None:
        assert Q_J is not None, "the actor term needs Q_J"
    return optimal_control_of(zn, zeta_n, _dot(W_h, Q_h), None if W_u is None else _dot(W_u, Q_J))  # type: ignore[arg-type]


def optimal_control_of(zn: FloatArray, zeta_n: float, h: FloatArray, actor: FloatArray | None) -> FloatArray:
    """Eq. (16) from the network outputs (as :func:`virtual_control_of`; the same bits as :func:`optimal_control`)."""
    out = -zeta_n * zn - h
    if actor is not None:
        out = out - 0.5 * actor
    return out


def kappa_static(u_star: FloatArray, zn: FloatArray, lam_bar: float, upsilon: float) -> FloatArray:
    """ETC candidate of the fixed-threshold regime, eq. (18):

    .. math:: κ_i = u_i^* - \\bar λ_i \\tanh(\\bar λ_i z_{i,n} / Υ_i)
    """
    return u_star - lam_bar * np.tanh(lam_bar * zn / upsilon)


def kappa_dynamic(u_star: FloatArray, zn: FloatArray, rho: float, rho_bar: float, upsilon: float) -> FloatArray:
    """ETC candidate of the relative-threshold regime, eq. (19), literally:

    .. math:: κ_i = -(1+ϱ_i)\\left(u_i^* \\tanh(u_i^* z_{i,n}/Υ_i) + \\bar ϱ_i \\tanh(\\bar ϱ_i z_{i,n}/Υ_i)\\right)

    Note the sign structure: u* tanh(u* z/Υ) ≈ |u*| sign(z) once |u* z| ≫ Υ, so
    κ ≈ −(1+ϱ)(|u*| + ϱ̄) sign(z_{i,n}). The law always opposes z_{i,n} (z κ ≤ 0, which is what
    the Lyapunov argument of eq. (25) uses) but it throws away the sign of u*: it cannot push
    *with* z_{i,n} when u* asks for it (feed-forward, gravity). It is the relative-threshold law
    of Xing et al. (IEEE TAC 2017), where it is sign-correct for the same reason.
    """
    return -(1.0 + rho) * (u_star * np.tanh(u_star * zn / upsilon) + rho_bar * np.tanh(rho_bar * zn / upsilon))


def kappa_dynamic_signed(u_star: FloatArray, zn: FloatArray, rho: float, rho_bar: float, upsilon: float) -> FloatArray:
    """Alternative reading of eq. (19) (``dynamic_law = "signed"``), NOT the paper's literal formula:

    .. math:: κ_i = (1+ϱ_i)\\,u_i^* - (1+ϱ_i)\\,\\bar ϱ_i \\tanh(\\bar ϱ_i z_{i,n}/Υ_i)

    An engineering variant, not derived from the paper: it keeps the sign of u* (so it can supply
    feed-forward and gravity torque) and the robustifying tanh term of eq. (19), and gives up
    z_{i,n} κ_i ≤ 0, which the literal law guarantees and the proof's eq. (25) uses — the paper's
    stability argument does not cover it (docs/paper-map.md#eq19).
    """
    return (1.0 + rho) * (u_star - rho_bar * np.tanh(rho_bar * zn / upsilon))


def _shape(c: Any) -> tuple[int, ...]:
    """np.shape(c), without its Python-level cost for the arrays and floats of the hot path."""
    if isinstance(c, np.ndarray):
        return c.shape
    return () if isinstance(c, (float, int)) else np.shape(c)


def kappa_both(
    u_star: FloatArray, zn: FloatArray, lam_bar: float, rho: float, rho_bar: float, upsilon: float, signed: bool
) -> FloatArray:
    """Both ETC candidates, ``(2, N)``: row 0 :func:`kappa_static` (eq. 18), row 1
    :func:`kappa_dynamic` (eq. 19; ``signed``: :func:`kappa_dynamic_signed`), the same bits.

    Every tanh argument is formed in the same order as in those functions (gain · z_n, then / Υ)
    and the two or three tanh of a period are one call; the constants may be per-follower ``(N,)``.
    """
    u_star, zn = np.asarray(u_star, float), np.asarray(zn, float)
    shapes = {u_star.shape, zn.shape} | {_shape(c) for c in (lam_bar, rho_bar, upsilon)}
    shapes.discard(())
    # the common case, one shape (or all scalars), without np.broadcast_shapes' Python-level cost
    shape = next(iter(shapes)) if len(shapes) == 1 else () if not shapes else np.broadcast_shapes(*shapes)
    gain = np.empty((2 if signed else 3, *shape))  # (λ̄, ϱ̄[, u*]) row by row
    gain[0], gain[1] = lam_bar, rho_bar
    if not signed:
        gain[2] = u_star
    t = np.multiply(gain, zn)
    np.divide(t, upsilon, t)
    np.tanh(t, t)
    np.multiply(gain, t, t)  # λ̄ tanh(λ̄ z/Υ), ϱ̄ tanh(ϱ̄ z/Υ)[, u* tanh(u* z/Υ)]
    out = np.empty((2, *shape))
    np.subtract(u_star, t[0], out[0])
    if signed:
        out[1] = (1.0 + rho) * (u_star - t[1])
    else:
        out[1] = -(1.0 + rho) * (t[2] + t[1])
    return out


def threshold_static(lam: float, u: FloatArray) -> FloatArray:
    """Fixed threshold of eq. (17): next event when |π_i| ≥ λ_i, ``(N,)``."""
    return np.full(np.shape(u), float(lam))


def threshold_dynamic(u: FloatArray, rho: float, lam_star: float) -> FloatArray:
    """Relative threshold of eq. (17): next event when |π_i| ≥ ϱ_i |u_i| + λ*_i, ``(N,)``."""
    return rho * np.abs(u) + lam_star


# ------------------------------------------------------------------------------------------
# Weight-update laws: rates (eqs. 12, 13, 14, 16)
# ------------------------------------------------------------------------------------------


def actor_rate(W_u: FloatArray, W_c: FloatArray, Q_J: FloatArray, phi_u: float, phi_c: float) -> FloatArray:
    """Actor law, eq. (12)/(16):

    .. math:: \\dot{\\hat W}_u = -Q_J^T Q_J \\left(φ_u (\\hat W_u - \\hat W_c) + φ_c \\hat W_c\\right)

    Shapes: W_u, W_c, Q_J ``(N, p)``; Q_JᵀQ_J is a scalar per follower.
    """
    s = _dot(Q_J, Q_J)[..., None]
    return -s * (phi_u * (W_u - W_c) + phi_c * W_c)


def critic_rate(W_c: FloatArray, Q_J: FloatArray, phi_c: float) -> FloatArray:
    """Critic law, eq. (13)/(16): :math:`\\dot{\\hat W}_c = -φ_c Q_J^T Q_J \\hat W_c`, ``(N, p)``."""
    s = _dot(Q_J, Q_J)[..., None]
    return -phi_c * s * W_c


def identifier_rate(W_h: FloatArray, Q_h: FloatArray, z: FloatArray, delta: float, sigma: float) -> FloatArray:
    """Identifier law, eq. (14)/(16): :math:`\\dot{\\hat W}_h = δ (Q_h z^3 - σ \\hat W_h)`, ``(N, p)``."""
    return delta * (Q_h * (z**3)[..., None] - sigma * W_h)


def lowpass_rate(u_f: FloatArray, u: FloatArray, omega_f: float) -> FloatArray:
    """First-order low-pass filter (docs/paper-map.md#lowpass, not written in the paper):
    :math:`\\dot u_f = ω_f (u - u_f)`."""
    return omega_f * (u - u_f)


# ------------------------------------------------------------------------------------------
# Exact flows over one control period (the one place that integrates)
# ------------------------------------------------------------------------------------------


def actor_critic_flow(
    W_u: FloatArray, W_c: FloatArray, Q_J: FloatArray, phi_u: float, phi_c: float, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Exact solution of the actor and critic laws over Δt with Q_J frozen.

    With s = Q_JᵀQ_J and the gap g = Ŵ_u − Ŵ_c:

    .. math::
        \\dot g = \\dot{\\hat W}_u - \\dot{\\hat W}_c
               = -s(φ_u g + φ_c \\hat W_c) + φ_c s \\hat W_c = -φ_u s\\, g

    so :math:`\\hat W_c ← e^{-φ_c s Δt}\\hat W_c`, :math:`g ← e^{-φ_u s Δt} g`, Ŵ_u = Ŵ_c + g.

    Returns:
        (Ŵ_u, Ŵ_c) at t + Δt, each ``(N, p)``.
    """
    s = _dot(Q_J, Q_J)[..., None]
    gap = np.exp(-phi_u * s * dt) * (W_u - W_c)
    W_c_new = np.exp(-phi_c * s * dt) * W_c
    return W_c_new + gap, W_c_new


def actor_critic_flow_into(
    W_u: FloatArray, W_c: FloatArray, gap: FloatArray, Q_J: FloatArray, phi_u: float, phi_c: float, dt: float
) -> None:
    """:func:`actor_critic_flow` in place, the same bits: ``gap`` must hold Ŵ_u − Ŵ_c on entry;
    Ŵ_c, the gap and Ŵ_u (= Ŵ_c + gap) are overwritten with their values at t + Δt.

    All three may be views (the controller's node-major weights); the two decay factors
    e^{−φ s Δt} come from one multiply and one ``exp`` (−φ s Δt is formed in the same order).
    """
    s = _dot(Q_J, Q_J)
    rates = np.multiply.outer(np.array([-phi_u, -phi_c]), s)  # (−φ_u s, −φ_c s), as −φ * s
    rates *= dt
    decay = np.exp(rates, rates)[..., None]
    np.multiply(gap, decay[0], gap)
    np.multiply(W_c, decay[1], W_c)
    np.add(W_c, gap, W_u)


def identifier_flow(
    W_h: FloatArray, Q_h: FloatArray, z: FloatArray, delta: float, sigma: float, dt: float
) -> FloatArray:
    """Exact solution of eq. (14) over Δt with Q_h and z frozen:

    .. math:: \\hat W_h ← e^{-δσΔt}\\hat W_h + \\frac{1 - e^{-δσΔt}}{σ} Q_h z^3
              \\quad(σ = 0:\\ \\hat W_h + δΔt\\, Q_h z^3)
    """
    forcing = Q_h * (z**3)[..., None]
    if sigma == 0.0:
        return W_h + delta * dt * forcing
    decay = math.exp(-delta * sigma * dt)
    return decay * W_h + (-math.expm1(-delta * sigma * dt) / sigma) * forcing


def identifier_flow_into(
    W_h: FloatArray,
    Q_h: FloatArray,
    z: FloatArray,
    delta: float,
    sigma: float,
    dt: float,
    scratch: FloatArray,
    power: int = 3,
) -> None:
    """:func:`identifier_flow` in place (``W_h`` overwritten, the same bits); ``scratch`` is an
    array of ``W_h``'s shape for the forcing term. ``power`` = 1 gives the gradient law
    Ŵ̇ = δ(Q z − σŴ) (and, with z the normalized equation error, the prediction law of
    :mod:`.identifier`); 3 is eq. (14)."""
    forcing = np.multiply(Q_h, (z if power == 1 else z**power)[..., None], scratch)
    if sigma == 0.0:
        np.multiply(forcing, delta * dt, forcing)
    else:
        np.multiply(W_h, math.exp(-delta * sigma * dt), W_h)
        np.multiply(forcing, -math.expm1(-delta * sigma * dt) / sigma, forcing)
    np.add(W_h, forcing, W_h)


def lowpass_flow(u_f: FloatArray, u: FloatArray, omega_f: float, dt: float) -> FloatArray:
    """Exact solution of u̇_f = ω_f (u − u_f) over Δt with u held (zero-order hold):
    :math:`u_f ← u + (u_f - u) e^{-ω_f Δt}`."""
    return u + (u_f - u) * math.exp(-omega_f * dt)


def euler_step(W: FloatArray, rate: FloatArray, dt: float) -> FloatArray:
    """Explicit Euler W + Δt·Ẇ — NOT used by the controllers; kept to show (in tests) why the
    exact flows are needed."""
    return W + dt * rate
