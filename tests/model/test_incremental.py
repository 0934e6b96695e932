"""The incremental analysis of every switch against the full analysis (the reference), and the twin's map.

Random one-level graph sequences with random edits (and edits that leave the normal case:
unequal weights, cycles, edges over two levels) are analysed both ways: the equilibria agree to
round-off, the assumption statuses and the margins agree, and the certificate's verdict equals
:func:`common_lyapunov` over every distinct graph so far. The discrete figures are checked against
the eigenvalues of the whole formation's per-tick matrix, and the twin's per-tick map against a
direct iteration of the simulator's substeps.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import switching_text

from sandbox.model.analysis import analyse_pair, common_lyapunov, equilibrium
from sandbox.model.analysis.incremental import IncrementalAnalysis
from sandbox.model.graphs import NodeLayout, laplacian_apply, make_graph
from sandbox.model.ideal import AxisTwin
from sandbox.model.laws import formation_offsets

K, B, W, G_Y, G_X, WIDTH = 0.4, 1.2, 2.0, 20.0, 4.0, 40.0
DT, SUBSTEPS = 0.05, 2


class Formation:
    """Random one-level graphs over ``levels x per`` cars, and random edits of their in-edges."""

    def __init__(self, rng, levels: int, per: int, declare_equal: bool = False):
        self.rng, self.per = rng, per
        self.declare_equal = declare_equal
        """Graphs with W / in-degree on every target say so (Graph.equal_split, as sensing's), so the
        trackers sum only the changed targets' in-edges."""
        n = self.n = levels * per
        self.lay = NodeLayout(n)
        self.levels = np.repeat(np.arange(1, levels + 1), per)
        self.ids = np.arange(1, n + 1)
        self.xf = np.tile(np.arange(1, per + 1, dtype=float), levels)
        self.y_in = {i: self._y_sources(i) for i in range(n)}
        self.x_in = {i: self._x_sources(i) for i in range(n)}
        self.weights: dict[int, np.ndarray] = {}

    def _y_sources(self, i: int) -> list[int]:
        lv = self.levels[i]
        if lv == 1:
            return [self.lay.leader]
        above = np.flatnonzero(self.levels == lv - 1)
        return sorted(self.rng.choice(above, size=self.rng.integers(1, min(3, above.size) + 1), replace=False))

    def _x_sources(self, i: int) -> list[int]:
        lv = self.levels[i]
        pos = i % self.per
        cands = [int(j) for j in np.flatnonzero(self.levels == lv) if j % self.per < pos]
        if lv > 1:
            cands += [int(j) for j in np.flatnonzero(self.levels == lv - 1)]
        if pos == 0:
            return [self.lay.boundary_left(int(lv))] + ([c for c in cands if self.rng.random() < 0.3])
        pick = [c for c in cands if self.rng.random() < 0.5] or [cands[-1]]
        if self.rng.random() < 0.3:
            pick.append(self.lay.boundary_left(int(lv)))
        return pick

    def edit(self, k: int) -> None:
        for i in self.rng.choice(self.n, size=k, replace=False):
            if self.rng.random() < 0.5:
                self.y_in[int(i)] = self._y_sources(int(i))
            else:
                self.x_in[int(i)] = self._x_sources(int(i))

    def graph(self, ins: dict, unequal: set = frozenset()):
        src = np.array([s for t in range(self.n) for s in ins[t]], dtype=np.int64)
        tgt = np.array([t for t in range(self.n) for _ in ins[t]], dtype=np.int64)
        deg = np.bincount(tgt, minlength=self.n)
        w = W / deg[tgt]
        for t in unequal:
            w[tgt == t] *= 1.5
        return make_graph(src, tgt, w, self.lay.size, canonical=False,
                          equal_split=self.declare_equal and not unequal)

    def nodes(self, gx):
        lay = self.lay
        node_x = np.zeros(lay.size)
        node_x[lay.rights] = WIDTH
        xf_nodes = np.zeros(lay.size)
        xf_nodes[lay.cars] = self.xf
        xf_nodes[lay.rights] = WIDTH / G_X
        return node_x, formation_offsets(gx, xf_nodes, self.n)


def _compare(inc: IncrementalAnalysis, f: Formation, gy, gx, seen_y, seen_x, tick: int):
    node_x, C = f.nodes(gx)
    kw = dict(levels=f.levels, g_y=G_Y, g_x=G_X, C=C, node_x=node_x, v0=1.0, x_f=f.xf)
    fast = inc.analyse(gy, gx, f.ids, label=f"tick {tick}", **kw)
    ref = analyse_pair(gy, gx, f.lay, f.ids, ky=K, by=B, kx=K, bx=B, W=W, cross_check=False,
                       dt_s=DT, substeps=SUBSTEPS, **kw)
    for axis in ("y", "x"):
        a, r = getattr(fast, axis), getattr(ref, axis)
        assert {k: c.holds for k, c in a.assumptions.items()} == {k: c.holds for k, c in r.assumptions.items()}
        assert a.margin == pytest.approx(r.margin, rel=1e-9, abs=1e-12)
        assert a.ren_atkins.holds == r.ren_atkins.holds
        assert a.discrete.spectral_radius == pytest.approx(r.discrete.spectral_radius, rel=1e-9)
        assert a.discrete.largest_stable_dt_s == pytest.approx(r.discrete.largest_stable_dt_s, rel=1e-9)
    for got, want in ((fast.eq.y_offset_m, ref.eq.y_offset_m), (fast.eq.x_m, ref.eq.x_m)):
        assert (got is None) == (want is None)
        if want is not None:
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(1.0, float(np.abs(want).max())))
    np.testing.assert_allclose(fast.eq.level_gaps_m, ref.eq.level_gaps_m, atol=1e-9)
    # The certificate over every distinct graph so far, against the search over all of them.
    for axis, seen, g in (("y", seen_y, gy), ("x", seen_x, gx)):
        # (weights count here: a re-weighting on the same edges is another system to certify)
        seen.setdefault((g.fp, np.round(g.canonical().w, 12).tobytes()), g)
        want = common_lyapunov(list(seen.values()), f.n, k=K, b=B)
        got = inc.certs[axis].certificate()
        assert got.found == want.found, (axis, tick, got.detail, want.detail)
        edge_sets = {key[0] for key in seen}
        assert len(inc.analysed[axis]) == len(edge_sets)
        if got.found:
            assert got.n_graphs == len(edge_sets)
    return fast


@pytest.mark.parametrize("declare_equal", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_one_level_switching_equals_the_full_analysis(seed, declare_equal):
    rng = np.random.default_rng(seed)
    f = Formation(rng, levels=4, per=4, declare_equal=declare_equal)
    inc = IncrementalAnalysis(f.lay, ky=K, by=B, kx=K, bx=B, W=W, dt_s=DT, substeps=SUBSTEPS)
    seen_y, seen_x = {}, {}
    for tick in range(25):
        gy, gx = f.graph(f.y_in), f.graph(f.x_in)
        _compare(inc, f, gy, gx, seen_y, seen_x, tick)
        f.edit(int(rng.integers(1, 4)))
    assert inc.fast["y"] + inc.fast["x"] > 40  # the normal case took the closed forms
    assert inc.certs["y"].certificate().found


@pytest.mark.parametrize("declare_equal", [False, True])
def test_edits_that_leave_the_normal_case_fall_back_and_still_agree(declare_equal):
    rng = np.random.default_rng(5)
    f = Formation(rng, levels=3, per=4, declare_equal=declare_equal)
    inc = IncrementalAnalysis(f.lay, ky=K, by=B, kx=K, bx=B, W=W, dt_s=DT, substeps=SUBSTEPS)
    seen_y, seen_x = {}, {}
    n = f.n
    last = f.levels == 3
    for tick in range(12):
        unequal = {int(rng.integers(n))} if tick % 4 == 1 else set()
        y_in = dict(f.y_in)
        x_in = dict(f.x_in)
        if tick % 4 == 2:  # an edge over two levels (A5 fails)
            t = int(np.flatnonzero(last)[0])
            y_in[t] = sorted(set(y_in[t]) | {0})
        if tick % 4 == 3:  # a lateral cycle between two cars of level 2
            a, b = np.flatnonzero(f.levels == 2)[1:3]
            x_in[int(a)] = sorted(set(x_in[int(a)]) | {int(b)})
            x_in[int(b)] = sorted(set(x_in[int(b)]) | {int(a)})
        gy, gx = f.graph(y_in, unequal), f.graph(x_in)
        _compare(inc, f, gy, gx, seen_y, seen_x, tick)
        f.edit(2)
    assert inc.full["y"] + inc.full["x"] >= 6
    # The cycle and the unequal weights end the certificate, and it says where.
    assert not inc.certs["x"].certificate().found
    assert "tick" in (inc.certs["x"].first_uncovered or "")


def test_a_union_with_a_cycle_names_the_first_graph_it_cannot_cover():
    lay = NodeLayout(2)
    inc = IncrementalAnalysis(lay, ky=K, by=B, kx=K, bx=B, W=W)
    bl = lay.boundary_left(1)
    # Two lateral graphs, each acyclic: 0 -> 1, then 1 -> 0; their union is a cycle.
    gy = make_graph(np.array([2, 2]), np.array([0, 1]), np.array([W, W]), lay.size, canonical=False)
    g1 = make_graph(np.array([bl, 0]), np.array([0, 1]), np.array([W, W]), lay.size, canonical=False)
    g2 = make_graph(np.array([1, bl]), np.array([0, 1]), np.array([W, W]), lay.size, canonical=False)
    kw = dict(levels=np.array([1, 1]), g_y=G_Y, g_x=G_X, C=np.zeros(2), node_x=np.zeros(lay.size), v0=0.0,
              x_f=np.zeros(2))
    inc.analyse(gy, g1, np.array([1, 2]), label="first", **kw)
    assert inc.certs["x"].certificate().found
    inc.analyse(gy, g2, np.array([1, 2]), label="second", **kw)
    cert = inc.certs["x"].certificate()
    assert not cert.found and not common_lyapunov([g1, g2], 2, k=K, b=B).found
    assert inc.certs["x"].first_uncovered.startswith("second") and "cycle" in cert.detail


def test_discrete_figures_match_the_whole_formations_per_tick_matrix():
    f = Formation(np.random.default_rng(3), levels=2, per=3)
    inc = IncrementalAnalysis(f.lay, ky=K, by=B, kx=K, bx=B, W=W, dt_s=DT, substeps=SUBSTEPS)
    gy, gx = f.graph(f.y_in), f.graph(f.x_in)
    node_x, C = f.nodes(gx)
    a = inc.analyse(gy, gx, f.ids, levels=f.levels, g_y=G_Y, g_x=G_X, C=C, node_x=node_x, v0=1.0, x_f=f.xf)
    n, m = f.n, SUBSTEPS
    c = DT * DT * (m - 1) / (2 * m)
    # The per-tick map of the formation, built from its Laplacian (not from the mode formula).
    from sandbox.model.analysis import reduced_laplacian

    L = reduced_laplacian(gy, n).toarray()
    eye = np.eye(n)
    A = np.block([[eye - c * K * L, DT * eye - c * B * L], [-DT * K * L, eye - DT * B * L]])
    # One-level graphs make L~ defective: iterate A instead of trusting eigvals (Gelfand's formula).
    M = np.linalg.matrix_power(A, 4000)
    rho = np.linalg.norm(M, 2) ** (1 / 4000)
    assert a.y.discrete.spectral_radius == pytest.approx(rho, rel=2e-3)
    assert a.y.discrete.rate_per_s == pytest.approx(np.log(a.y.discrete.spectral_radius) / DT, rel=1e-12)


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_twin_above_its_exact_limit_is_the_simulators_per_tick_map(substeps):
    f = Formation(np.random.default_rng(4), levels=3, per=3)
    n, lay = f.n, f.lay
    gy = f.graph(f.y_in)
    rng = np.random.default_rng(9)
    q0, p0 = rng.normal(size=n) * 3 - 20 * f.levels, rng.normal(size=n)
    twin = AxisTwin(q0, p0, K, B, DT, substeps, exact_limit=0)
    q, p = q0.copy(), p0.copy()
    h = np.full(n, -G_Y)
    leader_y = 5.0
    for _ in range(30):
        q_nodes, p_nodes = np.zeros(lay.size), np.zeros(lay.size)
        q_nodes[lay.leader], p_nodes[lay.leader] = leader_y, 1.0
        twin.step(gy, q_nodes, p_nodes, h)
        # The simulator: one command from the tick's snapshot, held over the substeps of dt/m.
        q_nodes[:n], p_nodes[:n] = q, p
        a = -K * laplacian_apply(gy, q_nodes, n) - B * laplacian_apply(gy, p_nodes, n) + K * h
        hs = DT / substeps
        for _ in range(substeps):
            q = q + hs * p
            p = p + hs * a
        leader_y += DT
    np.testing.assert_allclose(twin.q, q, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(twin.p, p, rtol=1e-12, atol=1e-12)


def test_equilibrium_closed_form_matches_the_reference_solver_with_a_wall_offset():
    f = Formation(np.random.default_rng(8), levels=3, per=3)
    lay = f.lay
    gy, gx = f.graph(f.y_in), f.graph(f.x_in)
    node_x = np.full(lay.size, 3.0)  # left wall at x = 3 m
    node_x[lay.rights] = 3.0 + WIDTH
    xf_nodes = np.zeros(lay.size)
    xf_nodes[lay.cars] = f.xf
    xf_nodes[lay.rights] = WIDTH / G_X
    C = formation_offsets(gx, xf_nodes, f.n)
    inc = IncrementalAnalysis(lay, ky=K, by=B, kx=K, bx=B, W=W)
    kw = dict(levels=f.levels, g_y=G_Y, g_x=G_X, C=C, node_x=node_x, v0=1.0, x_f=f.xf)
    a = inc.analyse(gy, gx, f.ids, **kw)
    ref = equilibrium(gy, gx, lay, W=W, **kw)
    np.testing.assert_allclose(a.eq.x_m, ref.x_m, atol=1e-9)
    np.testing.assert_allclose(a.eq.y_offset_m, ref.y_offset_m, atol=1e-9)
    np.testing.assert_allclose(a.eq.x_m, 3.0 + G_X * f.xf, atol=1e-9)


SWITCHING = switching_text("switching_small", duration_s=4.0, road_width_m=44, levels=6, per_level=10)


class _Graphs:
    """Keeps every distinct graph pair a run goes through, and the last view."""

    def __init__(self):
        self.y, self.x, self.view = {}, {}, None

    def on_tick(self, view):
        self.y.setdefault(view.sensed.y.fp, view.sensed.y)
        self.x.setdefault(view.sensed.x.fp, view.sensed.x)
        self.view = view

    def summary(self):
        return {}


def test_a_switching_run_analyses_every_graph_it_visits_and_ends_on_the_reference():
    from sandbox.io.scenario import parse_scenario
    from sandbox.run.theory import TheoryMonitor
    from sandbox.run.tick import simulate

    scn = parse_scenario(SWITCHING, "<switching_small>")
    mon, seen = TheoryMonitor(scn.laws, scn.time, delays=scn.delays), _Graphs()
    out = simulate(scn, observers=[mon, seen])
    a = out.extras["analysis"]
    assert out.switches.get("x", 0) >= 4
    assert a["graphs_seen"] == a["graphs_analysed"] == {"y": len(seen.y), "x": len(seen.x)}
    for axis, graphs in (("y", seen.y), ("x", seen.x)):
        k, b = scn.laws.y.k, scn.laws.y.b
        want = common_lyapunov(list(graphs.values()), out.ids.shape[0], k=k, b=b)
        assert a["lyapunov"][axis]["found"] == want.found
        d = a["discrete"][axis]
        assert d["stable"] and d["spectral_radius"] < 1 and d["substeps"] == 1
    v = seen.view
    ref = analyse_pair(v.sensed.y, v.sensed.x, v.layout, v.ids, ky=0.4, by=1.2, kx=0.4, bx=1.2, W=2.0,
                       g_y=v.g_y, g_x=v.g_x, C=v.C, node_x=v.node_x, v0=v.leader_vy,
                       x_f=v.node_xf[v.layout.cars], levels=v.sensed.levels, cross_check=False)
    np.testing.assert_allclose(mon.pair.eq.x_m, ref.eq.x_m, atol=1e-9)
    np.testing.assert_allclose(mon.pair.eq.y_offset_m, ref.eq.y_offset_m, atol=1e-9)
    assert mon.pair.x.margin == pytest.approx(ref.x.margin, rel=1e-9)
