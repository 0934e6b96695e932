"""An ``.rrd`` file opened with rerun's own reader, whatever it records (imports rerun and pyarrow).

:class:`RrdStore` reads a file, salvages the longest prefix of whole messages when it was cut short
(a truncated copy, a full disk) and says what it found (:attr:`RrdStore.problems`); its
:meth:`RrdStore.table` gives a timeline's rows as an arrow table, and :func:`arrow_matrix`,
:func:`arrow_vector` and :func:`first_value` turn columns into numpy arrays and values.
:func:`blueprint_views` reads the stored blueprint. What a laneless recording's entities mean is
:mod:`sandbox.io.readback`'s.
"""

from __future__ import annotations

import struct
import tempfile
import warnings
from pathlib import Path

import numpy as np

from sandbox.io.files import InputKindError, open_input
from sandbox.io.rrd_check import damaged_payloads

__all__ = ["RecordingError", "RrdStore", "arrow_column", "arrow_flat", "arrow_lengths", "arrow_matrix", "arrow_valid",
           "arrow_vector", "blueprint_views", "columns_to_pandas", "first_value", "salvage_length"]

_MAGIC = b"RRF2"
_FILE_HEADER = 12
_MSG_HEADER = 16
_KIND_END = 0


class RecordingError(ValueError):
    """The file is not a readable rerun recording of a laneless run."""


def salvage_length(data: bytes) -> tuple[int, bool]:
    """Length of the longest prefix made of whole messages, and whether the
    end-of-stream message was reached (the writer finished)."""
    if len(data) < _FILE_HEADER or data[:4] != _MAGIC:
        raise RecordingError("not a rerun recording (no RRF2 header)")
    pos = _FILE_HEADER
    while pos + _MSG_HEADER <= len(data):
        kind, length = struct.unpack_from("<QQ", data, pos)
        end = pos + _MSG_HEADER + length
        if end > len(data):
            return pos, False
        if kind == _KIND_END:
            return len(data), True
        pos = end
    return pos, False


class RrdStore:
    """The opened recording: rerun's store of its first recording, and what opening it found."""

    def __init__(self, path: Path):
        self.path = path
        self.problems: list[str] = []
        self.store, self.entry, self.bytes_total, self.bytes_read = self._open(path)

    def _open(self, p: Path):
        """Read the file, salvage its longest prefix of whole messages, and collect its first recording."""
        from rerun.chunk import RrdReader

        try:
            with open_input(p) as fh:  # a FIFO or a socket is refused at once (it would block)
                data = fh.read()
        except InputKindError as exc:
            raise RecordingError(str(exc)) from None
        except FileNotFoundError:
            raise RecordingError(f"{p}: no such file") from None
        except (IsADirectoryError, PermissionError, NotADirectoryError) as exc:
            raise RecordingError(f"{p}: cannot read ({exc.strerror or exc})") from None
        # Any other OSError (a device error) propagates: an I/O failure, not a bad argument.
        try:
            usable, ended = salvage_length(data)
        except RecordingError as exc:
            raise RecordingError(f"{p}: {exc}") from None
        # A file with an arrow payload pyarrow cannot read is refused before rerun's reader sees it: that
        # reader aborts the whole process on some damaged schemas (sandbox.io.rrd_check).
        damaged = damaged_payloads(data, usable)
        if damaged:
            index, pos, _, why = damaged[0]
            more = f" (and {len(damaged) - 1} more)" if len(damaged) > 1 else ""
            raise RecordingError(f"{p}: the file is damaged: message {index} (byte {pos:,}){more} holds an arrow "
                                 f"payload that cannot be read ({why})")
        source = p
        tmp = None
        if usable < len(data) and not ended:
            self.problems.append(f"the file ends inside a message: read {usable:,} of {len(data):,} bytes "
                                 "(the file was cut short)")
            tmp = tempfile.NamedTemporaryFile(suffix=".rrd", delete=False)
            tmp.write(data[:usable])
            tmp.close()
            source = Path(tmp.name)
        elif not ended:
            self.problems.append("no end-of-stream footer (the writer was stopped before it closed the file)")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                reader = RrdReader(source)
                recs = reader.recordings()
                if not recs:
                    cut = f" (read {usable:,} of {len(data):,} bytes: it was cut short before any run data)" \
                        if self.problems else ""
                    raise RecordingError(f"{p}: the file holds no recording{cut}")
                return reader.stream(store=recs[0]).collect(), recs[0], len(data), usable
        except RuntimeError as exc:  # rerun names the file it read: the salvaged copy, not the user's file
            text = str(exc).replace(str(source), str(p)) if source != p else str(exc)
            raise RecordingError(f"{p}: rerun cannot read it ({text})") from None
        finally:
            if tmp is not None:
                Path(tmp.name).unlink(missing_ok=True)

    @property
    def cut(self) -> str:
        """How much of the file was read, for a message about a file cut short."""
        return f"read {self.bytes_read:,} of {self.bytes_total:,} bytes: it was cut short before any run data"

    def table(self, index, contents, fill=False):
        """The rows of ``contents`` on the timeline ``index`` (None: static) as an arrow table."""
        try:
            return self.store.reader(index=index, contents=contents, fill_latest_at=fill).to_arrow_table()
        except ValueError as exc:  # a prefix cut before the first frame has no `tick` timeline yet
            if index is None or "does not exist" not in str(exc):
                raise
            import pyarrow as pa

            return pa.table({})


def arrow_column(table, name: str):
    return table.column(name) if name in table.column_names else None


def arrow_matrix(column, rows: np.ndarray, width: int, dtype=np.float64) -> np.ndarray:
    """A list column (one list of ``width`` values per row) as a (rows, width) array."""
    import pyarrow as pa
    import pyarrow.compute as pc

    out = np.full((rows.shape[0], width), np.nan if np.issubdtype(dtype, np.floating) else 0, dtype=dtype)
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    arr = arr.take(pa.array(rows, type=pa.int64()))
    if arr.null_count == 0 and len(arr):
        lengths = pc.list_value_length(arr).to_numpy(zero_copy_only=False)
        if np.all(lengths == width):
            return np.asarray(pc.list_flatten(arr).to_numpy(zero_copy_only=False), dtype=dtype).reshape(-1, width)
    for i in range(len(arr)):
        v = arr[i]
        if not v.is_valid:
            continue
        vals = np.asarray(v.values.to_numpy(zero_copy_only=False), dtype=dtype)
        if vals.shape[0] == width:
            out[i] = vals
        elif vals.shape[0] == 1:
            out[i] = vals[0]
    return out


def _combined(column):
    import pyarrow as pa

    return column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column


def arrow_valid(column) -> np.ndarray:
    """Which rows of a column hold a value (a bool array; a list column's empty list is a value)."""
    return np.asarray(_combined(column).is_valid().to_numpy(zero_copy_only=False), dtype=bool)


def arrow_lengths(column, rows: np.ndarray) -> np.ndarray:
    """The list length of each of ``rows`` of a list column (0 where the row holds no value)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    arr = _combined(column).take(pa.array(np.asarray(rows, dtype=np.int64), type=pa.int64()))
    return np.asarray(pc.fill_null(pc.list_value_length(arr), 0).to_numpy(zero_copy_only=False), dtype=np.int64)


def arrow_flat(column, rows: np.ndarray, dtype=np.float64) -> np.ndarray:
    """The values of ``rows`` of a list column, one after the other (a row without a value gives none); a
    list of fixed-size lists (rerun's ``centers``, ``half_sizes``) is flattened to its scalars. Strings
    come back as a numpy array of ``str`` objects. One pass in arrow, memory proportional to the values."""
    import pyarrow as pa
    import pyarrow.compute as pc

    arr = pc.list_flatten(_combined(column).take(pa.array(np.asarray(rows, dtype=np.int64), type=pa.int64())))
    while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = pc.list_flatten(arr)
    if pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type):
        return np.array(arr.to_pylist(), dtype=object)
    return np.asarray(arr.to_numpy(zero_copy_only=False), dtype=dtype)


def columns_to_pandas(columns: dict):
    """Named numpy columns as a pandas DataFrame (through pyarrow; pandas must be installed)."""
    import importlib.util

    import pyarrow as pa

    if importlib.util.find_spec("pandas") is None:  # pyarrow's to_pandas needs it: say so plainly
        raise ImportError("a DataFrame needs pandas (pip install pandas; it is in laneless's 'test' extra); "
                          "the numpy columns need nothing")
    arrays = {k: pa.array(v if isinstance(v, np.ndarray) and v.dtype != object else list(v))
              for k, v in columns.items()}
    return pa.table(arrays).to_pandas()


def arrow_vector(column, rows: np.ndarray) -> np.ndarray:
    return arrow_matrix(column, rows, 1)[:, 0]


def first_value(table, name: str):
    c = arrow_column(table, name)
    if c is None or len(c) == 0:
        return None
    for v in c.to_pylist():
        if v is not None:
            return v[0] if isinstance(v, list) and len(v) == 1 else v
    return None


def blueprint_views(path: str | Path) -> list[dict]:
    """The views of the default blueprint stored in a recording: name, class and origin."""
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(Path(path))
        bps = reader.blueprints()
        if not bps:
            return []
        store = reader.stream(store=bps[0]).collect()
    tb = store.reader(index="blueprint", contents="/view/**").to_arrow_table()
    out = []
    names = {k: arrow_column(tb, k) for k in tb.column_names}
    for name in tb.column_names:
        if name.endswith(":ViewBlueprint:display_name"):
            ent = name.split(":", 1)[0]
            cls = names.get(f"{ent}:ViewBlueprint:class_identifier")
            org = names.get(f"{ent}:ViewBlueprint:space_origin")
            disp = [v for v in names[name].to_pylist() if v is not None]
            out.append({
                "name": disp[-1][0] if disp else "",
                "class": next((v[0] for v in (cls.to_pylist() if cls else []) if v), ""),
                "origin": next((v[0] for v in (org.to_pylist() if org else []) if v), ""),
            })
    return out
