"""``run``, ``config`` and ``view``: one scenario run, its resolved config, its recording."""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import Any, Callable

from .. import config as config_mod
from ..errors import ConfigError, ParameterConditionWarning
from .common import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_common_args,
    add_scenario_parser,
    out_path,
    print_or_warn,
    print_summary,
)
from .scenario import config_from_args


def add_parsers(sub: Any) -> None:
    """The parsers of ``run``, ``config``, ``view``, in that order (the order ``--help`` lists them)."""
    _add_run_parser(sub)
    _add_config_parser(sub)
    _add_view_parser(sub)


def _add_run_parser(sub: Any) -> None:
    r = add_scenario_parser(sub, "run", "run one scenario into a new run directory")
    r.add_argument(
        "--out",
        type=out_path,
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
    r.add_argument(
        "--live-wait",
        type=_factor,
        nargs="?",
        const=math.inf,
        metavar="SECONDS",
        help="with --live foxglove: start the loop when the first client subscribes (at most SECONDS; "
        "no value: no limit)",
    )
    r.add_argument(
        "--live-hold",
        action="store_true",
        help="with --live foxglove: after the run keep the server up (late clients get the last messages) until Ctrl-C",
    )
    r.add_argument(
        "--live-origin",
        action="append",
        metavar="ORIGIN",
        help="with --live foxglove: also accept WebSocket clients from this web page origin (e.g. "
        "https://app.foxglove.dev; * for any); by default only programs and local pages",
    )
    r.add_argument(
        "--realtime",
        type=_factor,
        nargs="?",
        const=1.0,
        metavar="FACTOR",
        help="pace the loop to wall time, FACTOR simulated seconds per second (default 1 with "
        "--live, else off; 0: as fast as it goes). The files written do not change",
    )
    add_common_args(r, "print only the run directory (no table, no warnings, no progress bar)")


def _factor(text: str) -> float:
    """``--realtime``'s and ``--live-wait``'s value: a finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def _add_config_parser(sub: Any) -> None:
    c = add_scenario_parser(sub, "config", "print the resolved config as TOML (or the field table with --doc)")
    c.add_argument("--doc", action="store_true", help="print every field with unit, symbol and meaning")
    c.add_argument("--markdown", action="store_true", help="with --doc: as the markdown table of docs/config.md")
    add_common_args(c, "accepted for uniformity (config prints only what was asked for)")


def _add_view_parser(sub: Any) -> None:
    v = sub.add_parser("view", help="open a run's recording in the rerun viewer")
    v.add_argument("run_dir", nargs="?", type=Path, help="run directory (default: the latest under logs/)")
    add_common_args(v, "accepted for uniformity (view prints nothing but errors)")


def _run_config(args: argparse.Namespace) -> config_mod.RunConfig:
    """The scenario of the flags, with ``--no-mcap``, ``--no-rerun`` and ``--record-every`` applied."""
    cfg = config_from_args(args)
    if args.no_mcap or args.no_rerun:
        rec = cfg.record
        cfg = cfg.with_overrides(
            {"record.mcap": rec.mcap and not args.no_mcap, "record.rerun": rec.rerun and not args.no_rerun}
        )
    if args.record_every is not None:
        cfg = cfg.with_overrides({"record.every": args.record_every})
    return cfg


class _RunDisplay:
    """What ``run`` shows while it goes: where the run directory is, the pre-run notes, a progress
    bar (only on a terminal, never in a pipe)."""

    def __init__(self, quiet: bool, duration: float) -> None:
        self.quiet, self.duration = quiet, duration
        self.bar: Any = None

    def started(self, run_dir: Path, notes: list[str]) -> None:
        """The run directory exists and nothing has run yet: say where, and what the pre-run check found."""
        from tqdm import tqdm

        print_or_warn(
            lambda: print(run_dir if self.quiet else f"run directory: {run_dir}", flush=True),
            f"the run goes on, its results will be in {run_dir}",
        )
        if self.quiet:
            return
        for note in notes:
            print(f"warning: {note}", file=sys.stderr, flush=True)
        if sys.stderr.isatty():
            self.bar = tqdm(
                total=self.duration,
                desc="simulating",
                unit="s",
                file=sys.stderr,
                dynamic_ncols=True,
                leave=False,
                bar_format="{desc} {n:.1f}/{total:.1f} s {bar} {elapsed}",
            )

    def progress(self, t: float, total: float) -> None:
        if self.bar is not None:
            self.bar.update(t - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_run(args: argparse.Namespace) -> int:
    from ..recording.factory import check_encoder_live
    from ..recording.live.session import open_live, parse_live

    cfg = _run_config(args)
    targets = parse_live(args.live, args.live_origin)  # a malformed target: ConfigError before anything happens
    if (args.live_wait is not None or args.live_hold) and targets.foxglove is None:
        raise ConfigError("--live-wait and --live-hold need --live foxglove")
    check_encoder_live(cfg.record.encoder, targets.foxglove is not None)  # before a server starts
    with open_live(targets) as live:  # viewers reached before the run directory exists
        live.wait = args.live_wait
        result = _simulate(args, cfg, live if args.live else None)

        def show() -> None:  # the run is finished and on disk: a stdout that cannot be written must not make it a crash
            if not args.quiet:
                print_summary(result)
            sys.stdout.flush()

        print_or_warn(show, f"the run finished, its results are in {result.run_dir}")
        if args.live_hold and result.status != "interrupted":
            live.hold()  # until Ctrl-C; the run's own exit code stays
    if result.status == "diverged":
        print(f"etc-mujoco: {result.error}", file=sys.stderr)
        return EXIT_DIVERGED
    if result.status == "interrupted":
        print(f"etc-mujoco: {result.error}; partial results kept in {result.run_dir}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK


def _simulate(args: argparse.Namespace, cfg: config_mod.RunConfig, live: Any) -> Any:
    """``sim.run`` with the flags of ``run``: the display, the live streams, the pacing."""
    from .. import sim

    display = _RunDisplay(args.quiet, cfg.sim.duration)
    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("ignore", ParameterConditionWarning)
            result = sim.run(
                cfg,
                out=args.out,
                base=args.config.resolve().parent if args.config else None,
                strict=args.strict,
                progress=display.progress,
                live=live,
                force=args.force,
                on_start=display.started,
                realtime=(1.0 if args.live else 0.0) if args.realtime is None else args.realtime,
            )
    finally:
        display.close()
    result.summary.setdefault("settle_after", cfg.metrics.settle_after)
    return result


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
    from ..recording.viewer import view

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


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {"run": cmd_run, "config": cmd_config, "view": cmd_view}
