"""Issue 26, fifth round: the sensing and graph shortcuts give the very arrays of the general code.

Each shortcut is checked against the code it replaces, written out here as it was (``ufunc.at`` for the
per-car minima and the level extremes), on varied inputs: ties, NaN, levels with one car or none, rows in
and out of level order, no pairs at all.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import sandbox.model.sensing as sensing_mod
from sandbox.model import pair_delta
from sandbox.model.graphs import (
    NodeLayout,
    edited_graph,
    levels_by_hops,
    levels_from_edges,
    make_graph,
    split_weights,
)
from sandbox.model.sensing import (
    SensingCache,
    SensingParams,
    _boundary_cars,
    _level_ends,
    _level_runs,
    sense,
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


_MIX1 = np.uint64(0x9E3779B97F4A7C15)
_MIX2 = np.uint64(0xBF58476D1CE4E5B9)


def _graph_general(src, tgt, total_w, n, n_nodes):
    """A graph's arrays as the code before the shortcuts built them (equal split)."""
    src, tgt = np.asarray(src, dtype=np.int64), np.asarray(tgt, dtype=np.int64)
    key = tgt.astype(np.uint64) * np.uint64(n_nodes) + src.astype(np.uint64)
    h = key * _MIX1
    h ^= h >> np.uint64(31)
    h *= _MIX2
    h ^= h >> np.uint64(29)
    fp = (int(h.shape[0]), int(h.sum(dtype=np.uint64)), int(np.bitwise_xor.reduce(h)) if h.size else 0)
    tsum = np.bincount(tgt, weights=(h >> np.uint64(24)).astype(np.float64), minlength=n_nodes)
    w = np.zeros(0) if tgt.size == 0 else total_w / np.bincount(tgt, minlength=n)[tgt].astype(np.float64)
    return src, tgt, w, fp, tsum


def _sense_general(x, y, left_x, right_x, layout, p, a, b):
    """``sense`` before the shortcuts (equal split, one boundary side), on the candidate pairs ``a``, ``b``."""
    n = x.size
    dy, dx = y[b] - y[a], x[b] - x[a]
    ady = np.abs(dy)
    d2 = dx * dx + dy * dy
    cos_y = math.cos(math.radians(p.y_cone_deg) / 2)
    in_y = (ady * ady >= d2 * ((cos_y * cos_y) * (1 - 1e-12))) & (d2 <= p.y_range_m ** 2) & (ady > 0)
    iy = np.flatnonzero(in_y)
    flip = dy[iy] < 0
    ys, yt = np.where(flip, a[iy], b[iy]), np.where(flip, b[iy], a[iy])
    roots_mask = np.bincount(yt, minlength=n) == 0
    full = levels_by_hops if p.level_rule == "hops" else levels_from_edges
    levels = full(ys, yt, np.flatnonzero(roots_mask), n)
    keep = levels[ys] == levels[yt] - 1
    roots = np.flatnonzero(roots_mask)
    gy = _graph_general(np.concatenate((ys[keep], np.full(roots.size, layout.leader))),
                        np.concatenate((yt[keep], roots)), p.W, n, layout.size)
    n_levels = int(levels.max())
    cos_x = math.cos(math.radians(p.x_cone_deg) / 2)
    near = np.flatnonzero(d2 <= p.x_range_m ** 2)
    f = dy[near] < 0
    n_hi, n_lo = np.where(f, a[near], b[near]), np.where(f, b[near], a[near])
    n_ady, n_d2 = ady[near], d2[near]
    ahead = (n_ady > p.level_tol_m) & (n_ady * n_ady >= n_d2 * (cos_x * cos_x) * (1 - 1e-12))
    src, tgt = n_hi[ahead], n_lo[ahead]
    if p.x_cone_deg >= 180.0:
        beside = near[n_ady <= p.level_tol_m]
        pa, pb, pdx = a[beside], b[beside], dx[beside]
        nz = pdx != 0
        pa, pb, pdx = pa[nz], pb[nz], pdx[nz]
        src = np.concatenate((src, np.where(pdx > 0, pa, pb)))
        tgt = np.concatenate((tgt, np.where(pdx > 0, pb, pa)))
    lv_gap = levels[tgt] - levels[src]
    ok = (lv_gap == 0) | (lv_gap == 1)
    sees = x - left_x <= p.x_range_m
    gx = _graph_general(np.concatenate((src[ok], layout.boundary_left(levels[sees]))),
                        np.concatenate((tgt[ok], np.flatnonzero(sees))), p.W, n, layout.size)
    return gy, gx, levels, n_levels, int((~ok).sum())


def _assert_graph(g, want):
    src, tgt, w, fp, tsum = want
    assert _identical(g.src, src) and _identical(g.tgt, tgt) and _identical(g.w, w)
    assert g.fp == fp and _identical(g.tsum, tsum)


@pytest.mark.parametrize("edit", [False, True])  # (the X edge list rebuilt, or edited: pair_delta.EDIT_PAIRS)
@pytest.mark.parametrize("case, carried", [
    (dict(), True),
    (dict(x_cone_deg=150.0, level_rule="hops"), True),
    (dict(level_tol_m=0.0, y_cone_deg=180.0), False),  # every pair level with another is near dy = 0: refused
])
def test_carried_pair_decisions_equal_the_general_code(case, carried, edit, monkeypatch):
    """A formation whose rows sit at the X range (every car right behind another is a switch waiting to happen),
    with a few pairs near the level tolerance and a cone, moving a little each tick (the decisions are carried:
    sandbox.model.pair_delta) and now and then by a jump (they are rebuilt)."""
    monkeypatch.setattr(pair_delta, "EDIT_PAIRS", 0 if edit else 10**9)
    monkeypatch.setattr(sensing_mod, "FEW_EDGES", 0)  # (the edited list's graph by edited_graph, not _edited_few)
    edited = []
    real_edit = sensing_mod.edited_graph
    monkeypatch.setattr(sensing_mod, "edited_graph", lambda *a: edited.append(1) or real_edit(*a))
    rng = np.random.default_rng(19)
    p = SensingParams(**{**dict(y_cone_deg=120.0, y_range_m=14.5, x_cone_deg=180.0, x_range_m=9.0,
                                level_tol_m=1.0, W=2.0), **case})
    levels_n, per = 8, 9
    lv = np.repeat(np.arange(levels_n), per)
    col = np.tile(np.arange(1, per + 1), levels_n)
    x = 4.5 * col + rng.uniform(-0.05, 0.05, lv.size)  # (two columns apart: 9 m, the X range too)
    y = 9.0 * (levels_n - lv) + rng.uniform(-0.05, 0.05, lv.size)  # rows 9 m apart: the X range
    odd = (col == 4) & ((lv == 2) | (lv == 5))
    y[odd] -= 0.9  # 0.9 m behind its neighbours: near the level tolerance
    x[(col == 7) & (lv == 3)] += 1.2  # near a 150-degree cone's edge from the car ahead-left
    y[(col == 5) & (lv == 4)] += 2.5  # ahead of its row, in its neighbours' Y cone: they drop a level (A5 prunes)
    n = x.size
    layout = NodeLayout(n)
    left, right = np.zeros(n), np.full(n, 4.5 * (per + 1))
    cache = SensingCache()
    switches, last_fp, g_seen, kept, last_x, pruned = 0, None, 0, 0, None, 0
    for tick in range(220):
        x = x + rng.normal(0, 0.004, n)
        y = y + 0.3 + rng.normal(0, 0.004, n)
        if tick % 70 == 69:  # a jump: the decisions are rebuilt
            x[int(rng.integers(0, n))] += 0.8
        got = sense(x, y, left, right, layout, p, cache)
        gy, gx, levels, n_levels, cut = _sense_general(x, y, left, right, layout, p, cache.verlet.a, cache.verlet.b)
        pruned += cut
        _assert_graph(got.y, gy)
        _assert_graph(got.x, gx)
        assert _identical(got.levels, levels) and got.n_levels == n_levels
        switches += last_fp is not None and got.x.fp != last_fp
        kept += got.x is last_x  # (no decision flipped, the same walls seen: the last X graph)
        last_fp, last_x = got.x.fp, got.x
        g_seen += cache.delta.key is not None and cache.delta.g.shape[0] > 0
    assert switches > 20
    assert pruned > 100 or p.level_rule == "hops"  # (X edges across two levels within range: the filter cut them)
    if carried:  # carried most ticks, rebuilt after each jump; pairs near the other boundaries redone
        assert cache.delta.steps > 120 and cache.delta.builds >= 3 and g_seen > 100 and kept > 5
        assert (cache.delta.edits > 20 and len(edited) > 20) if edit else cache.delta.edits == len(edited) == 0
    else:
        assert cache.delta.steps == 0


def test_edited_graph_equals_a_full_build():
    """graphs.edited_graph against make_graph of the edited edge list: every array and the fingerprint."""
    rng = np.random.default_rng(31)
    edits = 0
    for trial in range(300):
        n = int(rng.integers(1, 40))
        size = 3 * n + 1
        m = int(rng.integers(0, 4 * n))
        keys = np.unique(rng.integers(0, size, m) * n + rng.integers(0, n, m))  # (a set of edges)
        rng.shuffle(keys)
        src, tgt = keys // n, keys % n
        g = make_graph(src, tgt, split_weights(tgt, 2.0, n), size, canonical=False, equal_split=True)
        gone = rng.random(src.size) < 0.2
        k = int(rng.integers(0, 6))
        new = np.setdiff1d(np.unique(rng.integers(0, size, k) * n + rng.integers(0, n, k)), keys)
        ns, nt = new // n, new % n
        keep_s, keep_t = src[~gone], tgt[~gone]
        at = np.sort(rng.integers(0, keep_s.size + 1, ns.size))  # (the new edges anywhere in the list)
        s2, t2 = np.insert(keep_s, at, ns), np.insert(keep_t, at, nt)
        got, deg = edited_graph(g, np.bincount(tgt, minlength=n), s2, t2, (ns, nt), (src[gone], tgt[gone]), 2.0)
        want = make_graph(s2, t2, split_weights(t2, 2.0, n), size, canonical=False, equal_split=True)
        assert got.fp == want.fp and _identical(got.tsum, want.tsum) and _identical(got.w, want.w)
        assert _identical(got.src, want.src) and _identical(got.tgt, want.tgt) and got.equal_split
        assert _identical(deg, np.bincount(t2, minlength=n))
        edits += bool(gone.any() or ns.size)
    assert edits > 200
