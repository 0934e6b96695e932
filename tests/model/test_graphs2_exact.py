"""Issue 26, fifth round: the sensing and graph shortcuts give the very arrays of the general code.

Each shortcut is checked against the code it replaces, written out here as it was (``ufunc.at`` for the
per-car minima and the level extremes), on varied inputs: ties, NaN, levels with one car or none, rows in
and out of level order, no pairs at all.
"""

from __future__ import annotations

import numpy as np

from sandbox.model.sensing import (
    _boundary_cars,
    _level_ends,
    _level_runs,
)


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _extreme_general(x, levels, n_levels, ufunc):
    """Each level's car of smallest (largest) x, ties to the highest index: the code before the shortcuts."""
    best = np.full(n_levels + 1, np.inf if ufunc is np.minimum else -np.inf)
    ufunc.at(best, levels, x)
    hit = np.flatnonzero(x == best[levels])
    out = np.zeros(n_levels + 1, dtype=np.int64)
    out[levels[hit]] = hit
    return out[1:]


def test_boundary_cars_of_rows_in_level_order_equal_the_general_code():
    rng = np.random.default_rng(13)
    fast = 0
    for trial in range(400):
        n = int(rng.integers(1, 60))
        top = int(rng.integers(1, 9))
        levels = np.sort(rng.integers(0 if trial % 5 == 0 else 1, top + 1, n))
        if trial % 2:  # a formation: x increasing along each level
            x = np.empty(n)
            for lv in np.unique(levels):
                at = np.flatnonzero(levels == lv)
                x[at] = np.sort(rng.normal(0, 5, at.size))
        else:
            x = rng.choice([0.0, 1.0, 2.5, -1.0], n) if trial % 4 == 0 else rng.normal(0, 5, n)
        if trial % 7 == 0:
            x[int(rng.integers(0, n))] = np.nan
        if trial % 11 == 0:
            x[int(rng.integers(0, n))] = np.inf * rng.choice([-1, 1])
        n_levels = int(levels.max())
        runs = _level_ends(levels, n_levels, _level_runs(levels))
        with np.errstate(invalid="ignore"):
            lm, rm = _boundary_cars(x, levels, n_levels, runs)
            assert _identical(np.ascontiguousarray(lm), _extreme_general(x, levels, n_levels, np.minimum))
            assert _identical(np.ascontiguousarray(rm), _extreme_general(x, levels, n_levels, np.maximum))
        fast += lm is runs[4][0]
    assert 100 < fast < 350  # both paths were taken


def test_boundary_cars_out_of_level_order_keep_the_general_path():
    rng = np.random.default_rng(17)
    for trial in range(100):
        n = int(rng.integers(2, 40))
        levels = rng.integers(1, 5, n)
        x = rng.normal(0, 5, n)
        n_levels = int(levels.max())
        runs = _level_ends(levels, n_levels, _level_runs(levels))
        lm, rm = _boundary_cars(x, levels, n_levels, runs)
        assert _identical(lm, _extreme_general(x, levels, n_levels, np.minimum))
        assert _identical(rm, _extreme_general(x, levels, n_levels, np.maximum))
