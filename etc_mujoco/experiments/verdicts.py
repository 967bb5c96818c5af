"""The paper's claims with our measured value and a plain verdict (rules: ``claims.CRITERIA``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .claims import PAPER_KU_AVERAGE, PAPER_KU_BAND, PAPER_TABLE_I, PAPER_TRACKING_WITHIN
from .formatting import fmt, pct, secs


def verdicts(fam: dict[str, Any], band: float) -> list[dict[str, str]]:
    """The paper's claims with our measured value and a plain verdict, for one preset."""
    vs = fam["variants"]
    meth = vs["method"]
    rows_m = meth["followers"]
    out = []

    ts = [r["settling_time"] for r in rows_m]
    by2 = [np.isfinite(x) and x <= PAPER_TRACKING_WITHIN for x in ts]
    mostly = [r["in_band_after"] >= 0.9 for r in rows_m]
    verdict = ("reproduced" if all(by2) else "partly" if all(mostly) or any(by2) else "not reproduced")
    out.append({"claim": "tracking accomplished within 2 s (Fig. 2)",
                "measured": f"time to enter and stay within ±{band:g} rad: "
                            + ", ".join(f"F{r['follower']} {secs(r['settling_time'])}" for r in rows_m)
                            + f"; time inside ±{band:g} rad after 2 s: "
                            + ", ".join(pct(r["in_band_after"], 0) for r in rows_m)
                            + "; RMS e after 2 s: " + ", ".join(fmt(r["rms_error_after"]) for r in rows_m) + " rad",
                "verdict": verdict})

    if "K_u_band_fraction" in meth:
        fr, fa = meth["K_u_band_fraction"], meth["K_u_band_fraction_average"]
        ok_all = all(x >= 0.95 for x in fr) and fa >= 0.95
        verdict = "reproduced" if ok_all else ("partly" if fa >= 0.95 or all(x >= 0.5 for x in fr)
                                              else "not reproduced")
        out.append({"claim": "K_u(t) inside [0.9, 1.1] after about 5 s (Fig. 6)",
                    "measured": "time in band after 5 s: " + ", ".join(f"F{i + 1} {pct(x, 0)}" for i, x in
                                                                       enumerate(fr)) + f", average {pct(fa, 0)}",
                    "verdict": verdict})
        la, fa_end = meth["K_u_late_mean_average"], meth["K_mean"]["K_u"]
        near = [abs(x - PAPER_KU_AVERAGE) <= 0.05 for x in (la, fa_end)]
        inband = [PAPER_KU_BAND[0] <= x <= PAPER_KU_BAND[1] for x in (la, fa_end)]
        verdict = "reproduced" if all(near) else "partly" if any(inband) else "not reproduced"
        out.append({"claim": "average K_u near 1.05 (Fig. 6)",
                    "measured": f"mean over t ≥ 5 s of the average K_u(t): {fmt(la)}; final K_u (t = T): "
                                + ", ".join(fmt(x) for x in meth["K"]["K_u"])
                                + f", average {fmt(meth['K_mean']['K_u'])}",
                    "verdict": verdict})
        km = meth["K_mean"]
        ok = [PAPER_KU_BAND[0] <= km["K_track"] <= PAPER_KU_BAND[1], km["K_control"] <= 1.1]
        out.append({"claim": "K_track ≈ 1 and K_control ≤ ~1: ETC tracks and spends like continuous (Sec. IV)",
                    "measured": f"average K_trigger {fmt(km['K_trigger'])}, K_track {fmt(km['K_track'])}, "
                                f"K_control {fmt(km['K_control'])} (t = T)",
                    "verdict": "reproduced" if all(ok) else "partly" if any(ok) else "not reproduced"})

    if "non-optimal" in vs:
        rows_n = vs["non-optimal"]["followers"]
        better_tr = [a["rms_transient"] < b["rms_transient"] for a, b in zip(rows_m, rows_n)]
        better_ss = [a["rms_error_after"] < b["rms_error_after"] for a, b in zip(rows_m, rows_n)]
        verdict = ("reproduced" if all(better_tr) and all(better_ss) else
                   "partly" if any(better_tr) or any(better_ss) else "not reproduced")
        out.append({"claim": "optimal: faster transient and smaller errors than non-optimal (Figs. 7–8)",
                    "measured": "RMS e on [0, 2 s] optimal/non-optimal: "
                                + ", ".join(f"F{a['follower']} {fmt(a['rms_transient'])}/{fmt(b['rms_transient'])}"
                                            for a, b in zip(rows_m, rows_n))
                                + "; after 2 s: "
                                + ", ".join(f"{fmt(a['rms_error_after'])}/{fmt(b['rms_error_after'])}"
                                            for a, b in zip(rows_m, rows_n)) + " rad",
                    "verdict": verdict})

    w = meth.get("weights", {})
    if w:
        steps = list(w.values())
        rises = all(s["W_h_rises"] for s in steps)
        late_ok = all(x <= 1.1 for s in steps for x in s["W_h_late_over_early_max"])
        out.append({"claim": "identifier weights rise, then stay bounded (Fig. 3)",
                    "measured": "; ".join(f"step {k[-1]}: ‖Ŵ_h‖ 0 → max "
                                          + ", ".join(fmt(x, 2) for x in s["W_h_max"]) + ", late/early max "
                                          + ", ".join(fmt(x, 2) for x in s["W_h_late_over_early_max"])
                                          for k, s in w.items()),
                    "verdict": "reproduced" if rises and late_ok else "partly" if rises or late_ok else "not reproduced"})
        dec = all(f < i for s in steps for f, i in zip(s["W_u_final"] + s["W_c_final"],
                                                        s["W_u_initial"] + s["W_c_initial"]))
        smooth = all(x <= 0.05 for s in steps for x in s["W_u_increase_fraction"] + s["W_c_increase_fraction"])
        out.append({"claim": "actor and critic weights decrease smoothly (Fig. 3)",
                    "measured": "; ".join(f"step {k[-1]}: ‖Ŵ_u‖ " + ", ".join(
                        f"{fmt(a, 2)}→{fmt(b, 2)}" for a, b in zip(s["W_u_initial"], s["W_u_final"]))
                        + "; ‖Ŵ_c‖ " + ", ".join(f"{fmt(a, 2)}→{fmt(b, 2)}" for a, b in
                                                 zip(s["W_c_initial"], s["W_c_final"])) for k, s in w.items()),
                    "verdict": "reproduced" if dec and smooth else "partly" if dec or smooth else "not reproduced"})
        near0 = all(g <= 0.05 * max(u0, 1e-12) for s in steps for g, u0 in zip(s["gap_max_after"], s["W_u_initial"]))
        out.append({"claim": "actor–critic gap near zero (Fig. 3)",
                    "measured": "; ".join(f"step {k[-1]}: gap at 0 s " + ", ".join(fmt(x, 3) for x in s["gap_initial"])
                                          + ", max after 2 s " + ", ".join(fmt(x, 3) for x in s["gap_max_after"])
                                          for k, s in w.items()),
                    "verdict": "reproduced" if near0 else "not reproduced"})

    diffs = [abs(r["rate"] - p["rate"]) for r, p in zip(rows_m, PAPER_TABLE_I)]
    verdict = ("reproduced" if diffs and all(d <= 0.02 for d in diffs) else
               "partly" if diffs and all(d <= 0.10 for d in diffs) else "not reproduced")
    out.append({"claim": "Table I: hybrid counts 202/282/303, rates 86.53/81.20/79.80 %",
                "measured": "hybrid counts " + "/".join(str(r["hybrid"]) for r in rows_m) + ", rates "
                            + "/".join(f"{100 * r['rate']:.2f}" for r in rows_m) + " % (static/dynamic "
                            + ", ".join(f"{r['static']}/{r['dynamic']}" for r in rows_m) + ")",
                "verdict": verdict})
    return out
