"""Issue 26, seventh round (the stages without theory at 10,000 cars): each shortcut against the general code or a
copy of the code before it, bit for bit.

* :func:`sandbox.model.pair_delta._splice` against ``np.insert(np.delete(...))``;
* :meth:`PairDelta._edited` (the positions without the gone pairs by two sorted searches, the lists spliced) and
  :meth:`PairDelta.step` (the X range pairs' kinds written where they flipped) against copies of the code before;
* sensing's edited X list, whose graph :func:`sandbox.model.sensing._edited_few` now edits, against
  :func:`sandbox.model.graphs.edited_graph` (what it used before).
"""

from __future__ import annotations

import numpy as np
import pytest

import sandbox.model.sensing as sensing_mod
from sandbox.model import pair_delta
from sandbox.model.graphs import NodeLayout, edited_graph
from sandbox.model.pair_delta import PairDelta, _splice, pair_offsets
from sandbox.model.sensing import SensingCache, SensingParams, sense


def _identical(a, b) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_splice_is_insert_of_delete(seed):
    rng = np.random.default_rng(seed)
    for _ in range(300):
        m = int(rng.integers(0, 40))
        arr = rng.integers(-5, 10**6, m)
        gone = np.sort(rng.choice(m, int(rng.integers(0, min(m, 8) + 1)), replace=False)).astype(np.intp)
        left = m - gone.shape[0]
        put = np.sort(rng.integers(0, left + 1, int(rng.integers(0, 8)))).astype(np.intp)  # (ties, the end)
        values = rng.integers(0, 100, put.shape[0])
        want = np.insert(np.delete(arr, gone), put, values)
        got = _splice(arr, gone, put, values)
        assert _identical(got, want) and got is not arr and not np.shares_memory(got, arr)
    big = np.arange(200)  # (more positions than FEW_SPLICE: numpy's functions)
    gone, put = np.arange(0, 200, 2), np.arange(0, 100)
    assert _identical(_splice(big, gone, put, put + 1000), np.insert(np.delete(big, gone), put, put + 1000))


def _edited_before(self, flip, ok):
    """PairDelta._edited as it was (main 51d96d9)."""
    at, on = flip
    pair, kind = self.r.take(at), self.r_kind.take(at)
    real = (kind != 0) & ok.take(pair)
    pair, on, kind = pair.compress(real), on.compress(real), kind.compress(real)
    ahead, level, src, tgt = self._ab
    first = kind == 1
    a_on, a_off = pair.compress(first & on), pair.compress(first & ~on)
    b_on, b_off = pair.compress(~first & on), pair.compress(~first & ~on)
    da, db = np.searchsorted(ahead, a_off), np.searchsorted(level, b_off)
    gone = np.concatenate((da, db + ahead.shape[0]))
    ahead, level = np.delete(ahead, da), np.delete(level, db)
    ia, ib = np.searchsorted(ahead, a_on), np.searchsorted(level, b_on)
    put = np.concatenate((ia, ib + ahead.shape[0]))
    new = np.concatenate((a_on, b_on))
    old = np.concatenate((a_off, b_off))
    change = (src, (self.src.take(new), self.tgt.take(new)), (self.src.take(old), self.tgt.take(old)))
    src = np.insert(np.delete(src, gone), put, change[1][0])
    tgt = np.insert(np.delete(tgt, gone), put, change[1][1])
    return (src, tgt), change, (np.insert(ahead, ia, a_on), np.insert(level, ib, b_on), src, tgt)


def _formation(rng, levels_n=8, per=9):
    """Rows 9 m apart at the X range, a few cars near the level tolerance (tests/model/test_graphs2_exact.py)."""
    lv = np.repeat(np.arange(levels_n), per)
    col = np.tile(np.arange(1, per + 1), levels_n)
    x = 4.5 * col + rng.uniform(-0.05, 0.05, lv.size)
    y = 9.0 * (levels_n - lv) + rng.uniform(-0.05, 0.05, lv.size)
    y[(col == 4) & ((lv == 2) | (lv == 5))] -= 0.9
    return x, y, 4.5 * (per + 1)


def test_edited_list_step_kinds_and_edited_few_equal_the_code_before(monkeypatch):
    monkeypatch.setattr(pair_delta, "EDIT_PAIRS", 0)  # (the X edge list edited at every flip, as at 10,000 cars)
    counts = {"edited": 0, "spliced": 0, "step": 0, "few": 0}
    real_edited, real_step, real_few = PairDelta._edited, PairDelta.step, sensing_mod._edited_few

    def edited(self, flip, ok):
        want_edges, want_change, want_ab = _edited_before(self, flip, ok)
        got = real_edited(self, flip, ok)
        assert all(_identical(g, w) for g, w in zip(got, want_edges))
        assert self.change[0] is want_change[0]
        got_change = (*self.change[1], *self.change[2])
        assert all(_identical(g, w) for g, w in zip(got_change, (*want_change[1], *want_change[2])))
        assert all(_identical(g, w) for g, w in zip(self._ab, want_ab))
        counts["edited"] += 1
        counts["spliced"] += want_change[1][0].shape[0] + want_change[2][0].shape[0] > 0
        return got

    def step(self, x, y, a, b, layout, p):
        kind = self.kind if self.key is not None else None
        r_near = self.r_near if kind is not None else None
        out = real_step(self, x, y, a, b, layout, p)
        if out is not None and kind is not None and self.r.shape[0] and self.kind is not kind:  # (the code before)
            before = kind.copy()
            d2 = pair_offsets(x, y, self.ra, self.rb)[2]
            before[self.r] = np.where(d2 <= p.x_range_m ** 2, self.r_kind, np.uint8(0))
            if self.g.shape[0]:
                before[self.g] = self.kind[self.g]  # (the pairs near another boundary: redone by the code after it)
            assert _identical(self.kind, before) and r_near is not None
            counts["step"] += 1
        return out

    def few(g, deg, src, tgt, appeared, disappeared, total_w):
        got = real_few(g, deg, src, tgt, appeared, disappeared, total_w)
        want = edited_graph(g, deg, src, tgt, (appeared[:, 0], appeared[:, 1]), (disappeared[:, 0],
                                                                                  disappeared[:, 1]), total_w)
        assert got[0].fp == want[0].fp and got[0].equal_split == want[0].equal_split
        assert all(_identical(a, b) for a, b in zip((got[0].src, got[0].tgt, got[0].w, got[0].tsum, got[1]),
                                                    (want[0].src, want[0].tgt, want[0].w, want[0].tsum, want[1])))
        counts["few"] += 1
        return got

    monkeypatch.setattr(PairDelta, "_edited", edited)
    monkeypatch.setattr(PairDelta, "step", step)
    monkeypatch.setattr(sensing_mod, "_edited_few", few)
    rng = np.random.default_rng(31)
    p = SensingParams(y_cone_deg=120.0, y_range_m=14.5, x_cone_deg=180.0, x_range_m=9.0, level_tol_m=1.0, W=2.0)
    x, y, width = _formation(rng)
    n = x.size
    layout = NodeLayout(n)
    left, right = np.zeros(n), np.full(n, width)
    cache = SensingCache()
    for tick in range(160):
        x = x + rng.normal(0, 0.004, n)
        y = y + 0.3 + rng.normal(0, 0.004, n)
        if tick % 70 == 69:
            x[int(rng.integers(0, n))] += 0.8
        sense(x, y, left, right, layout, p, cache)
    assert counts["edited"] > 20 and counts["spliced"] > 20 and counts["step"] > 20 and counts["few"] > 10, counts


def test_column_buffers_in_small_pages_leave_numpy_s_flag_as_it_was():
    """sandbox.io.columns allocates its buffers without numpy's huge page advice, and puts the flag back."""
    from sandbox.io import columns

    if columns._set_madvise_hugepage is None:
        pytest.skip("this numpy has no huge page switch")
    before = columns._get_madvise_hugepage()
    try:
        for flag in (True, False):
            columns._set_madvise_hugepage(flag)
            a = columns._empty_small_pages((700_000, 2), np.dtype(np.float32))  # (5.6 MB: above numpy's 4 MiB)
            assert a.shape == (700_000, 2) and a.dtype == np.float32 and a.flags.c_contiguous
            assert columns._get_madvise_hugepage() is flag
    finally:
        columns._set_madvise_hugepage(before)


def test_a_column_reuses_the_older_spare_once_rerun_let_go_of_it():
    """Column.spare keeps the last two sends' buffers: the newest still viewed by a sent chunk, the older one free
    is written again (no fresh pages), with the rows as the general column has them."""
    from sandbox.io.columns import Column, general_column

    col = Column(None, "x_m", rows_hint=4)
    rows = [np.arange(5.0) + k for k in range(3)]
    col.append(rows[0])
    first = col.buf.ctypes.data
    held_first = col.take()  # (a chunk not yet written: rerun views the buffer)
    col.append(rows[1])
    second = col.buf.ctypes.data
    assert second != first  # (the spare is still viewed)
    held_second = col.take()
    del held_first  # (the first chunk written)
    col.append(rows[2])
    assert col.buf.ctypes.data == first and len(col.spare) == 1  # (the older spare, the newest still viewed)
    got, want = col.take()[0], general_column(None, "x_m", [rows[2]])[0]
    assert got.as_arrow_array().to_pylist() == want.as_arrow_array().to_pylist()
    del held_second
