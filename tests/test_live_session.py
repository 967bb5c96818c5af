"""Watching a run as a person does: the layouts the viewers open on, joining late with the
official Foxglove client, a paced loop, a viewer that stalls, a web page that should not get in,
a port someone else holds.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_the_rerun_blueprint_has_the_views_docs_recordings_lists() -> None:
    """docs/recordings.md, "Default blueprint": per follower tab, 7 views for the paper controller
    (tracking, control & events, weights, inter-event/K_u, applied/saturation, identifier, RBF
    basis), 4 for PD (no networks), in that order."""
    from etc_mujoco.config import load
    from etc_mujoco.recording.rerun_blueprint import default_blueprint
    from etc_mujoco.sim.build import build_run
    from etc_mujoco.sim.recorded import run_meta

    names = {}
    for preset in (None, "pd"):
        cfg = load(preset=preset)
        parts = build_run(cfg)
        meta = run_meta(cfg, parts.plant, parts.graph, parts.controller)
        arms, tabs = default_blueprint(meta).root_container.contents
        assert type(arms).__name__ == "Spatial3DView" and [t.name for t in tabs.contents] == [
            f"follower {i}" for i in range(1, 4)
        ]
        names[preset] = [v.name.split(": ", 1)[1] for v in tabs.contents[0].contents]
    assert names[None] == [
        "tracking",
        "control & events",
        "weights",
        "inter-event, K_u",
        "applied torque, saturation",
        "identifier ĥ_k vs true h*_k",
        "RBF basis activation max S",
    ]
    assert names["pd"] == ["tracking", "control & events", "inter-event, K_u", "applied torque, saturation"]
    doc = (ROOT / "docs/recordings.md").read_text()
    assert "7 views\n  for the paper controller, 4 for PD" in doc and "2×2 grid" not in doc
