"""What the command says about itself: the top-level help, the preset list, the summary's columns."""

import io

import pytest

from etc_mujoco import config as C
from etc_mujoco.cli import build_parser
from etc_mujoco.cli.common import print_summary
from etc_mujoco.sim import simulate


def test_top_level_help_is_for_users_not_a_module_docstring():
    text = build_parser().format_help()
    assert "``" not in text and "map errors to exit codes" not in text
    assert "event-triggered" in text and "COMMAND --help" in text


def test_controller_help_lists_every_shipped_preset(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    names = sorted(p.stem for p in C.CONTROLLERS_DIR.glob("*.toml"))
    assert "dominant" in names and f"({', '.join(names)})" in text


def test_summary_table_says_savings_not_rate():
    out = io.StringIO()
    print_summary(simulate(C.load(overrides={"sim.duration": 0.3, "record.mcap": False, "record.rerun": False})), out)
    header = next(line for line in out.getvalue().splitlines() if line.strip().startswith("follower"))
    assert "savings %" in header and "rate %" not in header.replace("vrate %", "")
