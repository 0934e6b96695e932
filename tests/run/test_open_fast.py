"""Issue 22, item 9: the open road's fast paths give the figures of the full computation.

The live theory's component analysis updates only the rows whose in-edges changed on an unchanged fleet
(:meth:`ComponentAnalysis._incremental`); replayed on the graphs of a real run it must give, update by
update, the labels, keys, margins, failing checks, heads and verdicts of the full pass. The detectors
skip the cars far from every detector and the pairing of an unchanged fleet: the figures must be those
of the plain computation (every car, paired through :func:`match_previous`).
"""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.io.scenario import parse_scenario
from sandbox.model.analysis import components as comp_mod
from sandbox.model.analysis.components import ComponentAnalysis
from sandbox.model.detectors import Detectors, LoopSpec, SectionSpec
from sandbox.model.graphs import NodeLayout, make_graph
from sandbox.run.assembly import observers_for
from sandbox.run.tick import Pipeline

#: benchmarks/bench.py's open workload at 600 cars: a road that starts full (20 levels of 30 cars, 10 m x 4 m),
#: fixed-headway demand at the formation's own flow; the jitter makes the cone graphs switch on most ticks.
DENSE = """
name: dense_stream
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 60, record_every: 10}
road: {width_m: 124, boundary: left, length_m: 203}
car: {length_m: 3.0, width_m: 1.5, mass_kg: 1000}
leader: {speed_mps: 5.0}
sensing:
  y: {cone_deg: 120, range_m: 15}
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 10}
  x: {b: 0.4, k: 0.001, g_m: 4}
formation: {levels: 20, per_level: 30, jitter_m: 0.3, jitter_mps: 0.05}
demand:
  - {rate_veh_per_h: 54000, headway: fixed, speed_mps: 5.0,
     x_m: [4, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 52, 56, 60,
           64, 68, 72, 76, 80, 84, 88, 92, 96, 100, 104, 108, 112, 116, 120]}
"""


@pytest.fixture(scope="module")
def updates():
    """The arguments of every component update of a dense stream's 60 s, and the detectors' samples."""
    calls, samples = [], []
    real = ComponentAnalysis.update

    def spy(self, gy, layout, ids, levels, g_y):
        calls.append((gy, layout, np.array(ids), np.array(levels), np.array(g_y, dtype=float)))
        return real(self, gy, layout, ids, levels, g_y)

    class _Samples:
        def on_tick(self, view):
            samples.append((view.t_s, view.ids.copy(), view.state.y.copy(), view.state.vy.copy()))

        def summary(self):
            return {}

    scn = parse_scenario(DENSE, "<dense stream>")
    ComponentAnalysis.update = spy
    try:
        Pipeline(scn, observers=[*observers_for(scn), _Samples()]).tick_to_end()
    finally:
        ComponentAnalysis.update = real
    return calls, samples


def _replay(calls, incremental: bool):
    ca = ComponentAnalysis(k=0.36, b=1.2, W=1.0, dt_s=0.05)
    taken = [0]
    if not incremental:
        ca._incremental = ca._refleet = lambda *a: None
    else:
        for name in ("_incremental", "_refleet"):
            inner = getattr(ca, name)

            def counted(*a, inner=inner):
                r = inner(*a)
                taken[0] += r is not None
                return r
            setattr(ca, name, counted)
    out = [ca.update(*c) for c in calls]
    return ca, out, taken[0]


def test_the_incremental_component_update_gives_the_full_passes_figures(updates, monkeypatch):
    calls, _ = updates
    # and with some graphs seen again (cache hits) and an unchanged graph twice
    assert len(calls) > 100
    calls = calls + calls[20:40] + [calls[50]] * 2
    full_ca, full, _ = _replay(calls, incremental=False)
    labelled = [0]
    real_label = comp_mod._label

    def label(*a):
        labelled[0] += 1
        return real_label(*a)
    monkeypatch.setattr(comp_mod, "_label", label)
    inc_ca, inc, taken = _replay(calls, incremental=True)
    # the fast paths ran (an unchanged fleet's, and the fleet change's) and mostly kept the partition
    assert taken > 100 and labelled[0] <= len(calls) // 3
    for a, b in zip(full, inc):
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.keys, b.keys)
        assert np.array_equal(a.new, b.new) and np.array_equal(a.head, b.head) and np.array_equal(a.mask, b.mask)
        assert np.array_equal(a.margin, b.margin, equal_nan=True)
        assert [v.as_dict() for v in a.verdicts] == [v.as_dict() for v in b.verdicts]
    counts = lambda c: (c.analyses, c.full, c.reused, c.cache_hits, c.updates)  # noqa: E731
    assert counts(full_ca) == counts(inc_ca) and inc_ca.cache_hits > 0 and inc_ca.reused > 0


def _eq_graph(edges, layout):
    """Edges (source row or 'v' for the target's virtual leader, target row), weights W / in-degree."""
    src = np.array([layout.virtual_leader(t) if s == "v" else s for s, t in edges])
    tgt = np.array([t for _, t in edges])
    w = 1.0 / np.bincount(tgt)[tgt]
    return make_graph(src, tgt, w, layout.size, canonical=False, equal_split=True)


def test_splits_merges_and_entries_follow_the_partition_or_fall_back():
    """Constructed switches: a bridge removed (a split: no path left, the components are found again), an
    edge removed with a detour left (the partition kept), two platoons joined, cars entering behind one
    platoon and alone; each update against a fresh full pass."""
    lay5, lay7 = NodeLayout(5, 0, 5), NodeLayout(7, 0, 7)
    ids5, ids7 = np.arange(10, 15), np.arange(10, 17)
    steps = [  # (layout, ids, levels, edges)
        (lay5, ids5, [1, 1, 2, 2, 3], [("v", 0), ("v", 1), (0, 2), (1, 2), (0, 3), (1, 3), (2, 4), (3, 4)]),
        (lay5, ids5, [1, 1, 2, 2, 3], [("v", 0), ("v", 1), (0, 2), (1, 2), (0, 3), (2, 4), (3, 4)]),  # detour
        (lay5, ids5, [1, 1, 2, 2, 3], [("v", 0), ("v", 1), (0, 2), (0, 3), (2, 4), (3, 4)]),  # split: 1 alone
        (lay5, ids5, [1, 1, 2, 2, 3], [("v", 0), ("v", 1), (0, 2), (1, 3), (0, 3), (2, 4), (3, 4)]),  # merge
        (lay7, ids7, [1, 1, 2, 2, 3, 4, 1], [("v", 0), ("v", 1), (0, 2), (1, 3), (0, 3), (2, 4), (3, 4), (4, 5),
                                             ("v", 6)]),  # car 15 behind car 14, car 16 alone
    ]
    inc = ComponentAnalysis(k=0.36, b=1.2, W=1.0, dt_s=0.05)
    for lay, ids, lv, edges in steps:
        g = _eq_graph(edges, lay)
        a = inc.update(g, lay, ids, np.array(lv), 20.0)
        b = ComponentAnalysis(k=0.36, b=1.2, W=1.0, dt_s=0.05).update(g, lay, ids, np.array(lv), 20.0)
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.keys, b.keys)
        assert [v.as_dict() for v in a.verdicts] == [v.as_dict() for v in b.verdicts]
    assert a.labels.tolist() == [0, 0, 0, 0, 0, 0, 1] and inc.updates == 5


def test_the_detectors_fast_paths_give_the_plain_figures(updates, monkeypatch):
    _, samples = updates
    specs = ([LoopSpec("a", 60.0, 5.0), LoopSpec("b", 190.0, 7.0)],
             [SectionSpec("s", 100.0, 140.0, 5.0), SectionSpec("t", 0.0, 203.0, 11.0)])
    fast = Detectors(*specs, ["car", "bus"], [4.5, 12.0])
    plain = Detectors(*specs, ["car", "bus"], [4.5, 12.0])
    plain._near = lambda y0, y1: None  # every car,
    plain._pair_by_slot = False  # paired through match_previous
    for t, ids, y, vy in samples:
        on = np.ones(ids.shape[0], dtype=bool)
        fast.update(t, ids, y, vy, ids % 2, on)
        plain.update(t, ids, y, vy, ids % 2, on)
    for name in ("a", "b"):  # equal to the last bit (NaN as NaN)
        assert fast.loop_total(name).count > 100
        np.testing.assert_equal(fast.loop_total(name), plain.loop_total(name))
        np.testing.assert_equal(fast.loop_intervals(name), plain.loop_intervals(name))
    for name in ("s", "t"):
        assert fast.section_total(name).density_veh_per_km > 0
        np.testing.assert_equal(fast.section_total(name), plain.section_total(name))
        np.testing.assert_equal(fast.section_intervals(name), plain.section_intervals(name))
