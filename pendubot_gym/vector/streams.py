"""Per-env random numbers for a batch: each env's own generator, drawn in blocks, in
the very order a single env draws them one at a time.

A single env (or wrapper) draws one standard normal per step from its generator
and, at a reset, other numbers (a start state, an episode's noise level) from the
same generator. :class:`NormalStreams` keeps one generator per env of the batch,
draws its normals :data:`BLOCK` at a time (one numpy call per env every BLOCK
steps, not one per step) and, before any other draw from that generator
(:meth:`NormalStreams.sync`), puts the generator back where one draw per step
would have left it: the block's start state, advanced by the normals used. So the
batch's numbers are the single envs', bit for bit (a normal drawn alone and within
an array are the same number, numpy's ziggurat consuming the same bits).
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLOCK", "NormalStreams"]

#: Normals drawn per env at a time.
BLOCK = 256


class NormalStreams:
    """``n`` generators (:attr:`rngs`, one per env) giving one standard normal per
    step each.

    Args:
        n: the number of envs.
        block: normals drawn per env at a time.
    """

    def __init__(self, n: int, block: int = BLOCK) -> None:
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._block = np.zeros((n, block))
        self._used = np.full(n, block, dtype=np.int64)  # a full block: draw on first use
        self._start: list[dict | None] = [None] * n
        self._rows = np.arange(n)

    def set(self, i: int, rng: np.random.Generator) -> None:
        """Env ``i`` draws from ``rng`` from now on (a reseed)."""
        self.rngs[i] = rng
        self._start[i] = None
        self._used[i] = self._block.shape[1]

    def sync(self, i: int) -> np.random.Generator:
        """Env ``i``'s generator, where one draw per step would have left it (for a
        draw of another kind from it); its next normals are drawn afresh."""
        rng = self.rngs[i]
        if self._start[i] is not None:
            rng.bit_generator.state = self._start[i]
            used = int(self._used[i])
            if used:
                rng.standard_normal(used)
            self._start[i] = None
            self._used[i] = self._block.shape[1]
        return rng

    def take(self, mask: np.ndarray) -> np.ndarray:
        """The next standard normal of every env in ``mask`` (N,) bool; 0 elsewhere."""
        if not mask.any():
            return np.zeros(mask.shape[0])
        size = self._block.shape[1]
        for i in np.flatnonzero(mask & (self._used >= size)):
            rng = self.rngs[i]
            self._start[i] = rng.bit_generator.state
            self._block[i] = rng.standard_normal(size)
            self._used[i] = 0
        z = np.where(mask, self._block[self._rows, np.minimum(self._used, size - 1)], 0.0)
        self._used[mask] += 1
        return z
