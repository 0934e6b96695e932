"""Issue 22, item 8: the live theory on an open road, Theorem 3.1 per component of the Y graph.

Each verdict is checked against a Laplacian built here from the sensed graph (components by a
breadth-first search of our own, eigenvalues by a dense solve, roots of lambda^2 + b mu lambda + k mu
by numpy.roots, the equilibrium by a dense solve of L~ y = S y_src - g_y); the fleet switches against
the fleet's own count; the assumption failure of an entering car with no path to a head in a case
made for it; and the incremental analysis by counting the components analysed.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pytest

from sandbox.cli.common import assumption_lines
from sandbox.io.scenario import load_scenario
from sandbox.model.analysis.components import ComponentAnalysis
from sandbox.model.graphs import NodeLayout, make_graph
from sandbox.run.assembly import observers_for
from sandbox.run.expect import evaluate
from sandbox.run.open_observers import ENTRY_CHECK, OpenTheoryMonitor
from sandbox.run.tick import Pipeline
from sandbox.spec.scenario import Bound, ExpectSpec

ROOT = Path(__file__).resolve().parents[2]
OPEN_ROAD = ROOT / "scenarios" / "open_road.yaml"


class _Last:
    """Keeps the last tick's view (after the monitor saw it)."""

    view = None

    def on_tick(self, view):
        self.view = view

    def summary(self):
        return {}


def _run(duration_s: float, wrap=None):
    scn = load_scenario(OPEN_ROAD, [f"time.duration_s={duration_s}"])
    obs = observers_for(scn)
    mon = next(o for o in obs if isinstance(o, OpenTheoryMonitor))
    if wrap is not None:
        obs[obs.index(mon)] = wrap(mon)
    last = _Last()
    out = Pipeline(scn, observers=[*obs, last]).tick_to_end()
    return scn, out, mon, last.view


@pytest.fixture(scope="module")
def open_run():
    return _run(80.0)


def _components(view):
    """Weakly connected components of the car-to-car Y edges, by our own breadth-first search."""
    n = view.layout.n_cars
    g = view.sensed.y
    nb = [[] for _ in range(n)]
    for s, t in zip(g.src.tolist(), g.tgt.tolist()):
        if s < n:
            nb[s].append(t)
            nb[t].append(s)
    label = [-1] * n
    comps = []
    for start in range(n):
        if label[start] >= 0:
            continue
        label[start] = len(comps)
        todo, rows = deque([start]), []
        while todo:
            i = todo.popleft()
            rows.append(i)
            for j in nb[i]:
                if label[j] < 0:
                    label[j] = label[start]
                    todo.append(j)
        comps.append(sorted(rows))
    return comps


def test_each_components_verdict_is_its_own_laplacians(open_run):
    scn, out, _mon, view = open_run
    an = out.extras["analysis"]
    lw = scn.laws
    n, lay, g = view.layout.n_cars, view.layout, view.sensed.y
    comps = _components(view)
    assert an["components"]["at_end"] == len(comps) >= 2  # several platoons at the end of 80 s
    listed = {c["first_car"]: c for c in an["components"]["largest_at_end"]}
    node_y = view.node_y
    for rows in comps:
        ids = view.ids[rows]
        idx = {r: k for k, r in enumerate(rows)}
        m = len(rows)
        L = np.zeros((m, m))
        rhs = np.zeros(m)
        heads = 0
        for s, t, w in zip(g.src.tolist(), g.tgt.tolist(), g.w.tolist()):
            if t not in idx:
                continue
            L[idx[t], idx[t]] += w
            if s < n:
                L[idx[t], idx[s]] -= w
            else:
                assert lay.virtual_leaders.start <= s < lay.size  # the only sources but cars: virtual leaders
                heads += 1
                rhs[idx[t]] += w * node_y[s]
        mu = np.linalg.eigvals(L)
        roots = np.concatenate([np.roots([1.0, lw.y.b * z, lw.y.k * z]) for z in mu])
        margin = float(roots.real.max())
        c = listed[int(ids.min())]
        assert c["cars"] == m and c["heads"] == heads
        assert np.allclose(sorted(np.real(mu)), [c["laplacian_eigenvalues"][0]] * m) and len(
            c["laplacian_eigenvalues"]) == 1  # every mu = W (in-weights W, triangular)
        assert c["margin"] == pytest.approx(margin, abs=1e-6) and c["stable"] is (margin < 0)
        assert c["predicted_level_spacing_m"] == pytest.approx(lw.y.g_m / lw.W)
        # Theorem 3.1 in this component: each level g_y/W behind the one above, from its own head.
        y_star = np.linalg.solve(L, rhs - lw.y.g_m)
        lv = view.sensed.levels[rows]
        if heads == 1:
            head = int(np.flatnonzero(lv == 1)[0])
            assert np.allclose(y_star[head] - y_star, (lv - 1) * lw.y.g_m / lw.W)
    # The predicted equilibrium of the last fleet, against the measured positions, as the summary says.
    y_star = np.zeros(n)
    for rows in comps:
        sub = np.ix_(rows, rows)
        Lf = np.zeros((n, n))
        b = np.zeros(n)
        for s, t, w in zip(g.src.tolist(), g.tgt.tolist(), g.w.tolist()):
            Lf[t, t] += w
            if s < n:
                Lf[t, s] -= w
            else:
                b[t] += w * node_y[s]
        y_star[rows] = np.linalg.solve(Lf[sub], (b - lw.y.g_m)[rows])
    err = np.abs(view.state.y - y_star)
    eq = an["equilibrium"]
    assert eq["max_error_m"] == pytest.approx(err.max(), abs=1e-6)
    assert eq["median_error_m"] == pytest.approx(np.median(err), abs=1e-6)


def test_fleet_switches_are_the_ticks_on_which_the_fleet_changed(open_run):
    _scn, out, _mon, _view = open_run
    an, fleet = out.extras["analysis"], out.extras["fleet"]
    assert an["applies"] is True and an["stable_throughout"] is True
    assert an["fleet_switches"] == fleet["fleet_change_ticks"] > 50
    comp = an["components"]
    # one update at tick 0, one per fleet switch, one per sensing switch on an unchanged fleet
    assert comp["updates"] == 1 + an["fleet_switches"] + an["sensing_switches"]
    assert comp["reused"] > comp["analyses"]  # most components are untouched by an entry or an exit
    assert all(o["observer"] != "theory monitor" for o in out.extras["not_computed"])


def test_open_road_yaml_has_no_car_without_a_path_to_a_head(open_run):
    _scn, out, _mon, _view = open_run
    an = out.extras["analysis"]
    assert an["entry"]["without_path_to_head"] == 0 and an["entry"]["cars_entered"] == out.extras["fleet"]["entered"]
    assert an["assumptions_failed"] == {}
    ok = evaluate(ExpectSpec(bounds=(Bound(key="cars_without_head", lo=None, hi=0, integer=True),)), out.summary())
    assert all(r.passed for r in ok)


class _CutOff:
    """The monitor seeing one entering car with its Y in-edges removed: no virtual leader reaches it."""

    def __init__(self, inner, victim: int):
        self.inner, self.victim = inner, victim

    def on_tick(self, view):
        rows = np.flatnonzero(view.ids == self.victim)
        if rows.size:
            g = view.sensed.y
            keep = g.tgt != rows[0]
            cut = make_graph(g.src[keep], g.tgt[keep], g.w[keep], view.layout.size, canonical=False)
            view = view._replace(sensed=view.sensed._replace(y=cut), y_changed=True)
        self.inner.on_tick(view)

    def summary(self):
        return self.inner.summary()


class _Events:
    """A sink that keeps the events' texts."""

    def __init__(self):
        self.texts = []

    def event(self, tick, t_s, text, level):
        self.texts.append(text)

    def scalars(self, tick, t_s, values):
        pass


def test_an_entering_car_without_a_path_to_a_head_is_an_assumption_failure():
    from sandbox.cli.inspect import _ASSUMPTION

    victim = 5  # the fifth car to enter the empty road (at about 2.4 s)
    events = _Events()

    def wrap(mon):
        mon.sink = events
        return _CutOff(mon, victim)

    _scn, out, _mon, _view = _run(12.0, wrap)
    # the recording's event, as laneless inspect finds it
    assert any(_ASSUMPTION.match(t) and t.startswith(f"theory: {ENTRY_CHECK} starts failing: cars 5 entered")
               for t in events.texts)
    an = out.extras["analysis"]
    # The victim has no path; car 6 enters behind it, senses only it, and has none either.
    assert an["entry"]["first_cars"] == [victim, 6] and an["entry"]["without_path_to_head"] == 2
    failed = an["assumptions_failed"]
    assert failed[ENTRY_CHECK]["cars"] == [victim, 6] and failed["y.path_to_head"]["cars"] == [victim, 6]
    assert failed["y.equal_in_weight"]["cars"] == [victim] and "y.stability" in failed  # mu = 0: margin 0
    lines = assumption_lines(failed)
    assert any(line.strip().startswith(f"{ENTRY_CHECK}: from t = ") and f"cars {victim}" in line for line in lines)
    res = evaluate(ExpectSpec(bounds=(Bound(key="cars_without_head", lo=None, hi=0, integer=True),)), out.summary())
    assert [r.passed for r in res] == [True, False] and res[1].measured == 2


def _graph(edges, layout):
    """Edges as (source, target row) with 'v' for the target's own virtual leader; weights W = 1."""
    src = [layout.virtual_leader(t) if s == "v" else s for s, t in edges]
    tgt = [t for _, t in edges]
    return make_graph(np.array(src), np.array(tgt), np.ones(len(edges)), layout.size, canonical=False)


def test_only_the_components_that_changed_are_analysed():
    ca = ComponentAnalysis(k=0.36, b=1.2, W=1.0, dt_s=0.05)
    # three platoons: rows 0-2 (head 0), rows 3-4 (head 3), rows 5-6 (head 5)
    lay = NodeLayout(7, 0, 7)
    ids = np.array([10, 11, 12, 20, 21, 30, 31])
    lv = np.array([1, 2, 2, 1, 2, 1, 2])
    g = _graph([("v", 0), (0, 1), (0, 2), ("v", 3), (3, 4), ("v", 5), (5, 6)], lay)
    ca.update(g, lay, ids, lv, 20.0)
    assert (ca.analyses, ca.reused) == (3, 0)
    ca.update(g, lay, ids, lv, 20.0)  # nothing changed
    assert (ca.analyses, ca.reused) == (3, 3)
    # car 12 leaves (every later row shifts down by one): the other two platoons are not analysed again
    lay2 = NodeLayout(6, 0, 6)
    g2 = _graph([("v", 0), (0, 1), ("v", 2), (2, 3), ("v", 4), (4, 5)], lay2)
    c = ca.update(g2, lay2, np.delete(ids, 2), np.delete(lv, 2), 20.0)
    assert (ca.analyses, ca.reused) == (4, 5) and c.new.tolist() == [0]
    # car 40 enters behind car 31: only the last platoon is new
    lay3 = NodeLayout(7, 0, 7)
    g3 = _graph([("v", 0), (0, 1), ("v", 2), (2, 3), ("v", 4), (4, 5), (5, 6)], lay3)
    c = ca.update(g3, lay3, np.array([10, 11, 20, 21, 30, 31, 40]), np.array([1, 2, 1, 2, 1, 2, 3]), 20.0)
    assert (ca.analyses, ca.reused) == (5, 7)
    v = c.verdicts[int(c.labels[6])]
    assert (v.n_cars, v.first_car, v.n_heads, v.n_levels, v.margin) == (3, 30, 1, 3, pytest.approx(-0.6))
    # back to the graph before the entry: a graph seen before comes from the cache, not a new analysis
    ca.update(g2, lay2, np.delete(ids, 2), np.delete(lv, 2), 20.0)
    assert (ca.analyses, ca.cache_hits) == (5, 1)
    # a car with no in-edge: no path to a head, and a zero eigenvalue (not stable)
    g4 = _graph([("v", 0), (0, 1), ("v", 2), (2, 3), ("v", 4)], lay2)
    c = ca.update(g4, lay2, np.delete(ids, 2), np.array([1, 2, 1, 2, 1, 1]), 20.0)
    bad = [v for v in c.verdicts if v.failing]
    assert len(bad) == 1 and bad[0].no_path == (31,) and set(bad[0].failing) >= {"y.path_to_head", "y.stability"}
    assert bad[0].margin == pytest.approx(0.0) and not bad[0].stable and ca.full == 1


def test_laneless_run_prints_the_theory_per_component(capsys):
    from sandbox.cli import main

    assert main(["run", str(OPEN_ROAD), "--no-record", "--duration", "10"]) == 0
    out = capsys.readouterr().out
    assert "theory per component (Theorem 3.1): stable throughout, worst Y margin -0.6 1/s;" in out
    assert "theory monitor: not computed" not in out and "ideal twin: not computed" in out


def test_analyze_judges_an_open_roads_initial_fleet_per_component(tmp_path, capsys):
    import json

    from sandbox.cli import main

    p = tmp_path / "filled.yaml"
    text = OPEN_ROAD.read_text().replace("name: open_road", "name: filled")
    text = text.replace("demand:\n", "formation: {levels: 10, per_level: 3, x_f: [1, 2, 3], jitter_m: 0, jitter_mps: 0}\n"
                        "demand:\n")
    p.write_text(text)  # 10 levels of 3 cars, 20 m apart: one component behind 3 heads
    assert main(["analyze", str(p), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["fleet"] == "initial" and rep["cars"] == 30 and len(rep["components"]) == 1
    c = rep["components"][0]
    margin = max(np.roots([1.0, 1.2, 0.36]).real)  # mu = W = 1: lambda^2 + b lambda + k
    assert (c["cars"], c["heads"], c["levels"], c["laplacian_eigenvalues"]) == (30, 3, 10, [1.0])
    assert c["margin"] == pytest.approx(margin, abs=1e-6) and c["stable"] and rep["assumptions_failed"] == {}
    assert main(["analyze", str(p)]) == 0
    assert "the initial fleet: 30 cars in 1 component(s) behind 3 head(s)" in capsys.readouterr().out
