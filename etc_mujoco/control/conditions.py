"""The paper's own design conditions on the controller parameters (docs/paper-map.md, item 10).

* below eq. (12)/(16): φ_u > 1/2 and φ_u > φ_c > φ_u/2 (actor–critic; checked only when the
  actor–critic is used, ``kind = "optimal"``);
* below eq. (19): 0 < ϱ < 1 and ϱ̄ > λ*/(1 − ϱ);
* "designed positive parameters": ζ, δ, σ, Υ, λ, λ̄, λ*, ϱ̄, 𝓗_g > 0.

ETC constants may be per-follower lists: each follower's values are checked (a message names
the follower when the values differ between followers).

The published values (φ_u = 13, φ_c = 15, ϱ = 0.28, ϱ̄ = 3, λ* = 3.2) break two of them:
φ_c > φ_u, and ϱ̄ = 3 < λ*/(1 − ϱ) ≈ 4.44. They are reported, never refused or fixed: the loop
prints them, stores them in summary.json and raises only under ``--strict``.
"""

from __future__ import annotations

from ..config import ControllerConfig
from .base import needs_of
from .trigger import RULES


def _followers(cfg: ControllerConfig, names: tuple[str, ...]) -> list[tuple[str, dict[str, float]]]:
    """(label, {name: value}) per distinct follower: one entry with label '' when no name is a list."""
    lengths = [len(v) for v in (getattr(cfg, n) for n in names) if isinstance(v, tuple)]
    n = 1
    for m in lengths:
        n = n * m // _gcd(n, m)
    rows = []
    for i in range(n):
        vals = {}
        for name in names:
            v = getattr(cfg, name)
            vals[name] = v[i % len(v)] if isinstance(v, tuple) else v
        rows.append(("" if n == 1 else f"follower {i + 1}: ", vals))
    return rows


def _gcd(a: int, b: int) -> int:
    while b:
        a, b = b, a % b
    return a


def check_conditions(cfg: ControllerConfig) -> list[str]:
    """Human-readable warnings, one per broken condition (empty when all hold)."""
    if not needs_of(cfg.kind).conditions:
        return []
    out: list[str] = []
    if cfg.kind == "optimal":
        if not cfg.phi_u > 0.5:
            out.append(f"phi_u = {cfg.phi_u:g} breaks φ_u > 1/2 (eq. 12)")
        if not cfg.phi_u > cfg.phi_c:
            out.append(f"phi_c = {cfg.phi_c:g} >= phi_u = {cfg.phi_u:g} breaks φ_u > φ_c (eq. 12)")
        if not cfg.phi_c > cfg.phi_u / 2:
            out.append(f"phi_c = {cfg.phi_c:g} <= phi_u/2 = {cfg.phi_u / 2:g} breaks φ_c > φ_u/2 (eq. 12)")
    uses_relative = RULES[cfg.trigger].uses_relative
    etc = ("rho", "rho_bar", "lam_star", "upsilon", "lam", "lam_bar", "H_g")
    for who, v in _followers(cfg, etc):
        rho, rho_bar, lam_star = v["rho"], v["rho_bar"], v["lam_star"]
        if not 0 < rho < 1:
            out.append(f"{who}rho = {rho:g} breaks 0 < ϱ < 1 (eq. 19)")
        elif uses_relative and not rho_bar > lam_star / (1 - rho):
            out.append(
                f"{who}rho_bar = {rho_bar:g} <= lam_star/(1 - rho) = {lam_star / (1 - rho):.4g} "
                f"breaks ϱ̄ > λ*/(1 − ϱ) (eq. 19)"
            )
        positives = {
            "zeta": min(cfg.zeta),
            "delta": cfg.delta,
            "sigma": cfg.sigma,
            **{k: v[k] for k in etc[2:]},
            "rho_bar": rho_bar,
        }
        for name in ("zeta", "delta", "sigma", "upsilon", "lam", "lam_bar", "lam_star", "rho_bar", "H_g"):
            if not positives[name] > 0:
                msg = f"{name} = {positives[name]:g} breaks the paper's 'designed positive parameter' requirement"
                if name in ("zeta", "delta", "sigma"):
                    if msg not in out:
                        out.append(msg)
                else:
                    out.append(who + msg)
    return out
