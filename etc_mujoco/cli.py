"""The ``etc-mujoco`` command: parse, build the config, call the library, map errors to exit codes.

Exit codes: 0 success; 2 bad usage, config or model (one line on stderr, no traceback unless
``--debug``); 3 divergence; 130 interrupted (Ctrl-C or SIGTERM); 1 an unexpected error (a bug: the
traceback is shown). See docs/failure-modes.md.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings
from pathlib import Path
from typing import Any, Callable, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")

from . import config as config_mod  # noqa: E402
from .errors import ConfigError, DivergenceError, EtcError, ParameterConditionWarning  # noqa: E402

EXIT_OK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 2, 3, 130


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(EXIT_USAGE, f"etc-mujoco: error: {message}\n")


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--config", type=Path, help="TOML config file (e.g. a run directory's config.toml)")
    g.add_argument("--model", help="MJCF of one follower (default: models/arm.xml)")
    g.add_argument("--joint", help="actuated joint of the model, when it has several")
    g.add_argument("--actuator", help="actuator driving that joint, when several do")
    g.add_argument("--controller", help="controller preset in controllers/ (paper, tuned, non-optimal, ...)")
    g.add_argument("--reference", help="leader preset models/NAME.reference.toml (arm, cart, two_link) or a "
                   "TOML file with a [leader] table")
    g.add_argument("--followers", type=int, help="number of followers N (per-follower settings written for "
                   "another N, like the paper's θ(0) for 3 arms, repeat cyclically)")
    g.add_argument("--graph", help="paper | chain | star | ring | tree | file:PATH")
    g.add_argument("--seed", type=int, help="random seed")
    g.add_argument("--duration", type=float, help="simulated seconds (default 15)")
    g.add_argument("--physics-dt", type=float, help="MuJoCo time step [s] (default: the model's)")
    g.add_argument("--no-noise", action="store_true", help="deterministic run: no random torque")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config field, e.g. --set controller.zeta=[5.0] (repeatable)")
    g.add_argument("--force", action="store_true",
                   help=f"allow durations above {config_mod.MAX_DURATION_WITHOUT_FORCE:.0f} s")
    g.add_argument("--strict", action="store_true", help="parameter-condition violations are errors")


def build_parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(prog="etc-mujoco", description=__doc__.splitlines()[0])
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", parser_class=_ArgumentParser, required=True)

    r = sub.add_parser("run", help="run one scenario into a new run directory")
    _add_scenario_args(r)
    r.add_argument("--out", type=Path, help="parent folder of the run directory (default: logs/)")
    r.add_argument("--no-mcap", action="store_true", help="do not write run.mcap")
    r.add_argument("--no-rerun", action="store_true", help="do not write run.rrd")
    r.add_argument("--quiet", action="store_true", help="print only the run directory")

    c = sub.add_parser("config", help="print the resolved config as TOML (or the field table with --doc)")
    _add_scenario_args(c)
    c.add_argument("--doc", action="store_true", help="print every field with unit, symbol and meaning")
    c.add_argument("--markdown", action="store_true", help="with --doc: as the markdown table of docs/config.md")

    v = sub.add_parser("view", help="open a run's recording in the rerun viewer")
    v.add_argument("run_dir", nargs="?", type=Path, help="run directory (default: the latest under logs/)")
    return p


def config_from_args(args: argparse.Namespace) -> config_mod.RunConfig:
    """defaults ← preset ← --config ← named flags ← --set."""
    overrides: dict[str, Any] = {}
    if args.model:
        overrides["scene.model"] = str(Path(args.model).expanduser().resolve()) if Path(args.model).exists() \
            else args.model
    if args.joint:
        overrides["scene.joint"] = args.joint
    if args.actuator:
        overrides["scene.actuator"] = args.actuator
    if getattr(args, "reference", None):
        overrides.update({f"leader.{k}": v for k, v in config_mod.LeaderConfig.preset_table(args.reference).items()})
    if args.followers is not None:
        overrides["scene.n_followers"] = args.followers
    if args.graph:
        kind, _, path = args.graph.partition(":")
        overrides["graph.kind"] = kind
        if path:
            overrides["graph.file"] = str(Path(path).expanduser().resolve())
    if args.seed is not None:
        overrides["sim.seed"] = args.seed
    if args.duration is not None:
        overrides["sim.duration"] = args.duration
    if args.physics_dt is not None:
        overrides["sim.physics_dt"] = args.physics_dt
    if args.no_noise:
        overrides["disturbance.noise"] = False
    overrides.update(config_mod.parse_overrides(args.set))
    if args.followers is not None:
        overrides = _tile_per_follower(args, overrides, args.followers)
    cfg = config_mod.load(args.config, preset=args.controller, overrides=overrides or None)
    if cfg.sim.duration > config_mod.MAX_DURATION_WITHOUT_FORCE and not args.force:
        raise ConfigError(f"sim.duration = {cfg.sim.duration!r} s is more than an hour of simulated time; "
                          "pass --force to run it anyway")
    return cfg


#: Per-follower settings that ``--followers N`` repeats cyclically when they were given for another N.
PER_FOLLOWER = ("scene.theta0", "scene.theta_dot0", "disturbance.fault_mu", "disturbance.fault_t0")


def _tile_per_follower(args: argparse.Namespace, overrides: dict[str, Any], n: int) -> dict[str, Any]:
    """``--followers N`` with per-follower values written for another count (the paper's
    θ(0) = (0, −0.1, 0.2) for 3 arms): repeat them cyclically to N entries, unless ``--set`` gave
    them explicitly (then a wrong length stays an error naming the key)."""
    base = {k: v for k, v in overrides.items() if k != "scene.n_followers"}
    try:
        base_cfg = config_mod.load(args.config, preset=args.controller, overrides=base or None)
    except ConfigError:
        return overrides  # the same error will surface, with its own message, in the real load
    out = dict(overrides)
    for key in PER_FOLLOWER:
        if key in base:
            continue
        section, name = key.split(".")
        value = tuple(getattr(getattr(base_cfg, section), name))
        if len(value) not in (1, n):
            out[key] = [value[i % len(value)] for i in range(n)]
    return out


#: Followers listed one per line by ``run``; beyond this the table ends with their mean.
MAX_TABLE_ROWS = 12


def _table_row(row: dict, cols: list[tuple[str, str]]) -> str:
    cells = []
    for _, key in cols:
        v = row.get(key)
        if v is None:
            cells.append("-".rjust(9))
        elif key == "rate":
            cells.append(f"{100 * v:9.2f}")
        elif isinstance(v, float):
            cells.append(f"{v:9.4f}" if abs(v) < 1e3 else f"{v:9.1f}" if abs(v) < 1e7 else f"{v:9.3g}")
        else:
            cells.append(f"{v:>9}")
    return " ".join(cells)


def _print_summary(result, stream=sys.stdout) -> None:
    s = result.summary
    unit = {"hinge": "rad", "slide": "m"}.get(str(s.get("joint_type", "hinge")), "rad or m")
    print(f"status: {s['status']}  t = {s['t_reached']:.2f}/{s['duration']:.2f} s  "
          f"controller: {s['controller']['preset']} ({s['controller']['kind']}, {s['controller']['trigger']})  "
          f"seed {s['seed']}  wall {s['wall_time']:.2f} s", file=stream)
    cols = [("follower", "follower"), ("RMS e>2s", "rms_error_after"), ("max|u|", "max_abs_u"),
            ("max|τ|", "max_abs_torque"), ("events", "events"), ("static", "static_events"), ("dynamic", "dynamic_events"),
            ("rate %", "rate"), ("min Δt s", "min_inter_event")]
    print(" ".join(h.rjust(9) for h, _ in cols), file=stream)
    rows = s["followers"]
    shown = rows if len(rows) <= MAX_TABLE_ROWS else rows[:MAX_TABLE_ROWS]
    for row in shown:
        print(_table_row(row, cols), file=stream)
    if len(rows) > len(shown):
        print(f"... {len(rows) - len(shown)} more followers in summary.json", file=stream)
        mean: dict[str, object] = {"follower": "mean"}
        for _, key in cols[1:]:
            vals = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and not isinstance(r.get(key), bool)]
            mean[key] = float(sum(vals) / len(vals)) if vals else None
        print(_table_row(mean, cols), file=stream)
    force = {"hinge": "N·m", "slide": "N"}.get(str(s.get("joint_type", "hinge")), "N·m or N")
    print(f"(errors in {unit}, RMS after {s.get('settle_after', 2.0):g} s; u in controller units, "
          f"τ = applied joint force in {force})", file=stream)
    for w in s.get("warnings", []):
        print(f"warning: {w}", file=stream)


def cmd_run(args: argparse.Namespace) -> int:
    from . import sim

    cfg = config_from_args(args)
    if args.no_mcap or args.no_rerun:
        rec = cfg.record
        cfg = cfg.with_overrides({"record.mcap": rec.mcap and not args.no_mcap,
                                  "record.rerun": rec.rerun and not args.no_rerun})
    base = args.config.resolve().parent if args.config else None

    def progress(t: float, total: float) -> None:
        if not args.quiet and sys.stderr.isatty():
            print(f"\r  simulating {t:6.1f} / {total:.1f} s", end="", file=sys.stderr, flush=True)

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("ignore", ParameterConditionWarning)
        result = sim.run(cfg, out=args.out, base=base, strict=args.strict, progress=progress)
    if not args.quiet and sys.stderr.isatty():
        print("\r" + " " * 40 + "\r", end="", file=sys.stderr)
    result.summary.setdefault("settle_after", cfg.metrics.settle_after)
    if args.quiet:
        print(result.run_dir)
    else:
        print(f"run directory: {result.run_dir}")
        _print_summary(result)
    if result.status == "diverged":
        print(f"etc-mujoco: {result.error}", file=sys.stderr)
        return EXIT_DIVERGED
    if result.status == "interrupted":
        print(f"etc-mujoco: {result.error}; partial results kept in {result.run_dir}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK


def cmd_config(args: argparse.Namespace) -> int:
    if args.doc and args.markdown:
        print(config_mod.field_docs_markdown(), end="")
        return EXIT_OK
    if args.doc:
        print(f"{'key':32} {'default':24} {'unit':16} {'symbol':10} meaning")
        for key, default, unit, symbol, doc in config_mod.field_docs():
            print(f"{key:32} {default:24} {unit:16} {symbol:10} {doc}")
        return EXIT_OK
    print(config_from_args(args).to_toml(), end="")
    return EXIT_OK


def cmd_view(args: argparse.Namespace) -> int:
    from .recording import view

    run_dir = args.run_dir
    if run_dir is None:
        logs = config_mod.ROOT / "logs"
        runs = sorted((p for p in logs.glob("*") if (p / "run.rrd").exists()), key=lambda p: p.stat().st_mtime)
        if not runs:
            raise ConfigError(f"no run with a run.rrd under {logs}; run 'etc-mujoco run' first")
        run_dir = runs[-1]
    if not (Path(run_dir) / "run.rrd").exists():
        raise ConfigError(f"no run.rrd in {run_dir}")
    return view(Path(run_dir))


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {"run": cmd_run, "config": cmd_config, "view": cmd_view}


def register(name: str, fn: Callable[[argparse.Namespace], int]) -> None:
    COMMANDS[name] = fn


def _sigterm(signum, frame):  # SIGTERM behaves like Ctrl-C: recorders close, summary says so
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    _extend_parser(parser)
    args = parser.parse_args(argv)
    try:
        signal.signal(signal.SIGTERM, _sigterm)
    except ValueError:  # not in the main thread
        pass
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("etc-mujoco: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except DivergenceError as exc:
        if args.debug:
            raise
        print(f"etc-mujoco: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except (ConfigError, EtcError) as exc:
        if args.debug:
            raise
        print(f"etc-mujoco: error: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, EtcError) else EXIT_USAGE
    except BrokenPipeError:
        return EXIT_OK


def _extend_parser(parser: argparse.ArgumentParser) -> None:
    """Sub-commands that live in other modules add themselves here (reproduce, sweep, bench, ...)."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for module_name in ("experiments", "montecarlo", "bench"):
        try:
            module = __import__(f"etc_mujoco.{module_name}", fromlist=["add_commands"])
        except ModuleNotFoundError as exc:
            if exc.name == f"etc_mujoco.{module_name}":
                continue
            raise
        if hasattr(module, "add_commands"):
            module.add_commands(sub, register, _add_scenario_args)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

