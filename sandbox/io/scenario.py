"""Scenario files: validation of the loaded YAML into the frozen records of :mod:`sandbox.spec.scenario`.

The strict YAML itself is read by :mod:`sandbox.io.yaml_strict` (the only
module that imports yaml). Every problem in a file is collected and reported
together, one line each, in the form::

    scenarios/x.yaml:12: laws.y.k: must be > 0 (got -1)

Nothing runs until a scenario has validated completely.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sandbox.io.checker import Checker, fmt_number, show_value
from sandbox.io.yaml_strict import load_yaml, parse_value, read_text
from sandbox.spec.scenario import (
    BOUNDARY_MODES,
    C_POLICIES,
    CONTACT_KINDS,
    EVENT_ACTIONS,
    EXPECT_BOUNDS,
    EXPECT_STATUSES,
    MAX_CARS,
    MAX_ROAD_M,
    OBSTACLE_SHAPES,
    SPLIT_MODES,
    AxisLaw,
    Bound,
    CarInit,
    CarSpec,
    ConeSpec,
    EventSpec,
    ExpectSpec,
    FixedGraphSpec,
    FormationSpec,
    GraphsSpec,
    ImpulseSpec,
    LawSpec,
    LeaderSpec,
    ObstacleSpec,
    RoadSpec,
    Scenario,
    ScenarioError,
    SensingSpec,
    TimeSpec,
    formation_car_ids,
)

__all__ = ["load_scenario", "load_sweep", "parse_scenario"]

# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------


_TOP_KEYS = (
    "name", "description", "seed", "time", "road", "car", "leader", "sensing", "laws", "formation", "cars",
    "expect", "events", "obstacles", "graphs", "impulses",
)


def _validate(data: Any, chk: Checker, source: str, text: str, overrides: tuple) -> Scenario | None:
    if data is None:
        chk.fail("(top level)", "the file holds no scenario (expected a mapping of scenario keys)")
        return None
    top = chk.mapping(data, "", _TOP_KEYS, required=("name", "time", "road", "laws"))
    if not isinstance(data, dict):
        return None
    name = chk.text(top, "name", "")
    if name is not None and not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        chk.fail("name", f"must use only letters, digits, '_', '-' and '.' (got {show_value(name)})")
    description = top.get("description", "")
    if not isinstance(description, str):
        chk.fail("description", f"must be a string (got {show_value(description)})")
        description = ""
    seed = chk.number(top, "seed", "", default=0, ge=0, lt=2**63, integer=True)

    t = chk.mapping(top.get("time"), "time", ("dt_s", "substeps", "duration_s", "record_every"),
                    required=("dt_s", "duration_s"))
    dt_s = chk.number(t, "dt_s", "time", gt=0, le=10)
    substeps = chk.number(t, "substeps", "time", default=1, ge=1, le=1000, integer=True)
    duration_s = chk.number(t, "duration_s", "time", gt=0, le=1e7)
    record_every = chk.number(t, "record_every", "time", default=1, ge=1, integer=True)
    if dt_s and duration_s and duration_s / dt_s > 1e8:
        chk.fail("time.duration_s", f"gives {duration_s / dt_s:.3g} ticks at dt_s={dt_s}; at most 1e8 allowed")
    if dt_s and duration_s and duration_s < dt_s:
        chk.fail("time.duration_s", f"must be at least one control period dt_s={fmt_number(dt_s)} (got {show_value(duration_s)})")

    r = chk.mapping(top.get("road"), "road", ("width_m", "boundary", "left", "right"), required=("width_m",))
    width_m = chk.number(r, "width_m", "road", gt=0, le=1e5)
    boundary = chk.choice(r, "boundary", "road", BOUNDARY_MODES, "left")

    c = chk.mapping(top.get("car"), "car", ("length_m", "width_m", "mass_kg"))
    car_len = chk.number(c, "length_m", "car", default=4.5, gt=0, le=100)
    car_w = chk.number(c, "width_m", "car", default=1.8, gt=0, le=100)
    mass = chk.number(c, "mass_kg", "car", default=1200.0, gt=0, le=1e7)

    ld = chk.mapping(top.get("leader"), "leader", ("speed_mps", "y_m"))
    v0 = chk.number(ld, "speed_mps", "leader", default=1.0, ge=0, le=100)
    leader_y = chk.number(ld, "y_m", "leader", default=None, ge=-1e7, le=1e7)
    if v0 and duration_s and v0 * duration_s > MAX_ROAD_M:
        chk.fail("time.duration_s", f"the leader would travel {v0 * duration_s:.3g} m (leader.speed_mps x "
                 f"time.duration_s); at most {MAX_ROAD_M:.0e} m of road is supported (got {show_value(duration_s)})")

    s = chk.mapping(top.get("sensing"), "sensing", ("y", "x", "level_tol_m", "obstacle_weight"))
    cones = {}
    for axis, deg, rng in (("y", 120.0, 90.0), ("x", 180.0, 45.0)):
        sub = chk.mapping(s.get(axis), f"sensing.{axis}", ("cone_deg", "range_m"))
        cones[axis] = (
            chk.number(sub, "cone_deg", f"sensing.{axis}", default=deg, gt=0, le=180),
            chk.number(sub, "range_m", f"sensing.{axis}", default=rng, gt=0, le=1e4),
        )
    level_tol = chk.number(s, "level_tol_m", "sensing", default=1.0, ge=0, le=100)
    obstacle_weight = None
    if s.get("obstacle_weight", "equal") != "equal":
        obstacle_weight = chk.number(s, "obstacle_weight", "sensing", gt=0, le=1)

    lw = chk.mapping(top.get("laws"), "laws", ("W", "y", "x", "split", "c_policy"), required=("y", "x"))
    W = chk.number(lw, "W", "laws", default=1.0, gt=0, le=1e3)
    axes = {}
    for axis in ("y", "x"):
        sub = chk.mapping(lw.get(axis), f"laws.{axis}", ("b", "k", "g_m"), required=("b", "k", "g_m"))
        axes[axis] = (
            chk.number(sub, "b", f"laws.{axis}", gt=0, le=1e4),
            chk.number(sub, "k", f"laws.{axis}", gt=0, le=1e4),
            chk.number(sub, "g_m", f"laws.{axis}", ge=0, le=1e5),
        )
    split = chk.choice(lw, "split", "laws", SPLIT_MODES, "equal")
    c_policy = chk.choice(lw, "c_policy", "laws", C_POLICIES, "recompute")

    formation = None
    cars: list[CarInit] = []
    if ("formation" in top) == ("cars" in top):
        chk.fail("formation", "give exactly one of 'formation' or 'cars'")
    elif "formation" in top:
        f = chk.mapping(top["formation"], "formation", ("levels", "per_level", "x_f", "jitter_m", "jitter_mps"),
                        required=("levels", "per_level"))
        levels = chk.number(f, "levels", "formation", ge=1, integer=True)
        per_level = chk.number(f, "per_level", "formation", ge=1, integer=True)
        jitter_m = chk.number(f, "jitter_m", "formation", default=0.0, ge=0, le=1e3)
        jitter_mps = chk.number(f, "jitter_mps", "formation", default=0.0, ge=0, le=1e3)
        x_f = None
        if levels and per_level:
            if levels * per_level > MAX_CARS:
                chk.fail("formation", f"declares {levels * per_level} cars; at most {MAX_CARS} are allowed")
            else:
                x_f = _formation_x_f(f.get("x_f"), levels, per_level, chk)
        if None not in (levels, per_level, jitter_m, jitter_mps) and x_f is not None:
            formation = FormationSpec(levels, per_level, x_f, jitter_m, jitter_mps)
    else:
        cars = _explicit_cars(top["cars"], chk)
    expect = _expect(top.get("expect"), chk, duration_s) if "expect" in top else None
    walls = _road_walls(r, width_m, car_w, chk)
    obstacles = _obstacles(top["obstacles"], chk) if "obstacles" in top else []
    level_ids = formation_car_ids(formation.levels, formation.per_level) if formation is not None else None
    ids = {i for row in level_ids for i in row} if level_ids is not None else {c.id for c in cars}
    events = _events(top["events"], chk, duration_s, ids, level_ids, obstacles) if "events" in top else []
    n_obst = len(obstacles) + sum(1 for e in (top.get("events") or []) if isinstance(e, dict)
                                  and e.get("action") == "add_obstacle")
    graphs = _graphs(top["graphs"], chk, ids, boundary, n_obst) if "graphs" in top else None
    impulses = _impulses(top["impulses"], chk, duration_s) if "impulses" in top else None

    if chk.problems:
        return None
    scn = Scenario(
        name=name,
        description=description,
        seed=seed,
        time=TimeSpec(dt_s, substeps, duration_s, record_every),
        road=RoadSpec(width_m, boundary, *walls),
        car=CarSpec(car_len, car_w, mass),
        leader=LeaderSpec(v0, leader_y),
        sensing=SensingSpec(ConeSpec(*cones["y"]), ConeSpec(*cones["x"]), level_tol, obstacle_weight),
        laws=LawSpec(W, AxisLaw(*axes["y"]), AxisLaw(*axes["x"]), split, c_policy or "recompute"),
        formation=formation,
        cars=tuple(cars),
        source=source,
        text=text,
        overrides=overrides,
        expect=expect,
        events=tuple(events),
        obstacles=tuple(obstacles),
        graphs=graphs,
        impulses=impulses,
    )
    _check_geometry(scn, chk)
    return None if chk.problems else scn


def _formation_x_f(raw: Any, levels: int, per_level: int, chk: Checker) -> tuple | None:
    if raw is None:
        return tuple(tuple(float(j) for j in range(1, per_level + 1)) for _ in range(levels))
    if not isinstance(raw, list) or not raw:
        chk.fail("formation.x_f", f"must be a list of {per_level} numbers or {levels} such lists (got {show_value(raw)})")
        return None
    rows = raw if isinstance(raw[0], list) else [raw] * levels
    if len(rows) != levels:
        chk.fail("formation.x_f", f"must give one row per level ({levels}) (got {len(rows)} rows)")
        return None
    out = []
    for i, row in enumerate(rows):
        path = f"formation.x_f[{i}]" if isinstance(raw[0], list) else "formation.x_f"
        if (not isinstance(row, list) or len(row) != per_level
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in row)):
            chk.fail(path, f"must be a list of {per_level} finite numbers (got {show_value(row)})")
            return None
        out.append(tuple(float(v) for v in row))
    return tuple(out)


def _explicit_cars(raw: Any, chk: Checker) -> list[CarInit]:
    if not isinstance(raw, list) or not raw:
        chk.fail("cars", f"must be a non-empty list of cars (got {show_value(raw)})")
        return []
    if len(raw) > MAX_CARS:
        chk.fail("cars", f"lists {len(raw)} cars; at most {MAX_CARS} are allowed")
        return []
    cars = []
    seen: set[int] = set()
    for i, item in enumerate(raw):
        path = f"cars[{i}]"
        d = chk.mapping(item, path, ("id", "x_m", "y_m", "vx_mps", "vy_mps", "x_f", "ignores_law"),
                        required=("id", "x_m", "y_m"))
        cid = chk.number(d, "id", path, ge=1, lt=10**9, integer=True)
        vals = [chk.number(d, "x_m", path), chk.number(d, "y_m", path, ge=-1e7, le=1e7),
                chk.number(d, "vx_mps", path, default=0.0, ge=-1e3, le=1e3),
                chk.number(d, "vy_mps", path, default=0.0, ge=-1e3, le=1e3),
                chk.number(d, "x_f", path, default=0.0, ge=-1e5, le=1e5)]
        if cid is not None and cid in seen:
            chk.fail(f"{path}.id", f"duplicate car id (got {cid})")
        if cid is not None:
            seen.add(cid)
        ignores = d.get("ignores_law", False)
        if not isinstance(ignores, bool):
            chk.fail(f"{path}.ignores_law", f"must be true or false (got {show_value(ignores)})")
            ignores = False
        if cid is not None and None not in vals:
            cars.append(CarInit(cid, *vals, ignores_law=ignores))
    return cars


# --------------------------------------------------------------------------
# expect: what `laneless check` asserts about a run
# --------------------------------------------------------------------------

#: Kinds of contact a ``collisions`` count may name ("total" is their sum).
_COUNT_KEYS = ("collisions", "cars_off_road")


def _count_bound(value: Any, key: str, path: str, chk: Checker) -> Bound | None:
    """A count: a whole number (exactly that many) or ``{min: a, max: b}`` (inclusive, either optional)."""
    if isinstance(value, dict) and value and set(value) <= {"min", "max"}:
        lo = chk.number(value, "min", path, default=None, ge=0, lt=2**63, integer=True)
        hi = chk.number(value, "max", path, default=None, ge=0, lt=2**63, integer=True)
        if lo is not None and hi is not None and lo > hi:
            chk.fail(f"{path}.min", f"must be <= {path}.max={hi} (got {lo})")
            return None
        if ("min" in value and lo is None) or ("max" in value and hi is None):
            return None
        return Bound(key, lo, hi, integer=True)
    if isinstance(value, dict):
        chk.fail(path, f"must be a whole number or a mapping with min and/or max (got {show_value(value)})")
        return None
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or not float(value).is_integer() or not 0 <= value < 2**63):
        chk.fail(path, f"must be a whole number >= 0 or a mapping with min and/or max (got {show_value(value)})")
        return None
    return Bound(key, int(value), int(value), integer=True)


def _expect(raw: Any, chk: Checker, duration_s: float | None, path: str = "expect") -> ExpectSpec | None:
    quick = path == "expect.quick"
    allowed = ("status", *_COUNT_KEYS, *EXPECT_BOUNDS) + (("duration_s",) if quick else ("quick",))
    if not isinstance(raw, dict):
        chk.fail(path, f"must be a mapping of expectations (got {show_value(raw)})")
        return None
    e = chk.mapping(raw, path, allowed)
    status = chk.choice(e, "status", path, EXPECT_STATUSES, "completed")
    bounds: list[Bound] = []
    if "collisions" in e:
        value, sub = e["collisions"], f"{path}.collisions"
        if isinstance(value, dict) and value and not set(value) <= {"min", "max"}:
            for kind in value:
                if kind not in CONTACT_KINDS:
                    chk.fail(f"{sub}.{kind}", f"unknown contact kind (allowed: {', '.join(CONTACT_KINDS)}, "
                             "or min/max for the total)")
                else:
                    b = _count_bound(value[kind], f"collisions.{kind}", f"{sub}.{kind}", chk)
                    bounds.append(b) if b else None
        else:
            b = _count_bound(value, "collisions.total", sub, chk)
            bounds.append(b) if b else None
    if "cars_off_road" in e:
        b = _count_bound(e["cars_off_road"], "cars_off_road", f"{path}.cars_off_road", chk)
        bounds.append(b) if b else None
    for key, (side, _what) in EXPECT_BOUNDS.items():
        if key not in e:
            continue
        limit = 1e9
        v = chk.number(e, key, path, ge=-limit if side == "lower" else 0, le=limit)
        if v is not None:
            bounds.append(Bound(key, v, None) if side == "lower" else Bound(key, None, v))
    dur = None
    if quick:
        # Longer than time.duration_s (say after --duration) just runs the whole scenario.
        dur = chk.number(e, "duration_s", path, gt=0, le=1e7)
    sub_quick = None
    if not quick and "quick" in e:
        sub_quick = _expect(e["quick"], chk, duration_s, "expect.quick")
    return ExpectSpec(status or "completed", tuple(bounds), dur, sub_quick)


# --------------------------------------------------------------------------
# Traffic events, obstacles and road geometry (Sections V-VII)
# --------------------------------------------------------------------------


def _polyline(raw: Any, path: str, chk: Checker, lo: float, hi: float) -> tuple[tuple[float, float], ...] | None:
    """A wall line as ``[[y_m, x_m], ...]`` with strictly increasing y, x inside [lo, hi]."""
    if not isinstance(raw, list) or not raw:
        chk.fail(path, f"must be a list of [y_m, x_m] points (got {show_value(raw)})")
        return None
    pts = []
    for i, p in enumerate(raw):
        if (not isinstance(p, list) or len(p) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in p)):
            chk.fail(f"{path}[{i}]", f"must be a point [y_m, x_m] of two finite numbers (got {show_value(p)})")
            return None
        y, x = float(p[0]), float(p[1])
        if pts and y <= pts[-1][0]:
            chk.fail(f"{path}[{i}]", f"y must increase along the wall (got {fmt_number(y)} after {fmt_number(pts[-1][0])})")
            return None
        if not lo <= x <= hi:
            chk.fail(f"{path}[{i}]", f"x must be in [{fmt_number(lo)}, {fmt_number(hi)}] (0 and road.width_m) (got {fmt_number(x)})")
            return None
        pts.append((y, x))
    return tuple(pts)


def _wall_x(pts: tuple, y: float, default: float) -> float:
    if not pts:
        return default
    ys = [p[0] for p in pts]
    xs = [p[1] for p in pts]
    if y <= ys[0]:
        return xs[0]
    if y >= ys[-1]:
        return xs[-1]
    for (y0, x0), (y1, x1) in zip(pts, pts[1:]):
        if y0 <= y <= y1:
            return x0 + (x1 - x0) * (y - y0) / (y1 - y0)
    return xs[-1]


def _road_walls(r: dict, width_m: float | None, car_w: float | None, chk: Checker) -> tuple[tuple, tuple]:
    if width_m is None:
        return (), ()
    left = _polyline(r["left"], "road.left", chk, 0.0, width_m) if "left" in r else ()
    right = _polyline(r["right"], "road.right", chk, 0.0, width_m) if "right" in r else ()
    if left is None or right is None:
        return (), ()
    if car_w is not None and (left or right):
        for y in sorted({p[0] for p in left} | {p[0] for p in right}):
            lx, rx = _wall_x(left, y, 0.0), _wall_x(right, y, width_m)
            if rx - lx <= car_w:
                chk.fail("road.right" if right else "road.left",
                         f"at y = {fmt_number(y)} m the road is {rx - lx:.3g} m wide, narrower than a car "
                         f"({fmt_number(car_w)} m)")
                break
    return left, right


def _obstacle(d: dict, path: str, chk: Checker, default_name: str) -> ObstacleSpec | None:
    name = d.get("name", default_name)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        chk.fail(f"{path}.name", f"must be a name of letters, digits, '_', '-' or '.' (got {show_value(name)})")
        return None
    x = chk.number(d, "x_m", path, ge=-1e5, le=1e5)
    y = chk.number(d, "y_m", path, ge=-1e7, le=1e7)
    shape = chk.choice(d, "shape", path, OBSTACLE_SHAPES, "circle")
    if shape == "circle":
        for key in ("width_m", "length_m"):
            if key in d:
                chk.fail(f"{path}.{key}", "applies to shape: box only (a circle takes radius_m)")
        r = chk.number(d, "radius_m", path, default=1.0, gt=0, le=1e3)
        if None in (x, y, r):
            return None
        return ObstacleSpec(name, x, y, "circle", r, 2 * r, 2 * r)
    if shape == "box":
        if "radius_m" in d:
            chk.fail(f"{path}.radius_m", "applies to shape: circle only (a box takes width_m and length_m)")
        w = chk.number(d, "width_m", path, default=2.0, gt=0, le=1e3)
        ln = chk.number(d, "length_m", path, default=2.0, gt=0, le=1e4)
        if None in (x, y, w, ln):
            return None
        return ObstacleSpec(name, x, y, "box", math.hypot(w, ln) / 2, w, ln)
    return None


_OBSTACLE_KEYS = ("name", "x_m", "y_m", "shape", "radius_m", "width_m", "length_m")
_EVENT_KEYS = {
    "set_x_f": ("cars", "level", "x_f"),
    "set_g_y": ("cars", "level", "g_m"),
    "set_g_x": ("cars", "level", "g_m"),
    "set_leader_speed": ("speed_mps", "ramp_s"),
    "lane_change": ("car", "to", "duration_s"),
    "add_obstacle": _OBSTACLE_KEYS,
    "remove_obstacle": ("name",),
}


def _obstacles(raw: Any, chk: Checker) -> list[ObstacleSpec]:
    if not isinstance(raw, list):
        chk.fail("obstacles", f"must be a list of obstacles (got {show_value(raw)})")
        return []
    out = []
    for i, item in enumerate(raw):
        path = f"obstacles[{i}]"
        d = chk.mapping(item, path, _OBSTACLE_KEYS, required=("x_m", "y_m"))
        if isinstance(item, dict):
            ob = _obstacle(d, path, chk, f"O{i}")
            if ob is not None:
                out.append(ob)
    return out


def _event_cars(d: dict, path: str, chk: Checker, ids: set[int], level_ids: list[list[int]] | None):
    """The cars an event names: ``cars: [ids]``, ``level: l`` or neither (all cars: ())."""
    if "cars" in d and "level" in d:
        chk.fail(f"{path}.level", "give either cars or level, not both")
        return None
    if "cars" in d:
        raw = d["cars"]
        if (not isinstance(raw, list) or not raw
                or any(isinstance(c, bool) or not isinstance(c, int) for c in raw)):
            chk.fail(f"{path}.cars", f"must be a non-empty list of car ids (got {show_value(raw)})")
            return None
        unknown = [c for c in raw if c not in ids]
        if unknown:
            chk.fail(f"{path}.cars", f"no car with id {', '.join(map(str, unknown))} in this scenario "
                     f"(car ids: {_id_ranges(ids)}){_boundary_hint(unknown, level_ids)}")
            return None
        if len(set(raw)) != len(raw):
            chk.fail(f"{path}.cars", f"names a car twice (got {show_value(raw)})")
            return None
        return tuple(raw)
    if "level" in d:
        if level_ids is None:
            chk.fail(f"{path}.level", "selects a formation level: this scenario lists explicit cars; use cars: [ids]")
            return None
        lvl = chk.number(d, "level", path, ge=1, le=len(level_ids), integer=True)
        return None if lvl is None else tuple(level_ids[lvl - 1])
    return ()


def _boundary_hint(unknown: list[int], level_ids: list[list[int]] | None) -> str:
    """'; 5 is level 2's boundary node' when an unknown id is a boundary node's number."""
    if not level_ids:
        return ""
    per = len(level_ids[0]) + 1
    notes = [f"{c} is level {(c - 1) // per + 1}'s boundary node, not a car" for c in unknown
             if c >= 1 and (c - 1) % per == 0 and (c - 1) // per < len(level_ids)]
    return ("; " + "; ".join(notes)) if notes else ""


def _id_ranges(ids: set[int]) -> str:
    s = sorted(ids)
    text = ", ".join(map(str, s[:12]))
    return text + (f", ... ({len(s)} cars)" if len(s) > 12 else "")


def _events(raw: Any, chk: Checker, duration_s: float | None, ids: set[int],
            level_ids: list[list[int]] | None, obstacles: list[ObstacleSpec]) -> list[EventSpec]:
    if not isinstance(raw, list):
        chk.fail("events", f"must be a list of events (got {show_value(raw)})")
        return []
    out: list[tuple[float, int, EventSpec]] = []
    for i, item in enumerate(raw):
        path = f"events[{i}]"
        if not isinstance(item, dict):
            chk.fail(path, f"must be a mapping with at_s, action and the action's keys (got {show_value(item)})")
            continue
        action = item.get("action")
        if action not in EVENT_ACTIONS:
            chk.fail(f"{path}.action", ("missing (required)" if action is None else f"unknown action {show_value(action)}")
                     + f" (allowed: {', '.join(EVENT_ACTIONS)})")
            continue
        d = chk.mapping(item, path, ("at_s", "action", *_EVENT_KEYS[action]), required=("at_s",))
        at_s = chk.number(d, "at_s", path, ge=0, le=1e7)
        if at_s is not None and duration_s is not None and at_s > duration_s:
            chk.fail(f"{path}.at_s", f"is after the end of the run (time.duration_s = {fmt_number(duration_s)}) "
                     f"(got {show_value(at_s)})")
            at_s = None
        line = chk.marks.line(path) or 0
        ev = None
        if action == "set_x_f":
            cars = _event_cars(d, path, chk, ids, level_ids)
            if cars == ():
                chk.fail(f"{path}.cars", "missing: give the cars (cars: [ids]) or a formation level (level: l)")
                cars = None
            vals = d.get("x_f")
            if cars is not None:
                if (not isinstance(vals, list) or len(vals) != len(cars)
                        or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                               for v in vals)):
                    chk.fail(f"{path}.x_f", f"must be a list of {len(cars)} finite numbers, one per car in "
                             f"ascending id order of {list(cars)} (got {show_value(vals)})")
                elif at_s is not None:
                    ev = EventSpec(at_s, action, line, cars=cars, values=tuple(float(v) for v in vals))
        elif action in ("set_g_y", "set_g_x"):
            cars = _event_cars(d, path, chk, ids, level_ids)
            g = chk.number(d, "g_m", path, ge=0, le=1e5)
            if None not in (cars, g, at_s):
                ev = EventSpec(at_s, action, line, cars=cars, g_m=g)
        elif action == "set_leader_speed":
            v = chk.number(d, "speed_mps", path, ge=0, le=100)
            ramp = chk.number(d, "ramp_s", path, default=0.0, ge=0, le=1e7)
            if None not in (v, ramp, at_s):
                ev = EventSpec(at_s, action, line, speed_mps=v, ramp_s=ramp)
        elif action == "lane_change":
            car = chk.number(d, "car", path, ge=1, lt=10**9, integer=True)
            if car is not None and car not in ids:
                chk.fail(f"{path}.car", f"no car with id {car} in this scenario (car ids: {_id_ranges(ids)})"
                         f"{_boundary_hint([car], level_ids)}")
                car = None
            dur = chk.number(d, "duration_s", path, gt=0, le=1e7)
            to = chk.mapping(d.get("to"), f"{path}.to", ("x_m", "level", "x_f"), required=("x_m",))
            if "to" not in d:
                chk.fail(f"{path}.to", "missing (required): the target {x_m, level (optional), x_f (optional)}")
            x_m = chk.number(to, "x_m", f"{path}.to", default=None, ge=0, le=1e5)
            lvl = chk.number(to, "level", f"{path}.to", default=None, ge=1, le=MAX_CARS, integer=True)
            xf = chk.number(to, "x_f", f"{path}.to", default=None, ge=-1e5, le=1e5)
            if at_s is not None and dur is not None and duration_s is not None and at_s + dur > duration_s:
                chk.fail(f"{path}.duration_s", f"the lane change ends at {fmt_number(at_s + dur)} s, after the end of the "
                         f"run (time.duration_s = {fmt_number(duration_s)}) (got {show_value(dur)})")
                dur = None
            if None not in (car, dur, x_m, at_s):
                ev = EventSpec(at_s, action, line, car=car, to_x_m=x_m, to_level=lvl, to_x_f=xf, duration_s=dur)
        elif action == "add_obstacle":
            ob = _obstacle(d, path, chk, f"event{i}")
            if ob is not None and at_s is not None:
                ev = EventSpec(at_s, action, line, obstacle=ob)
        elif action == "remove_obstacle":
            name = chk.text(d, "name", path)
            if name is not None and at_s is not None:
                ev = EventSpec(at_s, action, line, name=name)
        if ev is not None:
            out.append((ev.at_s, i, ev))
    out.sort(key=lambda t: (t[0], t[1]))
    events = [e for _, _, e in out]
    # Cross-event checks, in time order: obstacle names, overlapping lane changes.
    present = {o.name: "obstacles" for o in obstacles}
    if len(present) != len(obstacles):
        seen: set[str] = set()
        for i, o in enumerate(obstacles):
            if o.name in seen:
                chk.fail(f"obstacles[{i}].name", f"duplicate obstacle name {show_value(o.name)}")
            seen.add(o.name)
    index = {id(e): i for _, i, e in out}
    busy: dict[int, float] = {}
    ever = set(present)
    for ev in events:
        path = f"events[{index[id(ev)]}]"
        if ev.action == "add_obstacle":
            if ev.obstacle.name in ever:
                chk.fail(f"{path}.name", f"obstacle name {show_value(ev.obstacle.name)} is already used "
                         "(each obstacle needs its own name)")
            ever.add(ev.obstacle.name)
            present[ev.obstacle.name] = path
        elif ev.action == "remove_obstacle":
            if ev.name not in present:
                chk.fail(f"{path}.name", f"no obstacle named {show_value(ev.name)} is on the road at "
                         f"t = {fmt_number(ev.at_s)} s (present: {', '.join(sorted(present)) or 'none'})")
            else:
                del present[ev.name]
        elif ev.action == "lane_change":
            if ev.car in busy and ev.at_s < busy[ev.car]:
                chk.fail(f"{path}.at_s", f"car {ev.car} is still changing lanes until {fmt_number(busy[ev.car])} s "
                         f"(got {show_value(ev.at_s)})")
            busy[ev.car] = ev.end_s
    return events


def _check_geometry(scn: Scenario, chk: Checker) -> None:
    """Cross-field checks: cars on the road, no overlaps, stable integration."""
    half_w = scn.car.width_m / 2
    # The walls are built along the whole stretch of road the run covers (MAX_ROAD_M).
    gap_m = scn.laws.y.g_m / scn.laws.W
    if scn.formation is not None:
        ys, key = [0.0, scn.formation.levels * gap_m], "laws.W" if gap_m > MAX_ROAD_M else "formation.levels"
    else:
        ys, key = [c.y_m for c in scn.cars] or [0.0], "cars"
    if scn.leader.y_m is not None:
        ys.append(scn.leader.y_m)
        key = "leader.y_m" if key == "cars" and scn.leader.y_m in (min(ys), max(ys)) else key
    key = "laws.W" if not gap_m <= MAX_ROAD_M else key
    span_m = max(ys) - min(ys) + gap_m
    if not span_m <= MAX_ROAD_M:
        chk.fail(key, f"the formation and its leader span {span_m:.3g} m of road (level gap g_y/W = "
                 f"{gap_m:.3g} m); at most {MAX_ROAD_M:.0e} m is supported")
        return
    if scn.car.width_m >= scn.road.width_m:
        chk.fail("car.width_m", f"must be narrower than road.width_m={fmt_number(scn.road.width_m)} (got {show_value(scn.car.width_m)})")
    for i, car in enumerate(scn.cars):
        if not (half_w <= car.x_m <= scn.road.width_m - half_w):
            chk.fail(f"cars[{i}].x_m", f"car {car.id} is off the road: must be in "
                     f"[{fmt_number(half_w)}, {fmt_number(scn.road.width_m - half_w)}] (got {show_value(car.x_m)})")
    if scn.cars:
        import numpy as np

        xy = np.array([(c.x_m, c.y_m) for c in scn.cars])
        order = np.lexsort((xy[:, 0], xy[:, 1]))
        # Overlap check on sorted y: only neighbours within one car length can touch.
        ys = xy[order, 1]
        for a in range(len(order)):
            b = a + 1
            while b < len(order) and ys[b] - ys[a] < scn.car.length_m:
                i, j = order[a], order[b]
                if abs(xy[i, 0] - xy[j, 0]) < scn.car.width_m:
                    chk.fail(f"cars[{j}]", f"car {scn.cars[j].id} overlaps car {scn.cars[i].id} at the start")
                b += 1
            if len(chk.problems) > 20:
                break
    if scn.formation is not None:
        f = scn.formation
        gap = scn.laws.y.g_m / scn.laws.W
        if scn.formation.levels > 1 and gap - 2 * f.jitter_m < scn.car.length_m:
            chk.fail("laws.y.g_m", f"level gap g_y/W = {gap:.3g} m leaves no room for cars of length "
                     f"{fmt_number(scn.car.length_m)} m with jitter {fmt_number(f.jitter_m)} m")
        for lvl, row in enumerate(f.x_f):
            xs = sorted(scn.laws.x.g_m * v for v in row)
            if xs[0] - f.jitter_m < half_w or xs[-1] + f.jitter_m > scn.road.width_m - half_w:
                chk.fail("formation.x_f", f"level {lvl + 1} puts cars at x = {xs[0]:.3g}..{xs[-1]:.3g} m "
                         f"(±{fmt_number(f.jitter_m)} jitter), off a road of width {fmt_number(scn.road.width_m)} m")
                break
            if any(b - a - 2 * f.jitter_m < scn.car.width_m for a, b in zip(xs, xs[1:])):
                chk.fail("formation.x_f", f"level {lvl + 1}: cars closer than a car width ({fmt_number(scn.car.width_m)} m) "
                         "once jitter is applied")
                break
    # Explicit Euler-like stability of the discrete law: each car's pole pair
    # must stay well inside the unit circle (limits documented in README).
    dt = scn.time.dt_s
    for axis in ("y", "x"):
        law = getattr(scn.laws, axis)
        W = scn.laws.W
        if law.b * W * dt > 1.0:
            chk.fail(f"laws.{axis}.b", f"b*W*dt = {law.b * W * dt:.3g} must be <= 1 for a stable "
                     f"integration at dt_s={fmt_number(dt)}: use b <= {1.0 / (W * dt):.4g} or time.dt_s <= "
                     f"{1.0 / (law.b * W):.4g} (got b={show_value(law.b)})")
        if law.k * W * dt * dt > 0.5:
            chk.fail(f"laws.{axis}.k", f"k*W*dt^2 = {law.k * W * dt * dt:.3g} must be <= 0.5 for a "
                     f"stable integration at dt_s={fmt_number(dt)}: use k <= {0.5 / (W * dt * dt):.4g} or time.dt_s <= "
                     f"{math.sqrt(0.5 / (law.k * W)):.4g} (got k={show_value(law.k)})")


# --------------------------------------------------------------------------
# graphs: fixed influence graphs; impulses: periodic state-dependent jumps
# --------------------------------------------------------------------------


_NODE_ID = re.compile(r"^(B|BR|O)([0-9]+)$")


def _graphs(raw: Any, chk: Checker, ids: set[int], boundary: str | None, n_obstacles: int) -> GraphsSpec | None:
    g = chk.mapping(raw, "graphs", ("y", "x"))
    if not isinstance(raw, dict):
        return None
    out = {}
    n_cars = len(ids)
    for axis in ("y", "x"):
        if axis not in g:
            continue
        path = f"graphs.{axis}"
        a = chk.mapping(g[axis], path, ("edges", "normalize"), required=("edges",))
        normalize = a.get("normalize", False)
        if not isinstance(normalize, bool):
            chk.fail(f"{path}.normalize", f"must be true or false (got {show_value(normalize)})")
        edges_raw = a.get("edges")
        if not isinstance(edges_raw, list) or not edges_raw:
            chk.fail(f"{path}.edges", f"must be a non-empty list of [source, target, weight] (got {show_value(edges_raw)})")
            continue
        edges, seen, ok = [], set(), True
        for i, e in enumerate(edges_raw):
            ep = f"{path}.edges[{i}]"
            if not isinstance(e, list) or len(e) not in (2, 3):
                chk.fail(ep, f"must be [source, target] or [source, target, weight] (got {show_value(e)})")
                ok = False
                continue
            src, tgt = e[0], e[1]
            w = e[2] if len(e) == 3 else 1.0
            allowed = ("car ids, 0 (the leader) or O<i>" if axis == "y" else
                       "car ids, B<l>" + (", BR<l>" if boundary == "both" else "") + " or O<i>")
            good_src = False
            if isinstance(src, int) and not isinstance(src, bool):
                good_src = src in ids or (src == 0 and axis == "y")
            elif isinstance(src, str) and (m := _NODE_ID.match(src)):
                kind, num = m.group(1), int(m.group(2))
                good_src = ((kind == "O" and num < n_obstacles)
                            or (axis == "x" and kind == "B" and boundary in ("left", "both") and 1 <= num <= n_cars)
                            or (axis == "x" and kind == "BR" and boundary == "both" and 1 <= num <= n_cars))
            if not good_src:
                chk.fail(ep, f"source {show_value(src)} is not a node of the {axis.upper()} graph (allowed: {allowed})")
                ok = False
            if isinstance(tgt, bool) or not isinstance(tgt, int) or tgt not in ids:
                chk.fail(ep, f"target {show_value(tgt)} is not a car id (targets are cars)")
                ok = False
                continue
            if src == tgt:
                chk.fail(ep, f"self-loop on car {tgt} (a car cannot influence itself)")
                ok = False
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
                chk.fail(ep, f"weight must be a number > 0 (got {show_value(w)})")
                ok = False
            if (src, tgt) in seen:
                chk.fail(ep, f"duplicate edge {src} -> {tgt}")
                ok = False
            seen.add((src, tgt))
            edges.append((src, tgt, float(w) if isinstance(w, (int, float)) else 1.0))
        if ok:
            has_in = {t for _, t, _ in edges}
            missing = sorted(ids - has_in)
            if missing:
                chk.fail(f"{path}.edges", f"cars {', '.join(map(str, missing[:10]))} have no in-neighbour: the law "
                         "needs every car's in-weight > 0 (eq. (2)/(4) would leave them without a reference)")
                ok = False
        if ok and isinstance(normalize, bool):
            out[axis] = FixedGraphSpec(tuple(edges), normalize)
    return GraphsSpec(**out)


def _impulses(raw: Any, chk: Checker, duration_s: float | None) -> ImpulseSpec | None:
    d = chk.mapping(raw, "impulses", ("rotate_y",), required=("rotate_y",))
    if not isinstance(raw, dict) or "rotate_y" not in d:
        return None
    p = "impulses.rotate_y"
    r = chk.mapping(d["rotate_y"], p, ("angle_deg", "every_s", "from_s", "until_s"), required=("angle_deg", "every_s"))
    angle = chk.number(r, "angle_deg", p, ge=-360, le=360)
    every = chk.number(r, "every_s", p, gt=0, le=1e7)
    start = chk.number(r, "from_s", p, default=0.0, ge=0, le=1e7)
    until = chk.number(r, "until_s", p, default=duration_s if duration_s is not None else 1e7, ge=0, le=1e7)
    if None in (angle, every, start, until):
        return None
    return ImpulseSpec(angle, every, start, until)


# --------------------------------------------------------------------------
# Entry points
# --------------------------------------------------------------------------


def _apply_override(data: dict, path: str, raw: str, chk_where: str) -> None:
    value = parse_value(raw)
    keys = path.split(".")
    if not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", k) for k in keys):
        raise ScenarioError([f"--set {path}={raw}: expected KEY.PATH=VALUE with a dotted key path"])
    node = data
    for key in keys[:-1]:
        nxt = node.get(key) if isinstance(node, dict) else None
        if nxt is None:
            nxt = {}
            node[key] = nxt
        if not isinstance(nxt, dict):
            raise ScenarioError([f"--set {path}={raw}: {key} in {chk_where} is not a mapping"])
        node = nxt
    node[keys[-1]] = value


def parse_scenario(text: str, source: str = "<string>", overrides: list[str] | tuple = ()) -> Scenario:
    """Parse and validate scenario text; raise :class:`ScenarioError` listing every problem."""
    data, marks = load_yaml(text, source)
    set_keys: dict[str, str] = {}
    pairs = []
    for item in overrides:
        if "=" not in item:
            raise ScenarioError([f"--set {item}: expected KEY=VALUE (for example laws.y.b=0.8)"])
        key, raw = item.split("=", 1)
        key = key.strip()
        if isinstance(data, dict):
            _apply_override(data, key, raw, source)
        set_keys[key] = raw
        pairs.append((key, raw))
    chk = Checker(source, marks, set_keys)
    scn = _validate(data, chk, source, text, tuple(pairs))
    if scn is None:
        raise ScenarioError(chk.problems)
    return scn


def load_scenario(path: str | Path, overrides: list[str] | tuple = ()) -> Scenario:
    """Read a scenario file; errors name the file, the line, the key and the value."""
    p = Path(path)
    if str(path).endswith(".sweep.yaml"):  # sandbox.sweep.runner.is_sweep_file
        raise ScenarioError([f"{path}: this is a sweep file, not a scenario: run it with `laneless sweep {path}`"])
    text = read_text(p)
    return parse_scenario(text, str(path), overrides)


def load_sweep(path: str | Path, validate: Callable[[Any, Checker, str, str], Any]) -> Any:
    """Read a sweep file (issue 8) with the scenario files' YAML rules.

    ``validate(data, checker, source, text)`` (``sandbox.sweep.runner`` owns the
    sweep schema) reads the plain data through the checker and returns the
    frozen sweep; every problem is raised together, as for scenarios.
    """
    p = Path(path)
    text = read_text(p)
    data, marks = load_yaml(text, str(path))
    chk = Checker(str(path), marks, {})
    result = validate(data, chk, str(path), text)
    if chk.problems or result is None:
        raise ScenarioError(chk.problems or [f"{path}: not a valid sweep file"])
    return result

