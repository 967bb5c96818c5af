"""Does the learning have something to work with? RBF input scaling, the identifier's target h*.

The numbers behind docs/paper-map.md#rbf-inputs: under ``tuned`` the step-2 identifier, fed u_f
in controller units (≈ 200 rad/s²), has a basis ≈ 0 at every period with the paper's raw inputs;
with ``rbf_inputs = "scaled"`` every network responds over the run.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from etc_mujoco import config as C
from etc_mujoco.control import InputRanges, make_controller
from etc_mujoco.control.scaling import run_input_ranges
from etc_mujoco.errors import ConfigError
from etc_mujoco.sim import make_graph, simulate

BASES = ("S_max_J_1", "S_max_J_2", "S_max_h_1", "S_max_h_2")


def _run(preset: str, **over):
    cfg = C.load(preset=preset, overrides={"sim.duration": 3.0, **over})
    g = make_graph(cfg)
    ctrl = make_controller(cfg.controller, g.adjacency, g.pinning, cfg.sim.control_dt, ranges=run_input_ranges(cfg))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(cfg, controller=ctrl)


@pytest.fixture(scope="module")
def tuned_runs():
    return {mode: _run("tuned", **{"controller.rbf_inputs": mode}) for mode in ("raw", "scaled")}


def test_scaled_inputs_make_every_basis_respond(tuned_runs):
    """max_l S_l > 0.1 for every network and follower at most periods after the first second."""
    tr = tuned_runs["scaled"].trajectory
    after = tr.t >= 1.0
    for name in BASES:
        active = (tr.weights[name][after] > 0.1).mean(axis=0)
        assert np.all(active > 0.5), (name, active)


def test_raw_inputs_leave_the_step2_identifier_blind_under_tuned(tuned_runs):
    """Raw u_f (tens of rad/s² by 3 s, ≈ 200 by 15 s) against centres in [−2, 2]: Q_h,2 ≈ 0 at most periods (median max S < 0.01),
    while the scaled reading keeps it near its centres (median > 0.3)."""
    raw = tuned_runs["raw"].trajectory
    after = raw.t >= 1.0
    assert np.abs(raw.u_f[after]).max() > 10.0  # what makes it blind: u_f in controller units (rad/s²)
    assert np.all(np.median(raw.weights["S_max_h_2"][after], axis=0) < 0.01)
    scaled = tuned_runs["scaled"].trajectory
    assert np.all(np.median(scaled.weights["S_max_h_2"][after], axis=0) > 0.3)


def test_raw_is_the_default_and_unchanged():
    """rbf_inputs = "raw" is the default, and passing ranges to a raw controller changes no bit."""
    assert C.ControllerConfig().rbf_inputs == "raw"
    cfg = C.load(preset="tuned", overrides={"sim.duration": 1.0})
    g = make_graph(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = simulate(cfg)
        given = simulate(
            cfg,
            controller=make_controller(
                cfg.controller, g.adjacency, g.pinning, cfg.sim.control_dt, ranges=run_input_ranges(cfg)
            ),
        )
    assert np.array_equal(plain.trajectory.u, given.trajectory.u)
    assert np.array_equal(plain.trajectory.y, given.trajectory.y)


def test_ranges_from_the_leader():
    """R_y = max|y_r|, R_v = max(max|ẏ_r|, ζ_1 R_y), R_u = 𝓤 max(max|ÿ_r|, ζ_2 R_v) (paper-map#rbf-inputs)."""
    t = np.linspace(0.0, 2 * np.pi, 2001)
    c = C.ControllerConfig(zeta=(2.0,), input_gain="torque", nominal_inertia=4.0)
    r = InputRanges.from_leader(3 * np.sin(t), 3 * np.cos(t), -3 * np.sin(t), c)
    assert r.y == pytest.approx(3.0, rel=1e-6)
    assert r.v == pytest.approx(2.0 * 3.0, rel=1e-6)  # ζ_1 R_y = 6 > max|ẏ_r| = 3
    assert r.u == pytest.approx(4.0 * 2.0 * 6.0, rel=1e-6)  # 𝓤 ζ_2 R_v = 48 > 𝓤 max|ÿ_r| = 12
    f1, f2 = r.factors(2.0)
    assert f1.ravel().tolist() == pytest.approx([2 / 3, 2 / 3, 2 / 6])
    assert f2.ravel().tolist() == pytest.approx([2 / 6, 2 / 3, 2 / 6, 2 / 48])
    rest = InputRanges.from_leader(np.zeros(5), np.zeros(5), np.zeros(5), C.ControllerConfig(input_gain="inertia"))
    assert rest.y == 0.1 and rest.v == pytest.approx(0.12) and rest.u == pytest.approx(1.2 * 0.12)


def test_scaled_without_ranges_is_a_config_error():
    cfg = C.ControllerConfig(rbf_inputs="scaled")
    with pytest.raises(ConfigError, match="rbf_inputs"):
        make_controller(cfg, np.zeros((1, 1)), np.ones(1), 0.01)


# ----------------------------------------------------------------------------- the identifier's target h*
def _target_run(**over):
    from etc_mujoco.sim.identifier_target import ArmTerms, IdentifierTarget

    cfg = C.load(
        preset="tuned",
        overrides={"sim.duration": 2.0, "disturbance.noise": False, "controller.kind": "non-optimal", **over},
    )
    g = make_graph(cfg)
    ctrl = make_controller(cfg.controller, g.adjacency, g.pinning, cfg.sim.control_dt, ranges=run_input_ranges(cfg))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cfg, simulate(cfg, controller=IdentifierTarget(ctrl, ArmTerms.paper(cfg))).trajectory


@pytest.mark.parametrize("feedforward", ["none", "known"])
def test_h_true_closes_the_error_dynamics(feedforward):
    """Independent oracle: MuJoCo's own trajectory (noise off, the fault from 0.5 s so its term counts).

    * the plant part of h*_2: (ẏ[k+1] − ẏ[k])/Δt = θ̈_drift(t_k, y_k, ẏ_k, τ_k) (I, Q, M g K, f, c ξ);
    * step 1: ż_1 = η z_2 − ζ_1 z_1 − ĥ_1 + h*_1 (non-optimal: no actor term);
    * under ``none``, h*_2 + u − θ̈_drift = −d/dt û*_1, against the recorded û*_1 = ẏ − z_2.

    Differences over one period are compared with the mean of both ends (trapezoidal rule) where
    the terms are smooth; the torque is held, so the plant part uses the period's start."""
    from etc_mujoco.sim.identifier_target import ArmTerms

    cfg, tr = _target_run(**{"controller.feedforward": feedforward, "disturbance.fault_t0": [0.5]})
    dt, zeta = cfg.sim.control_dt, cfg.controller.zeta[0]
    eta = np.array([1.0, 1.0, 1.0])  # the paper's graph: η_i = 1 for every follower
    z1, z2 = tr.z[:, :, 0], tr.z[:, :, 1]
    w = tr.weights
    s = slice(20, -1)  # after the first 0.2 s (the backward difference starts from 0)
    rms = lambda a: np.sqrt(np.mean(a**2, axis=0))
    trap = lambda a: 0.5 * (a[:-1] + a[1:])
    diff = lambda a: np.diff(a, axis=0) / dt
    arm = ArmTerms.paper(cfg)
    acc = np.array([arm.acceleration(t, y, yd, tq) for t, y, yd, tq in zip(tr.t, tr.y, tr.y_dot, tr.torque)])
    assert np.all(rms(diff(tr.y_dot)[s] - acc[:-1][s]) < 0.03 * rms(acc[s]))
    rhs1 = eta * z2 - zeta * z1 - w["h_hat_1"] + w["h_true_1"]
    assert np.all(rms(diff(z1)[s] - trap(rhs1)[s]) < 0.1 * rms(diff(z1)[s]))
    if feedforward == "known":
        assert np.all(w["h_true_1"] == 0.0)  # v_i fed forward: nothing left for the step-1 identifier
    else:
        assert np.all(rms(w["h_true_1"][s]) > 0.1)
        u1_dot = acc - tr.u - w["h_true_2"]
        assert np.all(rms(diff(tr.y_dot - z2)[s] - trap(u1_dot)[s]) < 0.05 * rms(u1_dot[s]))


def test_run_logs_h_hat_beside_h_true_in_the_mcap(tmp_path):
    """record.identifier_target through the ordinary run path: the MCAP weights carry ĥ_k and h*_k,
    and rbf_inputs = "scaled" is wired (the ranges come from the run's leader)."""
    import json

    from mcap.reader import make_reader

    from etc_mujoco import sim

    cfg = C.load(
        preset="tuned",
        overrides={
            "sim.duration": 0.5,
            "record.identifier_target": True,
            "record.rerun": False,
            "controller.rbf_inputs": "scaled",
        },
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sim.run(cfg, out=tmp_path)
    with open(res.run_dir / "run.mcap", "rb") as fh:
        msgs = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/follower/2/weights"])]
    assert len(msgs) == 50
    w = res.trajectory.weights
    assert [m["h_true_2"] for m in msgs] == pytest.approx(w["h_true_2"][:, 1].tolist())
    assert [m["h_hat_2"] for m in msgs] == pytest.approx(w["h_hat_2"][:, 1].tolist())
    raw = sim.simulate(cfg.with_overrides({"controller.rbf_inputs": "raw"}))
    assert not np.array_equal(raw.trajectory.weights["S_max_h_2"], w["S_max_h_2"])  # the scaling took effect
    pd = C.load(preset="pd", overrides={"sim.duration": 0.5, "record.identifier_target": True})
    with pytest.raises(ConfigError, match="identifier_target"):
        sim.simulate(pd)


def test_the_presets_give_the_documented_numbers():
    """docs/paper-map.md's measured table (seed 0, 15 s): the options added here left `paper` and
    `tuned` bit for bit where they were (a changed rounding order alone moves tuned's event counts)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = {p: [f["events"] for f in simulate(C.load(preset=p)).summary["followers"]] for p in ("paper", "tuned")}
    assert got == {"paper": [3, 2, 2], "tuned": [313, 419, 415]}


def test_no_tracked_file_refers_outside_the_repository():
    """The project stands alone: nothing cites the notes it was written from (docs/paper-map.md has
    the anchors instead). The names are assembled here so this file does not match itself."""
    import subprocess

    root = C.ROOT
    banned = ["PAPER" + "_NOTES", "BEYOND" + "_NOTES", "../" + "shared", "STYLE" + ".md"]
    try:
        files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (an sdist): every file under the root
        files = [str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and "logs" not in p.parts]
    hits = []
    for name in files:
        path = root / name
        if not path.is_file():
            continue
        text = path.read_bytes().decode("utf-8", "replace")
        hits += [f"{name}: {b}" for b in banned if b in text]
    assert not hits
    anchors = (root / "docs" / "paper-map.md").read_text()
    for anchor in (
        "rbf-inputs",
        "identifier-target",
        "learning-ablation",
        "lowpass",
        "rbf",
        "feedforward",
        "integration",
        "counting",
        "error-metric",
        "conditions",
        "disturbance",
        "feasibility",
        "interpretation",
    ):
        assert f'<a id="{anchor}"></a>' in anchors, anchor


# ----------------------------------------------------------------------------- the learning ablation
def test_ablation_entries_equal_the_single_runs():
    """results.json["ablation"] numbers are the per-seed single runs of each variant (oracle: sim.simulate
    of the scenario config at seed s, spacing 0 as in the batch), and the variants' switches take effect;
    a learning-study row's h_explained is 1 − var(h*_2 − ĥ_2)/var(h*_2) of those runs."""
    from etc_mujoco.experiments import ablation as A

    base = C.load(overrides={"sim.duration": 3.0, "disturbance.fault_t0": [2.5], "scene.spacing": 0.0})
    entries, series = A.run_ablation(base, seeds=2, only=("full", "gradient linear"))
    assert {(e["variant"], e["scenario"]) for e in entries} == {
        (v, s) for v in ("full", "no-learning", "gradient linear") for s, _ in A.SCENARIOS
    } | {("learning off", s) for s, _ in A.PRESET_SCENARIOS}
    by = {(e["variant"], e["scenario"]): e for e in entries}
    scen, ratio = A.SCENARIOS[0]
    nl = next(v for v in A.ABLATION_VARIANTS if v.name == "no-learning")
    cfg = A.scenario_config(base, ratio, nl)
    assert cfg.controller.nominal_inertia == pytest.approx(15.75) and cfg.controller.feedforward == "none"
    rms, rms_f, ev = [], [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in (0, 1):
            tr = simulate(cfg.with_overrides({"sim.seed": s})).trajectory
            e = tr.error("y")
            rms.append(np.sqrt(np.mean(e[tr.t >= 2.0] ** 2, axis=0)))
            rms_f.append(np.sqrt(np.mean(e[tr.t >= 2.5] ** 2, axis=0)))
            ev.append(tr.triggered.sum(axis=0))
    got = by[("no-learning", scen)]
    assert got["rms_error_after"] == pytest.approx(np.mean(rms, axis=0).tolist(), rel=1e-9)
    assert got["rms_error_after_fault"] == pytest.approx(np.mean(rms_f, axis=0).tolist(), rel=1e-9)
    assert got["events"] == pytest.approx(np.mean(ev, axis=0).tolist())
    assert got["values_sent"] == got["events"]  # a zero hold: one value per event
    assert got["rate"] == pytest.approx((1 - np.mean(ev, axis=0) / 300).tolist())
    assert got["diff_vs_no_learning"]["mean"] == [0.0, 0.0, 0.0]
    full = by[("full", scen)]
    assert full["rms_error_after"] != got["rms_error_after"]  # actor–critic and identifier change the run
    assert all(0.0 < x < 2.0 for x in full["identifier_error"]["step_2"])
    assert set(series) == {s for s, _ in A.SCENARIOS} and series[scen]["h_true_2"].shape == (300, 3)
    lin = next(v for v in A.STUDY_VARIANTS if v.name == "gradient linear")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w = simulate(A.scenario_config(base, ratio, lin).with_overrides({"sim.seed": 0})).trajectory
    after = w.t >= 2.0
    h, hat = w.weights["h_true_2"][after], w.weights["h_hat_2"][after]
    expl0 = 1 - np.var(h - hat, axis=0) / np.var(h, axis=0)
    assert A.scenario_config(base, ratio, lin).controller.identifier_basis == "linear"
    assert np.all(expl0 != 0.0) and np.all(expl0 <= 1.0)
    h1 = w.weights["h_true_1"][after]
    assert np.all(np.var(h1, axis=0) > 0)  # no feed-forward: h*_1 = −η v varies, and step 1 learns it
    assert by[("gradient linear", scen)]["h_explained"]["step_1"][0] > 0.5


def test_answer_follows_its_numbers():
    """The one-sentence answer says yes only when a variant beats no learning by > 5 % on every follower
    beyond 2 s.e., and no when nothing is better beyond 2 s.e."""
    from etc_mujoco.experiments.ablation import answer

    def entry(name, rms, d, sem):
        return {
            "variant": name,
            "scenario": "s",
            "rms_error_after": [rms] * 3,
            "diff_vs_no_learning": {"mean": [d] * 3, "sem": [sem] * 3},
            "h_explained": {"step_2": [0.5] * 3},
        }

    none = entry("no-learning", 1.0, 0.0, 0.0)
    assert answer([none, entry("full", 0.99, -0.01, 0.001), entry("x", 0.5, -0.5, 0.01)]).startswith("Yes")
    assert answer([none, entry("full", 0.99, -0.01, 0.001)]).startswith("Barely")
    assert answer([none, entry("full", 0.99, -0.01, 0.02)]).startswith("No")
    on, off = entry("learning", 0.03, -0.03, 0.001), entry("learning off", 0.06, 0.0, 0.0)
    on["scenario"] = off["scenario"] = "learning preset, inertia x1.5"
    assert "inertia x1.5: 2.0× (0.0600 vs 0.0300 rad)" in answer([none, entry("full", 0.99, -0.01, 0.02), on, off])
