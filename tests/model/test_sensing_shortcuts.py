"""Sensing's and the graphs' shortcuts (issue 26) give the very arrays of the general code they replace.

The reference is the code before the shortcuts, written out here: the cone tests, levels, A5 pruning,
weights, edge hashes and boundary cars computed from the candidate pairs the cached ``sense`` used (its
Verlet list), with ``np.maximum.at`` / ``np.minimum.at`` and a full level computation every tick. The
cached ``sense`` keeps the last Y graph and levels when the raw Y edges are the last tick's, confirms
warm-started levels without ``ufunc.at``, and takes each level's extreme x by ``reduceat``; every array
(edges in their order, weights, fingerprints, per-target hash sums, levels, boundary cars) must be
bit-for-bit the reference's, on moving formations whose graphs switch, with pairs that swap which car is
ahead without leaving the Y cone, and with the rows out of level order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sandbox.model.graphs import (
    NodeLayout,
    _edge_hashes,
    laplacian_apply,
    levels_by_hops,
    levels_from_edges,
    make_graph,
    split_weights,
    target_hash_sums,
)
from sandbox.model.sensing import (
    SensingCache,
    SensingParams,
    _boundary_cars,
    _confirms,
    _extreme_per_level,
    sense,
)

_MIX1 = np.uint64(0x9E3779B97F4A7C15)
_MIX2 = np.uint64(0xBF58476D1CE4E5B9)


def _hashes_general(src, tgt, n_nodes):
    key = tgt.astype(np.uint64) * np.uint64(n_nodes) + src.astype(np.uint64)
    h = key * _MIX1
    h ^= h >> np.uint64(31)
    h *= _MIX2
    h ^= h >> np.uint64(29)
    return h


def _graph_general(src, tgt, w, n_nodes):
    src, tgt = np.asarray(src, dtype=np.int64), np.asarray(tgt, dtype=np.int64)
    h = _hashes_general(src, tgt, n_nodes)
    fp = (int(h.shape[0]), int(h.sum(dtype=np.uint64)), int(np.bitwise_xor.reduce(h)) if h.size else 0)
    tsum = np.bincount(tgt, weights=(h >> np.uint64(24)).astype(np.float64), minlength=n_nodes)
    return src, tgt, np.asarray(w, dtype=np.float64), fp, tsum


def _weights_general(tgt, total_w, n, dist, mode):
    if tgt.size == 0:
        return np.zeros(0)
    raw = 1.0 / np.maximum(dist, 1e-9) if mode == "inverse_distance" and dist is not None else np.ones(tgt.shape[0])
    norm = np.bincount(tgt, weights=raw, minlength=n)
    return total_w * raw / norm[tgt]


def _extreme_general(x, levels, n_levels, ufunc):
    best = np.full(n_levels + 1, np.inf if ufunc is np.minimum else -np.inf)
    ufunc.at(best, levels, x)
    hit = np.flatnonzero(x == best[levels])
    out = np.zeros(n_levels + 1, dtype=np.int64)
    out[levels[hit]] = hit
    return out[1:]


def _ahead_behind(a, b, dy):
    flip = dy < 0
    return np.where(flip, a, b), np.where(flip, b, a)


def _sense_general(x, y, left_x, right_x, layout, p, a, b):
    """``sense`` before the shortcuts, on the candidate pairs ``a``, ``b``, with no cache."""
    n = x.shape[0]
    dy, dx = y[b] - y[a], x[b] - x[a]
    ady = np.abs(dy)
    d2 = dx * dx
    d2 += dy * dy
    cos_y = math.cos(math.radians(p.y_cone_deg) / 2)
    in_y = (ady * ady >= d2 * ((cos_y * cos_y) * (1 - 1e-12))) & (d2 <= p.y_range_m ** 2) & (ady > 0)
    iy = np.flatnonzero(in_y)
    ys, yt = _ahead_behind(a[iy], b[iy], dy[iy])
    roots_mask = np.bincount(yt, minlength=n) == 0
    flat = p.level_rule == "none"
    full = levels_by_hops if p.level_rule == "hops" else levels_from_edges
    levels = np.ones(n, dtype=np.int64) if flat else full(ys, yt, np.flatnonzero(roots_mask), n)
    keep = np.ones(ys.shape[0], dtype=bool) if flat else levels[ys] == levels[yt] - 1
    roots = np.flatnonzero(roots_mask)
    y_src = np.concatenate((ys[keep], np.full(roots.shape[0], layout.leader, dtype=np.int64)))
    y_tgt = np.concatenate((yt[keep], roots))
    y_dist = None if p.split == "equal" else np.concatenate((np.sqrt(d2[iy][keep]), np.ones(roots.shape[0])))
    gy = _graph_general(y_src, y_tgt, _weights_general(y_tgt, p.W, n, y_dist, p.split), layout.size)
    n_levels = int(levels.max()) if n else 0
    leftmost = _extreme_general(x, levels, n_levels, np.minimum)
    rightmost = _extreme_general(x, levels, n_levels, np.maximum)
    cos_x = math.cos(math.radians(p.x_cone_deg) / 2)
    near = np.flatnonzero(d2 <= p.x_range_m ** 2)
    n_hi, n_lo = _ahead_behind(a[near], b[near], dy[near])
    n_ady, n_d2 = ady[near], d2[near]
    ahead = (n_ady > p.level_tol_m) & (n_ady * n_ady >= n_d2 * (cos_x * cos_x) * (1 - 1e-12))
    src, tgt, dist = n_hi[ahead], n_lo[ahead], n_d2[ahead]
    if p.x_cone_deg >= 180.0:
        beside = near[(n_ady <= p.level_tol_m)]
        pa, pb, pdx, beside_d2 = a[beside], b[beside], dx[beside], d2[beside]
        nz = pdx != 0
        pa, pb, pdx, beside_d2 = pa[nz], pb[nz], pdx[nz], beside_d2[nz]
        left_car, right_car = np.where(pdx > 0, pa, pb), np.where(pdx > 0, pb, pa)
        if p.boundary == "both":
            mid = 0.5 * (left_x + right_x)
            to_right, to_left = x[right_car] <= mid[right_car], x[left_car] > mid[left_car]
            src = np.concatenate((src, left_car[to_right], right_car[to_left]))
            tgt = np.concatenate((tgt, right_car[to_right], left_car[to_left]))
            dist = np.concatenate((dist, beside_d2[to_right], beside_d2[to_left]))
        else:
            src, tgt = np.concatenate((src, left_car)), np.concatenate((tgt, right_car))
            dist = np.concatenate((dist, beside_d2))
    lv_gap = levels[tgt] - levels[src]
    ok = (lv_gap == 0) | (lv_gap == 1)
    src_parts, tgt_parts = [src[ok]], [tgt[ok]]
    dist_parts = [np.sqrt(dist[ok])] if p.split != "equal" else []
    cars = np.arange(n)
    for side, gap in (("left", x - left_x), ("right", right_x - x)):
        if p.boundary == "both" or (p.boundary == "left" and side == "left"):
            sees = gap <= p.x_range_m
            node = layout.boundary_left if side == "left" else layout.boundary_right
            src_parts.append(node(levels[sees]))
            tgt_parts.append(cars[sees])
            if dist_parts:
                dist_parts.append(np.maximum(gap[sees], 1e-9))
    x_src = np.concatenate(src_parts).astype(np.int64)
    x_tgt = np.concatenate(tgt_parts).astype(np.int64)
    x_dist = np.concatenate(dist_parts) if dist_parts else None
    gx = _graph_general(x_src, x_tgt, _weights_general(x_tgt, p.W, n, x_dist, p.split), layout.size)
    return gy, gx, levels, n_levels, leftmost, rightmost


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _assert_graph(g, want):
    src, tgt, w, fp, tsum = want
    assert _identical(g.src, src) and _identical(g.tgt, tgt) and _identical(g.w, w)
    assert g.fp == fp and _identical(g.tsum, tsum)


def _formation(levels, per_level, rng, gap=10.0, lateral=4.0, jitter=0.3):
    lv = np.repeat(np.arange(levels), per_level)
    col = np.tile(np.arange(1, per_level + 1), levels)
    x = lateral * col + rng.uniform(-jitter, jitter, lv.size)
    y = gap * (levels - lv) + rng.uniform(-jitter, jitter, lv.size)
    return x, y, lateral * (per_level + 1)


@pytest.mark.parametrize("case", [
    dict(),
    dict(boundary="both"),
    dict(split="inverse_distance"),
    dict(level_rule="hops", x_cone_deg=150.0),
    dict(level_rule="none", boundary="both", split="inverse_distance"),
    dict(y_range_m=22.0, level_tol_m=0.0),
])
def test_cached_sense_equals_the_general_code(case):
    rng = np.random.default_rng(7)
    x, y, width = _formation(7, 6, rng)
    n = x.size
    if case.get("boundary") == "both":  # rows out of level order (a formation's ids need not be)
        perm = rng.permutation(n)
        x, y = x[perm], y[perm]
    p = SensingParams(**{**dict(y_cone_deg=120.0, y_range_m=15.0, x_cone_deg=180.0, x_range_m=9.0,
                                level_tol_m=1.0, W=2.0), **case})
    layout = NodeLayout(n)
    left, right = np.zeros(n), np.full(n, width)
    cache = SensingCache()
    swapped = 0
    for tick in range(160):
        phase = tick % 40
        if phase < 15:  # at rest relative to each other: the full reuse, or the Y graph kept
            y = y + 0.5
        elif phase < 30:  # jitter: the X graph switches, the Y one now and then
            x = x + rng.normal(0, 0.15, n)
            y = y + 0.5 + rng.normal(0, 0.15, n)
        elif phase == 30:  # a car pulled right behind another (a query: it jumped) ...
            i, j = rng.choice(n, 2, replace=False)
            x[j], y[j] = x[i], y[i] - 0.3
        elif phase == 31:  # ... then 0.6 m ahead of it: the same pair list and cone hits, the car ahead reversed
            y[j] += 0.6
            swapped += 1
        got = sense(x, y, left, right, layout, p, cache)
        gy, gx, levels, n_levels, lm, rm = _sense_general(x, y, left, right, layout, p, cache.verlet.a, cache.verlet.b)
        _assert_graph(got.y, gy)
        _assert_graph(got.x, gx)
        assert np.array_equal(got.levels, levels) and got.n_levels == n_levels
        assert _identical(got.leftmost, lm) and _identical(got.rightmost, rm)
    assert swapped >= 3
    if p.split == "equal":
        assert cache.y_reuses > 20  # the shortcut was taken (and the full path, on the switching ticks)


def test_boundary_cars_equal_ufunc_at():
    rng = np.random.default_rng(3)
    for trial in range(300):
        n = int(rng.integers(1, 60))
        top = int(rng.integers(1, 8))
        levels = rng.integers(0 if trial % 5 == 0 else 1, top + 1, n)
        if trial % 2:
            levels = np.sort(levels)  # in level order: no sort
        x = rng.choice([0.0, 1.0, 2.5, -1.0], n) if trial % 3 == 0 else rng.normal(0, 5, n)  # ties
        if trial % 7 == 0:
            x[int(rng.integers(0, n))] = np.nan
        n_levels = int(levels.max())
        lm, rm = _boundary_cars(x, levels, n_levels)
        with np.errstate(invalid="ignore"):  # (NaN)
            assert _identical(lm, _extreme_general(x, levels, n_levels, np.minimum))
            assert _identical(rm, _extreme_general(x, levels, n_levels, np.maximum))
            assert _identical(lm, _extreme_per_level(x, levels, n_levels, np.minimum))
    lm, rm = _boundary_cars(np.zeros(0), np.zeros(0, dtype=np.int64), 0)
    assert lm.shape == rm.shape == (0,)


def test_level_confirmation_equals_one_relaxation():
    rng = np.random.default_rng(5)
    confirmed = 0
    for trial in range(400):
        n = int(rng.integers(2, 30))
        m = int(rng.integers(1, 3 * n))
        ys, yt = rng.integers(0, n, m), rng.integers(0, n, m)
        ok = ys < yt  # edges point backwards: acyclic
        ys, yt = ys[ok], yt[ok]
        if ys.size == 0:
            continue
        roots_mask = np.bincount(yt, minlength=n) == 0
        if trial % 4 == 3:  # roots given otherwise: a root with in-edges, a non-root without
            roots_mask = rng.random(n) < 0.3
        level = levels_from_edges(ys, yt, np.flatnonzero(roots_mask), n)
        if trial % 2:  # a perturbed warm start
            level = level.copy()
            k = int(rng.integers(0, n))
            level[k] = max(0, level[k] + int(rng.choice([-1, 1, 2])))
        cand = np.zeros(n, dtype=np.int64)
        np.maximum.at(cand, yt, level[ys] + 1)
        cand[roots_mask] = 1
        want = bool(np.array_equal(cand, level))
        assert _confirms(level, ys, yt, roots_mask) is want
        confirmed += want
    assert 50 < confirmed < 350  # both answers were given


def test_graph_arithmetic_equals_the_general_formulas():
    rng = np.random.default_rng(9)
    for trial in range(100):
        n = int(rng.integers(1, 50))
        size = 3 * n + 1
        m = int(rng.integers(0, 4 * n))
        src, tgt = rng.integers(0, size, m), rng.integers(0, n, m)
        assert _identical(_edge_hashes(src, tgt, size), _hashes_general(src, tgt, size))
        assert _identical(_edge_hashes(src.astype(np.int32), tgt, size), _hashes_general(src, tgt, size))
        assert _identical(target_hash_sums(src, tgt, size), _graph_general(src, tgt, np.zeros(m), size)[4])
        for mode, dist in (("equal", None), ("inverse_distance", rng.uniform(0.0, 9.0, m))):
            w = split_weights(tgt, 2.0 if trial % 2 else 0.7, n, dist, mode)
            assert _identical(w, _weights_general(tgt, 2.0 if trial % 2 else 0.7, n, dist, mode))
        g = make_graph(src, tgt, split_weights(tgt, 1.3, n), size, canonical=False, equal_split=True)
        _assert_graph(g, _graph_general(src, tgt, split_weights(tgt, 1.3, n), size))
        for values in (rng.normal(0, 10, size), rng.normal(0, 10, size).astype(np.float32), rng.integers(-9, 9, size)):
            want = np.bincount(g.tgt, weights=g.w * (values[g.tgt] - values[g.src]), minlength=n)
            assert _identical(laplacian_apply(g, values, n), want)
