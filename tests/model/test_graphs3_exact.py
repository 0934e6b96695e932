"""Issue 26, sixth round: the switch log fed from sensing's carried pair decisions, the formation term patched at the
targets that switched, and the snapshot's extremes from the batch read's block give the very values of the
general code (:func:`sandbox.model.switches.edge_diff`, :func:`sandbox.model.laws.formation_offsets`, one
reduction per array), checked here on every tick of varied runs: switching formations (the X edge list rebuilt
and edited), an open road with its fleet changes, obstacles, a ring.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sandbox.model.sensing as sensing_mod
import sandbox.model.switches as switches_mod
import sandbox.run.traffic as traffic_mod
from sandbox.engine.world import World
from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.model import pair_delta
from sandbox.model.extremes import extremes, remember
from sandbox.model.graphs import NodeLayout, make_graph, split_weights
from sandbox.model.laws import formation_offsets
from sandbox.model.sensing import SensingCache, SensingParams, sense
from sandbox.model.switches import edge_diff
from sandbox.run.records import NullRecorder
from sandbox.run.tick import Pipeline

ROOT = Path(__file__).resolve().parents[2]


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _formation(rng, levels_n=8, per=9):
    """Rows at the X range, a few cars near the level tolerance and a cone (tests/model/test_graphs2_exact.py)."""
    lv = np.repeat(np.arange(levels_n), per)
    col = np.tile(np.arange(1, per + 1), levels_n)
    x = 4.5 * col + rng.uniform(-0.05, 0.05, lv.size)
    y = 9.0 * (levels_n - lv) + rng.uniform(-0.05, 0.05, lv.size)
    odd = (col == 4) & ((lv == 2) | (lv == 5))
    y[odd] -= 0.9
    x[(col == 7) & (lv == 3)] += 1.2
    y[(col == 5) & (lv == 4)] += 2.5
    return x, y, 4.5 * (per + 1)


@pytest.mark.parametrize("few", [64, 0])  # (the flips sorted as Python lists, or as arrays: pair_delta.FEW_FLIPS)
@pytest.mark.parametrize("edit", [False, True])  # (the X edge list rebuilt, or edited: pair_delta.EDIT_PAIRS)
@pytest.mark.parametrize("case", [dict(), dict(x_cone_deg=150.0, level_rule="hops")])
def test_sensed_x_switch_is_the_general_diff_and_patches_c(case, edit, few, monkeypatch):
    """Every tick whose X graph comes with its switch (SensingCache.x_switch): the edges are edge_diff's, in its
    order and dtype, and the formation term patched at their targets is formation_offsets' bit for bit."""
    monkeypatch.setattr(pair_delta, "EDIT_PAIRS", 0 if edit else 10**9)
    monkeypatch.setattr(pair_delta, "FEW_FLIPS", few)
    monkeypatch.setattr(sensing_mod, "FEW_EDGES", 32 if few else 0)
    few_edits = []
    real_few = sensing_mod._edited_few
    monkeypatch.setattr(sensing_mod, "_edited_few", lambda *a: few_edits.append(1) or real_few(*a))
    rng = np.random.default_rng(23)
    p = SensingParams(**{**dict(y_cone_deg=120.0, y_range_m=14.5, x_cone_deg=180.0, x_range_m=9.0,
                                level_tol_m=1.0, W=2.0), **case})
    x, y, width = _formation(rng)
    n = x.size
    layout = NodeLayout(n)
    left, right = np.zeros(n), np.full(n, width)
    xf = np.concatenate((rng.uniform(0, 10, n), rng.uniform(0, 10, layout.size - n)))
    cache = SensingCache()
    last, known_ticks, switched = None, 0, 0
    for tick in range(240):
        x = x + rng.normal(0, 0.004, n)
        y = y + 0.3 + rng.normal(0, 0.004, n)
        if tick % 70 == 69:
            x[int(rng.integers(0, n))] += 0.8
        got = sense(x, y, left, right, layout, p, cache)
        g = got.x  # (whichever way it was made: the arrays make_graph gives for its edge list)
        want = make_graph(g.src, g.tgt, split_weights(g.tgt, p.W, n), layout.size, canonical=False, equal_split=True)
        assert g.fp == want.fp and _identical(g.tsum, want.tsum) and _identical(g.w, want.w) and g.equal_split
        assert _identical(g.src, want.src) and _identical(g.tgt, want.tgt)
        sw = cache.x_switch
        if last is not None and not got.x.same_edges(last):
            switched += 1
        if sw is not None:
            assert sw[0] is last and sw[1] is got.x  # (an X range flip may give or take no edge: none then)
            new, gone = edge_diff(last, got.x, layout.size)
            assert _identical(sw[2], new) and _identical(sw[3], gone)
            C_last = formation_offsets(last, xf, n)
            patched = traffic_mod.patched_offsets(C_last, got.x, xf, n, sw[2], sw[3])
            assert _identical(patched, formation_offsets(got.x, xf, n))
            known_ticks += 1
        last = got.x
    assert switched > 20 and known_ticks > 15  # (most switches came with their edges)
    assert (len(few_edits) > 10) if few else not few_edits  # (the rebuilt or edited list: its graph edited)


class _Checked:
    """Every switch the log records and every C the traffic gives, against the general code."""

    def __init__(self, monkeypatch):
        self.known = self.switches = self.patched = 0
        record, offsets = switches_mod.SwitchLog.record, traffic_mod.Traffic._offsets
        check = self

        def checked_record(log, tick, t_s, axis, before, after, known=None):
            sw = record(log, tick, t_s, axis, before, after, known)
            new, gone = edge_diff(before, after, log.layout.size)
            assert _identical(sw.appeared, new) and _identical(sw.disappeared, gone), (tick, axis)
            check.switches += 1
            check.known += known is not None and known[0] is before and known[1] is after
            return sw

        def checked_offsets(traffic, x_graph, known=None):
            last = traffic._c_last
            C = offsets(traffic, x_graph, known)
            assert _identical(C, formation_offsets(x_graph, traffic.nodes.xf, traffic.n))
            check.patched += (known is not None and last is not None and known[0] is last[0]
                              and last[0] is not x_graph)
            return C

        monkeypatch.setattr(switches_mod.SwitchLog, "record", checked_record)
        monkeypatch.setattr(traffic_mod.Traffic, "_offsets", checked_offsets)


@pytest.mark.parametrize("edit", [False, True])
def test_pipeline_switch_log_and_c_on_a_switching_formation(edit, monkeypatch):
    monkeypatch.setattr(pair_delta, "EDIT_PAIRS", 0 if edit else 10**9)
    chk = _Checked(monkeypatch)
    import sys
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench

    scn = parse_scenario(bench.scenario_text(196, 400, 10, "switching"))
    out = Pipeline(scn, NullRecorder()).tick_to_end()
    assert out.status == "completed"
    assert chk.switches > 40 and chk.known > 20 and chk.patched > 20


@pytest.mark.parametrize("name, overrides, patched", [
    ("open_road.yaml", ("time.duration_s=80",), False),  # fleet changes: entries and exits (other graphs)
    ("paper_obstacle.yaml", ("time.duration_s=130",), False),  # obstacle edges join the X graph
    ("sugiyama_ring.yaml", ("time.duration_s=20",), False),  # a ring's sensing
    ("paper_lane_change.yaml", ("time.duration_s=900",), True),  # a lane change: switches, x_f changes
])
def test_pipeline_switch_log_and_c_elsewhere(name, overrides, patched, monkeypatch):
    """The general code wherever the graph is not sensing's own (virtual leaders, obstacle edges, a ring), the
    known switch where it is: the same switches and C either way."""
    chk = _Checked(monkeypatch)
    scn = load_scenario(ROOT / "scenarios" / name, list(overrides))
    out = Pipeline(scn, NullRecorder()).tick_to_end()
    assert out.status == "completed" and chk.switches > 0
    assert (chk.patched > 0) if patched else (chk.known == chk.patched == 0)


def test_block_extremes_equal_one_reduction_per_row():
    """min and max along the rows of a (4, n) block: the very floats (NaN, infinities and signed zeros)."""
    rng = np.random.default_rng(5)
    values = np.array([0.0, -0.0, 1.0, -1.0, np.nan, np.inf, -np.inf, 2.5, 1e-300])
    for trial in range(600):
        n = int(rng.integers(1, 200))
        v = rng.choice(values, size=(4, n)) if trial % 2 else rng.normal(0, 3, (4, n))
        v = np.ascontiguousarray(v)
        rows = (v[0], v[1], v[2], v[3])
        want = remember(*rows)
        got = remember(*rows, block=v)
        assert [np.float64(a).tobytes() for pair in got for a in pair] == \
            [np.float64(a).tobytes() for pair in want for a in pair]
        assert all(type(a) is float for pair in got for a in pair)
        assert extremes(rows[2]) == got[2]
    empty = np.zeros((4, 0))
    assert remember(*empty, block=empty) == [(np.inf, -np.inf)] * 4


def test_world_block_of_the_last_read_only():
    n = 6
    w = World(np.arange(n) * 5.0, np.zeros(n), np.zeros(n), np.ones(n), car_length_m=4.0, car_width_m=2.0,
              mass_kg=1000.0, road_width_m=40.0, y_min_m=-100.0, y_max_m=100.0)
    st = w.read()
    block = w.block_of(st)
    assert block.shape == (4, n) and all(a.base is block for a in st)
    assert all(_identical(block[i], a) for i, a in enumerate(st))
    assert w.block_of(st._replace(x=st.x.copy())) is None
    w.step(np.zeros(n), np.zeros(n), 0.1, 1)
    st2 = w.read()
    assert w.block_of(st) is None and w.block_of(st2) is not None


def test_act_skips_the_reverse_clip_only_where_it_returns_the_commands(monkeypatch):
    """Pipeline._never_reverse's early return (the snapshot's remembered smallest vy) against ReverseLog.apply on
    every tick of a run whose cars brake to a stop: the very commands, and the clip's record as before."""
    from sandbox.run.no_reverse import ReverseLog

    calls, ticks = [0], [0]
    apply, never_reverse = ReverseLog.apply, Pipeline._never_reverse

    def counted(log, *a):
        calls[0] += 1
        return apply(log, *a)

    def checked(pipe):
        want = apply(ReverseLog(NullRecorder()), pipe.tick_index, pipe.t_s, pipe.ids, pipe.ay.copy(), pipe.state.vy,
                     pipe.dt)
        never_reverse(pipe)
        assert _identical(pipe.ay, want), pipe.tick_index
        ticks[0] += 1

    monkeypatch.setattr(ReverseLog, "apply", counted)
    monkeypatch.setattr(Pipeline, "_never_reverse", checked)
    out = Pipeline(load_scenario(ROOT / "scenarios" / "hard_brake.yaml"), NullRecorder()).tick_to_end()
    nr = out.extras["no_reverse"]
    assert nr["cars_stopped"] == 9 and nr["car_ticks"] > 0 and nr["first"]["tick"] > 100
    assert 0 < calls[0] < ticks[0]  # (the run's own calls: skipped on the ticks far from a stop, not on the others)


def test_edited_few_equals_a_full_build():
    """sensing._edited_few (Python integers modulo 2^64) against make_graph of the edited list, large node indices
    included (the keys' products wrap)."""
    rng = np.random.default_rng(37)
    for trial in range(300):
        n = int(rng.integers(1, 40)) if trial % 10 else int(rng.integers(100_000, 400_000))
        size = 3 * n + 1
        m = int(rng.integers(1, 120))
        keys = np.unique(rng.integers(0, size, m) * n + rng.integers(0, n, m))
        rng.shuffle(keys)
        src, tgt = keys // n, keys % n
        g = make_graph(src, tgt, split_weights(tgt, 2.0, n), size, canonical=False, equal_split=True)
        gone = rng.random(src.size) < 0.1
        k = int(rng.integers(0, 5))
        new = np.setdiff1d(np.unique(rng.integers(0, size, k) * n + rng.integers(0, n, k)), keys)
        ns, nt = new // n, new % n
        keep_s, keep_t = src[~gone], tgt[~gone]
        at = np.sort(rng.integers(0, keep_s.size + 1, ns.size))
        s2, t2 = np.insert(keep_s, at, ns), np.insert(keep_t, at, nt)
        if s2.size == 0:
            continue
        got, deg = sensing_mod._edited_few(g, np.bincount(tgt, minlength=n), s2, t2, np.column_stack((ns, nt)),
                                           np.column_stack((src[gone], tgt[gone])), 2.0)
        want = make_graph(s2, t2, split_weights(t2, 2.0, n), size, canonical=False, equal_split=True)
        assert got.fp == want.fp and _identical(got.tsum, want.tsum) and _identical(got.w, want.w)
        assert _identical(deg, np.bincount(t2, minlength=n)) and got.equal_split
