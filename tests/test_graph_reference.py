"""Graph checks and the leader's analytic derivatives."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from etc_mujoco.config import LeaderConfig
from etc_mujoco.errors import ConfigError
from etc_mujoco.problem import graph as G
from etc_mujoco.problem.reference import Reference


def test_paper_graph_laplacian_and_eta():
    g = G.build("paper", 3)
    np.testing.assert_array_equal(g.laplacian, [[0, 0, 0], [-1, 1, 0], [-1, 0, 1]])
    np.testing.assert_array_equal(g.eta, [1, 1, 1])
    np.testing.assert_array_equal(g.pinning, [1, 0, 0])


@pytest.mark.parametrize("kind", ["chain", "star", "ring", "tree"])
def test_generated_graphs_reach_every_follower(kind):
    g = G.build(kind, 20, rng=np.random.default_rng(3))
    assert G.unreachable(g.adjacency, g.pinning) == []
    assert np.all(g.eta > 0)


def test_unreachable_follower_is_an_error():
    a = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0]], float)
    with pytest.raises(ConfigError, match="followers 3 cannot be reached"):
        G.Graph(a, np.array([1.0, 0, 0]))


@pytest.mark.parametrize(
    "a,b,match",
    [
        (np.zeros((2, 3)), np.zeros(2), "square"),
        (np.array([[1.0, 0], [1, 0]]), np.array([1.0, 0]), "self-loop at follower 1"),
        (np.array([[0.0, -1], [1, 0]]), np.array([1.0, 0]), r"adjacency\[0\]\[1\] must be >= 0"),
        (np.zeros((2, 2)), np.zeros(3), "pinning must have 2 entries"),
    ],
)
def test_malformed_graphs(a, b, match):
    with pytest.raises(ConfigError, match=match):
        G.validate(a, b)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 7), data=st.data())
def test_validator_agrees_with_matrix_criterion(n, data):
    """Property: the graph is accepted iff every follower is reachable, iff ℒ + ℬ is non-singular
    with an M-matrix structure (for 0/1 weights: iff reachable)."""
    a = np.array(
        data.draw(st.lists(st.lists(st.sampled_from([0.0, 1.0]), min_size=n, max_size=n), min_size=n, max_size=n))
    )
    np.fill_diagonal(a, 0.0)
    b = np.array(data.draw(st.lists(st.sampled_from([0.0, 1.0]), min_size=n, max_size=n)))
    lap = np.diag(a.sum(1)) - a
    # Reachability by matrix powers, independent of the BFS in graph.py.
    reach = (b > 0).astype(float)
    for _ in range(n):
        reach = np.minimum(1.0, reach + a @ reach)
    all_reached = bool(np.all(reach > 0))
    try:
        G.validate(a, b)
        accepted = True
    except ConfigError:
        accepted = False
    assert accepted == all_reached
    if all_reached:
        assert abs(np.linalg.det(lap + np.diag(b))) > 1e-9


@pytest.mark.parametrize(
    "cfg",
    [
        LeaderConfig(),
        LeaderConfig(shape="sine", amplitude=0.4, frequency=2.0),
        LeaderConfig(shape="chirp", amplitude=1.0, frequency=0.5, time_scale=2.0, offset=0.3),
        LeaderConfig(shape="constant", amplitude=0.5),
    ],
)
def test_reference_derivatives_match_finite_differences(cfg):
    ref = Reference(cfg)
    t = np.linspace(0.0, 15.0, 3001)
    y, yd, ydd = ref(t)
    h = 1e-5
    yp, ydp, _ = ref(t + h)
    ym, ydm, _ = ref(t - h)
    np.testing.assert_allclose(yd, (yp - ym) / (2 * h), atol=1e-5 * (1 + np.abs(yd).max()))
    np.testing.assert_allclose(ydd, (ydp - ydm) / (2 * h), atol=1e-4 * (1 + np.abs(ydd).max()))


def test_paper_reference_values():
    y, yd, _ = Reference(LeaderConfig())(0.0)
    assert y == pytest.approx(0.1) and yd == pytest.approx(0.8)  # 0.8·cos0·cos0·1
    t = 1.3
    expect = 0.8 * np.cos(2 * t) * np.sin(t + 0.5 * t * t) + 0.2 * np.sin(t) ** 2 + 0.1
    assert Reference(LeaderConfig())(t)[0] == pytest.approx(expect, abs=1e-15)


def test_graph_file_errors_are_one_line(tmp_path):
    with pytest.raises(ConfigError, match="graph file is a directory"):
        G.load_file(tmp_path)
    with pytest.raises(ConfigError, match="graph file not found"):
        G.load_file(tmp_path / "none.toml")
    good = tmp_path / "g.toml"
    good.write_text("adjacency = [[0, 0], [1, 0]]\npinning = [1, 0]\n")
    a, b = G.load_file(good)
    assert G.build("file", 2, file=str(good)).eta.tolist() == [1.0, 1.0] and a.shape == (2, 2)
