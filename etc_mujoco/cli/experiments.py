"""``reproduce``, ``sweep``, ``montecarlo``, ``tune``, ``bench``: the commands that run many scenarios
(through an executor) and print what the library's experiment functions found."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .. import config as config_mod
from ..bench import bench
from ..errors import ConfigError
from ..experiments import (
    DEFAULT_GRID,
    DEFAULT_PRESETS,
    PAPER_MEAN_RATE,
    parse_grid,
    reproduce,
    sweep,
    table_one,
    verdicts,
)
from ..experiments.ablation import DEFAULT_SEEDS as ABLATION_SEEDS
from ..experiments.formatting import fmt
from ..experiments.tune.study import ALL_VARIANTS as TUNE_VARIANTS
from ..montecarlo import check_montecarlo_work, montecarlo
from ..montecarlo.outputs import within_text
from ..runtime.executor import executor_from_args
from .common import add_common_args, add_output_args, add_scenario_parser, print_or_warn
from .scenario import config_from_args


def add_parsers(sub: Any) -> None:
    """The parsers of ``reproduce``, ``sweep``, ``montecarlo``, ``tune``, ``bench``, in that order."""
    _add_reproduce_parser(sub)
    _add_sweep_parser(sub)
    _add_montecarlo_parser(sub)
    _add_tune_parser(sub)
    _add_bench_parser(sub)


def _add_reproduce_parser(sub: Any) -> None:
    r = add_scenario_parser(sub, "reproduce", "run the paper's experiment set and write report.md")
    r.add_argument(
        "--presets",
        help=f"comma-separated controller presets (default {','.join(DEFAULT_PRESETS)}; "
        "--controller X alone means just X)",
    )
    add_output_args(r, "parent folder of the reproduction directory (default: logs/)")
    r.add_argument("--record", action="store_true", help="also write run.mcap and run.rrd for every run")
    r.add_argument(
        "--beyond-seeds",
        type=int,
        default=20,
        help="Monte Carlo seeds of the 'Beyond the paper' section (dominant preset; default 20, 0: the seed only)",
    )
    r.add_argument("--no-beyond", action="store_true", help="no 'Beyond the paper' section (variants, dominant preset)")
    add_common_args(r, "no progress bar")
    r.add_argument(
        "--ablation-seeds",
        type=int,
        default=ABLATION_SEEDS,
        metavar="M",
        help=f"seeds per variant of the learning ablation (default {ABLATION_SEEDS}; 0 skips it)",
    )


def _add_sweep_parser(sub: Any) -> None:
    s = add_scenario_parser(sub, "sweep", "grid over ETC parameters and gains; Pareto front of savings vs error")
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
    add_output_args(s, "parent folder of the sweep directory (default: logs/)")
    s.add_argument("--no-plot", action="store_true", help="write the CSV only")
    s.add_argument("--no-reference", action="store_true", help="skip the extra run of the paper preset as published")
    add_common_args(s, "no progress bar")


def _add_montecarlo_parser(sub: Any) -> None:
    m = add_scenario_parser(sub, "montecarlo", "M noise realisations of a scenario, batched: E[e²](t), E[z²](t)")
    m.add_argument("--seeds", type=int, default=100, help="number of realisations M (seeds base … base+M−1)")
    m.add_argument("--batch", type=int, default=0, help="realisations per batched MuJoCo model (0 = auto)")
    m.add_argument("--bound", type=float, default=0.5, help="|e| bound after the transient [rad] (default 0.5)")
    add_output_args(m, "parent folder of the result directory (default: logs/)")
    add_common_args(m, "no progress bar on stderr")


def _add_tune_parser(sub: Any) -> None:
    t = add_scenario_parser(
        sub, "tune", "multi-objective Optuna search over trigger/hold variants (Pareto front per variant)"
    )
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
        help="worst (default: the worst follower's value-savings margin over "
        "Table I, the worst RMS) | per-follower (each value saving, worst RMS)",
    )
    t.add_argument("--sampler", default="tpe", help="tpe (default) | nsga2")
    t.add_argument("--batch", type=int, default=8, help="trials asked per round and run in parallel (default 8)")
    add_output_args(t, "study directory (default logs/tune-s<seed>); a study.db there is resumed")
    t.add_argument(
        "--around",
        metavar="PRESET",
        help="search locally: every constant within ×/÷1.5 of this "
        "controller preset's values (default: the global ranges)",
    )
    t.add_argument("--no-plot", action="store_true", help="no pareto.png (and no runs of the shipped presets)")
    add_common_args(t, "no progress bar on stderr")


def _add_bench_parser(sub: Any) -> None:
    b = sub.add_parser("bench", help="time the loop against its physics-only floor (ratios)")
    b.add_argument("--quick", action="store_true", help="few repeats, short runs, small N (for the tests)")
    b.add_argument("--json", type=Path, help="also write the numbers to this JSON file")
    add_common_args(b, "accepted for uniformity")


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


def _reproduce_configs(args: argparse.Namespace) -> tuple[list[str], dict[str, config_mod.RunConfig]]:
    """The presets asked for (``--presets``, else ``--controller``, else the defaults) and their configs."""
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
            cfg = config_mod.without_recording(cfg)
        configs[cfg.controller.preset] = cfg
    return presets, configs


def _print_family(p: str, family: dict[str, Any], band: float) -> None:
    """Table I of one preset beside the paper's, its mean K_u and its verdicts."""
    print(f"\nTable I, preset {p!r} (ours | paper):")
    print(
        f"{'follower':>8} {'static':>7} {'dynamic':>8} {'hybrid':>7} {'cont.':>6} {'rate %':>7} | "
        f"{'static':>6} {'dyn.':>5} {'hybrid':>6} {'rate %':>7}"
    )
    for r in table_one(family):
        pr = (
            ""
            if r["paper_rate"] is None
            else (f"{r['paper_static']:>6} {r['paper_dynamic']:>5} {r['paper_hybrid']:>6} {100 * r['paper_rate']:7.2f}")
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
    for v in verdicts(family, band):
        print(f"  [{v['verdict']}] {v['claim']}")


def cmd_reproduce(args: argparse.Namespace) -> int:
    if args.beyond_seeds < 0:
        raise ConfigError(f"--beyond-seeds must be >= 0, got {args.beyond_seeds!r}")
    if args.ablation_seeds < 0:
        raise ConfigError(f"--ablation-seeds must be >= 0, got {args.ablation_seeds!r}")
    presets, configs = _reproduce_configs(args)
    with executor_from_args(args) as ex:
        res = reproduce(
            configs,
            parent=args.out,
            command=_command_line(args, presets, seed=next(iter(configs.values())).sim.seed),  # one seed for all
            progress=not args.quiet,
            executor=ex,
            beyond_seeds=None if args.no_beyond else args.beyond_seeds,
            ablation_seeds=args.ablation_seeds,
        )

    def show() -> None:
        print(f"reproduction directory: {res.out_dir}")
        print(f"report: {res.report}")
        for p, family in res.families.items():
            _print_family(p, family, configs[p].metrics.band)

    print_or_warn(show, f"the results are in {res.out_dir}")
    for p, family in res.families.items():
        for n, v in family["variants"].items():
            if v["status"] != "ok":
                print(f"warning: run {p}:{n} ended with status {v['status']}: {v['error']}", file=sys.stderr)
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
            force=args.force,
        )
    print_or_warn(lambda: _print_sweep(grid, rows, out_dir, base), f"the results are in {out_dir}")
    return 0


def _print_sweep(grid: dict[str, Any], rows: list[dict[str, Any]], out_dir: Path, base: config_mod.RunConfig) -> None:
    """What ``sweep`` found: the Pareto front and the paper preset."""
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


def cmd_montecarlo(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    for name in ("seeds", "workers"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise ConfigError(f"--{name} must be >= 1, got {getattr(args, name)!r}")
    if args.batch < 0:
        raise ConfigError(f"--batch must be >= 0 (0 = auto), got {args.batch!r}")
    if not args.bound > 0:
        raise ConfigError(f"--bound must be > 0, got {args.bound!r}")
    check_montecarlo_work(cfg, args.seeds, force=args.force)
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

    def show() -> None:
        v = stats["verdict"]
        print(f"monte carlo directory: {run_dir}")
        print(
            f"runs: {v['replicas']}, diverged: {v['diverged']}, sup Ê[e²] after {v['settle_after']:g} s: "
            f"{v['sup_e2_after']:.4g} rad², within {v['bound']:g} rad: {within_text(v)}"
        )
        print(v["verdict"])

    print_or_warn(show, f"the results are in {run_dir}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from ..experiments.tune.storage import study_guard
    from ..experiments.tune.study import paper_rates, tune

    if args.controller is None and args.config is None:
        args.controller = "tuned"  # the base the search varies: u scaled by the inertia, known feed-forward
    base = config_from_args(args)
    variants = tuple(v.strip() for v in args.variants.split(",") if v.strip())
    if not variants:
        raise ConfigError(f"--variants {args.variants!r} names no variant (known: {','.join(TUNE_VARIANTS)})")
    out = args.out or config_mod.default_logs_dir() / f"tune-s{base.sim.seed}"
    around = None
    if args.around:
        around = config_mod.from_dict({"controller": config_mod.load_preset(args.around)}).controller
    with study_guard(out), executor_from_args(args) as ex:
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
    paper, n = paper_rates(), base.scene.n_followers
    print_or_warn(lambda: _print_tune(out, fronts, paper, n), f"the results are in {out}")
    return 0


def _print_tune(out: Path, fronts: dict[str, list[dict[str, Any]]], paper: list[float], n: int) -> None:
    """What ``tune`` found: per variant (``n`` followers) its front and its best point."""
    from ..experiments.tune.outputs import value_savings

    print(f"tune directory: {out}  (study.db, trials.csv, front_<variant>.csv, pareto.png)")
    print("paper Table I savings (one value per event): " + " / ".join(f"{p:.2f}" for p in paper) + " %")
    for v, rows in fronts.items():
        within = [r for r in rows if r["worst_rms"] <= 0.05]
        r = max(within, key=lambda r: r["worst_margin"]) if within else (rows[0] if rows else None)
        if r is None:
            print(f"{v:>19}: no feasible finished trial")
            continue
        print(
            f"{v:>19}: {len(rows)} front points; best{' with RMS ≤ 0.05 rad' if within else ' (none ≤ 0.05 rad)'}: "
            f"trial {r['trial']}, value savings "
            + " / ".join(f"{value_savings(r, i):.2f}" for i in range(n))
            + " % (events "
            + " / ".join(f"{r[f'savings_{i + 1}']:.2f}" for i in range(n))
            + " %), RMS "
            + " / ".join(f"{r[f'rms_{i + 1}']:.4f}" for i in range(n))
            + " rad"
            + ("  (dominates Table I)" if r["dominates_table_i"] else "")
        )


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
    if args.json:
        _check_writable(args.json, "--json")  # before minutes of benchmarks, not after them
    print(f"machine: {os.cpu_count()} cores, {cpu}; medians of repeated runs", flush=True)
    out = bench(quick=args.quick, echo=lambda s: print(s, flush=True))
    out["machine"] = {"nproc": os.cpu_count(), "cpu": cpu}
    if args.json:
        from ..runtime.rundir import write_json_atomic

        write_json_atomic(args.json, out)
    return 0


def _check_writable(path: Path, flag: str) -> None:
    """A ConfigError naming ``flag`` unless a file can be created at ``path`` (its folder exists, is
    a folder and writable; ``path`` itself is not a folder)."""
    import os

    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder, not a file")
    if not folder.is_dir():
        raise ConfigError(f"{flag} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {path}: the folder {folder} is not writable")


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "reproduce": cmd_reproduce,
    "sweep": cmd_sweep,
    "montecarlo": cmd_montecarlo,
    "tune": cmd_tune,
    "bench": cmd_bench,
}
