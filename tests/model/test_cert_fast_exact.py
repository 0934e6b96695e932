"""The certificate and theory monitor's eighth-round shortcuts (issue 26, i26-cert) give the very values of the code
they replace, written out here as it was (main at 5a964cd):

* :meth:`CertificateTracker.add` (its car filter skipped when a few edges' sources are all cars, a few new keys sorted
  by Python) against ``add`` as it was, over random switch sequences (new keys, more than a few too, sources that are
  no cars, rank repairs, recounts, cycles; the changed targets' in-edges given or not), every state compared;
* the X residual's node table taken from the closed form (:meth:`IncrementalAnalysis._x_residual`) against the one
  made from ``node_x``;
* the theory monitor's X weights compared by their bytes only when asked (:meth:`TheoryMonitor._same_xw`) against
  the bytes taken every tick;
* the certificate's queued coupling deltas in flat buffers (:meth:`CertificateTracker._defer`, grown, the flush
  halved) against the per-switch delta (tests/model/test_theory3_exact.py checks the queue on short sequences too).
"""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.model.analysis.assumptions import fmt_list
from sandbox.model.analysis.incremental import (
    _W_TOL,
    CertificateTracker,
    IncrementalAnalysis,
    _sorted_insert_few,
    _unique_ints,
)
from sandbox.model.analysis.switching import _local_P0
from sandbox.model.graphs import Graph, NodeLayout, make_graph


def _add_before(self, g, wi, changed, label, new, at=None, T=None, edges=None):
    """CertificateTracker.add as it was (main at 5a964cd), written out."""
    n = self.n
    if self.failed is not None:
        return
    first = self.Wc is None
    if first:
        self.Wc = wi.copy()
        if n and np.any(self.Wc <= 0):
            cars = np.flatnonzero(self.Wc <= 0)
            self._fail(label, f"car indices {fmt_list(cars.tolist())} have no in-neighbour")
            return
        self.P0 = _local_P0(self.k * self.Wc, self.b * self.Wc) if n else np.zeros((0, 2, 2))
        self._pk = None
        self._terms()
        self._tol = _W_TOL * np.maximum(self.Wc, 1.0)
    whole = changed is None or first
    if whole:
        T = np.arange(n)
        m = np.flatnonzero(g.tgt < n)
    else:
        if T is None:
            T = np.flatnonzero(changed[:n])
        m = at if at is not None else np.flatnonzero(changed[g.tgt])
    if T.size and not self._weights_ok(wi):
        spread = np.abs(wi[T] - self.Wc[T])
        bad = spread > _W_TOL * np.maximum(self.Wc[T], 1.0)
        if bad.any():
            self._fail(label, f"in-weights change between graphs at car indices "
                              f"{fmt_list(T[bad].tolist())}: no block-diagonal common P of this form")
            return
    s, t, w = edges if edges is not None and not whole and m is at else (g.src[m], g.tgt[m], g.w[m])
    car = s < n
    s, t, w = s[car], t[car], w[car]
    keys = s * n + t
    u, ends = self.union, self._ends
    # (the key above every edge ends the sorted keys: a search past the union finds it, never an edge)
    # (the first graph into the empty union: every key is new, the search would find every position; its
    # ranks come from the recount below, which needs no edge against them)
    every = bool(first and keys.shape[0] and not u.shape[0])
    fresh = None if every else (ends[ends.searchsorted(keys)] != keys).nonzero()[0]
    if every or fresh.size:
        fs, ft = (s, t) if every else (s[fresh], t[fresh])
        # Sorted insert of the few new keys (a union1d would re-sort the whole union every switch).
        add = _unique_ints(keys if every else keys[fresh])
        # (into the ends: every key is below the one past them, so each goes where it goes in the union, which
        # is the ends but the last, a view; the first keys into the empty union are the union)
        self._ends = np.concatenate((add, ends[-1:])) if every else _sorted_insert_few(ends, add)
        self.union = self._ends[:-1]
        against = None if first else (self.rank[fs] >= self.rank[ft]).nonzero()[0]
        if first or against.size > max(self.n // 8, 64):
            ok = self._recount()
            if first:  # (the first graph's car edges are the union: their longest-path levels, kept)
                self.first_levels = (g, self.levels)
        else:
            ok = not against.size or self._repair(fs[against].tolist(), ft[against].tolist())
        if not ok:
            self._fail(label, self._cycle_text())
            return
    # Row sums of the current graph: remove the changed targets' old in-edges, add the new ones.
    top = None
    if whole or self._g is None:
        if self._queue:
            self._flush()
        self._rq_v[:] = 0.0
        self._rp_v[:] = 0.0
        self._couplings(s, t, w, 1.0)
        if n:
            top = float(self._rq_v.max()), float(self._rp_v.max())
    elif T.size:
        o = self._g
        mo = changed.take(o.tgt).nonzero()[0]  # (changed[o.tgt])
        mo = mo[o.src[mo] < n]
        old = (o.src[mo], o.tgt[mo], o.w[mo])
        if self._lazy:  # (applied when the sums are read, or every few hundred switches: _flush)
            self._defer(old, (s, t, w))
        else:
            top = self._couplings_delta(old, (s, t, w))
    self._g = g
    if top is not None:  # the rows not touched are already in the running maximum
        self.R_max = max(self.R_max, *top)
    self.graphs += bool(new)


class _BeforeTracker(CertificateTracker):
    """The tracker as it was: its add."""

    def add(self, *args, **kw):
        return _add_before(self, *args, **kw)


def _state(c: CertificateTracker) -> tuple:
    return (c.rank.tobytes(), c.union.tobytes(), c.failed, c.first_uncovered, c.graphs,
            None if c.levels is None else c.levels.tobytes(), np.asarray(c.R_max).tobytes(),
            c._rq.tobytes(), c._rp.tobytes())


@pytest.mark.parametrize("compiled", ["switch", "parts", "numpy"])  # (the switch in one kernel, in two, or numpy's)
@pytest.mark.parametrize("seed", range(12))
def test_add_is_the_add_before_through_switch_sequences(seed, compiled, monkeypatch):
    """Switch sequences through add: each switch re-draws the in-edges of a few targets (new keys into the union, some
    against the ranks, so repairs between inserts; now and then a back edge: a cycle, or past the visit limit)."""
    from sandbox.model import kernels

    if compiled != "numpy" and kernels.cert_switch is None:
        pytest.skip("sandbox.model._kernels is not built here")
    if compiled != "switch":
        monkeypatch.setattr(kernels, "cert_switch", None)
    if compiled == "numpy":
        monkeypatch.setattr(kernels, "union_add", None)
        monkeypatch.setattr(kernels, "edges_into", None)
        monkeypatch.setattr(kernels, "coupling_flush", None)  # (the flush: numpy's)
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 40)) if seed % 3 else int(rng.integers(70, 160))
    wi = np.full(n, 2.0)
    wi.flags.writeable = False
    got, ref = CertificateTracker(n, 0.4, 1.2), _BeforeTracker(n, 0.4, 1.2)
    ins = {t: sorted({int(s) for s in rng.integers(0, t, 2)}) if t else [n] for t in range(n)}  # acyclic to start

    def graph():
        src = np.array([s for t in range(n) for s in ins[t]], dtype=np.int64)
        tgt = np.array([t for t in range(n) for _ in ins[t]], dtype=np.int64)
        return Graph(src, tgt, 2.0 / np.bincount(tgt, minlength=n)[tgt])

    g = graph()
    for c in (got, ref):
        c.add(g, wi, None, "g0", True)
    for step in range(80):
        T = np.unique(rng.integers(1, n, int(rng.integers(1, 4)) if rng.random() < 0.8 else 24))  # (> _FEW keys too)
        for t in T.tolist():
            back = rng.random() < (0.03 if seed % 4 else 0.15)  # a source above the target: against, maybe a cycle
            hi = n if back else t
            ins[t] = sorted({int(s) for s in rng.integers(0, hi, int(rng.integers(1, 4)))} - {t}) or [n]
        changed = np.zeros(n + 1, dtype=bool)
        changed[T] = True
        g = graph()
        kw = {}
        if rng.random() < 0.5:  # as IncrementalAnalysis passes them: the changed targets' in-edges known
            at = changed.take(g.tgt).nonzero()[0]
            kw = dict(at=at, T=T, edges=(g.src[at], g.tgt[at], g.w[at]))
        for c in (got, ref):
            c.add(g, wi, changed, f"g{step + 1}", True, **kw)
        assert _state(got) == _state(ref), step
        if got.failed is not None:
            break


def test_the_x_residual_with_the_closed_forms_node_table_is_the_one_from_node_x():
    rng = np.random.default_rng(9)
    for trial in range(60):
        n = int(rng.integers(1, 15))
        lay = NodeLayout(n)
        levels = rng.integers(1, min(n, 3) + 1, n).astype(np.int64)
        m = int(rng.integers(1, 4 * n))
        src = np.where(rng.random(m) < 0.6, rng.integers(0, n, m), rng.integers(n, lay.size, m))
        tgt = rng.integers(0, n, m)
        gx = make_graph(src, tgt, rng.uniform(0.1, 2.0, m), lay.size, canonical=False)
        node_x = rng.normal(0.0, 10.0, lay.size)
        node_x[rng.random(lay.size) < 0.1] = -0.0
        g_xv, C, x_f = np.full(n, 4.0), rng.normal(size=n), rng.normal(size=n)
        cand = node_x[lay.boundary_left(levels)] + g_xv * x_f
        vals = np.array(node_x)
        vals[lay.cars] = cand
        ext = np.array(node_x)
        ext[lay.cars] = 0.0
        inputs = (node_x[n:].tobytes(), g_xv.tobytes(), x_f.tobytes(), levels.tobytes())
        closed = (inputs, cand, float(np.abs(cand).max()), g_xv * x_f, vals, ext)
        out = []
        for c in (closed, None):
            ia = IncrementalAnalysis(lay, ky=0.4, by=1.2, kx=0.4, bx=1.2, W=2.0)
            out.append(ia._x_residual(gx, cand, node_x, g_xv, C, x_f, levels, inputs, c))
        (rhs_a, res_a), (rhs_b, res_b) = out
        assert rhs_a.tobytes() == rhs_b.tobytes() and res_a.tobytes() == res_b.tobytes(), trial


def test_the_x_weights_compared_when_asked_are_the_bytes_taken_every_tick():
    from sandbox.run.theory import TheoryMonitor

    mon = TheoryMonitor.__new__(TheoryMonitor)
    mon._xw = None
    rng = np.random.default_rng(5)
    last = None
    for tick in range(200):
        pick = rng.random()
        if last is not None and pick < 0.3:
            w = last  # the very array (a graph kept)
        elif last is not None and pick < 0.6:
            w = last.copy()  # the same bytes in a new array
            if rng.random() < 0.3 and w.size:
                w[int(rng.integers(w.size))] = rng.choice([-0.0, 0.0, np.nan, 1.0])  # -0.0 vs 0.0: other bytes
        else:
            w = rng.choice([0.5, 1.0, 2.0], int(rng.integers(0, 6)))
        want = last is not None and last.tobytes() == w.tobytes()
        assert mon._same_xw(w) == want, tick
        mon._xw, last = w, w


@pytest.mark.parametrize("compiled", [True, False])  # (the flush by sandbox.model.kernels.coupling_flush, or numpy's)
@pytest.mark.parametrize("seed", range(5))
def test_the_queue_in_flat_buffers_gives_the_per_switch_row_sums(seed, compiled, monkeypatch):
    """The queued deltas in flat buffers (:meth:`CertificateTracker._defer`: grown past their first 4,096 edges, the
    flush halved, reads in between) against :meth:`CertificateTracker._couplings_delta` switch by switch (every row
    summed below 4,096 cars, the touched rows only above: seed 4)."""
    from sandbox.model import kernels
    from sandbox.model.analysis import incremental

    if compiled and kernels.coupling_flush is None:
        pytest.skip("sandbox.model._kernels is not built here")
    if not compiled:
        monkeypatch.setattr(kernels, "coupling_flush", None)
    rng = np.random.default_rng(40 + seed)
    monkeypatch.setattr(incremental, "_QUEUE_SWITCHES", 1000)
    monkeypatch.setattr(incremental, "_FLUSH_CELLS", int(rng.integers(50, 400)) if seed % 2 else 1 << 21)
    n = int(rng.integers(20, 80)) if seed < 4 else 5000
    wi = rng.uniform(0.5, 3.0, n)
    P0 = _local_P0(0.4 * wi, 1.2 * wi)
    lazy, eager = CertificateTracker(n, 0.4, 1.2), CertificateTracker(n, 0.4, 1.2)
    for c in (lazy, eager):
        c.P0 = P0
        c._terms()
        c._rq_v, c._rp_v = np.full(n, 1.0), np.full(n, 2.0)
        c._R = 2.0
    eager._lazy = False
    for step in range(60):
        parts = []
        for _ in range(2):
            m = int(rng.integers(0, 200))
            parts.append((rng.integers(0, n, m), rng.integers(0, n, m), rng.uniform(-2, 2, m)))
        old, new = parts
        if old[0].shape[0] + new[0].shape[0]:
            lazy._defer(old, new)
        top = eager._couplings_delta(old, new)
        if top is not None:
            eager._R = max(eager._R, *top)
        if step > 40 and rng.random() < 0.2:  # (reads after the first 40 switches: the buffers grow before)
            assert lazy.R_max == eager._R
    assert lazy._buf[0].shape[0] > 4096  # (the buffers grew)
    assert np.asarray(lazy.R_max).tobytes() == np.asarray(eager._R).tobytes()
    assert lazy._rq.tobytes() == eager._rq_v.tobytes() and lazy._rp.tobytes() == eager._rp_v.tobytes()


def test_the_compiled_flush_declines_a_non_finite_value_without_writing():
    from sandbox.model import kernels

    if kernels.coupling_flush is None:
        pytest.skip("sandbox.model._kernels is not built here")
    rng = np.random.default_rng(5)
    n, m = 30, 40
    pk = rng.uniform(0.1, 1.0, (4, n)).reshape(-1)  # (the four rows one after the other)
    s, t, w = rng.integers(0, n, 2 * m), rng.integers(0, n, 2 * m), rng.uniform(-2, 2, 2 * m)
    lens = np.array([m, m])
    rq, rp = np.full(n, 1.0), np.full(n, 2.0)
    assert isinstance(kernels.coupling_flush(rq.copy(), rp.copy(), pk, s, t, w, lens, 2.0), float)
    for name, args in (("inf weight", (pk, s, t, np.where(np.arange(2 * m) == 7, np.inf, w), lens, 2.0)),
                       ("NaN in P0", (np.where(np.arange(4 * n) == int(t[3]), np.nan, pk), s, t, w, lens, 2.0)),
                       ("an end beyond the cars", (pk, np.where(np.arange(2 * m) == 0, n, s), t, w, lens, 2.0)),
                       ("lens past the edges", (pk, s, t, w, np.array([m, m + 1]), 2.0)),
                       ("an odd count of parts", (pk, s, t, w, np.array([m]), 2.0)),
                       ("NaN maximum", (pk, s, t, w, lens, float("nan"))),
                       ("P0 of another length", (pk[:-1], s, t, w, lens, 2.0))):
        a, b = rq.copy(), rp.copy()
        assert kernels.coupling_flush(a, b, *args) is None, name
        assert (a == 1.0).all() and (b == 2.0).all(), name
