"""``obstacles:`` (on the road from the start) and ``events:`` (scripted, in time order), with the
cross-event checks: obstacle names, the cars an event names, overlapping lane changes.

Each event class is checked through its entry of :data:`CHECKS` (its parser, its cross-event check,
whether it must end inside the run), found by the class the ``action:`` names: no branch on the name."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, NamedTuple

from sandbox.io.checker import Checker, Keys, fmt_number, is_finite_number, show_value
from sandbox.io.schema import EVENT, NAME_PATTERN, OBSTACLE
from sandbox.spec.scenario import (
    EVENT_CLASSES,
    AddObstacle,
    BoxObstacle,
    CircleObstacle,
    Event,
    EventSpec,
    LaneChange,
    ObstacleSpec,
    RemoveObstacle,
    SetGX,
    SetGY,
    SetLeaderSpeed,
    SetXF,
)

__all__ = ["CHECKS", "Check", "OpenRoadIds", "events", "obstacles"]


def _obstacle(d: dict, path: str, chk: Checker, default_name: str, spec=OBSTACLE) -> ObstacleSpec | None:
    name = d.get("name", default_name)
    if not isinstance(name, str) or not re.fullmatch(NAME_PATTERN, name):
        chk.fail(f"{path}.name", f"must be a name of letters, digits, '_', '-' or '.' (got {show_value(name)})")
        return None
    x = chk.value(d, spec, "x_m", path)
    y = chk.value(d, spec, "y_m", path)
    shape = chk.value(d, spec, "shape", path)
    if shape == "circle":
        for key in ("width_m", "length_m"):
            if key in d:
                chk.fail(f"{path}.{key}", "applies to shape: box only (a circle takes radius_m)")
        r = chk.value(d, spec, "radius_m", path)
        if None in (x, y, r):
            return None
        return CircleObstacle(name=name, x_m=x, y_m=y, radius_m=r)
    if shape == "box":
        if "radius_m" in d:
            chk.fail(f"{path}.radius_m", "applies to shape: circle only (a box takes width_m and length_m)")
        w = chk.value(d, spec, "width_m", path)
        ln = chk.value(d, spec, "length_m", path)
        if None in (x, y, w, ln):
            return None
        return BoxObstacle(name=name, x_m=x, y_m=y, width_m=w, length_m=ln)
    return None


def obstacles(raw: Any, chk: Checker) -> list[ObstacleSpec]:
    if not isinstance(raw, list):
        chk.fail("obstacles", f"must be a list of obstacles (got {show_value(raw)})")
        return []
    out = []
    for i, item in enumerate(raw):
        path = f"obstacles[{i}]"
        d = chk.keys(item, path, OBSTACLE)
        if isinstance(item, dict):
            ob = _obstacle(d, path, chk, f"O{i}")
            if ob is not None:
                out.append(ob)
    return out


class OpenRoadIds(frozenset):
    """The car ids an event on an open road may name: the cars on the road at the start and every id above them
    (the cars that enter are numbered from the largest scenario id + 1; whether such a car is on the road when
    the event fires is known only then: the run says so in its event log)."""

    def __contains__(self, car) -> bool:
        top = max(self, default=0)
        return frozenset.__contains__(self, car) or (isinstance(car, int) and car > top)


def _event_cars(d: dict, path: str, chk: Checker, ids: set[int], level_ids: list[list[int]] | None,
                spec) -> tuple[int, ...] | None:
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
        lvl = chk.value(d, spec, "level", path, le=len(level_ids))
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


class _Raw(NamedTuple):
    """One event's mapping as read, with what its class's parser needs."""

    d: dict
    path: str
    index: int
    chk: Checker
    spec: Keys
    """The schema of this action's keys."""
    at_s: float | None
    """Its time (None: reported as a problem)."""
    line: int
    duration_s: float | None
    """The run's length, when an event must lie inside it (None: not checked here)."""
    ids: set[int]
    level_ids: list[list[int]] | None

    def value(self, key: str):
        return self.chk.value(self.d, self.spec, key, self.path)

    def cars(self) -> tuple[int, ...] | None:
        return _event_cars(self.d, self.path, self.chk, self.ids, self.level_ids, self.spec)


def _set_x_f(cls, r: _Raw) -> SetXF | None:
    cars = r.cars()
    if cars == ():
        r.chk.fail(f"{r.path}.cars", "missing: give the cars (cars: [ids]) or a formation level (level: l)")
        return None
    vals = r.d.get("x_f")
    if cars is not None:
        if not isinstance(vals, list) or len(vals) != len(cars) or not all(is_finite_number(v) for v in vals):
            r.chk.fail(f"{r.path}.x_f", f"must be a list of {len(cars)} finite numbers, one per car in "
                       f"ascending id order of {list(cars)} (got {show_value(vals)})")
        elif r.at_s is not None:
            return cls(at_s=r.at_s, line=r.line, cars=cars, values=tuple(float(v) for v in vals))
    return None


def _set_g(cls, r: _Raw) -> SetGY | SetGX | None:
    cars = r.cars()
    g = r.value("g_m")
    return cls(at_s=r.at_s, line=r.line, cars=cars, g_m=g) if None not in (cars, g, r.at_s) else None


def _set_leader_speed(cls, r: _Raw) -> SetLeaderSpeed | None:
    v = r.value("speed_mps")
    ramp = r.value("ramp_s")
    return cls(at_s=r.at_s, line=r.line, speed_mps=v, ramp_s=ramp) if None not in (v, ramp, r.at_s) else None


def _lane_change(cls, r: _Raw) -> LaneChange | None:
    path, chk, d = r.path, r.chk, r.d
    car = r.value("car")
    if car is not None and car not in r.ids:
        chk.fail(f"{path}.car", f"no car with id {car} in this scenario (car ids: {_id_ranges(r.ids)})"
                 f"{_boundary_hint([car], r.level_ids)}")
        car = None
    dur = r.value("duration_s")
    target = r.spec["to"]
    to = chk.keys(d.get("to"), f"{path}.to", target)
    if "to" not in d:
        chk.fail(f"{path}.to", "missing (required): the target {x_m, level (optional), x_f (optional)}")
    x_m, lvl, xf = (chk.value(to, target, key, f"{path}.to") for key in ("x_m", "level", "x_f"))
    at_s, end = r.at_s, r.duration_s
    if at_s is not None and dur is not None and end is not None and at_s + dur > end:
        chk.fail(f"{path}.duration_s", f"the lane change ends at {fmt_number(at_s + dur)} s, after the end of the "
                 f"run (time.duration_s = {fmt_number(end)}) (got {show_value(dur)})")
        dur = None
    if None in (car, dur, x_m, at_s):
        return None
    return cls(at_s=at_s, line=r.line, car=car, to_x_m=x_m, to_level=lvl, to_x_f=xf, duration_s=dur)


def _add_obstacle(cls, r: _Raw) -> AddObstacle | None:
    ob = _obstacle(r.d, r.path, r.chk, f"event{r.index}", r.spec)
    return cls(at_s=r.at_s, line=r.line, obstacle=ob) if ob is not None and r.at_s is not None else None


def _remove_obstacle(cls, r: _Raw) -> RemoveObstacle | None:
    name = r.value("name")
    return cls(at_s=r.at_s, line=r.line, name=name) if name is not None and r.at_s is not None else None


class _Road:
    """What the cross-event checks carry along the events in time order."""

    def __init__(self, obstacles: list[ObstacleSpec]):
        self.present = {o.name: "obstacles" for o in obstacles}
        """Obstacle name -> where it came from, for those on the road."""
        self.ever = set(self.present)
        """Every obstacle name used so far."""
        self.busy: dict[int, float] = {}
        """Car id -> when its latest lane change ends [s]."""


def _seq_add_obstacle(ev: AddObstacle, path: str, road: _Road, chk: Checker) -> None:
    if ev.obstacle.name in road.ever:
        chk.fail(f"{path}.name", f"obstacle name {show_value(ev.obstacle.name)} is already used "
                 "(each obstacle needs its own name)")
    road.ever.add(ev.obstacle.name)
    road.present[ev.obstacle.name] = path


def _seq_remove_obstacle(ev: RemoveObstacle, path: str, road: _Road, chk: Checker) -> None:
    if ev.name not in road.present:
        chk.fail(f"{path}.name", f"no obstacle named {show_value(ev.name)} is on the road at "
                 f"t = {fmt_number(ev.at_s)} s (present: {', '.join(sorted(road.present)) or 'none'})")
    else:
        del road.present[ev.name]


def _seq_lane_change(ev: LaneChange, path: str, road: _Road, chk: Checker) -> None:
    if ev.car in road.busy and ev.at_s < road.busy[ev.car]:
        chk.fail(f"{path}.at_s", f"car {ev.car} is still changing lanes until {fmt_number(road.busy[ev.car])} s "
                 f"(got {show_value(ev.at_s)})")
    road.busy[ev.car] = ev.end_s


class Check(NamedTuple):
    """How an event class is validated (the validation's entry for it)."""

    parse: Callable[[type, _Raw], Event | None]
    """The event from its keys, or None (its problems reported)."""
    sequence: Callable[[Event, str, _Road, Checker], None] | None = None
    """The cross-event check, in time order (obstacle names, overlapping lane changes)."""
    ends_in_run: bool = False
    """It must end, not only start, before the end of the run (else ``--duration`` drops it)."""


#: Each event class's check: the one place validation tells the actions apart.
CHECKS: dict[type[Event], Check] = {
    SetXF: Check(_set_x_f),
    SetGY: Check(_set_g),
    SetGX: Check(_set_g),
    SetLeaderSpeed: Check(_set_leader_speed),
    LaneChange: Check(_lane_change, _seq_lane_change, ends_in_run=True),
    AddObstacle: Check(_add_obstacle, _seq_add_obstacle),
    RemoveObstacle: Check(_remove_obstacle, _seq_remove_obstacle),
}


def _event(i: int, item: dict, chk: Checker, duration_s: float | None, ids: set[int],
           level_ids: list[list[int]] | None) -> EventSpec | None:
    """One event, or None (its problems reported)."""
    path = f"events[{i}]"
    action = item.get("action")
    if not isinstance(action, str) or action not in EVENT_CLASSES:
        chk.fail(f"{path}.action", ("missing (required)" if action is None else f"unknown action {show_value(action)}")
                 + f" (allowed: {', '.join(EVENT_CLASSES)})")
        return None
    spec = EVENT.variants[action]
    d = chk.keys(item, path, spec)
    at_s = chk.value(d, spec, "at_s", path)
    if at_s is not None and duration_s is not None and at_s > duration_s:
        chk.fail(f"{path}.at_s", f"is after the end of the run (time.duration_s = {fmt_number(duration_s)}) "
                 f"(got {show_value(at_s)})")
        at_s = None
    cls = EVENT_CLASSES[action]
    raw = _Raw(d, path, i, chk, spec, at_s, chk.marks.line(path) or 0, duration_s, ids, level_ids)
    return CHECKS[cls].parse(cls, raw)


def events(raw: Any, chk: Checker, duration_s: float | None, ids: set[int],
           level_ids: list[list[int]] | None, obstacles: list[ObstacleSpec]) -> tuple[list[EventSpec], list[EventSpec]]:
    """The events in time order, and those dropped because ``--set time.duration_s`` (``--duration``)
    ends the run before they happen (a lane change: before it ends), each with a warning; in the file
    itself an event after the end is an error."""
    if not isinstance(raw, list):
        chk.fail("events", f"must be a list of events (got {show_value(raw)})")
        return [], []
    cut = duration_s if "time.duration_s" in chk.set_keys else None
    out: list[tuple[float, int, EventSpec]] = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            chk.fail(f"events[{i}]", f"must be a mapping with at_s, action and the action's keys (got {show_value(item)})")
            continue
        ev = _event(i, item, chk, None if cut is not None else duration_s, ids, level_ids)
        if ev is not None:
            out.append((ev.at_s, i, ev))
    out.sort(key=lambda t: (t[0], t[1]))
    dropped = []
    if cut is not None:
        kept = []
        for t in out:
            ev = t[2]
            must_end = CHECKS[type(ev)].ends_in_run
            if (ev.end_s if must_end else ev.at_s) > cut:
                when = (f"ends at {fmt_number(ev.end_s)} s" if must_end and ev.at_s <= cut
                        else f"is at {fmt_number(ev.at_s)} s")
                chk.warn(f"events[{t[1]}]", f"{ev.action} {when}, after the end of the run (time.duration_s = "
                         f"{fmt_number(cut)} from --set or --duration): dropped")
                dropped.append(ev)
            else:
                kept.append(t)
        out = kept
    _check_sequence(out, chk, obstacles)
    return [e for _, _, e in out], dropped


def _check_sequence(out: list[tuple[float, int, EventSpec]], chk: Checker, obstacles: list[ObstacleSpec]) -> None:
    """Cross-event checks, in time order: obstacle names, overlapping lane changes."""
    if len({o.name for o in obstacles}) != len(obstacles):
        seen: set[str] = set()
        for i, o in enumerate(obstacles):
            if o.name in seen:
                chk.fail(f"obstacles[{i}].name", f"duplicate obstacle name {show_value(o.name)}")
            seen.add(o.name)
    road = _Road(obstacles)
    for _, index, ev in out:
        seq = CHECKS[type(ev)].sequence
        if seq is not None:
            seq(ev, f"events[{index}]", road, chk)
