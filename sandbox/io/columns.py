"""Buffered component columns for rerun's ``send_columns`` (the rows of :mod:`sandbox.io.recording`).

A buffered entity keeps, per field, its rows' values until the send. :class:`Column` writes each row
straight into one flat buffer of the type rerun stores the component in (float32 vectors for positions,
translations and scales, uint16 class ids, float64 scalars and ``AnyValues``): no copy per row, no
concatenation at the send, and rerun's own conversion of the buffer is a view (a cast to float32 on
writing rounds exactly as rerun's cast at the send). Everything else (strings, line strips, a value
of another dtype or shape) keeps the rows' parts and is sent by :func:`general_column`, the reference
the buffered path is tested against (tests/io/test_recording_columns.py): the same descriptor, the same
arrow array, the same partition.
"""

from __future__ import annotations

import sys

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun import encodings
from rerun._baseclasses import ComponentColumn

from sandbox.model.state import XY

__all__ = ["XY", "Column", "general_column"]

_F32 = np.dtype(np.float32)
_F64 = np.dtype(np.float64)
_U16 = np.dtype(np.uint16)


def general_column(arch, comp: str, parts: list) -> list[ComponentColumn]:
    """The column of one field from its rows' parts: concatenated and converted by rerun (``arch`` None: an
    ``AnyValues`` component ``comp`` of the concatenation as a pyarrow array)."""
    if isinstance(parts[0], pa.Array):  # strings: rerun converts a numpy str array element by element
        data = pa.concat_arrays(parts)
        lengths = [len(p) for p in parts]
    elif all(type(p) is float for p in parts):  # time series points (add_scalar): one value a row
        data = np.array(parts, dtype=np.float64)
        lengths = [1] * len(parts)
    else:
        parts = [np.array([p]) if type(p) is float else p for p in parts]
        data = np.concatenate(parts, axis=0)
        lengths = [p.shape[0] for p in parts]
    if arch is None:
        # A pyarrow array skips rerun's per-element Python conversion of plain sequences.
        col = rr.AnyValues.columns(**{comp: pa.array(data)})
    else:
        col = arch.columns(**{comp: data})
    return list(col.partition(lengths))


def _kind(arch, comp: str) -> tuple:
    """``(batch class, descriptor, buffer dtypes, row shape)`` of a field: the component batch class and
    descriptor rerun's ``arch.columns`` would use (None for ``AnyValues``), the dtypes of a row that is
    buffered flat (the first one is the buffer's; empty: never buffered) and the shape of an instance."""
    if arch is None:
        return None, None, (_F64,), ()  # AnyValues of float64 arrays
    field = {f.name: f for f in getattr(arch, "__attrs_attrs__", ())}.get(comp)  # (an archetype is an attrs class)
    batch = getattr(getattr(field, "converter", None), "__self__", None)
    describe = getattr(arch, f"descriptor_{comp}", None)
    if batch is None or describe is None:
        return None, None, (), ()
    for base, dtypes, shape in ((encodings.Vec2DBatch, (_F32, _F64), (2,)), (encodings.Vec3DBatch, (_F32, _F64), (3,)),
                                (encodings.ClassIdBatch, (_U16,), ())):
        if issubclass(batch, base):
            return batch, describe(), dtypes, shape
    return batch, describe(), (), ()  # (Float64Batch: time series points, kept as floats until the send)


_KINDS: dict[tuple, tuple] = {}

#: Buffers of past sends a column keeps for reuse (:attr:`Column.spare`).
SPARES = 2

try:  # (numpy's switch for madvise(MADV_HUGEPAGE) on its allocations of 4 MiB and more; private, hence the guard)
    from numpy._core.multiarray import _get_madvise_hugepage, _set_madvise_hugepage
except ImportError:  # pragma: no cover - another numpy: its allocations as they are
    _get_madvise_hugepage = _set_madvise_hugepage = None


def _empty_small_pages(shape: tuple, dtype: np.dtype) -> np.ndarray:
    """``np.empty(shape, dtype)`` in ordinary 4 KiB pages: numpy asks for transparent huge pages on allocations of
    4 MiB and more, and a column buffer (a send's rows: 5 MiB for an X graph's arrows at 10,000 cars, 20 MiB for the
    near misses) is fresh memory written a row at a time, so every 2 MiB of rows took a huge page fault, the
    kernel zeroing (and, with defrag, compacting for) 2 MiB at once: 3-6 ms inside one append, about 0.3 ms a tick
    at 10,000 cars, and the caches flushed for the next physics step. The flag is numpy's, global: set off for
    this one allocation and put back (a thread allocating meanwhile only gets small pages)."""
    if _set_madvise_hugepage is None or not _get_madvise_hugepage():
        return np.empty(shape, dtype=dtype)
    _set_madvise_hugepage(False)
    try:
        return np.empty(shape, dtype=dtype)
    finally:
        _set_madvise_hugepage(True)


class Column:
    """One field's values over the buffered rows of an entity (``arch`` None: an ``AnyValues`` component)."""

    __slots__ = ("arch", "comp", "batch", "descriptor", "dtypes", "shape", "buf", "used", "ends", "parts", "hint",
                 "spare")

    def __init__(self, arch, comp: str, rows_hint: int = 64):
        self.arch, self.comp = arch, comp
        key = (arch, comp)
        if key not in _KINDS:
            _KINDS[key] = _kind(arch, comp)
        self.batch, self.descriptor, self.dtypes, self.shape = _KINDS[key]
        self.buf: np.ndarray | None = None
        self.used = 0
        self.ends: list[int] = []
        self.parts: list | None = None if self.dtypes else []
        self.hint = -max(1, int(rows_hint))  # buffer rows; negative: rows expected (a row's size is not known yet)
        self.spare: list[np.ndarray] = []
        """The buffers of the last :data:`SPARES` sends, newest first, one taken again once rerun has let go of it
        (fresh memory costs a page fault every 4 KiB written: more than the copy itself)."""

    def __len__(self) -> int:
        return len(self.ends) if self.parts is None else len(self.parts)

    def expect(self, rows: int) -> None:
        """The number of rows of one send, if this column has not allocated its buffer yet."""
        if self.hint < 0:
            self.hint = -max(1, int(rows))

    def append(self, v) -> None:
        """One row's instances: an array (copied), a list, a float (one instance) or a pyarrow array (kept)."""
        if type(v) is XY:
            self._append_xy(v.x, v.y)
            return
        if self.parts is None:
            a = v if type(v) is np.ndarray else (np.asarray(v) if type(v) is list else None)
            if (a is not None and a.dtype in self.dtypes and a.ndim == len(self.shape) + 1
                    and a.shape[1:] == self.shape):
                used = self.used
                end = used + a.shape[0]
                if self.buf is None or end > self.buf.shape[0]:
                    self._grow(end)
                self.buf[used:end] = a
                self.used = end
                self.ends.append(end)
                return
            self._to_parts()
            if a is not None:
                v = a
        self.parts.append(v if type(v) is float or isinstance(v, pa.Array) else np.array(v, copy=True))

    def _append_xy(self, x: np.ndarray, y: np.ndarray) -> None:
        """One row of points ``np.column_stack((x, y))``, its columns written straight into the buffer."""
        if (self.parts is None and self.shape == (2,) and type(x) is np.ndarray and type(y) is np.ndarray
                and x.ndim == 1 and x.shape == y.shape and x.dtype in self.dtypes and y.dtype in self.dtypes
                and x.dtype == y.dtype):
            used = self.used
            end = used + x.shape[0]
            if self.buf is None or end > self.buf.shape[0]:
                self._grow(end)
            self.buf[used:end, 0] = x
            self.buf[used:end, 1] = y
            self.used = end
            self.ends.append(end)
            return
        self.append(np.column_stack((x, y)))

    def _grow(self, end: int) -> None:
        hint = self.hint
        cap = max(-hint * max(1, end - self.used) if hint < 0 else hint, end,
                  2 * self.buf.shape[0] if self.buf is not None else 0)
        grown = self._reused(cap) if self.buf is None else None
        if grown is None:
            grown = _empty_small_pages((cap, *self.shape), self.dtypes[0])
        if self.used:
            grown[:self.used] = self.buf[:self.used]
        self.buf, self.hint = grown, cap

    def _reused(self, cap: int) -> np.ndarray | None:
        """A spare buffer (the newest first) that holds ``cap`` rows and that nothing but this column refers to (rerun's
        arrow arrays of a sent chunk hold a reference to the numpy buffer they view until they are dropped)."""
        spare = self.spare
        for i in range(len(spare)):
            if spare[i].shape[0] >= cap and sys.getrefcount(spare[i]) <= 2:  # (the list's and getrefcount's argument)
                return spare.pop(i)
        return None

    def _to_parts(self) -> None:
        """From here on, the rows are kept as parts: the buffered rows become parts of the same values."""
        parts, start = [], 0
        for end in self.ends:
            parts.append(self.buf[start:end])
            start = end
        self.parts = parts
        self.buf, self.used, self.ends = None, 0, []

    def take(self) -> list[ComponentColumn]:
        """The column of the rows so far (``send_columns``), and an empty buffer for the next ones."""
        parts = self.parts
        if parts is not None:
            self.parts = None if self.dtypes else []
            batch = self.batch
            if batch is not None and issubclass(batch, encodings.Float64Batch) and all(type(p) is float for p in parts):
                # time series points: what Scalars.columns(...).partition([1] * n) makes, without its checks
                return [ComponentColumn(self.descriptor, batch(np.array(parts, dtype=np.float64)),
                                        offsets=np.arange(len(parts) + 1, dtype=np.int32))]
            return general_column(self.arch, self.comp, parts)
        data = self.buf[:self.used]
        offsets = np.zeros(len(self.ends) + 1, dtype=np.int32)
        offsets[1:] = self.ends
        # Rerun views it until the chunk is written: reused only after that, which at 10,000 cars is mostly later than
        # the next send's first row (a send every ~10 frames), so the last SPARES sends' buffers are kept.
        self.spare = [self.buf, *self.spare[:SPARES - 1]]
        self.buf, self.used, self.ends = None, 0, []
        if self.batch is None:
            return [ComponentColumn(c.descriptor, c.component_batch, offsets=offsets)
                    for c in rr.AnyValues.columns(**{self.comp: pa.array(data)})]
        return [ComponentColumn(self.descriptor, self.batch(data), offsets=offsets)]
