"""Recording to rerun ``.rrd`` files: the recording side of the sandbox (with
:mod:`sandbox.io.readback`, :mod:`sandbox.io.blueprint`, :mod:`sandbox.io.viewer` and its buffered columns,
:mod:`sandbox.io.columns`, the only modules that import rerun).

One explicit :class:`rerun.RecordingStream` per run, saved to a file as the
run goes (and, given ``live_url``, streamed to a viewer at the same time), with the default blueprint of
:mod:`sandbox.io.blueprint`. Every entity path and component name comes from
:mod:`sandbox.io.layout`, whose docstring documents the layout (a contract that
tests, ``laneless inspect`` / ``figures`` / ``snapshot`` and users rely on).

Cost: per-frame values are buffered and sent with ``send_columns``, one chunk
per entity for up to ``buffer_frames`` frames, about ``buffer_bytes`` of buffered
values or ``flush_s`` seconds of wall time, whichever comes first (a ``kill -9``
loses at most that much on top of rerun's own 200 ms). A send costs about 2 ms
whatever its size (some 30 entities): few large ones (a 1,000-car platoon sends
every 256 frames) cost less than many small ones, and the byte bound keeps the
buffer small at 100,000 cars.
"""

from __future__ import annotations

import json
import math
import os
import platform
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pyarrow as pa
import rerun as rr

from sandbox.io import layout as L
from sandbox.io.blueprint import blueprint
from sandbox.io.columns import XY, Column
from sandbox.io.files import claim
from sandbox.io.layout import LAYOUT_VERSION, METRICS
from sandbox.io.recording_errors import RecordingWriteError
from sandbox.model.extremes import extremes
from sandbox.model.state import Frame, id_texts
from sandbox.model.vehicles import fleet_for

if TYPE_CHECKING:
    from sandbox.spec.scenario import Scenario

__all__ = ["LAYOUT_VERSION", "METRICS", "ConeShape", "RecordingWriteError", "RerunRecorder", "blueprint",
           "level_colour"]

_LEVEL_COLOURS = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
]
_NO_LEVEL_COLOUR = (110, 110, 110)
_Y_GRAPH_COLOUR = (90, 140, 255)
_X_GRAPH_COLOUR = (255, 110, 70)
_LEADER_COLOUR = (240, 240, 240)
_WALL_COLOUR = (170, 170, 170)
_OBSTACLE_COLOUR = (230, 60, 60)
_GHOST_COLOUR = (200, 200, 200, 140)


def texts(values) -> pa.Array:
    """``pa.array([str(v) for v in values])``, the labels of cars and boxes: an integer array's decimal texts by
    arrow's cast (the same strings, without a Python string for each; ~0.1 ms against ~0.7 at 10,000 cars)."""
    if isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype.kind in "iu":
        return pa.array(values).cast(pa.string())
    return pa.array([str(v) for v in values], type=pa.string())


def level_colour(level: int) -> tuple[int, int, int]:
    """The colour of a level (1-based) in the viewer and in ``laneless figures``."""
    return _NO_LEVEL_COLOUR if level < 1 else _LEVEL_COLOURS[(level - 1) % len(_LEVEL_COLOURS)]


#: How rerun words a failed write: "Failed to write: No space left on device (os error 28)".
_OS_ERROR = re.compile(r"\(os error (\d+)\)")
#: Free space below which a failed write is put down to a full disk [bytes].
_FULL_BYTES = 1 << 20


def _write_failure(path: Path, exc: Exception, when: str, live_url: str | None = None) -> RecordingWriteError:
    """rerun's exception from a file sink as one line: the system's reason when it can be known (with a live
    stream beside the file, a failure the system does not explain is put down to the stream)."""
    text = str(exc)
    m = _OS_ERROR.search(text)
    errno = int(m.group(1)) if m else None
    if errno is None:  # "File-writer thread shut down prematurely": rerun logs the cause, the exception drops it
        try:
            st = os.statvfs(path if path.is_char_device() else path.parent)
            if st.f_bavail * st.f_frsize < _FULL_BYTES:
                errno = 28
        except OSError:
            pass
    if errno is None and (live_url is not None or "grpc" in text.lower()):  # the viewer, not the file
        held = "; the file holds what reached it" if when == "from its start" else ""  # run.py says it at the end
        return RecordingWriteError(None, f"the live stream to {live_url or 'the viewer'} failed {when} (rerun: "
                                   f"{text}){held}", str(path))
    reason = os.strerror(errno) if errno is not None else f"rerun: {text}"
    err = RecordingWriteError(errno, f"the recording could not be written {when} ({reason})", str(path))
    return err


#: The longest wait for the recording's self-description to reach the file before the first tick [s].
_START_FLUSH_S = 30.0


class ConeShape(NamedTuple):
    """The sensing cones drawn for the selected car (sensing.y / sensing.x of a scenario)."""

    y_cone_deg: float
    y_range_m: float
    x_cone_deg: float
    x_range_m: float


def _nanos(times_s: list[float]) -> np.ndarray:
    """Durations in seconds as rerun's ``TimeColumn(duration=...)`` turns a list of floats into nanoseconds
    (``round(1e9 * t)``, half to even, as ``np.rint``), but in one pass: rerun converts a list element by
    element (~0.4 ms a column of 64 frames)."""
    return np.rint(np.asarray(times_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


class _Rows:
    """Buffered rows of one entity with a fixed set of fields, sent as one chunk.

    ``fields`` maps a field name to ``(archetype, component)``; archetype
    ``None`` means an ``AnyValues`` component of that name. Each row gives one
    array per field (its instances), kept in that field's :class:`~sandbox.io.columns.Column`."""

    def __init__(self, entity: L.Entity, fields: dict[str, tuple], rows_hint: int = 64):
        self.entity = entity
        self.fields = fields
        self.ticks: list[int] = []
        self.times: list[float] = []
        self.columns = [Column(arch, comp, rows_hint) for arch, comp in fields.values()]
        self._by_name = dict(zip(fields, self.columns))

    def add(self, tick: int, t_s: float, **values) -> None:
        self.ticks.append(tick)
        self.times.append(t_s)
        for k, col in self._by_name.items():
            col.append(values[k])  # an arrow array is immutable: kept as it is (labels, built once per value)

    def add_row(self, tick: int, t_s: float, *values) -> None:
        """:meth:`add` with one value per field, in the order of ``fields``."""
        self.ticks.append(tick)
        self.times.append(t_s)
        for col, v in zip(self.columns, values):
            col.append(v)

    def add_scalar(self, tick: int, t_s: float, value: float) -> None:
        """One point of a time series (``fields`` is ``_SCALARS``)."""
        self.ticks.append(tick)
        self.times.append(t_s)
        col = self.columns[0]
        if type(value) is float and col.parts is not None:
            col.parts.append(value)  # (Column.append's float path: the float kept as it is)
        else:
            col.append(value)

    def __len__(self) -> int:
        return len(self.ticks)

    def expect(self, rows: int) -> None:
        """Rows expected in a send: the size of the buffers first allocated (not yet allocated ones)."""
        for col in self.columns:
            col.expect(rows)

    def send(self, rec: rr.RecordingStream, indexes: dict | None = None) -> None:
        """One chunk of the rows so far; ``indexes`` caches the time columns of equal rows' times across the
        entities of one send (most entities have a row every frame)."""
        if not self.ticks:
            return
        key = (tuple(self.ticks), tuple(self.times))
        index = None if indexes is None else indexes.get(key)
        if index is None:
            index = [rr.TimeColumn(L.TICK, sequence=self.ticks), rr.TimeColumn(L.SIM_TIME, duration=_nanos(self.times))]
            if indexes is not None:
                indexes[key] = index
        columns = [c for col in self.columns for c in col.take()]
        rec.send_columns(self.entity.path, indexes=index, columns=columns)
        self.ticks, self.times = [], []


#: About what one car of a frame holds in the buffers: its box centre (float32 x 2), its state (float64 x 4),
#: its near-miss figures (float64 x 2) [bytes]; and one boundary node: its position, class id and label.
_BYTES_PER_CAR = 64
_BYTES_PER_NODE = 16

_SCALARS = {"scalars": (rr.Scalars, "scalars")}
_FLIP = np.array([[1.0, -1.0, 1.0]])
"""The world's scale every frame: y pointing up in the viewer (copied into the buffer, never written)."""
_CENTERS = {"centers": (rr.Boxes2D, "centers")}
_TTC = {k: (None, k) for k in L.TTC_FIELDS}
_EDGES = {k: (None, k) for k in L.EDGE_FIELDS}
_ARROWS = {"origins": (rr.Arrows2D, "origins"), "vectors": (rr.Arrows2D, "vectors")}
#: Entities logged every frame (buffered, sent as columns): field -> (archetype or None for AnyValues, component).
_DENSE: dict[L.Entity, dict[str, tuple]] = {
    L.WORLD: {"translation": (rr.Transform3D, "translation"), "scale": (rr.Transform3D, "scale")},
    L.CAR_IDS: {"positions": (rr.Points2D, "positions")},
    L.GRAPH: {"translation": (rr.Transform3D, "translation")},
    L.cone("y"): {"strips": (rr.LineStrips2D, "strips")},
    L.cone("x"): {"strips": (rr.LineStrips2D, "strips")},
    L.CARS: {"centers": (rr.Boxes2D, "centers"), **{k: (None, k) for k in L.CAR_STATE}},
    L.TURNED: {"strips": (rr.LineStrips2D, "strips")},
    L.LEADER: {"positions": (rr.Points2D, "positions"), **{k: (None, k) for k in L.LEADER_STATE}},
    L.BOUNDARY: {"positions": (rr.Points2D, "positions"), "class_ids": (rr.Points2D, "class_ids"),
                 "labels": (rr.Points2D, "labels")},
    L.SPEED_LEADER: _SCALARS,
    L.SPEED_VY: _SCALARS,
    L.SPEED_MAX_ABS_VX: _SCALARS,
    **{L.metric(m): _SCALARS for m in METRICS},
    **{L.log10_metric(m): _SCALARS for m in METRICS},
}




def _field(obstacle, name: str):
    """A field of one of ``Frame.obstacles`` (spec obstacle records: name, x_m, y_m, width_m, length_m, shape)."""
    return getattr(obstacle, name)


_GHOST_HALF_SIZES = "ghosts#half_sizes"
_GHOST_LEVELS = "ghosts#levels"


class _Arrows(NamedTuple):
    """The edges last drawn on ``world/graph/<axis>`` and where their arrows were drawn."""

    src: np.ndarray
    """Source node per edge, edges sorted by (target, source)."""
    tgt: np.ndarray
    """Target car index per edge."""
    ends: tuple
    """The arrows' tails (x0, y0) and heads (x1, y1), two (edges, 2) arrays in the leader's frame [m]."""
    graph: object
    """The graph object they were drawn from (the same object next tick means the same sorted edges)."""
    w: np.ndarray
    """Weight per edge."""
    nodes: tuple | None = None
    """``(hi, tails x, tails y, heads x, heads y)``: the ends' values per node when they were drawn, for the nodes
    ``0..hi`` (``hi`` the largest source) and every car (:meth:`RerunRecorder._nodes_within`); None: not kept."""


def _arrow_vectors(tails: np.ndarray, heads: np.ndarray, car_length_m: float) -> np.ndarray:
    """The graph arrows from ``tails`` towards ``heads`` ((edges, 2) each), each stopped at the target car's edge
    instead of its centre: ``vec * where(length > 0, (length - min(L / 2, 0.3 length)) / max(length, 1e-12), 0)``
    with ``vec = heads - tails``, computed in place (the very roundings; tests/io/test_obs_recording.py)."""
    vec = heads - tails
    length = np.hypot(vec[:, 0], vec[:, 1])
    scale = 0.3 * length
    np.minimum(scale, 0.5 * car_length_m, out=scale)
    np.subtract(length, scale, out=scale)
    scale /= np.maximum(length, 1e-12)
    scale[~(length > 0)] = 0.0
    vec *= scale[:, None]
    return vec


class RerunRecorder:
    """Writes frames of a run to an ``.rrd`` file (see the module docstring for the layout)."""

    def __init__(self, path: str | Path, *, app_id: str, recording_id: str, road_width_m: float,
                 y_range_m: tuple[float, float], car_size_m: tuple[float, float], description: str = "",
                 scenario_text: str = "", properties: dict | None = None, n_levels_hint: int = 10,
                 name: str = "", view_y_range_m: tuple[float, float] | None = None,
                 cones: ConeShape | None = None, cone_car_id: int | None = None,
                 buffer_frames: int = 256, buffer_bytes: int = 16 << 20, flush_s: float = 1.0,
                 arrow_tolerance_m: float = 0.25,
                 per_car_series_max: int = 32, walls: tuple | None = None, live_url: str | None = None,
                 car_half_sizes_m: np.ndarray | None = None, fleet_changes: bool = False, turned: bool = False):
        """``live_url``: also stream to the viewer or gRPC server at this URL (``rerun+http://host:port/proxy``).
        ``car_half_sizes_m``: (n, 2) half width and half length per car in ascending id order (vehicle
        classes; None: every car ``car_size_m``)."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # One writer per file: another laneless process writing it is refused (OutputBusy, exit 3), never
        # two streams interleaved into an unreadable file; held until close() (or this process ends).
        self._claim = claim(self.path)
        props = {k: str(v) for k, v in (properties or {}).items()}
        props.setdefault("recording_id", recording_id)
        props.setdefault("rerun_sdk_version", rr.__version__)
        props.setdefault("layout_version", LAYOUT_VERSION)
        self.properties = props
        rec = rr.RecordingStream(app_id, recording_id=recording_id, send_properties=False)
        rec.set_log_time_enabled(False)
        bp = blueprint(road_width_m=road_width_m, view_y_range_m=view_y_range_m, name="")
        try:
            if live_url is None:
                rec.save(str(self.path), default_blueprint=bp)
            else:  # both sinks at once: the file as always, and a viewer's gRPC server (laneless run --spawn/--connect)
                rec.set_sinks(rr.FileSink(str(self.path)), rr.GrpcSink(live_url), default_blueprint=bp)
        except RuntimeError as exc:
            self._claim.abandon()
            raise _write_failure(self.path, exc, "from its start", live_url) from None
        self.rec = rec
        self._live_url = live_url
        self.recording_id = recording_id
        self._half = np.array([car_size_m[0] / 2, car_size_m[1] / 2], dtype=np.float32)
        self._car_length_m = float(car_size_m[1])
        self._car_halves = None if car_half_sizes_m is None else np.asarray(car_half_sizes_m, dtype=np.float32)
        self._turned = turned
        """Cars turned to their heading (a road with ramps): their outlines drawn turned under world/turned."""
        # An open road (issue 22): cars enter and leave, so the per-car components that a closed platoon logs
        # once as static (ids, labels, sizes) are logged on the timeline whenever the fleet changes, and a
        # car that left is absent from every later frame's batch (cleared: nothing of it is drawn).
        self._fleet_changes = bool(fleet_changes)
        self._closed = False
        self._cones = cones
        self._cone_car_id = cone_car_id
        self._cone_index: int | None = None
        self._buffer_frames = max(1, int(buffer_frames))
        self._logged = False  # rows logged on the timeline since the last send (:meth:`_send`)
        self._flush_s = float(flush_s)
        self._buffer_bytes = max(1, int(buffer_bytes))
        self._bytes = 0  # an estimate of the values buffered since the last send (_BYTES_PER_CAR)
        self._arrow_tol = float(arrow_tolerance_m)
        self._per_car_max = int(per_car_series_max)
        self._rows_hint = self._buffer_frames  # (frames a send holds: known at the first frame, _start)
        self._rows = {entity: _Rows(entity, fields, self._rows_hint) for entity, fields in _DENSE.items()}
        self._metric_rows = [(attr, self._rows[L.metric(m)], self._rows[L.log10_metric(m)])
                             for m, attr in METRICS.items()]
        self._events: list[tuple[int, float, int, str, str]] = []  # (tick, t_s, index, text, level), sent with the rows
        self._last_flush = time.perf_counter()
        self._n_frames = 0
        self._n_events = 0
        self._last_tick = -1
        self._last_t_s = 0.0
        self._started = False
        self._last: dict[str, object] = {}
        self._boundary_labels: tuple | None = None  # (n, boundary nodes, class ids, labels) of the last frame
        self._boundary_count = 0  # boundary nodes drawn in the last frame
        self._boundary_graphs: tuple | None = None  # the (x, y) graph objects those boundary nodes came from
        self._arrows: dict[str, _Arrows] = {}
        self._reads: dict[str, tuple] = {}  # per axis: the edge arrays' leader edges and target rows (_edge_reads)
        self._churn: dict[str, bool] = {}  # per axis: the edges changed at its last drawn frame
        self._ghost_style = False
        self._ghosts_shown = False
        self._ghosts_why = False
        self._box_labels: set[str] = set()
        self._box_sizes: dict[str, tuple] = {}
        """Per ``boxes`` path's sizes key: (the ``_last`` entry they were compared with, the centres' shape, the sizes given)."""
        self._box_colours: dict[str, tuple] = {}  # (the _last entry and the colour tuple of boxes()' last call)
        self._box_keys: dict[str, tuple] = {}  # path -> (its sizes' key, its colour's key, its Entity)

        # No class labels: they would be drawn on every box (and rerun 0.41 misplaces box labels when flipped).
        ctx = [rr.ClassDescription(info=rr.AnnotationInfo(id=i, color=level_colour(i)))
               for i in range(0, max(n_levels_hint, 10) + 1)]
        rec.log(L.WORLD.path, rr.AnnotationContext(ctx), static=True)
        y0, y1 = y_range_m
        # ``walls``: the two wall lines as (k, 2) arrays of (x, y) (roads that narrow or widen).
        strips = ([np.asarray(w, dtype=float) for w in walls] if walls is not None
                  else [[(0.0, y0), (0.0, y1)], [(road_width_m, y0), (road_width_m, y1)]])
        rec.log(L.ROAD.path, rr.LineStrips2D(strips, colors=[_WALL_COLOUR], radii=0.5,
                                             labels=["left wall", "right wall"] if len(strips) == 2 else None,
                                             show_labels=False), static=True)
        if turned:
            rec.log(L.TURNED.path, rr.LineStrips2D.from_fields(colors=[_WALL_COLOUR], radii=[0.08]), static=True)
        rec.log(L.LEADER.path, rr.Points2D.from_fields(radii=[1.5], colors=[_LEADER_COLOUR], labels=["leader"]),
                static=True)
        rec.log(L.BOUNDARY.path, rr.Points2D.from_fields(radii=[1.0]), static=True)
        rec.log(L.graph("y").path, rr.Arrows2D.from_fields(radii=[0.3], colors=[_Y_GRAPH_COLOUR]), static=True)
        rec.log(L.graph("x").path, rr.Arrows2D.from_fields(radii=[0.25], colors=[_X_GRAPH_COLOUR]), static=True)
        if cones is not None:
            self._cone_y = _cone_outline(cones.y_cone_deg, cones.y_range_m)
            self._cone_x = _cone_outline(cones.x_cone_deg, cones.x_range_m)
            rec.log(L.cone("y").path, rr.LineStrips2D.from_fields(colors=[_Y_GRAPH_COLOUR], radii=[0.15]), static=True)
            rec.log(L.cone("x").path, rr.LineStrips2D.from_fields(colors=[_X_GRAPH_COLOUR], radii=[0.1]), static=True)
        doc = _description_markdown(name, description, props)
        rec.log(L.DESCRIPTION.path, rr.TextDocument(doc, media_type="text/markdown"), static=True)
        rec.log(L.SCENARIO_FILE.path, rr.TextDocument(f"```yaml\n{scenario_text}\n```", media_type="text/markdown"),
                static=True)
        rec.log(L.PROPERTIES.path, rr.AnyValues(**props), static=True)
        rec.send_property(L.PROPERTY_NAME, rr.AnyValues(**props))
        if name:
            rec.send_recording_name(f"{name} (seed {props.get('seed', '?')})")
        for m in METRICS:
            rec.log(L.metric(m).path, rr.SeriesLines(names=m), static=True)
            rec.log(L.log10_metric(m).path, rr.SeriesLines(names=f"log10 {m}"), static=True)
        rec.log(L.SPEED_LEADER.path, rr.SeriesLines(names="leader v0", colors=[_LEADER_COLOUR]), static=True)
        rec.log(L.SPEED_MAX_ABS_VX.path, rr.SeriesLines(names="max |vx|"), static=True)
        # On disk before the first tick: a recording cut at any point after this names its scenario and run.
        try:
            rec.flush(timeout_sec=_START_FLUSH_S)
        except RuntimeError as exc:
            rec.disconnect()
            self._claim.release()
            raise _write_failure(self.path, exc, "from its start", live_url) from None

    @classmethod
    def for_scenario(cls, path: str | Path, scn: Scenario, *, recording_id: str, command: list[str] | None = None,
                     cone_car_id: int | None = None, properties: dict | None = None, **kwargs) -> RerunRecorder:
        """A recorder for a run of ``scn``: road, view bounds, cones and a self-description
        (scenario text, name, seed, overrides, versions, command line) come from the scenario."""
        from sandbox._version import __version__

        gap = scn.laws.y.g_m / scn.laws.W
        travel = scn.leader.speed_mps * scn.time.duration_s
        if scn.formation is not None:
            levels = scn.formation.levels
            depth = levels * gap
            y_lo = -gap
            y_hi = (levels - 1) * gap + scn.car.length_m + gap
        elif not scn.cars:  # an open road that starts empty: the view follows the road from its entry
            levels, depth, y_lo, y_hi = 1, gap, -gap, float(scn.road.length_m or gap)
        else:
            ys = [c.y_m for c in scn.cars]
            lead = scn.leader.y_m if scn.leader.y_m is not None else max(ys) + gap
            depth = max(lead - min(ys), gap)
            y_lo, y_hi = min(ys) - gap, max(max(ys), lead)
            levels = max(1, int(round(depth / gap)) if gap > 0 else 1)
        props = {
            "scenario": scn.name,
            "source": scn.source,
            "seed": scn.seed,
            "overrides": json.dumps(dict(scn.overrides)),
            "laneless_version": __version__,
            "rerun_sdk_version": rr.__version__,
            "python_version": platform.python_version(),
            "command": " ".join(command or ()),
            "W": repr(scn.laws.W),
            "v0_mps": repr(scn.leader.speed_mps),
            "dt_s": repr(scn.time.dt_s),
            "record_every": str(scn.time.record_every),
            "duration_s": repr(scn.time.duration_s),
            "road_width_m": repr(scn.road.width_m),
            "car_length_m": repr(scn.car.length_m),
            "car_width_m": repr(scn.car.width_m),
            "level_gap_m": repr(gap),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        ring = scn.road.ring_length_m
        if ring is not None:  # a ring (docs/rings.md): y is the arc length in [0, L); the road is L long
            props["ring_length_m"] = repr(ring)
            y_lo, y_hi, travel, depth = 0.0, ring, 0.0, ring
        props.update(properties or {})
        s = scn.sensing
        args = dict(
            app_id="laneless", recording_id=recording_id, road_width_m=scn.road.width_m,
            y_range_m=(y_lo - 2 * gap, y_hi + travel + 2 * gap),
            car_size_m=(scn.car.width_m, scn.car.length_m), description=scn.description,
            scenario_text=scn.text, properties=props, n_levels_hint=max(10, levels + 2), name=scn.name,
            view_y_range_m=(-0.6 * gap, depth + 0.4 * gap),
            cones=ConeShape(s.y.cone_deg, s.y.range_m, s.x.cone_deg, s.x.range_m),
            cone_car_id=cone_car_id,
        )
        left, right = getattr(scn.road, "left", ()), getattr(scn.road, "right", ())
        if getattr(scn.road, "ramps", ()):  # issue 23: the road's walls broken by the ramps, and theirs
            from sandbox.model.ramps import geometry, wall_lines

            y_lo_m, y_hi_m = args["y_range_m"]
            geoms = tuple(geometry(r, scn.road.width_m, 2.0) for r in scn.road.ramps)
            args["walls"] = tuple(wall_lines(geoms, scn.road.width_m, y_lo_m, y_hi_m))
            args["turned"] = True
            args["properties"]["turned_bodies"] = "true"  # figures draw the cars turned (sandbox.io.figures)
        elif left or right:
            from sandbox.model.road import road_geometry

            y_lo_m, y_hi_m = args["y_range_m"]
            args["walls"] = road_geometry(scn.road.width_m, left, right).wall_lines(y_lo_m, y_hi_m)
        fleet = fleet_for(scn)
        if fleet is not None:  # vehicle classes: each car's box its class's size
            args["car_half_sizes_m"] = np.column_stack((fleet.width_m, fleet.length_m)) / 2
            args["properties"]["vehicle_classes"] = json.dumps(
                {c.name: [c.length_m, c.width_m, c.mass_kg] for c in scn.vehicle_classes if c.name in fleet.names})
        args["fleet_changes"] = scn.road.length_m is not None
        args.update(kwargs)
        return cls(path, **args)

    # ------------------------------------------------------------------ frames

    def _time(self, tick: int, t_s: float) -> None:
        self.rec.set_time(L.TICK, sequence=tick)
        self.rec.set_time(L.SIM_TIME, duration=t_s)

    def _fleet(self, f: Frame) -> None:
        """A changing fleet's per-car components, on the timeline at each change (never static)."""
        ids = np.asarray(f.ids)
        if self._ids is not None and self._ids.shape == ids.shape and np.array_equal(self._ids, ids):
            return
        self._ids = ids.copy()
        self._time(int(f.tick), float(f.t_s))
        self._logged = True
        labels = texts(ids)
        own = getattr(f, "half_sizes", None)  # an open road's classes: each box its class's size
        halves = (np.asarray(own, dtype=np.float32) if own is not None and len(own) == ids.shape[0]
                  else np.broadcast_to(self._half, (ids.shape[0], 2)))
        self.rec.log(L.CARS.path, rr.Boxes2D.from_fields(half_sizes=halves, labels=labels, show_labels=False))
        if ids.size:  # (an empty road logs no ids: read-back pairs each frame's batch with ids of its length)
            self.rec.log(L.CARS.path, rr.AnyValues(**{L.CAR_ID: ids.astype(np.int64)}))
            classes = getattr(f, "classes", None)  # per-car class names, when the run's frame carries them
            if classes is not None and len(classes) == ids.size:
                self.rec.log(L.CARS.path, rr.AnyValues(**{L.CAR_CLASS: pa.array([str(c) for c in classes])}))
        self._last.pop("levels", None)  # the boxes' class ids are re-logged for the new fleet

    def _start_changing(self, f: Frame) -> None:
        """The first frame of a changing fleet: only what does not depend on the cars is static."""
        self._ids = None
        self._id_labels = False
        self._per_car = False
        self.rec.log(L.SPEED_VY.path, rr.SeriesLines(names=["min vy", "mean vy", "max vy"]), static=True)
        self._started = True

    def _frames_per_send(self, n_cars: int) -> int:
        """Frames one send holds: ``buffer_frames``, or fewer when the byte bound leaves room for fewer."""
        return min(self._buffer_frames, max(1, self._buffer_bytes // (_BYTES_PER_CAR * max(1, n_cars))))

    def _start(self, f: Frame) -> None:
        """Static per-car things, known at the first frame."""
        # The buffers hold the frames of one send from the start: as many as the byte bound leaves room for.
        frames = self._frames_per_send(len(f.ids))
        for r in self._rows.values():
            r.expect(frames)
        self._rows_hint = frames
        if self._fleet_changes:
            self._start_changing(f)
            return
        rec = self.rec
        ids = np.asarray(f.ids)
        n = ids.shape[0]
        self._ids = ids
        # The boxes keep their id labels (hover, read-back) but do not draw them: rerun 0.41 misplaces
        # Boxes2D labels under the flip, so world/cars/ids draws them.
        halves = (self._car_halves if self._car_halves is not None and self._car_halves.shape == (n, 2)
                  else np.broadcast_to(self._half, (n, 2)))
        rec.log(L.CARS.path, rr.Boxes2D.from_fields(half_sizes=halves,
                                                     labels=texts(ids), show_labels=False),
                static=True)
        self._id_labels = n <= 64
        if self._id_labels:
            rec.log(L.CAR_IDS.path, rr.Points2D.from_fields(radii=[0.05], labels=id_texts(ids),
                                                               show_labels=True), static=True)
        rec.log(L.CARS.path, rr.AnyValues(**{L.CAR_ID: ids.astype(np.int64)}), static=True)
        if self._cone_car_id is not None and int(self._cone_car_id) in set(ids.tolist()):
            self._cone_index = int(np.flatnonzero(ids == int(self._cone_car_id))[0])
        elif n:
            x, y = np.asarray(f.state.x), np.asarray(f.state.y)
            self._cone_index = int(np.argmin(np.hypot(x - x.mean(), y - y.mean())))
        if self._cone_index is not None and self._cones is not None:
            cid = int(ids[self._cone_index])
            rec.log(L.CONES.path, rr.AnyValues(**{L.CONE_CAR_ID: [cid]}), static=True)
            self.event(f.tick, f.t_s, f"viewing cones drawn for car {cid} ({L.CONES})", "DEBUG")
        self._per_car = n <= self._per_car_max
        if self._per_car:
            lv = np.asarray(f.levels)
            rec.log(L.SPEED_VY.path, rr.SeriesLines(names=[f"car {int(i)}" for i in ids],
                                                    colors=[level_colour(int(v)) for v in lv]), static=True)
        else:
            rec.log(L.SPEED_VY.path, rr.SeriesLines(names=["min vy", "mean vy", "max vy"]), static=True)
        self._started = True

    def frame(self, f: Frame) -> None:
        if self._closed:
            return
        if not self._started:
            self._start(f)
        if self._fleet_changes:
            self._fleet(f)
        rows = self._rows
        tick, t_s = int(f.tick), float(f.t_s)
        st = f.state
        x = np.asarray(st.x, dtype=np.float64)
        y = np.asarray(st.y, dtype=np.float64)
        vx = np.asarray(st.vx, dtype=np.float64)
        vy = np.asarray(st.vy, dtype=np.float64)
        n = x.shape[0]
        ly = float(f.leader_y)
        mean_x = float(x.mean()) if n else 0.0
        follow = np.array([[0.0, ly, 0.0]])
        rows[L.WORLD].add_row(tick, t_s, follow, _FLIP)
        rows[L.GRAPH].add_row(tick, t_s, follow)
        if self._cone_index is not None and self._cones is not None:
            c = self._cone_index
            at = np.array([x[c], y[c]])
            rows[L.cone("y")].add_row(tick, t_s, [self._cone_y + at])
            rows[L.cone("x")].add_row(tick, t_s, [self._cone_x + at])
        rows[L.CARS].add_row(tick, t_s, XY(x, y), x, y, vx, vy)  # (centers, then L.CAR_STATE)
        if self._turned:  # the bodies' rule (sandbox.model.ramps.headings), drawn as turned outlines
            from sandbox.model.ramps import headings, outlines

            halves = (self._car_halves if self._car_halves is not None and self._car_halves.shape == (n, 2)
                      else np.broadcast_to(self._half, (n, 2)))
            rows[L.TURNED].add(tick, t_s, strips=outlines(x, y, 2 * halves[:, 0], 2 * halves[:, 1], headings(vx, vy)))
        if self._id_labels:
            rows[L.CAR_IDS].add_row(tick, t_s, XY(x, y))
        rows[L.LEADER].add_row(tick, t_s, [[mean_x, ly]], [ly], [float(f.leader_vy)])  # (positions, L.LEADER_STATE)
        levels = np.asarray(f.levels, dtype=np.uint16)
        self._on_change(L.CARS, "levels", tick, t_s, levels, lambda v: rr.Boxes2D.from_fields(class_ids=v))
        if self._id_labels:
            self._on_change(L.CAR_IDS, "id_levels", tick, t_s, levels,
                            lambda v: rr.Points2D.from_fields(class_ids=v))
        if f.x_f is not None:
            targets = np.column_stack([np.broadcast_to(np.asarray(a, dtype=np.float64), (n,))
                                       for a in (f.x_f, f.g_y, f.g_x, f.left_x)])
            self._on_change(L.CARS, "targets", tick, t_s, targets,
                            lambda v: rr.AnyValues(**{k: pa.array(np.ascontiguousarray(v[:, i]))
                                                      for i, k in enumerate(L.CAR_TARGETS)}))
        self._boundary(f, n, tick, t_s)
        self._obstacles(f, n, tick, t_s)
        for axis, g in (("y", f.y_graph), ("x", f.x_graph)):
            self._graph(axis, g, f, x, y, n, mean_x, ly, tick, t_s)
        errors = f.errors
        for attr, series, log10_series in self._metric_rows:
            v = float(getattr(errors, attr))
            series.add_scalar(tick, t_s, v)
            log10_series.add_scalar(tick, t_s, math.log10(v) if v > 1e-15 else -15.0)
        rows[L.SPEED_LEADER].add_scalar(tick, t_s, float(f.leader_vy))
        # (the snapshot's extremes, remembered by the run: sandbox.model.extremes; |vx|'s largest from vx's)
        (v0, v1), (u0, u1) = (extremes(vy), extremes(vx)) if n else ((math.nan, math.nan), (0.0, 0.0))
        if self._per_car:
            rows[L.SPEED_VY].add(tick, t_s, scalars=vy)
        else:
            rows[L.SPEED_VY].add(tick, t_s, scalars=[v0, vy.mean(), v1] if n else [math.nan] * 3)
        rows[L.SPEED_MAX_ABS_VX].add_scalar(tick, t_s, abs(max(-u0, u1)) if n else 0.0)
        self._n_frames += 1
        self._last_tick, self._last_t_s = tick, t_s
        self._bytes += _BYTES_PER_CAR * n + _BYTES_PER_NODE * self._boundary_count
        if (len(rows[L.WORLD]) >= self._buffer_frames or self._bytes >= self._buffer_bytes
                or time.perf_counter() - self._last_flush >= self._flush_s):
            self._send()

    def _on_change(self, entity: L.Entity | str, key: str, tick: int, t_s: float, value: np.ndarray, make) -> None:
        """Log ``make(value)`` on ``entity`` when ``value`` differs from the last one logged."""
        last = self._last.get(key)
        if last is not None and last.shape == value.shape and np.array_equal(last, value):
            return
        self._last[key] = value.copy()
        self._time(tick, t_s)
        self._logged = True
        self.rec.log(str(entity), make(value))

    def _boundary(self, f: Frame, n: int, tick: int, t_s: float) -> None:
        last = self._boundary_labels
        seen = self._boundary_graphs
        if last is not None and last[0] == n and seen is not None and seen[0] is f.x_graph and seen[1] is f.y_graph:
            nodes, class_ids, labels = last[1], last[2], last[3]  # the very graphs of the last frame: its nodes
            self._rows[L.BOUNDARY].add_row(tick, t_s, XY(f.node_x[nodes], f.node_y[nodes]), class_ids, labels)
            return
        # Boundary nodes that influence some car: one boolean pass, no sort.
        present = np.zeros(3 * n + 1, dtype=bool)
        for g in (f.x_graph, f.y_graph):
            src = np.asarray(g.src)
            present[src[(src > n) & (src <= 3 * n)]] = True
        nodes = np.flatnonzero(present)
        self._boundary_graphs = (f.x_graph, f.y_graph)
        if last is not None and last[0] == n and np.array_equal(last[1], nodes):
            class_ids, labels = last[2], last[3]  # the same boundary nodes as last frame: their labels too
        else:
            left = nodes <= 2 * n
            level = np.where(left, nodes - n, nodes - 2 * n)
            class_ids = level.astype(np.uint16)
            labels = pa.array([f"B{lv}" if lf else f"BR{lv}" for lv, lf in zip(level.tolist(), left.tolist())],
                              type=pa.utf8())
            self._boundary_labels = (n, nodes, class_ids, labels)
        self._boundary_count = int(nodes.shape[0])
        self._rows[L.BOUNDARY].add_row(tick, t_s, XY(f.node_x[nodes], f.node_y[nodes]), class_ids, labels)

    def _obstacles(self, f: Frame, n: int, tick: int, t_s: float) -> None:
        """The obstacles on the road (``Frame.obstacles``), drawn at their size, logged when they change."""
        if f.node_x.shape[0] <= 3 * n + 1 or (self._fleet_changes and not f.obstacles):
            return  # no obstacle nodes in the layout (an open road's virtual leaders are no obstacles): no entity
        pos = np.array([(_field(o, "x_m"), _field(o, "y_m"), max(_field(o, "width_m"), _field(o, "length_m")) / 2)
                        for o in f.obstacles], dtype=float).reshape(-1, 3)
        names = [str(_field(o, "name")) for o in f.obstacles]
        self._on_change(L.OBSTACLES, "obstacles", tick, t_s, pos,
                        lambda v: rr.Points2D(v[:, :2], radii=v[:, 2], colors=[_OBSTACLE_COLOUR], labels=names))

    def _graph(self, axis: str, g, f: Frame, x, y, n: int, mean_x: float, ly: float, tick: int, t_s: float) -> None:
        last = self._arrows.get(axis)
        if last is not None and g is last.graph:
            src, tgt, w = last.src, last.tgt, last.w  # the very graph logged last: already sorted
        else:
            # Edges sorted by (target, source), so equal sets compare equal: one integer-key sort.
            raw_src, raw_tgt = np.asarray(g.src, dtype=np.int64), np.asarray(g.tgt, dtype=np.int64)
            order = np.argsort(raw_tgt * (int(f.node_x.shape[0]) + 1) + raw_src)
            src, tgt, w = raw_src[order], raw_tgt[order], np.asarray(g.w, dtype=np.float64)[order]
        same_edges = last is not None and (g is last.graph or (  # the very graph: last's own arrays
            last.src.shape == src.shape and np.array_equal(last.src, src)
            and np.array_equal(last.tgt, tgt)))  # canonical order: the same test as Graph.same_edges
        if same_edges and last.nodes is not None and self._nodes_within(last.nodes, f, x, y, n, mean_x, ly):
            self._arrows[axis] = last._replace(graph=g)  # (what the test over the edges below decides)
            return
        ox = np.asarray(f.node_x[src], dtype=np.float64)  # (a gather is a fresh array: no second copy)
        oy = np.asarray(f.node_y[src], dtype=np.float64)
        lead, tr = self._edge_reads(axis, src, tgt, n)
        ox[lead] = mean_x
        oy[lead] = ly
        # The arrows' tails and heads as two contiguous (edges, 2) arrays (the columns (x0, y0) and (x1, y1) of
        # the ends; a strided view would cost its cast to float32 several times over in the buffer).
        ends = (np.column_stack((ox, oy - ly)), np.column_stack((x[tr], y[tr] - ly)))
        if not same_edges:
            self._log_edges(axis, tick, t_s, src, np.asarray(f.ids)[tgt].astype(np.int64), w)
        elif (float(np.abs(ends[0] - last.ends[0]).max(initial=0.0)) <= self._arrow_tol
              and float(np.abs(ends[1] - last.ends[1]).max(initial=0.0)) <= self._arrow_tol):
            # (the largest move of any end within the tolerance, as over the four columns at once; a NaN fails)
            self._arrows[axis] = last._replace(graph=g)
            return
        # The next frames' skip test can go by nodes, unless the edges change at every frame (the x graph of a
        # formation that switches: kept for nothing).
        churn, self._churn[axis] = self._churn.get(axis, False), not same_edges
        self._arrows[axis] = _Arrows(src, tgt, ends, g, w, None if churn and not same_edges
                                     else self._node_ends(src, f, x, y, n, mean_x, ly))
        self._log_arrows(axis, tick, t_s, ends[0], _arrow_vectors(ends[0], ends[1], self._car_length_m))

    @staticmethod
    def _node_ends(src: np.ndarray, f: Frame, x, y, n: int, mean_x: float, ly: float) -> tuple | None:
        """The values :meth:`_graph`'s ends take per node: tails ``node_x`` (the leader's: ``mean_x``) and
        ``node_y - ly`` (the leader's: ``ly - ly``) for the nodes ``0..hi``, heads ``x`` and ``y - ly`` for every
        car; each end of an edge is one of them (a gather of the same values)."""
        if src.shape[0] == 0:
            return None
        hi = int(src.max())
        tx = np.array(f.node_x[:hi + 1], dtype=np.float64)
        ty = np.asarray(f.node_y[:hi + 1], dtype=np.float64) - ly
        if hi >= n:
            tx[n] = mean_x
            ty[n] = ly - ly
        return hi, tx, ty, np.array(x, dtype=np.float64), y - ly

    def _nodes_within(self, nodes: tuple, f: Frame, x, y, n: int, mean_x: float, ly: float) -> bool:
        """True only if every arrow end of the same edges moved by at most the tolerance since ``nodes`` were
        kept: each end's move is ``fl(now - then)`` of one node's (or car's) value (the very roundings of the
        ends' difference), so the largest over all nodes and cars bounds the largest over the edges; a NaN
        fails. False: the test over the edges decides."""
        hi, tx, ty, hx, hy = nodes
        tol = self._arrow_tol
        if f.node_x.shape[0] <= hi or x.shape[0] != hx.shape[0]:
            return False
        d = np.asarray(f.node_x[:hi + 1], dtype=np.float64) - tx
        if hi >= n:
            d[n] = mean_x - tx[n]
        if not float(np.abs(d, out=d).max()) <= tol:
            return False
        d = np.asarray(f.node_y[:hi + 1], dtype=np.float64) - ly
        if hi >= n:
            d[n] = ly - ly
        d -= ty
        if not float(np.abs(d, out=d).max()) <= tol:
            return False
        d = x - hx
        if not float(np.abs(d, out=d).max(initial=0.0)) <= tol:
            return False
        d = y - ly
        d -= hy
        return float(np.abs(d, out=d).max(initial=0.0)) <= tol

    def _log_edges(self, axis: str, tick: int, t_s: float, src: np.ndarray, tgt_ids: np.ndarray, w: np.ndarray) -> None:
        """``world/graph/<axis>``'s edge set at this tick (the EDGE_FIELDS), buffered and sent with the frames:
        the rows ``rec.log(path, rr.AnyValues(...))`` of the three arrays would write, as columns
        (tests/io/test_obs_recording.py reads both back)."""
        self._graph_rows(axis, "edges", _EDGES).add_row(tick, t_s, src, tgt_ids, w)
        self._bytes += 24 * src.shape[0]

    def _log_arrows(self, axis: str, tick: int, t_s: float, origins: np.ndarray, vectors: np.ndarray) -> None:
        """``world/graph/<axis>``'s arrows at this tick, buffered (float32, as ``rr.Arrows2D`` converts them)."""
        self._graph_rows(axis, "arrows", _ARROWS).add_row(tick, t_s, origins, vectors)
        self._bytes += 16 * origins.shape[0]

    def _graph_rows(self, axis: str, kind: str, fields: dict) -> _Rows:
        key = f"{L.graph(axis).path}#{kind}"  # (two row sets of one entity: edges on a change, arrows more often)
        rows = self._rows.get(key)
        if rows is None:
            rows = self._rows[key] = _Rows(L.graph(axis), fields, self._rows_hint)
        return rows

    def _edge_reads(self, axis: str, src: np.ndarray, tgt: np.ndarray, n: int) -> tuple:
        """``(leader edges, target rows)`` for :meth:`_graph`: ``src == n`` and ``tgt``, or, for sorted edge arrays
        seen a second time (the very graph again), the leader's edges as indices and ``tgt`` as a slice when it
        is ``0, 1, ...``: the same rows, without the mask and the two gathers."""
        last = self._reads.get(axis)
        if last is None or last[0] is not src or last[1] is not tgt or last[2] != n:
            self._reads[axis] = (src, tgt, n, None)
            return src == n, tgt
        if last[3] is None:
            k = tgt.shape[0]
            arange = k > 0 and int(tgt[0]) == 0 and int(tgt[-1]) == k - 1 and bool((tgt == np.arange(k)).all())
            self._reads[axis] = last = (src, tgt, n, (np.flatnonzero(src == n), slice(0, k) if arange else tgt))
        return last[3]

    def _send(self) -> None:
        if self._logged:
            # Rows logged on the timeline (a fleet change's ids and boxes, a change of the levels) wait in rerun's
            # batcher for up to 200 ms, while columns go to the file at once: flushed first, a change reaches the
            # file before the frames that need it, so a file cut short (a killed run) names its cars.
            self._logged = False
            try:
                self.rec.flush(timeout_sec=_START_FLUSH_S)
            except RuntimeError:
                pass  # (a write failure: close() reports it, with what reached the file)
        indexes: dict = {}  # the time columns of equal rows' times, built once a send
        for r in self._rows.values():
            r.send(self.rec, indexes)
        if self._events:
            tick, t_s, index, text, level = zip(*self._events)
            self._events = []
            self.rec.send_columns(L.EVENTS.path, indexes=[rr.TimeColumn(L.TICK, sequence=tick),
                                                          rr.TimeColumn(L.SIM_TIME, duration=t_s),
                                                          rr.TimeColumn(L.EVENT, sequence=index)],
                                  columns=rr.TextLog.columns(text=text, level=level))
        self._last_flush = time.perf_counter()
        self._bytes = 0

    # ------------------------------------------------------------------ other entities

    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None:
        """One line of the event log. Each event also gets its own index on the
        ``event`` timeline, so that several events of one tick all read back.
        Buffered like the frames and sent as one chunk (a run that switches every tick
        would otherwise pay one ``log`` call per switch)."""
        self._events.append((int(tick), float(t_s), self._n_events, str(text), str(level)))
        self._n_events += 1

    def scalars(self, tick: int, t_s: float, values: dict[str, float]) -> None:
        """Log named values as time series ``metrics/<name>`` (a series is declared on first use)."""
        series = self.__dict__.setdefault("_series_rows", {})  # name -> its rows: one lookup a value
        for name, value in values.items():
            rows = series.get(name)
            if rows is None:
                declared = self.__dict__.setdefault("_declared_series", set(METRICS))
                entity = L.metric(name)
                if name not in declared:
                    self.rec.log(entity.path, rr.SeriesLines(names=name), static=True)
                    declared.add(name)
                rows = series[name] = self._buffered(entity, _SCALARS)
            # (_Rows.add_scalar's lines with its float: a theory switch streams six of these, a call each saved)
            rows.ticks.append(tick)
            rows.times.append(t_s)
            col = rows.columns[0]
            if col.parts is not None:
                col.parts.append(float(value))
            else:
                col.append(float(value))

    def near_misses(self, tick: int, t_s: float, ttc_s: np.ndarray, drac_mps2: np.ndarray) -> None:
        """Per car (ascending id), its smallest time-to-collision [s] and largest deceleration-to-avoid [m/s^2]
        this tick, as ``metrics/ttc`` (:data:`sandbox.io.layout.TTC_FIELDS`; :mod:`sandbox.run.ttc_monitor`)."""
        self._buffered(L.TTC, _TTC, len(ttc_s)).add(tick, t_s, **dict(zip(L.TTC_FIELDS, (ttc_s, drac_mps2))))

    def _buffered(self, entity: L.Entity, fields: dict[str, tuple], cars: int = 0) -> _Rows:
        """The rows of ``entity`` sent with the frames' (created on first use): one chunk per flush, not a
        ``log`` call each (a call costs ~50 us, far more when the machine is busy). ``cars``: a row's instances
        when it holds one per car: rows made before the first frame (an observer's at tick 0) get the frames a
        send holds for that many cars, as the first frame sets them for every other row (not ``buffer_frames``:
        20 MiB a field at 10,000 cars where 2 do)."""
        rows = self._rows.get(entity)
        if rows is None:
            hint = self._frames_per_send(cars) if cars and not self._started else self._rows_hint
            rows = self._rows[entity] = _Rows(entity, fields, hint)
        return rows

    def ghosts(self, tick: int, t_s: float, x_m, y_m, levels=None, why: str | None = None) -> None:
        """Draw predicted equilibrium positions as ghost boxes (``world/ghosts``), in road coordinates.

        ``levels`` are kept as class ids (for hover and read-back); the boxes are drawn in one light
        colour so they do not read as cars. Size, colour and line width are logged once.
        ``x_m = None`` (no current prediction) clears them instead: :meth:`clear_ghosts` with ``why``."""
        if x_m is None or y_m is None:
            self.clear_ghosts(tick, t_s, why or "no current prediction")
            return
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        shape = (x.shape[0], 2) if x.ndim == 1 and x.shape == y.shape else np.column_stack((x, y)).shape
        if not self._ghost_style:
            self._ghost_style = True
            self.rec.log(L.GHOSTS.path, rr.Boxes2D.from_fields(radii=[0.1], colors=[_GHOST_COLOUR]), static=True)
        last = self._last.get(_GHOST_HALF_SIZES)
        if last is None or last.shape != shape:  # (of the same shape: the same broadcast of the one car size)
            self._on_change(L.GHOSTS, _GHOST_HALF_SIZES, tick, t_s,
                            np.ascontiguousarray(np.broadcast_to(self._half, shape)),
                            lambda v: rr.Boxes2D.from_fields(half_sizes=v))
        if self._ghosts_why:  # drawn again: the reason they were gone no longer holds
            self._ghosts_why = False
            self._time(tick, t_s)
            self.rec.log(L.GHOSTS_WHY.path, rr.Clear(recursive=False))
        # (the centres' columns written into the buffer: the same values as their column_stack's)
        self._buffered(L.GHOSTS, _CENTERS, shape[0]).add(tick, t_s, centers=XY(x, y))
        self._ghosts_shown = True
        if levels is not None:
            self._on_change(L.GHOSTS, _GHOST_LEVELS, tick, t_s, np.asarray(levels, dtype=np.uint16),
                            lambda v: rr.Boxes2D.from_fields(class_ids=v))

    def clear_ghosts(self, tick: int, t_s: float, why: str) -> None:
        """Remove the ghost boxes from this tick on (a non-recursive ``Clear`` on ``world/ghosts``) and say
        why: ``why`` at ``world/ghosts/why`` and as an event. Does nothing while no ghosts are shown, so it
        may be called every frame without a prediction."""
        if not self._ghosts_shown:
            return
        self._ghosts_shown = False
        self._time(tick, t_s)
        self.rec.log(L.GHOSTS.path, rr.Clear(recursive=False))
        self.rec.log(L.GHOSTS_WHY.path, rr.TextDocument(why))
        self._ghosts_why = True
        # The Clear removed the temporal sizes and class ids too: log them again with the next ghosts.
        self._last.pop(_GHOST_HALF_SIZES, None)
        self._last.pop(_GHOST_LEVELS, None)
        self.event(tick, t_s, f"ghosts cleared ({L.GHOSTS}): {why}")

    def boxes(self, tick: int, t_s: float, path: str, centers, half_sizes, labels=None, color=None) -> None:
        """Draw boxes at ``path`` in road coordinates (the ideal twin: ``world/ideal/cars``).

        ``centers``: an ``(n, 2)`` array, or :class:`sandbox.model.state.XY` of the x and the y column (written
        into the buffer as they are, no stacked copy); ``half_sizes``: one pair for every box or one a box.
        Sizes and colour are logged when they change, centres every call. Labels are stored once as an
        ``AnyValues`` component ``labels``, not on the boxes: rerun 0.41 draws Boxes2D labels mirrored
        under the y-flip (even with show_labels off when logged over time)."""
        if type(centers) is XY:
            c, shape = centers, (centers.x.shape[0], 2)
        else:
            c = np.asarray(centers, dtype=np.float64)
            shape = c.shape
        hs = np.asarray(half_sizes, dtype=np.float64)
        keys = self._box_keys.get(path)
        if keys is None:
            keys = self._box_keys[path] = (f"{path}#half_sizes", f"{path}#colour", L.Entity(str(path)))
        key = keys[0]
        kept = self._box_sizes.get(key)
        # (the sizes given and the centres' shape of the last sizes compared, that entry not logged or dropped since:
        # equal sizes of an equal shape broadcast to equal arrays, so the test of the broadcast below would pass;
        # (a == b).all() of equal shapes is np.array_equal's test, without its wrapper)
        if not (kept is not None and kept[0] is self._last.get(key) and kept[1] == shape
                and kept[2].shape == hs.shape and bool((kept[2] == hs).all())):
            self._on_change(path, key, tick, t_s, np.ascontiguousarray(np.broadcast_to(hs, shape)),
                            lambda v: rr.Boxes2D.from_fields(half_sizes=v, radii=[0.08]))
            self._box_sizes[key] = (self._last.get(key), shape, hs.copy())
        if color is not None:
            ck = keys[1]
            last = self._box_colours.get(ck)
            # (the very colour tuple of the last call, that entry not logged or dropped since: _on_change would
            # find the same uint8 values and log nothing)
            if not (type(color) is tuple and last is not None and last[0] is self._last.get(ck) and last[1] == color):
                self._on_change(path, ck, tick, t_s, np.asarray(color, dtype=np.uint8),
                                lambda v: rr.Boxes2D.from_fields(colors=[tuple(int(k) for k in v)]))
                self._box_colours[ck] = (self._last.get(ck), color if type(color) is tuple else None)
        self._buffered(keys[2], _CENTERS, shape[0]).add(tick, t_s, centers=c)
        if labels is not None and path not in self._box_labels:
            self._box_labels.add(path)
            self.rec.log(path, rr.AnyValues(labels=texts(labels)), static=True)

    def run_summary(self, summary: dict) -> None:
        """Store the run summary (``--summary`` JSON) in the recording, static (``run/summary``)."""
        text = json.dumps(summary, indent=2, default=_json_default, allow_nan=True)
        self.rec.log(L.SUMMARY.path, rr.TextDocument(f"```json\n{text}\n```", media_type="text/markdown"),
                     static=True)
        self.rec.log(L.SUMMARY.path, rr.AnyValues(**{L.SUMMARY_JSON: text}), static=True)

    def close(self) -> None:
        """Send buffered frames, mark the recording closed and write the file's footer (safe to call twice).

        Raises :class:`RecordingWriteError` when the file could not take everything (a full disk): the
        stream is closed all the same, and the file holds what reached it."""
        if self._closed:
            return
        self._closed = True
        failed = None
        try:
            self._send()
            self.rec.log(L.CLOSED.path, rr.AnyValues(**dict(zip(L.CLOSED_FIELDS, (
                [self._n_frames], [self._last_tick], [self._last_t_s])))), static=True)
            try:
                self.rec.flush(timeout_sec=60.0)
            except RuntimeError as exc:
                failed = _write_failure(self.path, exc, "to its end", self._live_url)
        finally:
            self.rec.disconnect()
            self._claim.release()
            # The stream dropped now, while the run's signal handler ignores a late Ctrl-C: left to the caller's
            # frame, rerun's finaliser could run once Python's own handler is back, and a KeyboardInterrupt
            # there prints an "Exception ignored" traceback (a burst of Ctrl-C at the end of a run).
            self.rec = None
        if failed is not None:
            raise failed


def _cone_outline(cone_deg: float, range_m: float, steps: int = 24) -> np.ndarray:
    """A cone about +y with full opening ``cone_deg`` as a closed outline from the apex."""
    half = math.radians(min(cone_deg, 180.0)) / 2
    a = np.linspace(math.pi / 2 - half, math.pi / 2 + half, steps)
    arc = np.column_stack((range_m * np.cos(a), range_m * np.sin(a)))
    return np.vstack(([0.0, 0.0], arc, [0.0, 0.0]))


def _description_markdown(name: str, description: str, props: dict[str, str]) -> str:
    lines = [f"# {name or props.get('scenario', 'laneless run')}", "", description.strip() or "(no description)", "",
             "## Provenance", "", "| key | value |", "| --- | --- |"]
    for k, v in props.items():
        v = v.replace("|", "\\|").replace("\n", " ")
        lines.append(f"| {k} | `{v}` |")
    return "\n".join(lines) + "\n"


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
