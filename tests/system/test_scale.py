"""Scale: many followers, batched Monte Carlo replicas, the benchmark command (issue 6)."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from etc_mujoco import cli, config as C
from etc_mujoco.control import make_controller
from etc_mujoco.control.base import Observation
from etc_mujoco.montecarlo import replica_config, run_replicas, simulate_batch, statistics
from etc_mujoco.problem.graph import unreachable
from etc_mujoco.sim import initial_positions, make_graph, simulate

#: vectorized vs per-follower evaluation of the same equations: only summation order differs
TOL_STEP = 1e-12

pytestmark = pytest.mark.filterwarnings("ignore::etc_mujoco.errors.ParameterConditionWarning")


def _cfg(n=20, graph="chain", duration=0.5, preset="paper", **over):
    o = {
        "sim.duration": duration,
        "scene.n_followers": n,
        "scene.theta0": [0.0],
        "scene.theta0_spread": 0.3,
        "graph.kind": graph,
        "record.mcap": False,
        "record.rerun": False,
    }
    if n == 3 and graph == "paper":
        o.pop("scene.theta0")
    o.update(over)
    return C.load(None, preset=preset, overrides=o)


@pytest.mark.parametrize("graph", ["chain", "star", "tree"])
def test_twenty_followers_run_and_are_reachable(graph):
    cfg = _cfg(graph=graph, **{"sim.seed": 3})
    g = make_graph(cfg)
    assert g.n == 20 and unreachable(g.adjacency, g.pinning) == []
    res = simulate(cfg)
    assert res.status == "ok", res.error
    tr = res.trajectory
    assert tr.y.shape == (cfg.sim.n_steps, 20) and np.all(np.isfinite(tr.y))
    assert len(res.summary["followers"]) == 20


def test_seeded_initial_spread_is_reproducible_and_in_range():
    cfg = _cfg(**{"sim.seed": 11})
    a, b = initial_positions(cfg), initial_positions(cfg)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a) <= 0.3) and np.std(a) > 0
    assert not np.array_equal(a, initial_positions(replica_config(cfg, 1)))


def _rbf(chi, centres, width):
    """Gaussian node l: exp(−Σ_d (χ_d − c̄_l)²/b²), for one follower."""
    return np.array([np.exp(-sum((x - c) ** 2 for x in chi) / width**2) for c in centres])


def test_vectorized_step_matches_per_follower_loop():
    """eqs. (2), (12), (16) evaluated follower by follower equal the controller's vectorized step."""
    cfg = _cfg(graph="tree", **{"sim.seed": 4})
    g = make_graph(cfg)
    ctrl = make_controller(cfg.controller, g.adjacency, g.pinning, cfg.sim.control_dt)
    rng = np.random.default_rng(0)
    n, p = 20, cfg.controller.rbf_nodes
    obs = Observation(t=0.3, y=rng.normal(0, 0.3, n), y_dot=rng.normal(0, 1, n), y_r=0.2, y_r_dot=-0.4, y_r_ddot=1.0)
    ctrl.reset(obs)
    for k in range(2):  # non-trivial weights
        ctrl.W_h[k] = rng.normal(size=(n, p))
        ctrl.W_u[k] = rng.normal(size=(n, p))
    W_h = [w.copy() for w in ctrl.W_h]
    W_u = [w.copy() for w in ctrl.W_u]
    out = ctrl.step(obs)

    c = cfg.controller
    zeta = c.zeta * 2 if len(c.zeta) == 1 else c.zeta
    centres = np.linspace(-c.rbf_span, c.rbf_span, p)
    A, b = g.adjacency, g.pinning
    for i in range(n):
        eta = sum(A[i]) + b[i]
        z1 = sum(A[i, j] * (obs.y[i] - obs.y[j]) for j in range(n)) + b[i] * (obs.y[i] - obs.y_r)  # eq. (2)
        v = (sum(A[i, j] * obs.y_dot[j] for j in range(n)) + b[i] * obs.y_r_dot) / eta
        QJ1, Qh1 = _rbf([z1], centres, c.rbf_width), _rbf([z1, obs.y[i], v], centres, c.rbf_width)
        u1 = -(zeta[0] * z1 + W_h[0][i] @ Qh1 + 0.5 * W_u[0][i] @ QJ1) / eta  # eq. (12)
        z2 = obs.y_dot[i] - u1
        QJ2, Qh2 = _rbf([z2], centres, c.rbf_width), _rbf([z2, obs.y[i], obs.y_dot[i], 0.0], centres, c.rbf_width)
        u_star = -zeta[1] * z2 - W_h[1][i] @ Qh2 - 0.5 * W_u[1][i] @ QJ2  # eq. (16)
        np.testing.assert_allclose(out.z[i], [z1, z2], rtol=0, atol=TOL_STEP)
        np.testing.assert_allclose(out.u_star[i], u_star, rtol=TOL_STEP, atol=TOL_STEP)


@pytest.mark.parametrize("preset,spacing", [("paper", 0.0), ("tuned", 0.0), ("paper", 4.0)])
def test_batch_replica_equals_single_run_bit_for_bit(preset, spacing):
    """Replica r of a batch is the single run with seed base + r, also with the arms spaced apart
    (every replica block at the single run's positions)."""
    cfg = _cfg(n=3, graph="paper", duration=1.5, preset=preset, **{"sim.seed": 5, "scene.spacing": spacing})
    batch = simulate_batch(cfg, [0, 1, 2])
    assert batch.status == "ok"
    for r in range(3):
        single = simulate(replica_config(cfg, r)).trajectory
        sl = slice(3 * r, 3 * r + 3)
        for name in ("y", "y_dot", "u", "torque", "u_star", "triggered"):
            np.testing.assert_array_equal(
                getattr(batch.trajectory, name)[:, sl], getattr(single, name), err_msg=f"replica {r} {name}"
            )


def test_montecarlo_statistics_identical_for_one_and_two_workers(tmp_path):
    # settle_after inside the run, so the RMS/max-error statistics are real numbers, not NaN = NaN
    cfg = _cfg(n=3, graph="paper", duration=0.6, **{"sim.seed": 20, "metrics.settle_after": 0.2})
    one = run_replicas(cfg, 4, workers=1)  # one batch of 4
    two = run_replicas(cfg, 4, workers=2)  # two processes, batches of 2
    odd = run_replicas(cfg, 4, workers=1, batch=3)  # batches of 3 and 1
    for other in (two, odd):
        for f in ("replicas", "e2", "z2", "rate", "rms", "max_e", "diverged"):
            np.testing.assert_array_equal(getattr(one, f), getattr(other, f), err_msg=f)
    s1, s2 = statistics(cfg, one, 0.5), statistics(cfg, two, 0.5)
    for key in ("e2", "z2"):
        for q in s1[key]:
            np.testing.assert_array_equal(s1[key][q], s2[key][q])
    assert np.all(np.isfinite(one.rms)) and np.all(one.max_e > 0)
    assert repr(s1["verdict"]) == repr(s2["verdict"])


def test_montecarlo_command_writes_its_directory(tmp_path):
    rc = cli.main(
        ["montecarlo", "--seeds", "3", "--duration", "0.5", "--workers", "1", "--quiet", "--out", str(tmp_path)]
    )
    assert rc == 0
    (d,) = tmp_path.iterdir()
    for f in ("montecarlo.csv", "followers.csv", "montecarlo.png", "summary.md", "summary.json", "config.toml"):
        assert (d / f).stat().st_size > 0, f
    assert "Verdict" in (d / "summary.md").read_text()


def test_bench_quick_measures_what_it_prints(capsys, tmp_path):
    """Every case prints, and its numbers hold together: finite positive times, the physics-only
    floor below the full loop it is part of, ratios that are the quotients of the printed times,
    recordings that were written, batched sweep rows identical to the per-point ones."""
    from etc_mujoco.bench import QUICK, RECORD_EVERY_LARGE

    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--quick", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    lines = {ln.split(" ", 1)[0]: ln for ln in text.splitlines() if ln.startswith("(")}
    r = json.loads(out.read_text())
    assert set(lines) == {"(1)", "(2)", "(2i)", "(2p)", "(2b)", "(3)", "(4)", "(5)", "(6)", "(7)"}
    # each case ran the size the quick plan gives it, and prints the number it stored
    assert (r["paper_vs_floor"]["n"], r["paper_vs_floor"]["duration"]) == (3, QUICK.paper_duration)
    assert [x["n"] for x in r["large"]] == list(QUICK.large_n)
    assert (r["recorders_large"]["n"], r["recorders_large"]["every"]) == (QUICK.recorders_n[0], RECORD_EVERY_LARGE)
    assert r["montecarlo"]["seeds"] == QUICK.mc_seeds and r["memory"]["n"] == QUICK.large_n[-1]
    assert f"= {r['paper_vs_floor']['ratio']:.1f}x" in lines["(1)"]
    for mode in ("inline", "process"):  # the loop with recorders in both encoder modes, no goal
        rec = r[f"recorders_{mode}"]
        assert (rec["n"], rec["every"], rec["encoder"]) == (3, 1, mode)
        assert f"= {rec['ratio']:.2f}x" in lines[f"(2{mode[0]})"] and f"encoder {mode}" in lines[f"(2{mode[0]})"]
    assert f"= {r['recorders_large']['ratio']:.2f}x" in lines["(2b)"]
    assert f"= {r['montecarlo']['speedup']:.1f}x faster" in lines["(4)"]
    for loop in [r["paper_vs_floor"], *r["large"]]:
        # the floor is the same physics as the run (no timing comparison: a loaded machine can
        # invert two short timings); each took time
        periods = round(loop["duration"] / 0.01)  # control_dt = 0.01 s
        assert (
            loop["floor_steps"] == loop["run_steps"]
            and loop["run_steps"] % periods == 0
            and loop["run_steps"] >= periods
        )
        assert loop["floor_s"] > 0 and loop["run_s"] > 0 and math.isfinite(loop["run_s"])
        assert loop["ratio"] == pytest.approx(loop["run_s"] / loop["floor_s"], rel=1e-12)
    for rec in (r["recorders_inline"], r["recorders_process"], r["recorders_large"]):
        assert rec["with_s"] > 0 and rec["without_s"] > 0 and math.isfinite(rec["cpu_ratio"])
        assert rec["ratio"] == pytest.approx(rec["with_s"] / rec["without_s"], rel=1e-12)
        assert rec["mcap_mb"] > 0 and rec["rrd_mb"] > 0  # the recorders really wrote their files
        assert rec["encoder"] in ("process", "inline") and 0 < rec["run_cpu_ratio"] <= rec["cpu_ratio"] + 1e-12
    # (2): per message of the recorder's own file, against the SDK logging those messages
    sdk = r["recorders_sdk"]
    periods = round(QUICK.paper_duration / 0.01)
    assert sdk["periods"] == periods and sdk["messages"] >= 11 * periods  # 3 × 3 follower topics, /leader, /tf
    assert sdk["mcap_ratio"] == pytest.approx(sdk["mcap_us"] / sdk["sdk_us"], rel=1e-9)
    assert sdk["both_ratio"] == pytest.approx(sdk["both_us"] / sdk["sdk_us"], rel=1e-9)
    assert f"= {sdk['mcap_ratio']:.2f}x" in lines["(2)"] and f"{sdk['messages']} messages" in lines["(2)"]
    # (4)'s floor: the same replica-steps (every replica reached the run's end) through mujoco.rollout
    mc = r["montecarlo"]
    assert mc["replicas"] == QUICK.mc_seeds and mc["steps"] == round(QUICK.mc_duration / 0.002)
    assert mc["end_time"] == pytest.approx(QUICK.mc_duration, abs=1e-9)
    assert mc["floor_ratio"] == pytest.approx(mc["batched_s"] / mc["rollout_s"], rel=1e-12)
    assert f"= {mc['floor_ratio']:.2f}x" in lines["(4)"]
    mc = r["montecarlo"]
    assert mc["speedup"] == pytest.approx(mc["sequential_s"] / mc["batched_s"], rel=1e-12) and mc["speedup"] > 0
    assert r["sweep"]["identical"] is True and r["sweep"]["points"] > 1
    assert r["memory"]["tracemalloc_peak_mib"] > 0 and r["memory"]["process_peak_rss_mib"] > 0


def test_batched_sweep_rows_equal_single_runs_bit_for_bit(tmp_path):
    """A batched sweep (points as replica blocks, each with its own λ, ϱ, λ*, H_g) gives the rows of
    the single runs, and the grouping really batched them (one model per ζ)."""
    from etc_mujoco.experiments.sweep import batch_jobs, grid_points, sweep

    base = _cfg(n=3, graph="paper", duration=1.0, preset="tuned", **{"sim.seed": 7})
    grid = {
        "controller.lam": [5.2, 40.0],
        "controller.rho": [0.1, 0.6],
        "controller.H_g": [6.0, 100.0],
        "controller.zeta": [1.2, 15.0],
    }
    _, single = sweep(base, grid, parent=tmp_path, workers=1, progress=False, plot=False, batched=False)
    _, batched = sweep(base, grid, parent=tmp_path, workers=1, progress=False, plot=False, batched=True)
    assert repr(single) == repr(batched)
    assert len({(r["events_mean"], r["rms_mean"]) for r in single}) > 8  # the points really differ
    jobs = [(i, base.with_overrides(pt), pt, "grid") for i, pt in enumerate(grid_points(grid))]
    assert sorted(len(b) for b in batch_jobs(jobs, 1)) == [8, 8]


def _model_fields(m):
    """Every array and number of a compiled MjModel (and its options), by name."""
    import mujoco

    out = {}
    for obj, prefix in ((m, ""), (m.opt, "opt.")):
        for k in dir(obj):
            if k.startswith("_"):
                continue
            v = getattr(obj, k)
            if isinstance(v, np.ndarray) or (isinstance(v, (int, float)) and not callable(v)):
                out[prefix + k] = np.array(v, copy=True)
    out["names"] = [
        mujoco.mj_id2name(m, t, i)
        for t, n in (
            (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
            (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
            (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom),
            (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
        )
        for i in range(n)
    ]
    return out


@pytest.mark.parametrize("chunk", [1, 2, 100])
@pytest.mark.parametrize("files", [["arm"] * 3, ["two_link"] * 3, ["cart"] * 2, ["arm", "cart", "arm", "two_link"]])
def test_replicated_scene_compiles_to_dm_controls_model(monkeypatch, files, chunk):
    """The linear-time scene (one template per file, copies renamed f<i>/, parsed in chunks and
    attached with MjSpec) compiles to the model dm_control's attach gives: every field and name
    equal, and the same physics (200 steps with a torque: qpos/qvel bit-identical)."""
    import mujoco

    from etc_mujoco.config import MODELS_DIR
    from etc_mujoco.plant import scene

    monkeypatch.setattr(scene, "CHUNK_FOLLOWERS", chunk)
    paths = [MODELS_DIR / f"{f}.xml" for f in files]
    rep = scene.replicate_scene(paths, 4.0)
    assert rep is not None and len(rep.chunks) == -(-len(paths) // chunk)
    old, new = scene.compile_scene(scene.attach_scene(paths, 4.0)), scene.compile_scene(rep)
    a, b = _model_fields(old), _model_fields(new)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert b["names"][1] == "f1/" and f"f{len(paths)}/" in b["names"]
    runs = []
    for m in (old, new):
        d = mujoco.MjData(m)
        d.ctrl[:] = np.linspace(0.5, 2.0, m.nu)
        for _ in range(200):
            mujoco.mj_step(m, d)
        runs.append((d.qpos.copy(), d.qvel.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert np.any(runs[0][0] != 0)


def test_streaming_statistics_in_blocks_equal_the_whole_array(tmp_path):
    """Column blocks of 7 periods and memory-mapped rows give the bits of one in-memory pass."""
    from etc_mujoco.montecarlo import BatchStats

    cfg = _cfg(n=3, graph="paper", duration=0.6, **{"sim.seed": 9, "metrics.settle_after": 0.2})
    mem = run_replicas(cfg, 5, workers=1, batch=2)
    mapped = run_replicas(cfg, 5, workers=1, batch=3, store=tmp_path)
    assert isinstance(mapped.e2, np.memmap) and (tmp_path / "e2.npy").stat().st_size >= 5 * 60 * 8
    whole = statistics(cfg, mem, 0.5, columns=10**9)
    rng = np.random.default_rng(0)
    a = BatchStats(
        mem.replicas,
        rng.random((5, 60)),
        rng.random((5, 60)),
        mem.rate,
        mem.value_rate,
        mem.rms,
        mem.max_e,
        np.array([False, True, False, False, False]),
        [],
    )
    for other, ref in (
        (statistics(cfg, mapped, 0.5, columns=7), whole),
        (statistics(cfg, a, 0.5, columns=7), statistics(cfg, a, 0.5, columns=10**9)),
    ):
        for key in ("e2", "z2"):
            for q in ref[key]:
                np.testing.assert_array_equal(other[key][q], ref[key][q], err_msg=f"{key} {q}")
        assert repr(other["verdict"]) == repr(ref["verdict"])
    assert np.all(whole["e2"]["sem"][1:] > 0)


def test_montecarlo_csv_same_bytes_with_memory_mapped_rows(tmp_path, monkeypatch):
    from etc_mujoco import montecarlo as mc

    cfg = _cfg(n=3, graph="paper", duration=0.5, **{"sim.seed": 4, "metrics.settle_after": 0.2})
    d_mem, _ = mc.montecarlo(cfg, 4, workers=1, batch=2, out=tmp_path / "mem")
    monkeypatch.setattr(mc, "STORE_ABOVE", 0)
    d_map, _ = mc.montecarlo(cfg, 4, workers=1, batch=3, out=tmp_path / "map")
    for f in ("montecarlo.csv", "followers.csv"):
        assert (d_mem / f).read_bytes() == (d_map / f).read_bytes(), f


def test_replicated_scene_whole_mjcf_compiles_to_the_same_model():
    """to_xml_string (one MJCF, what a user saves) compiles to the chunked scene's model."""
    import mujoco

    from etc_mujoco.config import MODELS_DIR
    from etc_mujoco.plant import scene

    paths = [MODELS_DIR / f"{f}.xml" for f in ("arm", "cart", "arm")]
    rep = scene.replicate_scene(paths, 2.0)
    a = _model_fields(mujoco.MjModel.from_xml_string(rep.to_xml_string(), rep.get_assets()))
    b = _model_fields(scene.compile_scene(rep))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_batched_sweep_with_diverging_points_equals_single_runs(tmp_path):
    """ϱ̄ = 1e6 with λ = 40 diverges within 0.5 s: in a batch it stops the model; that point is run alone and
    the others are batched again — every row (status, divergence, numbers) as the single runs'."""
    from etc_mujoco.experiments.sweep import sweep

    base = _cfg(n=3, graph="paper", duration=0.5, preset="tuned", **{"sim.seed": 2})
    grid = {"controller.rho_bar": [base.controller.rho_bar, 1e6], "controller.lam": [5.2, 40.0]}
    _, single = sweep(base, grid, parent=tmp_path, workers=1, progress=False, plot=False, batched=False)
    _, batched = sweep(base, grid, parent=tmp_path, workers=1, progress=False, plot=False, batched=True)
    assert [r["status"] for r in single] == ["ok", "ok", "ok", "diverged"]
    assert repr(single) == repr(batched)


#: Builds a run of N paper arms (chain graph) in a fresh process after a 1-follower warm-up and
#: prints the peak RSS growth (VmHWM) of the build: the scene, the graph and the controller.
_BUILD_PEAK = """
import sys
import numpy as np
from etc_mujoco import config as C
from etc_mujoco.plant.plant import Plant
from etc_mujoco.sim import build_run

def hwm():
    return next(int(x.split()[1]) * 1024 for x in open("/proc/self/status") if x.startswith("VmHWM:"))

over = {"sim.duration": 0.1, "record.mcap": False, "record.rerun": False}
Plant(C.load(overrides=over), np.random.default_rng(0))
h0 = hwm()
build_run(C.load(overrides={**over, "scene.n_followers": int(sys.argv[1]), "graph.kind": "chain", "scene.theta0": [0.0]}))
print(hwm() - h0)
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="VmHWM needs Linux /proc")
def test_work_estimate_covers_the_measured_memory_of_building_a_run():
    """check_work's scene and graph terms against what building 1000 followers takes (peak RSS
    growth, measured in its own process): the estimate must cover it — a run it lets through must
    fit — and stay within 3× of it (the old 1 MiB-per-follower scene term was 12× at N = 3000)."""
    n = 1000
    r = subprocess.run([sys.executable, "-c", _BUILD_PEAK, str(n)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    grown = int(r.stdout.split()[-1])
    est = n * C.BYTES_PER_FOLLOWER_SCENE + n * n * C.BYTES_PER_FOLLOWER_PAIR
    assert grown <= est <= 3 * grown, (grown, est)


def test_a_dense_graph_too_large_for_memory_is_refused_before_anything_is_built(monkeypatch):
    """100,000 followers for 0.1 s: trajectory and scene fit in 64 GiB, the graph's dense
    (N, N) float64 adjacency (80 GB, :func:`etc_mujoco.problem.graph.build`) does not — the one line
    must come from check_work, not from numpy running out of memory halfway through."""
    from etc_mujoco.config import work
    from etc_mujoco.problem.graph import build

    assert build("chain", 3).adjacency.dtype == np.float64  # what the 8 B per entry assume
    cfg = C.load(
        overrides={"scene.n_followers": 100_000, "graph.kind": "chain", "scene.theta0": [0.0], "sim.duration": 0.1}
    )
    est = C.work_estimate(cfg, 0.002)
    assert est["memory"] - est["graph"] < 64 * 2**30 < 100_000**2 * 8 <= est["graph"]
    monkeypatch.setattr(work, "available_memory", lambda: 64 * 2**30)
    with pytest.raises(
        C.ConfigError, match=r"GiB of memory.*the largest part is the dense 100000 x 100000 graph, 149 GiB"
    ):
        C.check_work(cfg)


def test_bench_sdk_floor_logs_the_recorders_own_messages(tmp_path):
    """Case (2)'s floor writes, through the Foxglove SDK alone, every message of the MCAP recorder's
    file: the same topics, schemas, bytes and log times in the same order, the same metadata."""
    from mcap.reader import make_reader

    from etc_mujoco.bench.recorders import sdk_replay
    from etc_mujoco.sim import run

    cfg = C.RunConfig().with_overrides({"sim.duration": 0.2, "record.rerun": False})
    src = run(cfg, out=tmp_path).run_dir / "run.mcap"
    replay, n = sdk_replay(src, tmp_path / "sdk.mcap")
    replay()

    def content(path):
        with open(path, "rb") as f:
            reader = make_reader(f)
            msgs = [
                (c.topic, c.message_encoding, s.name, s.encoding, s.data, m.log_time, m.data)
                for s, c, m in reader.iter_messages(log_time_order=False)
            ]
            return msgs, [(m.name, m.metadata) for m in reader.iter_metadata()]

    want = content(src)
    assert content(tmp_path / "sdk.mcap") == want and n == len(want[0]) > 20 * 11
