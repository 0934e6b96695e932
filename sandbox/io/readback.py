"""Reading a run's ``.rrd`` back: what the entities of a laneless recording mean.

:func:`read_recording` turns a recording written by :class:`sandbox.io.recording.RerunRecorder`
into plain arrays (one row per recorded frame, one column per car), its
self-description (``scenario/properties``, the scenario text), its event log
and its graph changes. It works on recordings cut short: a file that ends in
the middle of a message (a truncated copy, a full disk) is read up to its last
whole message, and a file without its end-of-stream footer (``kill -9``) or
without the recorder's closing record is read as it is; either way
:attr:`Recording.complete` is False and :attr:`Recording.problems` says why.

:func:`read_car_frames` reads the cars alone in long format (:class:`CarFrames`: one row per recorded
car-frame, numpy columns, ``to_pandas()``), in memory and time proportional to the car-frames the file
holds; :attr:`Recording.car_frames` is the same table. On an open road (a fleet that changes) the wide
per-frame matrices of :class:`Recording` (frames x every id that was ever recorded, NaN outside a car's
life) are built from it only when first asked for: ``inspect``, ``export`` and the space-time figure never
ask, so a long open run reads back in proportion to what was recorded.

:func:`final_errors` recomputes the theory errors of the last frame from the
recorded positions and velocities with :func:`sandbox.model.metrics.theory_errors`
(the same function and inputs the run used for its summary).

Entities and columns are named through :mod:`sandbox.io.layout`, as the recorder names them; each
entity has its own reader (``_properties``, ``_cars``, ``_leader``, ``_metrics``, ``_events``,
``_graphs``, ``_walls``, ``_obstacle_spans``, ...) and :func:`read_recording` composes them. Opening
the file and salvaging a cut one is :mod:`sandbox.io.rrd`'s (rerun and pyarrow are imported there).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sandbox.io import layout as L
from sandbox.io.rrd import (
    RecordingError,
    RrdStore,
    arrow_column,
    arrow_flat,
    arrow_lengths,
    arrow_matrix,
    arrow_valid,
    arrow_vector,
    blueprint_views,
    columns_to_pandas,
    first_value,
    salvage_length,
)
from sandbox.model.metrics import TheoryErrors, theory_errors
from sandbox.spec.scenario import EVENT_CLASSES, AddObstacle

__all__ = ["CarFrames", "Event", "ObstacleSpan", "Recording", "RecordingError", "ScriptedEvent", "blueprint_views",
           "NearMisses", "errors_over_time", "final_errors", "read_car_frames", "read_near_misses", "read_recording",
           "recorded_overrides", "recorded_scenario", "salvage_length"]


@dataclass(frozen=True)
class ObstacleSpan:
    """One obstacle as the recording drew it (``world/obstacles``), with when it was on the road."""

    name: str
    shape: str
    """``circle`` or ``box`` (from the recorded scenario; ``circle`` when it cannot be read)."""
    x_m: float
    y_m: float
    width_m: float
    """Size across the road [m] (a circle's diameter)."""
    length_m: float
    """Size along the road [m] (a circle's diameter)."""
    from_s: float
    """First recorded time it was on the road [s]."""
    until_s: float | None
    """First recorded time it was gone again [s]; None: still on the road when the recording ends."""

    def on_at(self, t_s: float) -> bool:
        return self.from_s <= t_s and (self.until_s is None or t_s < self.until_s)


@dataclass(frozen=True)
class ScriptedEvent:
    """A scheduled event of the scenario (``events:``) that falls inside the recording."""

    action: str
    at_s: float
    end_s: float
    """When its effect is fully applied [s] (a lane change's end; ``at_s`` for an instant)."""
    label: str
    """A short label for plots: ``add_obstacle rock``, ``set_g_x 20 m``, ``lane_change car 12``."""


@dataclass(frozen=True)
class Event:
    tick: int
    t_s: float
    level: str
    text: str


#: The long table's columns, in order (``class`` only when the recording logged one per car).
CAR_FRAME_COLUMNS = ("t_s", "tick", "id", "class", "x_m", "y_m", "vx_mps", "vy_mps", "length_m", "width_m", "level",
                     *L.CAR_TARGETS)


@dataclass(frozen=True, eq=False)
class CarFrames:
    """A recording's cars in long format: one row per recorded car-frame, as numpy columns.

    Rows are frame-major (tick order) and, within a frame, in ascending car id, the order of
    ``laneless export``'s ``cars`` table. Every row is a car on the road at that frame: no NaN rows
    (a car's values are finite where the run's were), so the table's size is the car-frames recorded,
    whatever the number of ids that passed. Per frame: :attr:`frame_tick`, :attr:`frame_t_s`, and the
    rows of frame ``k`` are ``offsets[k]:offsets[k + 1]``."""

    frame: np.ndarray
    """Index of the row's frame (into :attr:`frame_tick`)."""
    tick: np.ndarray
    t_s: np.ndarray
    id: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    level: np.ndarray
    """Hops from the leader (int64; 0: no path to a leader, or never logged)."""
    length_m: np.ndarray
    """The box along the road as recorded (float32 in the file; NaN where no size was logged)."""
    width_m: np.ndarray
    targets: dict
    """``CAR_TARGETS`` field -> (rows,) float array (NaN where not logged), or None when never logged."""
    vehicle_class: np.ndarray | None
    """The class name of each row when the recording logged one per car (``world/cars:class``), else None."""
    frame_tick: np.ndarray
    frame_t_s: np.ndarray
    offsets: np.ndarray
    """(frames + 1,) row offsets of the frames."""
    unnamed: int = 0
    """Car-frames the file holds without the ids they belong to, left out: a file cut short after a frame's
    state reached it but before the fleet change's ids did (the recorder logs them in separate messages)."""

    def __len__(self) -> int:
        return int(self.id.shape[0])

    @property
    def n_frames(self) -> int:
        return int(self.frame_tick.shape[0])

    @property
    def ids(self) -> np.ndarray:
        """Every id recorded, ascending (each car once)."""
        return self._by_car()[0]

    @property
    def nbytes(self) -> int:
        arrays = [self.frame, self.tick, self.t_s, self.id, self.x_m, self.y_m, self.vx_mps, self.vy_mps,
                  self.level, self.length_m, self.width_m, self.frame_tick, self.frame_t_s, self.offsets,
                  *(v for v in (self.targets or {}).values())]
        return int(sum(a.nbytes for a in arrays)) + (8 * len(self) if self.vehicle_class is not None else 0)

    def rows_of_frame(self, k: int) -> slice:
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def _by_car(self):
        """(unique ids, row order grouping each car's rows in time order, each car's start in that order)."""
        cached = self.__dict__.get("_car_index")
        if cached is None:
            order = np.lexsort((self.frame, self.id))
            sid = self.id[order]
            starts = np.flatnonzero(np.r_[True, sid[1:] != sid[:-1]]) if sid.size else np.zeros(0, np.int64)
            cached = (sid[starts], order, np.r_[starts, sid.size].astype(np.int64))
            object.__setattr__(self, "_car_index", cached)
        return cached

    def car_rows(self, car_id: int) -> np.ndarray:
        """The rows of one car, in time order (empty when the id was never recorded)."""
        ids, order, bounds = self._by_car()
        k = int(np.searchsorted(ids, car_id))
        if k >= ids.size or ids[k] != car_id:
            return np.zeros(0, dtype=np.int64)
        return order[bounds[k]:bounds[k + 1]]

    def cars(self):
        """``(id, rows)`` of every car in ascending id, each car's rows in time order."""
        ids, order, bounds = self._by_car()
        for k, cid in enumerate(ids.tolist()):
            yield cid, order[bounds[k]:bounds[k + 1]]

    def columns(self) -> dict:
        """Name -> numpy column, in :data:`CAR_FRAME_COLUMNS` order (``class`` only when recorded; the
        targets always, NaN when never logged)."""
        out = {"t_s": self.t_s, "tick": self.tick, "id": self.id}
        if self.vehicle_class is not None:
            out["class"] = self.vehicle_class
        out.update(x_m=self.x_m, y_m=self.y_m, vx_mps=self.vx_mps, vy_mps=self.vy_mps, length_m=self.length_m,
                   width_m=self.width_m, level=self.level)
        for k in L.CAR_TARGETS:
            v = (self.targets or {}).get(k)
            out[k] = v if v is not None else np.full(len(self), np.nan)
        return out

    def to_pandas(self):
        """The table as a pandas DataFrame, one row per car-frame (needs pandas)."""
        return columns_to_pandas(self.columns())

    def wide(self, field: str, ids: np.ndarray | None = None) -> np.ndarray:
        """One column as a (frames, ids) matrix, NaN (level: 0) where a car was not on the road: the wide
        read, frames x every id, for the short runs where it is natural."""
        ids = self.ids if ids is None else np.asarray(ids)
        values = self.level if field == "levels" else (self.targets or {}).get(field) if field in L.CAR_TARGETS \
            else getattr(self, field)
        integer = field == "levels"
        out = np.full((self.n_frames, ids.size), 0 if integer else np.nan, dtype=np.int64 if integer else np.float64)
        if values is not None and len(self):
            out[self.frame, np.searchsorted(ids, self.id)] = values
        return out

    @classmethod
    def empty(cls) -> CarFrames:
        z, zi = np.zeros(0), np.zeros(0, dtype=np.int64)
        return cls(zi, zi, z, zi, z, z, z, z, zi, z, z, None, None, zi, z, np.zeros(1, dtype=np.int64))

    @classmethod
    def from_wide(cls, rec: Recording) -> CarFrames:
        """The long table of a recording read wide (a closed platoon): the finite cells, frame-major."""
        f, n = rec.n_frames, rec.n_cars
        if f == 0 or n == 0:
            out = cls.empty()
            return cls(**{**out.__dict__, "frame_tick": rec.tick, "frame_t_s": rec.t_s,
                          "offsets": np.zeros(f + 1, dtype=np.int64)})
        keep = np.isfinite(rec.x_m).reshape(-1)
        frame = np.repeat(np.arange(f), n)[keep]
        width, length = _static_sizes(rec)
        targets = {k: getattr(rec, k).reshape(-1)[keep] for k in L.CAR_TARGETS
                   if getattr(rec, k) is not None and getattr(rec, k).shape == (f, n)} or None
        return cls(frame=frame, tick=rec.tick[frame], t_s=rec.t_s[frame], id=np.tile(rec.ids, f)[keep],
                   x_m=rec.x_m.reshape(-1)[keep], y_m=rec.y_m.reshape(-1)[keep], vx_mps=rec.vx_mps.reshape(-1)[keep],
                   vy_mps=rec.vy_mps.reshape(-1)[keep], level=rec.levels.reshape(-1)[keep].astype(np.int64),
                   length_m=np.tile(length, f)[keep], width_m=np.tile(width, f)[keep], targets=targets,
                   vehicle_class=None, frame_tick=rec.tick, frame_t_s=rec.t_s,
                   offsets=np.r_[0, np.cumsum(np.bincount(frame, minlength=f))].astype(np.int64))


_LAZY = object()


class _Lazy:
    """A field of :class:`Recording` given at construction or, when given as ``_LAZY``, built on first use
    (``Recording._build(name)``) and kept: an open road's wide matrices come from its long table, a closed
    run's long table from its wide matrices. ``default``: the value when not given (``_LAZY`` for the long
    table); none for the wide matrices."""

    def __init__(self, default=None, required: bool = True):
        self.default, self.required = default, required

    def __set_name__(self, owner, name):
        self.name, self.slot = name, f"_{name}_value"

    def __get__(self, obj, owner=None):
        if obj is None:
            if self.required:
                raise AttributeError(self.name)  # no default: the dataclass field is required
            return self.default
        v = obj.__dict__[self.slot]
        if v is _LAZY:
            v = obj._build(self.name)
            obj.__dict__[self.slot] = v
        return v

    def __set__(self, obj, value):
        obj.__dict__[self.slot] = value


@dataclass(frozen=True, repr=False)
class Recording:
    """A laneless recording read back: per-frame arrays are (frames, cars)."""

    def __repr__(self) -> str:  # short, and it builds no wide matrix (the dataclass's would, on an open road)
        return (f"Recording({str(self.path)!r}, {self.n_frames} frames, {self.n_cars} cars, "
                f"{'complete' if self.complete else 'incomplete'}, fleet_changes={self.fleet_changes})")

    path: Path
    complete: bool
    problems: tuple[str, ...]
    properties: dict
    scenario_text: str
    description: str
    recording_id: str
    app_id: str
    ids: np.ndarray
    tick: np.ndarray
    t_s: np.ndarray
    x_m: np.ndarray = _Lazy()
    y_m: np.ndarray = _Lazy()
    vx_mps: np.ndarray = _Lazy()
    vy_mps: np.ndarray = _Lazy()
    levels: np.ndarray = _Lazy()
    leader_y_m: np.ndarray
    leader_vy_mps: np.ndarray
    x_f: np.ndarray | None = _Lazy()
    g_y_m: np.ndarray | None = _Lazy()
    g_x_m: np.ndarray | None = _Lazy()
    left_x_m: np.ndarray | None = _Lazy()
    logged_errors: dict
    """Metric name (``sandbox.io.layout.METRICS``) -> values logged per frame."""
    events: tuple[Event, ...]
    graph_changes: dict
    """Axis -> ticks at which the recorded edge set changed (the first logging excluded)."""
    edges: dict = field(default_factory=dict)
    """Axis -> (src_node, tgt_id, w) of the last recorded edge set."""
    summary: dict | None = None
    """The run summary stored by the CLI (``run/summary``), if the run got that far."""
    closed: dict | None = None
    """The recorder's closing record (``run/closed``), absent when the run was cut short."""
    bytes_total: int = 0
    bytes_read: int = 0
    walls: tuple[np.ndarray, ...] = ()
    """The wall lines of ``world/road`` as (k, 2) arrays of (x, y) in road coordinates [m] (static)."""
    obstacles: tuple[ObstacleSpan, ...] = ()
    """Every obstacle drawn on ``world/obstacles``, in order of appearance."""
    scripted: tuple[ScriptedEvent, ...] = ()
    """The scenario's scheduled events inside the recording, in time order."""
    half_sizes_m: np.ndarray | None = None
    """(cars, 2) half width and half length of each car's box as recorded (static; None on an open road,
    whose boxes are logged with its fleet)."""
    car_frames: CarFrames = _Lazy(_LAZY, required=False)
    """The cars in long format (:class:`CarFrames`, one row per recorded car-frame). Given by the reader on an
    open road (whose wide matrices are then built from it on first use); else made from the wide ones."""

    fleet_changes: bool = False
    """The fleet changed during the run (an open road: the ids on the timeline, not static): the wide
    matrices are built from :attr:`car_frames` on first use."""

    def frame_cars(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The cars on the road at frame ``k``: their columns in :attr:`ids`, x, y and levels (every car of a
        closed platoon; on an open road, from the long table's rows of that frame, no wide matrix built)."""
        if not self.fleet_changes or self.wide_built:
            on = np.flatnonzero(np.isfinite(self.y_m[k]))
            return on, self.x_m[k][on], self.y_m[k][on], self.levels[k][on]
        cf = self.car_frames
        rows = cf.rows_of_frame(k)
        return np.searchsorted(self.ids, cf.id[rows]), cf.x_m[rows], cf.y_m[rows], cf.level[rows]

    def car_series(self, field: str, cols) -> np.ndarray:
        """The (frames, len(cols)) matrix of ``field`` (``x_m``, ``y_m``, ``vx_mps``, ``vy_mps``, ``levels`` or a
        target) for the cars at columns ``cols`` of :attr:`ids`: the wide matrix's columns, but on an open road
        whose matrices are not built, made from those cars' rows of the long table alone (NaN, levels 0, while
        a car is not on the road), so that a plot of 24 cars does not build frames x every id."""
        cols = np.asarray(cols, dtype=np.int64)
        if not self.fleet_changes or self.__dict__.get(f"_{field}_value") is not _LAZY:
            full = getattr(self, field)
            return full[:, cols] if full is not None else np.full((self.n_frames, cols.size), np.nan)
        cf = self.car_frames
        values = cf.level if field == "levels" else (cf.targets or {}).get(field) if field in L.CAR_TARGETS \
            else getattr(cf, field)
        integer = field == "levels"
        out = np.full((self.n_frames, cols.size), 0 if integer else np.nan, dtype=np.int64 if integer else float)
        if values is None:
            return out
        for j, c in enumerate(cols.tolist()):
            rows = cf.car_rows(int(self.ids[c]))
            out[cf.frame[rows], j] = values[rows]
        return out

    @property
    def wide_built(self) -> bool:
        """Whether any (frames, ids) matrix is in memory (always for a closed platoon; on an open road only
        once something asked for one)."""
        return any(self.__dict__.get(f"_{k}_value") is not _LAZY for k in ("x_m", "y_m", "vx_mps", "vy_mps", "levels"))

    def _build(self, name: str):
        if name == "car_frames":
            return CarFrames.from_wide(self)
        cf = self.car_frames
        if name in L.CAR_TARGETS and (cf.targets is None or name not in cf.targets):
            return None
        return cf.wide(name, self.ids)

    @property
    def n_frames(self) -> int:
        return int(self.tick.shape[0])

    @property
    def n_cars(self) -> int:
        return int(self.ids.shape[0])

    @property
    def name(self) -> str:
        return self.properties.get("scenario", "")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1]) if self.t_s.size else 0.0

    @property
    def start_s(self) -> float:
        return float(self.t_s[0]) if self.t_s.size else 0.0

    def require_time(self, t_s: float, option: str = "--at-s") -> float:
        """``t_s`` if it lies within the recorded times (to one recording interval), else a RecordingError
        naming ``option``, the value and the range."""
        step = float(np.median(np.diff(self.t_s))) if self.t_s.size > 1 else 0.0
        t = float(t_s)
        if not self.t_s.size or not np.isfinite(t) or t < self.start_s - step or t > self.duration_s + step:
            held = f"t = {self.start_s:g} .. {self.duration_s:g} s" if self.t_s.size else "no frames"
            raise RecordingError(f"{option} {t:g}: outside the recording {self.path.name}, which holds {held}")
        return t

    def frame_at(self, t_s: float) -> int:
        """Index of the recorded frame nearest to ``t_s``."""
        if not self.t_s.size:
            raise RecordingError(f"{self.path}: the recording holds no frames")
        return int(np.argmin(np.abs(self.t_s - t_s)))


class _Cars(NamedTuple):
    """``world/cars`` read back: one row per recorded frame, one column per car."""

    ids: np.ndarray
    tick: np.ndarray
    t_s: np.ndarray
    state: dict
    """``CAR_STATE`` field -> (frames, cars) array (no frames: (0, cars))."""
    levels: np.ndarray
    targets: dict
    """``CAR_TARGETS`` field -> (frames, cars) array, or None when never logged."""


def _properties(static, src: RrdStore) -> dict:
    """``scenario/properties``: the run's self-description (a RecordingError when absent)."""
    props = {}
    prefix = L.PROPERTIES.column("")
    for name in static.column_names:
        if name.startswith(prefix):
            v = first_value(static, name)
            props[name.split(":", 1)[1]] = "" if v is None else str(v)
    if not props:
        if src.problems:  # the properties had not reached the file yet
            raise RecordingError(f"{src.path}: no scenario/properties before the end of the file ({src.cut})")
        raise RecordingError(f"{src.path}: not a laneless recording (no scenario/properties)")
    for key in _NUMERIC_PROPERTIES.intersection(props):
        try:
            float(props[key])
        except ValueError:  # a damaged file whose arrow payloads still read: the readers' defaults stand in
            src.problems.append(f"{L.PROPERTIES}: {key} = {props[key]!r} is damaged (not a number): ignored")
            del props[key]
    return props


#: The properties :class:`sandbox.io.recording.RerunRecorder.for_scenario` writes as numbers (their readers
#: ``float`` them).
_NUMERIC_PROPERTIES = frozenset({"W", "v0_mps", "dt_s", "record_every", "duration_s", "road_width_m", "car_length_m",
                                 "car_width_m", "level_gap_m", "ring_length_m"})


def _scenario_text(static) -> str:
    """``scenario/file``: the scenario's text (without the markdown fence it is logged in)."""
    text = first_value(static, L.SCENARIO_FILE.column("text", "TextDocument")) or ""
    m = re.fullmatch(r"```yaml\n(.*)\n```", text, re.S)
    return m.group(1) if m else text


def _summary(static, problems: list[str]) -> dict | None:
    """``run/summary``: the run summary stored by the CLI, if the run got that far (None, and a problem said,
    when its text is no JSON object: a damaged file whose arrow payloads still read)."""
    summary_json = first_value(static, L.SUMMARY.column(L.SUMMARY_JSON))
    if not summary_json:
        return None
    try:
        summary = json.loads(summary_json)
    except (ValueError, RecursionError) as exc:
        problems.append(f"the stored run summary ({L.SUMMARY}) is damaged: not JSON ({exc})")
        return None
    if not isinstance(summary, dict):
        problems.append(f"the stored run summary ({L.SUMMARY}) is damaged: JSON but not an object")
        return None
    return summary


def recorded_overrides(props: dict) -> dict:
    """The ``--set`` overrides stored in ``scenario/properties`` (``{}`` when none, or when their text is damaged)."""
    try:
        out = json.loads(props.get("overrides") or "{}")
    except (ValueError, RecursionError):
        return {}
    return out if isinstance(out, dict) else {}


def _closed(static, problems: list[str]) -> dict | None:
    """``run/closed``: the recorder's closing record (None, and a problem, when the run was cut short)."""
    frames_col = L.CLOSED.column(L.CLOSED_FIELDS[0])
    if arrow_column(static, frames_col) is not None and first_value(static, frames_col) is not None:
        return {k: first_value(static, L.CLOSED.column(k)) for k in L.CLOSED_FIELDS}
    problems.append("no closing record (run/closed): the run stopped before the recorder closed")
    return None


def _cars(src: RrdStore, static) -> _Cars:
    """``world/cars`` of a closed platoon: the ids (static), and per frame the state, the levels and the theory
    targets, as (frames, cars) matrices."""
    id_col = L.CARS.column(L.CAR_ID)
    ids_v = first_value(static, id_col)
    ids = np.asarray(static.column(id_col)[0].as_py() if ids_v is not None else [], dtype=np.int64)
    n = ids.shape[0]
    cars = src.table(L.TICK, L.CARS.query, fill=True)
    xm = arrow_column(cars, L.CARS.column(L.CAR_STATE[0]))
    if xm is None or n == 0:
        rows = np.zeros(0, dtype=np.int64)
    else:
        rows = np.flatnonzero(np.asarray(xm.is_valid().to_numpy(zero_copy_only=False)))
    # fill_latest_at fills x_m on rows where only class ids were logged: keep one row per tick.
    tick_all = np.asarray(cars.column(L.TICK).to_numpy(), dtype=np.int64) if cars.num_rows else np.zeros(0, int)
    tick = tick_all[rows] if rows.size else np.zeros(0, dtype=np.int64)
    t_s = (np.asarray(cars.column(L.SIM_TIME).cast("int64").to_numpy(), dtype=np.float64)[rows] / 1e9
           if rows.size else np.zeros(0))

    def mat(column, dtype=np.float64):
        c = arrow_column(cars, column)
        return None if c is None else arrow_matrix(c, rows, n, dtype)

    state = {}
    for k in L.CAR_STATE:
        v = mat(L.CARS.column(k))
        state[k] = v if v is not None else np.zeros((0, n))
    lv = mat(L.CARS.column("class_ids", "Boxes2D"), np.int64)
    levels = lv if lv is not None else np.ones((rows.size, n), dtype=np.int64)
    targets = {k: mat(L.CARS.column(k)) for k in L.CAR_TARGETS}
    return _Cars(ids, tick, t_s, state, levels, targets)


def _static_sizes(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Each car's (width, length) [m] in ``rec.ids`` order: the recorded boxes, else the scenario's car."""
    n = rec.n_cars
    h = rec.half_sizes_m
    if h is not None and np.shape(h) == (n, 2):
        return 2 * np.asarray(h[:, 0], dtype=np.float64), 2 * np.asarray(h[:, 1], dtype=np.float64)
    w, ln = (float(rec.properties.get(k) or "nan") for k in ("car_width_m", "car_length_m"))
    return np.full(n, w), np.full(n, ln)


def _latest_rows(column, rows: np.ndarray) -> np.ndarray:
    """For each of ``rows``, the last row at or before it where ``column`` holds a value (-1: none yet): a
    component logged only when it changes (ids, levels, targets, sizes), read at every frame."""
    if column is None:
        return np.full(rows.shape, -1, dtype=np.int64)
    valid = arrow_valid(column)
    last = np.maximum.accumulate(np.where(valid, np.arange(valid.size), -1))
    return last[rows]


def _long_cars(src: RrdStore, static) -> CarFrames:
    """``world/cars`` in long format, straight from the file's rows: the per-frame state flattened, and each
    component logged on change (ids on an open road, levels, targets, sizes, classes) taken from its latest
    logging at or before the frame, where its length matches the frame's cars. Memory and time in proportion
    to the car-frames (and the changes) the file holds, not to frames x ids."""
    tb = src.table(L.TICK, L.CARS.query)
    xm = arrow_column(tb, L.CARS.column(L.CAR_STATE[0])) if tb.num_rows else None
    if xm is None:
        return CarFrames.empty()
    rows = np.flatnonzero(arrow_valid(xm))
    n_rows = arrow_lengths(xm, rows)
    offsets = np.r_[0, np.cumsum(n_rows)].astype(np.int64)
    total = int(offsets[-1])
    frame = np.repeat(np.arange(rows.size, dtype=np.int64), n_rows)
    pos = np.arange(total, dtype=np.int64) - offsets[frame]  # a row's place in its frame's batch
    frame_tick = np.asarray(tb.column(L.TICK).to_numpy(), dtype=np.int64)[rows]
    frame_t_s = np.asarray(tb.column(L.SIM_TIME).cast("int64").to_numpy(), dtype=np.float64)[rows] / 1e9

    def on_change(column_name: str, dtype, fill, static_values=None, width: int = 1):
        """Per car-frame values of a component logged when it changes (or static): ``fill`` where the latest
        logging does not match the frame's cars in number."""
        out = np.full((total, width) if width > 1 else total, fill, dtype=dtype)
        if static_values is not None:
            sv = np.asarray(static_values)
            ok = n_rows[frame] == sv.shape[0]
            out[ok] = sv[pos[ok]]
            return out, bool(ok.any())
        c = arrow_column(tb, column_name)
        if c is None:
            return out, False
        src_rows = _latest_rows(c, rows)
        have = src_rows >= 0
        lens = np.zeros(rows.size, dtype=np.int64)
        lens[have] = arrow_lengths(c, src_rows[have])
        match = have & (lens == n_rows)
        vals = arrow_flat(c, src_rows[match], dtype)
        if vals.dtype != object:
            vals = vals.reshape(-1, width) if width > 1 else vals
        out[np.repeat(match, n_rows)] = vals
        return out, bool(match.any())

    def every(name: str) -> np.ndarray:
        """A component logged with the positions every frame (the state): flattened as it is, or, when some
        frame's batch does not match the positions' (a file cut inside a chunk), frame by frame."""
        c = arrow_column(tb, L.CARS.column(name))
        if c is None:
            return np.full(total, np.nan)
        if np.array_equal(arrow_lengths(c, rows), n_rows):
            return arrow_flat(c, rows)
        return on_change(L.CARS.column(name), np.float64, np.nan)[0]

    static_ids_v = first_value(static, L.CARS.column(L.CAR_ID))
    static_ids = (np.asarray(static.column(L.CARS.column(L.CAR_ID))[0].as_py(), dtype=np.int64)
                  if static_ids_v is not None else None)
    ids, _ = on_change(L.CARS.column(L.CAR_ID), np.int64, -1, static_ids)
    levels, _ = on_change(L.CARS.column("class_ids", "Boxes2D"), np.int64, 0)
    halves_static = first_value(static, L.CARS.column("half_sizes", "Boxes2D"))
    if halves_static is not None:
        halves_static = np.asarray(static.column(L.CARS.column("half_sizes", "Boxes2D"))[0].as_py(), dtype=float)
    halves, _ = on_change(L.CARS.column("half_sizes", "Boxes2D"), np.float64, np.nan, halves_static, width=2)
    targets = {}
    for k in L.CAR_TARGETS:
        v, seen = on_change(L.CARS.column(k), np.float64, np.nan)
        if seen:
            targets[k] = v
    cls_col = L.CARS.column(L.CAR_CLASS)
    classes, seen_cls = on_change(cls_col, object, None)
    cols = dict(frame=frame, tick=frame_tick[frame], t_s=frame_t_s[frame], id=ids, x_m=every("x_m"),
                y_m=every("y_m"), vx_mps=every("vx_mps"), vy_mps=every("vy_mps"), level=levels,
                length_m=2 * halves[:, 1], width_m=2 * halves[:, 0])
    keep = ids >= 0  # car-frames whose ids were not logged (a file cut between a change and its ids): dropped
    order = None
    if not keep.all():
        order = np.flatnonzero(keep)
    sid, sfr = (ids, frame) if order is None else (ids[order], frame[order])
    if sid.size > 1 and not np.all((np.diff(sid) > 0) | (np.diff(sfr) > 0)):  # ids ascending within a frame
        sub = np.lexsort((sid, sfr))
        order = sub if order is None else order[sub]
    if order is not None:
        cols = {k: v[order] for k, v in cols.items()}
        targets = {k: v[order] for k, v in targets.items()}
        classes = classes[order]
    counts = np.bincount(cols["frame"], minlength=rows.size)
    return CarFrames(**cols, targets=targets or None, vehicle_class=classes if seen_cls else None,
                     frame_tick=frame_tick, frame_t_s=frame_t_s, offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
                     unnamed=int((~keep).sum()))


def read_car_frames(path: str | Path) -> CarFrames:
    """The cars of a laneless ``.rrd`` in long format (:class:`CarFrames`: one row per recorded car-frame), and
    nothing else of the file: memory and time proportional to the car-frames recorded. ``.to_pandas()`` gives
    a DataFrame (with pandas installed)."""
    src = RrdStore(Path(path))
    static = src.table(None, [L.SCENARIO.subtree, L.CARS.query])
    _properties(static, src)  # a RecordingError when it is not a laneless recording
    return _long_cars(src, static)


def _leader(src: RrdStore, tick: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``world/leader``: y and v_y of the fictitious leader at each car frame (NaN when never logged)."""
    leader = src.table(L.TICK, L.LEADER.query, fill=True)
    if not leader.num_rows:
        return np.full(tick.size, np.nan), np.full(tick.size, np.nan)
    lt = np.asarray(leader.column(L.TICK).to_numpy(), dtype=np.int64)
    li = np.clip(np.searchsorted(lt, tick), 0, lt.shape[0] - 1)
    leader_y, leader_vy = (arrow_vector(leader.column(L.LEADER.column(k)), li) for k in L.LEADER_STATE)
    return leader_y, leader_vy


def _metrics(src: RrdStore, tick: np.ndarray) -> dict:
    """``metrics/<name>``: each logged error series at the car frames (NaN where it was not logged)."""
    logged = {}
    for name in L.METRICS:
        entity = L.metric(name)
        tb = src.table(L.TICK, entity.query)
        if tb.num_rows and arrow_column(tb, entity.column("scalars", "Scalars")) is not None:
            mt = np.asarray(tb.column(L.TICK).to_numpy(), dtype=np.int64)
            vals = arrow_vector(tb.column(entity.column("scalars", "Scalars")), np.arange(tb.num_rows))
            idx = np.clip(np.searchsorted(mt, tick), 0, max(mt.shape[0] - 1, 0))
            logged[name] = np.where(mt[idx] == tick, vals[idx], np.nan) if mt.size else np.full(tick.shape, np.nan)
    return logged


def _events(src: RrdStore) -> list[Event]:
    """``events``: the text log, every event (several of one tick included), in tick order."""
    try:  # one row per event on the `event` timeline (rows on `tick` keep only a tick's last event)
        ev = src.table(L.EVENT, L.EVENTS.query)
    except Exception:  # noqa: BLE001 - recordings written before the event timeline existed
        ev = src.table(L.TICK, L.EVENTS.query)
    events = []
    text_col, level_col = L.EVENTS.column("text", "TextLog"), L.EVENTS.column("level", "TextLog")
    if ev.num_rows and arrow_column(ev, text_col) is not None:
        texts = ev.column(text_col).to_pylist()
        lvls = ev.column(level_col).to_pylist() if arrow_column(ev, level_col) else None
        et = ev.column(L.TICK).to_pylist()
        es = ev.column(L.SIM_TIME).cast("int64").to_pylist()
        for i, tx in enumerate(texts):
            if tx is None:
                continue
            for j, t in enumerate(tx):
                lev = lvls[i][j] if lvls and lvls[i] and j < len(lvls[i]) else "INFO"
                events.append(Event(int(et[i]), es[i] / 1e9, str(lev), str(t)))
    events.sort(key=lambda e: (e.tick, e.t_s))
    return events


def _graphs(src: RrdStore) -> tuple[dict, dict]:
    """``world/graph/<axis>``: the ticks at which each edge set changed (the first logging excluded),
    and each axis's last edge set as (src_node, tgt_id, w)."""
    changes, edges = {}, {}
    for axis in ("y", "x"):
        entity = L.graph(axis)
        tb = src.table(L.TICK, entity.query)
        c = arrow_column(tb, entity.column(L.EDGE_FIELDS[0]))
        if c is None:
            changes[axis] = []
            continue
        valid = np.flatnonzero(np.asarray(c.is_valid().to_numpy(zero_copy_only=False)))
        gt = np.asarray(tb.column(L.TICK).to_numpy(), dtype=np.int64)[valid]
        changes[axis] = [int(t) for t in gt[1:]]
        if valid.size:
            last = int(valid[-1])
            edges[axis] = tuple(np.asarray(tb.column(entity.column(k))[last].as_py()) for k in L.EDGE_FIELDS)
    return changes, edges


def _walls(src: RrdStore) -> tuple[np.ndarray, ...]:
    """``world/road``: the wall lines as (k, 2) arrays of (x, y) (static)."""
    strips = first_value(src.table(None, [L.ROAD.query]), L.ROAD.column("strips", "LineStrips2D"))
    return tuple(np.asarray(w, dtype=float).reshape(-1, 2) for w in (strips or ()))


def read_recording(path: str | Path) -> Recording:
    """Read a laneless ``.rrd`` file back (complete or cut short): one reader per entity of
    :mod:`sandbox.io.layout`, composed."""
    p = Path(path)
    src = RrdStore(p)
    problems = src.problems
    static = src.table(None, [L.SCENARIO.subtree, L.RUN.subtree, L.CARS.query, L.CONES.query])
    props = _properties(static, src)
    scenario_text = _scenario_text(static)
    closed = _closed(static, problems)
    halves = None
    if first_value(static, L.CARS.column(L.CAR_ID)) is None:  # ids on the timeline: a fleet that changes
        long_ = _long_cars(src, static)
        wide = {k: _LAZY for k in ("x_m", "y_m", "vx_mps", "vy_mps", "levels", *L.CAR_TARGETS)}
        cars = _Cars(long_.ids, long_.frame_tick, long_.frame_t_s, {}, None, {})
    else:
        long_ = _LAZY
        cars = _cars(src, static)
        wide = {"x_m": cars.state["x_m"], "y_m": cars.state["y_m"], "vx_mps": cars.state["vx_mps"],
                "vy_mps": cars.state["vy_mps"], "levels": cars.levels, **cars.targets}
        hv = first_value(static, L.CARS.column("half_sizes", "Boxes2D"))
        if hv is not None:
            halves = np.asarray(static.column(L.CARS.column("half_sizes", "Boxes2D"))[0].as_py(), dtype=np.float64)
            halves = halves if halves.shape == (cars.ids.shape[0], 2) else None
    leader_y, leader_vy = _leader(src, cars.tick)
    events = _events(src)
    changes, edges = _graphs(src)
    spec = _scenario_spec(scenario_text, props)
    end_s = float(cars.t_s[-1]) if cars.t_s.size else 0.0
    if cars.tick.size == 0:
        problems.append("the recording holds no frames")
    summary = _summary(static, problems)
    return Recording(
        path=p, complete=not problems, problems=tuple(problems), properties=props, scenario_text=scenario_text,
        description=first_value(static, L.DESCRIPTION.column("text", "TextDocument")) or "",
        recording_id=src.entry.recording_id, app_id=src.entry.application_id, ids=cars.ids, tick=cars.tick,
        t_s=cars.t_s, **wide, leader_y_m=leader_y, leader_vy_mps=leader_vy, logged_errors=_metrics(src, cars.tick),
        events=tuple(events), graph_changes=changes,
        edges=edges, summary=summary, closed=closed, bytes_total=src.bytes_total, bytes_read=src.bytes_read,
        walls=_walls(src), obstacles=_obstacle_spans(src.table(L.TICK, L.OBSTACLES.query), spec),
        scripted=_scripted(spec, events, end_s), half_sizes_m=halves, car_frames=long_,
        fleet_changes=long_ is not _LAZY,
    )


def recorded_scenario(rec: Recording):
    """The scenario a recording holds, parsed again with its recorded overrides (None when it no longer
    parses, or the recording holds none)."""
    return _scenario_spec(rec.scenario_text, rec.properties)


def _scenario_spec(text: str, props: dict):
    """The recorded scenario parsed again with its recorded ``--set`` overrides (None when it no longer parses)."""
    if not text:
        return None
    from sandbox.io.scenario import parse_scenario

    try:
        overrides = [f"{k}={v}" for k, v in recorded_overrides(props).items()]
        # Data only: its laws are not imported, nor need they be installed on this machine.
        return parse_scenario(text, props.get("source") or "<recording>", overrides, check_installed=False)
    except Exception:  # noqa: BLE001 - a recording of an older schema: figures fall back to what it drew
        return None


def _obstacle_spans(tb, spec) -> tuple[ObstacleSpan, ...]:
    """When each obstacle of ``world/obstacles`` was on the road, its size and (from the scenario) its shape."""
    pos_col, rad_col = L.OBSTACLES.column("positions", "Points2D"), L.OBSTACLES.column("radii", "Points2D")
    lab_col = L.OBSTACLES.column("labels", "Points2D")
    if not tb.num_rows or arrow_column(tb, pos_col) is None:
        return ()
    shapes = {}
    for ev in (spec.events if spec is not None else ()):
        if isinstance(ev, AddObstacle):
            shapes[ev.obstacle.name] = ev.obstacle
    ts = np.asarray(tb.column(L.SIM_TIME).cast("int64").to_numpy(), dtype=np.float64) / 1e9
    positions, radii = tb.column(pos_col).to_pylist(), (tb.column(rad_col).to_pylist() if arrow_column(tb, rad_col) else None)
    labels = tb.column(lab_col).to_pylist() if arrow_column(tb, lab_col) else None
    open_: dict[str, dict] = {}
    done: list[ObstacleSpan] = []

    def close(name: str, until):
        o = open_.pop(name)
        spec_o = shapes.get(name)
        shape = spec_o.shape if spec_o is not None else "circle"
        w = float(spec_o.width_m) if spec_o is not None else 2 * o["r"]
        ln = float(spec_o.length_m) if spec_o is not None else 2 * o["r"]
        done.append(ObstacleSpan(name, shape, o["x"], o["y"], w, ln, o["from"], until))

    for i in np.argsort(ts, kind="stable"):
        if positions[i] is None:
            continue
        names = [str(v) for v in (labels[i] or [])] if labels else []
        now = {}
        for j, xy in enumerate(positions[i]):
            name = names[j] if j < len(names) else f"O{j}"
            r = radii[i][j] if radii and radii[i] and j < len(radii[i]) else (radii[i][0] if radii and radii[i] else 1.0)
            now[name] = {"x": float(xy[0]), "y": float(xy[1]), "r": float(r), "from": float(ts[i])}
        for name in [n for n in open_ if n not in now or (open_[n]["x"], open_[n]["y"]) != (now[n]["x"], now[n]["y"])]:
            close(name, float(ts[i]))
        for name, o in now.items():
            open_.setdefault(name, o)
    for name in list(open_):
        close(name, None)
    return tuple(sorted(done, key=lambda o: (o.from_s, o.name)))


def _scripted(spec, events, end_s: float) -> tuple[ScriptedEvent, ...]:
    """The scheduled events that fall inside the recording: from the recorded scenario, else from the event log."""
    if spec is not None:
        return tuple(ScriptedEvent(ev.action, float(ev.at_s), float(min(ev.end_s, end_s)), ev.label)
                     for ev in spec.events if ev.at_s <= end_s)
    out = []
    for e in events:  # the runner's log line of an event starts with its action's name
        head = e.text.split(" ", 1)[0].rstrip(":")
        if head in EVENT_CLASSES:
            out.append(ScriptedEvent(head, e.t_s, e.t_s, e.text.split(" (", 1)[0][:40]))
    return tuple(out)


def _errors_at(rec: Recording, k: int) -> TheoryErrors:
    n = rec.n_cars
    W = float(rec.properties.get("W", "1.0"))
    x_f = rec.x_f[k] if rec.x_f is not None else np.zeros(n)
    g_y = rec.g_y_m[k] if rec.g_y_m is not None else float(rec.properties.get("level_gap_m", "nan")) * W
    g_x = float(rec.g_x_m[k][0]) if rec.g_x_m is not None and n else 0.0
    left = rec.left_x_m[k] if rec.left_x_m is not None else np.zeros(n)
    return theory_errors(rec.x_m[k], rec.y_m[k], rec.vx_mps[k], rec.vy_mps[k], rec.levels[k],
                         float(rec.leader_y_m[k]), float(rec.leader_vy_mps[k]), x_f, left, g_y, g_x, W)


def final_errors(rec: Recording) -> TheoryErrors:
    """Theory errors of the last recorded frame, recomputed from the recorded state (Theorems 3.1, 4.1)."""
    if rec.n_frames == 0:
        raise RecordingError(f"{rec.path}: the recording holds no frames")
    return _errors_at(rec, rec.n_frames - 1)


def errors_over_time(rec: Recording) -> dict[str, np.ndarray]:
    """Recomputed theory errors of every frame, as TheoryErrors field -> (frames,) array."""
    rows = [_errors_at(rec, k) for k in range(rec.n_frames)]
    return {f: np.array([getattr(r, f) for r in rows]) for f in TheoryErrors._fields}




class NearMisses(NamedTuple):
    """``metrics/ttc`` read back: one row per recorded tick, one column per car (ascending id)."""

    tick: np.ndarray
    t_s: np.ndarray
    ttc_s: np.ndarray
    """Each car's smallest time-to-collision over its nearby pairs [s] (inf: no conflict)."""
    drac_mps2: np.ndarray
    """Each car's largest deceleration-to-avoid [m/s^2] (0: no conflict)."""


def read_near_misses(path: str | Path) -> NearMisses:
    """The per-car near-miss series of a recording (:mod:`sandbox.run.ttc_monitor`); empty when it has none."""
    src = RrdStore(Path(path))
    tb = src.table(L.TICK, L.TTC.query)
    col = arrow_column(tb, L.TTC.column(L.TTC_FIELDS[0])) if tb.num_rows else None
    if col is None:
        z = np.zeros(0)
        return NearMisses(z.astype(np.int64), z, np.zeros((0, 0)), np.zeros((0, 0)))
    rows = np.flatnonzero(np.asarray(col.is_valid().to_numpy(zero_copy_only=False)))
    tick = np.asarray(tb.column(L.TICK).to_numpy(), dtype=np.int64)[rows]
    t_s = np.asarray(tb.column(L.SIM_TIME).cast("int64").to_numpy(), dtype=np.float64)[rows] / 1e9
    width = len(col[int(rows[0])].values) if rows.size else 0
    mats = [arrow_matrix(arrow_column(tb, L.TTC.column(k)), rows, width) for k in L.TTC_FIELDS]
    return NearMisses(tick, t_s, *mats)
