"""Building a batch: M_b replicas of one scenario as one MuJoCo model (N·M_b followers,
block-diagonal graph, one noise stream per replica block), run by :func:`simulate_batch`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..config import ControllerConfig, RunConfig

FloatArray = npt.NDArray[np.float64]

#: Followers per batch above which a batch is split further (the trajectory of one batch holds
#: ~35 float arrays of (K, N·M_b): 512 followers × 1500 periods ≈ 0.2 GB).
MAX_BATCH_FOLLOWERS = 512


def replica_config(cfg: RunConfig, r: int) -> RunConfig:
    """The single-run config of replica ``r``: ``cfg`` with seed ``cfg.sim.seed + r``."""
    return cfg.replace(sim=dataclasses.replace(cfg.sim, seed=cfg.sim.seed + r))


def batched_config(cfg: RunConfig, replicas: list[int], spacing: float = 0.0) -> RunConfig:
    """One config with the N followers of every replica in ``replicas`` (N·M_b followers).

    Per-follower tuples of length N are tiled; θ(0) is each replica's own (seeded spread
    included) and the spread is then 0. The graph section is left as is: the batch's controller
    is built from :func:`block_graph` (``sim.simulate`` does not build a graph when given one).

    MuJoCo computes the dynamics in world coordinates, so a base offset changes the rounding
    (~1e-16 rad per step, amplified by the event triggers): :func:`simulate_batch` builds the
    plant with the layout repeating every N followers, so every replica sits exactly where the
    single run's followers sit. Only for models that cannot collide (see :func:`_can_collide`).
    """
    from ..sim import initial_positions

    n, m = cfg.scene.n_followers, len(replicas)

    def tile(v: tuple) -> tuple:
        return tuple(v) if len(v) <= 1 else tuple(v) * m

    theta0 = tuple(float(x) for r in replicas for x in initial_positions(replica_config(cfg, r)))
    sc = dataclasses.replace(
        cfg.scene,
        n_followers=n * m,
        theta0=theta0,
        theta0_spread=0.0,
        spacing=spacing,
        theta_dot0=tile(cfg.scene.theta_dot0),
        **{
            k: tile(getattr(cfg.scene, k))
            for k in ("models", "joints", "actuators")  # type: ignore[arg-type]
            if hasattr(cfg.scene, k)
        },
    )
    dist = dataclasses.replace(
        cfg.disturbance, fault_mu=tile(cfg.disturbance.fault_mu), fault_t0=tile(cfg.disturbance.fault_t0)
    )
    seed = cfg.sim.seed + replicas[0]
    return cfg.replace(scene=sc, disturbance=dist, sim=dataclasses.replace(cfg.sim, seed=seed))


def block_graph(adjacency: FloatArray, pinning: FloatArray, m: int) -> tuple[FloatArray, FloatArray]:
    """(I_m ⊗ 𝒜, (b, …, b)): m disconnected copies of the scenario graph, ``(N·m, N·m)``, ``(N·m,)``."""
    return np.kron(np.eye(m), adjacency).astype(float, copy=False), np.tile(pinning, m)


def simulate_batch(
    cfg: RunConfig, replicas: list[int], base: Path | None = None, *, controller: ControllerConfig | None = None
):
    """Run the replicas ``replicas`` of ``cfg`` as one batched MuJoCo model; a :class:`~etc_mujoco.sim.RunResult`.

    Followers ``r·N … r·N + N − 1`` of the result are replica ``replicas[r]``. A replica index may
    repeat (a batched sweep runs every point with the same seed). ``controller`` (per-follower
    ETC constants for all N·M_b followers) replaces ``cfg.controller`` in the batch: each replica
    block then runs with its own parameters.
    """
    from ..plant.noise import NormalSource
    from ..plant.plant import Plant
    from ..problem.graph import Graph
    from ..sim import build_controller, make_graph, prepare, simulate

    n, m = cfg.scene.n_followers, len(replicas)
    graph = make_graph(cfg, base)
    noise = NormalSource([np.random.default_rng(cfg.sim.seed + r) for r in replicas], [n] * m)
    # every replica block at the single run's positions (the layout repeats every N followers)
    bcfg = batched_config(cfg, replicas, spacing=cfg.scene.spacing)
    plant = Plant(bcfg, np.random.default_rng(bcfg.sim.seed), base, noise=noise, layout_period=n)
    if _can_collide(plant.model):  # overlapping replicas would touch: space them all apart
        plant = Plant(bcfg, np.random.default_rng(bcfg.sim.seed), base, noise=noise)
    bcfg = bcfg.replace(controller=cfg.controller if controller is None else controller)
    res = prepare(bcfg, plant)  # model-derived settings ("auto"), the same for every replica
    # the single run's controller, on m disconnected copies of its graph (input ranges, target and
    # nominal model as a single run builds them: only per-follower constants differ in a batch)
    ctrl = build_controller(bcfg, Graph(*block_graph(graph.adjacency, graph.pinning, m)), plant, res)
    return simulate(bcfg, base=base, controller=ctrl, plant=plant, resolution=res)


def _can_collide(model) -> bool:
    """Whether any two geoms of the compiled model could generate a contact."""
    import mujoco

    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT):
        return False
    return bool(np.any((model.geom_contype != 0) | (model.geom_conaffinity != 0)))


__all__ = ["MAX_BATCH_FOLLOWERS", "replica_config", "batched_config", "block_graph", "simulate_batch"]
