"""Hybrid ETC logic (eqs. 17–19) on scripted sequences of u* and z_n."""

from __future__ import annotations

import numpy as np
import pytest

from etc_mujoco.control import laws
from etc_mujoco.control.base import MODE_CONTINUOUS, MODE_DYNAMIC, MODE_STATIC
from etc_mujoco.control.trigger import PER_FOLLOWER, Trigger, TriggerParams

DT = 0.01
EXACT = 1e-12


def run_scripted(p: TriggerParams, u_star_seq, z_seq):
    trig = Trigger(p, np.shape(u_star_seq)[1])
    rows = []
    for k, (us, z) in enumerate(zip(u_star_seq, z_seq)):
        rows.append(trig.step(k * DT, np.asarray(us, float), np.asarray(z, float)))
    return trig, rows


def test_static_regime_events_exactly_at_threshold_and_u_held():
    """z = 0 makes κ = u* in eq. (18) (tanh 0 = 0), so κ is scripted directly."""
    p = TriggerParams(H_g=100.0, lam=1.0)  # always |u| < H_g: static
    kappa_seq = [0.0, 0.5, 0.99, 1.0, 1.3, 1.9, 2.0, 2.0, -0.5]
    trig, rows = run_scripted(p, [[k] for k in kappa_seq], [[0.0]] * len(kappa_seq))
    fired = [bool(r[2][0]) for r in rows]
    held = [float(r[0][0]) for r in rows]
    # t=0 always fires (u ← κ = 0); |κ − u| ≥ 1 at 1.0 (u ← 1.0), at 2.0 (u ← 2.0), at −0.5 (|−2.5| ≥ 1)
    assert fired == [True, False, False, True, False, False, True, False, True]
    assert held == [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 2.0, -0.5]
    assert all(int(r[3][0]) == MODE_STATIC for r in rows)
    s = trig.summary()
    assert s["static_events"] == [4] and s["dynamic_events"] == [0] and s["events"] == [4]
    assert s["continuous_count"] == [9]
    assert s["rate"] == [pytest.approx(5 / 9)]
    assert s["event_times"] == [[0.0, 0.03, 0.06, 0.08]]
    assert s["min_inter_event"][0] == pytest.approx(0.02)


def test_regime_from_held_u_and_dynamic_threshold():
    """Held |u| ≥ H_g selects eq. (19) and the threshold ϱ|u| + λ*."""
    p = TriggerParams(H_g=5.0, lam=1.0, rho=0.5, lam_star=1.0, rho_bar=3.0, upsilon=0.3)
    trig = Trigger(p, 1)
    z0 = np.array([0.0])
    u, kappa, fired, mode = trig.step(0.0, np.array([10.0]), z0)
    # held u was 0 (< H_g): static regime, κ = u* − λ̄ tanh(0) = 10, event at t = 0
    assert fired[0] and mode[0] == MODE_STATIC and u[0] == 10.0
    # now |u| = 10 ≥ 5: dynamic; z = 1: κ = −1.5(u* tanh(u*/0.3) + 3 tanh(10)); threshold 0.5·10 + 1 = 6
    z = np.array([1.0])
    held = 10.0
    expect_fired = []
    for u_star in (-3.0, -6.0):
        k = laws.kappa_dynamic(np.array([u_star]), z, 0.5, 3.0, 0.3)[0]
        u, kappa, fired, mode = trig.step(0.01, np.array([u_star]), z)
        assert mode[0] == MODE_DYNAMIC and kappa[0] == pytest.approx(k, abs=EXACT)
        expect = abs(k - held) >= 0.5 * abs(held) + 1.0
        assert bool(fired[0]) == expect
        expect_fired.append(expect)
        held = k if expect else held
        assert u[0] == held
    # u* = −3: κ ≈ −1.5(3 + 3) = −9, |−9 − 10| = 19 ≥ 0.5·10 + 1 = 6 → fires, u = −9
    # u* = −6: κ ≈ −1.5(6 + 3) = −13.5, |−13.5 + 9| = 4.5 < 0.5·9 + 1 = 5.5 → held
    assert expect_fired == [True, False]
    s = trig.summary()
    assert s["static_events"] == [1] and s["dynamic_events"] == [1]


def test_counts_per_regime_across_switches():
    p = TriggerParams(H_g=5.0, lam=2.0, rho=0.2, lam_star=1.0)
    trig = Trigger(p, 2)
    # follower 0 jumps to a large u and stays; follower 1 stays small
    seq = [(8.0, 1.0), (8.0, 1.0), (1.0, 4.0), (1.0, 4.0)]
    modes = []
    for k, (a, b) in enumerate(seq):
        _, _, fired, mode = trig.step(k * DT, np.array([a, b]), np.zeros(2))
        modes.append(mode.tolist())
    # z = 0: eq. (19) gives κ = −1.28(u*·0 + 0) = 0 → follower 0 in dynamic regime sees κ = 0
    # step 0: both static (u = 0), fire; u = (8, 1)
    # step 1: f0 dynamic (|8| ≥ 5), κ = 0, |0−8| = 8 ≥ 0.2·8+1 = 2.6 → fires, u0 = 0; f1 static κ = 1, no event
    # step 2: f0 static, κ = 1, |1−0| < 2 no; f1 static κ = 4, |4−1| = 3 ≥ 2 fires
    # step 3: nothing
    assert modes == [[0, 0], [1, 0], [0, 0], [0, 0]]
    s = trig.summary()
    assert s["static_events"] == [1, 2] and s["dynamic_events"] == [1, 0] and s["events"] == [2, 2]


def test_prose_switch_flips_regimes():
    eq = TriggerParams(H_g=5.0, switch="equations")
    pr = TriggerParams(H_g=5.0, switch="prose")
    from etc_mujoco.control.trigger import regime

    u = np.array([0.0, 4.9, 5.0, -7.0])
    np.testing.assert_array_equal(regime(u, eq), [False, False, True, True])
    np.testing.assert_array_equal(regime(u, pr), [True, True, False, False])
    # a first event at u = 0 is counted as dynamic under the prose reading
    trig = Trigger(pr, 1)
    _, _, _, mode = trig.step(0.0, np.array([1.0]), np.array([0.0]))
    assert mode[0] == MODE_DYNAMIC and trig.summary()["dynamic_events"] == [1]


def test_continuous_one_event_per_period_same_kappa_law():
    p = TriggerParams(mode="continuous", H_g=5.0)
    ph = TriggerParams(mode="hybrid", H_g=5.0)
    rng = np.random.default_rng(1)
    u_star = rng.normal(scale=8.0, size=(50, 3))
    z = rng.normal(size=(50, 3))
    trig, rows = run_scripted(p, u_star, z)
    assert all(r[2].all() for r in rows)
    assert all((r[3] == MODE_CONTINUOUS).all() for r in rows)
    for r in rows:
        np.testing.assert_array_equal(r[0], r[1])  # u = κ every period
    s = trig.summary()
    assert s["events"] == [50, 50, 50] and s["continuous_count"] == [50, 50, 50] and s["rate"] == [0.0] * 3
    assert np.all(np.array(s["static_events"]) + np.array(s["dynamic_events"]) == 50)
    # the κ law is the hybrid one: regime from the held u (= previous κ)
    from etc_mujoco.control.trigger import candidate, regime

    u_prev = np.zeros(3)
    for k in range(50):
        expect = candidate(u_star[k], z[k], regime(u_prev, ph), ph)
        np.testing.assert_allclose(rows[k][1], expect, atol=EXACT)
        u_prev = rows[k][0]


def test_fixed_and_relative_modes():
    fixed = TriggerParams(mode="fixed", H_g=1.0, lam=2.0)
    trig, rows = run_scripted(fixed, [[50.0], [51.0], [53.0]], [[0.0]] * 3)
    assert [bool(r[2][0]) for r in rows] == [True, False, True]
    assert trig.summary()["dynamic_events"] == [0]
    rel = TriggerParams(mode="relative", H_g=1e9, rho=0.5, lam_star=1.0)
    trig, rows = run_scripted(rel, [[1.0]] * 3, [[0.5]] * 3)
    assert all(int(r[3][0]) == MODE_DYNAMIC for r in rows)
    assert trig.summary()["static_events"] == [0]


def test_bad_params_raise():
    with pytest.raises(ValueError, match="mode"):
        TriggerParams(mode="always")
    with pytest.raises(ValueError, match="upsilon"):
        TriggerParams(upsilon=0.0)


def test_params_defaults_are_the_config_defaults():
    """Every trigger constant's default is the [controller] default (one source; dyn_beta was 1.0 vs 5.0)."""
    import dataclasses

    from etc_mujoco.config import ControllerConfig

    cfg, p = ControllerConfig(), TriggerParams()
    for name in PER_FOLLOWER:
        assert getattr(p, name) == getattr(cfg, name), name
    assert p.dyn_beta == 5.0
    assert TriggerParams.from_config(cfg) == p
    assert dataclasses.replace(p, mode=cfg.trigger, hold=cfg.hold) == p


def test_every_config_word_has_a_strategy():
    """RULES / HOLD_TYPES hold exactly the config's trigger and hold words, and a hold says what an event sends."""
    from etc_mujoco.config import HOLDS, TRIGGER_MODES
    from etc_mujoco.control.trigger import HOLD_TYPES, RULES

    assert set(RULES) == set(TRIGGER_MODES) and set(HOLD_TYPES) == set(HOLDS)
    assert {name: cls.values_sent for name, cls in HOLD_TYPES.items()} == {"zero": 1, "first-order": 2}
    trig = Trigger(TriggerParams(hold="first-order"), 2)
    assert trig.hold.values_sent == 2 and type(trig.rule) is RULES["hybrid"]


def doc_example(marker: str, imports: dict[str, str]) -> str:
    """The python block of docs/extending.md that contains ``marker``, with ``imports`` replaced
    (its relative imports made absolute)."""
    import re
    import textwrap
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "extending.md").read_text(encoding="utf-8")
    (code,) = [textwrap.dedent(b) for b in re.findall(r"```python\n(.*?)```", text, re.S) if marker in b]
    for old, new in imports.items():
        code = code.replace(old, new)
    return code


def test_extending_rule_example(monkeypatch):
    """docs/extending.md's periodic rule registers under its word and fires every M-th period."""
    from types import SimpleNamespace

    from etc_mujoco.control.trigger import RULES

    monkeypatch.setattr("etc_mujoco.control.trigger.rules.RULES", dict(RULES))
    import etc_mujoco.control.trigger.rules as rules_mod

    ns: dict = {}
    imports = {"from ..base": "from etc_mujoco.control.base", "from .rules": "from etc_mujoco.control.trigger.rules"}
    exec(compile(doc_example("class PeriodicRule", imports), "extending.md", "exec"), ns)
    rule_cls = rules_mod.RULES["periodic"]
    assert rule_cls is ns["PeriodicRule"] and "periodic" not in RULES
    rule = rule_cls(SimpleNamespace(switch="equations", H_g=6.0, periodic_every=3.0), 0.01)
    pattern = [bool(rule.fires(k, np.zeros(2), np.zeros(2), np.zeros(2, bool))[0]) for k in range(7)]
    assert pattern == [True, False, False, True, False, False, True]
