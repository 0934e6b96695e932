"""The rerun entity layout of a laneless recording, as code: the recorder
(:mod:`sandbox.io.recording`), the blueprint (:mod:`sandbox.io.blueprint`) and
the reader (:mod:`sandbox.io.readback`) all name entities and columns through
this module, so no path is spelled twice. No rerun import: names only.

The layout is a contract that tests, ``laneless inspect`` / ``figures`` /
``snapshot`` and users rely on (:data:`LAYOUT_VERSION` is stored in
``scenario/properties``):

* timelines ``tick`` (sequence) and ``sim_time`` (duration, seconds), and
  ``event`` (one index per event, see ``events``); no wall-clock timeline;
* ``world``: a transform that flips y, so travel reads up the screen in
  rerun's 2D view (whose y points down), and translates along the road with
  the leader, so the formation stays in view. It is logged every frame as a
  whole (scale [1, -1, 1] and translation [0, leader_y, 0]): rerun resolves a
  Transform3D as one unit, so a static flip beside a temporal translation would
  be dropped. Logged values stay in road coordinates (x lateral from the left
  wall, y along the road);
* ``world`` also holds the annotation context: class id = level (hops from the
  leader), one colour per level, class 0 = no path to the leader;
* ``world/road``: the walls, static;
* ``world/cars``: ``Boxes2D``, one instance per car in ascending id order:
  labels the car ids and half sizes (static), centres every frame, class ids
  the levels (logged when they change). The same entity carries the exact
  float64 state for read-back: ``x_m``, ``y_m``, ``vx_mps``, ``vy_mps`` every
  frame, ``id`` (static) and the theory targets ``x_f``, ``g_y_m``, ``g_x_m``,
  ``left_x_m`` (logged when they change). ``world/cars/ids`` draws the id
  labels as points (up to 64 cars): rerun 0.41 misplaces Boxes2D labels under
  a flipped transform, so the boxes' own labels are hidden;
* ``world/leader``: the fictitious leader (drawn above the formation's mean x),
  with ``y_m`` and ``vy_mps``; ``world/boundary``: the boundary cars that
  influence someone (labels ``B<l>`` / ``BR<l>``);
* ``world/graph/y`` and ``world/graph/x``: influence edges as arrows from
  influencer to influenced, one layer each (hide them separately in the
  blueprint panel). The edge list (``edge_src_node``, ``edge_tgt_id``,
  ``edge_w``) is logged only when the edge set changes. The arrows live in the
  leader's frame (``world/graph`` is translated with the leader every frame),
  so they move with the formation for free and are redrawn only when the edge
  set changes or some arrow end has moved more than the recorder's
  ``arrow_tolerance_m`` relative to the leader;
* ``world/cones/y`` and ``world/cones/x``: the viewing cones of one selected car
  (``world/cones`` holds its ``car_id``), outlines in road coordinates every
  frame (a translated frame for them made rerun 0.41 draw every car label a
  second time, mirrored about that car);
* ``world/obstacles``: the obstacles on the road, as points of their size with
  their names as labels, logged when they change;
* ``world/ghosts``: the predicted equilibrium positions as boxes (class ids the
  levels), logged by the theory monitor each recorded frame. When there is no
  current prediction the monitor clears them: a non-recursive ``Clear`` on
  ``world/ghosts`` at that tick (read back, the boxes' ``centers`` are an empty
  list from that tick on), the reason as a ``TextDocument`` at
  ``world/ghosts/why`` (cleared in turn when ghosts are drawn again) and as an
  event;
* ``world/ideal/...``: the ideal linear twin, if someone logs it (boxes with an
  ``AnyValues`` ``labels``; shown in the road view too);
* ``metrics/<name>``: spacing errors as time series (:data:`METRICS`), and
  ``metrics/log10/<name>`` their base-10 logarithms; ``metrics/stability/...``
  stability metrics (logged by the theory monitors); ``metrics/ttc`` the near
  misses (:data:`TTC_FIELDS`, ``AnyValues``, one value per car in ascending id
  order on the recorded ticks: each car's smallest time-to-collision and largest
  deceleration-to-avoid over its nearby pairs, inf / 0 without a conflict), with
  the tick's extremes as the series ``metrics/ttc/min_s`` and
  ``metrics/ttc/max_drac_mps2`` (docs/near-misses.md); any other
  ``metrics/...`` series shows in the "All metrics" view;
* ``speeds/leader_mps``, ``speeds/vy_mps`` (one series per car up to the
  recorder's ``per_car_series_max`` cars, else min / mean / max),
  ``speeds/max_abs_vx_mps``;
* ``events``: contacts and other events as a text log (``TextLog``); each event
  also gets its own index on the ``event`` timeline, so several events of one
  tick all read back;
* ``scenario/description`` (markdown: description and provenance),
  ``scenario/file`` (the file's text), ``scenario/properties`` (``AnyValues``
  of strings: scenario, source, seed, overrides, versions, command line,
  recording id, W, ...), all static; the same properties as the recording
  property ``laneless``; ``run/summary`` (the run summary as JSON, static, when
  the CLI gives it) and ``run/closed`` (static, written by the recorder's
  ``close``: its absence means the run was cut short).

Read back, rerun names a column ``/<path>:<Archetype>:<component>`` for an
archetype's component and ``/<path>:<name>`` for an ``AnyValues`` field:
:meth:`Entity.column` builds both.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BOUNDARY", "CARS", "CAR_CLASS", "CAR_ID", "CAR_IDS", "CAR_STATE", "CAR_TARGETS", "CLOSED", "CLOSED_FIELDS",
    "CONES",
    "CONE_CAR_ID", "DESCRIPTION", "EDGE_FIELDS", "EVENT", "EVENTS", "GHOSTS", "GHOSTS_WHY", "GRAPH", "LAYOUT_VERSION",
    "LEADER", "LEADER_STATE", "METRICS", "METRICS_ROOT", "LOG10_ROOT", "OBSTACLES", "PROPERTIES", "PROPERTY_NAME",
    "ROAD", "RUN", "SCENARIO", "SCENARIO_FILE", "SIM_TIME", "SPEEDS", "SPEED_LEADER", "SPEED_MAX_ABS_VX", "SPEED_VY",
    "STABILITY", "SUMMARY", "SUMMARY_JSON", "TICK", "TTC", "TTC_FIELDS", "TURNED", "WORLD", "Entity", "cone", "graph",
    "log10_metric", "metric",
]

#: Version of the entity layout (stored in ``scenario/properties``).
LAYOUT_VERSION = "1"

#: Timelines.
TICK = "tick"
SIM_TIME = "sim_time"
EVENT = "event"

#: Metric entity name (``metrics/<name>``) -> TheoryErrors field.
METRICS = {
    "level_gap_error_m": "max_level_gap_error_m",
    "lateral_error_m": "max_lateral_error_m",
    "speed_error_mps": "max_speed_error_mps",
    "same_level_spread_m": "max_same_level_spread_m",
}


@dataclass(frozen=True)
class Entity:
    """One entity path of the layout (without the leading slash, as logged)."""

    path: str

    def __str__(self) -> str:
        return self.path

    @property
    def query(self) -> str:
        """The path as the reader and the blueprint name it: ``/world/cars``."""
        return f"/{self.path}"

    @property
    def subtree(self) -> str:
        """The entity and everything under it, for a reader's ``contents``: ``/world/**``."""
        return f"/{self.path}/**"

    def child(self, name: str) -> Entity:
        return Entity(f"{self.path}/{name}")

    def column(self, component: str, archetype: str | None = None) -> str:
        """The read-back column of a component: ``/world/cars:x_m`` for an ``AnyValues`` field,
        ``/world/cars:Boxes2D:centers`` for an archetype's component."""
        return f"/{self.path}:{archetype}:{component}" if archetype else f"/{self.path}:{component}"


WORLD = Entity("world")
ROAD = WORLD.child("road")
CARS = WORLD.child("cars")
CAR_IDS = CARS.child("ids")
#: Cars turned to their heading (roads with ramps, docs/ramps.md): each car's outline as a closed line strip
#: (rerun 0.41's Boxes2D cannot rotate; the boxes stay axis-aligned beneath).
TURNED = WORLD.child("turned")
LEADER = WORLD.child("leader")
BOUNDARY = WORLD.child("boundary")
GRAPH = WORLD.child("graph")
CONES = WORLD.child("cones")
OBSTACLES = WORLD.child("obstacles")
GHOSTS = WORLD.child("ghosts")
GHOSTS_WHY = GHOSTS.child("why")
METRICS_ROOT = Entity("metrics")
LOG10_ROOT = METRICS_ROOT.child("log10")
STABILITY = METRICS_ROOT.child("stability")
TTC = METRICS_ROOT.child("ttc")
SPEEDS = Entity("speeds")
SPEED_LEADER = SPEEDS.child("leader_mps")
SPEED_VY = SPEEDS.child("vy_mps")
SPEED_MAX_ABS_VX = SPEEDS.child("max_abs_vx_mps")
EVENTS = Entity("events")
SCENARIO = Entity("scenario")
DESCRIPTION = SCENARIO.child("description")
SCENARIO_FILE = SCENARIO.child("file")
PROPERTIES = SCENARIO.child("properties")
RUN = Entity("run")
SUMMARY = RUN.child("summary")
CLOSED = RUN.child("closed")

#: ``AnyValues`` fields of ``world/cars``: the state every frame, the id (static), the theory targets.
CAR_STATE = ("x_m", "y_m", "vx_mps", "vy_mps")
CAR_ID = "id"
#: ``AnyValues`` field of ``world/cars`` on an open road: each car's vehicle class name, logged with the ids
#: when the frame carries them (``Frame.classes``), read back per car-frame by ``sandbox.io.readback``.
CAR_CLASS = "class"
CAR_TARGETS = ("x_f", "g_y_m", "g_x_m", "left_x_m")
#: ``AnyValues`` fields of ``metrics/ttc``: per car, the smallest TTC [s] and the largest DRAC [m/s^2] of its pairs.
TTC_FIELDS = ("ttc_s", "drac_mps2")
#: ``AnyValues`` fields of ``world/leader``.
LEADER_STATE = ("y_m", "vy_mps")
#: ``AnyValues`` fields of ``world/graph/<axis>``, logged when the edge set changes.
EDGE_FIELDS = ("edge_src_node", "edge_tgt_id", "edge_w")
#: ``AnyValues`` field of ``world/cones``: the car whose cones are drawn.
CONE_CAR_ID = "car_id"
#: ``AnyValues`` fields of ``run/closed``.
CLOSED_FIELDS = ("frames", "last_tick", "last_t_s")
#: ``AnyValues`` field of ``run/summary`` (beside its markdown ``TextDocument``).
SUMMARY_JSON = "json"
#: The recording property that repeats ``scenario/properties``.
PROPERTY_NAME = "laneless"


def graph(axis: str) -> Entity:
    """``world/graph/y`` or ``world/graph/x``."""
    assert axis in ("y", "x"), axis
    return GRAPH.child(axis)


def cone(axis: str) -> Entity:
    """``world/cones/y`` or ``world/cones/x``."""
    assert axis in ("y", "x"), axis
    return CONES.child(axis)


def metric(name: str) -> Entity:
    """``metrics/<name>``."""
    return METRICS_ROOT.child(name)


def log10_metric(name: str) -> Entity:
    """``metrics/log10/<name>``."""
    return LOG10_ROOT.child(name)
