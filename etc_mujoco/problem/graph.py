"""Communication graph: adjacency 𝒜, pinning ℬ, Laplacian ℒ and the checks the paper assumes.

Conventions (paper Sec. II): ``a_ij = 1`` means follower *i* receives information from follower
*j* (row = receiver); ``b_i > 0`` means the leader talks to follower *i*;
ℒ = 𝒟 − 𝒜 with 𝒟 = diag(Σ_j a_ij) (in-degrees); η_i = Σ_j a_ij + b_i.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

FloatArray = npt.NDArray[np.float64]

#: The paper's graph (Sec. IV): followers 2 and 3 listen to follower 1, the leader pins 1.
PAPER_ADJACENCY = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
PAPER_PINNING = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class Graph:
    """A validated leader–follower graph.

    Attributes:
        adjacency: 𝒜, shape ``(N, N)``, zero diagonal, non-negative.
        pinning: diagonal of ℬ, shape ``(N,)``, non-negative.
    """

    adjacency: FloatArray
    pinning: FloatArray

    def __post_init__(self) -> None:
        validate(self.adjacency, self.pinning)

    @property
    def n(self) -> int:
        return int(self.pinning.shape[0])

    @property
    def laplacian(self) -> FloatArray:
        """ℒ = 𝒟 − 𝒜, 𝒟 = diag(Σ_j a_ij)."""
        return np.diag(self.adjacency.sum(axis=1)) - self.adjacency

    @property
    def eta(self) -> FloatArray:
        """η_i = Σ_j a_ij + b_i (eq. 3), shape ``(N,)``."""
        return np.asarray(self.adjacency, float).sum(axis=1) + np.asarray(self.pinning, float)


def validate(adjacency: npt.ArrayLike, pinning: npt.ArrayLike) -> None:
    """Raise :class:`ConfigError` unless (𝒜, b) is a usable leader–follower graph.

    Checks: 𝒜 square, finite, non-negative, no self-loops; b of length N, finite, non-negative;
    every follower reachable from the leader along received-information edges (so ℒ + ℬ is
    non-singular and every η_i > 0).
    """
    a = np.asarray(adjacency, dtype=float)
    b = np.asarray(pinning, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ConfigError(f"graph adjacency must be square, got shape {a.shape}")
    n = a.shape[0]
    if n == 0:
        raise ConfigError("graph adjacency is empty")
    # one max and one min over 𝒜 answer finiteness (NaN/±inf reach them), range and sign: two
    # passes over the N² entries instead of five, and no N² temporary
    a_max, a_min = float(a.max()), float(a.min())
    if not (np.isfinite(a_max) and np.isfinite(a_min)):
        raise ConfigError("graph adjacency has a non-finite entry")
    from ..config import MAX_ABS_VALUE

    b_big = max(b.max(), -b.min()) if b.size and np.all(np.isfinite(b)) else 0.0  # max |b|
    for name, arr, big in (("adjacency", a, max(a_max, -a_min)), ("pinning", b, b_big)):
        if big > MAX_ABS_VALUE:
            at = np.unravel_index(int(np.argmax(np.abs(arr))), arr.shape)
            raise ConfigError(
                f"graph {name}{''.join(f'[{int(k)}]' for k in at)} = {arr[at]!r} is out of range: "
                f"graph weights must lie within ±{MAX_ABS_VALUE:.0e} (larger ones overflow the "
                "controller's squares)"
            )
    if a_min < 0:
        i, j = np.argwhere(a < 0)[0]
        raise ConfigError(f"graph adjacency[{i}][{j}] must be >= 0, got {a[i, j]!r}")
    if np.any(np.diag(a) != 0):
        i = int(np.flatnonzero(np.diag(a))[0])
        raise ConfigError(f"graph adjacency has a self-loop at follower {i + 1} (a_{i + 1}{i + 1} = {a[i, i]!r})")
    if b.ndim != 1 or b.shape[0] != n:
        raise ConfigError(f"graph pinning must have {n} entries (one per follower), got shape {b.shape}")
    if not np.all(np.isfinite(b)) or np.any(b < 0):
        raise ConfigError(f"graph pinning entries must be finite and >= 0, got {b.tolist()!r}")
    unreached = unreachable(a, b)
    if unreached:
        names = ", ".join(str(i + 1) for i in unreached)
        raise ConfigError(
            f"followers {names} cannot be reached from the leader in the graph "
            "(no path of received information from a pinned follower)"
        )


def unreachable(adjacency: FloatArray, pinning: FloatArray) -> list[int]:
    """0-based followers with no information path from the leader (breadth-first search).

    A sparse graph (at most 8 edges per follower) is searched over its edge list, O(N + E) after
    one pass over 𝒜; a dense one column by column (each column one vectorised test).
    """
    n = adjacency.shape[0]
    edges = adjacency > 0
    if np.count_nonzero(edges) <= 8 * n:
        hears, told = np.nonzero(edges)  # edge e: follower hears[e] hears follower told[e]
        by_teller = np.argsort(told, kind="stable")
        listeners = hears[by_teller].tolist()
        starts = np.searchsorted(told[by_teller], np.arange(n + 1)).tolist()
        heard_by = lambda j: listeners[starts[j] : starts[j + 1]]  # noqa: E731
    else:
        heard_by = lambda j: np.flatnonzero(adjacency[:, j] > 0).tolist()  # noqa: E731
    reached = set(np.flatnonzero(pinning > 0).tolist())
    frontier = list(reached)
    while frontier:
        j = frontier.pop()
        for i in heard_by(j):  # i hears j
            if i not in reached:
                reached.add(i)
                frontier.append(i)
    return sorted(set(range(n)) - reached)


def _pin(n: int, pinned: tuple[int, ...]) -> FloatArray:
    b = np.zeros(n)
    for k in pinned:
        if not 1 <= k <= n:
            raise ConfigError(f"graph.pinned names follower {k}, but there are {n} followers")
        b[k - 1] = 1.0
    return b


def chain(n: int) -> FloatArray:
    """Follower i hears i − 1 (1 → 2 → … → N)."""
    a = np.zeros((n, n))
    for i in range(1, n):
        a[i, i - 1] = 1.0
    return a


def star(n: int) -> FloatArray:
    """Every follower hears follower 1 (the paper's graph for N = 3)."""
    a = np.zeros((n, n))
    a[1:, 0] = 1.0
    return a


def ring(n: int) -> FloatArray:
    """Follower i hears i − 1 cyclically (1 hears N)."""
    a = chain(n)
    if n > 1:
        a[0, n - 1] = 1.0
    return a


def random_tree(n: int, rng: np.random.Generator) -> FloatArray:
    """A random spanning tree rooted at follower 1: each i ≥ 2 hears one earlier follower."""
    a = np.zeros((n, n))
    for i in range(1, n):
        a[i, int(rng.integers(0, i))] = 1.0
    return a


def load_file(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Adjacency and pinning from a TOML file with keys ``adjacency`` (list of rows) and ``pinning``."""
    from ..config import coerce, read_toml

    p = Path(path)
    data = read_toml(p, "graph file")  # missing, directory, not TOML, not UTF-8: one-line ConfigError
    missing = [k for k in ("adjacency", "pinning") if k not in data]
    if missing:
        raise ConfigError(f"graph file {p} lacks key {missing[0]!r}")
    unknown = sorted(set(data) - {"adjacency", "pinning"})
    if unknown:
        raise ConfigError(f"graph file {p}: unknown key {unknown[0]!r} (known: adjacency, pinning)")
    # the config loader's own checks: numbers only (no booleans, no strings), finite, within range
    rows = coerce(f"graph file {p}: adjacency", tuple[tuple[float, ...], ...], data["adjacency"])
    pinning = coerce(f"graph file {p}: pinning", tuple[float, ...], data["pinning"])
    try:
        return np.asarray(rows, dtype=float), np.asarray(pinning, dtype=float)
    except (ValueError, TypeError) as exc:  # ragged rows
        raise ConfigError(f"graph file {p}: adjacency must be a list of equal-length rows: {exc}") from None


def build(
    kind: str,
    n: int,
    *,
    adjacency: tuple = (),
    pinning: tuple = (),
    file: str = "",
    pinned: tuple[int, ...] = (1,),
    rng: np.random.Generator | None = None,
) -> Graph:
    """The graph of ``kind`` for ``n`` followers (see :class:`~etc_mujoco.config.GraphConfig`)."""
    if kind == "paper":
        if n != 3:
            raise ConfigError(
                f"graph.kind = 'paper' is the paper's 3-follower graph; got {n} followers "
                "(use star, chain, ring, tree, custom or file)"
            )
        return Graph(PAPER_ADJACENCY.copy(), PAPER_PINNING.copy())
    if kind in ("custom", "file"):
        if kind == "file":
            if not file:
                raise ConfigError("graph.kind = 'file' needs graph.file")
            a, b = load_file(file)
        else:
            try:
                a = np.asarray(adjacency, dtype=float)
                b = np.asarray(pinning, dtype=float)
            except ValueError as exc:
                raise ConfigError(f"graph.adjacency must be a list of equal-length rows: {exc}") from None
        if a.ndim == 2 and a.shape[0] != n:
            raise ConfigError(f"graph adjacency is {a.shape[0]}x{a.shape[1]} but scene.n_followers = {n}")
        return Graph(a, b)
    makers = {"chain": chain, "star": star, "ring": ring}
    if kind in makers:
        return Graph(makers[kind](n), _pin(n, pinned))
    if kind == "tree":
        return Graph(random_tree(n, rng if rng is not None else np.random.default_rng(0)), _pin(n, pinned))
    raise ConfigError(f"unknown graph.kind {kind!r}")
