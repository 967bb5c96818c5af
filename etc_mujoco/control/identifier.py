"""The identifier's options beyond eq. (14): its law, its basis and a learned input gain.

The paper's identifier (eq. 14) estimates h*_{i,k} with ĥ_k = Ŵ_h,kᵀQ_h,k and the law
Ŵ̇_h = δ(Q_h z³ − σŴ_h). With Q and z frozen it settles at Q z³/σ, so σ sets the size of ĥ and
the basis (nodes on the diagonal, docs/paper-map.md#rbf) caps what any weights can explain
(docs/paper-map.md#learning-study). The options here (``ControllerConfig``):

* ``identifier_law`` — what drives every identifier weight of step k, with regressor φ
  (the RBF vector Q_h,k, the linear terms below, the gain regressor):

  - ``paper``: eq. (14), :math:`\\dot{\\hat W} = δ(φ z_k^3 − σ\\hat W)`;
  - ``gradient``: the standard Lyapunov gradient law :math:`\\dot{\\hat W} = δ(φ z_k − σ\\hat W)`
    (δ is its gain Γ, the same for every weight);
  - ``prediction``: a normalized gradient on the equation error of the last step,
    :math:`\\dot{\\hat W} = δ(φ ε/(1 + φᵀφ) − σ\\hat W)` with
    ε = (z_n(t+Δt) − z_n(t))/Δt − (ĥ_n + u − ff) = h*_n − ĥ_n averaged over the period (eq. 15's
    ż_n = u − ff + h*_n; u the held control, ff the known feed-forward). ε needs the next period's
    z_n, so the weights of [t, t+Δt) advance at t + Δt, before that period's outputs. ε does not
    grow with the feedback (the gradient law's z_n does, which drives the gain term away from
    its value: docs/paper-map.md#learning-study).

  All three advance by the exact flow of their linear ODE with the drive frozen over the period
  (:func:`~.laws.identifier_flow_into`, docs/paper-map.md#integration).
* ``identifier_basis`` — what ĥ_k is made of: ``rbf`` (the paper's nodes Q_h,k), ``linear``
  (ŵ_0 + ŵᵀχ_k: a constant and the network's own inputs χ_k as fed to the nodes, raw or scaled),
  ``rbf+linear`` (both), ``bias`` (a constant ŵ_0 only).
* ``identifier_gain`` — the last step's ĥ_n also holds ŵ_g s_u u (s_u the u_f row's input factor,
  1 with raw inputs): the input-gain error (𝓖/𝓘 − 1)u of h*_n (docs/paper-map.md#identifier-target)
  is linear in u. ĥ_n depends on the u it corrects, so u = u*_0 − (ĝ − 1)u is solved exactly:
  u = u*_0/ĝ, ĝ = 1 + s_u ŵ_g kept in [1/B, B] (B = ``gain_bound``) by projection after every
  update, u*_0 the control law without the gain term. The trigger (eqs. 17–19) acts on u*_0 and
  its κ, i.e. in the units of the arm's acceleration as the identifier estimates it; at an event
  the transmitted value is κ_s/ĝ_s (and the slope s_s/ĝ_s of a first-order hold), ĝ_s the
  estimate at that event, so the actuator holds u = ū/ĝ_s between events (one transmission, as
  before). The regressor of ŵ_g is s_u times that applied u.
* ``identifier_steps`` — ``all`` or ``last`` (step 1's identifier off: with the known
  feed-forward h*_1 = 0). ``prediction`` needs ``last``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..config import ControllerConfig
from . import laws
from .base import FloatArray

#: Power of z_k in the drive of each law that uses the tracking error.
_POWER = {"paper": 3, "gradient": 1}


class Identifier:
    """The identifier's linear terms, learned input gain and law, for every step and follower.

    Attributes:
        rbf: the RBF nodes are part of ĥ (``identifier_basis`` holds ``rbf``).
        W_lin: per step, the linear weights ``(N, d_k)`` (d_k = 0, 1 or 1 + dim χ_k).
        w_gain: ŵ_g, ``(N, 1)``; ĝ = 1 + s_u ŵ_g.
    """

    def __init__(self, cfg: ControllerConfig, n: int, order: int, u_factor: float, dt: float) -> None:
        self.cfg = cfg
        self.dt = float(dt)
        self.n, self.order = n, order
        self.on = bool(cfg.identifier)
        self.rbf = "rbf" in cfg.identifier_basis
        self.steps = tuple(range(order)) if cfg.identifier_steps == "all" else (order - 1,)
        self.u_factor = float(u_factor)
        self.gain_on = bool(cfg.identifier_gain)
        self.bound = float(cfg.gain_bound)
        dims = (3, 4)  # dim χ_1 = (z_1, y, v), dim χ_2 = (z_2, y, ẏ, u_f)
        width = {"rbf": 0, "bias": 1, "linear": None, "rbf+linear": None}[cfg.identifier_basis]
        self.W_lin = [np.zeros((n, 1 + dims[k] if width is None else width)) for k in range(order)]
        self.w_gain = np.zeros((n, 1))
        self.g_held = np.ones(n)  #: ĝ at each follower's last event (the divisor of its held value)
        self._phi: list[FloatArray | None] = [None] * order
        self._last: tuple[FloatArray | None, FloatArray, FloatArray, FloatArray] | None = None

    def reset(self) -> None:
        for w in self.W_lin:
            w[...] = 0.0
        self.w_gain[...] = 0.0
        self.g_held = np.ones(self.n)
        self._phi = [None] * self.order
        self._last = None

    def gain(self) -> FloatArray:
        """ĝ = 1 + s_u ŵ_g per follower, ``(N,)`` (1 without ``identifier_gain``)."""
        return 1.0 + self.u_factor * self.w_gain[:, 0]

    def apply_gain(
        self, u: FloatArray, kappa: FloatArray, fired: npt.NDArray[np.bool_], u_star: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The trigger's held ū, κ and u*_0 (units of u*_0) as the applied u = ū/ĝ_s (ĝ_s latched at
        each event) and κ/ĝ, u*_0/ĝ at the current ĝ, ``(N,)`` each."""
        g = self.gain()
        self.g_held = np.where(fired, g, self.g_held)
        return u / self.g_held, kappa / g, u_star / g

    def linear(self, k: int, chi: FloatArray) -> FloatArray | None:
        """Step k's linear output ŵ_0 + ŵᵀχ_k, ``(N,)`` (``None``: no linear terms at this step);
        keeps its regressor φ = (1, χ_k) (or (1,)) for the law. ``chi`` is ``(d, N)``."""
        W = self.W_lin[k]
        if W.shape[1] == 0 or k not in self.steps:
            return None
        phi = np.ones((self.n, W.shape[1]))
        if W.shape[1] > 1:
            phi[:, 1:] = chi.T
        self._phi[k] = phi
        return np.add.reduce(W * phi, axis=-1)

    def flow(self, k: int, W_h: FloatArray | None, Q_h: FloatArray, z: FloatArray, u: FloatArray) -> None:
        """``paper``/``gradient``: step k's weights over [t, t+Δt) with φ, z_k and the held u frozen
        (``W_h``: the step's RBF weights, updated in place; ``None`` when the basis has no nodes)."""
        c = self.cfg
        if not self.on or k not in self.steps or c.identifier_law == "prediction":
            return
        power = _POWER[c.identifier_law]
        args = (c.delta, c.sigma, self.dt)
        if W_h is not None:
            laws.identifier_flow_into(W_h, Q_h, z, *args, np.empty_like(W_h), power=power)
        phi = self._phi[k]
        if phi is not None:
            laws.identifier_flow_into(self.W_lin[k], phi, z, *args, np.empty_like(phi), power=power)
        if self.gain_on and k == self.order - 1:
            u_reg = (self.u_factor * u)[:, None]
            laws.identifier_flow_into(self.w_gain, u_reg, z, *args, np.empty_like(u_reg), power=power)
            self._project()

    def remember(
        self, Q_h: FloatArray | None, h_total: FloatArray, u: FloatArray, ff: FloatArray, z_n: FloatArray
    ) -> None:
        """``prediction``: this period's last-step regressors, its prediction ĥ_n + u − ff of ż_n and
        z_n, for the update at the next period."""
        if self.cfg.identifier_law == "prediction" and self.on:
            q = None if Q_h is None else np.array(Q_h)
            self._last = (q, h_total + u - ff, np.array(z_n), self.u_factor * u)

    def predict_update(self, W_h: FloatArray | None, z_n: FloatArray) -> None:
        """``prediction``: the last period's weights over [t − Δt, t) from its equation error
        ε = Δz_n/Δt − (ĥ_n + u − ff), now that z_n(t) is known (``W_h`` updated in place)."""
        if self._last is None:
            return
        c, k = self.cfg, self.order - 1
        q, predicted, z_prev, u_reg = self._last
        eps = (z_n - z_prev) / self.dt - predicted
        parts = [p for p in (q, self._phi[k]) if p is not None]
        if self.gain_on:
            parts.append(u_reg[:, None])
        norm = 1.0 + sum(np.add.reduce(p * p, axis=-1) for p in parts)
        drive = eps / norm
        args = (c.delta, c.sigma, self.dt)
        if q is not None and W_h is not None:
            laws.identifier_flow_into(W_h, q, drive, *args, np.empty_like(q), power=1)
        phi = self._phi[k]
        if phi is not None:
            laws.identifier_flow_into(self.W_lin[k], phi, drive, *args, np.empty_like(phi), power=1)
        if self.gain_on:
            reg = u_reg[:, None]
            laws.identifier_flow_into(self.w_gain, reg, drive, *args, np.empty_like(reg), power=1)
            self._project()

    def _project(self) -> None:
        """ĝ = 1 + s_u ŵ_g back into [1/B, B] (the projection of the gain law)."""
        if self.u_factor > 0:
            lo, hi = (1.0 / self.bound - 1.0) / self.u_factor, (self.bound - 1.0) / self.u_factor
            np.clip(self.w_gain, lo, hi, out=self.w_gain)


def u_factor_of(scale: tuple[FloatArray, FloatArray] | None) -> float:
    """s_u: the factor of the u_f row of χ_2 (span/R_u) with scaled inputs, 1 with raw inputs."""
    return 1.0 if scale is None else float(scale[1][3, 0])


__all__ = ["Identifier", "u_factor_of"]
