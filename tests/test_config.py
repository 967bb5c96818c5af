"""Configuration: defaults are the paper's numbers; bad input names the key and the value."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from etc_mujoco import config as C
from etc_mujoco.errors import ConfigError


def test_defaults_are_the_paper_scenario():
    cfg = C.RunConfig()
    assert cfg.sim.duration == 15.0 and cfg.sim.control_dt == 0.01 and cfg.sim.n_steps == 1500
    assert cfg.scene.n_followers == 3 and cfg.scene.theta0 == (0.0, -0.1, 0.2)
    assert cfg.per_follower("scene", "theta_dot0") == (0.0, 0.0, 0.0)
    assert cfg.graph.kind == "paper" and cfg.leader.shape == "paper"
    assert cfg.disturbance.fault_mu == (15.0,) and cfg.disturbance.fault_t0 == (10.0,)
    c = cfg.controller
    assert (c.zeta, c.phi_u, c.phi_c, c.delta, c.sigma) == ((1.2,), 13.0, 15.0, 1.5, 1.5)
    assert (c.H_g, c.rho, c.rho_bar, c.upsilon, c.lam, c.lam_bar, c.lam_star) == (6.0, 0.28, 3.0, 0.3, 5.2, 3.0, 3.2)
    assert (cfg.metrics.alpha, cfg.metrics.beta, cfg.metrics.gamma) == (0.3, 0.6, 0.1)


def test_paper_preset_equals_defaults():
    cfg = C.load()
    assert cfg.controller.preset == "paper"
    base = C.RunConfig().controller
    for name in (
        "zeta",
        "phi_u",
        "phi_c",
        "delta",
        "sigma",
        "H_g",
        "rho",
        "rho_bar",
        "upsilon",
        "lam",
        "lam_bar",
        "lam_star",
        "trigger",
        "switch",
        "kind",
    ):
        assert getattr(cfg.controller, name) == getattr(base, name), name


def test_unknown_key_is_named():
    with pytest.raises(ConfigError, match=r"unknown key sim\.durration"):
        C.from_dict({"sim": {"durration": 3.0}})
    with pytest.raises(ConfigError, match=r"unknown config section \[simm\]"):
        C.from_dict({"simm": {}})


@pytest.mark.parametrize(
    "key,value,match",
    [
        ("sim.duration", -1.0, r"sim\.duration must be > 0, got -1\.0"),
        ("sim.duration", "long", r"sim\.duration must be a number, got 'long'"),
        ("sim.control_dt", 0.0, r"sim\.control_dt must be > 0"),
        ("sim.physics_dt", 0.003, r"not a whole multiple"),
        ("sim.seed", 1.5, r"sim\.seed must be an integer, got 1\.5"),
        ("controller.trigger", "sometimes", r"controller\.trigger must be one of"),
        ("controller.upsilon", math.nan, r"controller\.upsilon must be finite, got nan"),
        ("controller.lam", math.inf, r"controller\.lam must be finite, got inf"),
        ("disturbance.noise", 1, r"disturbance\.noise must be true or false"),
        ("scene.theta0", [0.0, 1.0], r"scene\.theta0 must have 1 or scene\.n_followers = 3 entries, got 2"),
        ("controller.zeta", [], r"controller\.zeta must hold at least one gain"),
        ("controller.zeta", [15.0, -1.0], r"controller\.zeta must be > 0, got -1\.0"),
        ("controller.rbf_nodes", 0, r"controller\.rbf_nodes must be >= 1, got 0"),
    ],
)
def test_bad_values_are_named(key, value, match):
    with pytest.raises(ConfigError, match=match):
        C.RunConfig().with_overrides({key: value})


def test_bad_rbf_nodes_exits_2_before_writing(tmp_path, capsys):
    """The zeta and rbf_nodes checks once sat after a return (unreachable): rbf_nodes = 0 crashed in
    the RBF constructor with a traceback, a negative ζ ran; now both are refused before any output."""
    from etc_mujoco.cli import main

    assert main(["run", "--set", "controller.rbf_nodes=0", "--out", str(tmp_path / "x"), "--no-mcap"]) == 2
    assert "controller.rbf_nodes must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_per_follower_constants_are_the_trigger_params():
    """The config's per-follower constants (fields marked per_follower) are exactly the trigger's."""
    from etc_mujoco.control.trigger import PER_FOLLOWER

    assert sorted(C.PER_FOLLOWER_CONTROLLER) == sorted(PER_FOLLOWER)
    docs = {k.split(".", 1)[1] for k, *_, doc in C.field_docs() if doc.endswith("a number or a list of 1 or N")}
    assert docs == set(C.PER_FOLLOWER_CONTROLLER)


def test_toml_round_trip(tmp_path):
    cfg = C.load(preset="paper", overrides={"sim.seed": 7, "controller.zeta": [2.0, 3.0]})
    path = tmp_path / "config.toml"
    path.write_text(cfg.to_toml())
    again = C.load(path)
    assert again == cfg and again.digest() == cfg.digest()


def test_set_parsing():
    assert C.parse_overrides(["sim.seed=3", "controller.zeta=[1.0, 2.0]", "controller.trigger=fixed"]) == {
        "sim.seed": 3,
        "controller.zeta": [1.0, 2.0],
        "controller.trigger": "fixed",
    }
    with pytest.raises(ConfigError, match="section.key=value"):
        C.parse_overrides(["novalue"])


def test_unknown_preset_lists_known():
    with pytest.raises(ConfigError, match=r"unknown controller preset 'nope' \(known: .*paper"):
        C.load(preset="nope")


def test_missing_and_broken_config_files(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        C.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sim\nduration = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        C.load(bad)


def test_model_path_resolves_relative_to_config_file(tmp_path):
    (tmp_path / "m.xml").write_text("<mujoco/>")
    cfgfile = tmp_path / "c.toml"
    cfgfile.write_text('[scene]\nmodel = "m.xml"\n')
    assert C.load(cfgfile).scene.model == str((tmp_path / "m.xml").resolve())


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=150, deadline=None)
@given(
    section_key=st.sampled_from(
        [
            "sim.duration",
            "sim.control_dt",
            "controller.upsilon",
            "controller.delta",
            "controller.lam",
            "disturbance.wiener_intensity",
            "leader.time_scale",
        ]
    ),
    value=st.one_of(
        st.floats(width=64), st.text(max_size=5), st.booleans(), st.integers(-5, 5), st.lists(finite, max_size=2)
    ),
)
def test_validator_never_accepts_garbage(section_key, value):
    """Property: any value is either accepted as a finite number in range, or refused with its key named."""
    try:
        cfg = C.RunConfig().with_overrides({section_key: value})
    except ConfigError as exc:
        assert section_key in str(exc) or "multiple" in str(exc)
        return
    section, key = section_key.split(".")
    got = getattr(getattr(cfg, section), key)
    if isinstance(got, tuple):  # ETC constants may be per-follower lists: then every entry is a finite number
        assert key in C.PER_FOLLOWER_CONTROLLER and got and isinstance(value, list) and len(got) == len(value)
        assert all(isinstance(x, float) and math.isfinite(x) and x >= 0 for x in got)
    else:
        assert isinstance(got, float) and math.isfinite(got) and got >= 0


def test_docs_config_md_is_in_sync():
    """docs/config.md is generated from the dataclasses; regenerate with
    `etc-mujoco config --doc --markdown > docs/config.md`."""
    assert (C.ROOT / "docs" / "config.md").read_text() == C.field_docs_markdown()


def test_every_field_documents_its_meaning():
    for key, _default, _unit, _symbol, doc in C.field_docs():
        assert doc, f"{key} has no documentation"


@pytest.mark.parametrize("duration", [0.025, 0.004, 1.0001])
def test_duration_must_be_whole_control_periods(duration):
    with pytest.raises(ConfigError, match=r"sim\.duration = .* is not a whole number \(>= 1\) of control periods"):
        C.RunConfig().with_overrides({"sim.duration": duration})


def test_preset_label_cannot_be_overridden_alone():
    with pytest.raises(ConfigError, match="choose a preset with --controller"):
        C.RunConfig().with_overrides({"controller.preset": "tuned"})


def test_controller_flag_replaces_the_files_controller_table(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(C.load(preset="paper").to_toml())  # a complete table, like a run's config.toml
    cfg = C.load(path, preset="tuned")
    assert cfg.controller == C.load(preset="tuned").controller


def test_run_config_with_a_preset_file_reloads_even_without_the_file(tmp_path):
    preset = tmp_path / "mine.toml"
    preset.write_text("[controller]\nzeta = [7.0]\n")
    cfg = C.load(preset=str(preset))
    assert cfg.controller.preset == str(preset.resolve()) and cfg.controller.zeta == (7.0,)
    saved = tmp_path / "config.toml"
    saved.write_text(cfg.to_toml())
    preset.unlink()  # a run directory's config.toml lists every field: it needs no preset file
    assert C.load(saved) == cfg
