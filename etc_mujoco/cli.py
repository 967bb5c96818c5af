"""The ``etc-mujoco`` command: parse, build the config, call the library, map errors to exit codes.

Exit codes: 0 success; 2 bad usage, config or model (one line on stderr, no traceback unless
``--debug``); 3 divergence; 130 interrupted (Ctrl-C or SIGTERM); 1 an unexpected error (a bug: the
traceback is shown). See docs/failure-modes.md.
"""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import sys
import traceback
import warnings
from pathlib import Path
from typing import Any, Callable, NoReturn, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")
# rerun's file sink reports a failed write from Rust, once per attempt, on stderr; the run notices a
# full disk itself and says so in one line (docs/failure-modes.md). Other Rust warnings stay on.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off,re_sdk::recording_stream=off")

import numpy as np  # noqa: E402

from . import config as config_mod, textio  # noqa: E402
from .bench import bench  # noqa: E402
from .environment import check_render_env  # noqa: E402
from .errors import ConfigError, DivergenceError, EtcError, ParameterConditionWarning  # noqa: E402
from .executor import add_executor_args, executor_from_args  # noqa: E402
from .experiments import (  # noqa: E402
    DEFAULT_GRID,
    DEFAULT_PRESETS,
    PAPER_MEAN_RATE,
    parse_grid,
    reproduce,
    sweep,
    table_one,
    verdicts,
)
from .experiments.ablation import DEFAULT_SEEDS as ABLATION_SEEDS  # noqa: E402
from .experiments.formatting import fmt  # noqa: E402
from .experiments.tune import ALL_VARIANTS as TUNE_VARIANTS  # noqa: E402
from .montecarlo import montecarlo  # noqa: E402
from .records import joint_units  # noqa: E402
from .scenario import config_from_args  # noqa: E402

EXIT_OK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 2, 3, 130


def _out_path(text: str) -> Path:
    """``--out``: a folder; the empty string is refused (``Path("")`` would be the working directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty path")
    return Path(text)


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("etc-mujoco")
    except metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless the text already says it or there is none."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default == []
            or default == argparse.SUPPRESS
            or action.option_strings == []
            or isinstance(action, (argparse._HelpAction, argparse._VersionAction))
        ):
            return text
        return text + " (default: %(default)s)"


class _ArgumentParser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(EXIT_USAGE, f"etc-mujoco: error: {message}\n")


def _add_common_args(p: argparse.ArgumentParser, quiet: str) -> None:
    """--quiet and --debug on every command (--debug also before the command; neither changes exit codes)."""
    p.add_argument("--quiet", action="store_true", help=quiet)
    p.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="also print the traceback of an error (the exit code stays the same)",
    )


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--config", type=Path, help="TOML config file (e.g. a run directory's config.toml)")
    g.add_argument("--model", metavar="PATH", help="MJCF of one follower (default: models/arm.xml, the paper's arm)")
    g.add_argument("--joint", help="actuated joint of the model, when it has several")
    g.add_argument("--actuator", help="actuator driving that joint, when several do")
    g.add_argument(
        "--controller",
        metavar="NAME|PATH",
        help="controller preset: a name in controllers/ (paper, tuned, generic, non-optimal, continuous, "
        "pd, cart, two_link) or the path of a TOML file with a [controller] table (default: paper)",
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


def _add_run_parser(sub: Any) -> None:
    r = sub.add_parser("run", help="run one scenario into a new run directory")
    _add_scenario_args(r)
    r.add_argument(
        "--out",
        type=_out_path,
        help="parent folder of the run directory (default: logs/ of the checkout, or ./logs when installed)",
    )
    r.add_argument("--no-mcap", action="store_true", help="do not write run.mcap")
    r.add_argument("--no-rerun", action="store_true", help="do not write run.rrd")
    r.add_argument(
        "--record-every",
        type=int,
        metavar="K",
        help="record every K-th control period (record.every; events are always all recorded)",
    )
    r.add_argument(
        "--live",
        action="append",
        nargs="?",
        const="rerun",
        metavar="TARGET",
        help="stream the run while it goes: rerun (spawn the viewer, the default), "
        "rerun+grpc://HOST:PORT (a running viewer), foxglove[:PORT] (a WebSocket server on "
        "127.0.0.1, default port 8765); repeatable. The files written do not change",
    )
    _add_common_args(r, "print only the run directory (no table, no warnings, no progress bar)")


def _add_config_parser(sub: Any) -> None:
    c = sub.add_parser("config", help="print the resolved config as TOML (or the field table with --doc)")
    _add_scenario_args(c)
    c.add_argument("--doc", action="store_true", help="print every field with unit, symbol and meaning")
    c.add_argument("--markdown", action="store_true", help="with --doc: as the markdown table of docs/config.md")
    _add_common_args(c, "accepted for uniformity (config prints only what was asked for)")


def _add_view_parser(sub: Any) -> None:
    v = sub.add_parser("view", help="open a run's recording in the rerun viewer")
    v.add_argument("run_dir", nargs="?", type=Path, help="run directory (default: the latest under logs/)")
    _add_common_args(v, "accepted for uniformity (view prints nothing but errors)")


def _add_reproduce_parser(sub: Any) -> None:
    r = sub.add_parser("reproduce", help="run the paper's experiment set and write report.md")
    _add_scenario_args(r)
    r.add_argument(
        "--presets",
        help=f"comma-separated controller presets (default {','.join(DEFAULT_PRESETS)}; "
        "--controller X alone means just X)",
    )
    r.add_argument("--out", type=_out_path, help="parent folder of the reproduction directory (default: logs/)")
    add_executor_args(r)
    r.add_argument("--record", action="store_true", help="also write run.mcap and run.rrd for every run")
    r.add_argument(
        "--beyond-seeds",
        type=int,
        default=20,
        help="Monte Carlo seeds of the 'Beyond the paper' section (dominant preset; default 20, 0: the seed only)",
    )
    r.add_argument("--no-beyond", action="store_true", help="no 'Beyond the paper' section (variants, dominant preset)")
    _add_common_args(r, "no progress bar")
    r.add_argument(
        "--ablation-seeds",
        type=int,
        default=ABLATION_SEEDS,
        metavar="M",
        help=f"seeds per variant of the learning ablation (default {ABLATION_SEEDS}; 0 skips it)",
    )


def _add_sweep_parser(sub: Any) -> None:
    s = sub.add_parser("sweep", help="grid over ETC parameters and gains; Pareto front of savings vs error")
    _add_scenario_args(s)
    s.set_defaults(controller="tuned")
    s.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=[V1,V2,...]",
        help="sweep axis (replaces the default axis of that key; KEY without a section is "
        "controller.KEY), repeatable. Default: "
        + "; ".join(f"{k.split('.')[-1]}={v}" for k, v in DEFAULT_GRID.items()),
    )
    s.add_argument("--replace-grid", action="store_true", help="sweep only the --grid axes")
    s.add_argument("--max-runs", type=int, default=1000, help="refuse grids larger than this (default 1000)")
    s.add_argument("--out", type=_out_path, help="parent folder of the sweep directory (default: logs/)")
    add_executor_args(s)
    s.add_argument("--no-plot", action="store_true", help="write the CSV only")
    s.add_argument("--no-reference", action="store_true", help="skip the extra run of the paper preset as published")
    _add_common_args(s, "no progress bar")


def _add_montecarlo_parser(sub: Any) -> None:
    m = sub.add_parser("montecarlo", help="M noise realisations of a scenario, batched: E[e²](t), E[z²](t)")
    _add_scenario_args(m)
    m.add_argument("--seeds", type=int, default=100, help="number of realisations M (seeds base … base+M−1)")
    add_executor_args(m)
    m.add_argument("--batch", type=int, default=0, help="realisations per batched MuJoCo model (0 = auto)")
    m.add_argument("--bound", type=float, default=0.5, help="|e| bound after the transient [rad] (default 0.5)")
    m.add_argument("--out", type=_out_path, help="parent folder of the result directory (default: logs/)")
    _add_common_args(m, "no progress bar on stderr")


def _add_tune_parser(sub: Any) -> None:
    t = sub.add_parser(
        "tune", help="multi-objective Optuna search over trigger/hold variants (Pareto front per variant)"
    )
    _add_scenario_args(t)
    t.add_argument(
        "--variants",
        default=",".join(TUNE_VARIANTS),
        help=f"comma-separated trigger/hold variants (default: all: {','.join(TUNE_VARIANTS)})",
    )
    t.add_argument("--trials", type=int, default=60, help="finished trials per variant (default 60)")
    t.add_argument("--eval-seeds", type=int, default=1, help="seeds each trial is run on, from --seed (default 1)")
    t.add_argument(
        "--objectives",
        default="worst",
        help="worst (default: the worst follower's savings margin over "
        "Table I, the worst RMS) | per-follower (each saving, worst RMS)",
    )
    t.add_argument("--sampler", default="tpe", help="tpe (default) | nsga2")
    t.add_argument("--batch", type=int, default=8, help="trials asked per round and run in parallel (default 8)")
    add_executor_args(t)
    t.add_argument(
        "--out", type=_out_path, help="study directory (default logs/tune-s<seed>); a study.db there is resumed"
    )
    t.add_argument(
        "--around",
        metavar="PRESET",
        help="search locally: every constant within ×/÷1.5 of this "
        "controller preset's values (default: the global ranges)",
    )
    t.add_argument("--no-plot", action="store_true", help="no pareto.png (and no runs of the shipped presets)")
    _add_common_args(t, "no progress bar on stderr")


def _add_bench_parser(sub: Any) -> None:
    b = sub.add_parser("bench", help="time the loop against its physics-only floor (ratios)")
    b.add_argument("--quick", action="store_true", help="few repeats, short runs, small N (for the tests)")
    b.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    _add_common_args(b, "accepted for uniformity")


def build_parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(prog="etc-mujoco", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"etc-mujoco {_version()}")
    p.add_argument(
        "--debug",
        action="store_true",
        help="also print the traceback of an error (the exit code stays the same); accepted after the command too",
    )
    sub = p.add_subparsers(dest="command", parser_class=_ArgumentParser, required=True)
    _add_run_parser(sub)
    _add_config_parser(sub)
    _add_view_parser(sub)
    _add_reproduce_parser(sub)
    _add_sweep_parser(sub)
    _add_montecarlo_parser(sub)
    _add_tune_parser(sub)
    _add_bench_parser(sub)
    return p


#: Followers listed one per line by ``run``; beyond this the table ends with their mean.
MAX_TABLE_ROWS = 12


def _table_row(row: dict, cols: list[tuple[str, str]]) -> str:
    cells = []
    for _, key in cols:
        v = row.get(key)
        if v is None:
            cells.append("-".rjust(9))
        elif key in ("rate", "saturated_share"):
            cells.append(f"{100 * v:9.2f}" if key == "rate" else f"{100 * v:9.1f}")
        elif isinstance(v, bool):
            cells.append(("yes" if v else "NO").rjust(9))
        elif isinstance(v, float):
            cells.append(f"{v:9.4f}" if abs(v) < 1e3 else f"{v:9.1f}" if abs(v) < 1e7 else f"{v:9.3g}")
        else:
            cells.append(f"{v:>9}")
    return " ".join(cells)


def _print_summary(result, stream=sys.stdout) -> None:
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
        ("rate %", "rate"),
        ("min Δt s", "min_inter_event"),
        ("sat %", "saturated_share"),
        ("tracked", "tracked"),
    ]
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


def cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from . import sim
    from .recording_live import open_live, parse_live

    cfg = config_from_args(args)
    if args.no_mcap or args.no_rerun:
        rec = cfg.record
        cfg = cfg.with_overrides(
            {"record.mcap": rec.mcap and not args.no_mcap, "record.rerun": rec.rerun and not args.no_rerun}
        )
    if args.record_every is not None:
        cfg = cfg.with_overrides({"record.every": args.record_every})
    targets = parse_live(args.live)  # a malformed target: ConfigError before anything happens
    base = args.config.resolve().parent if args.config else None
    bar = None

    def started(run_dir: Path, notes: list[str]) -> None:
        """The run directory exists and nothing has run yet: say where, and what the pre-run check found."""
        nonlocal bar
        try:  # a stdout that cannot be written must not stop the run
            print(run_dir if args.quiet else f"run directory: {run_dir}", flush=True)
        except OSError as exc:
            textio.abandon_stdout()
            print(
                f"etc-mujoco: warning: cannot write to stdout ({exc.strerror or exc}); the run goes on, its "
                f"results will be in {run_dir}",
                file=sys.stderr,
            )
        if not args.quiet:
            for note in notes:
                print(f"warning: {note}", file=sys.stderr, flush=True)
        if not args.quiet and sys.stderr.isatty():  # a progress bar only on a terminal, never in a pipe
            bar = tqdm(
                total=cfg.sim.duration,
                desc="simulating",
                unit="s",
                file=sys.stderr,
                dynamic_ncols=True,
                leave=False,
                bar_format="{desc} {n:.1f}/{total:.1f} s {bar} {elapsed}",
            )

    def progress(t: float, total: float) -> None:
        if bar is not None:
            bar.update(t - bar.n)

    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("ignore", ParameterConditionWarning)
            with open_live(targets) as live:  # viewers reached before the run directory exists
                result = sim.run(
                    cfg,
                    out=args.out,
                    base=base,
                    strict=args.strict,
                    progress=progress,
                    live=live if args.live else None,
                    force=args.force,
                    on_start=started,
                )
    finally:
        if bar is not None:
            bar.close()
    result.summary.setdefault("settle_after", cfg.metrics.settle_after)
    try:  # the run is finished and on disk: a stdout that cannot be written must not make it a crash
        if not args.quiet:
            _print_summary(result)
        sys.stdout.flush()
    except OSError as exc:
        textio.abandon_stdout()
        print(
            f"etc-mujoco: warning: cannot write to stdout ({exc.strerror or exc}); the run finished, "
            f"its results are in {result.run_dir}",
            file=sys.stderr,
        )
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
        logs = config_mod.default_logs_dir()
        runs = sorted((p for p in logs.glob("*") if (p / "run.rrd").exists()), key=lambda p: p.stat().st_mtime)
        if not runs:
            raise ConfigError(f"no run with a run.rrd under {logs}; run 'etc-mujoco run' first")
        run_dir = runs[-1]
    if not (Path(run_dir) / "run.rrd").exists():
        raise ConfigError(f"no run.rrd in {run_dir}")
    return view(Path(run_dir))


def _command_line(args: argparse.Namespace, presets: Sequence[str], seed: int | None = None) -> str:
    """The command that regenerates the report: the one typed, when this process is that command
    (every scenario flag kept); else rebuilt from ``args`` with the seed that was really used."""
    if sys.argv[1:2] == ["reproduce"]:
        return shlex.join(["etc-mujoco", *sys.argv[1:]])
    used = args.seed if args.seed is not None else seed if seed is not None else 0
    parts = ["etc-mujoco", "reproduce", "--seed", str(used), "--presets", ",".join(presets)]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    if args.no_noise:
        parts.append("--no-noise")
    if args.config:
        parts += ["--config", str(args.config)]
    if args.physics_dt is not None:
        parts += ["--physics-dt", f"{args.physics_dt:g}"]
    for s in args.set:
        parts += ["--set", s]
    if getattr(args, "ablation_seeds", ABLATION_SEEDS) != ABLATION_SEEDS:
        parts += ["--ablation-seeds", str(args.ablation_seeds)]
    return " ".join(shlex.quote(p) for p in parts)


def cmd_reproduce(args: argparse.Namespace) -> int:
    if args.beyond_seeds < 0:
        raise ConfigError(f"--beyond-seeds must be >= 0, got {args.beyond_seeds!r}")
    if args.ablation_seeds < 0:
        raise ConfigError(f"--ablation-seeds must be >= 0, got {args.ablation_seeds!r}")
    if args.presets:
        presets = [p.strip() for p in args.presets.split(",") if p.strip()]
    elif args.controller:
        presets = [args.controller]
    else:
        presets = list(DEFAULT_PRESETS)
    configs = {}
    for p in presets:
        cfg = config_from_args(argparse.Namespace(**{**vars(args), "controller": p}))
        if not args.record:
            cfg = cfg.with_overrides({"record.mcap": False, "record.rerun": False})
        configs[cfg.controller.preset] = cfg
    with executor_from_args(args) as ex:
        res = reproduce(
            configs,
            parent=args.out,
            command=_command_line(args, presets, seed=cfg.sim.seed),
            progress=not args.quiet,
            executor=ex,
            beyond_seeds=None if args.no_beyond else args.beyond_seeds,
            ablation_seeds=args.ablation_seeds,
        )
    print(f"reproduction directory: {res.out_dir}")
    print(f"report: {res.report}")
    for p, family in res.families.items():
        print(f"\nTable I, preset {p!r} (ours | paper):")
        print(
            f"{'follower':>8} {'static':>7} {'dynamic':>8} {'hybrid':>7} {'cont.':>6} {'rate %':>7} | "
            f"{'static':>6} {'dyn.':>5} {'hybrid':>6} {'rate %':>7}"
        )
        for r in table_one(family):
            pr = (
                ""
                if r["paper_rate"] is None
                else (
                    f"{r['paper_static']:>6} {r['paper_dynamic']:>5} "
                    f"{r['paper_hybrid']:>6} {100 * r['paper_rate']:7.2f}"
                )
            )
            print(
                f"{r['follower']:>8} {r['static']:>7} {r['dynamic']:>8} {r['hybrid']:>7} {r['continuous']:>6} "
                f"{100 * r['rate']:7.2f} | {pr}"
            )
        k_mean = family["variants"]["method"].get("K_mean")
        if k_mean:
            print(
                f"K_u (t = T, average): {k_mean['K_u']:.3f}  (K_trigger {k_mean['K_trigger']:.3f}, "
                f"K_track {k_mean['K_track']:.3f}, K_control {k_mean['K_control']:.3f})"
            )
        for v in verdicts(family, configs[p].metrics.band):
            print(f"  [{v['verdict']}] {v['claim']}")
    bad = [(p, n) for p, family in res.families.items() for n, v in family["variants"].items() if v["status"] != "ok"]
    for p, n in bad:
        print(
            f"warning: run {p}:{n} ended with status {res.families[p]['variants'][n]['status']}: "
            f"{res.families[p]['variants'][n]['error']}",
            file=sys.stderr,
        )
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    base = config_from_args(args)
    grid = parse_grid(args.grid, replace=args.replace_grid)
    n = int(np.prod([len(v) for v in grid.values()]))
    if n > args.max_runs:
        raise ConfigError(
            f"the grid has {n} points, more than --max-runs {args.max_runs}; shrink it or raise the limit"
        )
    reference = (
        None
        if args.no_reference
        else config_mod.load(
            preset="paper",
            overrides={
                "sim.seed": base.sim.seed,
                "sim.duration": base.sim.duration,
                "disturbance.noise": base.disturbance.noise,
            },
        )
    )
    with executor_from_args(args) as ex:
        out_dir, rows = sweep(
            base,
            grid,
            parent=args.out,
            progress=not args.quiet,
            plot=not args.no_plot,
            reference=reference,
            executor=ex,
        )
    keys = list(grid)
    front = sorted((r for r in rows if r.get("pareto")), key=lambda r: r["rms_mean"])
    print(f"sweep directory: {out_dir}  ({len(rows)} runs; {sum(r['status'] != 'ok' for r in rows)} not ok)")
    print(f"Pareto front (max savings, min RMS e after {base.metrics.settle_after:g} s), {len(front)} runs:")
    head = " ".join(f"{k.split('.')[-1]:>9}" for k in keys)
    print(f"{head} {'savings %':>10} {'RMS e':>8} {'events':>7}")
    for r in front:
        cells = " ".join(f"{fmt(r[k][0] if isinstance(r[k], list) else r[k], 2):>9}" for k in keys)
        print(f"{cells} {100 * r['rate_mean']:10.2f} {r['rms_mean']:8.4f} {r['events_mean']:7.1f}")
    for r in rows:
        if r["kind"] == "paper-preset" and r["status"] == "ok":
            print(
                f"paper preset as published: savings {100 * r['rate_mean']:.2f} %, RMS e {r['rms_mean']:.4f}"
                f" (paper: mean savings {100 * PAPER_MEAN_RATE:.2f} %, no RMS published)"
            )
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    for name in ("seeds", "workers"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise ConfigError(f"--{name} must be >= 1, got {getattr(args, name)!r}")
    if not args.bound > 0:
        raise ConfigError(f"--bound must be > 0, got {args.bound!r}")
    base = args.config.resolve().parent if args.config else None
    with executor_from_args(args) as ex:
        run_dir, stats = montecarlo(
            cfg,
            args.seeds,
            batch=args.batch,
            bound=args.bound,
            base=base,
            out=args.out,
            progress=not args.quiet,
            executor=ex,
        )
    v = stats["verdict"]
    print(f"monte carlo directory: {run_dir}")
    print(
        f"runs: {v['replicas']}, diverged: {v['diverged']}, sup Ê[e²] after {v['settle_after']:g} s: "
        f"{v['sup_e2_after']:.4g} rad², within {v['bound']:g} rad: {100 * v['within_bound']:.1f} %"
    )
    print(v["verdict"])
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from .experiments.tune import paper_rates, tune

    if args.controller is None and args.config is None:
        args.controller = "tuned"  # the base the search varies: u scaled by the inertia, known feed-forward
    base = config_from_args(args)
    variants = tuple(v.strip() for v in args.variants.split(",") if v.strip())
    out = args.out or config_mod.default_logs_dir() / f"tune-s{base.sim.seed}"
    around = None
    if args.around:
        around = config_mod.from_dict({"controller": config_mod.load_preset(args.around)}).controller
    with executor_from_args(args) as ex:
        fronts = tune(
            base,
            out,
            variants=variants,
            trials=args.trials,
            seed=base.sim.seed,
            eval_seeds=args.eval_seeds,
            objectives=args.objectives,
            sampler=args.sampler,
            executor=ex,
            batch=args.batch,
            progress=not args.quiet,
            plot=not args.no_plot,
            around=around,
        )
    print(f"tune directory: {out}  (study.db, trials.csv, front_<variant>.csv, pareto.png)")
    paper = paper_rates()
    n = base.scene.n_followers
    print("paper Table I savings: " + " / ".join(f"{p:.2f}" for p in paper) + " %")
    for v, rows in fronts.items():
        within = [r for r in rows if r["worst_rms"] <= 0.05]
        r = max(within, key=lambda r: r["worst_margin"]) if within else (rows[0] if rows else None)
        if r is None:
            print(f"{v:>19}: no feasible finished trial")
            continue
        print(
            f"{v:>19}: {len(rows)} front points; best{' with RMS ≤ 0.05 rad' if within else ' (none ≤ 0.05 rad)'}: "
            f"trial {r['trial']}, savings "
            + " / ".join(f"{r[f'savings_{i + 1}']:.2f}" for i in range(n))
            + " %, RMS "
            + " / ".join(f"{r[f'rms_{i + 1}']:.4f}" for i in range(n))
            + " rad"
            + ("  (dominates Table I)" if r["dominates_table_i"] else "")
        )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    import os
    import platform

    cpu = (
        next(
            (
                ln.split(":", 1)[1].strip()
                for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")
            ),
            platform.processor(),
        )
        if Path("/proc/cpuinfo").exists()
        else ""
    )
    print(f"machine: {os.cpu_count()} cores, {cpu}; medians of repeated runs", flush=True)
    out = bench(quick=args.quick, echo=lambda s: print(s, flush=True))
    out["machine"] = {"nproc": os.cpu_count(), "cpu": cpu}
    if args.json:
        from .rundir import write_json_atomic

        write_json_atomic(args.json, out)
    return 0


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run,
    "config": cmd_config,
    "view": cmd_view,
    "reproduce": cmd_reproduce,
    "sweep": cmd_sweep,
    "montecarlo": cmd_montecarlo,
    "tune": cmd_tune,
    "bench": cmd_bench,
}


def _sigterm(signum, frame):  # SIGTERM behaves like Ctrl-C: recorders close, summary says so
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the command; every way out is one of the documented exit codes."""
    textio.make_streams_safe()  # a stream that cannot encode τ, Δ, · gets ASCII instead of a crash
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        check_render_env()  # MUJOCO_GL / PYOPENGL_PLATFORM the renderer imports would trip over
        parser = build_parser()
        args = parser.parse_args(argv)
        try:
            signal.signal(signal.SIGTERM, _sigterm)
        except ValueError:  # not in the main thread
            pass
        return COMMANDS[args.command](args)
    except KeyboardInterrupt as exc:
        print(f"etc-mujoco: {exc}" if str(exc) else "etc-mujoco: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except DivergenceError as exc:
        if debug:
            traceback.print_exc()
        print(f"etc-mujoco: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except (ConfigError, EtcError) as exc:
        if debug:
            traceback.print_exc()  # documented: --debug adds the traceback, the exit code stays
        print(f"etc-mujoco: error: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, EtcError) else EXIT_USAGE
    except BrokenPipeError:
        textio.abandon_stdout()
        return EXIT_OK
    except OSError as exc:  # the environment, not a bug: disk full, read-only folder, I/O error
        if debug:
            traceback.print_exc()
        print(f"etc-mujoco: error: {textio.describe_os_error(exc)}", file=sys.stderr)
        return 1
    except MemoryError:
        if debug:
            traceback.print_exc()
        print(
            "etc-mujoco: error: out of memory (the run needs more than the system can give; "
            "reduce scene.n_followers or sim.duration, or raise sim.physics_dt)",
            file=sys.stderr,
        )
        return 1
    except Exception as exc:  # a failure caused by a full disk is one line too; anything else is a bug
        disk = textio.os_error_in_chain(exc)
        if disk is None:
            raise
        if debug:
            traceback.print_exc()
        print(f"etc-mujoco: error: {textio.describe_os_error(disk)}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
