"""The figures module: plots drawn from arrays, on the edge cases of short runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from etc_mujoco import figures


def test_identifier_target_of_a_run_shorter_than_its_window(tmp_path: Path, monkeypatch):
    """A 0.3-s run (30 periods) against the 0.5-s moving window (reproduce --duration 0.3 crashed
    here): the RMS row has one point per period, and ĥ = h*/2 reads 0.5 away from the edges."""
    t = np.arange(30) * 0.01
    h = np.ones((30, 1))
    seen: list[np.ndarray] = []
    real_plot = figures.plt.Axes.plot

    def plot(ax, x, y=None, *args, **kwargs):
        if y is not None and kwargs.get("label", "").startswith("step"):
            seen.append(np.asarray(y))
        return real_plot(ax, x, y, *args, **kwargs) if y is not None else real_plot(ax, x, *args, **kwargs)

    monkeypatch.setattr(figures.plt.Axes, "plot", plot)
    figures.identifier_target(
        t, {"h_true_1": h, "h_hat_1": h / 2, "h_true_2": h, "h_hat_2": h / 2}, tmp_path / "i.png", title="t"
    )
    assert len(seen) == 2 and all(s.shape == (30,) for s in seen)
    np.testing.assert_allclose(seen[0][10:20], 0.5, rtol=1e-12)  # |ĥ − h*| / |h*| away from the edges
