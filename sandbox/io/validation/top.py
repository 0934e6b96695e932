"""The scenario file as a whole: its top-level keys, the small sections (time, road, car, leader,
sensing, laws), and the assembly of the frozen :class:`~sandbox.spec.scenario.Scenario`."""

from __future__ import annotations

import math
import re
from typing import Any

from sandbox.io.checker import Checker, fmt_number, show_value
from sandbox.io.schema import CAR, LAWS, LEADER, OBSTACLE_WEIGHT, ROAD, SCENARIO, SENSING, TIME
from sandbox.io.validation.cars import explicit_cars, formation
from sandbox.io.validation.events import OpenRoadIds, events, obstacles
from sandbox.io.validation.expect import expect
from sandbox.io.validation.geometry import check_geometry, road_walls
from sandbox.io.validation.graphs import graphs, impulses
from sandbox.io.validation.keyed import fields, read_keys
from sandbox.io.validation.laws_model import law_model
from sandbox.io.validation.open_road import check_entry_slots, check_open_road, demand, detectors
from sandbox.io.validation.places import check_places
from sandbox.io.validation.ramps import check_ramp_demand, check_ramp_laws, ramps
from sandbox.io.validation.ring import check_ring, ring_road
from sandbox.io.validation.stability import check_stability
from sandbox.io.validation.vehicles import check_class_names, class_table, read_class
from sandbox.io.validation.warnings import scenario_warnings
from sandbox.spec.scenario import (
    MAX_ROAD_M,
    AxisLaw,
    CarInit,
    CarSpec,
    ConeSpec,
    LawSpec,
    LeaderSpec,
    NoiseSpec,
    RoadSpec,
    Scenario,
    SensingSpec,
    TimeSpec,
    formation_car_ids,
)

__all__ = ["TOP_KEYS", "validate"]

#: Every key a scenario file may have at its top level.
TOP_KEYS = SCENARIO.names


#: A delay within this of a whole multiple of time.dt_s is rounded to it [s].
DELAY_TOL_S = 1e-9


def _whole_ticks(chk: Checker, path: str, value: float | None, dt_s: float | None) -> float | None:
    """A delay as a whole multiple of the control period: rounded to it within ``DELAY_TOL_S``,
    anything else refused naming the nearest multiples (the delay is held in a ring buffer of ticks)."""
    if not value or not dt_s:
        return value
    ratio = value / dt_s
    if not math.isfinite(ratio) or ratio > 2.0 ** 52:  # (a dt_s so small the tick count is refused on its own)
        return value
    n = round(ratio)
    if abs(value - n * dt_s) <= DELAY_TOL_S:
        return n * dt_s
    lo = int(value // dt_s)
    chk.fail(path, f"must be a whole multiple of time.dt_s={fmt_number(dt_s)} (got {show_value(value)}; "
             f"the nearest are {lo * dt_s:.10g} and {(lo + 1) * dt_s:.10g})")
    return None


def validate(data: Any, chk: Checker, source: str, text: str, overrides: tuple) -> Scenario | None:
    """The Scenario the plain data describe, or None with every problem in ``chk.problems``; the warnings
    about a valid one go to ``chk.warnings``."""
    if data is None:
        chk.fail("(top level)", "the file holds no scenario (expected a mapping of scenario keys)")
        return None
    top = chk.keys(data, "", SCENARIO)
    if not isinstance(data, dict) or chk.foreign:
        return None
    name = chk.value(top, SCENARIO, "name", "")
    if name is not None and not re.fullmatch(SCENARIO["name"].pattern, name):
        chk.fail("name", f"must use only letters, digits, '_', '-' and '.' (got {show_value(name)})")
    description = top.get("description", "")
    if not isinstance(description, str):
        chk.fail("description", f"must be a string (got {show_value(description)})")
        description = ""
    seed = chk.value(top, SCENARIO, "seed", "")

    time = read_keys(chk, chk.keys(top.get("time"), "time", TIME), TIME, "time")
    dt_s, duration_s = time["dt_s"], time["duration_s"]
    if dt_s and duration_s and duration_s / dt_s > 1e8:
        chk.fail("time.duration_s", f"gives {duration_s / dt_s:.3g} ticks at dt_s={dt_s}; at most 1e8 allowed")
    if dt_s and duration_s and duration_s < dt_s:
        chk.fail("time.duration_s", f"must be at least one control period dt_s={fmt_number(dt_s)} (got {show_value(duration_s)})")

    r = chk.keys(top.get("road"), "road", ROAD)
    road = ring_road(read_keys(chk, r, ROAD, "road"), chk)
    width_m, boundary = road["width_m"], road["boundary"]

    car = fields(read_keys(chk, chk.keys(top.get("car"), "car", CAR), CAR, "car",
                           custom={"class": lambda d, path: read_class(d, path, chk)}))
    car_w, car_class = car["width_m"], car["vehicle_class"]
    classes = class_table(top.get("vehicle_classes"), chk)

    leader = read_keys(chk, chk.keys(top.get("leader"), "leader", LEADER), LEADER, "leader")
    v0 = leader["speed_mps"]
    if v0 and duration_s and v0 * duration_s > MAX_ROAD_M:
        chk.fail("time.duration_s", f"the leader would travel {v0 * duration_s:.3g} m (leader.speed_mps x "
                 f"time.duration_s); at most {MAX_ROAD_M:.0e} m of road is supported (got {show_value(duration_s)})")

    s = chk.keys(top.get("sensing"), "sensing", SENSING)
    # obstacle_weight ('equal' or a number) is read last, by its own rule.
    sensing = read_keys(chk, s, SENSING, "sensing",
                        then={"delay_s": lambda v: _whole_ticks(chk, "sensing.delay_s", v, dt_s)})
    sensing["obstacle_weight"] = None
    if s.get("obstacle_weight", "equal") != "equal":
        sensing["obstacle_weight"] = chk.number(s, "obstacle_weight", "sensing", **OBSTACLE_WEIGHT.bounds)

    def axis_law(lw: dict, path: str, axis: str) -> dict:
        sub = chk.keys(lw.get(axis), f"{path}.{axis}", LAWS[axis])
        values = read_keys(chk, sub, LAWS[axis], f"{path}.{axis}", skip=("model", "params"))
        return {**values, **dict(zip(("model", "params"), law_model(sub, chk, axis) or ("consensus", ())))}

    laws = read_keys(chk, chk.keys(top.get("laws"), "laws", LAWS), LAWS, "laws",
                     custom={axis: lambda lw, path, axis=axis: axis_law(lw, path, axis) for axis in ("y", "x")},
                     then={"reaction_delay_s": lambda v: _whole_ticks(chk, "laws.reaction_delay_s", v, dt_s)})
    models = {axis: laws[axis]["model"] for axis in ("y", "x")}
    if sensing["delay_s"]:
        for axis in ("y", "x"):
            if models[axis] != "consensus":
                chk.fail("sensing.delay_s", f"a neighbour-only delay is implemented for the consensus law only "
                         f"(laws.{axis}.model is {models[axis]!r}); use laws.reaction_delay_s or 0")
    measured = [("sensing.noise", "sensor noise", any(sensing["noise"].values())),
                ("sensing.dropout", "dropout", sensing["dropout"])]
    for path, what, on in measured:
        bad = [axis for axis in ("y", "x") if on and models[axis] != "consensus"]
        if bad:
            chk.fail(path, f"{what} is implemented for the consensus law only (laws.{bad[0]}.model is "
                     f"{models[bad[0]]!r}); expected consensus on both axes, or 0")

    form = None
    cars: list[CarInit] = []
    if "formation" in top and "cars" in top:
        chk.fail("formation", "give exactly one of 'formation' or 'cars'")
    elif "formation" not in top and "cars" not in top:
        if not top.get("demand"):
            chk.fail("formation", "give exactly one of 'formation' or 'cars' (or demand: on an open road, "
                     "which may start empty)")
    elif "formation" in top:
        form = formation(top["formation"], chk)
    else:
        cars = explicit_cars(top["cars"], chk)
    named = [("car.class", car_class)] if car_class else []
    if form is not None:
        named += [("formation.class", form.vehicle_class)] if form.vehicle_class else []
        named += [(f"formation.mix.{name}", name) for name, _ in form.mix]
    named += [(f"cars[{i}].class", c.vehicle_class) for i, c in enumerate(cars) if c.vehicle_class]
    sources = demand(top["demand"], chk, road["length_m"]) if "demand" in top else []
    for i, src in enumerate(sources):
        named += [(f"demand[{i}].class", src.vehicle_class)] if src.vehicle_class else []
        named += [(f"demand[{i}].mix.{n}", n) for n, _ in src.mix or ()]
    dets = detectors(top["detectors"], chk, road["length_m"]) if "detectors" in top else []
    ramp_specs = ramps(r.get("ramps"), chk, road) if isinstance(r, dict) else ()
    check_ramp_demand(sources, r.get("ramps") if isinstance(r, dict) else None, chk)
    check_ramp_laws(ramp_specs, models["x"], laws["x"].get("g_m") if isinstance(laws.get("x"), dict) else None, chk)
    check_class_names(named, classes, chk, top.get("vehicle_classes"))
    exp = expect(top.get("expect"), chk, duration_s) if "expect" in top else None
    # The widest body on the road: the named classes' and, for a car that names none, car.width_m.
    widths = [classes[n].width_m for _, n in named if n in classes]
    classless = not car_class and (not (form.vehicle_class or form.mix) if form is not None
                                   else any(not c.vehicle_class for c in cars))
    widest = max(widths + ([car_w] if classless and car_w is not None else []), default=car_w)
    known = {d.name for d in dets}
    for e in (exp, exp.quick if exp is not None else None):
        for b in (e.bounds if e is not None else ()):
            if b.key.startswith("detectors.") and b.key.split(".")[1] not in known:
                where = "expect.quick" if e is not exp else "expect"
                chk.fail(f"{where}.detectors.{b.key.split('.')[1]}", "no detector of that name (detectors: "
                         + (", ".join(sorted(known)) or "none") + ")")
    if sources and car_w is not None:
        default_w = classes[car_class].width_m if car_class in classes else car_w
        check_entry_slots(sources, {None: default_w, **{n: c.width_m for n, c in classes.items()}}, width_m, chk)
    walls = road_walls(r, width_m, widest, chk)
    obst = obstacles(top["obstacles"], chk) if "obstacles" in top else []
    level_ids = formation_car_ids(form.levels, form.per_level) if form is not None else None
    ids = {i for row in level_ids for i in row} if level_ids is not None else {c.id for c in cars}
    if road["length_m"] is not None:  # an open road: events may name the cars that will enter
        ids = OpenRoadIds(ids)
    evs, dropped = events(top["events"], chk, duration_s, ids, level_ids, obst) if "events" in top else ([], [])
    n_obst = len(obst) + sum(1 for e in (top.get("events") or []) if isinstance(e, dict)
                             and e.get("action") == "add_obstacle")
    fixed = graphs(top["graphs"], chk, ids, boundary, n_obst) if "graphs" in top else None
    imp = impulses(top["impulses"], chk, duration_s) if "impulses" in top else None

    if chk.problems:
        return None
    scn = Scenario(
        name=name,
        description=description,
        seed=seed,
        time=TimeSpec(**time),
        road=RoadSpec(**road, left=walls[0], right=walls[1], ramps=ramp_specs),
        car=CarSpec(**car),
        leader=LeaderSpec(**leader),
        sensing=SensingSpec(**{**sensing, "y": ConeSpec(**sensing["y"]), "x": ConeSpec(**sensing["x"]),
                               "noise": NoiseSpec(**sensing["noise"])}),
        laws=LawSpec(**{**laws, "y": AxisLaw(**laws["y"]), "x": AxisLaw(**laws["x"])}),
        formation=form,
        cars=tuple(cars),
        source=source,
        text=text,
        overrides=overrides,
        expect=exp,
        events=tuple(evs),
        dropped_events=tuple(dropped),
        obstacles=tuple(obst),
        graphs=fixed,
        impulses=imp,
        demand=tuple(sources),
        detectors=tuple(dets),
        vehicle_classes=tuple(classes.values()) if named or "vehicle_classes" in top else (),
    )
    check_open_road(scn, chk)
    check_ring(scn, chk)
    check_geometry(scn, chk)
    if not chk.problems:
        check_places(scn, chk)
    if not chk.problems:
        check_stability(scn, chk)
    if chk.problems:
        return None
    scenario_warnings(scn, chk)
    return scn
