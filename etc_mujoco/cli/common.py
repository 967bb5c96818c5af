"""What every sub-command shares: exit codes, the parser class and its help format, the scenario
and common flags, and the run summary table ``run`` prints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable, NoReturn

from .. import config as config_mod
from ..records import joint_units
from ..runtime import textio
from ..runtime.executor import add_executor_args

EXIT_OK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 2, 3, 130


def out_path(text: str) -> Path:
    """``--out``: a folder; the empty string is refused (``Path("")`` would be the working directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty path")
    return Path(text)


class DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless the text already says it or there is none."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default == []
            or default == argparse.SUPPRESS  # also --help and --version
            or action.option_strings == []
        ):
            return text
        return text + " (default: %(default)s)"


class ArgumentParser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(EXIT_USAGE, f"etc-mujoco: error: {message}\n")


def add_common_args(p: argparse.ArgumentParser, quiet: str) -> None:
    """--quiet and --debug on every command (--debug also before the command; neither changes exit codes)."""
    p.add_argument("--quiet", action="store_true", help=quiet)
    p.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="also print the traceback of an error (the exit code stays the same)",
    )


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--config", type=Path, help="TOML config file (e.g. a run directory's config.toml)")
    g.add_argument("--model", metavar="PATH", help="MJCF of one follower (default: models/arm.xml, the paper's arm)")
    g.add_argument("--joint", help="actuated joint of the model, when it has several")
    g.add_argument("--actuator", help="actuator driving that joint, when several do")
    g.add_argument(
        "--controller",
        metavar="NAME|PATH",
        help=f"controller preset: a name in controllers/ ({', '.join(config_mod.preset_names())}) or the path "
        "of a TOML file with a [controller] table (default: paper)",
    )
    g.add_argument(
        "--reference",
        metavar="NAME|PATH",
        help="leader preset models/NAME.reference.toml (arm, cart, "
        "two_link) or a TOML file with a [leader] table (default: the paper's θ_r)",
    )
    g.add_argument(
        "--followers",
        type=int,
        help="number of followers N (per-follower settings written for "
        "another N, like the paper's θ(0) for 3 arms, repeat cyclically; default: 3)",
    )
    g.add_argument("--graph", help="paper | chain | star | ring | tree | file:PATH (default: paper)")
    g.add_argument("--seed", type=int, help="random seed (default: 0)")
    g.add_argument("--duration", type=float, help="simulated seconds (default 15)")
    g.add_argument("--physics-dt", type=float, help="MuJoCo time step [s] (default: the model's)")
    g.add_argument("--no-noise", action="store_true", help="deterministic run: no random torque")
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config field, e.g. --set controller.zeta=[5.0] (repeatable)",
    )
    g.add_argument(
        "--force",
        action="store_true",
        help=f"allow durations above {config_mod.MAX_DURATION_WITHOUT_FORCE:.0f} s and runs estimated to "
        "need more memory than is available or more than "
        f"{config_mod.MAX_FOLLOWER_STEPS_WITHOUT_FORCE:.0e} physics steps x followers",
    )
    g.add_argument("--strict", action="store_true", help="parameter-condition violations are errors")


def add_scenario_parser(sub: Any, name: str, help: str) -> argparse.ArgumentParser:
    """The sub-command ``name`` with the scenario flags (:func:`add_scenario_args`), for its own flags to follow."""
    p = sub.add_parser(name, help=help)
    add_scenario_args(p)
    return p


def add_output_args(p: argparse.ArgumentParser, out: str) -> None:
    """``--out`` (help ``out``) and the executor flags (``--workers``, ``--executor``, ``--ray-address``)
    of a command that runs many scenarios."""
    p.add_argument("--out", type=out_path, help=out)
    add_executor_args(p)


#: Followers listed one per line by ``run``; beyond this the table ends with their mean.
MAX_TABLE_ROWS = 12


def table_row(row: dict, cols: list[tuple[str, str]]) -> str:
    cells = []
    for _, key in cols:
        v = row.get(key)
        if v is None:
            cells.append("-".rjust(9))
        elif key in ("rate", "value_rate", "saturated_share"):
            cells.append(f"{100 * v:9.1f}" if key == "saturated_share" else f"{100 * v:9.2f}")
        elif isinstance(v, bool):
            cells.append(("yes" if v else "NO").rjust(9))
        elif isinstance(v, float):
            cells.append(f"{v:9.4f}" if abs(v) < 1e3 else f"{v:9.1f}" if abs(v) < 1e7 else f"{v:9.3g}")
        else:
            cells.append(f"{v:>9}")
    return " ".join(cells)


def print_or_warn(show: Callable[[], None], then: str) -> None:
    """``show()`` and flush; a stdout that cannot be written is given up with a warning (``then``:
    what happened to the results) instead of failing a command whose results are on disk."""
    try:
        show()
        sys.stdout.flush()
    except OSError as exc:
        textio.abandon_stdout()
        print(f"etc-mujoco: warning: cannot write to stdout ({exc.strerror or exc}); {then}", file=sys.stderr)


def print_summary(result, stream=sys.stdout) -> None:
    s = result.summary
    unit, force = joint_units(str(s.get("joint_type", "hinge")))
    print(
        f"status: {s['status']}  t = {s['t_reached']:.2f}/{s['duration']:.2f} s  "
        f"controller: {s['controller']['preset']} ({s['controller']['kind']}, {s['controller']['trigger']})  "
        f"seed {s['seed']}  wall {s['wall_time']:.2f} s",
        file=stream,
    )
    cols = [
        ("follower", "follower"),
        ("RMS e>2s", "rms_error_after"),
        ("max|u|", "max_abs_u"),
        ("max|τ|", "max_abs_torque"),
        ("events", "events"),
        ("static", "static_events"),
        ("dynamic", "dynamic_events"),
        ("savings %", "rate"),
        ("values", "values_sent"),
        ("vrate %", "value_rate"),
        ("min Δt s", "min_inter_event"),
        ("sat %", "saturated_share"),
        ("tracked", "tracked"),
    ]
    print(" ".join(h.rjust(9) for h, _ in cols), file=stream)
    rows = s["followers"]
    shown = rows if len(rows) <= MAX_TABLE_ROWS else rows[:MAX_TABLE_ROWS]
    for row in shown:
        print(table_row(row, cols), file=stream)
    if len(rows) > len(shown):
        print(f"... {len(rows) - len(shown)} more followers in summary.json", file=stream)
        mean: dict[str, object] = {"follower": "mean"}
        for _, key in cols[1:]:
            vals = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and not isinstance(r.get(key), bool)]
            mean[key] = float(sum(vals) / len(vals)) if vals else None
        print(table_row(mean, cols), file=stream)
    print(
        f"(errors in {unit}, RMS after {s.get('settle_after', 2.0):g} s; u in controller units, "
        f"τ = applied joint force in {force})",
        file=stream,
    )
    shown_before = set(s.get("prerun", []))  # printed when the run started
    for w in s.get("warnings", []):
        if w not in shown_before:
            print(f"warning: {w}", file=stream)
    line = s.get("tracking", {}).get("line")
    if line:
        print(line, file=stream)
