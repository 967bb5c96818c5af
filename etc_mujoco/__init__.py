"""etc-mujoco: the optimal event-triggered distributed RL controller of Wang et al. on MuJoCo arms.

From Python::

    import etc_mujoco

    cfg = etc_mujoco.load_config(controller="tuned", overrides={"sim.seed": 3})
    result = etc_mujoco.simulate(cfg)              # in memory: numpy arrays and the summary
    result = etc_mujoco.run(cfg, out="logs")       # a run directory, as ``etc-mujoco run`` writes it

The parts, bottom to top; a part imports only the parts before it (tests/test_layering.py):
``errors`` (exception types and exit codes) → ``config`` (frozen, typed settings) → ``runtime``
(run directories, signals, executors, streams) → ``problem`` (graph, reference, metrics) →
``control`` (RBF networks, update laws, controllers, trigger; numpy only) → ``records`` (what the
loop hands to recorders) → ``plant`` (the MuJoCo scene and everything read from or written to it)
→ ``recording`` (MCAP, rerun, live) → ``sim`` (the one loop) → ``figures`` → ``montecarlo`` →
``experiments`` (reproduce, sweep, ablation, tune, report) → ``bench`` → ``api`` (the functions
above) → ``cli`` (the ``etc-mujoco`` command) → ``__main__``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from .api import load_config, run, simulate

__all__ = ["__version__", "load_config", "simulate", "run"]


def __getattr__(name: str) -> Any:
    """``load_config``, ``simulate`` and ``run`` are imported on first use, so that ``import
    etc_mujoco`` (and the CLI's start-up) does not import MuJoCo."""
    if name in ("load_config", "simulate", "run"):
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'etc_mujoco' has no attribute {name!r}")
