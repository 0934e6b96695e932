"""The recorder's shortcuts for the ghosts, the twin's boxes, the time series points and the named values
(``scalars``) write the very rows the code before them wrote (copies of it below), read back bit for bit: on a run
with the theory on and on call sequences that change, clear and resize what is drawn."""

from __future__ import annotations

import types

import numpy as np
import pytest
import rerun as rr

from sandbox.io import layout as L
from sandbox.io import recording as R
from sandbox.io.columns import XY, Column
from sandbox.io.recording import RerunRecorder
from sandbox.io.scenario import load_scenario
from sandbox.run.assembly import observers_for
from sandbox.run.tick import simulate

rerun_chunk = pytest.importorskip("rerun.chunk")


def _old_ghosts(self, tick, t_s, x_m, y_m, levels=None, why=None):
    if x_m is None or y_m is None:
        self.clear_ghosts(tick, t_s, why or "no current prediction")
        return
    xy = np.column_stack((np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64)))
    if not self._ghost_style:
        self._ghost_style = True
        self.rec.log(L.GHOSTS.path, rr.Boxes2D.from_fields(radii=[0.1], colors=[R._GHOST_COLOUR]), static=True)
    self._on_change(L.GHOSTS, R._GHOST_HALF_SIZES, tick, t_s,
                    np.ascontiguousarray(np.broadcast_to(self._half, xy.shape)),
                    lambda v: rr.Boxes2D.from_fields(half_sizes=v))
    self._time(tick, t_s)
    if self._ghosts_why:
        self._ghosts_why = False
        self.rec.log(L.GHOSTS_WHY.path, rr.Clear(recursive=False))
    self._buffered(L.GHOSTS, R._CENTERS, len(xy)).add(tick, t_s, centers=xy)
    self._ghosts_shown = True
    if levels is not None:
        self._on_change(L.GHOSTS, R._GHOST_LEVELS, tick, t_s, np.asarray(levels, dtype=np.uint16),
                        lambda v: rr.Boxes2D.from_fields(class_ids=v))


def _old_boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None):
    if type(centers) is XY:  # (the twin gives its columns since the sixteenth round; the old code took the stack)
        centers = np.column_stack(centers)
    c = np.asarray(centers, dtype=np.float64)
    self._on_change(path, f"{path}#half_sizes", tick, t_s,
                    np.ascontiguousarray(np.broadcast_to(np.asarray(half_sizes, dtype=np.float64), c.shape)),
                    lambda v: rr.Boxes2D.from_fields(half_sizes=v, radii=[0.08]))
    if color is not None:
        self._on_change(path, f"{path}#colour", tick, t_s, np.asarray(color, dtype=np.uint8),
                        lambda v: rr.Boxes2D.from_fields(colors=[tuple(int(k) for k in v)]))
    self._buffered(L.Entity(str(path)), R._CENTERS, len(c)).add(tick, t_s, centers=c)
    if labels is not None and path not in self._box_labels:
        self._box_labels.add(path)
        self.rec.log(path, rr.AnyValues(labels=R.pa.array([str(v) for v in labels])), static=True)


def _old_add_scalar(self, tick, t_s, value):
    self.ticks.append(tick)
    self.times.append(t_s)
    self.columns[0].append(value)


def _old_scalars(self, tick, t_s, values):
    series = self.__dict__.setdefault("_series_rows", {})
    for name, value in values.items():
        rows = series.get(name)
        if rows is None:
            declared = self.__dict__.setdefault("_declared_series", set(R.METRICS))
            entity = L.metric(name)
            if name not in declared:
                self.rec.log(entity.path, rr.SeriesLines(names=name), static=True)
                declared.add(name)
            rows = series[name] = self._buffered(entity, R._SCALARS)
        rows.add_scalar(tick, t_s, float(value))


def _recorder(path, scn, old: bool) -> RerunRecorder:
    rec = RerunRecorder.for_scenario(path, scn, recording_id="rows-exact", command=["test"], buffer_frames=8)
    if old:
        rec.ghosts = types.MethodType(_old_ghosts, rec)
        rec.boxes = types.MethodType(_old_boxes, rec)
        rec.scalars = types.MethodType(_old_scalars, rec)
    return rec


def _tables(path) -> dict:
    """Every entity's rows on the tick timeline, as arrow tables (row ids and the description, which names the time of writing, left out)."""
    store = rerun_chunk.RrdReader(str(path)).stream().collect()
    t = store.reader(index=L.TICK, contents="/**").to_arrow_table()
    keep = [n for n in t.column_names if "RowId" not in n and "summary" not in n.lower() and "/scenario/" not in n
            and "properties" not in n.lower()]
    return {n: t.column(n) for n in keep}


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert repr(a[k].to_pylist()) == repr(b[k].to_pylist()), k


def _pair(tmp_path, scn, drive):
    out = []
    for old in (True, False):
        p = tmp_path / f"{'old' if old else 'new'}.rrd"
        rec = _recorder(p, scn, old)
        patched = None
        if old:
            patched, R._Rows.add_scalar = R._Rows.add_scalar, _old_add_scalar
        try:
            drive(rec)
        finally:
            if patched is not None:
                R._Rows.add_scalar = patched
            rec.close()
        out.append(_tables(p))
    return out


def test_a_run_with_the_theory_records_the_rows_of_the_code_before(tmp_path):
    scn = load_scenario("scenarios/quick_convoy.yaml", ["time.duration_s=4", "time.record_every=2"])

    def drive(rec):
        simulate(scn, rec, observers=observers_for(scn, rec, theory=True))

    old, new = _pair(tmp_path, scn, drive)
    assert any("ghosts" in k for k in old) and any("ideal" in k for k in old)
    _assert_same(old, new)


def test_ghosts_and_boxes_that_change_clear_and_resize_record_the_rows_of_the_code_before(tmp_path):
    scn = load_scenario("scenarios/quick_convoy.yaml", ["time.duration_s=1"])
    def drive(rec):
        rng = np.random.default_rng(7)
        half = np.array([0.9, 2.25])
        for tick in range(40):
            t = 0.1 * tick
            n = 5 if tick < 15 else 7
            x, y = rng.normal(size=n), rng.normal(size=n) * 10
            if tick in (6, 7):
                rec.ghosts(tick, t, None, None, why="test: none")
            elif tick == 9:
                rec.ghosts(tick, t, list(x), list(y), levels=np.arange(n))  # lists, as a caller may give
            else:
                rec.ghosts(tick, t, x, y, levels=np.arange(n) % (2 if tick < 20 else 3))
            if tick == 25:
                half = np.array([1.0, 2.0])  # other sizes: logged again
            if tick == 30:
                half = np.array([np.nan, 2.0])  # NaN sizes never compare equal: logged every call
            sizes = np.tile(half, (n, 1)) if tick in (33, 34) else half  # per-box sizes
            centers = XY(x, y) if tick % 3 else np.column_stack((x, y))  # (both kinds of centres)
            rec.boxes(tick, t, "world/ideal/cars", centers, sizes,
                      labels=[f"c{i}" for i in range(n)],
                      color=np.array([200, 200, 200]) if 20 <= tick < 23 else (200, 200, 200) if tick < 35 else (10, 20, 30))
            rec.scalars(tick, t, {"a": float(x[0]), "b": np.float64(y[0]), "c": 1})  # float, numpy and int values

    old, new = _pair(tmp_path, scn, drive)
    assert any("ghosts" in k for k in old)
    _assert_same(old, new)


def test_the_float_shortcut_of_a_series_keeps_the_parts_the_general_append_keeps():
    a, b = R._Rows(L.metric("x"), R._SCALARS), R._Rows(L.metric("x"), R._SCALARS)
    values = [1.5, np.float64(2.5), 3, float("nan"), -0.0, np.float32(0.25)]
    for i, v in enumerate(values):
        a.add_scalar(i, 0.1 * i, v)
        _old_add_scalar(b, i, 0.1 * i, v)
    pa_, pb_ = a.columns[0].parts, b.columns[0].parts
    assert [type(p) for p in pa_] == [type(p) for p in pb_]
    assert repr(pa_) == repr(pb_)
    assert isinstance(a.columns[0], Column)
