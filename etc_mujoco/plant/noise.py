"""Standard-normal draws for the Wiener increments, one independent stream per replica block.

A run's followers may be split into *blocks* (Monte Carlo replicas of one scenario batched into one
MuJoCo model). Block *r* draws only from its own ``np.random.Generator``, so its noise is the same
whether it runs alone, in a batch of 10 or in a batch of 1000, and whichever worker runs it.
Draws are made in chunks of many physics steps at once (one numpy call per block per chunk, not
per step); the stream consumed is identical to drawing step by step, because a Generator's
``standard_normal((k, n))`` fills row-major from the same bit stream as k calls of size n.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class NormalSource:
    """Per-physics-step N(0, 1) vectors of length ``sum(block_sizes)``.

    Args:
        rngs: one Generator per block.
        block_sizes: followers per block (same length as ``rngs``).
        chunk: physics steps drawn at once.
    """

    def __init__(self, rngs: list[np.random.Generator], block_sizes: list[int], chunk: int = 500) -> None:
        if len(rngs) != len(block_sizes):
            raise ValueError(f"{len(rngs)} generators for {len(block_sizes)} blocks")
        self.rngs = rngs
        self.sizes = list(block_sizes)
        self.n = int(sum(block_sizes))
        self.chunk = int(chunk)
        self._buf = np.empty((0, self.n))
        self._pos = 0

    def _refill(self) -> None:
        """The next chunk, into the same buffer (its pages stay mapped; one block fills it in place)."""
        buf = self._buf if self._buf.shape == (self.chunk, self.n) else np.empty((self.chunk, self.n))
        if len(self.rngs) == 1:
            self.rngs[0].standard_normal(out=buf)  # row-major, the numbers of standard_normal((chunk, n))
        else:
            start = 0
            for rng, size in zip(self.rngs, self.sizes):
                buf[:, start : start + size] = rng.standard_normal((self.chunk, size))
                start += size
        self._buf, self._pos = buf, 0

    def draw(self) -> FloatArray:
        """The next step's vector (a view into the chunk buffer: use it before the next draw)."""
        if self._pos >= self._buf.shape[0]:
            self._refill()
        row = self._buf[self._pos]
        self._pos += 1
        return row

    def draw_block(self, k: int) -> FloatArray:
        """The next ``k`` steps' vectors, ``(k, n)``: the same numbers as ``k`` calls of :meth:`draw`.

        A view into the chunk buffer when the chunk holds them (use it before the next draw),
        else a new array joining the end of this chunk and the start of the next ones (copied
        before each refill: the buffer is reused).
        """
        if self._pos + k <= self._buf.shape[0]:
            block = self._buf[self._pos : self._pos + k]
            self._pos += k
            return block
        out = np.empty((k, self.n))
        got = 0
        while got < k:
            if self._pos >= self._buf.shape[0]:
                self._refill()
            take = min(k - got, self._buf.shape[0] - self._pos)
            out[got : got + take] = self._buf[self._pos : self._pos + take]
            self._pos += take
            got += take
        return out
