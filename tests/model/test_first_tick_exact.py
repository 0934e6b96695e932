"""The theory's first-tick shortcuts against the general code they replace (issue 26, i26-first).

* :func:`sandbox.model.analysis.incremental.confirmed_levels` (the first Y graph's recount takes sensing's
  levels when it proves them) against :func:`sandbox.model.graphs.levels_from_edges`;
* :func:`sandbox.model.analysis.axis.distinct_modes` against ``sandbox.model.discrete._modes``, and
  :func:`discrete_check` on it against discrete's functions on the raw modes;
* ``scenario._unique_modes`` against the complex-key code it had;
* the twin's labels against ``[str(int(i)) for i in ids]``;
* the chains (``spectrum.acyclic_by_chain``, ``assumptions.reached_along_chain``): what they prove against
  ``laplacian_spectrum`` and ``_reach``, ``analyse_axis`` and the neighbour-delay verdict with them against
  without, and a whole run's theory (sink calls, summary) with every shortcut against none.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import switching_text

import sandbox.model.analysis.assumptions as assumptions_mod
import sandbox.model.analysis.axis as axis_mod
import sandbox.model.analysis.incremental as incremental_mod
import sandbox.model.analysis.scenario as scenario_mod
from sandbox.io.scenario import parse_scenario
from sandbox.model.analysis.assumptions import _reach, reached_along_chain
from sandbox.model.analysis.axis import analyse_axis, discrete_check, distinct_modes
from sandbox.model.analysis.incremental import CertificateTracker, confirmed_levels
from sandbox.model.analysis.scenario import _unique_modes
from sandbox.model.analysis.spectrum import acyclic_by_chain, diagonal_laplacian, laplacian_spectrum, reduced_laplacian
from sandbox.model.delay import neighbour_delay_verdict
from sandbox.model.discrete import _modes, describe_instability, discrete_stability
from sandbox.model.graphs import Graph, in_weight, levels_from_edges
from sandbox.model.state import id_texts

NONE = np.zeros(0, dtype=np.int64)


def _dag(rng, n: int, m: int):
    order = rng.permutation(n)
    a, b = rng.integers(0, n, m), rng.integers(0, n, m)
    keep = a != b
    a, b = a[keep], b[keep]
    lo, hi = np.minimum(order[a], order[b]), np.maximum(order[a], order[b])
    inv = np.argsort(order)
    keys = np.unique(inv[lo] * n + inv[hi])
    return keys // n, keys % n


def _pruned(s, t, n):
    """The edges from the level directly above (as the Y graph keeps them), with their levels."""
    lv = levels_from_edges(s, t, NONE, n)
    keep = lv[s] == lv[t] - 1
    return s[keep], t[keep], lv


def test_confirmed_levels_is_levels_from_edges_or_none():
    rng = np.random.default_rng(26)
    for trial in range(60):
        n = int(rng.integers(1, 60))
        s, t = _dag(rng, n, int(rng.integers(0, 3 * n)))
        if trial % 2:
            s, t, _ = _pruned(s, t, n)
        ref = levels_from_edges(s, t, NONE, n)
        got = confirmed_levels(ref.copy(), s, t, n)
        if trial % 2 or s.size == 0:
            assert got is not None  # the pruned graph's levels are always proved
        if got is not None:
            assert got.dtype == ref.dtype and np.array_equal(got, ref)
        # wrong candidates are never taken for the levels
        for cand in (ref + 1, np.maximum(ref - 1, 0), np.ones(n, dtype=np.int64), ref[::-1].copy()):
            out = confirmed_levels(cand, s, t, n)
            assert out is None or np.array_equal(out, ref)
        if n > 1:
            bad = ref.copy()
            bad[int(rng.integers(0, n))] += 1
            out = confirmed_levels(bad, s, t, n)
            assert out is None or np.array_equal(out, ref)


def test_confirmed_levels_refuses_cycles_and_odd_input():
    s, t = np.array([0, 1, 2]), np.array([1, 2, 0])
    for cand in (np.array([1, 2, 3]), np.array([3, 1, 2]), np.zeros(3, dtype=np.int64)):
        assert confirmed_levels(cand, s, t, 3) is None
    assert confirmed_levels(np.array([1.0, 2.0]), np.array([0]), np.array([1]), 2) is None  # not int64
    assert confirmed_levels(np.array([1, 2]), np.array([0]), np.array([1]), 3) is None  # wrong length
    assert confirmed_levels(np.array([1, 1]), np.array([0, 0]), np.array([0, 1]), 2) is None  # self-loop
    got = confirmed_levels(np.array([1, 2]), np.array([0]), np.array([1]), 2)
    assert np.array_equal(got, [1, 2])


def _tracker_state(hint):
    rng = np.random.default_rng(5)
    n = 80
    s, t = _dag(rng, n, 200)
    s, t, lv = _pruned(s, t, n)
    roots = np.flatnonzero(np.bincount(t, minlength=n) == 0)
    src = np.concatenate((s, np.full(roots.shape[0], n, dtype=np.int64)))
    tgt = np.concatenate((t, roots))
    deg = np.bincount(tgt, minlength=n)
    g = Graph(src, tgt, 1.0 / deg[tgt])
    cert = CertificateTracker(n, 1.0, 2.0)
    cert.level_hint = hint(lv)
    cert.add(g, np.ones(n), None, "g", True)
    return cert


@pytest.mark.parametrize("hint", [lambda lv: None, lambda lv: lv, lambda lv: lv + 1])
def test_tracker_with_a_hint_is_the_tracker_without(hint):
    ref, got = _tracker_state(lambda lv: None), _tracker_state(hint)
    assert got.level_hint is None
    assert np.array_equal(got.levels, ref.levels) and np.array_equal(got.rank, ref.rank)
    assert got.first_levels[1].tobytes() == ref.first_levels[1].tobytes()
    assert got.failed == ref.failed and got.R_max == ref.R_max


def _mode_cases():
    rng = np.random.default_rng(7)
    yield np.full(500, 1.0, dtype=complex)
    yield (1.0 + rng.random(300) * 1e-12).astype(complex)
    yield rng.choice([0.5, 1.0, 2.0], 200).astype(complex)
    yield np.array([0.0, -0.0, 1.0, 1.0], dtype=complex)
    yield np.array([complex(0.0, -0.0), complex(-0.0, 0.0), 1.0])
    yield np.array([1.0, np.nan, np.inf, 1.0], dtype=complex)
    yield np.array([1 + 1j, 1 - 1j, 1.0, 2.0, 1 + 1j])
    yield np.zeros(0, dtype=complex)
    yield np.array([1.0, 2.0, 2.0])
    yield np.full(4, -1.0, dtype=complex)


def _same(a, b) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("mu", list(_mode_cases()), ids=lambda m: str(m[:3]))
def test_distinct_modes_is_discrete_modes(mu):
    got = distinct_modes(mu)
    assert _same(got, _modes(mu))
    assert _same(_modes(got), _modes(mu))  # (what discrete's functions reduce it to again)


@pytest.mark.parametrize("mu", [m for m in _mode_cases() if m.size and np.isfinite(m).all()],
                         ids=lambda m: str(m[:3]))
@pytest.mark.parametrize("gains", [(1.0, 2.0, 0.05), (1.0, 0.01, 0.5), (4.0, 0.3, 0.2)])
def test_discrete_check_is_the_general_code(mu, gains):
    k, b, dt = gains
    d, check = discrete_check(mu, k, b, dt, 1)
    ref = discrete_stability(mu, b, k, dt, 1)
    for f in ("spectral_radius", "rate_per_s", "largest_stable_dt_s", "stable", "continuous_rate_per_s"):
        x, y = getattr(d, f), getattr(ref, f)
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
    if not ref.stable:
        assert check.detail == (describe_instability(mu, b, k, dt, 1) or "")


def _unique_modes_before(mu):
    mu = np.asarray(mu)
    if mu.size == 0:
        return mu
    key = np.round(mu.real, 9) + 1j * np.round(np.imag(mu), 9)
    _, idx = np.unique(key, return_index=True)
    return mu[np.sort(idx)]


@pytest.mark.parametrize("mu", list(_mode_cases()) + [np.array([3.0, 1.0, 3.0 + 1e-12, 1.0, -0.0, 0.0], dtype=complex),
                                                     np.array([1e300, 2e300], dtype=complex)],
                         ids=lambda m: str(m[:3]))
@pytest.mark.filterwarnings("ignore:overflow")
def test_unique_modes_is_the_code_before(mu):
    assert _same(_unique_modes(mu), _unique_modes_before(mu))


def test_twin_labels():
    for ids in (np.array([3, 0, 12345678901, -2], dtype=np.int64), np.arange(5, dtype=np.uint32),
                np.array([1.0, 2.7]), [4, 5]):
        assert id_texts(ids) == [str(int(i)) for i in ids]


# -- the chain shortcuts: analyse_axis, check_assumptions, the neighbour-delay verdict, a whole first tick -------



def _general(monkeypatch):
    """Every shortcut of this file off: the general code."""
    monkeypatch.setattr(axis_mod, "acyclic_by_chain", lambda *a: False)
    monkeypatch.setattr(scenario_mod, "acyclic_by_chain", lambda *a: False)
    monkeypatch.setattr(assumptions_mod, "reached_along_chain", lambda *a: False)
    monkeypatch.setattr(incremental_mod, "confirmed_levels", lambda *a: None)


def _key(x):
    """A comparable image of an analysis result (arrays by dtype, shape and bytes)."""
    if isinstance(x, np.ndarray):
        return ("a", str(x.dtype), x.shape, np.ascontiguousarray(x).tobytes())
    if isinstance(x, dict):
        return tuple((k, _key(v)) for k, v in x.items())
    if isinstance(x, (list, tuple)):
        return tuple(_key(v) for v in x)
    if hasattr(x, "__dataclass_fields__"):
        return (type(x).__name__,) + tuple((f, _key(getattr(x, f))) for f in x.__dataclass_fields__)
    return repr(x)


@pytest.fixture(scope="module")
def first_view():
    from sandbox.run.tick import Pipeline
    scn = parse_scenario(switching_text("first_tick", duration_s=0.5, road_width_m=84, levels=12, per_level=20))
    views = []

    class Cap:
        def on_tick(self, view):
            views.append(view)

    p = Pipeline(scn, None, observers=[Cap()])
    p.tick()
    return scn, views[0]


def _random_graph(rng, n, extra):
    s, t = _dag(rng, n, 3 * n)
    lead = np.flatnonzero(rng.random(n) < 0.2)
    src = np.concatenate((s, np.full(lead.shape[0], n), rng.integers(0, n + 3, extra)))
    tgt = np.concatenate((t, lead, rng.integers(0, n, extra)))
    return Graph(src, tgt, rng.random(src.shape[0]) + 0.1)


def test_chains_prove_only_what_the_general_code_finds():
    rng = np.random.default_rng(11)
    for trial in range(40):
        n = int(rng.integers(1, 40))
        g = _random_graph(rng, n, 0 if trial % 2 else int(rng.integers(1, 6)))  # odd: possibly cyclic, self-loops
        car = (g.src < n) & (g.tgt < n)
        for chain in (levels_from_edges(g.src[car], g.tgt[car], NONE, n), np.ones(n, dtype=np.int64),
                      rng.integers(1, 5, n)):
            if acyclic_by_chain(g, n, chain):
                L = reduced_laplacian(g, n)
                mu, acyclic = laplacian_spectrum(L)
                assert acyclic and _same(mu, in_weight(g, n).astype(complex))
                assert _same(L.diagonal(), diagonal_laplacian(g, n).diagonal())
            roots = np.array([n + 0, n + 1])
            if reached_along_chain(g, n, n + 3, roots, chain):
                assert _reach(g, n + 3, roots)[:n].all()


def test_analyse_axis_with_its_chains_is_the_general_code(first_view, monkeypatch):
    scn, v = first_view
    n, lay = v.layout.n_cars, v.layout
    car = (v.sensed.x.src < n) & (v.sensed.x.tgt < n)
    x_chain = levels_from_edges(v.sensed.x.src[car], v.sensed.x.tgt[car], NONE, n)
    kw = dict(k=0.4, b=1.2, W=2.0, levels=v.sensed.levels, cross_check=False, dt_s=0.05, substeps=1)
    fast = [analyse_axis("y", v.sensed.y, lay, v.ids, **kw),
            analyse_axis("x", v.sensed.x, lay, v.ids, chain=x_chain, **kw)]
    assert acyclic_by_chain(v.sensed.y, n, v.sensed.levels) and acyclic_by_chain(v.sensed.x, n, x_chain)
    assert reached_along_chain(v.sensed.y, n, lay.size, np.array([lay.leader]), v.sensed.levels)
    _general(monkeypatch)
    slow = [analyse_axis("y", v.sensed.y, lay, v.ids, **kw),
            analyse_axis("x", v.sensed.x, lay, v.ids, chain=x_chain, **kw)]
    assert _key(fast) == _key(slow)


def test_neighbour_verdict_on_the_diagonal_is_the_verdict_on_the_laplacian(first_view):
    _, v = first_view
    n = v.layout.n_cars
    for g in (v.sensed.y, v.sensed.x):
        full = neighbour_delay_verdict(reduced_laplacian(g, n), 1.2, 0.4, 0.05, 1, 3)
        diag = neighbour_delay_verdict(diagonal_laplacian(g, n), 1.2, 0.4, 0.05, 1, 3)
        assert full.acyclic and _key(full) == _key(diag)


def test_first_tick_of_the_theory_is_the_general_code(monkeypatch):
    """A whole run's theory (a first full analysis, its figures, the recount, then switches) with the shortcuts
    and without: every sink call and the summary the same."""
    from sandbox.run.assembly import observers_for
    from sandbox.run.tick import simulate

    class Cap:
        def __init__(self):
            self.calls = []

        def scalars(self, tick, t_s, values):
            self.calls.append(("s", tick, _key(dict(values))))

        def event(self, tick, t_s, text, level="INFO"):
            self.calls.append(("e", tick, text, level))

        def boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None):
            self.calls.append(("b", tick, path, _key(np.asarray(centers)), None if labels is None else tuple(labels)))

        def ghosts(self, tick, t_s, x_m, y_m, levels=None):
            self.calls.append(("g", tick, _key(x_m), _key(y_m)))

    scn = parse_scenario(switching_text("first_tick_run", duration_s=0.2, road_width_m=84, levels=10, per_level=12))

    def run():
        cap = Cap()
        out = simulate(scn, None, observers=observers_for(scn, cap)).summary()
        out.pop("performance")  # (wall times)
        return cap.calls, _key(out)

    fast = run()
    _general(monkeypatch)
    assert run() == fast


def test_first_graph_into_the_empty_union_is_what_the_search_gives():
    cert = _tracker_state(lambda lv: lv)
    n = cert.n
    g = cert.first_levels[0]
    car = (g.src < n) & (g.tgt < n)
    keys = g.src[car] * n + g.tgt[car]
    ends0 = np.full(1, n * n, dtype=np.int64)
    assert (ends0[ends0.searchsorted(keys)] != keys).all()  # (the general code: every position fresh)
    assert _same(cert.union, np.unique(keys)) and _same(cert._ends, np.concatenate((np.unique(keys), ends0)))
    s, t = cert.union // n, cert.union % n
    assert _same(cert.levels, levels_from_edges(s, t, NONE, n))


def test_sampled_peak_kept_is_the_computation():
    from sandbox.model.string_stability import _sampled_peak, sampled_peak_gain
    for args in ((1.2, 0.4, 2.0, 0.05, 1), (1.0, 1.0, 1.0, 0.1, 3), (1, 1, 1, 0.1, 3)):
        ref = _sampled_peak.__wrapped__(*args)
        for _ in range(2):
            got = sampled_peak_gain(*args, levels=7)
            assert (got.peak, got.peak_rad_s, got.levels) == (ref[0], float(ref[1] / args[3]), 7)
            assert got.amplification == ref[0] ** 7
    for _ in range(2):
        with pytest.raises(ValueError, match="unstable"):
            sampled_peak_gain(0.01, 0.5, 1.0, 0.5, 1)


def test_first_figures_share_the_margins_only_when_they_are_the_same(first_view):
    """The X axis's reaction-delay margins with Y's gains (kept from Y) and with other Y gains (computed)."""
    import dataclasses

    from sandbox.model.analysis.scenario import delay_string_saturation
    scn, v = first_view
    n = v.layout.n_cars
    pair = incremental_mod.IncrementalAnalysis(v.layout, ky=0.4, by=1.2, kx=0.4, bx=1.2, W=2.0, dt_s=0.05).analyse(
        v.sensed.y, v.sensed.x, v.ids, levels=v.sensed.levels, g_y=20.0, g_x=4.0, C=v.C, node_x=v.node_x, v0=1.0,
        x_f=v.node_xf[v.layout.cars], full=True, cross_check=False)
    other = dataclasses.replace(scn.laws, y=dataclasses.replace(scn.laws.y, b=scn.laws.y.b + 0.1))
    a = delay_string_saturation(scn.laws, scn.time, None, v.sensed, pair, n)
    b = delay_string_saturation(other, scn.time, None, v.sensed, pair, n)
    assert a["x"]["reaction_delay"] is not None and _key(a["x"]) == _key(b["x"])
    assert _key(a["y"]) != _key(b["y"])


def test_acyclic_by_chain_is_the_car_edge_compare():
    rng = np.random.default_rng(3)
    for trial in range(60):
        n = int(rng.integers(0, 30))
        m = int(rng.integers(0, 80))
        g = Graph(rng.integers(0, n + 5, m), rng.integers(0, n + 5, m), np.ones(m))
        for chain in (rng.integers(0, 6, n), np.arange(n), levels_from_edges(
                g.src[(g.src < n) & (g.tgt < n)], g.tgt[(g.src < n) & (g.tgt < n)], NONE, n) if n else NONE):
            car = (g.src < n) & (g.tgt < n)
            ref = bool((chain[g.tgt[car]] > chain[g.src[car]]).all())
            assert acyclic_by_chain(g, n, chain) == ref


def test_whole_row_sums_from_the_kept_products_are_the_general_ones():
    cert = _tracker_state(lambda lv: lv)
    n, g = cert.n, cert.first_levels[0]
    car = g.src < n
    s, t, w = g.src[car], g.tgt[car], g.w[car]
    P0, k, b = cert.P0, cert.k, cert.b
    p01, p11 = np.abs(P0[t, 0, 1]), np.abs(P0[t, 1, 1])
    aw = 1.0 * np.abs(w)
    bqq, bqp, bpq, bpp = p01 * k * aw, p01 * b * aw, p11 * k * aw, p11 * b * aw
    rq = np.zeros(n) + (np.bincount(t, bqq + bqp, n) + np.bincount(s, bqq + bpq, n))
    rp = np.zeros(n) + (np.bincount(t, bpq + bpp, n) + np.bincount(s, bqp + bpp, n))
    assert _same(cert._rq_v, rq) and _same(cert._rp_v, rp)


def _as_dict_before(eq, ids) -> dict:
    return {
        "x_m": {str(int(i)): (None if eq.x_m is None else float(v)) for i, v in
                zip(ids, eq.x_m if eq.x_m is not None else [None] * len(ids))},
        "paper_x_m": {str(int(i)): float(v) for i, v in zip(ids, eq.paper_x_m)},
        "offset_behind_leader_m": {str(int(i)): (None if eq.y_offset_m is None else float(v)) for i, v in
                                   zip(ids, eq.y_offset_m if eq.y_offset_m is not None else [None] * len(ids))},
    }


def test_equilibrium_dicts_are_the_comprehensions():
    import dataclasses

    from sandbox.model.analysis.equilibrium import Equilibrium
    rng = np.random.default_rng(2)
    base = Equilibrium(rng.random(5) - 0.5, rng.random(5), [1.0, 2.0], 1.0, np.array([-0.0, 1.5, np.nan, 2, 3]),
                       rng.random(5), 1.0, np.ones(5, dtype=np.int64))
    for ids in (np.array([4, 2, 9, 2, 7]), np.arange(5, dtype=np.uint16), [1, 2, 3, 4, 5], np.array([1.0, 2, 3, 4, 5]),
                np.array([3, 1])):
        for eq in (base, dataclasses.replace(base, x_m=None), dataclasses.replace(base, y_offset_m=None),
                   dataclasses.replace(base, paper_x_m=base.paper_x_m.astype(np.float32))):
            got, ref = eq.as_dict(ids), _as_dict_before(eq, ids)
            for k, d in ref.items():
                assert list(got[k].keys()) == list(d.keys())
                assert [repr(v) for v in got[k].values()] == [repr(v) for v in d.values()]
