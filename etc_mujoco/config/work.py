"""What a run will cost (memory, physics steps) and the limits :func:`check_work` enforces."""

from __future__ import annotations

import os

from ..errors import ConfigError
from .checks import MAX_DURATION_WITHOUT_FORCE
from .run import RunConfig

#: Physics steps × followers one run may take without ``--force``: at the ~1–10 µs a follower's
#: physics step costs (docs/performance.md), 1e9 is between 20 minutes and hours of wall time.
MAX_FOLLOWER_STEPS_WITHOUT_FORCE = 1e9

#: Bytes per control period and follower the run keeps in memory: the trajectory's 21 float64
#: columns (y, ẏ, u, τ, applied, u*, κ, u_f, z₁, z₂, 8 weight norms, 3 disturbances) and 3 flags
#: (171 B), doubled for the temporaries of the summary's metrics.
BYTES_PER_PERIOD_FOLLOWER = 2 * 171

#: Bytes per follower of the composed scene (the replicated MJCF chunks, MjModel, MjData): twice
#: the measured 39.5 kB — peak RSS growth of building the paper-arm plant, 34.4 MiB at N = 1000
#: and 109.8 MiB at N = 3000 in one process after a 1-follower warm-up (docs/performance.md,
#: "Scenes in linear time"). A scene dm_control has to compose itself (a model the replication
#: cannot copy) takes ~0.7 MB per follower and is not covered.
BYTES_PER_FOLLOWER_SCENE = 80_000

#: Bytes per ordered pair of followers: the graph's dense (N, N) float64 adjacency and one more
#: (N, N) array while the graph and controller are built (measured: build_run minus the plant,
#: 16.1 B·N² at N = 1000 and 15.7 B·N² at N = 3000; 100,000 followers: 160 GB).
BYTES_PER_FOLLOWER_PAIR = 16

#: Bytes per physics step of a control period and follower held by the period loop (3 disturbance
#: terms and the Wiener draw, float64).
BYTES_PER_SUBSTEP_FOLLOWER = 4 * 8

#: Bytes per physics step of a control period independent of N: the loop's three row views per
#: step and, for a period longer than the noise chunk, one array object per Wiener draw (measured:
#: 1e7 physics steps per period with 3 followers reached 7.3 GB RSS, ~240 B per step and follower).
BYTES_PER_SUBSTEP = 640


def available_memory() -> int | None:
    """Bytes of memory the system can give this process now (``MemAvailable``), ``None`` if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


#: Bytes per follower and RBF node (``controller.rbf_nodes``): every network's weights, centres and
#: the period's activations (measured: peak RSS growth 263 B per follower and node at 3 followers x
#: 10⁵ and 10⁶ nodes, linear in both).
BYTES_PER_FOLLOWER_NODE = 300

#: RBF node evaluations x followers x control periods one run may take without ``--force``
#: (measured: 0.77 µs each at 3 followers x 10⁶ nodes, so 1e9 is ~13 minutes).
MAX_NODE_PERIODS_WITHOUT_FORCE = 1e9

#: What to change when a term of :func:`work_estimate` is the largest: (what it is, the fix).
_TERMS = {
    "trajectory": (
        "the trajectory ({n} followers x {periods:.0f} control periods)",
        "reduce sim.duration or scene.n_followers",
    ),
    "scene": (
        "the scene ({n} followers x {per_follower} of compiled model{models})",
        "reduce scene.n_followers or use a lighter model",
    ),
    "graph": ("the dense {n} x {n} graph", "reduce scene.n_followers"),
    "substeps": ("the period buffers ({substeps:.3g} physics steps per control period)", "raise sim.physics_dt"),
    "rbf": ("the RBF networks ({n} followers x controller.rbf_nodes = {nodes})", "reduce controller.rbf_nodes"),
}


def work_estimate(
    cfg: RunConfig, physics_dt: float | None = None, *, scene_bytes: float | None = None
) -> dict[str, float]:
    """What a run of ``cfg`` will cost, before anything is built.

    Args:
        physics_dt: the physics step [s] if known (``sim.physics_dt`` when > 0, else the model's
            timestep once compiled); ``None``: the sub-step terms are left out.
        scene_bytes: the composed scene's bytes when the models are known (the plant measures
            them on each model compiled alone); ``None``: :data:`BYTES_PER_FOLLOWER_SCENE` each.

    Returns:
        ``periods``, ``substeps`` (per period, 0 if unknown), ``follower_steps`` (physics steps ×
        followers), ``node_periods`` (RBF nodes × followers × periods), ``memory`` (bytes, the sum
        of the terms) and each term of it in bytes: ``trajectory``, ``scene``, ``graph``,
        ``substeps_memory``, ``rbf``.
    """
    n = cfg.scene.n_followers
    periods = cfg.sim.n_steps
    dt = physics_dt if physics_dt is not None else (cfg.sim.physics_dt or None)
    substeps = cfg.sim.control_dt / dt if dt else 0.0
    terms = {
        "trajectory": float(periods) * n * BYTES_PER_PERIOD_FOLLOWER,
        "scene": float(n) * BYTES_PER_FOLLOWER_SCENE if scene_bytes is None else float(scene_bytes),
        "graph": float(n) * n * BYTES_PER_FOLLOWER_PAIR,
        "substeps_memory": substeps * (BYTES_PER_SUBSTEP + n * BYTES_PER_SUBSTEP_FOLLOWER),
        "rbf": float(n) * cfg.controller.rbf_nodes * BYTES_PER_FOLLOWER_NODE,
    }
    return {
        "periods": float(periods),
        "substeps": substeps,
        "follower_steps": periods * substeps * n,
        "node_periods": float(periods) * n * cfg.controller.rbf_nodes,
        "memory": sum(terms.values()),
        **terms,
    }


def _largest(cfg: RunConfig, est: dict[str, float], models: str) -> str:
    """The largest memory term, said as what it is and how to shrink it."""
    key = max(_TERMS, key=lambda k: est["substeps_memory" if k == "substeps" else k])
    what, fix = _TERMS[key]
    n = cfg.scene.n_followers
    text = what.format(
        n=n,
        periods=est["periods"],
        per_follower=f"{est['scene'] / n / 2**20:.3g} MiB",
        models=f" {models}" if models else "",
        substeps=est["substeps"],
        nodes=cfg.controller.rbf_nodes,
    )
    size = est["substeps_memory" if key == "substeps" else key]
    return f"the largest part is {text}, {size / 2**30:.3g} GiB; {fix}"


def check_work(
    cfg: RunConfig,
    physics_dt: float | None = None,
    *,
    force: bool = False,
    scene_bytes: float | None = None,
    models: str = "",
) -> dict[str, float]:
    """Refuse, with one :class:`ConfigError` line, a run that cannot fit in memory or finish.

    Three limits, all lifted by ``force`` (``--force``): the estimated memory
    (:func:`work_estimate`; the message names its largest term and how to shrink it) must be below
    what the system has available now, the physics steps × followers at most
    :data:`MAX_FOLLOWER_STEPS_WITHOUT_FORCE` and the RBF node evaluations at most
    :data:`MAX_NODE_PERIODS_WITHOUT_FORCE`. ``models`` names the models in the scene term's
    message. Returns the estimate.
    """
    est = work_estimate(cfg, physics_dt, scene_bytes=scene_bytes)
    if force:
        return est
    free = available_memory()
    if free is not None and est["memory"] > free:
        raise ConfigError(
            f"this run needs about {est['memory'] / 2**30:.3g} GiB of memory, more than the "
            f"{free / 2**30:.3g} GiB available: {_largest(cfg, est, models)}, or pass --force"
        )
    if est["follower_steps"] > MAX_FOLLOWER_STEPS_WITHOUT_FORCE:
        raise ConfigError(
            f"this run takes {est['follower_steps']:.3g} physics steps x followers ({est['substeps']:.3g} physics "
            f"steps per control period of {cfg.sim.control_dt!r} s, {est['periods']:.0f} periods, "
            f"{cfg.scene.n_followers} followers), more than {MAX_FOLLOWER_STEPS_WITHOUT_FORCE:.0e}: hours of "
            "wall time; raise sim.physics_dt, or pass --force"
        )
    if est["node_periods"] > MAX_NODE_PERIODS_WITHOUT_FORCE:
        raise ConfigError(
            f"this run evaluates {est['node_periods']:.3g} RBF nodes x followers x control periods "
            f"(controller.rbf_nodes = {cfg.controller.rbf_nodes}, {cfg.scene.n_followers} followers, "
            f"{est['periods']:.0f} periods), more than {MAX_NODE_PERIODS_WITHOUT_FORCE:.0e}: hours of wall time; "
            "reduce controller.rbf_nodes, or pass --force"
        )
    return est


def check_limits(cfg: RunConfig, *, force: bool = False, work: bool = True) -> None:
    """Every limit ``--force`` lifts, for one run: ``sim.duration`` at most an hour of simulated
    time (:data:`~.checks.MAX_DURATION_WITHOUT_FORCE`), then (with ``work``) :func:`check_work`.
    ``run`` and each point of a ``sweep`` are checked alike (tests/system/test_hostile_results.py)."""
    if cfg.sim.duration > MAX_DURATION_WITHOUT_FORCE and not force:
        raise ConfigError(
            f"sim.duration = {cfg.sim.duration!r} s is more than an hour of simulated time; "
            "pass --force to run it anyway"
        )
    if work:
        check_work(cfg, force=force)
