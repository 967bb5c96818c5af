"""Leader trajectories y_r(t) with exact (analytic) first, second and third derivatives.

The paper's leader (Sec. IV):

.. math::  θ_r(t) = 0.8 \\cos(2t) \\sin(t + t^2/2) + 0.2 \\sin^2 t + 0.1

A :class:`Reference` evaluates ``(y_r, ẏ_r, ÿ_r)`` for scalar or array ``t``. Every shape is scaled
and shifted as ``y_r(t) = offset + amplitude · s(t / τ)`` with τ = ``time_scale``, so
ẏ_r = amplitude · s'(t/τ)/τ and ÿ_r = amplitude · s''(t/τ)/τ². :meth:`Reference.jerk` gives
y⃛_r = amplitude · s'''(t/τ)/τ³ (the leader's jerk; the paper's Assumption 1 makes only y_r and ẏ_r known, ÿ_r and y⃛_r
are known here because the leader is a known function of time; used by the feed-forward slope of the first-order hold, docs/paper-map.md#first-order-hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..config import LeaderConfig

ArrayLike = float | npt.NDArray[np.floating]


def paper(t: ArrayLike) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """θ_r and its derivatives.

    With φ = t + t²/2 (φ' = 1 + t, φ'' = 1):

    .. math::
        θ_r   &= 0.8 \\cos 2t \\sin φ + 0.2 \\sin^2 t + 0.1 \\\\
        θ̇_r  &= 0.8(-2 \\sin 2t \\sin φ + \\cos 2t \\cos φ \\, φ') + 0.2 \\sin 2t \\\\
        θ̈_r  &= 0.8(-4 \\cos 2t \\sin φ - 4 \\sin 2t \\cos φ \\, φ'
                 + \\cos 2t(-\\sin φ \\, φ'^2 + \\cos φ)) + 0.4 \\cos 2t
    """
    t = np.asarray(t, dtype=float)
    phi = t + 0.5 * t * t
    dphi = 1.0 + t
    c2, s2 = np.cos(2 * t), np.sin(2 * t)
    sp, cp = np.sin(phi), np.cos(phi)
    y = 0.8 * c2 * sp + 0.2 * np.sin(t) ** 2 + 0.1
    yd = 0.8 * (-2 * s2 * sp + c2 * cp * dphi) + 0.2 * s2  # d(sin²t) = sin 2t
    ydd = 0.8 * (-4 * c2 * sp - 4 * s2 * cp * dphi + c2 * (-sp * dphi**2 + cp)) + 0.4 * c2
    return y, yd, ydd


def constant(t: ArrayLike) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """s(t) = 1 (a set point; ``amplitude`` is its value when ``offset`` = 0)."""
    t = np.asarray(t, dtype=float)
    return np.ones_like(t), np.zeros_like(t), np.zeros_like(t)


def sine(t: ArrayLike, w: float) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """s(t) = sin(ω t), ṡ = ω cos(ω t), s̈ = −ω² sin(ω t)."""
    t = np.asarray(t, dtype=float)
    return np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t)


def chirp(t: ArrayLike, w: float) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """s(t) = sin(ω t + t²/2): instantaneous frequency ω + t (the paper's chirp without its envelope)."""
    t = np.asarray(t, dtype=float)
    phi, dphi = w * t + 0.5 * t * t, w + t
    return np.sin(phi), np.cos(phi) * dphi, -np.sin(phi) * dphi**2 + np.cos(phi)


def paper_jerk(t: ArrayLike) -> ArrayLike:
    r"""d³θ_r/dt³ of :func:`paper`. With f = cos 2t, g = sin φ (φ' = 1 + t, φ'' = 1, φ''' = 0):
    (fg)''' = f'''g + 3f''g' + 3f'g'' + fg''' with f' = −2 sin 2t, f'' = −4 cos 2t, f''' = 8 sin 2t,
    g' = cos φ φ', g'' = −sin φ φ'² + cos φ, g''' = −cos φ φ'³ − 3 sin φ φ'; (0.2 sin²t)''' = −0.8 sin 2t.
    """
    t = np.asarray(t, dtype=float)
    phi = t + 0.5 * t * t
    d = 1.0 + t
    c2, s2 = np.cos(2 * t), np.sin(2 * t)
    sp, cp = np.sin(phi), np.cos(phi)
    g1, g2, g3 = cp * d, -sp * d**2 + cp, -cp * d**3 - 3.0 * sp * d
    return 0.8 * (8.0 * s2 * sp - 12.0 * c2 * g1 - 6.0 * s2 * g2 + c2 * g3) - 0.8 * s2


def chirp_jerk(t: ArrayLike, w: float) -> ArrayLike:
    r"""s''' of :func:`chirp`: −cos φ φ'³ − 3 sin φ φ' (φ = ω t + t²/2, φ' = ω + t, φ'' = 1)."""
    t = np.asarray(t, dtype=float)
    phi, d = w * t + 0.5 * t * t, w + t
    return -np.cos(phi) * d**3 - 3.0 * np.sin(phi) * d


@dataclass(frozen=True)
class Reference:
    """y_r(t) = offset + amplitude · s(t/τ), with exact derivatives.

    ``amplitude`` and ``offset`` are the resolved ``leader.amplitude`` and ``leader.offset``
    (:mod:`etc_mujoco.plant.nominal` derives ``"auto"`` from the model). Without them, ``"auto"`` means
    amplitude 1 for 'paper' (any other shape needs the model) and offset 0.
    """

    cfg: LeaderConfig
    amplitude: float | None = None
    offset: float | None = None

    def resolved_offset(self) -> float:
        if self.offset is not None:
            return float(self.offset)
        return 0.0 if isinstance(self.cfg.offset, str) else float(self.cfg.offset)

    def resolved_amplitude(self) -> float:
        if self.amplitude is not None:
            return float(self.amplitude)
        a = self.cfg.amplitude
        if not isinstance(a, str):
            return float(a)
        if self.cfg.shape == "paper":
            return 1.0
        raise ValueError(
            f"leader.amplitude = {a!r} for shape {self.cfg.shape!r} is resolved from the model "
            "(etc_mujoco.plant.nominal.resolve); pass the resolved amplitude"
        )

    def __call__(self, t: ArrayLike) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
        c = self.cfg
        tau = c.time_scale
        s = t / tau
        if c.shape == "paper":
            y, yd, ydd = paper(s)
        elif c.shape == "constant":
            y, yd, ydd = constant(s)
        elif c.shape == "sine":
            y, yd, ydd = sine(s, c.frequency)
        else:
            y, yd, ydd = chirp(s, c.frequency)
        a = self.resolved_amplitude()
        out = (self.resolved_offset() + a * y, a * yd / tau, a * ydd / tau**2)
        if np.ndim(t) == 0:
            return tuple(float(v) for v in out)  # type: ignore[return-value]
        return out

    def jerk(self, t: ArrayLike) -> ArrayLike:
        r"""y⃛_r(t) = amplitude · s'''(t/τ)/τ³ (constant: 0; sine: −ω³ cos ωt; chirp, paper: above)."""
        c = self.cfg
        tau = c.time_scale
        s = np.asarray(t, dtype=float) / tau
        if c.shape == "paper":
            j = paper_jerk(s)
        elif c.shape == "constant":
            j = np.zeros_like(s)
        elif c.shape == "sine":
            w = c.frequency
            j = -(w**3) * np.cos(w * s)
        else:
            j = chirp_jerk(s, c.frequency)
        out = self.resolved_amplitude() * j / tau**3
        return float(out) if np.ndim(t) == 0 else out
