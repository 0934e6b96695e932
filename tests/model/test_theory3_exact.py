"""The theory's third pass of shortcuts (issue 26) gives the very bits of the general code it replaces.

* The certificate's queued coupling deltas (:meth:`CertificateTracker._flush`: many switches' row sums in a few
  passes) against the per-switch delta (:meth:`CertificateTracker._couplings_delta` and its running maximum),
  on random sequences: negative gains (the old edges' terms positive), rows touched by both parts of a switch,
  switches without edges, reads in between, the queue halved, every row or the touched ones, non-finite terms.
* The in-weight check over every car (:meth:`CertificateTracker._weights_ok`) against the changed targets' check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sandbox.model.analysis import incremental
from sandbox.model.analysis.incremental import CertificateTracker
from sandbox.model.analysis.switching import _local_P0
from sandbox.model.graphs import Graph


def _bits(a) -> bytes:
    return np.asarray(a, dtype=float).tobytes()


def _pair(rng, n: int, k: float, b: float, inf: bool = False):
    """Two trackers on the same P0 and row sums: one queues its deltas, the other applies each at once."""
    wi = rng.uniform(0.5, 3.0, n)
    P0 = _local_P0(abs(k) * wi, abs(b) * wi)
    if inf:
        P0[int(rng.integers(n)), 0, 1] = math.inf
    out = []
    for lazy in (True, False):
        c = CertificateTracker(n, k, b)
        c.P0 = P0
        c._terms()
        c._lazy = c._lazy and lazy
        out.append(c)
    rq, rp = rng.uniform(0, 5, n), rng.uniform(0, 5, n)
    for c in out:
        c._rq_v, c._rp_v = rq.copy(), rp.copy()
        c._R = float(max(rq.max(), rp.max()))  # (as after a whole graph: every row in the maximum)
    return out


def _edges(rng, n: int, hot: np.ndarray, inf: bool = False):
    m = int(rng.integers(0, 12)) if rng.random() > 0.1 else 0
    pick = lambda: np.where(rng.random(m) < 0.5, rng.choice(hot, m), rng.integers(0, n, m))  # noqa: E731
    w = rng.uniform(-2, 2, m) * (rng.random(m) < 0.9)  # (zero weights too)
    if inf and m and rng.random() < 0.2:
        w[int(rng.integers(m))] = rng.choice([math.inf, -math.inf, math.nan, 1e308])
    return pick().astype(np.int64), pick().astype(np.int64), w


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # (inf - inf in both)
@pytest.mark.parametrize("rows", [4096, 0])
def test_queued_coupling_deltas_equal_the_per_switch_delta(rows, monkeypatch):
    monkeypatch.setattr(incremental, "_WHOLE_ROWS", rows)  # the per-switch delta over every row, or the touched
    rng = np.random.default_rng(26)
    for trial in range(60):
        n = int(rng.integers(1, 40))
        k, b = float(rng.uniform(0.1, 2)), float(rng.uniform(0.1, 2))
        if trial % 4 == 1:
            k = -k  # negative gains: removing an edge raises a row, the value between parts is no result
        if trial % 6 == 2:
            monkeypatch.setattr(incremental, "_FLUSH_CELLS", int(rng.integers(1, 40)))  # the queue halved
        else:
            monkeypatch.setattr(incremental, "_FLUSH_CELLS", 1 << 21)
        monkeypatch.setattr(incremental, "_QUEUE_SWITCHES", int(rng.integers(1, 50)))
        lazy, eager = _pair(rng, n, k, b, inf=trial % 10 == 9)
        assert lazy._lazy == (trial % 10 != 9)  # (an infinite P0 entry: no queue)
        hot = rng.integers(0, n, 3)
        inf = trial % 10 == 7  # non-finite terms in the queue: replayed one switch at a time
        for _ in range(int(rng.integers(1, 120))):
            old, new = _edges(rng, n, hot, inf), _edges(rng, n, hot, inf)
            if rng.random() < 0.3:  # the same edges leave and come back (a row touched by both parts)
                new = (old[0].copy(), old[1].copy(), old[2] * rng.uniform(0.5, 1.5))
            if old[0].shape[0] + new[0].shape[0]:
                lazy._defer(old, new)
            top = eager._couplings_delta(old, new)
            if top is not None:
                eager._R = max(eager._R, *top)
            if rng.random() < 0.05:  # a read in between applies the queue
                assert lazy.R_max == eager._R
        assert _bits(lazy.R_max) == _bits(eager._R)
        assert _bits(lazy._rq) == _bits(eager._rq_v) and _bits(lazy._rp) == _bits(eager._rp_v), trial


def test_queued_deltas_through_add_equal_the_per_switch_add():
    """Whole graphs and switches through :meth:`CertificateTracker.add`: the certificate read at the end only."""
    rng = np.random.default_rng(3)
    for trial in range(20):
        n = int(rng.integers(2, 30))
        trackers = [CertificateTracker(n, 0.4, 1.2), CertificateTracker(n, 0.4, 1.2)]
        wi = np.full(n, 2.0)
        wi.flags.writeable = False
        graphs = []
        for step in range(60):
            # A DAG over the cars in index order (the union stays acyclic), every car some in-edge.
            m = 3 * n
            tgt = rng.integers(1, n, m)
            src = (rng.random(m) * tgt).astype(np.int64)
            tgt = np.concatenate((tgt, [0]))
            src = np.concatenate((src, [n]))  # car 0 from a non-car node
            graphs.append(Graph(src.astype(np.int64), tgt.astype(np.int64), rng.uniform(0.1, 1.0, m + 1)))
        masks = []
        for step in range(len(graphs)):
            changed = None if step in (0, 30) else np.ones(n + 1, dtype=bool)
            if changed is not None:
                changed[rng.integers(0, n, 3)] = False  # (targets left out: the deltas still the same for both)
            masks.append(changed)
        for c, lazy in zip(trackers, (True, False)):
            for step, g in enumerate(graphs):
                c.add(g, wi, masks[step], f"g{step}", True)
                if not lazy:
                    c._lazy = False
        a, r = trackers
        assert a.failed is None and r.failed is None
        assert _bits(a.R_max) == _bits(r.R_max)
        assert _bits(a._rq) == _bits(r._rq) and _bits(a._rp) == _bits(r._rp)
        assert a.certificate().as_dict() == r.certificate().as_dict()


def test_the_whole_in_weight_check_decides_as_the_changed_targets_check():
    rng = np.random.default_rng(5)
    for trial in range(200):
        n = int(rng.integers(1, 30))
        c = CertificateTracker(n, 0.4, 1.2)
        Wc = rng.uniform(0.5, 3.0, n)
        c.add(Graph(np.full(n, n, dtype=np.int64), np.arange(n, dtype=np.int64), Wc), Wc, None, "g0", True)
        if c.failed is not None:
            continue
        wi = Wc.copy()
        off = rng.integers(0, n, int(rng.integers(0, 3)))
        wi[off] += rng.choice([1e-12, 1e-6, 0.5, math.nan], off.shape[0])
        wi.flags.writeable = bool(trial % 5 == 0)
        T = np.unique(rng.integers(0, n, int(rng.integers(1, n + 1))))
        bad = np.abs(wi[T] - Wc[T]) > incremental._W_TOL * np.maximum(Wc[T], 1.0)
        if c._weights_ok(wi):  # the shortcut says every car is fine: so is every changed target
            assert not bad.any()
            assert c._weights_ok(wi) and (c._wi_ok is wi)
        else:
            assert wi.flags.writeable or (np.abs(wi - Wc) > incremental._W_TOL * np.maximum(Wc, 1.0)).any()


# -- the equilibrium solved when first read ------------------------------------------------------------------

def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _same_eq(e, r) -> bool:
    return (all(_same(getattr(e, f), getattr(r, f)) for f in ("y_offset_m", "paper_offset_m", "x_m", "paper_x_m",
                                                              "levels"))
            and _bits(e.level_gaps_m) == _bits(r.level_gaps_m) and _bits(e.paper_gap_m) == _bits(r.paper_gap_m)
            and _bits(e.v_mps) == _bits(r.v_mps) and e.detail == r.detail)


@pytest.mark.parametrize("which", ["switching", "multi_level_influence", "paper_obstacle", "unequal_weights",
                                   "paper_lane_change"])
def test_the_lazy_equilibrium_is_the_eager_one_read_later(which):
    """Every tick's graphs analysed twice (as the theory monitor does at a switch): the lazy pair's equilibrium,
    read 0-3 ticks later in a random order (the run refilling its node arrays in between, the trackers moving
    on), bit for bit the equilibrium analysed at once."""
    from pathlib import Path

    from conftest import switching_text

    from sandbox.io.scenario import load_scenario, parse_scenario
    from sandbox.model.analysis.incremental import IncrementalAnalysis, _LazyPair
    from sandbox.run.tick import simulate

    if which == "switching":
        scn = parse_scenario(switching_text("lazy_eq", duration_s=2.0, road_width_m=48, levels=11, per_level=11))
    else:
        root = Path(__file__).resolve().parents[2]
        scn = load_scenario(root / "scenarios" / f"{which}.yaml", ["time.duration_s=6"])
    rng = np.random.default_rng(11)

    class Both:
        def __init__(self):
            self.lazy = self.eager = None
            self.pending: list = []
            self.checked = self.ticks = 0

        def on_tick(self, v):
            lay = v.layout
            if self.lazy is None:
                lw = scn.laws
                kw = dict(ky=lw.y.k, by=lw.y.b, kx=lw.x.k, bx=lw.x.b, W=lw.W, dt_s=scn.time.dt_s,
                          substeps=scn.time.substeps)
                self.lazy, self.eager = IncrementalAnalysis(lay, **kw), IncrementalAnalysis(lay, **kw)
            inputs = dict(levels=v.sensed.levels, g_y=v.g_y, g_x=v.g_x, C=v.C, node_x=v.node_x, v0=v.leader_vy,
                          x_f=v.node_xf[lay.cars])
            full = self.ticks == 0
            mine = {k: np.array(a, dtype=float) for k, a in inputs.items() if k in ("g_y", "g_x", "C", "node_x", "x_f")}
            pl = self.lazy.analyse(v.sensed.y, v.sensed.x, v.ids, full=full, lazy_eq=True, **{**inputs, **mine})
            for a in mine.values():  # (what the run refills in place: the lazy pair must have copied it)
                a.fill(np.nan)
            pe = self.eager.analyse(v.sensed.y, v.sensed.x, v.ids, full=full, **inputs)
            assert pl.y is not None and isinstance(pl, _LazyPair) != full
            self.pending.append((self.ticks + int(rng.integers(0, 4)), pl, pe.eq))
            due = [p for p in self.pending if p[0] <= self.ticks]
            self.pending = [p for p in self.pending if p[0] > self.ticks]
            for _, pl_, eq in sorted(due, key=lambda p: rng.random()):
                assert _same_eq(pl_.eq, eq) and pl_.eq is pl_.eq
                self.checked += 1
            self.ticks += 1

        def summary(self):
            return {}

    both = Both()
    simulate(scn, observers=[both])
    for _, pl, eq in both.pending:
        assert _same_eq(pl.eq, eq)
    assert both.checked >= 20


# -- the first X graph's levels, shared by the certificate and the string figures -----------------------------

def test_the_certificates_first_levels_give_car_depths_result():
    """:func:`car_depths` of a graph from the levels the certificate's first recount made of its car edges (the
    string figures' chain outwards from the wall), on random graphs with and without cycles and boundary sources."""
    from sandbox.model.analysis.assumptions import car_depths

    rng = np.random.default_rng(8)
    seen = {"cyclic": 0, "acyclic": 0}
    for trial in range(150):
        n = int(rng.integers(1, 25))
        m = int(rng.integers(1, 4 * n))
        tgt = rng.integers(0, n, m)
        if trial % 3:  # a DAG over the cars (sources with a lower index) and non-car sources
            src = np.where(rng.random(m) < 0.7, (rng.random(m) * tgt).astype(np.int64), n + rng.integers(0, 3, m))
        else:
            src = rng.integers(0, n + 3, m)
        keys = np.unique(src * (n + 3) + tgt)  # (a graph's edges are a set)
        src, tgt = keys // (n + 3), keys % (n + 3)
        order = rng.permutation(keys.shape[0])
        g = Graph(src[order].astype(np.int64), tgt[order].astype(np.int64), rng.uniform(0.1, 1, keys.shape[0]))
        c = CertificateTracker(n, 0.4, 1.2)
        wi = np.bincount(g.tgt, weights=g.w, minlength=n)[:n] + 1.0
        c.add(g, wi, None, "g", True)
        depth, _ = car_depths([g], n)
        if c.first_levels is None:  # (no car-to-car edge: car_depths' zeros)
            assert depth is not None and not depth.any()
            continue
        assert c.first_levels[0] is g
        lv = c.first_levels[1]
        mine = lv - 1 if lv.all() else None
        assert (mine is None) == (depth is None)
        seen["cyclic" if depth is None else "acyclic"] += 1
        if depth is not None:
            assert mine.dtype == depth.dtype and mine.tobytes() == depth.tobytes()
    assert min(seen.values()) >= 10


def test_the_live_monitors_first_figures_with_the_shared_levels_equal_the_general_ones():
    from conftest import switching_text

    from sandbox.io.scenario import parse_scenario
    from sandbox.model.analysis.scenario import delay_string_saturation
    from sandbox.run.theory import TheoryMonitor
    from sandbox.run.tick import simulate

    scn = parse_scenario(switching_text("figures3", duration_s=0.2, road_width_m=48, levels=11, per_level=11))
    seen = {}

    class Monitor(TheoryMonitor):
        def _first_figures(self, view, pair):
            got = super()._first_figures(view, pair)
            ref = delay_string_saturation(self.laws, self.time, self.fleet, view.sensed, pair, view.layout.n_cars)
            seen["shared"] = self.inc.certs["x"].first_levels is not None
            seen["same"] = repr(got) == repr(ref)
            return got

    simulate(scn, observers=[Monitor(scn.laws, scn.time, delays=scn.delays)])
    assert seen == {"shared": True, "same": True}
