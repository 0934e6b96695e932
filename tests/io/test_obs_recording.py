"""The graphs' edges and arrows are buffered with the frames (issue 26, fifth round): the recording reads back as
when each was a ``rec.log`` call at its tick (the recorder as it was: its two calls, copied below).

Both recorders record the same runs (a switching formation, whose x graph changes at every frame, and a
single file, whose x graph is empty); the graph entities' tables, and everything ``read_recording`` and
``export_tables`` make of the files, are equal.
"""

from __future__ import annotations

import types
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from conftest import script_module

from sandbox.io import layout as L
from sandbox.io.export import export_tables
from sandbox.io.readback import read_recording
from sandbox.io.recording import RerunRecorder
from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.run.assembly import observers_for
from sandbox.run.tick import simulate

rerun_chunk = pytest.importorskip("rerun.chunk")
ROOT = Path(__file__).resolve().parents[2]


def _bench():
    """benchmarks/bench.py (its switching formation), loaded from its file: the benchmarks are no package."""
    return script_module("benchmarks/bench.py", "_obs_bench")


def _old_edges(self, axis, tick, t_s, src, tgt_ids, w):
    self._time(tick, t_s)
    self.rec.log(L.graph(axis).path, rr.AnyValues(**dict(zip(L.EDGE_FIELDS, (
        pa.array(src.astype(np.int64)), pa.array(tgt_ids), pa.array(w))))))


def _old_arrows(self, axis, tick, t_s, origins, vectors):
    self._time(tick, t_s)
    self.rec.log(L.graph(axis).path, rr.Arrows2D.from_fields(origins=origins, vectors=vectors))


def _same(u, v) -> bool:
    """Equal values, bit for bit (NaN equal to NaN), in tables of lists, arrays and dicts."""
    if isinstance(u, dict):
        return isinstance(v, dict) and u.keys() == v.keys() and all(_same(u[k], v[k]) for k in u)
    if isinstance(u, np.ndarray) or isinstance(v, np.ndarray):
        u, v = np.asarray(u), np.asarray(v)
        if u.dtype == object or v.dtype == object:
            return u.shape == v.shape and all(_same(a, b) for a, b in zip(u.tolist(), v.tolist()))
        return u.dtype == v.dtype and u.shape == v.shape and u.tobytes() == v.tobytes()
    if isinstance(u, (list, tuple)):
        return isinstance(v, (list, tuple)) and len(u) == len(v) and all(_same(a, b) for a, b in zip(u, v))
    if isinstance(u, float) and isinstance(v, float) and u != u:
        return v != v
    return u == v


def _record(scn, path: Path, old: bool, **kwargs):
    rec = RerunRecorder.for_scenario(path, scn, recording_id="obs-recording", command=["test"], **kwargs)
    if old:
        rec._log_edges = types.MethodType(_old_edges, rec)
        rec._log_arrows = types.MethodType(_old_arrows, rec)
    try:
        simulate(scn, rec, observers=observers_for(scn, rec, theory=False))
    finally:
        rec.close()


def _scenarios():
    bench = _bench()

    switching = parse_scenario(bench.scenario_text(196, 200, 2, "switching"), "<switching 196>")
    single = load_scenario(ROOT / "scenarios" / "quick_convoy.yaml", ["time.duration_s=6", "time.record_every=2"])
    return {"switching": switching, "single_file": single}


@pytest.mark.parametrize("name", ["switching", "single_file"])
def test_buffered_graphs_read_back_as_logged_ones(tmp_path, name):
    scn = _scenarios()[name]
    paths = [tmp_path / "old.rrd", tmp_path / "new.rrd"]
    for p, old in zip(paths, (True, False)):
        _record(scn, p, old, buffer_frames=16)  # (several sends)
    stores = [rerun_chunk.RrdReader(str(p)).stream().collect() for p in paths]
    rows = 0
    for axis in ("y", "x"):
        old, new = (s.reader(index=L.TICK, contents=f"/world/graph/{axis}").to_arrow_table() for s in stores)
        assert old.column_names == new.column_names
        assert old.equals(new), axis
        rows += old.num_rows
    assert rows > 20
    a, b = read_recording(paths[0]), read_recording(paths[1])
    assert a.graph_changes == b.graph_changes and a.edges.keys() == b.edges.keys()
    if name == "switching":
        assert len(a.graph_changes["x"]) > 10
    for k in a.edges:
        assert all(np.array_equal(u, v) for u, v in zip(a.edges[k], b.edges[k]))
    ta, tb = export_tables(a), export_tables(b)
    assert ta.keys() == tb.keys()
    for k in ta:
        assert _same(ta[k], tb[k]), k


def test_empty_and_odd_edge_sets_read_back_as_logged_ones(tmp_path):
    """Edge sets and arrows of every size, empty ones included, at ticks of their own, through both paths."""
    scn = _scenarios()["single_file"]
    rng = np.random.default_rng(26)
    rows = []
    for tick in range(0, 60, 3):
        m = int(rng.choice([0, 0, 1, 5, 40]))
        src = rng.integers(0, 300, m).astype(np.int64)
        ends = rng.normal(0, 50, (m, 4))
        rows.append((tick, 0.1 * tick, m, src, src + 7, rng.random(m), ends[:, 0:2], ends[:, 2:4] - ends[:, 0:2]))
    paths = [tmp_path / "old.rrd", tmp_path / "new.rrd"]
    for p, old in zip(paths, (True, False)):
        rec = RerunRecorder.for_scenario(p, scn, recording_id="obs-recording", command=["test"], buffer_frames=4)
        if old:
            rec._log_edges = types.MethodType(_old_edges, rec)
            rec._log_arrows = types.MethodType(_old_arrows, rec)
        for tick, t_s, m, src, tgt, w, origins, vectors in rows:
            axis = "x" if tick % 2 else "y"
            if m != 5:
                rec._log_edges(axis, tick, t_s, src, tgt, w)
            rec._log_arrows(axis, tick, t_s, origins, vectors)
            if tick % 9 == 0:
                rec._send()
        rec.close()
    stores = [rerun_chunk.RrdReader(str(p)).stream().collect() for p in paths]
    for axis in ("y", "x"):
        old, new = (s.reader(index=L.TICK, contents=f"/world/graph/{axis}").to_arrow_table() for s in stores)
        assert old.column_names == new.column_names and old.num_rows >= 8
        assert old.equals(new), axis
        assert any(v == [] for v in new.column(f"/world/graph/{axis}:edge_src_node").to_pylist())


def test_the_buffered_graph_rows_count_towards_the_byte_bound(tmp_path):
    """A send when the buffered edges and arrows reach the byte bound, not only the cars' rows."""
    bench = _bench()

    scn = parse_scenario(bench.scenario_text(49, 40, 1, "switching"), "<switching 49>")
    rec = RerunRecorder.for_scenario(tmp_path / "b.rrd", scn, recording_id=str(uuid.uuid4()), command=["test"],
                                     buffer_bytes=64 * 49 * 3)
    sent = []
    orig = rec._send
    rec._send = lambda: (sent.append(rec._n_frames), orig())[1]
    try:
        simulate(scn, rec, observers=observers_for(scn, rec, theory=False))
    finally:
        rec.close()
    assert sent and sent[0] < 3  # (the cars alone would fill the bound at the third frame)


@pytest.mark.parametrize("name", ["switching", "single_file", "steady"])
def test_the_skip_test_by_nodes_decides_as_the_test_by_edges(tmp_path, name):
    """Arrows of unchanged edges are redrawn only when some end moved beyond the tolerance: the test over the
    nodes (a bound) never skips a frame the test over the edges would draw, so the recordings are the same."""
    scn = _scenarios()[name] if name != "steady" else load_scenario(
        ROOT / "scenarios" / "paper_steady.yaml", ["time.duration_s=60", "time.record_every=3"])
    paths = [tmp_path / "edges.rrd", tmp_path / "nodes.rrd"]
    taken = []
    for p, by_nodes in zip(paths, (False, True)):
        rec = RerunRecorder.for_scenario(p, scn, recording_id="obs-recording", command=["test"])
        within = rec._nodes_within
        rec._nodes_within = ((lambda *a: taken.append(within(*a)) or taken[-1]) if by_nodes
                             else (lambda *a: False))
        try:
            simulate(scn, rec, observers=observers_for(scn, rec, theory=False))
        finally:
            rec.close()
    stores = [rerun_chunk.RrdReader(str(p)).stream().collect() for p in paths]
    for axis in ("y", "x"):
        a, b = (s.reader(index=L.TICK, contents=f"/world/graph/{axis}").to_arrow_table() for s in stores)
        assert a.equals(b), axis
    assert sum(taken) >= 3  # skipped by nodes
    if name != "switching":
        assert len(taken) > sum(taken)  # and left to the edges' test (moved beyond the tolerance)


def test_the_arrow_vectors_in_place_are_the_formula():
    from sandbox.io.recording import _arrow_vectors

    rng = np.random.default_rng(5)
    for trial in range(1500):
        m = int(rng.integers(0, 40))
        tails = rng.normal(0, 30, (m, 2))
        heads = tails + rng.normal(0, 10, (m, 2)) * (rng.random((m, 1)) < 0.8)  # some of length 0
        if m and trial % 5 == 0:
            heads[0, 0] = np.nan
        if m > 1 and trial % 7 == 0:
            heads[1] = tails[1] + [1e-310, 0.0]
        car = float(rng.choice([3.0, 4.5, 12.0]))
        vec = heads - tails
        length = np.hypot(vec[:, 0], vec[:, 1])
        shrink = np.minimum(0.5 * car, 0.3 * length)
        want = vec * np.where(length > 0, (length - shrink) / np.maximum(length, 1e-12), 0.0)[:, None]
        assert _arrow_vectors(tails, heads, car).tobytes() == want.tobytes(), trial


def test_rows_an_observer_makes_before_the_first_frame_hold_one_send(tmp_path):
    """The near misses, ghosts and twin boxes of tick 0 come before the first frame: their buffers hold the frames
    one send holds for that many cars (the byte bound's), as every other row's, not ``buffer_frames``."""
    bench = _bench()
    scn = parse_scenario(bench.scenario_text(400, 4, 1, "switching"), "<switching 400>")
    rec = RerunRecorder.for_scenario(tmp_path / "h.rrd", scn, recording_id=str(uuid.uuid4()), command=["test"],
                                     buffer_bytes=64 * 400 * 3)
    try:
        per_send = 3  # (the byte bound over 64 bytes a car)
        assert per_send < rec._buffer_frames
        simulate(scn, rec, observers=observers_for(scn, rec, theory=True))
        made = {e: r for e, r in rec._rows.items() if str(e) in (str(L.TTC), str(L.GHOSTS), "world/ideal/cars")}
        assert len(made) == 3
        for rows in made.values():
            for col in rows.columns:
                assert abs(col.hint) <= per_send * 400, (rows.entity, col.hint)
    finally:
        rec.close()
