"""Gaussian radial-basis-function networks (the paper's Q_J and Q_h, eq. 11).

The paper never says how many nodes, where the centres are, how wide they are or what each
network is fed (PAPER_NOTES item 5). The choices made here, all in :class:`RBFBasis` and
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
  stands in for u in the non-affine fault term ξ(θ, θ̇, u) (PAPER_NOTES item 4), which avoids an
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
