"""Kept for callers written before the executor seam: see :mod:`etc_mujoco.executor`."""

from __future__ import annotations

from .executor import default_workers, pool_map

__all__ = ["default_workers", "pool_map"]
