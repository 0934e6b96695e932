"""Issue 26's per-tick pass cuts give the very values of the general code they replace.

The references are the code before the cuts, written out here: the switch log's edge diff (per-target sums and
in-degrees recounted, ``np.setdiff1d``) and its one-line text, sensing's wall margins (a ``lexsort`` every
time), the metrics' per-level spread (``np.maximum.at`` / ``np.minimum.at``). Each is compared
bit for bit, with empty inputs, ties, NaN and the cases that take each branch (small and large diffs, rows in and
out of level order, a y of 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.model.graphs import Graph, NodeLayout, make_graph, split_weights, target_hash_sums
from sandbox.model.metrics import _level_spreads, _level_spreads_at, theory_errors
from sandbox.model.sensing import SensingParams, _wall_margins
from sandbox.model.switches import Switch, SwitchLog, edge_diff, target_counts

# -- references: the code before the cuts -------------------------------------------------------------------


def ref_edge_diff(before: Graph, after: Graph, size: int):
    def sums(g):
        return g.tsum if g.tsum is not None and g.tsum.shape[0] == size else target_hash_sums(g.src, g.tgt, size)

    changed = sums(before) != sums(after)
    changed |= np.bincount(before.tgt, minlength=size) != np.bincount(after.tgt, minlength=size)
    mb, ma = changed[before.tgt], changed[after.tgt]
    kb = before.src[mb].astype(np.int64) * size + before.tgt[mb]
    ka = after.src[ma].astype(np.int64) * size + after.tgt[ma]
    new = np.setdiff1d(ka, kb, assume_unique=True)
    gone = np.setdiff1d(kb, ka, assume_unique=True)
    return np.column_stack((new // size, new % size)), np.column_stack((gone // size, gone % size))


def ref_wall_margins(x, left_x, right_x, levels, n_levels, p):
    m = np.minimum(np.abs(x - left_x - p.x_range_m), np.abs(right_x - x - p.x_range_m))
    if p.boundary == "both":
        np.minimum(m, np.abs(x - 0.5 * (left_x + right_x)), out=m)
    order = np.lexsort((x, levels))
    xs, lv = x[order], levels[order]
    gap = np.where(lv[1:] == lv[:-1], 0.5 * np.diff(xs), np.inf)
    bound = np.empty(x.shape[0])
    bound[order] = np.minimum(np.concatenate(([np.inf], gap)), np.concatenate((gap, [np.inf])))
    return np.minimum(m, bound)


def same(a, b) -> bool:
    """Bit for bit: dtype, shape and every value (NaN equal to NaN, 0.0 unequal to -0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# -- the switch log -------------------------------------------------------------------------------------------


def _random_graph(rng, n_cars: int, size: int, n_edges: int) -> Graph:
    keys = rng.choice(size * n_cars, size=min(n_edges, size * n_cars), replace=False)
    src, tgt = keys // n_cars, keys % n_cars
    src = np.where(src == tgt, (src + 1) % size, src)  # (no self loops; keys stay unique per (src, tgt))
    keys = np.unique(src * n_cars + tgt)
    src, tgt = keys // n_cars, keys % n_cars
    perm = rng.permutation(src.shape[0])  # (sensing's graphs are in no particular order)
    return make_graph(src[perm], tgt[perm], split_weights(tgt[perm], 2.0, n_cars), size, canonical=False)


def _moved(rng, g: Graph, n_cars: int, size: int, k: int) -> Graph:
    """``g`` with ``k`` edges dropped and up to ``k`` new ones added (in a new order)."""
    keep = np.ones(g.n_edges, dtype=bool)
    keep[rng.choice(g.n_edges, size=min(k, g.n_edges), replace=False)] = False
    src, tgt = g.src[keep], g.tgt[keep]
    ns, nt = rng.integers(0, size, k), rng.integers(0, n_cars, k)
    keys = np.concatenate((src * n_cars + tgt, ns * n_cars + nt))
    _, first = np.unique(keys, return_index=True)
    first.sort()
    src, tgt = keys[first] // n_cars, keys[first] % n_cars
    perm = rng.permutation(src.shape[0])
    return make_graph(src[perm], tgt[perm], split_weights(tgt[perm], 2.0, n_cars), size, canonical=False)


@pytest.mark.parametrize("k", [0, 1, 5, 40, 600])  # (600: more keys than the Python-set branch takes)
def test_edge_diff_is_the_sorted_set_difference(k):
    rng = np.random.default_rng(k)
    n, size = 400, 1201
    before = _random_graph(rng, n, size, 3000)
    after = _moved(rng, before, n, size, k)
    want = ref_edge_diff(before, after, size)
    for counts in ((None, None), (target_counts(before, size), target_counts(after, size))):
        got = edge_diff(before, after, size, *counts)
        assert same(got[0], want[0]) and same(got[1], want[1])
    # In the other direction too, and a graph against itself (no switch: nothing either way).
    back = ref_edge_diff(after, before, size)
    got = edge_diff(after, before, size)
    assert same(got[0], back[0]) and same(got[1], back[1])
    none = edge_diff(before, before, size)
    assert none[0].shape == none[1].shape == (0, 2) and none[0].dtype == np.int64


def test_edge_diff_empty_graphs_and_graphs_without_sums():
    size = 31
    empty = make_graph(np.zeros(0), np.zeros(0), np.zeros(0), size, canonical=False)
    full = make_graph(np.array([10, 0, 3]), np.array([1, 2, 1]), np.ones(3), size, canonical=False)
    bare = Graph(full.src, full.tgt, full.w)  # (no tsum: the sums are computed)
    for b, a in ((empty, full), (full, empty), (empty, empty), (bare, empty), (empty, bare)):
        want, got = ref_edge_diff(b, a, size), edge_diff(b, a, size)
        assert same(got[0], want[0]) and same(got[1], want[1])


def test_edge_diff_catches_a_changed_in_degree_when_the_sums_agree():
    """Equal per-target sums (a hash coincidence, forced here) with another in-degree: the counts find it."""
    size = 10
    z = np.zeros(size)
    before = Graph(np.array([4, 5]), np.array([1, 1]), np.ones(2), None, z)
    after = Graph(np.array([4, 5, 6]), np.array([1, 1, 1]), np.ones(3), None, z)
    want = ref_edge_diff(before, after, size)
    assert want[0].tolist() == [[6, 1]]
    got = edge_diff(before, after, size)
    assert same(got[0], want[0]) and same(got[1], want[1])
    log = SwitchLog(NodeLayout(3), np.arange(3))
    sw = log.record(1, 0.1, "x", before, after)
    assert sw.appeared.tolist() == [[6, 1]] and sw.disappeared.shape == (0, 2)


def test_switch_log_keeps_the_last_counts_only_for_the_very_graph():
    """A run of switches: each ``before`` is the last ``after`` (kept counts), a copy of it, or another graph."""
    rng = np.random.default_rng(7)
    n = 300
    layout = NodeLayout(n)
    size = layout.size
    log = SwitchLog(layout, np.arange(n))
    g = _random_graph(rng, n, size, 2000)
    for step in range(12):
        after = _moved(rng, g, n, size, [1, 3, 30, 300][step % 4])
        before = g
        if step % 3 == 1:  # the same edges in new arrays: the counts are recounted, never taken from the cache
            before = Graph(g.src.copy(), g.tgt.copy(), g.w.copy(), g.fp, g.tsum)
        elif step % 3 == 2:  # not the last graph at all (another axis's, say)
            before = _moved(rng, g, n, size, 2)
        want = ref_edge_diff(before, after, size)
        sw = log.record(step, 0.1 * step, "x", before, after)
        assert same(sw.appeared, want[0]) and same(sw.disappeared, want[1])
        g = after
    assert log.counts == {"y": 0, "x": 12}


def test_switch_text_is_the_labels_of_every_kind_of_node():
    layout = NodeLayout(5, 2, 1)
    ids = np.array([3, 8, 9, 12, 40])
    nodes = np.arange(layout.size)
    edges = np.column_stack((nodes, nodes[::-1]))  # cars, leader, B<l>, BR<l>, O<i>, V<i>

    def ref(e: np.ndarray, limit: int) -> str:
        parts = [f"{layout.label(int(s), ids)}->{layout.label(int(t), ids)}" for s, t in e[:limit]]
        more = f" (+{e.shape[0] - limit} more)" if e.shape[0] > limit else ""
        return (", ".join(parts) + more) if parts else "none"

    for limit in (3, 12, 40):
        for new, gone in ((edges, edges[:2]), (edges[:0], edges), (edges[:0], edges[:0])):
            want = (f"switch X graph: +{new.shape[0]} edges [{ref(new, limit)}], "
                    f"-{gone.shape[0]} edges [{ref(gone, limit)}]")
            assert Switch(4, 0.4, "x", new, gone).text(layout, ids, limit) == want


# -- sensing's wall margins ----------------------------------------------------------------------------------------


def _wall_case(rng, n: int, ordered: bool, ties: bool = False, nan: bool = False):
    levels = np.sort(rng.integers(1, max(2, n // 4) + 1, n)) if n else np.zeros(0, dtype=np.int64)
    x = rng.uniform(0.5, 11.5, n)
    if ties and n > 3:
        x[1::2] = x[::2][: x[1::2].shape[0]]
    if ordered:
        x = x[np.lexsort((x, levels))]  # rows in (level, x) order
    else:
        perm = rng.permutation(n)
        x, levels = x[perm], levels[perm]
    if nan and n:
        x[n // 2] = np.nan
    left, right = np.zeros(n), np.full(n, 12.0)
    return x, left, right, levels.astype(np.int64), int(levels.max()) if n else 0


@pytest.mark.parametrize("ordered", [True, False])
@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("nan", [False, True])
def test_wall_margins_are_the_lexsort_reference(ordered, ties, nan):
    rng = np.random.default_rng(int(ordered) + 2 * int(ties) + 4 * int(nan))
    for n in (0, 1, 2, 9, 300):
        case = _wall_case(rng, n, ordered, ties, nan)
        for boundary in ("left", "both"):
            p = SensingParams(y_cone_deg=120.0, y_range_m=14.0, x_cone_deg=180.0, x_range_m=10.0, level_tol_m=1.0, W=2.0,
                              boundary=boundary)
            assert same(_wall_margins(*case, p), ref_wall_margins(*case, p))


def test_wall_margins_equal_x_in_a_level_keep_the_fast_path_exact():
    p = SensingParams(y_cone_deg=120.0, y_range_m=14.0, x_cone_deg=180.0, x_range_m=10.0, level_tol_m=1.0, W=2.0)
    x = np.array([1.0, 1.0, 1.0, 4.0, 2.0, 2.0])
    levels = np.array([1, 1, 1, 1, 2, 2])
    args = (x, np.zeros(6), np.full(6, 12.0), levels, 2)
    assert same(_wall_margins(*args, p), ref_wall_margins(*args, p))


# -- the metrics' spreads -------------------------------------------------------------------------------------


@pytest.mark.parametrize("ordered", [True, False])
def test_level_spreads_are_the_ufunc_at_reference(ordered):
    rng = np.random.default_rng(11 + ordered)
    for n, n_lv in ((1, 1), (5, 3), (400, 37), (400, 120)):
        levels = rng.integers(1, n_lv + 1, n)
        if ordered:
            levels.sort()
        for y in (rng.uniform(-50, 500, n), np.round(rng.uniform(0, 5, n)) + 0.5,
                  np.where(rng.random(n) < 0.05, np.nan, rng.uniform(0, 9, n)),
                  np.where(rng.random(n) < 0.05, np.inf, rng.uniform(0, 9, n))):
            assert same(_level_spreads(y, levels, n_lv), _level_spreads_at(y, levels, n_lv))


def test_theory_errors_match_the_reference_with_zeros_nan_and_gaps_in_levels():
    rng = np.random.default_rng(5)
    n = 60
    levels = np.repeat(np.array([1, 2, 4, 5, 7]), 12)  # (levels 3 and 6 empty)
    x, vx, vy = rng.uniform(0, 12, n), rng.normal(0, 0.1, n), 10 + rng.normal(0, 0.1, n)
    x_f, left = rng.uniform(0, 3, n), np.zeros(n)

    def both(y, lv):
        got = theory_errors(x, y, vx, vy, lv, 100.0, 10.0, x_f, left, 12.0, 3.0, 2.0)
        spread = _level_spreads_at(y, lv, int(lv.max()))[1:][np.bincount(lv)[1:] > 0]
        return got, float(spread.max())

    for y in (100 - 6.0 * levels + rng.normal(0, 0.3, n), np.where(levels == 2, 0.0, 50.0),
              np.where(levels == 2, -0.0, 3.0), np.where(np.arange(n) == 7, np.nan, 1.0 * levels)):
        for lv in (levels, levels[rng.permutation(n)]):
            got, want = both(y, lv)
            assert same(got.max_same_level_spread_m, want)
    # All cars at y = 0.0 and -0.0 in one level: ufunc.at's own result (no reordering of the zeros).
    y = np.array([0.0, -0.0, 0.0, -0.0])
    lv = np.array([1, 1, 1, 1])
    got = theory_errors(x[:4], y, vx[:4], vy[:4], lv, 6.0, 10.0, x_f[:4], left[:4], 12.0, 3.0, 2.0)
    assert same(got.max_same_level_spread_m, float((_level_spreads_at(y, lv, 1))[1:].max()))
