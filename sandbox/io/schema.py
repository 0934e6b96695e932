"""What a scenario file may say, written once: the validator reads it and ``laneless schema`` prints it.

Each part is a :class:`~sandbox.io.checker.Keys` description (key names in the order error
messages list them, types, bounds, enums, defaults). :mod:`sandbox.io.validation` reads a file
through these descriptions and adds what a JSON Schema cannot say (cross-field checks);
:func:`scenario_json_schema` turns them into a JSON Schema (draft 2020-12), kept in the repository
as ``scenarios/scenario.schema.json`` for editors (``# yaml-language-server: $schema=...``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from sandbox.io.checker import AnyOf, Choice, Const, Flag, Keys, ListOf, Num, Tagged, Text, Tuple
from sandbox.spec.scenario import (
    BOUNDARY_MODES,
    C_POLICIES,
    CONTACT_KINDS,
    DETECTOR_KINDS,
    EVENT_ACTIONS,
    EXPECT_BOUNDS,
    EXPECT_STATUSES,
    HEADWAYS,
    LEVEL_RULES,
    MAX_CARS,
    MAX_WALL_POINTS,
    OBSTACLE_SHAPES,
    RAMP_KINDS,
    RAMP_SIDES,
    RING_FIGURES,
    ROAD_SHAPES,
    SPLIT_MODES,
)

__all__ = ["SCENARIO", "scenario_json_schema", "schema_text"]

#: A name: letters, digits, '_', '-' and '.'.
NAME_PATTERN = r"^[A-Za-z0-9_.-]+$"
#: A fixed graph's non-car node: B<l>, BR<l> (boundary cars of level l), O<i> (obstacle i).
NODE_PATTERN = r"^(B|BR|O)([0-9]+)$"

_ANY_NUMBER = Num()

TIME = Keys({
    "dt_s": Num(gt=0, le=10, doc="Control period [s]."),
    "substeps": Num(default=1, ge=1, le=1000, integer=True, doc="Physics steps per control period."),
    "duration_s": Num(gt=0, le=1e7, doc="Simulated time [s]."),
    "record_every": Num(default=1, ge=1, integer=True, doc="Ticks between recorded frames."),
}, required=("dt_s", "duration_s"))

#: A wall line: [[y_m, x_m], ...], y strictly increasing.
WALL = ListOf(Tuple((_ANY_NUMBER, _ANY_NUMBER), 2), min_items=1, max_items=MAX_WALL_POINTS,
              doc="Wall line as [y_m, x_m] points, y increasing, x in [0, road.width_m].")

#: One on- or off-ramp beside the road (docs/ramps.md).
RAMP = Keys({
    "name": Text(pattern=NAME_PATTERN, doc="The ramp's name (demand[].entry, demand[].exit, summary ramps.<name>)."),
    "kind": Choice(RAMP_KINDS, doc="on: a lane beside the road whose cars merge where its separating wall ends; "
                                   "off: an opening in the road's wall through which the cars given it leave."),
    "side": Choice(RAMP_SIDES, "right", doc="The side of the road the ramp is on."),
    "width_m": Num(default=4.0, gt=0, le=100, doc="The ramp lane's width [m]."),
    "taper_m": Num(default=100.0, gt=0, le=1e5,
                   doc="on: length over which the lane's outer wall closes in to the road's wall line after the "
                       "merge point; off: the opening's length, over which the ramp's outer wall diverges [m]."),
    "from_y_m": Num(default=None, ge=0, le=1e7, doc="on: where the ramp lane starts and its cars enter [m]."),
    "merge_y_m": Num(default=None, ge=0, le=1e7,
                     doc="on: where the separating wall ends and the ramp's cars merge [m]."),
    "diverge_y_m": Num(default=None, ge=0, le=1e7, doc="off: where the opening in the road's wall starts [m]."),
    "announce_m": Num(default=200.0, ge=0, le=1e5,
                      doc="off: distance before diverge_y_m at which a car given this exit gets its lateral target "
                          "target_x_m (as a set_x_f event would set it) [m]."),
    "target_x_m": Num(default=None, ge=0, le=1e5,
                      doc="The lateral target inside the road on the ramp's side: on: of a merging car after the "
                          "merge point; off: of an exiting car from announce_m before the diverge [m] (absent: the "
                          "point half the ramp's width inside the road's wall line)."),
}, required=("name", "kind"))

ROAD = Keys({
    "width_m": Num(gt=0, le=1e5, doc="Walls at x = 0 and x = width_m; the road runs along +y [m]."),
    "length_m": Num(default=None, gt=0, le=1e7,
                    doc="An open road: cars enter at y = 0 (demand) and leave past the exit at y = length_m [m]; "
                        "absent: a closed platoon with no exit. On a ring (shape: ring): the ring's length, "
                        "y_m being the arc length in [0, length_m) [m]."),
    "shape": Choice(ROAD_SHAPES, "straight",
                    doc="straight: one corridor along +y; ring: a closed road of length_m, periodic in y, whose "
                        "seam contacts and sensing do not see (docs/rings.md)."),
    "boundary": Choice(BOUNDARY_MODES, "left", doc="Where the fictitious boundary cars are."),
    "left": WALL,
    "right": WALL,
    "ramps": ListOf(RAMP, doc="On- and off-ramps beside an open road (needs road.length_m; docs/ramps.md)."),
}, required=("width_m",))

#: ``class:`` of a car, a formation or ``car:`` (the default): a shipped class or one of ``vehicle_classes``.
CLASS_NAME = Text(default=None, pattern=NAME_PATTERN,
                  doc="A vehicle class: two_wheeler, car, auto_rickshaw, bus (shipped) or one of vehicle_classes.")

CAR = Keys({
    "length_m": Num(default=4.5, gt=0, le=100),
    "width_m": Num(default=1.8, gt=0, le=100),
    "mass_kg": Num(default=1200.0, gt=0, le=1e7),
    "class": CLASS_NAME,
})


@dataclass(frozen=True)
class NamedMap:
    """A mapping of free names (``NAME_PATTERN``) to one kind of value; read by its own validator."""

    value: object
    min_keys: int = 0
    doc: str = ""

    def json(self) -> dict:
        s: dict = {"type": "object", "patternProperties": {NAME_PATTERN: self.value.json()},
                   "additionalProperties": False}
        if self.min_keys:
            s["minProperties"] = self.min_keys
        return {"description": self.doc, **s} if self.doc else s


_LIMIT = "absent: no limit"
VEHICLE_CLASS = Keys({
    "length_m": Num(gt=0, le=100, doc="Body size along the road [m]."),
    "width_m": Num(gt=0, le=100, doc="Body size across the road [m]."),
    "mass_kg": Num(gt=0, le=1e7, doc="Body mass [kg]."),
    "max_accel_mps2": Num(default=None, gt=0, le=1e3, doc=f"Largest command along +y [m/s^2] ({_LIMIT})."),
    "max_brake_mps2": Num(default=None, gt=0, le=1e3, doc=f"Largest deceleration along -y [m/s^2] ({_LIMIT})."),
    "max_lateral_accel_mps2": Num(default=None, gt=0, le=1e3,
                                  doc=f"Largest |command| across the road [m/s^2] ({_LIMIT})."),
}, required=("length_m", "width_m", "mass_kg"))
VEHICLE_CLASSES = NamedMap(VEHICLE_CLASS, min_keys=1,
                           doc="Vehicle classes by name (added to, or replacing, the shipped two_wheeler, car, "
                               "auto_rickshaw and bus).")
#: ``formation.mix``: class name -> share (shares are normalised to sum to 1).
MIX = NamedMap(Num(gt=0, le=1e6), min_keys=1,
               doc="Classes dealt to the formation's cars in these shares (normalised), placed by a generator "
                   "derived from the seed.")

LEADER = Keys({
    "speed_mps": Num(default=1.0, ge=0, le=100, doc="v0, the fictitious leader's speed [m/s]."),
    "y_m": Num(default=None, ge=-1e7, le=1e7, doc="Initial leader position [m] (default: g_y/W ahead of level 1)."),
})


def _cone(deg: float, range_m: float) -> Keys:
    return Keys({
        "cone_deg": Num(default=deg, gt=0, le=180, doc="Full opening angle, centred on +y [deg]."),
        "range_m": Num(default=range_m, gt=0, le=1e4),
    })


#: ``sensing.obstacle_weight`` when it is a number.
OBSTACLE_WEIGHT = Num(gt=0, le=1, doc="Share of W a car puts on the obstacles it senses.")
SENSING = Keys({
    "y": _cone(120.0, 90.0),
    "x": _cone(180.0, 45.0),
    "level_tol_m": Num(default=1.0, ge=0, le=100, doc="|dy| under which two cars are level [m]."),
    "obstacle_weight": AnyOf((Choice(("equal",), "equal"), OBSTACLE_WEIGHT)),
    "level_rule": Choice(LEVEL_RULES, "longest",
                         doc="How levels (A4) are counted: the longest chain of cars ahead from the leader, "
                             "or hops from the leader (shortest chain, as the paper's A4)."),
    "delay_s": Num(default=0.0, ge=0, le=1e3,
                   doc="Neighbour-only (sensing) delay: the neighbours' measured positions and speeds are this old, "
                       "the car's own state is current; a whole multiple of time.dt_s [s]."),
    "noise": Keys({
        "position_m": Num(default=0.0, ge=0, le=1e3, doc="Std of a measured neighbour's position [m]."),
        "speed_mps": Num(default=0.0, ge=0, le=1e3, doc="Std of a measured neighbour's speed [m/s]."),
    }, doc="Sensor noise: seeded Gaussian white noise on what a car measures of each in-neighbour (cars, "
           "leader, boundary cars, obstacles), drawn every tick, independently per edge and per axis; "
           "consensus laws only."),
    "dropout": Num(default=0.0, ge=0, lt=1,
                   doc="Probability that a car misses a sensed in-neighbour on a tick (seeded, per edge); its "
                       "weight is re-split over the kept ones so the in-weight stays W; a car that misses all "
                       "keeps them that tick; consensus laws only."),
})

@dataclass(frozen=True)
class NumberMap:
    """A mapping of free names to finite numbers (a law's parameters); read by its own validator."""

    doc: str = ""

    def json(self) -> dict:
        s = {"type": "object", "patternProperties": {r"^[A-Za-z_][A-Za-z0-9_]*$": {"type": "number"}},
             "additionalProperties": False}
        return {"description": self.doc, **s} if self.doc else s


AXIS_LAW = Keys({
    "b": Num(gt=0, le=1e4),
    "k": Num(gt=0, le=1e4),
    "g_m": Num(ge=0, le=1e5),
    "model": Text(default="consensus", doc="The law: consensus (the paper's eq. (2)/(4)), idm (laws.y only), "
                  "package.module:function (code: a run imports it only with --trust-code; reading the file never "
                  "does), or a name an installed package registers in the entry-point group laneless.laws."),
    "params": NumberMap(doc="Parameters of a non-consensus law (idm: v0, T, s0, a, b, delta)."),
}, required=("b", "k", "g_m"))

LAWS = Keys({
    "W": Num(default=1.0, gt=0, le=1e3, doc="Total in-weight of every car."),
    "y": AXIS_LAW,
    "x": AXIS_LAW,
    "split": Choice(SPLIT_MODES, "equal", doc="How a car spreads W over its in-neighbours."),
    "c_policy": Choice(C_POLICIES, "recompute", doc="What C does at a graph switch."),
    "reaction_delay_s": Num(default=0.0, ge=0, le=1e3,
                            doc="Reaction delay: a car acts on the state, its own included, as it was this long "
                                "ago; a whole multiple of time.dt_s [s]."),
}, required=("y", "x"))

_ROW = ListOf(_ANY_NUMBER, min_items=1)
FORMATION = Keys({
    "levels": Num(ge=1, integer=True),
    "per_level": Num(ge=1, integer=True),
    "x_f": AnyOf((_ROW, ListOf(_ROW, min_items=1)),
                 doc="Lateral formation vector: per_level numbers, or one such row per level."),
    "jitter_m": Num(default=0.0, ge=0, le=1e3),
    "jitter_mps": Num(default=0.0, ge=0, le=1e3),
    "class": CLASS_NAME,
    "mix": MIX,
}, required=("levels", "per_level"), extra={"not": {"required": ["class", "mix"]}})

CAR_INIT = Keys({
    "id": Num(ge=1, lt=10**9, integer=True),
    "x_m": Num(),
    "y_m": Num(ge=-1e7, le=1e7),
    "vx_mps": Num(default=0.0, ge=-1e3, le=1e3),
    "vy_mps": Num(default=0.0, ge=-1e3, le=1e3),
    "x_f": Num(default=0.0, ge=-1e5, le=1e5),
    "ignores_law": Flag(False, doc="The car applies no control force."),
    "class": CLASS_NAME,
}, required=("id", "x_m", "y_m"))
CARS = ListOf(CAR_INIT, min_items=1, max_items=MAX_CARS)

# open roads: demand and detectors ---------------------------------------------

DEMAND_SOURCE = Keys({
    "rate_veh_per_h": Num(ge=0, le=1e6, doc="Mean arrival rate [veh/h] (above what the road takes: the queue "
                                           "grows and is reported)."),
    "from_s": Num(default=0.0, ge=0, le=1e7, doc="Arrivals after this time [s]."),
    "until_s": Num(default=None, ge=0, le=1e7, doc="No arrivals after this time [s] (absent: the run's end)."),
    "headway": Choice(HEADWAYS, "poisson", doc="Headway law, mean 3600 / rate_veh_per_h s: exponential "
                                               "(Poisson arrivals), U(0, 2h) or exactly h."),
    "speed_mps": Num(default=None, ge=0, le=100, doc="Entry speed along the road [m/s] (absent: leader.speed_mps)."),
    "x_m": ListOf(Num(ge=0, le=1e5), min_items=1,
                  doc="Lateral slots (car centres) tried in turn [m]; absent: uniform over the road's width."),
    "class": CLASS_NAME,
    "mix": MIX,
    "entry": Text(default=None, pattern=NAME_PATTERN,
                  doc="The on-ramp (road.ramps[].name) its cars enter on, at its from_y_m (absent: the road's start)."),
    "exit": Text(default=None, pattern=NAME_PATTERN,
                 doc="The off-ramp (road.ramps[].name) a share of its cars leave by (absent: the road's end)."),
    "exit_share": Num(default=0.0, ge=0, le=1, doc="The share of its cars given exit, drawn per car from the "
                                                   "source's own seeded stream."),
}, required=("rate_veh_per_h",), extra={"not": {"required": ["class", "mix"]}})
DEMAND = ListOf(DEMAND_SOURCE, doc="Sources of traffic entering at the road's start (y = 0); needs road.length_m.")

DETECTOR = Keys({
    "name": Text(pattern=NAME_PATTERN, doc="The detector's name (summary detectors.<name>, expect.detectors.<name>)."),
    "kind": Choice(DETECTOR_KINDS, "loop", doc="loop: a line across the road at y_m (count, flow, time-mean "
                                               "speed, occupancy); section: from_y_m to to_y_m (Edie's flow, "
                                               "density, space-mean speed)."),
    "y_m": Num(default=None, ge=0, le=1e7, doc="A loop's position along the road [m]."),
    "from_y_m": Num(default=None, ge=0, le=1e7, doc="A section's start [m]."),
    "to_y_m": Num(default=None, ge=0, le=1e7, doc="A section's end [m]."),
    "interval_s": Num(default=60.0, gt=0, le=1e7, doc="Aggregation interval [s]."),
}, required=("name",))
DETECTORS = ListOf(DETECTOR, doc="Loops and sections measuring the traffic (summary detectors.<name>).")

# expect ------------------------------------------------------------------

#: A count's bounds in ``{min: a, max: b}``.
COUNT_RANGE = Keys({
    "min": Num(default=None, ge=0, lt=2**63, integer=True),
    "max": Num(default=None, ge=0, lt=2**63, integer=True),
}, min_keys=1)
COUNT = AnyOf((Num(ge=0, lt=2**63, integer=True), COUNT_RANGE),
              doc="A whole number (exactly that many) or {min, max} (inclusive, either optional).")
COLLISIONS = AnyOf((COUNT, Keys({kind: COUNT for kind in CONTACT_KINDS}, min_keys=1)),
                   doc="Contacts begun: a count of all of them, or one per kind.")
#: ``expect.cars_without_head``: the open road's entry assumption (summary ``analysis.entry.without_path_to_head``).
CARS_WITHOUT_HEAD = AnyOf((Num(ge=0, lt=2**63, integer=True), COUNT_RANGE),
                          doc="Cars that entered an open road with no path to a head (no head's virtual leader "
                              "reaches them in the Y graph of their first tick; the summary's "
                              "analysis.entry.without_path_to_head): a whole number or {min, max}.")
#: Numeric expectations, by key.
EXPECT_NUMBERS = {key: Num(ge=-1e9 if side == "lower" else 0, le=1e9, default=None, doc=what)
                  for key, (side, what) in EXPECT_BOUNDS.items()}


#: ``expect.detectors.<name>``: bounds on a detector's whole-run figures (the summary's ``detectors.<name>``).
EXPECT_DETECTOR = Keys({
    "min_flow_veh_per_h": Num(default=None, ge=0, le=1e7, doc="Lowest flow over the run [veh/h]."),
    "max_flow_veh_per_h": Num(default=None, ge=0, le=1e7, doc="Highest flow over the run [veh/h]."),
    "min_mean_speed_mps": Num(default=None, ge=0, le=1e3, doc="Lowest mean speed over the run [m/s]."),
}, min_keys=1)
EXPECT_DETECTORS = NamedMap(EXPECT_DETECTOR, min_keys=1, doc="Bounds on the detectors' figures, by detector name.")


#: ``expect.ring``: bounds on a ring's figures (the summary's ``ring``), each ``{min, max}`` (either optional).
EXPECT_RING = Keys({fig: Keys({"min": Num(default=None, ge=-1e9, le=1e9, doc="Lower bound."),
                               "max": Num(default=None, ge=-1e9, le=1e9, doc="Upper bound.")},
                              min_keys=1, doc=what)
                    for fig, what in RING_FIGURES.items()}, min_keys=1,
                   doc="Bounds on a ring's figures (road.shape: ring; docs/rings.md).")


def _expect(quick: bool) -> Keys:
    last = ({"duration_s": Num(gt=0, le=1e7, doc="The quick run's duration [s].")} if quick
            else {"quick": EXPECT_QUICK})
    return Keys({
        "status": Choice(EXPECT_STATUSES, "completed"),
        "collisions": COLLISIONS,
        "cars_off_road": COUNT,
        "cars_without_head": CARS_WITHOUT_HEAD,
        **EXPECT_NUMBERS,
        "detectors": EXPECT_DETECTORS,
        "ring": EXPECT_RING,
        **last,
    })


EXPECT_QUICK = _expect(quick=True)
EXPECT = _expect(quick=False)

# obstacles and events ------------------------------------------------------

_OBSTACLE_FIELDS = {
    "name": Text(pattern=NAME_PATTERN, default=None),
    "x_m": Num(ge=-1e5, le=1e5),
    "y_m": Num(ge=-1e7, le=1e7),
    "shape": Choice(OBSTACLE_SHAPES, "circle"),
    "radius_m": Num(default=1.0, gt=0, le=1e3, doc="Circle radius [m] (shape: circle)."),
    "width_m": Num(default=2.0, gt=0, le=1e3, doc="Box size across the road [m] (shape: box)."),
    "length_m": Num(default=2.0, gt=0, le=1e4, doc="Box size along the road [m] (shape: box)."),
}
#: A circle takes radius_m, a box width_m and length_m.
_SHAPE_KEYS = {"if": {"properties": {"shape": {"const": "box"}}, "required": ["shape"]},
               "then": {"properties": {"radius_m": False}},
               "else": {"properties": {"width_m": False, "length_m": False}}}
OBSTACLE = Keys(_OBSTACLE_FIELDS, required=("x_m", "y_m"), extra=_SHAPE_KEYS)
OBSTACLES = ListOf(OBSTACLE)

EVENT_AT_S = Num(ge=0, le=1e7, doc="When the event applies [s].")
_CAR_IDS = ListOf(Num(integer=True), min_items=1, unique=True, doc="Car ids (default: the whole formation).")
_LEVEL = Num(ge=1, integer=True, default=None, doc="A formation level: its cars, in ascending id order.")
_NOT_BOTH = {"not": {"required": ["cars", "level"]}}
LANE_TARGET = Keys({
    "x_m": Num(default=None, ge=0, le=1e5),
    "level": Num(default=None, ge=1, le=MAX_CARS, integer=True),
    "x_f": Num(default=None, ge=-1e5, le=1e5),
}, required=("x_m",))


def _event(action: str, fields: dict, also_required: tuple[str, ...] = (), extra: dict | None = None) -> Keys:
    return Keys({"at_s": EVENT_AT_S, "action": Const(action), **fields}, required=("at_s",),
                also_required=also_required, extra=extra or {})


_SET_G = {"cars": _CAR_IDS, "level": _LEVEL, "g_m": Num(ge=0, le=1e5, doc="The new spacing constant [m].")}
EVENT = Tagged("action", {
    "set_x_f": _event("set_x_f", {"cars": _CAR_IDS, "level": _LEVEL, "x_f": ListOf(_ANY_NUMBER, min_items=1)},
                      also_required=("x_f",),
                      extra={**_NOT_BOTH, "anyOf": [{"required": ["cars"]}, {"required": ["level"]}]}),
    "set_g_y": _event("set_g_y", _SET_G, extra=_NOT_BOTH),
    "set_g_x": _event("set_g_x", _SET_G, extra=_NOT_BOTH),
    "set_leader_speed": _event("set_leader_speed", {
        "speed_mps": Num(ge=0, le=100, doc="The new v0 [m/s]."),
        "ramp_s": Num(default=0.0, ge=0, le=1e7, doc="Time over which v0 changes linearly [s]."),
    }),
    "lane_change": _event("lane_change", {
        "car": Num(ge=1, lt=10**9, integer=True),
        "to": LANE_TARGET,
        "duration_s": Num(gt=0, le=1e7, doc="How long the manoeuvre takes [s]."),
    }, also_required=("to",)),
    "add_obstacle": _event("add_obstacle", _OBSTACLE_FIELDS, extra=_SHAPE_KEYS),
    "remove_obstacle": _event("remove_obstacle", {"name": Text()}),
})
assert tuple(EVENT.variants) == EVENT_ACTIONS
EVENTS = ListOf(EVENT)

# graphs and impulses --------------------------------------------------------

#: Largest weight of a fixed graph's edge: bounds every Laplacian entry, so its sums and
#: eigenvalues stay finite (the per-tick map refuses far smaller weights at any usual dt).
MAX_EDGE_WEIGHT = 1e9

EDGE = Tuple((AnyOf((Num(ge=0, integer=True), Text(pattern=NODE_PATTERN))), Num(ge=1, integer=True),
              Num(gt=0, le=MAX_EDGE_WEIGHT)), 2, doc="[source, target car, weight (default 1)].")
FIXED_GRAPH = Keys({
    "edges": ListOf(EDGE, min_items=1),
    "normalize": Flag(False, doc="Rescale each car's in-weights to sum to laws.W."),
}, required=("edges",))
GRAPHS = Keys({"y": FIXED_GRAPH, "x": FIXED_GRAPH})

ROTATE_Y = Keys({
    "angle_deg": Num(ge=-360, le=360),
    "every_s": Num(gt=0, le=1e7),
    "from_s": Num(default=0.0, ge=0, le=1e7),
    "until_s": Num(default=None, ge=0, le=1e7, doc="Default: time.duration_s."),
}, required=("angle_deg", "every_s"))
IMPULSES = Keys({"rotate_y": ROTATE_Y}, required=("rotate_y",))

# the file --------------------------------------------------------------------

SCENARIO = Keys({
    "name": Text(pattern=NAME_PATTERN),
    "description": Text(default="", nonempty=False),
    "seed": Num(default=0, ge=0, lt=2**63, integer=True),
    "time": TIME,
    "road": ROAD,
    "car": CAR,
    "vehicle_classes": VEHICLE_CLASSES,
    "leader": LEADER,
    "sensing": SENSING,
    "laws": LAWS,
    "formation": FORMATION,
    "cars": CARS,
    "expect": EXPECT,
    "events": EVENTS,
    "obstacles": OBSTACLES,
    "demand": DEMAND,
    "detectors": DETECTORS,
    "graphs": GRAPHS,
    "impulses": IMPULSES,
}, required=("name", "time", "road", "laws"),
    extra={"not": {"required": ["formation", "cars"]},
           "anyOf": [{"required": ["formation"]}, {"required": ["cars"]}, {"required": ["demand"]}]})


def scenario_json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a scenario file."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "laneless scenario",
        "description": "A scenario file of the laneless traffic sandbox (laneless validate checks "
                       "what a schema cannot: cross-field rules such as cars on the road).",
        **SCENARIO.json(),
    }


def schema_text() -> str:
    """The schema as the repository keeps it (``scenarios/scenario.schema.json``)."""
    return json.dumps(scenario_json_schema(), indent=2) + "\n"
