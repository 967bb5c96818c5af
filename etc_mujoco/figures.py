"""The paper's Figs. 2–8 and the trade-off plots, drawn from results (matplotlib, Agg).

Every function takes plain arrays or :class:`~etc_mujoco.sim.Trajectory` objects, writes one PNG
and returns its path. Nothing here runs a simulation or computes a score beyond what it plots;
the numbers come from :mod:`etc_mujoco.problem.metrics` via :mod:`etc_mujoco.experiments`
(the Monte Carlo figure is :mod:`etc_mujoco.montecarlo.figure`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

FloatArray = npt.NDArray[np.float64]

if TYPE_CHECKING:
    pass

#: Colours of followers 1..N (cycled) and of the leader.
FOLLOWER_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
LEADER_COLOUR = "black"
DPI = 110


def _colour(i: int) -> str:
    return FOLLOWER_COLOURS[i % len(FOLLOWER_COLOURS)]


def _save(fig: plt.Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _robust_ylim(ax: plt.Axes, arrays: Sequence[FloatArray], *, q: float = 99.5, pad: float = 0.1) -> None:
    """Clip the y range to the q-th percentile of |x| so a few spikes do not flatten the plot."""
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return
    lo, hi = np.percentile(vals, 100 - q), np.percentile(vals, q)
    if hi - lo < 1e-12:
        lo, hi = lo - 1.0, hi + 1.0
    span = hi - lo
    ax.set_ylim(lo - pad * span, hi + pad * span)


def tracking(traj, path: Path, *, title: str, unit: str = "rad") -> Path:
    """Fig. 2: the leader y_r and the followers' outputs y_i over time."""
    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, height_ratios=(2, 1))
    ax.plot(traj.t, traj.y_r, color=LEADER_COLOUR, lw=2.0, label="leader $y_r$")
    for i in range(traj.y.shape[1]):
        ax.plot(traj.t, traj.y[:, i], color=_colour(i), lw=1.0, label=f"follower {i + 1} $y_{i + 1}$")
        ax_e.plot(traj.t, traj.y[:, i] - traj.y_r, color=_colour(i), lw=1.0, label=f"$e_{i + 1}$")
    ax.set_ylabel(f"joint position $y$ [{unit}]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    ax_e.axhline(0, color="grey", lw=0.5)
    ax_e.set_ylabel(f"$e_i = y_i - y_r$ [{unit}]")
    ax_e.set_xlabel("time t [s]")
    ax_e.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def weights(traj, path: Path, *, title: str) -> Path:
    """Fig. 3: ‖Ŵ_u‖, ‖Ŵ_c‖, ‖Ŵ_h‖ and the actor–critic gap ‖Ŵ_u − Ŵ_c‖ of every step and follower."""
    panels = (
        ("W_u", "actor $\\|\\hat W_u\\|$"),
        ("W_c", "critic $\\|\\hat W_c\\|$"),
        ("W_h", "identifier $\\|\\hat W_h\\|$"),
        ("gap", "actor–critic gap $\\|\\hat W_u - \\hat W_c\\|$"),
    )
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    styles = {"1": "-", "2": "--"}
    for ax, (key, label) in zip(axes.ravel(), panels):
        drawn = False
        for step, ls in styles.items():
            arr = traj.weights.get(f"{key}_{step}")
            if arr is None:
                continue
            for i in range(arr.shape[1]):
                ax.plot(traj.t, arr[:, i], ls=ls, color=_colour(i), lw=1.0, label=f"F{i + 1}, step {step}")
                drawn = True
        arrays = [traj.weights[f"{key}_{st}"] for st in styles if f"{key}_{st}" in traj.weights]
        pos = np.concatenate([x.ravel() for x in arrays]) if arrays else np.zeros(0)
        pos = pos[np.isfinite(pos) & (pos > 0)]
        if key != "W_h" and pos.size and pos.max() / pos.min() > 1e3:  # fast exponential decay: log axis
            ax.set_yscale("log")
            ax.set_ylim(max(pos.min(), pos.max() * 1e-32) / 2, pos.max() * 2)
            label += " (log scale)"
        ax.set_title(label, fontsize=10)
        ax.set_ylabel("norm [–]")
        ax.grid(alpha=0.3)
        if not drawn:
            ax.text(0.5, 0.5, "no weights (controller without networks)", ha="center", transform=ax.transAxes)
    for ax in axes[1]:
        ax.set_xlabel("time t [s]")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def control_signals(traj, path: Path, *, title: str, unit: str) -> Path:
    """Fig. 4: the held control u_i(t) of every follower (zero-order hold between events)."""
    n = traj.u.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.step(traj.t, traj.u[:, i], where="post", color=_colour(i), lw=0.9, label=f"held $u_{i + 1}$")
        ev = traj.triggered[:, i]
        ax.plot(traj.t[ev], traj.u[ev, i], ".", ms=2.5, color="red", label=f"events ({int(ev.sum())})")
        ax.set_ylabel(f"follower {i + 1}: $u_{i + 1}$")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
        _robust_ylim(ax, [traj.u[:, i]], q=100.0)
    axes[-1, 0].set_xlabel("time t [s]")
    axes[0, 0].set_title(title)
    fig.supylabel(f"held control u [{unit}]", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def inter_event_intervals(traj, path: Path, *, title: str) -> Path:
    """Fig. 5: the interval since the previous event at every event, marked by regime."""
    n = traj.u.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ev = np.flatnonzero(traj.triggered[:, i])
        if ev.size > 1:
            t_ev = traj.t[ev[1:]]
            gaps = np.diff(traj.t[ev])
            mode = traj.mode[ev[1:], i]
            for m, name, colour, marker in (
                (0, "static (|π| ≥ λ)", "tab:blue", "o"),
                (1, "dynamic (|π| ≥ ϱ|u| + λ*)", "tab:red", "^"),
                (2, "continuous", "grey", "."),
            ):
                sel = mode == m
                if np.any(sel):
                    ax.vlines(t_ev[sel], 0, gaps[sel], color=colour, lw=0.6, alpha=0.6)
                    ax.plot(
                        t_ev[sel], gaps[sel], marker, ms=3, color=colour, ls="none", label=f"{name}: {int(sel.sum())}"
                    )
            ax.set_yscale("log")
            ax.set_ylim(gaps.min() / 2, gaps.max() * 3)  # keep the extreme markers inside the frame
            ax.legend(loc="upper right", fontsize=8)
        else:
            ax.text(0.5, 0.5, f"{ev.size} event(s): no interval", ha="center", va="center", transform=ax.transAxes)
        ax.set_ylabel(f"F{i + 1}: $t_{{s+1}} - t_s$ [s]")
        ax.grid(alpha=0.3, which="both")
    axes[-1, 0].set_xlabel("event time t [s]")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def inter_event_histogram(event_times: Sequence[Sequence[float]], path: Path, *, title: str, control_dt: float) -> Path:
    """Histogram of the inter-event times of every follower (log-spaced bins from Δt)."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    gaps_all = [np.diff(np.asarray(ts, float)) for ts in event_times]
    longest = max([g.max() for g in gaps_all if g.size] + [10 * control_dt])
    # log-spaced bins whose edges sit half-way between multiples of Δt (intervals are whole periods)
    ks = np.unique(np.round(np.geomspace(1.0, max(longest / control_dt, 2.0), 30)))
    bins = np.r_[ks - 0.5, ks[-1] + 0.5] * control_dt
    for i, g in enumerate(gaps_all):
        if g.size:
            ax.hist(
                g,
                bins=bins,
                histtype="step",
                lw=1.4,
                color=_colour(i),
                label=f"F{i + 1}: n = {g.size}, min {g.min():.3f} s, median {np.median(g):.3f} s",
            )
    ax.set_xscale("log")
    ax.set_xlabel("inter-event time $t_{s+1} - t_s$ [s]")
    ax.set_ylabel("count [–]")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    if any(g.size for g in gaps_all):
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def k_u(
    t: FloatArray,
    k_u_series: FloatArray,
    path: Path,
    *,
    title: str,
    band: tuple[float, float] = (0.9, 1.1),
    band_after: float = 5.0,
    paper_average: float | None = 1.05,
) -> Path:
    """Fig. 6: K_u(t) of every follower and their average, with the [0.9, 1.1] band shaded."""
    fig, ax = plt.subplots(figsize=(11, 4.5))
    ax.axhspan(*band, color="tab:green", alpha=0.15, label=f"band [{band[0]}, {band[1]}]")
    ax.axvline(band_after, color="grey", ls=":", lw=1, label=f"t = {band_after:g} s")
    for i in range(k_u_series.shape[1]):
        ax.plot(t, k_u_series[:, i], color=_colour(i), lw=1.0, label=f"follower {i + 1}")
    mean = np.nanmean(k_u_series, axis=1)
    ax.plot(t, mean, color="black", lw=1.8, ls="--", label="average")
    if paper_average is not None:
        ax.axhline(paper_average, color="tab:red", lw=0.8, ls="-.", label=f"paper's average ≈ {paper_average}")
    finite = k_u_series[np.isfinite(k_u_series)]
    late = k_u_series[t >= 0.5][np.isfinite(k_u_series[t >= 0.5])] if np.any(t >= 0.5) else finite
    lo = min(0.8, float(np.min(late)) - 0.05) if late.size else 0.8
    hi = max(1.2, float(np.max(late)) + 0.05) if late.size else 1.2
    ax.set_ylim(max(lo, -0.5), min(hi, 3.0))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("$K_u(t)$ [–]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return _save(fig, path)


def _follower_panels(n: int, title: str, panel: Callable[[Any, int], None]) -> Any:
    """A figure of ``n`` stacked panels sharing the time axis, ``panel(ax, i)`` drawing follower i's."""
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.3 * n + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        panel(ax, i)
    axes[-1, 0].set_xlabel("time t [s]")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    return fig


def compare_tracking(traj_a, traj_b, path: Path, *, labels: tuple[str, str], title: str, unit: str = "rad") -> Path:
    """Fig. 7: leader and each follower's output under two controllers, one panel per follower."""

    def panel(ax: Any, i: int) -> None:
        ax.plot(traj_a.t, traj_a.y_r, color=LEADER_COLOUR, lw=1.6, label="leader $y_r$")
        ax.plot(traj_a.t, traj_a.y[:, i], color=_colour(i), lw=1.0, label=labels[0])
        ax.plot(traj_b.t, traj_b.y[:, i], color="tab:gray", lw=1.0, ls="--", label=labels[1])
        ax.set_ylabel(f"F{i + 1}: $y_{i + 1}$ [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, ncol=3)

    return _save(_follower_panels(traj_a.y.shape[1], title, panel), path)


def compare_errors(
    t_a: FloatArray,
    e_a: FloatArray,
    t_b: FloatArray,
    e_b: FloatArray,
    path: Path,
    *,
    labels: tuple[str, str],
    title: str,
    unit: str = "rad",
) -> Path:
    """Fig. 8: tracking error of each follower under two controllers."""

    def panel(ax: Any, i: int) -> None:
        ax.axhline(0, color="grey", lw=0.5)
        ax.plot(t_a, e_a[:, i], color=_colour(i), lw=1.0, label=labels[0])
        ax.plot(t_b, e_b[:, i], color="tab:gray", lw=1.0, ls="--", label=labels[1])
        ax.set_ylabel(f"F{i + 1}: $e_{i + 1}$ [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, ncol=2)

    return _save(_follower_panels(e_a.shape[1], title, panel), path)


def identifier_target(
    t: FloatArray,
    series: Mapping[str, FloatArray],
    path: Path,
    *,
    title: str,
    window: float = 0.5,
    fault_t0: float | None = None,
) -> Path:
    """The identifiers' ĥ_k beside the true h*_k (docs/paper-map.md#identifier-target), both steps.

    Rows 1–2: h*_k (solid) and ĥ_k (dashed) per follower; row 3: the RMS of ĥ_k − h*_k over a moving
    ``window`` [s], relative to the RMS of h*_k over the same window (1 = the identifier explains nothing).
    ``series`` holds ``h_true_1``, ``h_hat_1``, ``h_true_2``, ``h_hat_2``, each ``(K, N)``.
    """
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    units = {1: "rad/s (units of ż_1)", 2: "rad/s² (units of ż_2, eq. 1's unit input gain)"}
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    w = max(1, min(len(t), int(round(window / dt))))  # a run shorter than the window: the whole run
    kernel = np.ones(w) / w
    for row, k in enumerate((1, 2)):
        ax = axes[row]
        h, hat = np.asarray(series[f"h_true_{k}"]), np.asarray(series[f"h_hat_{k}"])
        for i in range(h.shape[1]):
            ax.plot(t, h[:, i], color=_colour(i), lw=0.9, label=f"h*_{k}, follower {i + 1}")
            ax.plot(t, hat[:, i], color=_colour(i), lw=1.4, ls="--", label=f"ĥ_{k} = Ŵ_hᵀQ_h, follower {i + 1}")
            err = np.sqrt(np.convolve((hat[:, i] - h[:, i]) ** 2, kernel, mode="same"))
            ref = np.sqrt(np.convolve(h[:, i] ** 2, kernel, mode="same"))
            axes[2].plot(
                t,
                np.where(ref > 0, err / np.where(ref > 0, ref, 1.0), np.nan),
                color=_colour(i),
                lw=1.0,
                ls="-" if k == 2 else ":",
                label=f"step {k}, follower {i + 1}",
            )
        ax.set_ylabel(f"step {k} [{units[k]}]", fontsize=8)
        _robust_ylim(ax, [h, hat])
        ax.legend(fontsize=7, ncol=2, loc="upper left")
        ax.grid(alpha=0.3)
    axes[2].set_ylabel(f"RMS(ĥ − h*) / RMS(h*)\nover {window:g} s (1: ĥ explains nothing)")
    axes[2].axhline(1.0, color="grey", lw=0.8)
    axes[2].ticklabel_format(axis="y", useOffset=False)
    top = max(1.2, float(np.nanmax([ln.get_ydata() for ln in axes[2].get_lines()[:-1]] or [[1.0]])))
    axes[2].set_ylim(0.0, min(top * 1.05, 3.0))
    axes[2].legend(fontsize=7, ncol=2, loc="lower left")
    axes[2].grid(alpha=0.3)
    axes[2].set_xlabel("t [s]")
    if fault_t0 is not None and len(t) and fault_t0 <= t[-1]:
        for ax in axes:
            ax.axvline(fault_t0, color="red", lw=0.8, ls=":")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">")


def _group_markers(ax: Any, points: Sequence[Mapping]) -> None:
    """Many points: one marker per group, no labels."""
    groups: dict[str, list[Mapping]] = {}
    for p in points:
        groups.setdefault(str(p.get("group", "")), []).append(p)
    for gi, (g, pts) in enumerate(groups.items()):
        ax.plot(
            [p["rms"] for p in pts],
            [100 * p["rate"] for p in pts],
            _MARKERS[gi % len(_MARKERS)],
            ls="none",
            ms=4,
            alpha=0.6,
            label=g or None,
        )


def _labelled_markers(ax: Any, points: Sequence[Mapping]) -> None:
    """Few points: colour = group, marker = the part of the label after ':' (the variant); one legend entry each."""
    colours = {g: _colour(k) for k, g in enumerate(dict.fromkeys(str(p.get("group", "")) for p in points))}
    kinds = list(dict.fromkeys(str(p.get("label", "")).split(":")[-1] for p in points))
    for p in points:
        kind = str(p.get("label", "")).split(":")[-1]
        ax.plot(
            p["rms"],
            100 * p["rate"],
            _MARKERS[kinds.index(kind) % len(_MARKERS)],
            ls="none",
            ms=8,
            alpha=0.85,
            color=colours[str(p.get("group", ""))],
            mec="black",
            mew=0.5,
            label=p.get("label") or None,
        )


def _front_and_marks(
    ax: Any, front: Sequence[Mapping] | None, highlight: Sequence[Mapping], paper_rate: float | None
) -> None:
    """The Pareto front as a line, the highlighted points as labelled stars, the paper's mean saving."""
    if front:
        fr = sorted(front, key=lambda p: p["rms"])
        ax.plot(
            [p["rms"] for p in fr],
            [100 * p["rate"] for p in fr],
            "-",
            color="black",
            lw=1.2,
            label=f"Pareto front ({len(fr)} runs)",
        )
    for p in highlight:
        ax.plot(p["rms"], 100 * p["rate"], "*", ms=15, color="tab:red", mec="black", ls="none")
        ax.annotate(
            p.get("label", ""),
            (p["rms"], 100 * p["rate"]),
            fontsize=8,
            color="tab:red",
            xytext=(6, -10),
            textcoords="offset points",
        )
    if paper_rate is not None:
        ax.axhline(
            100 * paper_rate,
            color="tab:red",
            ls="--",
            lw=1,
            label=f"paper: mean saving {100 * paper_rate:.2f} % (no RMS published)",
        )


def tradeoff(
    points: Sequence[Mapping],
    path: Path,
    *,
    title: str,
    paper_rate: float | None = None,
    unit: str = "rad",
    front: Sequence[Mapping] | None = None,
    highlight: Sequence[Mapping] = (),
) -> Path:
    """Event savings (rate) against RMS tracking error, one marker per run.

    ``points``: dicts with ``rms`` [unit], ``rate`` [fraction], ``label`` and optional ``group``
    (one colour per group). ``front`` (optional) is drawn as the Pareto front; ``highlight``
    points get a star and their label. ``paper_rate`` is the paper's mean published saving,
    drawn as a horizontal line (the paper publishes no RMS error to pair it with).
    """
    fig, ax = plt.subplots(figsize=(11.5, 5.5))
    (_group_markers if len(points) > 30 else _labelled_markers)(ax, points)
    _front_and_marks(ax, front, highlight, paper_rate)
    xs = [p["rms"] for p in points if np.isfinite(p["rms"]) and p["rms"] > 0]
    if xs and max(xs) / min(xs) > 20:
        ax.set_xscale("log")
    ax.set_xlabel(f"RMS tracking error after the transient [{unit}] (mean over followers)")
    ax.set_ylabel("event savings (rate) [%]")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return _save(fig, path)


__all__ = [
    "tracking",
    "weights",
    "identifier_target",
    "control_signals",
    "inter_event_intervals",
    "inter_event_histogram",
    "k_u",
    "compare_tracking",
    "compare_errors",
    "tradeoff",
]
