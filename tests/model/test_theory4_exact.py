"""The fourth theory pass's shortcuts (issue 26) give the very bits of the general code they replace.

:class:`sandbox.model.ideal._SlotPlan` (the twin's Laplacian by in-edge slot on a graph that stays in force)
against :func:`sandbox.model.ideal._laplacian` (take, take, bincount) on random graphs: cars without in-edge,
sources beyond the cars, repeated edges, weights and values with signed zeros, infinities and NaNs; and an
:class:`~sandbox.model.ideal.AxisTwin` that builds its plans against one that never does, over a run of graphs
that stay and switch.
"""

from __future__ import annotations

import numpy as np
import pytest

import sandbox.model.ideal as ideal
from sandbox.model.graphs import Graph
from sandbox.model.ideal import AxisTwin, _laplacian, _SlotPlan

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # (the NaN and infinity cases, both sides)


def _graph(rng: np.random.Generator, n: int, nodes: int, m: int, *, special: bool = False) -> Graph:
    tgt = rng.integers(0, n, m)
    if m and rng.random() < 0.5:  # some cars without any in-edge
        tgt = tgt[tgt % 3 != 0] if (tgt % 3 != 0).any() else tgt
    src = rng.integers(0, nodes, tgt.shape[0])
    w = rng.uniform(-2.0, 2.0, tgt.shape[0])
    if special and w.size:
        pick = rng.integers(0, w.size, max(1, w.size // 10))
        w[pick] = rng.choice([0.0, -0.0, 1e-310, np.inf, -np.inf, np.nan], pick.size)
    return Graph(src.astype(np.int64), tgt.astype(np.int64), w)


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


@pytest.mark.parametrize("seed", range(40))
def test_slot_plan_is_the_bincount(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    nodes = n + int(rng.integers(0, 3 * n + 2))
    m = int(rng.integers(1, 8 * n + 2))
    special = seed % 2 == 1
    g = _graph(rng, n, nodes, m, special=special)
    assert _SlotPlan.fits(g, n)
    plan = _SlotPlan(g, n)
    for _ in range(3):
        u = rng.normal(0.0, 50.0, nodes)
        if special:
            pick = rng.integers(0, nodes, max(1, nodes // 8))
            u[pick] = rng.choice([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324], pick.size)
        assert _bits(plan.apply(u)) == _bits(_laplacian(g, u, n))


def test_slot_plan_fits_only_car_targets():
    rng = np.random.default_rng(7)
    g = _graph(rng, 10, 30, 40)
    assert _SlotPlan.fits(g, 10)
    assert not _SlotPlan.fits(g, int(g.tgt.max()))  # a target beyond the cars: the general code
    assert not _SlotPlan.fits(Graph(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)), 10)
    assert not _SlotPlan.fits(Graph(g.src, g.tgt, g.w.astype(np.float32)), 10)


@pytest.mark.parametrize("seed", range(6))
def test_twin_with_plans_is_the_twin_without(seed, monkeypatch):
    """Graphs that stay longer and shorter than the plan's threshold, then switch, one run twice."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(20, 200))
    nodes = 3 * n + 1
    q0, p0 = rng.normal(0, 10, n), rng.normal(0, 1, n)
    graphs = [_graph(rng, n, nodes, int(rng.integers(n, 6 * n))) for _ in range(4)]
    spans = [ideal._PLAN_AFTER + 5, 3, ideal._PLAN_AFTER, 2 * ideal._PLAN_AFTER + 1, 1]
    seq = [graphs[i % len(graphs)] for i, k in enumerate(spans) for _ in range(k)]
    seq += [graphs[0]] * (ideal._PLAN_AFTER + 2)  # back to a graph planned before: a new run of ticks
    qn, pn, h = rng.normal(0, 10, (len(seq), nodes)), rng.normal(0, 1, (len(seq), nodes)), rng.normal(0, 1, n)

    def run():
        tw = AxisTwin(q0, p0, 0.4, 1.2, 0.05, 2, exact_limit=0)
        out = []
        for i, g in enumerate(seq):
            tw.step(g, qn[i], pn[i], h)
            out.append(_bits(tw.z))
        return out, tw

    planned, tw = run()
    assert tw._plan  # the last graph stayed long enough: the plan was used
    monkeypatch.setattr(ideal, "_PLAN_AFTER", 10 ** 9)
    general, tw = run()
    assert tw._plan is None
    assert planned == general


# -- the certificate's rank repair -------------------------------------------------------------------------


def _repair_before(self, srcs, tgts):
    """CertificateTracker._repair as it was before this pass (main at 650de07), written out."""
    rank, limit, n, u = self.rank, max(self.n, 64), self.n, self.union
    visits = 0
    for s0, t0 in zip(srcs, tgts):
        stack = [(t0, int(rank[s0]) + 1)]
        while stack:
            v, r = stack.pop()
            if rank[v] >= r:
                continue
            if v == s0:
                return self._recount()
            rank[v] = r
            visits += 1
            if visits > limit:
                return self._recount()
            lo, hi = u.searchsorted((v * n, (v + 1) * n)).tolist()
            for c in (u[lo:hi] - v * n).tolist():
                if rank[c] <= r:
                    stack.append((c, r + 1))
    return True


def _tracker(rng: np.random.Generator, n: int, chain: bool):
    """A certificate tracker holding a random union of car edges and ranks, and new edges s -> t against them."""
    from sandbox.model.analysis.incremental import CertificateTracker, _unique_ints

    tr = CertificateTracker(n, 0.4, 1.2)
    if chain:  # long chains: the repair visits many cars (past the limit of max(n, 64) visits too)
        s = np.arange(n - 1)
        t = s + 1
    else:
        m = int(rng.integers(1, 4 * n))
        s, t = rng.integers(0, n, m), rng.integers(0, n, m)
        if rng.random() < 0.7:  # acyclic: every edge up the index order
            s, t = np.minimum(s, t), np.maximum(s, t)
            keep = s != t
            s, t = s[keep], t[keep]
    tr.union = _unique_ints((s * n + t).astype(np.int64))
    # ranks: a recount's (spaced) or compressed ones (consecutive), or random ones
    mode = rng.integers(0, 3)
    if mode == 0:
        tr._recount()
    elif mode == 1:
        tr.rank = np.arange(1, n + 1, dtype=np.int64)
    else:
        tr.rank = rng.integers(1, 3 * n, n).astype(np.int64)
    k = int(rng.integers(1, 12))
    fs, ft = rng.integers(0, n, k), rng.integers(0, n, k)
    keep = fs != ft
    fs, ft = fs[keep], ft[keep]
    keys = _unique_ints(np.concatenate((tr.union, fs * n + ft)).astype(np.int64))
    tr.union = keys
    tr._ends = np.concatenate((keys, [n * n]))
    against = np.flatnonzero(tr.rank[fs] >= tr.rank[ft])
    return tr, fs[against].tolist(), ft[against].tolist()


@pytest.mark.parametrize("seed", range(120))
def test_repair_is_the_repair_before(seed):
    import copy

    from sandbox.model.analysis.incremental import CertificateTracker

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40)) if seed % 3 else int(rng.integers(60, 300))
    tr, srcs, tgts = _tracker(rng, n, chain=seed % 5 == 0)
    before = copy.deepcopy(tr)
    got = CertificateTracker._repair(tr, srcs, tgts)
    want = _repair_before(before, srcs, tgts)
    assert got == want
    assert tr.rank.tobytes() == before.rank.tobytes()
    assert (tr.levels is None) == (before.levels is None)
    if tr.levels is not None:
        assert tr.levels.tobytes() == before.levels.tobytes()
