"""The loop's fused and in-place forms (issue 15, item 5) are the reference formulas bit for bit.

The hot path computes the paper's laws with fewer numpy calls: both steps' network outputs from
one multiply and one reduction, the exact flows in place, both ETC candidates in one pass, the
weight norms and diagnostics written into one block that the trajectory stores in one assignment.
Each is compared here with the plain function of :mod:`etc_mujoco.control.laws` (the oracle the
rest of the suite checks by hand) by its bytes, for follower counts where numpy's reduction order
could differ (N = 1: pairwise over the nodes; N > 1: sequential), on the controller's node-major
layout. A single run is also compared with the same run written through the per-name paths.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.control import laws, make_controller
from etc_mujoco.control.base import Observation
from etc_mujoco.plant.plant import Plant
from etc_mujoco.problem import graph as G
from etc_mujoco.sim import simulate
from etc_mujoco.sim.build import build_controller, make_graph

SIZES = (1, 2, 3, 8, 300)


def _node_major(rng: np.random.Generator, n_steps: int, n: int, p: int = 9) -> np.ndarray:
    """An ``(n_steps, N, p)`` view of a ``(n_steps, p, N)`` array, as the controller stores weights."""
    return rng.normal(size=(n_steps, p, n)).swapaxes(-1, -2)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


@pytest.mark.parametrize("n", SIZES)
def test_in_place_flows_equal_the_returning_flows(n):
    rng = np.random.default_rng(n)
    W_u, W_c, W_h = (_node_major(rng, 2, n) for _ in range(3))
    Q_J, Q_h = (np.abs(_node_major(rng, 2, n)) for _ in range(2))
    z = rng.normal(size=(2, n))
    ref_u, ref_c = laws.actor_critic_flow(W_u, W_c, Q_J, 13.0, 15.0, 0.01)
    gap = _node_major(rng, 2, n)
    np.subtract(W_u, W_c, gap)
    laws.actor_critic_flow_into(W_u, W_c, gap, Q_J, 13.0, 15.0, 0.01)
    assert _same(W_u, ref_u) and _same(W_c, ref_c)
    for sigma in (0.0, 0.6):
        ref_h = laws.identifier_flow(W_h, Q_h, z, 2.0, sigma, 0.01)
        laws.identifier_flow_into(W_h, Q_h, z, 2.0, sigma, 0.01, _node_major(rng, 2, n))
        assert _same(W_h, ref_h)


@pytest.mark.parametrize("n", SIZES)
def test_fused_candidates_equal_eq18_and_eq19(n):
    rng = np.random.default_rng(10 + n)
    for scale in (1e-3, 1.0, 1e3):
        u, z = rng.normal(0.0, 10.0 * scale, n), rng.normal(0.0, scale, n)
        for lb, rho, rb, ups in ((3.0, 0.28, 3.0, 0.3), tuple(rng.uniform(0.1, 5.0, n) for _ in range(4))):
            both = laws.kappa_both(u, z, lb, rho, rb, ups, signed=False)
            signed = laws.kappa_both(u, z, lb, rho, rb, ups, signed=True)
            assert _same(both[0], laws.kappa_static(u, z, lb, ups))
            assert _same(both[1], laws.kappa_dynamic(u, z, rho, rb, ups))
            assert _same(signed[0], both[0])
            assert _same(signed[1], laws.kappa_dynamic_signed(u, z, rho, rb, ups))


@pytest.mark.parametrize("actor", [True, False])
def test_control_laws_from_network_outputs_equal_the_laws(actor):
    rng = np.random.default_rng(3)
    n = 5
    W_h, Q_h, W_u, Q_J = (_node_major(rng, 1, n)[0] for _ in range(4))
    z, eta = rng.normal(size=n), rng.uniform(1.0, 3.0, n)
    h = laws._dot(W_h, Q_h)
    a = laws._dot(W_u, Q_J) if actor else None
    W, Q = (W_u, Q_J) if actor else (None, None)
    assert _same(laws.virtual_control_of(z, eta, 1.2, h, a), laws.virtual_control(z, eta, 1.2, W_h, Q_h, W, Q))
    assert _same(laws.optimal_control_of(z, 1.5, h, a), laws.optimal_control(z, 1.5, W_h, Q_h, W, Q))


def _controller(n: int, **over):
    cfg = dataclasses.replace(C.RunConfig().controller, **over)
    if n == 3:
        return make_controller(cfg, G.PAPER_ADJACENCY, G.PAPER_PINNING, 0.01)
    b = np.zeros(n)
    b[0] = 1.0
    return make_controller(cfg, G.chain(n), b, 0.01)


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("kind", ["optimal", "non-optimal"])
def test_controller_network_outputs_and_block_are_the_laws(n, kind):
    """ĥ_k (the diagnostic) and the weight norms of a period equal laws._dot and a norm of the
    weights before the period's flows; the output block's rows are the weight arrays themselves."""
    ctrl = _controller(n, kind=kind)
    rng = np.random.default_rng(n)
    obs = [
        Observation(t=0.01 * k, y=rng.normal(size=n), y_dot=rng.normal(size=n), y_r=0.2, y_r_dot=0.1, y_r_ddot=0.0)
        for k in range(4)
    ]
    ctrl.reset(obs[0])
    for o in obs:
        W_u, W_h = ctrl.W_u.copy(order="K"), ctrl.W_h.copy(order="K")  # node-major, as the controller's
        out = ctrl.step(o)
        Q_J, Q_h = ctrl._Q[0].swapaxes(-1, -2), ctrl._Q[1].swapaxes(-1, -2)  # this period's bases
        for k in range(2):
            assert _same(out.weights[f"h_hat_{k + 1}"], laws._dot(W_h[k], Q_h[k]))
            assert _same(out.weights[f"W_u_{k + 1}"], np.sqrt(np.add.reduce(W_u[k] * W_u[k], axis=-1)))
        u_star = laws.optimal_control(
            out.z[:, 1], ctrl.zeta[1], W_h[1], Q_h[1], W_u[1] if kind == "optimal" else None, Q_J[1]
        )
        assert _same(out.u_star, u_star)
        block = out.weight_block
        assert block is not None and len(block) == len(ctrl.weight_names) == len(out.weights)
        for row, (name, w) in zip(block, out.weights.items()):
            assert np.shares_memory(row, w) and _same(row, w), name


def test_trajectory_rows_equal_the_per_name_store():
    """A run stored through the output block (one assignment per period) and the same run with the
    block withheld (every weight row by name, the path of controllers without a block) are equal."""
    cfg = C.load(
        overrides={"sim.duration": 1.0, "record.mcap": False, "record.rerun": False, "record.identifier_target": True}
    )
    fast = simulate(cfg)
    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    ctrl = build_controller(cfg, make_graph(cfg), plant)

    class NoBlock:
        order, weight_names = ctrl.order, ctrl.weight_names

        def reset(self, obs):
            ctrl.reset(obs)

        def step(self, obs):
            return dataclasses.replace(ctrl.step(obs), weight_block=None)

        def summary(self):
            return ctrl.summary()

    slow = simulate(cfg, controller=NoBlock(), plant=plant)
    assert list(fast.trajectory.weights) == list(slow.trajectory.weights)
    assert "h_true_1" in fast.trajectory.weights  # names beyond the block are stored by name
    for name, w in fast.trajectory.weights.items():
        assert w.flags.c_contiguous and _same(w, slow.trajectory.weights[name]), name
    assert _same(fast.trajectory.y, slow.trajectory.y)


def test_event_counts_equal_a_count_of_the_history():
    ctrl = _controller(3)
    rng = np.random.default_rng(7)
    fired, dynamic = [], []
    for k in range(200):
        o = Observation(t=0.01 * k, y=rng.normal(size=3), y_dot=rng.normal(size=3), y_r=0.0, y_r_dot=0.0, y_r_ddot=0.0)
        out = ctrl.step(o)
        fired.append(out.triggered)
        dynamic.append(out.mode == 1)
    f, d = np.array(fired), np.array(dynamic)
    tr = ctrl.trigger
    assert 0 < f.sum() < f.size and 0 < d.sum() < d.size  # both regimes and both outcomes occur
    np.testing.assert_array_equal(tr.static_events, (f & ~d).sum(axis=0))
    np.testing.assert_array_equal(tr.dynamic_events, (f & d).sum(axis=0))
    s = ctrl.summary()
    assert s["events"] == f.sum(axis=0).tolist() and s["static_events"] == (f & ~d).sum(axis=0).tolist()


def test_graph_checks_read_once_and_same_verdicts():
    """make_controller(checked=True) skips the N² checks a Graph already made; without it the
    same refusals as before (a follower the leader cannot reach)."""
    a = G.chain(4)
    a[2, 1] = 0.0  # followers 3 and 4 cut off
    b = np.array([1.0, 0.0, 0.0, 0.0])
    assert G.unreachable(a, b) == [2, 3]
    with pytest.raises(C.ConfigError, match="followers 3, 4 cannot be reached"):
        make_controller(C.RunConfig().controller, a, b, 0.01)
    for big in (2e12, -2e12):  # max |a| from max and min: both signs are caught, the entry is named
        with pytest.raises(C.ConfigError, match=r"adjacency\[1\]\[0\] = .* is out of range"):
            G.validate(np.array([[0.0, 0.0], [big, 0.0]]), np.ones(2))


def test_unreachable_sparse_and_dense_paths_agree_with_a_plain_search():
    """The edge-list search (≤ 8 edges per follower) and the column search give the followers a
    plain breadth-first search over the dense matrix does not reach."""

    def plain(a, b):
        seen = {i for i in range(len(b)) if b[i] > 0}
        todo = list(seen)
        while todo:
            j = todo.pop()
            for i in range(len(b)):
                if a[i, j] > 0 and i not in seen:
                    seen.add(i)
                    todo.append(i)
        return sorted(set(range(len(b))) - seen)

    rng = np.random.default_rng(5)
    dense = 0
    for trial in range(200):
        n = int(rng.integers(1, 30))
        a = (rng.random((n, n)) < rng.random() * (0.15 if trial % 2 else 1.0)) * rng.random((n, n))
        np.fill_diagonal(a, 0.0)
        b = (rng.random(n) < 0.2).astype(float)
        dense += np.count_nonzero(a > 0) > 8 * n
        assert G.unreachable(a, b) == plain(a, b)
    assert 0 < dense < 200  # both paths ran


def _period_formula(t0: float, sub_t: np.ndarray, t0_fault: np.ndarray, mu: np.ndarray) -> tuple:
    """The time-only constants of one period as the plant formed them per period before the table."""
    ts = t0 + sub_t
    s = ts[:, None] - t0_fault
    neg_c = -np.where(s >= 0.0, 1.0 - np.exp(-mu * np.maximum(s, 0.0)), 0.0)
    return ts, (0.1 * np.sin(ts)).tolist(), neg_c


@pytest.mark.parametrize("n", (1, 3, 3000))
def test_time_table_equals_the_per_period_formula(n):
    from etc_mujoco.plant.period_times import TimeTable

    rng = np.random.default_rng(n)
    dt, n_sub = 0.01, 5
    sub_t = np.arange(n_sub) * 0.002
    t0_fault = rng.uniform(0.0, 0.5, n)
    mu = rng.uniform(0.5, 5.0, n)
    table = TimeTable(dt, sub_t, t0_fault, -mu, fault_on=True, fault_start=float(t0_fault.min()), need_f=True)
    # the loop's grid times across several blocks, then times off the grid and a jump back onto it
    times = [k * dt for k in range(2 * table.block + 7)] + [0.123, 0.5 + 1e-13, 17 * dt, 18 * dt]
    for t0 in times:
        got = table.period(t0)
        ts, st, neg_c = _period_formula(t0, sub_t, t0_fault, mu)
        assert _same(got.ts, ts) and got.st == st
        assert got.fault == bool(ts[-1] >= t0_fault.min())
        if got.fault:
            assert _same(got.neg_c, neg_c)
    assert table.block >= 1 and table.block * n_sub * n <= max(1 << 16, n_sub * n)


def test_summary_columns_equal_their_per_follower_loops():
    """settling_time and the trigger's shortest inter-event gap, computed column-wise, equal the
    per-follower loops they replaced (NaN errors, never/always settled, 0/1/many events)."""
    from etc_mujoco.problem import metrics

    rng = np.random.default_rng(5)
    k, n = 60, 7
    t = np.arange(k) * 0.01
    e = rng.normal(size=(k, n)) * np.linspace(1.0, 0.0, k)[:, None]
    e[:, 0] = 0.0  # always inside
    e[-1, 1] = 1.0  # outside at the last row: never settles
    e[10, 2] = np.nan
    want = np.full(n, np.nan)
    for i in range(n):
        out = np.flatnonzero(~(np.abs(e[:, i]) <= 0.05))
        want[i] = t[0] if out.size == 0 else (t[out[-1] + 1] if out[-1] + 1 < k else np.nan)
    assert _same(metrics.settling_time(t, e, 0.05), want)
    times = np.cumsum(rng.uniform(0.005, 0.02, k))
    fired = rng.random((k, n)) < 0.3
    fired[:, 0], fired[:, 1] = False, False
    fired[7, 1] = True  # one event
    plain = [float(np.min(np.diff(times[fired[:, i]]))) if fired[:, i].sum() > 1 else None for i in range(n)]
    assert metrics.min_gaps(times.tolist(), list(fired), n) == plain and plain[0] is None and plain[1] is None


@pytest.mark.parametrize("sizes", ([4], [2, 3, 1], [3, 3, 3, 3]))
def test_noise_chunks_reused_give_the_one_stream(sizes):
    """The reused chunk buffer (filled in place for one block) and blocks that straddle refills give
    the numbers of one standard_normal((steps, size)) call per block, in order."""
    from etc_mujoco.plant.noise import NormalSource

    ref = np.concatenate([np.random.default_rng(10 + i).standard_normal((200, s)) for i, s in enumerate(sizes)], 1)
    src = NormalSource([np.random.default_rng(10 + i) for i in range(len(sizes))], sizes, chunk=7)
    rng, got, pos = np.random.default_rng(0), [], 0
    while pos < 190:
        k = int(rng.integers(1, 12))
        block = src.draw()[None].copy() if rng.random() < 0.3 else np.array(src.draw_block(k))
        got.append(block)
        pos += block.shape[0]
    drawn = np.concatenate(got)
    assert _same(drawn, ref[: drawn.shape[0]])


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("weighted", (False, True))
def test_both_neighbour_sums_equal_two_single_sums(n, weighted):
    """The controller's z_1 and v take both neighbour sums from one bincount over the doubled edge
    list: each equals Neighbours.sum by its bytes (unit weights and weights that are not 1)."""
    rng = np.random.default_rng(n)
    a = (rng.random((n, n)) < min(1.0, 3.0 / n)) * (rng.uniform(0.1, 3.0, (n, n)) if weighted else 1.0)
    np.fill_diagonal(a, 0.0)
    nb = laws.Neighbours.from_dense(a)
    x, y = rng.normal(size=n) * 1e3, rng.normal(size=n)
    sx, sy = nb.sum_both(x, y)
    assert _same(sx, nb.sum(x)) and _same(sy, nb.sum(y))
    assert _same(sx, laws.neighbour_sum(nb, x))


@pytest.mark.parametrize(("preset", "want"), ((None, "0"), ("1", "1")))
def test_cli_turns_numpy_hugepages_off_before_numpy_is_imported(preset, want):
    """The CLI's processes run with NUMPY_MADVISE_HUGEPAGE=0 unless it is set (numpy reads it once,
    at import: the entry point must set it before anything imports numpy)."""
    import os
    import subprocess
    import sys

    code = (
        "import os, sys; sys.argv = ['etc-mujoco', '--version']\n"
        "from etc_mujoco.__main__ import entry\n"
        "assert 'numpy' not in sys.modules\n"
        "try:\n    entry()\nexcept SystemExit:\n    pass\n"
        "print(os.environ['NUMPY_MADVISE_HUGEPAGE'])\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if preset is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = preset
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == want
