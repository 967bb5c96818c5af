"""The recorder cases of ``etc-mujoco bench`` (:mod:`etc_mujoco.bench`): (2) the recorders' cost per
MCAP message against the Foxglove SDK logging the same bytes, (2i)/(2p) and (2b) the loop with both
recorders against the loop without them. Timings are returned, never asserted."""

from __future__ import annotations

import copy
import dataclasses
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..config import RunConfig

if TYPE_CHECKING:
    from ..control.base import Controller
    from ..plant.plant import Plant
    from ..records import RunMeta

__all__ = ["recorders_line", "recorders_vs_none", "recorders_vs_sdk", "sdk_line", "sdk_replay"]


def recorders_vs_none(
    cfg: RunConfig, repeats: int, every: int | None = None, encoder: str | None = None
) -> dict[str, Any]:
    """The loop with both recorders (MCAP + rerun: open, every period, close) against the loop
    without them — ``simulate`` on one plant built outside the timing (so a large scene's build
    does not dilute the ratio), runs interleaved, medians — and the sizes of the two files.

    ``every``: ``record.every`` of the recording run (default: the config's); ``encoder``:
    ``record.encoder`` (default: the config's; ``"encoder"`` in the result says which mode ran).
    CPU time counts the recorder process too (``os.times`` of the waited-for children).
    """
    from ..plant.plant import Plant
    from ..recording.factory import encoder_mode, recorders_for
    from ..sim import build_controller, make_graph, run_meta, simulate

    k = cfg.record.every if every is None else every
    enc = cfg.record.encoder if encoder is None else encoder
    mode = encoder_mode(enc, every=k)  # resolved once: every repeat runs the same mode
    cfg = cfg.replace(record=dataclasses.replace(cfg.record, every=k, encoder=mode))
    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    graph = make_graph(cfg)
    t_on, t_off, c_on, c_off, p_on, sizes = [], [], [], [], [], {}
    with tempfile.TemporaryDirectory(prefix="etc-bench-") as tmp:
        for rep in range(repeats):
            run_dir = Path(tmp) / f"r{rep}"
            run_dir.mkdir()
            ctrl = build_controller(cfg, graph, plant)
            meta = run_meta(cfg, plant, graph, ctrl)
            wall, cpu, own = _timed(_recorded_run, recorders_for, cfg, run_dir, meta, ctrl, plant)
            p_on.append(own)  # the run's process alone (not the recorder process)
            t_on.append(wall)
            c_on.append(cpu)
            sizes = {p.name: p.stat().st_size for p in run_dir.iterdir()}
            shutil.rmtree(run_dir)
            ctrl = build_controller(cfg, graph, plant)
            wall, cpu, _ = _timed(simulate, cfg, controller=ctrl, plant=plant)
            t_off.append(wall)
            c_off.append(cpu)
    a, b = statistics.median(t_on), statistics.median(t_off)
    return {
        "n": cfg.scene.n_followers,
        "duration": cfg.sim.duration,
        "every": k,
        "encoder": mode,
        "with_s": a,
        "without_s": b,
        "ratio": a / b,
        "cpu_ratio": statistics.median(c_on) / statistics.median(c_off),
        "run_cpu_ratio": statistics.median(p_on) / statistics.median(c_off),
        "mcap_mb": sizes.get("run.mcap", 0) / 1e6,
        "rrd_mb": sizes.get("run.rrd", 0) / 1e6,
    }


def _timed(fn: Callable[..., object], *args: object, **kwargs: object) -> tuple[float, float, float]:
    """Wall time, CPU time and this process's own CPU time [s] of one call ``fn(*args, **kwargs)``
    (the arguments are made before). The CPU time adds that of the child processes the call waited
    for (the recorder process)."""
    t0, c0, own0 = time.perf_counter(), _children_cpu(), time.process_time()
    fn(*args, **kwargs)
    own = time.process_time() - own0
    return time.perf_counter() - t0, own + _children_cpu() - c0, own


def _children_cpu() -> float:
    """CPU time of this process's waited-for children (``os.times``, in clock ticks)."""
    t = os.times()
    return t.children_user + t.children_system


def _recorded_run(
    recorders_for: Callable[..., Any], cfg: RunConfig, run_dir: Path, meta: RunMeta, ctrl: Controller, plant: "Plant"
) -> None:
    """One ``simulate`` with both recorders (in ``record.encoder``'s mode), opened and closed
    around it (case 2's timed unit)."""
    from ..sim import simulate

    with recorders_for(run_dir, mcap=True, rerun=True, encoder=cfg.record.encoder) as rec:
        rec.open(run_dir, meta)
        res = simulate(cfg, recorder=rec, controller=ctrl, plant=plant)
        rec.close(res.summary)


def recorders_line(tag: str, r: dict[str, float], goal: float | None) -> str:
    aim = f"goal <= {goal:g}x; " if goal is not None else "no goal: (2) is the recorders' measure; "
    return (
        f"({tag}) loop with recorders, N = {r['n']}, {r['duration']:g} s, record.every = {r['every']}, "
        f"encoder {r['encoder']}: MCAP + rerun "
        f"{r['with_s']:.3f} s / without {r['without_s']:.3f} s = {r['ratio']:.2f}x   ({aim}"
        f"CPU time {r['cpu_ratio']:.2f}x, of the run's process alone {r['run_cpu_ratio']:.2f}x); "
        f"run.mcap {r['mcap_mb']:.1f} MB, run.rrd {r['rrd_mb']:.1f} MB   (goal <= 40 MB each)"
    )


def sdk_line(r: dict[str, Any]) -> str:
    return (
        f"(2) recorders per MCAP message, N = {r['n']}, {r['duration']:g} s ({r['messages']} messages, "
        f"{r['messages'] / r['periods']:.1f} per period), CPU time: MCAP recorder {r['mcap_us']:.1f} us / "
        f"Foxglove SDK logging the same bytes {r['sdk_us']:.1f} us = {r['mcap_ratio']:.2f}x   (goal <= 1.5x); "
        f"MCAP + rerun {r['both_us']:.1f} us = {r['both_ratio']:.2f}x; wall {r['mcap_wall_us']:.1f} / "
        f"{r['sdk_wall_us']:.1f} us = {r['mcap_wall_ratio']:.2f}x"
    )


class _Captured:
    """A recorder that keeps a deep copy of every period it is handed (the loop reuses its arrays)."""

    def __init__(self) -> None:
        self.records: list[Any] = []
        self.summary: dict | None = None

    def open(self, run_dir: Path, meta: RunMeta) -> None:
        pass

    def record(self, rec: Any) -> None:
        self.records.append(copy.deepcopy(rec))

    def flush(self) -> None:
        pass

    def close(self, summary: dict | None = None) -> None:
        self.summary = summary

    def __enter__(self) -> _Captured:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def recorders_vs_sdk(cfg: RunConfig, repeats: int) -> dict[str, Any]:
    """The recorders' cost per MCAP message against the Foxglove SDK logging the same bytes.

    The periods of one run are captured; then, interleaved, medians of ``repeats``: the MCAP
    recorder alone and both recorders (MCAP + rerun, in this process) writing files from them (open,
    every period, close), and the *SDK floor*: ``foxglove.open_mcap`` with the same writer options,
    the same channels and schemas, and one ``Channel.log`` per message of the recorder's file with
    its bytes and log time (plus its metadata records). Ratios of CPU time (this process; the SDK
    compresses on the calling thread) and of wall time.
    """
    from ..plant.plant import Plant
    from ..recording.factory import make_recorders
    from ..sim import build_controller, make_graph, run_meta, simulate

    plant = Plant(cfg, np.random.default_rng(cfg.sim.seed))
    graph = make_graph(cfg)
    ctrl = build_controller(cfg, graph, plant)
    meta = run_meta(cfg, plant, graph, ctrl)
    cap = _Captured()
    simulate(cfg, recorder=cap, controller=ctrl, plant=plant)
    with tempfile.TemporaryDirectory(prefix="etc-bench-") as tmp:
        d = Path(tmp)

        def write(mcap: bool, rerun: bool) -> Callable[[], None]:
            def go() -> None:
                with make_recorders(d, mcap=mcap, rerun=rerun) as rec:  # in this process
                    rec.open(d, meta)
                    for r in cap.records:
                        rec.record(r)
                    rec.close(cap.summary)

            return go

        write(True, False)()
        sdk = sdk_replay(d / "run.mcap", d / "sdk.mcap")
        times: dict[str, list[tuple[float, float]]] = {"mcap": [], "both": [], "sdk": []}
        for _ in range(repeats):
            for key, fn in (("mcap", write(True, False)), ("both", write(True, True)), ("sdk", sdk[0])):
                elapsed, _, own = _timed(fn)
                times[key].append((elapsed, own))
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
    wall, cpu, n = {k: v[0] for k, v in med.items()}, {k: v[1] for k, v in med.items()}, sdk[1]
    return {
        "n": cfg.scene.n_followers,
        "duration": cfg.sim.duration,
        "messages": n,
        "periods": len(cap.records),
        **{f"{k}_us": 1e6 * cpu[k] / n for k in cpu},
        **{f"{k}_wall_us": 1e6 * wall[k] / n for k in wall},
        "mcap_ratio": cpu["mcap"] / cpu["sdk"],
        "both_ratio": cpu["both"] / cpu["sdk"],
        "mcap_wall_ratio": wall["mcap"] / wall["sdk"],
    }


def sdk_replay(source: Path, target: Path) -> tuple[Callable[[], None], int]:
    """A function writing ``target`` with the Foxglove SDK alone from every channel, message and
    metadata record of ``source`` (read before), and the number of messages."""
    import foxglove
    from mcap.reader import make_reader

    from ..recording.mcap_recorder import write_options

    with open(source, "rb") as f:
        reader = make_reader(f)
        channels: dict[int, tuple[str, str, Any]] = {}
        messages = []
        for schema, ch, msg in reader.iter_messages(log_time_order=False):
            if ch.id not in channels:
                assert schema is not None
                channels[ch.id] = (ch.topic, ch.message_encoding, (schema.name, schema.encoding, schema.data))
            messages.append((ch.id, msg.data, msg.log_time))
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]

    def replay() -> None:
        ctx = foxglove.Context()
        writer = foxglove.open_mcap(target, allow_overwrite=True, context=ctx, writer_options=write_options())
        logs = {
            cid: foxglove.Channel(
                topic, message_encoding=enc, schema=foxglove.Schema(name=s[0], encoding=s[1], data=s[2]), context=ctx
            ).log
            for cid, (topic, enc, s) in channels.items()
        }
        for name, data in metadata[:-1]:  # the recorder writes these at open; the summary at close
            writer.write_metadata(name, data)
        for cid, payload, t in messages:
            logs[cid](payload, log_time=t)
        for name, data in metadata[-1:]:
            writer.write_metadata(name, data)
        writer.close()

    return replay, len(messages)
