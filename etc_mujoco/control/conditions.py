"""The paper's own design conditions on the controller parameters (PAPER_NOTES item 10).

* below eq. (12)/(16): φ_u > 1/2 and φ_u > φ_c > φ_u/2 (actor–critic; checked only when the
  actor–critic is used, ``kind = "optimal"``);
* below eq. (19): 0 < ϱ < 1 and ϱ̄ > λ*/(1 − ϱ);
* "designed positive parameters": ζ, δ, σ, Υ, λ, λ̄, λ*, ϱ̄, 𝓗_g > 0.

The published values (φ_u = 13, φ_c = 15, ϱ = 0.28, ϱ̄ = 3, λ* = 3.2) break two of them:
φ_c > φ_u, and ϱ̄ = 3 < λ*/(1 − ϱ) ≈ 4.44. They are reported, never refused or fixed: the loop
prints them, stores them in summary.json and raises only under ``--strict``.
"""

from __future__ import annotations

from ..config import ControllerConfig


def check_conditions(cfg: ControllerConfig) -> list[str]:
    """Human-readable warnings, one per broken condition (empty when all hold)."""
    if cfg.kind == "pd":
        return []
    out: list[str] = []
    if cfg.kind == "optimal":
        if not cfg.phi_u > 0.5:
            out.append(f"phi_u = {cfg.phi_u:g} breaks φ_u > 1/2 (eq. 12)")
        if not cfg.phi_u > cfg.phi_c:
            out.append(f"phi_c = {cfg.phi_c:g} >= phi_u = {cfg.phi_u:g} breaks φ_u > φ_c (eq. 12)")
        if not cfg.phi_c > cfg.phi_u / 2:
            out.append(f"phi_c = {cfg.phi_c:g} <= phi_u/2 = {cfg.phi_u / 2:g} breaks φ_c > φ_u/2 (eq. 12)")
    uses_relative = cfg.trigger in ("hybrid", "relative", "continuous")
    if not 0 < cfg.rho < 1:
        out.append(f"rho = {cfg.rho:g} breaks 0 < ϱ < 1 (eq. 19)")
    elif uses_relative and not cfg.rho_bar > cfg.lam_star / (1 - cfg.rho):
        out.append(f"rho_bar = {cfg.rho_bar:g} <= lam_star/(1 - rho) = {cfg.lam_star / (1 - cfg.rho):.4g} "
                   f"breaks ϱ̄ > λ*/(1 − ϱ) (eq. 19)")
    positives = {"zeta": min(cfg.zeta), "delta": cfg.delta, "sigma": cfg.sigma, "upsilon": cfg.upsilon,
                 "lam": cfg.lam, "lam_bar": cfg.lam_bar, "lam_star": cfg.lam_star, "rho_bar": cfg.rho_bar,
                 "H_g": cfg.H_g}
    for name, value in positives.items():
        if not value > 0:
            out.append(f"{name} = {value:g} breaks the paper's 'designed positive parameter' requirement")
    return out
