"""Gaussian radial-basis-function networks (the paper's Q_J and Q_h, eq. 11).

The paper never says how many nodes, where the centres are, how wide they are or what each
network is fed (docs/paper-map.md#rbf). The choices made here, all in :class:`RBFBasis` and
``BacksteppingController._errors_and_bases`` (backstepping.py):

* **Gaussian nodes**, the convention of the adaptive-backstepping literature the paper cites:

  .. math:: Q_l(\\chi) = \\exp\\left(-\\frac{\\lVert\\chi - c_l\\rVert^2}{b^2}\\right),\\quad l = 1..p

  with one width ``b = rbf_width`` for every node, so every entry of Q lies in (0, 1] and
  s = QᵀQ ≤ p.
* **Centres on the diagonal**: c_l = c̄_l·(1, …, 1) with c̄_l spread uniformly on
  [−span, span] (``rbf_span``), p = ``rbf_nodes`` of them. This keeps p independent of the input
  dimension (a tensor grid would need p^d nodes) and is the usual choice in the cited works.
* **Critic/actor basis Q_J,k** is fed z_{i,k} only: 𝒥_{i,k}(z_{i,k}) is a function of the
  step's error alone (eq. 4), so the actor and critic approximate a function of z.
* **Identifier basis Q_h,k** is fed what h*_{i,k} depends on (eq. 10):
  step 1: χ_1 = (z_1, y_i, v_i) with v_i = (Σ_j a_ij ẏ_j + b_i ẏ_r)/η_i the velocity the
  neighbourhood asks for; step 2: χ_2 = (z_2, y_i, ẏ_i, u_f) — the low-pass-filtered control u_f
  stands in for u in the non-affine fault term ξ(θ, θ̇, u) (docs/paper-map.md#lowpass), which avoids an
  algebraic loop u → Q_h → u.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import FloatArray


@dataclass(frozen=True)
class RBFBasis:
    """A bank of Gaussian nodes with centres on the diagonal of the input space.

    Attributes:
        centres: scalar centre c̄_l of each node, ``(p,)``; node l sits at c̄_l·(1, …, 1).
        width: Gaussian width b (same for every node).
    """

    centres: FloatArray
    width: float

    @classmethod
    def uniform(cls, nodes: int, span: float, width: float) -> "RBFBasis":
        """``nodes`` centres uniformly on [−span, span] (a single node sits at 0)."""
        if nodes < 1:
            raise ValueError(f"RBF node count must be >= 1, got {nodes!r}")
        if not width > 0:
            raise ValueError(f"RBF width must be > 0, got {width!r}")
        centres = np.zeros(1) if nodes == 1 else np.linspace(-span, span, nodes)
        return cls(centres=centres, width=float(width))

    @property
    def nodes(self) -> int:
        return int(self.centres.shape[0])

    def __call__(self, chi: FloatArray) -> FloatArray:
        """Q(χ) = exp(−‖χ − c_l‖²/b²) for every follower and node.

        Args:
            chi: network inputs, ``(N, d)`` (or ``(N,)`` for a scalar input).

        Returns:
            Basis vectors, ``(N, p)``.
        """
        chi = np.asarray(chi, dtype=float)
        if chi.ndim == 1:
            chi = chi[:, None]
        # ‖χ − c̄_l 1‖² = Σ_d (χ_d − c̄_l)²
        sq = np.sum((chi[:, :, None] - self.centres[None, None, :]) ** 2, axis=1)
        return np.exp(-sq / self.width**2)

    def first_and_all(
        self, chi: FloatArray, out: FloatArray | None = None, scratch: FloatArray | None = None
    ) -> FloatArray:
        """Q(χ_1) and Q(χ) together, with one exponential: ``out[0]`` = Q of the first input
        column alone, ``out[1]`` = Q of every column, each ``(N, p)``.

        The controller's Q_J,k is fed z_k and its Q_h,k is fed (z_k, …): both come from the same
        squared distances, (χ_1 − c̄_l)² and Σ_d (χ_d − c̄_l)² (summed over d in the same order as
        :meth:`__call__`, so each half equals a call of :meth:`__call__` bit for bit). The work is
        done node-major, ``(p, N)``, so each operation runs over all followers at once.

        Args:
            chi: network inputs, ``(N, d)`` (a transposed ``(d, N)`` array is the fastest).
            out: where to write the result, ``(2, N, p)``, ideally a view of a ``(2, p, N)``
                array (``.swapaxes(-1, -2)``); ``None`` allocates one like that.
            scratch: a ``(d, p, N)`` array for the squared distances (``None``: allocated).
        """
        chi = np.asarray(chi, dtype=float)
        if out is None:
            out = np.empty((2, self.nodes, chi.shape[0])).swapaxes(-1, -2)
        sq = np.subtract(chi.T[:, None, :], self.centres[:, None], scratch)  # (d, p, N): χ_d − c̄_l
        np.multiply(sq, sq, sq)
        node_major = out.swapaxes(-1, -2)  # (2, p, N)
        node_major[0] = sq[0]
        np.add.reduce(sq, 0, None, node_major[1])
        np.divide(out, -(self.width**2), out)  # = −sq/b² exactly (IEEE division is sign-symmetric)
        return np.exp(out, out)
