"""The Monte Carlo figure (``montecarlo.png``), drawn from the statistics of the replicas."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..config import RunConfig  # noqa: E402
from .replicas import BatchStats  # noqa: E402


def montecarlo_figure(path: Path, cfg: RunConfig, st: BatchStats, stats: dict[str, Any]) -> None:
    """The Monte Carlo figure: Ê[e²](t), Ê[‖z‖²](t) with 5–95 % bands, trigger-rate and RMS histograms."""
    t = stats["t"]
    m, n = len(st.replicas), st.rate.shape[1]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    for ax, key, label in ((axes[0, 0], "e2", "Ê[e²] [rad²]"), (axes[0, 1], "z2", "Ê[‖z‖²]")):
        s = stats[key]
        ax.fill_between(t, s["q05"], s["q95"], alpha=0.25, label="5–95 % of realisations")
        ax.plot(t, s["q50"], lw=0.8, ls="--", label="median")
        ax.plot(t, s["mean"], lw=1.2, label="mean over realisations")
        ax.axvline(cfg.metrics.settle_after, color="grey", lw=0.8, ls=":", label="end of transient")
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
        ax.set_title(f"{label.split(' ')[0]}(t), follower mean")
    ok = ~st.diverged
    axes[1, 0].hist(100 * st.rate[ok].ravel(), bins=30)
    axes[1, 0].set_xlabel("trigger rate (periods without an event) [%]")
    axes[1, 0].set_ylabel("followers × realisations")
    axes[1, 0].set_title("per-follower trigger rate")
    axes[1, 1].hist(st.rms[ok].ravel()[np.isfinite(st.rms[ok].ravel())], bins=30)
    axes[1, 1].set_xlabel(f"RMS error after {cfg.metrics.settle_after:g} s [rad]")
    axes[1, 1].set_ylabel("followers × realisations")
    axes[1, 1].set_title("per-follower RMS tracking error")
    fig.suptitle(
        f"Monte Carlo: {cfg.controller.preset}, N = {n}, M = {m}, seeds {cfg.sim.seed}…"
        f"{cfg.sim.seed + m - 1}, {st.diverged.sum()} diverged"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
