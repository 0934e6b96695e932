"""The platoon's shortcuts (issue 26) give the very values of the general code they skip.

Each shortcut is checked against the general formula it replaces, written out here, on random
inputs that take both the shortcut and the general path: the gap of single-file boxes, the nearest
in-neighbour ahead with one in-neighbour a car, and the recording's sim_time in nanoseconds.
"""

from __future__ import annotations

import numpy as np
from rerun.time import to_nanos

from sandbox.io.recording import _nanos
from sandbox.model.idm import nearest_ahead
from sandbox.run.guards import box_gaps


def _box_gaps_general(dx, dy, w, length):
    ox = np.abs(dx) - w
    oy = np.abs(dy) - length
    apart = np.hypot(np.maximum(ox, 0.0), np.maximum(oy, 0.0))
    return np.where((ox > 0) | (oy > 0), apart, np.maximum(ox, oy))


def _nearest_ahead_general(src, tgt, node_y, n):
    dy = node_y[src] - node_y[tgt]
    out = np.full(n, -1, dtype=np.int64)
    for s, t, d in zip(src.tolist(), tgt.tolist(), dy.tolist()):
        if d > 0 and (out[t] < 0 or d < node_y[out[t]] - node_y[t]):
            out[t] = s
    return out


def test_box_gaps_in_single_file_equal_the_general_formula():
    rng = np.random.default_rng(0)
    single = 0
    for trial in range(400):
        n = int(rng.integers(1, 40))
        dx = rng.choice([0.0, -0.0, 1.8, -1.8, 1e-17], n)
        if trial % 3 == 0:  # some pairs apart sideways: the general path
            dx = dx + rng.normal(0.0, 1.0, n) * (rng.random(n) < 0.5)
        dy = rng.normal(0.0, 10.0, n) * rng.choice([0.0, 1.0], n)
        dy[rng.random(n) < 0.2] = 4.5  # touching end to end
        w = 1.8 if trial % 2 else rng.uniform(1.0, 2.0, n)
        single += bool((np.abs(dx) - w).max() <= 0)
        got, want = box_gaps(dx, dy, w, 4.5), _box_gaps_general(dx, dy, w, 4.5)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    assert 50 < single < 400  # both paths were taken


def test_nearest_ahead_equals_the_nearest_positive_gap():
    rng = np.random.default_rng(1)
    for trial in range(300):
        n = int(rng.integers(1, 25))
        if trial % 2:  # one in-neighbour a car (a platoon), the leader node n ahead of the first
            tgt = rng.permutation(n)
            src = np.where(tgt == 0, n, tgt - 1) if trial % 4 == 1 else rng.integers(0, n + 1, n)
        else:
            m = int(rng.integers(0, 3 * n))
            tgt, src = rng.integers(0, n, m), rng.integers(0, n + 1, m)
        node_y = rng.normal(0.0, 10.0, n + 1)
        if trial % 4 == 1:
            node_y[:n] = -np.arange(n, dtype=float)  # car 0 is the front one, each behind the one before
            node_y[n] = 1.0
        assert np.array_equal(nearest_ahead(src, tgt, node_y, n), _nearest_ahead_general(src, tgt, node_y, n))


def test_sim_time_nanoseconds_equal_rerun_conversion():
    rng = np.random.default_rng(2)
    times = [k * dt for dt in (0.1, 0.05, 1 / 60, 0.3) for k in range(0, 20001, 13)]
    times += list(rng.uniform(0.0, 1e5, 2000)) + [0.5e-9, 1.5e-9, 2.5e-9]
    got = _nanos(times)
    assert got.dtype == np.dtype("timedelta64[ns]")
    assert np.array_equal(got.astype(np.int64), np.array([to_nanos(t) for t in times], dtype=np.int64))


def test_law_input_pair_equals_the_dataclass_constructor():
    import dataclasses

    import pytest

    from sandbox.model.graphs import empty_graph
    from sandbox.model.law_interface import LawInput, law_input_pair

    names = [f.name for f in dataclasses.fields(LawInput) if f.name not in ("axis", "graph")]
    seen = {name: object() for name in names}  # distinct objects: each field must get its own, by identity
    gy, gx = empty_graph(), empty_graph()
    fast = law_input_pair(gy, gx, seen)
    slow = (LawInput(axis="y", graph=gy, **seen), LawInput(axis="x", graph=gx, **seen))
    for f, s in zip(fast, slow):
        assert type(f) is LawInput
        for field in dataclasses.fields(LawInput):
            assert getattr(f, field.name) is getattr(s, field.name)
        with pytest.raises(dataclasses.FrozenInstanceError):
            f.t_s = 1.0
    del seen["lengths_m"]
    with pytest.raises(KeyError):
        law_input_pair(gy, gx, seen)


def test_gap_tracker_runs_index_the_very_pairs_of_the_list():
    from sandbox.run.guards import GapTracker

    rng = np.random.default_rng(3)
    x = rng.normal(size=12)
    tracker = GapTracker(1.8, 4.5)
    cases = [(np.arange(0, 11), np.arange(1, 12)), (np.arange(10, -1, -1), np.arange(11, 0, -1)),
             (np.arange(3, 6), np.arange(4, 7)), (np.arange(2, -1, -1), np.arange(3, 0, -1)),
             (np.array([0, 2, 4]), np.array([1, 3, 5])), (np.array([0, 1, 2]), np.array([2, 3, 4])),
             (np.array([5]), np.array([6]))]
    sliced = 0
    for a, b in cases:
        ia, ib = tracker._runs(a, b)
        sliced += isinstance(ia, slice)
        assert np.array_equal(x[ia], x[a]) and np.array_equal(x[ib], x[b])
        assert tracker._runs(a, b)[0] is ia  # worked out once per list
    assert sliced == 4


def test_gap_tracker_in_a_platoon_equals_the_k_d_tree_minimum():
    from sandbox.run.guards import GapTracker, min_box_gap

    rng = np.random.default_rng(5)
    y = -17.9 * np.arange(50.0)
    x = np.zeros(50)
    tracker = GapTracker(1.8, 4.5)
    for _ in range(30):
        y = y + 1.0 + rng.normal(scale=0.05, size=50)
        assert tracker(x, y) == min_box_gap(x, y, 1.8, 4.5)
    assert isinstance(tracker._run_of[2][0], slice)


def test_tick_memo_shares_only_this_ticks_registered_positions():
    import pytest

    from sandbox.model.verlet import deviation2, displacement, reference_copy, tick_memo

    rng = np.random.default_rng(7)
    x, y = rng.normal(size=20), rng.normal(size=20)
    try:
        tick_memo.begin(x, y)
        x0, y0 = reference_copy(x), reference_copy(y)
        assert reference_copy(x) is x0 and np.array_equal(x0, x) and x0 is not x
        with pytest.raises(ValueError):
            x0[0] = 1.0  # a shared reference is read-only
        x1, y1 = x + rng.normal(size=20), y + rng.normal(size=20)  # the next tick
        tick_memo.begin(x1, y1)
        ddx, d2 = displacement(x1, y1, x0, y0)
        assert np.array_equal(ddx, x1 - x0) and np.array_equal(d2, deviation2(x1 - x0, y1 - y0))
        assert displacement(x1, y1, x0, y0)[1] is d2  # computed once a tick per reference
        assert displacement(x1, y1, x0.copy(), y0)[1] is not d2  # another reference: its own
        other = x1.copy()  # not this tick's array: never shared, so writing it in place is seen
        assert displacement(other, y1, x0, y0)[1] is not d2
        other += 1.0
        assert np.array_equal(displacement(other, y1, x0, y0)[0], other - x0)
        assert reference_copy(other) is not reference_copy(other)
        tick_memo.begin(x1.copy(), y1)
        assert displacement(x1, y1, x0, y0)[1] is not d2  # forgotten at the next tick
    finally:
        tick_memo.begin(None, None)


def test_the_lists_of_one_tick_query_one_tree_with_the_pairs_of_their_own():
    """Verlet lists queried on one tick share the k-d tree of its positions (verlet._tree_of): each list's pairs are
    those of a tree built for it alone (candidate_pairs), at its own radius; the next tick builds its own tree."""
    from sandbox.model.verlet import VerletPairs, candidate_pairs, tick_memo

    rng = np.random.default_rng(8)
    x, y = rng.uniform(0, 30, 400), rng.uniform(0, 300, 400)
    try:
        tick_memo.begin(x, y)
        lists = [VerletPairs(), VerletPairs(), VerletPairs()]
        got = [v.query(x, y, r) for v, r in zip(lists, (6.0, 9.0, 14.0))]
        assert lists[0]._tree is lists[1]._tree is lists[2]._tree
        for v, (a, b) in zip(lists, got):
            want = candidate_pairs(x, y, v.radius + v.skin(v.radius))
            assert np.array_equal(a, want[0]) and np.array_equal(b, want[1])
        x1 = x + 0.1
        tick_memo.begin(x1, y)
        assert VerletPairs().query(x1, y, 6.0) is not None and tick_memo.tree is not lists[0]._tree
        other = VerletPairs()
        other.query(x1.copy(), y, 6.0)  # (not this tick's arrays: its own tree)
        assert other._tree is not tick_memo.tree
    finally:
        tick_memo.begin(None, None)


def test_nearest_ahead_says_complete_only_when_every_car_has_a_node_ahead():
    from sandbox.model.idm import _nearest_ahead

    rng = np.random.default_rng(11)
    complete = 0
    for trial in range(200):
        n = int(rng.integers(1, 12))
        node_y = rng.normal(size=n + 3)
        if trial % 2:  # single file: car i follows node i + 1 (the last one the leader)
            src, tgt = np.arange(1, n + 1), np.arange(n)
        else:
            m = int(rng.integers(0, 2 * n))
            src, tgt = rng.integers(0, n + 3, m), rng.integers(0, n, m)
        lead, every = _nearest_ahead(src, tgt, node_y, n)
        assert np.array_equal(lead, _nearest_ahead_general(src, tgt, node_y, n))
        if every:
            complete += 1
            assert bool((lead >= 0).all())
    assert complete > 0


def _spread_general(y, levels):
    n_lv = int(levels.max())
    count = np.bincount(levels, minlength=n_lv + 1)[1:]
    ymax, ymin = np.full(n_lv + 1, -np.inf), np.full(n_lv + 1, np.inf)
    np.maximum.at(ymax, levels, y)
    np.minimum.at(ymin, levels, y)
    spread = (ymax - ymin)[1:][count > 0]
    return float(spread.max()) if spread.size else 0.0


def test_theory_errors_single_file_spread_equals_the_general_one():
    from sandbox.model.metrics import theory_errors

    rng = np.random.default_rng(13)
    for trial in range(200):
        n = int(rng.integers(1, 15))
        y = rng.normal(size=n)
        if trial % 5 == 1:
            y[rng.integers(0, n)] = rng.choice([np.nan, np.inf, -np.inf])
        levels = (rng.permutation(n + 2)[:n] + 1 if trial % 2 else rng.integers(1, n + 1, n)).astype(np.int64)
        e = theory_errors(np.zeros(n), y, np.zeros(n), np.zeros(n), levels, 1.0, 1.0, np.zeros(n), np.zeros(n),
                          2.0, 1.0, 1.0)
        np.testing.assert_equal(e.max_same_level_spread_m, _spread_general(y, levels))
