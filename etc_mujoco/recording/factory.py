"""Recorders: every run streams to MCAP (``run.mcap``) and to a rerun recording (``run.rrd``).

The simulation loop talks to one :class:`Recorder` — in practice the :class:`MultiRecorder` that
:func:`make_recorders` builds::

    with make_recorders(run_dir, mcap=True, rerun=True) as recorder:
        recorder.open(run_dir, meta)
        for rec in records:            # one StepRecord per control period
            recorder.record(rec)
            ...                        # at a record.flush_every point ≥ record.flush_wall after the last:
            recorder.flush()
        recorder.close(summary)        # idempotent; __exit__ closes too, also on error / Ctrl-C

Recorders copy what they keep from a :class:`~etc_mujoco.records.StepRecord` (the loop may reuse
its arrays). Topics, schemas and the entity tree are documented in ``docs/recordings.md``.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ..config import OUTPUTS as OUTPUT_SWITCHES
from ..errors import ConfigError
from .base import MCAP_FILE, RRD_FILE, MultiRecorder, Recorder
from .live.rerun_stream import LiveRerun
from .live.session import Live
from .mcap_recorder import McapRecorder, read_mcap_recovering
from .rerun_recorder import RerunRecorder

if TYPE_CHECKING:
    from ..runtime.rundir import DiskWatch

__all__ = [
    "MCAP_FILE",
    "OUTPUTS",
    "RRD_FILE",
    "McapRecorder",
    "MultiRecorder",
    "Recorder",
    "RerunRecorder",
    "check_encoder_live",
    "encoder_mode",
    "make_recorders",
    "read_mcap_recovering",
    "recorders_for",
    "register_output",
]

#: Builds an output's recorder for its file in the run directory.
Builder = Callable[[Path], Recorder]

#: Every output by its ``record.<name>`` switch: (file name in the run directory, builder of its
#: recorder for that file), in the order the recorders are called.
OUTPUTS: dict[str, tuple[str, Builder]] = {}


def register_output(name: str, file: str) -> Callable[[Builder], Builder]:
    """Decorator: make the function the builder of the output that ``record.<name>`` switches on,
    written to ``run_dir/file`` (docs/extending.md)."""

    def add(build: Builder) -> Builder:
        OUTPUTS[name] = (file, build)
        return build

    return add


@register_output("mcap", MCAP_FILE)
def mcap_output(path: Path) -> Recorder:
    """``run.mcap``, on a context of its own: what a live server's clients are sent again never reaches the file."""
    return McapRecorder(path)


@register_output("rerun", RRD_FILE)
def rerun_output(path: Path) -> Recorder:
    """``run.rrd``."""
    return RerunRecorder(path)


assert tuple(OUTPUTS) == OUTPUT_SWITCHES  # tests/test_recording.py::test_every_output_has_a_recorder


def live_streams(live: Live | None, live_rerun: bool = True) -> list[Recorder]:
    """The live streams of ``live`` (:func:`etc_mujoco.recording.live.session.open_live`): a Foxglove server fed
    by an MCAP recorder without a file (the same messages, on the live context), and (``live_rerun``)
    the rerun viewer's stream, which runs in a process of its own
    (:class:`~etc_mujoco.recording.live.rerun_stream.LiveRerun`: a stalled viewer is dropped, never waited
    for), never on the file's recording stream."""
    out: list[Recorder] = []
    if live is not None and live.context is not None:
        out.append(McapRecorder(None, context=live.context, latch=live.latch))
    if live_rerun and live is not None and live.rerun_url is not None:
        out.append(LiveRerun(live.rerun_url, outcome=live.outcome))
    return out


def make_recorders(
    run_dir: Path,
    mcap: bool = False,
    rerun: bool = False,
    *,
    live: Live | None = None,
    live_rerun: bool = True,
    **more: bool,
) -> MultiRecorder:
    """The recorders a run asked for: one per output of :data:`OUTPUTS` switched on, then the live
    streams of ``live`` (:func:`live_streams`).

    Args:
        run_dir: the run directory (each output's file goes there).
        mcap, rerun, more: which outputs of :data:`OUTPUTS` to write, by name (``**cfg.record.outputs()``).
        live: the live streams, or None.
        live_rerun: include the live rerun stream (False in a recorder process: it has its own).

    Returns:
        A :class:`MultiRecorder` over the outputs' recorders (in :data:`OUTPUTS` order) and the live ones.

    Raises:
        ValueError: a name that is no output.
    """
    wanted = {"mcap": mcap, "rerun": rerun, **more}
    unknown = set(wanted) - set(OUTPUTS)
    if unknown:
        raise ValueError(f"make_recorders: no output named {sorted(unknown)} (outputs: {', '.join(OUTPUTS)})")
    run_dir = Path(run_dir)
    recorders = [build(run_dir / file) for name, (file, build) in OUTPUTS.items() if wanted.get(name)]
    recorders += live_streams(live, live_rerun)
    return MultiRecorder(recorders)


#: ``record.encoder`` values.
ENCODERS = ("auto", "process", "inline")


def encoder_mode(setting: str, live: Live | None = None, *, every: int = 1) -> str:
    """``"process"`` or ``"inline"``: where a run's recorders encode (``record.encoder``).

    ``"auto"`` is ``"process"`` only where a recorder process can take work off the run's core: on
    Linux, when this process may use at least 2 CPUs (``os.sched_getaffinity``) and the 1-minute
    load average says the machine was idle but for one CPU (< CPUs - 1: a second busy process
    measurably gets no core of its own otherwise, docs/recordings.md), every period is recorded (``every`` = K = 1: with
    K > 1 the recorders do almost nothing on most periods, while the process still copies each
    one), it is not a worker of a parallel many-run command (reproduce, sweep, Monte Carlo use
    every core already) and no live Foxglove server is fed (its threads live in this process; a
    fork cannot take them along). Else ``"inline"``. Either way the files are the same.

    Raises:
        ConfigError: ``"process"`` with a live Foxglove server, or where ``fork`` does not exist.
    """
    from ..runtime.interrupts import is_pool_worker

    fox = live is not None and live.context is not None
    if setting == "process":
        check_encoder_live(setting, fox)
        if "fork" not in multiprocessing.get_all_start_methods():
            raise ConfigError(f'record.encoder = "process" needs fork, which {sys.platform} does not have')
        return "process"
    if setting == "inline" or fox or every != 1 or is_pool_worker() or not sys.platform.startswith("linux"):
        return "inline"
    cpus = len(os.sched_getaffinity(0))
    return "process" if cpus >= 2 and os.getloadavg()[0] < cpus - 1 else "inline"


def check_encoder_live(setting: str, foxglove: bool) -> None:
    """Refuse ``record.encoder = "process"`` beside a live Foxglove server (its threads live in
    this process; a fork cannot take them along) — also before the server is started (the CLI)."""
    if setting == "process" and foxglove:
        raise ConfigError(
            'record.encoder = "process" cannot feed --live foxglove (its server runs in this '
            'process); use record.encoder = "inline" or "auto"'
        )


def recorders_for(
    run_dir: Path,
    mcap: bool = False,
    rerun: bool = False,
    *,
    live: Live | None = None,
    encoder: str = "inline",
    disk: DiskWatch | None = None,
    **more: bool,
) -> Recorder:
    """:func:`make_recorders` in mode ``encoder`` (``"inline"`` or ``"process"``, what
    :func:`encoder_mode` resolved ``record.encoder`` to): inline, or in a recorder process (:class:`~etc_mujoco.recording.process.ProcessRecorder`, which calls
    ``make_recorders`` in the child) — the same messages either way. ``disk``: the run's
    :class:`~etc_mujoco.runtime.rundir.DiskWatch` (the child's full-disk warnings reach it)."""
    if encoder not in ("process", "inline"):
        raise ValueError(f"recorders_for: encoder {encoder!r} (resolve auto with encoder_mode first)")
    if encoder == "inline" or not (mcap or rerun or any(more.values())):  # no file to encode: no recorder process
        return make_recorders(run_dir, mcap, rerun, live=live, **more)
    from .process import ProcessRecorder

    files = ProcessRecorder(
        functools.partial(make_recorders, run_dir, mcap, rerun, live=live, live_rerun=False, **more), disk=disk
    )
    if live is None or live.rerun_url is None:
        return files
    return MultiRecorder([files, LiveRerun(live.rerun_url, outcome=live.outcome)])  # in its own process
