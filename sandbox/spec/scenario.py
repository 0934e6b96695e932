"""The scenario as typed, frozen records: what a run is made of, with no YAML in sight.

Every layer may import this module; :mod:`sandbox.io.scenario` builds these
records from a file, and each component receives only its own part.

A record's fields are the keys of its section, by the same name (``class`` is
``vehicle_class``): each key's type, default, bounds and doc are written once, in
its description (:mod:`sandbox.io.schema`, what ``laneless schema`` prints), and
tests/io/test_key_descriptions.py fails when a field's name, type or default differs
from it. A field docstring here says only what the record adds (a representation,
a paper reference). Records are keyword-only: build them by keyword.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import ClassVar

from sandbox.spec.vehicles import VehicleClass

#: Largest number of cars a scenario may declare (validation enforces it).
MAX_CARS = 100_000
#: Most points of one wall line (``road.left`` / ``road.right``).
MAX_WALL_POINTS = 200_000
#: Longest road a run may need [m]: the walls are built along the leader's whole
#: travel (v0 x duration), about 5 s of set-up per 10^6 m.
MAX_ROAD_M = 1e6
BOUNDARY_MODES = ("left", "both", "none")
#: ``road.shape``: one straight corridor, or a closed ring (docs/rings.md).
ROAD_SHAPES = ("straight", "ring")
SPLIT_MODES = ("equal", "inverse_distance")
#: How levels (A4) are counted: the longest chain of cars ahead, or hops from the leader (the paper's A4).
LEVEL_RULES = ("longest", "hops")


class ScenarioError(ValueError):
    """A scenario that cannot be run; ``problems`` holds one message per fault."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


# --------------------------------------------------------------------------
# Typed, frozen scenario objects
# --------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class TimeSpec:
    """``time:`` (:data:`sandbox.io.schema.TIME`); the final tick is always recorded, whatever ``record_every``."""

    dt_s: float
    substeps: int
    duration_s: float
    record_every: int

    @property
    def ticks(self) -> int:
        return int(round(self.duration_s / self.dt_s))


@dataclass(frozen=True, kw_only=True)
class RoadSpec:
    """``road:`` (:data:`sandbox.io.schema.ROAD`); ``boundary`` places the boundary cars of B2."""

    width_m: float
    length_m: float | None = None
    boundary: str
    left: tuple[tuple[float, float], ...] = ()
    """Left wall line as (y_m, x_m) points, constant beyond its ends (empty: x = 0)."""
    right: tuple[tuple[float, float], ...] = ()
    """Right wall line as (y_m, x_m) points (empty: x = width_m)."""
    shape: str = "straight"
    ring_length_m: float | None = None
    """A ring's length (its ``road.length_m``) [m]; None on a straight road. ``length_m`` (an open road's
    exit) is None on a ring, so nothing that reads it takes a ring for an open road."""
    ramps: tuple[RampSpec, ...] = ()
    """On- and off-ramps beside the road (``road.ramps``, docs/ramps.md)."""

    @property
    def is_ring(self) -> bool:
        return self.ring_length_m is not None


#: ``road.ramps[].kind`` and ``.side``.
RAMP_KINDS = ("on", "off")
RAMP_SIDES = ("left", "right")


@dataclass(frozen=True, kw_only=True)
class RampSpec:
    """One ``road.ramps`` entry (:data:`sandbox.io.schema.RAMP`): a side road beside the main road.

    ``on``: a lane from ``from_y_m`` beside the road behind a separating wall that ends at ``merge_y_m``,
    where the lane's outer wall closes in over ``taper_m``. ``off``: an opening in the road's wall from
    ``diverge_y_m`` over ``taper_m``; cars given this exit steer to ``target_x_m`` from
    ``announce_m`` before it and leave through the opening."""

    name: str
    kind: str
    side: str = "right"
    width_m: float = 4.0
    taper_m: float = 100.0
    from_y_m: float | None = None
    merge_y_m: float | None = None
    diverge_y_m: float | None = None
    announce_m: float = 200.0
    target_x_m: float | None = None


@dataclass(frozen=True, kw_only=True)
class CarSpec:
    """``car:`` (:data:`sandbox.io.schema.CAR`): the body of a car that names no class of its own;
    ``vehicle_class`` None: this size and mass, no limits."""

    length_m: float
    width_m: float
    mass_kg: float
    vehicle_class: str | None = None


@dataclass(frozen=True, kw_only=True)
class LeaderSpec:
    """``leader:`` (:data:`sandbox.io.schema.LEADER`): the fictitious leader of A2."""

    speed_mps: float
    y_m: float | None


@dataclass(frozen=True, kw_only=True)
class ConeSpec:
    """``sensing.y`` / ``sensing.x``: a viewing cone (A1, B1)."""

    cone_deg: float
    range_m: float


@dataclass(frozen=True, kw_only=True)
class NoiseSpec:
    """Sensor noise (``sensing.noise``): Gaussian white noise on what a car measures of each
    in-neighbour, drawn every tick, independently per edge and per axis (sandbox.model.measurement)."""

    position_m: float = 0.0
    speed_mps: float = 0.0

    @property
    def on(self) -> bool:
        return self.position_m > 0 or self.speed_mps > 0


@dataclass(frozen=True, kw_only=True)
class SensingSpec:
    """``sensing:`` (:data:`sandbox.io.schema.SENSING`); the delay is a whole number of ticks, and
    dropout is measurement loss, not a graph switch."""

    y: ConeSpec
    x: ConeSpec
    level_tol_m: float
    obstacle_weight: float | None = None
    """Share of W a car puts on the obstacles it senses (None: 'equal', one neighbour each)."""
    level_rule: str = "longest"
    delay_s: float = 0.0
    noise: NoiseSpec = NoiseSpec()
    """Sensor noise on every measured in-neighbour (consensus laws only)."""
    dropout: float = 0.0


@dataclass(frozen=True, kw_only=True)
class AxisLaw:
    """``laws.y`` / ``laws.x`` (:data:`sandbox.io.schema.AXIS_LAW`); ``model`` is resolved by sandbox.run.laws."""

    b: float
    k: float
    g_m: float
    model: str = "consensus"
    params: tuple[tuple[str, float], ...] = ()
    """laws.<axis>.params as (name, value) pairs in file order: what a non-consensus law receives."""


@dataclass(frozen=True, kw_only=True)
class LawSpec:
    """``laws:`` (:data:`sandbox.io.schema.LAWS`): W of Theorems 3.1 and 5.1, ``split`` of A7, ``c_policy``
    what C of eq. (4) does at a graph switch (recompute: C = L x_f; hold: keep z_i); the reaction delay is a
    whole number of ticks."""

    W: float
    y: AxisLaw
    x: AxisLaw
    split: str
    c_policy: str = "recompute"
    reaction_delay_s: float = 0.0


@dataclass(frozen=True, kw_only=True)
class FormationSpec:
    """``formation:`` (:data:`sandbox.io.schema.FORMATION`); ``vehicle_class`` None: ``car.class``."""

    levels: int
    per_level: int
    x_f: tuple[tuple[float, ...], ...]
    """Lateral formation vector per level (Remark on x_f)."""
    jitter_m: float
    jitter_mps: float
    vehicle_class: str | None = None
    mix: tuple[tuple[str, float], ...] = ()
    """``formation.mix`` as (class, share) pairs in file order: the classes are dealt to the cars
    by a generator derived from the seed (:func:`sandbox.model.vehicles.fleet_for`)."""


@dataclass(frozen=True, kw_only=True)
class CarInit:
    """One of ``cars:`` (:data:`sandbox.io.schema.CAR_INIT`); ``vehicle_class`` None: ``car.class``. A car that
    ignores the law keeps its initial velocity until something hits it (must-collide scenarios)."""

    id: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    x_f: float
    ignores_law: bool = False
    vehicle_class: str | None = None


#: ``demand[].headway`` (the same names as :data:`sandbox.model.demand.HEADWAYS`).
HEADWAYS = ("poisson", "uniform", "fixed")
#: ``detectors[].kind``.
DETECTOR_KINDS = ("loop", "section")


@dataclass(frozen=True, kw_only=True)
class DemandSourceSpec:
    """One ``demand:`` entry (:data:`sandbox.io.schema.DEMAND_SOURCE`)."""

    rate_veh_per_h: float
    from_s: float = 0.0
    until_s: float | None = None
    headway: str = "poisson"
    speed_mps: float | None = None
    x_m: tuple[float, ...] | None = None
    vehicle_class: str | None = None
    mix: tuple[tuple[str, float], ...] | None = None
    """``(class, share)`` pairs; None: one class."""
    entry: str | None = None
    exit: str | None = None
    exit_share: float = 0.0


@dataclass(frozen=True, kw_only=True)
class DetectorSpec:
    """One ``detectors:`` entry (:data:`sandbox.io.schema.DETECTOR`)."""

    name: str
    kind: str = "loop"
    y_m: float | None = None
    from_y_m: float | None = None
    to_y_m: float | None = None
    interval_s: float = 60.0


@dataclass(frozen=True, kw_only=True)
class Delays:
    """The run's two delays in whole ticks (control periods): :attr:`Scenario.delays`, converted once
    from ``laws.reaction_delay_s`` and ``sensing.delay_s`` (which validation has made whole multiples
    of ``time.dt_s``); the tick's ring buffer and every observer read these."""

    reaction_ticks: int = 0
    """A car acts on the state, its own included, of this many ticks ago (``laws.reaction_delay_s``)."""
    sensing_ticks: int = 0
    """The neighbours' values a car measures are this many ticks older still (``sensing.delay_s``)."""
    dt_s: float = 0.0
    """The control period the ticks are counted in [s]."""

    @property
    def reaction_s(self) -> float:
        return self.reaction_ticks * self.dt_s

    @property
    def sensing_s(self) -> float:
        return self.sensing_ticks * self.dt_s

    @property
    def depth(self) -> int:
        """Ticks of history the oldest value a car measures is (0: no delay at all)."""
        return self.reaction_ticks + self.sensing_ticks

    @classmethod
    def of(cls, laws: LawSpec, sensing: SensingSpec, time: TimeSpec) -> Delays:
        """The delays of ``laws`` and ``sensing`` in ticks of ``time.dt_s`` (ValueError naming the key when one
        is not a whole multiple within 1e-9: a scenario built in code, not validated)."""
        return cls(reaction_ticks=whole_ticks(laws.reaction_delay_s, time.dt_s, "laws.reaction_delay_s"),
                   sensing_ticks=whole_ticks(sensing.delay_s, time.dt_s, "sensing.delay_s"), dt_s=time.dt_s)


def whole_ticks(delay_s: float, dt_s: float, key: str) -> int:
    """A delay in whole ticks (the validator has rounded it to a multiple of dt within 1e-9)."""
    d = round(delay_s / dt_s)
    if d < 0 or abs(delay_s - d * dt_s) > 1e-9:
        raise ValueError(f"{key}: must be a whole multiple of time.dt_s={dt_s:g} (got {delay_s!r})")
    return int(d)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str
    description: str
    seed: int
    time: TimeSpec
    road: RoadSpec
    car: CarSpec
    leader: LeaderSpec
    sensing: SensingSpec
    laws: LawSpec
    formation: FormationSpec | None
    cars: tuple[CarInit, ...]
    source: str = ""
    """The file the scenario came from ('' when built in code)."""
    text: str = ""
    """The file's text, kept so recordings can describe themselves."""
    overrides: tuple[tuple[str, str], ...] = field(default=())
    """``--set`` overrides applied, as (key path, raw value)."""
    expect: ExpectSpec | None = None
    """What ``laneless check`` asserts about a run of this scenario (``expect:``)."""
    events: tuple[EventSpec, ...] = ()
    """Scripted events (``events:``), in time order."""
    obstacles: tuple[ObstacleSpec, ...] = ()
    """Obstacles on the road from the start (``obstacles:``)."""
    graphs: GraphsSpec | None = None
    """Fixed influence graphs replacing the cone rule on an axis (``graphs:``)."""
    impulses: ImpulseSpec | None = None
    """Periodic state-dependent spacing jumps (``impulses:``)."""
    dropped_events: tuple[EventSpec, ...] = ()
    """Events of the file left out because ``--set time.duration_s`` / ``--duration`` ends the run first."""
    demand: tuple[DemandSourceSpec, ...] = ()
    """Traffic entering an open road (``demand:``)."""
    detectors: tuple[DetectorSpec, ...] = ()
    """Loops and sections (``detectors:``)."""
    vehicle_classes: tuple[VehicleClass, ...] = ()
    """Every class a car may name: the shipped ones and the file's ``vehicle_classes`` (which
    replace a shipped class of the same name); empty when the scenario uses no class."""

    def with_seed(self, seed: int) -> Scenario:
        return replace(self, seed=seed)

    @cached_property
    def delays(self) -> Delays:
        """``laws.reaction_delay_s`` and ``sensing.delay_s`` in whole ticks, converted once (:class:`Delays`)."""
        return Delays.of(self.laws, self.sensing, self.time)


CONTACT_KINDS = ("total", "car_car", "car_wall", "car_obstacle")

#: Numeric expectations: key -> ("lower" or "upper", what the bound applies to).
#: A lower bound holds when measured >= value, an upper one when measured <= value.
EXPECT_BOUNDS = {
    "min_gap_m": ("lower", "smallest gap between two car bodies over the run [m]; < 0 means they overlapped"),
    "min_wall_gap_m": ("lower", "smallest gap between a car body and a wall face over the run [m]"),
    "min_ttc_s": ("lower", "smallest two-dimensional time-to-collision between two nearby car bodies over the run, "
                           "both keeping their velocities (the summary's near_misses; 0: they touched) [s]"),
    "max_penetration_m": ("upper", "deepest contact penetration reported by pymunk over the run [m]"),
    "max_impulse_Ns": ("upper", "largest contact impulse over the run [N s]"),
    "max_level_gap_error_m": ("upper", "level gap error against g_y/W at the last tick [m]"),
    "max_lateral_error_m": ("upper", "lateral error against g_x x_f at the last tick [m]"),
    "max_speed_error_mps": ("upper", "speed error against the leader at the last tick [m/s]"),
    "max_same_level_spread_m": ("upper", "largest y spread inside one level at the last tick [m]"),
    "string_gain_error": ("upper", "|measured growth per level / predicted peak gain per level (sampled) - 1| "
                                   "(the summary's string_stability; meaningful when the disturbance drives "
                                   "the peak frequency, as in long_convoy) [-]"),
    "noise_spread_error": ("upper", "largest |measured / predicted steady spread - 1| over the axes (the "
                                    "summary's noise section; a run with sensing.noise) [-]"),
}


#: ``expect.ring.<figure>``: the ring's figures (the summary's ``ring`` section, sandbox.run.ring_observer), each
#: bounded by ``{min, max}``.
RING_FIGURES = {
    "jam_time_s": "first time any car fell below a third of the initial cruising speed [s] (no jam: not measured)",
    "wave_speed_kmh": "the jam's speed against the ground, fitted from where the slowest car is (negative: "
                      "backwards) [km/h] (no jam: not measured)",
    "mean_speed_mps": "mean speed of every car over the fit window [m/s]",
    "speed_spread_mps": "standard deviation of every car's speed over the fit window [m/s]",
    "min_speed_mps": "lowest speed any car had over the run [m/s]",
    "min_arc_gap_m": "smallest bumper-to-bumper gap along the ring over the run, the seam included (single file) [m]",
    "spacing_rate_per_s": "decay (< 0) or growth (> 0) rate of the RMS arc-gap error against L/N over the run's "
                          "second half [1/s]",
    "predicted_tick_rate_per_s": "the live ring theory's rate of the slowest relative mode on the per-tick map, for "
                                 "the Y graph in force at the end (sandbox.run.ring_monitor) [1/s]",
    "predicted_rate_per_s": "the live ring theory's continuous rate of the slowest relative mode (s^2 + b mu s + k mu "
                            "= 0; IDM: the ring's linearisation), for the Y graph in force at the end [1/s]",
}

EXPECT_STATUSES = ("completed", "fault")


@dataclass(frozen=True, kw_only=True)
class Bound:
    """One expectation on one measured value: ``lo <= measured <= hi`` (either side open)."""

    key: str
    """What is measured: an ``expect`` key, or ``collisions.<kind>`` for a contact count."""
    lo: float | None
    hi: float | None
    integer: bool = False
    """A count (compared as a whole number)."""


@dataclass(frozen=True, kw_only=True)
class ExpectSpec:
    """The ``expect:`` key: the run's end status and bounds on what it measured."""

    status: str = "completed"
    """How the run must end: completed, or fault (a guard stopped it)."""
    bounds: tuple[Bound, ...] = ()
    duration_s: float | None = None
    """Only in ``quick``: the shortened run's duration [s]."""
    quick: ExpectSpec | None = None
    """What ``laneless check --quick`` asserts instead, on a run of ``quick.duration_s``."""


EVENT_ACTIONS = ("set_x_f", "set_g_y", "set_g_x", "set_leader_speed", "lane_change", "add_obstacle",
                 "remove_obstacle")
C_POLICIES = ("recompute", "hold")
OBSTACLE_SHAPES = ("circle", "box")


# Obstacles: one class per shape, told apart by ``shape`` ------------------------


@dataclass(frozen=True, kw_only=True)
class CircleObstacle:
    """A stationary round obstacle (Section V, Obstacles): a static body and a node of both graphs
    (``obstacles[]`` with ``shape: circle``, :data:`sandbox.io.schema.OBSTACLE`)."""

    shape: ClassVar[str] = "circle"
    name: str
    x_m: float
    y_m: float
    radius_m: float

    @property
    def width_m(self) -> float:
        """Size across the road [m]: the diameter."""
        return 2 * self.radius_m

    @property
    def length_m(self) -> float:
        """Size along the road [m]: the diameter."""
        return 2 * self.radius_m


@dataclass(frozen=True, kw_only=True)
class BoxObstacle:
    """A stationary axis-aligned box obstacle (Section V, Obstacles; ``shape: box``)."""

    shape: ClassVar[str] = "box"
    name: str
    x_m: float
    y_m: float
    width_m: float
    length_m: float

    @property
    def radius_m(self) -> float:
        """Half the diagonal [m] (for drawing and sensing ranges)."""
        return math.hypot(self.width_m, self.length_m) / 2


#: An obstacle of either shape.
ObstacleSpec = CircleObstacle | BoxObstacle


# Events: one class per action, told apart by ``action`` -----------------------


@dataclass(frozen=True, kw_only=True)
class Event:
    """What every scripted event has: applied between ticks at ``at_s`` (file order breaks ties)."""

    action: ClassVar[str]
    at_s: float
    line: int = 0
    """Line of the event in its file (0 when unknown)."""

    @property
    def end_s(self) -> float:
        """When the event's effect is fully applied [s]."""
        return self.at_s

    @property
    def label(self) -> str:
        """A short label for plots: ``rock appears``, ``g_x = 20 m``, ``car 12 changes lane``."""
        return self.action


@dataclass(frozen=True, kw_only=True)
class SetXF(Event):
    """New lateral formation values for some cars (Section VII, Changing formations)."""

    action: ClassVar[str] = "set_x_f"
    cars: tuple[int, ...]
    """The cars it applies to (``level:`` in the file: that level's cars in ascending id order)."""
    values: tuple[float, ...]
    """One new x_f per car of ``cars``."""

    @property
    def label(self) -> str:
        return f"x_f of cars {', '.join(str(c) for c in self.cars)}"


@dataclass(frozen=True, kw_only=True)
class SetGY(Event):
    """A new longitudinal spacing constant g_y."""

    action: ClassVar[str] = "set_g_y"
    cars: tuple[int, ...] = ()
    """The cars it applies to (empty: the whole formation)."""
    g_m: float

    @property
    def label(self) -> str:
        return f"g_y = {self.g_m:g} m"


@dataclass(frozen=True, kw_only=True)
class SetGX(Event):
    """A new lateral spacing constant g_x."""

    action: ClassVar[str] = "set_g_x"
    cars: tuple[int, ...] = ()
    """The cars it applies to (empty: the whole formation)."""
    g_m: float

    @property
    def label(self) -> str:
        return f"g_x = {self.g_m:g} m"


@dataclass(frozen=True, kw_only=True)
class SetLeaderSpeed(Event):
    """A new speed v0 of the fictitious leader (``ramp_s`` 0: a step)."""

    action: ClassVar[str] = "set_leader_speed"
    speed_mps: float
    ramp_s: float = 0.0

    @property
    def end_s(self) -> float:
        return self.at_s + self.ramp_s

    @property
    def label(self) -> str:
        return f"v0 = {self.speed_mps:g} m/s"


@dataclass(frozen=True, kw_only=True)
class LaneChange(Event):
    """One car leaves the law, moves to a new x, and rejoins (Section V, Lane Change)."""

    action: ClassVar[str] = "lane_change"
    car: int
    """The car that changes lanes."""
    to_x_m: float
    """Target x [m]."""
    to_level: int | None = None
    """The level whose y it ends at (None: it keeps its y offset from the leader)."""
    to_x_f: float | None = None
    """Its x_f once it rejoins the law (None: (x - left wall) / g_x at the end)."""
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.at_s + self.duration_s

    @property
    def label(self) -> str:
        return f"car {self.car} changes lane"


@dataclass(frozen=True, kw_only=True)
class AddObstacle(Event):
    """An obstacle appears."""

    action: ClassVar[str] = "add_obstacle"
    obstacle: ObstacleSpec

    @property
    def label(self) -> str:
        return f"{self.obstacle.name} appears"


@dataclass(frozen=True, kw_only=True)
class RemoveObstacle(Event):
    """The obstacle of this name goes away."""

    action: ClassVar[str] = "remove_obstacle"
    name: str

    @property
    def label(self) -> str:
        return f"{self.name} removed"


#: A scripted event of any action (``events:``), its class named by ``action``.
EventSpec = SetXF | SetGY | SetGX | SetLeaderSpeed | LaneChange | AddObstacle | RemoveObstacle
#: Each action's class, by its name in the file (``action:``). The layers that act on events
#: (validation, the event runner) dispatch through a table from class to handler, not by name.
EVENT_CLASSES: dict[str, type[Event]] = {
    cls.action: cls for cls in (SetXF, SetGY, SetGX, SetLeaderSpeed, LaneChange, AddObstacle, RemoveObstacle)
}


def formation_car_ids(levels: int, per_level: int) -> list[list[int]]:
    """Car ids of a formation, per level: the paper's node numbers (Section VII).

    Level l's boundary node is (l-1)(per_level+1)+1 and its cars the next per_level numbers.
    """
    return [[(lvl - 1) * (per_level + 1) + 2 + r for r in range(per_level)] for lvl in range(1, levels + 1)]


@dataclass(frozen=True, kw_only=True)
class FixedGraphSpec:
    """A hand-drawn influence graph for one axis (``graphs.y`` / ``graphs.x``), replacing the cone rule.

    Node ids are those of the summary: car ids, 0 for the leader, ``B<l>`` /
    ``BR<l>`` for the left/right boundary car of level l, ``O<i>`` for obstacle i. Without
    ``normalize`` the weights are used as given.
    """

    edges: tuple[tuple[int | str, int, float], ...]
    """``(source, target car, weight)``, as written."""
    normalize: bool


@dataclass(frozen=True, kw_only=True)
class GraphsSpec:
    y: FixedGraphSpec | None = None
    x: FixedGraphSpec | None = None


@dataclass(frozen=True, kw_only=True)
class ImpulseSpec:
    """``impulses:``: every ``every_s`` from ``from_s`` to ``until_s``, each car's g_y is reset so that
    the Y position error (against the equilibrium, cars paired in ascending id order) is rotated by
    ``angle_deg`` (Theorem 6.1's counterexample: ||y~|| is unchanged at every jump)."""

    angle_deg: float
    every_s: float
    from_s: float
    until_s: float




assert tuple(EVENT_CLASSES) == EVENT_ACTIONS
assert tuple(cls.shape for cls in (CircleObstacle, BoxObstacle)) == OBSTACLE_SHAPES
