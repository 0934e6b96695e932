"""The incremental analysis's shortcuts (issue 26) give the very bits of the general code they replace.

:class:`_Reference` is the incremental analysis as it was before the shortcuts, written out here
(the per-edge violation formula, the coupling delta over ``np.unique``'s touched rows, ``np.insert``
into the union, the equilibrium recomputed at every switch, copies of the in-weights). Both run on
the same switching sequences: random one-level graphs with edits that leave the normal case, the
same edges in a new graph object (an X-only switch), the levels changing, and a real switching run's
graphs. After every switch the analyses, the equilibria, the certificate's row sums, union and ranks
and the trackers' state must be bit-identical. The helpers are checked against numpy on their own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import switching_text

from sandbox.model.analysis.axis import AxisAnalysis
from sandbox.model.analysis.equilibrium import Equilibrium, level_gaps, solve_reduced, y_offsets
from sandbox.model.analysis.incremental import (
    _W_TOL,
    AxisTracker,
    CertificateTracker,
    IncrementalAnalysis,
    _changed_targets,
    _sorted_insert,
    _unique_ints,
    _XResidual,
)
from sandbox.model.analysis.spectrum import reduced_laplacian
from sandbox.model.analysis.switching import _local_P0
from sandbox.model.graphs import NodeLayout, laplacian_apply, make_graph
from sandbox.model.laws import formation_offsets

K, B, W, G_Y, G_X, WIDTH = 0.4, 1.2, 2.0, 20.0, 4.0, 40.0


# -- the general code (the analysis before the shortcuts) -------------------------------------------------

class _RefTracker(AxisTracker):
    def _violations(self, s, t, levels):
        lay, n = self.layout, self.n
        car = s < n
        ls = levels[np.minimum(s, n - 1)]
        lt = levels[t]
        if self.axis == "y":
            ok = np.where(car, (ls == lt - 1) & (ls > 0) & (lt > 0), (s == lay.leader) & (lt == 1))
        else:
            bnd = (s >= lay.boundaries.start) & (s < lay.boundaries.stop)
            blv = np.where(s < lay.rights.start, s - lay.boundary_left(0), s - lay.boundary_right(0))
            gap = np.where(car, lt - ls, lt - blv)
            ok = (car | bnd) & ((gap == 0) | (gap == 1))
        return ~ok

    def update(self, g, levels):
        n, size = self.n, self.layout.size
        self.updates += 1
        changed = _changed_targets(self.g, g, size)
        if changed is not None and self.levels is not None and not np.array_equal(levels, self.levels):
            changed = None
        equal = changed is not None and g.equal_split and self.g.equal_split
        if changed is None or not equal:
            self.wi = np.bincount(g.tgt, weights=g.w, minlength=n)[:n]
            sig = np.bincount(g.tgt, weights=g.w * self._node_w[g.src], minlength=n)[:n]
            if changed is not None:
                if self._sig is None:
                    changed = None
                else:
                    changed = changed.copy()
                    changed[:n] |= sig != self._sig
            self._sig = sig
        else:
            self._sig = None
        self.prev_g = self.g
        self.g, self.levels = g, levels
        if changed is None:
            self.full_updates += 1
            self.changed = self.T = self.at = None
            self.off = np.abs(self.wi - self.W) > _W_TOL * max(self.W, 1.0)
            self.n_off = int(np.count_nonzero(self.off))
            viol = self._violations(g.src, g.tgt, levels)
            self.bad = np.bincount(g.tgt[viol], minlength=n)[:n] > 0
            self.n_bad = int(self.bad.sum())
            return
        ct = changed[:n]
        self.changed = changed
        self.T = T = np.flatnonzero(ct)
        self.at = None
        if T.size == 0:
            self.at = np.zeros(0, dtype=np.int64)
            if not equal:
                self.off = np.abs(self.wi - self.W) > _W_TOL * max(self.W, 1.0)
                self.n_off = int(np.count_nonzero(self.off))
            return
        self.at = at = np.flatnonzero(changed[g.tgt])
        s, t = g.src[at], g.tgt[at]
        if equal:
            self.wi = self.wi.copy()
            self.wi[T] = np.bincount(t, weights=g.w[at], minlength=n)[T]
        off_T = np.abs(self.wi[T] - self.W) > _W_TOL * max(self.W, 1.0)
        if equal:
            self.n_off += int(np.count_nonzero(off_T)) - int(np.count_nonzero(self.off[T]))
            self.off[T] = off_T
        else:
            self.off = np.abs(self.wi - self.W) > _W_TOL * max(self.W, 1.0)
            self.n_off = int(np.count_nonzero(self.off))
        viol = self._violations(s, t, levels)
        bad_new = np.zeros(n, dtype=bool)
        bad_new[t[viol]] = True
        self.n_bad += int(bad_new[T].sum()) - int(self.bad[T].sum())
        self.bad[T] = bad_new[T]

    def same(self, g, levels):
        h = self.g
        if h is None or self.levels is None:
            return False
        if h is not g and (h.fp is None or h.fp != g.fp or h.equal_split != g.equal_split
                           or not (np.array_equal(h.tgt, g.tgt) and np.array_equal(h.src, g.src)
                                   and np.array_equal(h.w, g.w))):
            return False
        return levels is self.levels or np.array_equal(levels, self.levels)

    def keep(self, g):
        self.updates += 1
        self.prev_g, self.g = self.g, g
        self.changed = np.zeros(self.layout.size, dtype=bool)
        self.T = self.at = np.zeros(0, dtype=np.int64)


class _RefCertificate(CertificateTracker):
    def _couplings_delta(self, old, new):
        nodes, inv = np.unique(np.concatenate((old[0], old[1], new[0], new[1])), return_inverse=True)
        k = nodes.shape[0]
        rq, rp = self._rq[nodes], self._rp[nodes]
        at = 0
        for (s, t, w), sign in ((old, -1.0), (new, 1.0)):
            m = s.shape[0]
            si, ti = inv[at:at + m], inv[at + m:at + 2 * m]
            at += 2 * m
            P0 = self.P0
            p01, p11 = np.abs(P0[t, 0, 1]), np.abs(P0[t, 1, 1])
            aw = sign * np.abs(w)
            bqq, bqp, bpq, bpp = p01 * self.k * aw, p01 * self.b * aw, p11 * self.k * aw, p11 * self.b * aw
            rq += np.bincount(ti, bqq + bqp, k) + np.bincount(si, bqq + bpq, k)
            rp += np.bincount(ti, bpq + bpp, k) + np.bincount(si, bqp + bpp, k)
        self._rq[nodes], self._rp[nodes] = rq, rp
        return nodes

    def add(self, g, wi, changed, label, new, at=None, T=None, edges=None):
        n = self.n
        if self.failed is not None:
            return
        first = self.Wc is None
        if first:
            self.Wc = wi.copy()
            if n and np.any(self.Wc <= 0):
                self._fail(label, "no in-neighbour")
                return
            self.P0 = _local_P0(self.k * self.Wc, self.b * self.Wc) if n else np.zeros((0, 2, 2))
        whole = changed is None or first
        if whole:
            T = np.arange(n)
            m = np.flatnonzero(g.tgt < n)
        else:
            T = np.flatnonzero(changed[:n])
            m = at if at is not None else np.flatnonzero(changed[g.tgt])
        if T.size:
            spread = np.abs(wi[T] - self.Wc[T])
            bad = spread > _W_TOL * np.maximum(self.Wc[T], 1.0)
            if bad.any():
                self._fail(label, "in-weights change")
                return
        s, t, w = g.src[m], g.tgt[m], g.w[m]
        car = s < n
        s, t, w = s[car], t[car], w[car]
        keys = s * n + t
        u = self.union
        pos = np.searchsorted(u, keys)
        fresh = np.flatnonzero((pos >= u.shape[0]) | (u[np.minimum(pos, max(u.shape[0] - 1, 0))] != keys)) \
            if u.shape[0] else np.arange(keys.shape[0])
        if fresh.size:
            fs, ft = s[fresh], t[fresh]
            add = np.unique(keys[fresh])
            self.union = np.insert(u, np.searchsorted(u, add), add)
            against = np.flatnonzero(self.rank[fs] >= self.rank[ft])
            if first or against.size > max(self.n // 8, 64):
                ok = self._recount()
            else:
                ok = not against.size or self._repair(fs[against].tolist(), ft[against].tolist())
            if not ok:
                self._fail(label, self._cycle_text())
                return
        touched = None
        if whole or self._g is None:
            self._rq[:] = 0.0
            self._rp[:] = 0.0
            self._couplings(s, t, w, 1.0)
        elif T.size:
            o = self._g
            mo = np.flatnonzero(changed[o.tgt])
            mo = mo[o.src[mo] < n]
            touched = self._couplings_delta((o.src[mo], o.tgt[mo], o.w[mo]), (s, t, w))
        else:
            touched = np.zeros(0, dtype=np.int64)
        self._g = g
        if n:
            if touched is None:
                self.R_max = max(self.R_max, float(self._rq.max()), float(self._rp.max()))
            elif touched.size:
                self.R_max = max(self.R_max, float(self._rq[touched].max()), float(self._rp[touched].max()))
        self.graphs += bool(new)


class _Reference(IncrementalAnalysis):
    def __init__(self, layout, **kw):
        super().__init__(layout, **kw)
        self.axes = {a: _RefTracker(a, layout, self.W) for a in ("y", "x")}
        self.certs = {a: _RefCertificate(layout.n_cars, *self.gains[a]) for a in ("y", "x")}

    def _normal_axis(self, axis, levels):
        n, W = self.n, self.W
        k, b = self.gains[axis]
        c = self._normal_const(axis)
        wi = self.axes[axis].wi.copy()
        if self._mu is None:
            self._mu = np.full(n, W, dtype=complex)
        if c.gammas is None:
            c.gammas = np.repeat(c.gamma, n)
        return AxisAnalysis(axis, k, b, W, self._mu, c.gammas, c.margin, None, None, True, c.ren, wi,
                            float(wi.max() - wi.min()), dict(c.checks), levels, c.discrete)

    def equilibrium(self, gy, gx, *, levels, g_y, g_x, C, node_x, v0, x_f):
        n, W, lay = self.n, self.W, self.layout
        g_yv = np.broadcast_to(np.asarray(g_y, dtype=float), (n,))
        g_xv = np.broadcast_to(np.asarray(g_x, dtype=float), (n,))
        detail = []
        uniform = n == 0 or float(g_yv.min()) == float(g_yv.max())
        if self._current("y", gy) and uniform:
            d = levels * (float(g_yv[0]) / W) if n else np.zeros(0)
        else:
            d, why = y_offsets(gy, lay, g_yv)
            if why:
                detail.append(why)
        gap = float(np.mean(g_yv)) / W if n else math.nan
        paper_off = levels * gap
        gaps = self._level_gaps(d, levels)
        x = None
        Cv = np.asarray(C, dtype=float)
        if self._current("x", gx):
            cand = node_x[lay.boundary_left(np.maximum(levels, 1))] + g_xv * x_f
            rhs, res = self._x_residual(gx, cand, node_x, g_xv, Cv, x_f, levels)
            scale = max(float(np.abs(rhs).max(initial=0.0)), 1.0)
            if float(np.abs(res).max(initial=0.0)) <= 1e-8 * scale * max(1.0, float(np.abs(cand).max(initial=0.0))):
                x = cand
        else:
            rhs = g_xv * Cv + self._x_inputs(gx, node_x)
        if x is None:
            x = solve_reduced(reduced_laplacian(gx, n), rhs)
        if x is None:
            detail.append("L~^x is singular: no unique X equilibrium")
        paper_x = g_xv * x_f
        return Equilibrium(d, paper_off, gaps, gap, x, paper_x, float(v0), levels, "; ".join(detail))

    def _level_gaps(self, d, levels):
        if d is None:
            return []
        c = self._ygaps
        if c is not None and c[1].shape == d.shape and np.array_equal(c[0], levels) and np.array_equal(c[1], d):
            return list(c[2])
        gaps = level_gaps(d, levels)
        self._ygaps = (levels.copy(), d.copy(), tuple(gaps))
        return gaps

    def _x_residual(self, gx, cand, node_x, g_xv, C, x_f, levels, *_):
        n, tr = self.n, self.axes["x"]
        inputs = (node_x[n:].tobytes(), g_xv.tobytes(), x_f.tobytes(), levels.tobytes())
        c = self._xeq
        src_sum = lap = None
        if c is not None and c.inputs == inputs:
            if c.g is gx:
                src_sum, lap = c.src_sum, c.lap
            elif tr.g is gx and tr.at is not None and c.g is tr.prev_g:
                T, at = tr.T, tr.at
                src_sum, lap = c.src_sum, c.lap
                if T.size:
                    s, t, w = gx.src[at], gx.tgt[at], gx.w[at]
                    src_sum, lap = src_sum.copy(), lap.copy()
                    b = s >= n
                    src_sum[T] = np.bincount(t[b], weights=w[b] * node_x[s[b]], minlength=n)[T]
                    vs = np.where(s < n, cand[np.minimum(s, n - 1)], node_x[s])
                    lap[T] = np.bincount(t, weights=w * (cand[t] - vs), minlength=n)[T]
        if lap is None:
            src_sum = self._x_inputs(gx, node_x)
            vals = np.array(node_x, dtype=float)
            vals[self.layout.cars] = cand
            lap = laplacian_apply(gx, vals, n)
        self._xeq = _XResidual(gx, inputs, src_sum, lap)
        gC = g_xv * C
        return gC + src_sum, lap - gC


# -- comparing bits -----------------------------------------------------------------------------------------

def _same(a, b) -> bool:
    """Equal values, dtypes and signs of zero (None and NaN included)."""
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    return (a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
            and np.array_equal(np.signbit(a.real) if a.dtype.kind in "fc" else a,
                               np.signbit(b.real) if b.dtype.kind in "fc" else b))


def _assert_same_state(got: IncrementalAnalysis, ref: IncrementalAnalysis, pg, pr) -> None:
    for axis in ("y", "x"):
        a, r = getattr(pg, axis), getattr(pr, axis)
        for f in ("axis", "k", "b", "W", "margin", "margin_direct", "residual", "acyclic", "in_weight_spread"):
            x, y = getattr(a, f), getattr(r, f)
            assert x == y or (x != x and y != y), (axis, f)
        for f in ("laplacian_eigenvalues", "gamma_eigenvalues", "in_weight", "levels"):
            assert _same(getattr(a, f), getattr(r, f)), (axis, f)
        assert {k: (c.holds, c.detail, c.cars) for k, c in a.assumptions.items()} == \
            {k: (c.holds, c.detail, c.cars) for k, c in r.assumptions.items()}
        tg, tr = got.axes[axis], ref.axes[axis]
        for f in ("wi", "off", "bad", "rank", "T", "at", "changed"):
            assert _same(getattr(tg, f), getattr(tr, f)), (axis, f)
        assert (tg.n_off, tg.n_bad, tg.acyclic, tg.updates, tg.full_updates) == \
            (tr.n_off, tr.n_bad, tr.acyclic, tr.updates, tr.full_updates)
        cg, cr = got.certs[axis], ref.certs[axis]
        for f in ("_rq", "_rp", "union", "rank", "Wc", "P0"):
            assert _same(getattr(cg, f), getattr(cr, f)), (axis, f)
        assert (cg.R_max, cg.graphs, cg.failed is None, cg.first_uncovered) == \
            (cr.R_max, cr.graphs, cr.failed is None, cr.first_uncovered)
        assert cg._g is cr._g
    eg, er = pg.eq, pr.eq
    for f in ("y_offset_m", "paper_offset_m", "x_m", "paper_x_m", "levels"):
        assert _same(getattr(eg, f), getattr(er, f)), f
    assert eg.level_gaps_m == er.level_gaps_m and eg.detail == er.detail
    assert _same(eg.paper_gap_m, er.paper_gap_m) and eg.v_mps == er.v_mps
    assert (got.fast, got.full, got.analysed) == (ref.fast, ref.full, ref.analysed)


# -- random switching sequences ----------------------------------------------------------------------------

class _Formation:
    """Random one-level graphs over ``levels x per`` cars (sources: the level above, the own level, boundary
    nodes), with edits of a few targets' in-edges; W / in-degree declared as the equal split or not."""

    def __init__(self, rng, levels: int, per: int, equal: bool):
        self.rng, self.per, self.equal = rng, per, equal
        n = self.n = levels * per
        self.lay = NodeLayout(n)
        self.levels = np.repeat(np.arange(1, levels + 1), per)
        self.ids = np.arange(1, n + 1)
        self.xf = np.tile(np.arange(1, per + 1, dtype=float), levels)
        self.y_in = {i: self._y(i) for i in range(n)}
        self.x_in = {i: self._x(i) for i in range(n)}

    def _y(self, i):
        lv = self.levels[i]
        if lv == 1:
            return [self.lay.leader]
        above = np.flatnonzero(self.levels == lv - 1)
        return sorted(self.rng.choice(above, size=self.rng.integers(1, min(3, above.size) + 1), replace=False))

    def _x(self, i):
        lv, pos = self.levels[i], i % self.per
        cands = [int(j) for j in np.flatnonzero(self.levels == lv) if j % self.per < pos]
        if lv > 1:
            cands += [int(j) for j in np.flatnonzero(self.levels == lv - 1)]
        if pos == 0:
            return [self.lay.boundary_left(int(lv))] + [c for c in cands if self.rng.random() < 0.3]
        pick = [c for c in cands if self.rng.random() < 0.5] or [cands[-1]]
        if self.rng.random() < 0.3:
            pick.append(self.lay.boundary_left(int(lv)))
        return pick

    def edit(self, k: int, axis: str | None = None):
        for i in self.rng.choice(self.n, size=k, replace=False):
            if axis == "y" or (axis is None and self.rng.random() < 0.5):
                self.y_in[int(i)] = self._y(int(i))
            else:
                self.x_in[int(i)] = self._x(int(i))

    def graph(self, ins, unequal=frozenset(), shuffle=False):
        src = np.array([s for t in range(self.n) for s in ins[t]], dtype=np.int64)
        tgt = np.array([t for t in range(self.n) for _ in ins[t]], dtype=np.int64)
        if shuffle:
            order = self.rng.permutation(src.shape[0])
            src, tgt = src[order], tgt[order]
        w = W / np.bincount(tgt, minlength=self.n)[tgt]
        for t in unequal:
            w[tgt == t] *= 1.5
        return make_graph(src, tgt, w, self.lay.size, canonical=False, equal_split=self.equal and not unequal)

    def inputs(self, gx, levels, wall=0.0):
        lay = self.lay
        node_x = np.full(lay.size, wall)
        node_x[lay.rights] = wall + WIDTH
        xf_nodes = np.zeros(lay.size)
        xf_nodes[lay.cars] = self.xf
        xf_nodes[lay.rights] = WIDTH / G_X
        return dict(levels=levels, g_y=G_Y, g_x=G_X, C=formation_offsets(gx, xf_nodes, self.n), node_x=node_x,
                    v0=1.0, x_f=self.xf)


@pytest.mark.parametrize("equal", [True, False])
@pytest.mark.parametrize("seed, rows", [(0, 4096), (1, 0)])
def test_switching_sequences_give_the_bits_of_the_general_code(seed, rows, equal, monkeypatch):
    from sandbox.model.analysis import incremental

    monkeypatch.setattr(incremental, "_WHOLE_ROWS", rows)  # the coupling delta over every row, or the touched
    rng = np.random.default_rng(seed)
    f = _Formation(rng, levels=4, per=5, equal=equal)
    kw = dict(ky=K, by=B, kx=K, bx=B, W=W, dt_s=0.05, substeps=2)
    got, ref = IncrementalAnalysis(f.lay, **kw), _Reference(f.lay, **kw)
    n = f.n
    levels = f.levels.copy()
    gy = f.graph(f.y_in)
    for tick in range(40):
        step = tick % 10
        unequal = {int(rng.integers(n))} if step == 3 else set()
        y_in, x_in = dict(f.y_in), dict(f.x_in)
        if step == 5:  # an edge over two levels (A5 fails) ...
            t = int(np.flatnonzero(f.levels == 3)[0])
            y_in[t] = sorted(set(y_in[t]) | {f.lay.leader})
        if step == 7:  # ... a lateral cycle ...
            a, b = np.flatnonzero(f.levels == 2)[1:3]
            x_in[int(a)] = sorted(set(x_in[int(a)]) | {int(b)})
            x_in[int(b)] = sorted(set(x_in[int(b)]) | {int(a)})
        if step == 8:  # ... the levels as a new array with other values (a car counted one level down) ...
            levels = f.levels.copy()
            levels[int(rng.integers(n))] += 1
        elif step == 9:  # ... and back, as another new array with the same values as before
            levels = f.levels.copy()
        if step in (1, 6):  # an X-only switch: the Y graph's edges again, in a new object (and a new order)
            gy = f.graph(y_in, shuffle=step == 6)
        else:
            gy = f.graph(y_in, unequal)
        gx = f.graph(x_in)
        inputs = f.inputs(gx, levels, wall=3.0 if tick >= 30 else 0.0)
        pg = got.analyse(gy, gx, f.ids, full=tick == 0, label=f"tick {tick}", **inputs)
        pr = ref.analyse(gy, gx, f.ids, full=tick == 0, label=f"tick {tick}", **inputs)
        _assert_same_state(got, ref, pg, pr)
        # An impulse alone (the targets jump, the graphs stay): the equilibrium again on the same graphs.
        jumped = dict(inputs, g_y=G_Y * 1.5 if step == 4 else G_Y, x_f=f.xf * (1.1 if step == 2 else 1.0))
        eg = got.equilibrium(gy, gx, **jumped)
        er = ref.equilibrium(gy, gx, **jumped)
        assert all(_same(getattr(eg, k), getattr(er, k)) for k in ("y_offset_m", "paper_offset_m", "x_m", "paper_x_m"))
        assert eg.level_gaps_m == er.level_gaps_m
        f.edit(int(rng.integers(1, 4)), axis="x" if step in (1, 6) else None)
    assert got.fast["x"] > 10 and got.full["x"] + got.full["y"] > 2  # both paths were taken


def test_a_switching_runs_graphs_give_the_bits_of_the_general_code():
    from sandbox.io.scenario import parse_scenario
    from sandbox.run.tick import simulate

    # The switching workload of benchmarks/bench.py, small: the X graph switches on most ticks.
    text = switching_text("switching_exact", duration_s=2.0, road_width_m=48, levels=11, per_level=11)
    scn = parse_scenario(text, "<switching_exact>")

    class Both:
        """Analyses every tick's graphs with both analyses, as the theory monitor would at a switch."""

        def __init__(self):
            self.got = self.ref = None
            self.ticks = 0

        def on_tick(self, v):
            lay = v.layout
            if self.got is None:
                kw = dict(ky=0.4, by=1.2, kx=0.4, bx=1.2, W=2.0, dt_s=0.05, substeps=1)
                self.got, self.ref = IncrementalAnalysis(lay, **kw), _Reference(lay, **kw)
            inputs = dict(levels=v.sensed.levels, g_y=v.g_y, g_x=v.g_x, C=v.C, node_x=v.node_x, v0=v.leader_vy,
                          x_f=v.node_xf[lay.cars])
            pg = self.got.analyse(v.sensed.y, v.sensed.x, v.ids, full=self.ticks == 0, **inputs)
            pr = self.ref.analyse(v.sensed.y, v.sensed.x, v.ids, full=self.ticks == 0, **inputs)
            _assert_same_state(self.got, self.ref, pg, pr)
            self.ticks += 1

        def summary(self):
            return {}

    both = Both()
    out = simulate(scn, observers=[both])
    assert both.ticks == out.ticks + 1 and out.switches["x"] >= 5
    assert both.got.fast["x"] >= 5


def test_the_level_table_equals_the_per_edge_formula():
    rng = np.random.default_rng(2)
    for trial in range(60):
        n = int(rng.integers(1, 12))
        lay = NodeLayout(n, n_obstacles=int(rng.integers(0, 3)), n_virtual=int(rng.integers(0, 3)))
        levels = rng.integers(0, 4, n)  # level 0: a car no one levelled
        m = int(rng.integers(0, 40))
        s, t = rng.integers(0, lay.size, m), rng.integers(0, n, m)
        for axis in ("y", "x"):
            got, ref = AxisTracker(axis, lay, W), _RefTracker(axis, lay, W)
            assert np.array_equal(got._violations(s, t, levels), ref._violations(s, t, levels))
            levels2 = levels.copy()  # a new levels array: a new table
            levels2[0] = 3 - levels2[0]
            assert np.array_equal(got._violations(s, t, levels2), ref._violations(s, t, levels2))


@pytest.mark.parametrize("rows", [4096, 0])
def test_the_coupling_delta_equals_two_couplings_calls(rows, monkeypatch):
    from sandbox.model.analysis import incremental

    monkeypatch.setattr(incremental, "_WHOLE_ROWS", rows)  # every row, or only the touched ones
    rng = np.random.default_rng(4)
    for trial in range(40):
        n = int(rng.integers(2, 30))
        cert = CertificateTracker(n, K, B)
        wi = rng.uniform(0.5, 3.0, n)
        cert.P0 = _local_P0(K * wi, B * wi)
        cert._rq, cert._rp = rng.uniform(0, 5, n), rng.uniform(0, 5, n)
        rq, rp = cert._rq.copy(), cert._rp.copy()

        def edges():
            m = int(rng.integers(0, 3 * n))
            return rng.integers(0, n, m), rng.integers(0, n, m), rng.uniform(-2, 2, m) * (rng.random(m) < 0.9)

        old, new = edges(), edges()
        cert._couplings_delta(old, new)
        ref = CertificateTracker(n, K, B)
        ref.P0, ref._rq, ref._rp = cert.P0, rq, rp
        ref._couplings(*old, -1.0)
        ref._couplings(*new, 1.0)
        assert _same(cert._rq, ref._rq) and _same(cert._rp, ref._rp)


def test_the_union_helpers_equal_numpy():
    rng = np.random.default_rng(6)
    for trial in range(200):
        u = np.unique(rng.integers(0, 500, int(rng.integers(0, 60))))
        keys = rng.integers(0, 500, int(rng.integers(0, 8)))
        add = _unique_ints(keys)
        assert _same(add, np.unique(keys))
        add = add[~np.isin(add, u)]
        assert _same(_sorted_insert(u, add), np.insert(u, np.searchsorted(u, add), add))


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_twins_held_command_map_gives_the_bits_of_the_general_formula(substeps):
    from sandbox.model.ideal import AxisTwin

    f = _Formation(np.random.default_rng(7), levels=3, per=4, equal=True)
    n, lay, rng = f.n, f.lay, np.random.default_rng(8)
    twin = AxisTwin(rng.normal(size=n), rng.normal(size=n), K, B, 0.05, substeps, exact_limit=0)
    q, p = twin.q.copy(), twin.p.copy()
    dt, m = 0.05, substeps
    c = dt * dt * (m - 1) / (2 * m)
    for tick in range(30):
        g = f.graph(f.y_in if tick % 2 else f.x_in)
        q_nodes, p_nodes = rng.normal(size=lay.size), rng.normal(size=lay.size)
        h = np.where(rng.random(n) < 0.2, -0.0, -G_Y * rng.random(n))
        twin.step(g, q_nodes, p_nodes, h)
        u = K * q_nodes + B * p_nodes  # the general formula, as the twin had it
        u[:n] = K * q + B * p
        a = -laplacian_apply(g, u, n) + K * h
        q, p = q + dt * p + c * a, p + dt * a
        assert _same(twin.q, q) and _same(twin.p, p), tick
        f.edit(2)


def test_reach_by_one_search_equals_the_frontier_search():
    import scipy.sparse as sp

    from sandbox.model.analysis.assumptions import _reach
    from sandbox.model.graphs import Graph

    def frontier(g, n_nodes, roots):  # the general code: one sparse-row slice per hop
        seen = np.zeros(n_nodes, dtype=bool)
        seen[roots] = True
        if g.n_edges == 0:
            return seen
        A = sp.csr_matrix((np.ones(g.n_edges), (g.src, g.tgt)), shape=(n_nodes, n_nodes))
        front = np.asarray(roots, dtype=np.int64)
        while front.size:
            nxt = np.unique(A[front].indices)
            nxt = nxt[~seen[nxt]]
            seen[nxt] = True
            front = nxt
        return seen

    rng = np.random.default_rng(11)
    for trial in range(150):
        n_nodes = int(rng.integers(1, 40))
        m = int(rng.integers(0, 3 * n_nodes))
        g = Graph(rng.integers(0, n_nodes, m), rng.integers(0, n_nodes, m), np.ones(m))
        roots = rng.integers(0, n_nodes, int(rng.integers(0, 4)))
        assert np.array_equal(_reach(g, n_nodes, roots), frontier(g, n_nodes, roots))
