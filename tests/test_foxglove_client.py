"""run.mcap as Foxglove's open-source app (Lichtblick) sees it, through its own parsers.

tests/node/foxglove_client.cjs runs Lichtblick's channel parsers (json/jsonschema and protobuf)
and its message-path grammar, vendored unchanged in tests/node/lichtblick/, on a recording and on
docs/foxglove-layout.json. Skipped when node or the npm packages are absent (.ci/run installs
them); everything else about the file is checked in Python in test_recording.py.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).parents[1]
NEEDED = ("@mcap/core", "fzstd", "typescript", "nearley", "protobufjs", "@protobufjs/base64")


def _node(script: str, *args: str, needed: tuple[str, ...] = NEEDED) -> dict:
    """The JSON that ``node tests/node/SCRIPT ARGS`` prints; skipped without node or ``needed``."""
    node = shutil.which("node")
    modules = Path(os.environ.get("ETC_MUJOCO_NODE_MODULES", ROOT / ".ci/node/node_modules"))
    if node is None or not all((modules / name).is_dir() for name in needed):
        pytest.skip(f"node or the npm packages {', '.join(needed)} are absent (.ci/run installs them)")
    r = subprocess.run(
        [node, str(ROOT / "tests/node" / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NODE_PATH": str(modules)},
        check=False,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


def _client(run_dir: Path, layout: Path) -> dict:
    return _node("foxglove_client.cjs", str(run_dir / "run.mcap"), str(layout))


def _counts(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        for _, channel, _ in make_reader(f).iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def _reaches_world(frame: str, parent_of: dict[str, str]) -> bool:
    seen = set()
    while frame != "world":
        if frame in seen or frame not in parent_of:
            return False
        seen.add(frame)
        frame = parent_of[frame]
    return True


SCENARIOS = {
    "paper-3": {},
    "pd-3": {"controller": "pd"},  # no networks: its layout has no weights plot
    "chain-13": {"scene.n_followers": 13, "graph.kind": "chain", "scene.theta0": [0.0]},  # packed layout
}


@pytest.fixture(scope="module", params=list(SCENARIOS))
def recorded(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A short real run and what Lichtblick's code makes of it and of the layout the run wrote
    beside its run.mcap (foxglove-layout.json: for its N and its controller's weights)."""
    from etc_mujoco.config import load
    from etc_mujoco.sim import run

    over: dict[str, object] = {"sim.duration": 0.3, "record.rerun": False, **SCENARIOS[request.param]}
    preset = over.pop("controller", None)
    run_dir = run(load(preset=preset, overrides=over), out=tmp_path_factory.mktemp("fx")).run_dir
    return run_dir, _client(run_dir, run_dir / "foxglove-layout.json")


def test_the_paper_run_writes_the_shipped_layout(recorded: tuple[Path, dict]) -> None:
    run_dir, _ = recorded
    layout = (run_dir / "foxglove-layout.json").read_text()
    three_tabs = layout.count('"title": "follower ') == 3
    if run_dir.name.endswith("-paper-s0") and three_tabs:  # the paper scenario: the layout docs/ ships
        assert layout == (ROOT / "docs/foxglove-layout.json").read_text()
    assert ("weights" in layout) == ("-pd-" not in run_dir.name)


def test_every_channel_parses_and_every_message_decodes_in_lichtblick(recorded: tuple[Path, dict]) -> None:
    run_dir, got = recorded
    counts = _counts(run_dir / "run.mcap")
    assert set(got["topics"]) == set(counts)
    for topic, t in got["topics"].items():
        assert t["error"] is None, f"{topic}: Lichtblick cannot parse its schema: {t['error']}"
        assert t["decodeErrors"] == [], f"{topic}: {t['decodeErrors']}"
        assert t["messages"] == counts[topic], topic
        assert t["fields"], f"{topic}: no fields for the panels"
    assert got["topics"]["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert got["topics"]["/scene"]["schemaName"] == "foxglove.SceneUpdate"


def test_the_3d_panel_can_place_every_entity_and_the_arm_follows_y(recorded: tuple[Path, dict]) -> None:
    """Every frame the scene entities are attached to reaches the layout's fixed frame `world`
    through the transforms, and the decoded joint rotation of the last /tf message is the joint
    angle of the last /follower/1/state (the arm's hinge turns about +y)."""
    _, got = recorded
    parent_of = dict(edge.split(" -> ")[::-1] for edge in got["frameEdges"])
    assert got["entityFrames"] and all(_reaches_world(f, parent_of) for f in got["entityFrames"])
    tf = {t["child_frame_id"]: t for t in got["topics"]["/tf"]["last"]["transforms"]}
    q = tf["follower1/joint"]["rotation"]
    topics = got["topics"]
    if "/follower/1/state" in topics:
        state = topics["/follower/1/state"]["last"]
        y1 = state["y"]
    else:  # packed layout (N > 12): element 0 of /followers/state.y is follower 1
        state = topics["/followers/state"]["last"]
        y1 = state["y"][0]
    assert tf["follower1/joint"]["timestamp"]["nsec"] == pytest.approx(state["t"] % 1 * 1e9, abs=1)
    assert 2 * math.atan2(q["y"], q["w"]) == pytest.approx(y1, abs=1e-9)


def test_every_plot_path_of_the_layout_resolves_to_a_number(recorded: tuple[Path, dict]) -> None:
    """Lichtblick's grammar parses every Plot path of the layout (docs/foxglove-layout.json; for
    N > 12 foxglove_layout(N), whose paths index the packed arrays), and each one names a topic of
    the recording and walks its datatypes to a numeric field."""
    _, got = recorded
    assert len(got["paths"]) >= 3 * 5  # per follower tab: y, y_r, u, kappa, events (+ 3 weights)
    bad = {path: r["error"] for path, r in got["paths"].items() if "error" in r}
    assert bad == {}


def _lichtblick_layout(layout: Path) -> dict:
    """What Lichtblick's own layout code (validateLayoutData, getPanelTypeFromId) makes of a file:
    tests/node/lichtblick_layout.cjs."""
    return _node("lichtblick_layout.cjs", str(layout), needed=("typescript",))


def test_lichtblick_accepts_the_shipped_lichtblick_layout_and_refuses_the_foxglove_one() -> None:
    """docs/lichtblick-layout.json passes Lichtblick's validateLayoutData; foxglove-layout.json (the
    Foxglove SDK's format) is refused by the same code, as Lichtblick's Import does."""
    got = _lichtblick_layout(ROOT / "docs/lichtblick-layout.json")
    assert got["valid"] and got["error"] is None
    foxglove = _lichtblick_layout(ROOT / "docs/foxglove-layout.json")
    assert not foxglove["valid"] and "configById" in foxglove["error"]


def test_every_run_writes_a_lichtblick_layout_whose_panels_load(recorded: tuple[Path, dict]) -> None:
    """The run's lichtblick-layout.json: validateLayoutData accepts it; every panel of the tree and
    of the tabs has a config; a 3D panel (type "3D") shows /scene, which the recording has; one
    tab per follower with Plot panels whose series are all enabled; the event series is there; and
    every Plot path resolves through the recording's datatypes to a number (foxglove_client.cjs)."""
    run_dir, _ = recorded
    layout = run_dir / "lichtblick-layout.json"
    got = _lichtblick_layout(layout)
    assert got["valid"], got["error"]
    assert got["missing"] == []
    types = [p["type"] for p in got["panels"]]
    with open(run_dir / "run.mcap", "rb") as f:
        n = int(next(m for m in make_reader(f).iter_metadata() if m.name == "run").metadata["n_followers"])
    tabs = json.loads(layout.read_text())["configById"]["Tab!followers"]["tabs"]
    assert [t["title"] for t in tabs] == [f"follower {i}" for i in range(1, min(n, 12) + 1)]
    assert types.count("3D") == 1 and types.count("Tab") == 1 and types.count("Plot") >= 2 * len(tabs)
    counts = _counts(run_dir / "run.mcap")
    assert got["topics3d"] == ["/scene"] and counts["/scene"] == 1
    assert got["plots"] and all(p["enabled"] is True for p in got["plots"])
    assert sum("/events{follower==" in p["value"] for p in got["plots"]) == len(tabs)
    if run_dir.name.endswith("-paper-s0") and len(tabs) == 3:  # the paper scenario: the layout docs/ ships
        assert layout.read_text() == (ROOT / "docs/lichtblick-layout.json").read_text()
    paths = _client(run_dir, layout)["paths"]
    assert len(paths) == len({p["value"] for p in got["plots"]})
    assert {path: r["error"] for path, r in paths.items() if "error" in r} == {}
