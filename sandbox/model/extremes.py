"""The extremes of this tick's snapshot, computed once and shared (issue 26).

The snapshot's fault test (:func:`sandbox.run.tick._check_finite`) takes the smallest and largest of the
cars' x, y, vx and vy; the contact guard (tunnelling, the walled stretch), the near-miss monitor (the
velocity deviations' bound) and the recorder (the speed series) ask for the same ones. Pure numpy (a
per-tick memo, as :data:`sandbox.model.verlet.tick_memo`). :func:`remember` keeps them for the snapshot's arrays
(which nothing writes) until the next snapshot; :func:`extremes` gives ``(min, max)`` of a remembered
array, or computes them afresh for any other array: the very values either way (a reduction's result
does not depend on who asks).
"""

from __future__ import annotations

import numpy as np

__all__ = ["extremes", "remember"]

_MEMO: list = []
"""``[(array, lo, hi), ...]`` of this tick's snapshot."""


_MIN, _MAX = np.minimum.reduce, np.maximum.reduce  # (a.min() and a.max() of a 1-D array, without their wrappers)


def remember(*arrays: np.ndarray, block: np.ndarray | None = None) -> list[tuple[float, float]]:
    """``(min, max)`` of each 1-D array (as floats), remembered for :func:`extremes` until the next call.
    ``block``: the C-contiguous 2-D array whose rows are ``arrays`` in order (the batch read's
    :meth:`sandbox.engine.world.World.block_of`), reduced along its rows in two calls: each row's min and max
    by the same reduction of the same values as the row alone (NaN and signed zeros included: tested)."""
    if block is not None and block.shape[1] and block.shape[0] == len(arrays):
        out = list(zip(_MIN(block, axis=1).tolist(), _MAX(block, axis=1).tolist()))
    else:
        out = [(float(_MIN(a)), float(_MAX(a))) if a.size else (np.inf, -np.inf) for a in arrays]
    _MEMO[:] = [(a, lo, hi) for a, (lo, hi) in zip(arrays, out)]
    return out


def extremes(a: np.ndarray) -> tuple[float, float]:
    """``(float(a.min()), float(a.max()))``, remembered when ``a`` is one of this tick's snapshot arrays."""
    for b, lo, hi in _MEMO:
        if b is a:
            return lo, hi
    return float(a.min()), float(a.max())
