"""``levels_from_edges`` (A4's longest chain, Kahn's rounds) against a plain Python Kahn's algorithm: formations of
hundreds of levels (the round loop's case), duplicated edges, cycles (their cars and every car behind them: 0),
isolated cars, no edges."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from sandbox.model.graphs import levels_from_edges


def _kahn(src, tgt, n) -> list[int]:
    outs = [[] for _ in range(n)]
    indeg = [0] * n
    for s, t in zip(src.tolist(), tgt.tolist()):
        outs[s].append(t)
        indeg[t] += 1
    level = [0] * n
    queue = deque(i for i in range(n) if indeg[i] == 0)
    for i in queue:
        level[i] = 1
    while queue:
        j = queue.popleft()
        for i in outs[j]:
            indeg[i] -= 1
            level[i] = max(level[i], level[j] + 1)
            if indeg[i] == 0:
                queue.append(i)
    done = [d == 0 for d in indeg]
    return [lv if ok else 0 for lv, ok in zip(level, done)]


def _formation(rng, levels: int, per: int, skip: float):
    src, tgt = [], []
    for lv in range(1, levels):
        for j in range(per):
            v = lv * per + j
            for dj in (-1, 0, 1):
                if 0 <= j + dj < per and rng.random() < 0.8:
                    src.append((lv - 1) * per + j + dj)
                    tgt.append(v)
            if lv >= 2 and rng.random() < skip:  # a car that sees two rows ahead
                src.append((lv - 2) * per + int(rng.integers(per)))
                tgt.append(v)
    order = rng.permutation(len(src))
    return np.array(src, dtype=np.int64)[order], np.array(tgt, dtype=np.int64)[order], levels * per


@pytest.mark.parametrize("seed", range(6))
def test_formations_of_many_levels(seed):
    rng = np.random.default_rng(seed)
    s, t, n = _formation(rng, int(rng.integers(2, 300)), int(rng.integers(1, 12)), 0.2)
    roots = np.zeros(0, dtype=np.int64)
    assert levels_from_edges(s, t, roots, n).tolist() == _kahn(s, t, n)


@pytest.mark.parametrize("seed", range(6))
def test_cycles_duplicates_and_isolated_cars(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 80))
    m = int(rng.integers(0, 3 * n))
    s = rng.integers(0, n, m).astype(np.int64)
    t = rng.integers(0, n, m).astype(np.int64)
    if seed % 2:  # mostly acyclic: edges forward, a few back
        s, t = np.minimum(s, t), np.maximum(s, t)
        keep = s != t
        s, t = s[keep], t[keep]
        back = rng.random(s.size) < 0.02
        s[back], t[back] = t[back], s[back].copy()
    s = np.concatenate((s, s[: s.size // 4]))  # duplicated edges
    t = np.concatenate((t, t[: t.size // 4]))
    assert levels_from_edges(s, t, np.zeros(0, dtype=np.int64), n).tolist() == _kahn(s, t, n)


def test_no_edges():
    assert levels_from_edges(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                             np.zeros(0, dtype=np.int64), 4).tolist() == [1, 1, 1, 1]
