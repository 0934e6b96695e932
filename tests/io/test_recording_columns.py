"""The recorder's buffered columns (sandbox.io.columns, issue 26) send what the general path sends.

Rows of every kind the recorder buffers (positions and translations as float64 or float32, class ids,
``AnyValues`` arrays, time series points), and rows that leave the flat buffer part-way (another dtype,
a list, strings, line strips), give the very descriptors, arrow arrays and partitions as concatenating the
rows' copies and letting rerun convert them (:func:`sandbox.io.columns.general_column`); a buffer that
rerun still views is never written again.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr

from sandbox.io.columns import Column, general_column


def _same(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g.component_descriptor() == w.component_descriptor()
        ga, wa = g.as_arrow_array(), w.as_arrow_array()
        assert ga.type == wa.type and ga.equals(wa), (g.component_descriptor(), ga, wa)


def _rows(rng, kind, n_rows):
    out = []
    for r in range(n_rows):
        m = int(rng.integers(0, 6))
        if kind == "vec2":
            out.append(rng.normal(0, 1e3, (m, 2)) if r % 3 else rng.normal(0, 1e3, (m, 2)).astype(np.float32))
        elif kind == "vec3":
            out.append(rng.normal(0, 1e3, (1, 3)) if r % 2 else [[1.0, -1.0, 1.0]])
        elif kind == "class_ids":
            out.append(rng.integers(0, 1000, m).astype(np.uint16))
        elif kind == "any":
            out.append(rng.normal(0, 1e3, m) if r % 4 else [float(rng.normal())])
        elif kind == "scalars":
            out.append(float(rng.normal()))
    return out


FIELDS = {"vec2": (rr.Boxes2D, "centers"), "vec3": (rr.Transform3D, "translation"),
          "class_ids": (rr.Points2D, "class_ids"), "any": (None, "x_m"), "scalars": (rr.Scalars, "scalars")}


def _general(arch, comp, rows):
    parts = [v if type(v) is float or isinstance(v, pa.Array) else np.array(v, copy=True) for v in rows]
    return general_column(arch, comp, parts)


def test_buffered_columns_equal_the_general_path():
    rng = np.random.default_rng(26)
    for kind, (arch, comp) in FIELDS.items():
        col = Column(arch, comp, rows_hint=4)
        for batch in range(5):  # several sends: the buffer grows, is handed over and (once let go) reused
            rows = _rows(rng, kind, int(rng.integers(1, 12)))
            for v in rows:
                col.append(v)
            assert len(col) == len(rows)
            _same(col.take(), _general(arch, comp, rows))


def test_rows_that_leave_the_buffer_part_way_equal_the_general_path():
    rng = np.random.default_rng(7)
    cases = [
        (None, "x_m", [rng.normal(size=3), rng.normal(size=2), rng.integers(0, 9, 4)]),  # int64 after float64
        (None, "x_m", [rng.integers(0, 9, 3), rng.normal(size=2)]),  # int64 first: never buffered
        (rr.Boxes2D, "centers", [rng.normal(size=(2, 2)), rng.integers(0, 9, (3, 2)), rng.normal(size=(1, 2))]),
        (rr.Points2D, "class_ids", [np.arange(3, dtype=np.uint16), np.arange(2), np.arange(4, dtype=np.uint16)]),
        (rr.Points2D, "positions", [rng.normal(size=(2, 2)), rng.normal(size=(2, 3))[:, :2].T[:2].T]),  # a view
        (rr.Points2D, "labels", [pa.array(["B1", "B2"]), pa.array(["B3"])]),  # strings: never buffered
        (rr.LineStrips2D, "strips", [[rng.normal(size=(5, 2))], [rng.normal(size=(5, 2))]]),  # line strips
    ]
    for arch, comp, rows in cases:
        col = Column(arch, comp)
        for v in rows:
            col.append(v)
        _same(col.take(), _general(arch, comp, rows))
        again = [rows[-1]]  # after a send that left the buffer, the next rows start afresh
        col.append(again[0])
        _same(col.take(), _general(arch, comp, again))


def test_a_buffer_rerun_still_views_is_not_written_again():
    col = Column(None, "x_m", rows_hint=2)
    col.append(np.ones(3))
    col.append(np.ones(3))
    first = col.take()
    held = first[0].as_arrow_array()  # as rerun's chunk holds it until written
    col.append(np.full(3, 2.0))
    col.append(np.full(3, 2.0))
    second = col.take()
    assert held.flatten().to_pylist() == [1.0] * 6
    assert second[0].as_arrow_array().flatten().to_pylist() == [2.0] * 6
    del first, held  # let go: the next rows may reuse it, and still send their own values
    col.append(np.full(3, 3.0))
    assert col.take()[0].as_arrow_array().flatten().to_pylist() == [3.0] * 3


def test_the_arrows_edge_reads_are_the_mask_and_the_gather():
    """RerunRecorder._edge_reads: for edge arrays seen again, the leader's edges as indices and the targets as a
    slice when they are 0, 1, ...: the very values of ``src == n`` and ``x[tgt]``."""
    from types import SimpleNamespace

    from sandbox.io.recording import RerunRecorder

    rng = np.random.default_rng(4)
    me = SimpleNamespace(_reads={})
    for trial in range(200):
        n = int(rng.integers(1, 20))
        k = n if trial % 2 else int(rng.integers(0, 2 * n))
        tgt = np.arange(k) if trial % 2 else np.sort(rng.integers(0, n, k))
        src = rng.integers(0, 3 * n + 1, k)
        src[rng.random(k) < 0.2] = n  # the leader
        x = rng.normal(size=3 * n + 1)
        for sighting in range(3):
            lead, tr = RerunRecorder._edge_reads(me, "y", src, tgt, n)
            ox = x[src]
            ox[lead] = 99.0
            want = x[src]
            want[src == n] = 99.0
            assert np.array_equal(ox, want) and np.array_equal(x[tr], x[tgt]), (trial, sighting)
