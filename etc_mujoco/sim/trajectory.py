"""What a run produced: the :class:`Trajectory` (every control period's arrays) and the
:class:`RunResult` (trajectory, summary, status) that :func:`~etc_mujoco.sim.simulate` and
:func:`~etc_mujoco.sim.run` return."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..config import RunConfig
from ..control.base import ControlOutput, Observation

FloatArray = npt.NDArray[np.float64]


@dataclass
class Trajectory:
    """Every control period of a run; row k is time ``t[k]``. Shapes: ``(K,)`` or ``(K, N)``.

    ``z`` is ``(K, N, n)``; ``weights`` and ``disturbance`` map names to ``(K, N)`` arrays.
    Only the first ``length`` rows are filled when a run stopped early.
    """

    t: FloatArray
    y: FloatArray
    y_dot: FloatArray
    y_r: FloatArray
    y_r_dot: FloatArray
    u: FloatArray
    torque: FloatArray
    applied: FloatArray
    u_star: FloatArray
    kappa: FloatArray
    u_f: FloatArray
    z: FloatArray
    triggered: npt.NDArray[np.bool_]
    mode: npt.NDArray[np.int8]
    saturated: npt.NDArray[np.bool_]
    weights: dict[str, FloatArray]
    disturbance: dict[str, FloatArray]
    length: int = 0
    #: ``(n_weights, K, N)``: ``weights[name]`` are its rows (each a C-contiguous ``(K, N)`` array)
    weight_rows: FloatArray | None = field(default=None, repr=False)

    @classmethod
    def empty(cls, k: int, n: int, order: int, weight_names: tuple[str, ...]) -> "Trajectory":
        z = lambda: np.zeros((k, n))  # noqa: E731
        rows = np.zeros((len(weight_names), k, n))
        return cls(
            t=np.zeros(k),
            y=z(),
            y_dot=z(),
            y_r=np.zeros(k),
            y_r_dot=np.zeros(k),
            u=z(),
            torque=z(),
            applied=z(),
            u_star=z(),
            kappa=z(),
            u_f=z(),
            z=np.zeros((k, n, order)),
            triggered=np.zeros((k, n), bool),
            mode=np.zeros((k, n), np.int8),
            saturated=np.zeros((k, n), bool),
            weights=dict(zip(weight_names, rows)),
            disturbance={d: z() for d in ("deterministic", "fault", "noise")},
            weight_rows=rows,
        )

    def store(
        self,
        k: int,
        obs: Observation,
        out: ControlOutput,
        dist: dict[str, FloatArray],
        saturated: npt.NDArray[np.bool_] | None,
    ) -> None:
        """Fill row ``k`` (``saturated=None``: left for the caller to fill in bulk)."""
        self.t[k] = obs.t
        self.y[k], self.y_dot[k] = obs.y, obs.y_dot
        self.y_r[k], self.y_r_dot[k] = obs.y_r, obs.y_r_dot
        self.u[k], self.torque[k], self.applied[k] = out.u, out.torque, dist["applied"]
        self.u_star[k], self.kappa[k], self.u_f[k] = out.u_star, out.kappa, out.u_f
        self.z[k] = out.z
        self.triggered[k], self.mode[k] = out.triggered, out.mode
        if saturated is not None:
            self.saturated[k] = saturated
        block, rows = out.weight_block, self.weight_rows
        m = 0 if block is None or rows is None else len(block)  # the first m weights in one assignment
        if m:
            rows[:m, k] = block  # type: ignore[index]
        if m < len(self.weights):
            for name in list(self.weights)[m:]:
                self.weights[name][k] = out.weights[name]
        for name, arr in self.disturbance.items():
            arr[k] = dist[name]
        self.length = k + 1

    def trimmed(self) -> "Trajectory":
        """A view holding only the filled rows."""
        k = self.length
        cut = lambda a: a[:k]  # noqa: E731
        return Trajectory(
            **{
                name: (
                    cut(v)
                    if isinstance(v, np.ndarray)
                    # type: ignore[arg-type]
                    else {kk: cut(vv) for kk, vv in v.items()}
                    if isinstance(v, dict)
                    else v
                )
                for name, v in self.__dict__.items()
                if name != "weight_rows"  # its rows are the weights (cut above); not stored into again
            }
        )

    def error(self, kind: str = "y") -> FloatArray:
        """Tracking error e_i: ``"y"`` → y_i − y_r; ``"z1"`` → z_{i,1} (docs/paper-map.md#error-metric)."""
        return self.y - self.y_r[:, None] if kind == "y" else self.z[:, :, 0]


@dataclass
class RunResult:
    """What a run produced: status ``"ok"``, ``"diverged"`` or ``"interrupted"``."""

    config: RunConfig
    trajectory: Trajectory
    summary: dict
    status: str = "ok"
    run_dir: Path | None = None
    error: str = ""


__all__ = ["Trajectory", "RunResult", "FloatArray"]
