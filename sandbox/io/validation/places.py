"""Where things are, checked against the walls at their y before anything runs.

Each check uses the wall lines (:func:`sandbox.model.road.road_geometry`, constant beyond their ends)
over the whole length a body covers, not only at its centre:

* **cars at the start**: every explicit car, and every formation slot with its jitter (x and y
  within +-``formation.jitter_m``), lies between the walls;
* **obstacles** (``obstacles:`` and ``add_obstacle``) lie between the walls at their y, and the
  obstacles on the road at t = 0 overlap no car's start (two cars may not overlap either);
* **lane changes**: ``to.level`` is a level the formation has (or the one behind its last), the
  move is one the run can drive (the speed guard stops a car faster than
  ``max(50, 20 (v_top + 1))`` m/s), and ``to.x_m`` keeps the car between the walls at the y
  where the lane change ends;
* **set_x_f targets**: each named car's new lateral equilibrium ``left wall + g_x x_f`` keeps it
  between the walls at its y at ``at_s``.

A car's y at a time is estimated from the leader: it keeps its initial offset from the leader,
whose position follows ``leader.speed_mps`` and the ``set_leader_speed`` events exactly.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sandbox.io.checker import Checker, fmt_number, show_value
from sandbox.model.road import RoadGeometry, road_geometry
from sandbox.model.vehicles import fleet_car_ids, fleet_for
from sandbox.spec.scenario import Scenario, formation_car_ids

__all__ = ["check_cars_on_road", "check_places"]


class _Car(NamedTuple):
    id: int
    x_m: float
    y_m: float
    jitter_m: float
    path: str
    half_w: float
    """Half the body's width [m] (its vehicle class's, or car.width_m's)."""
    half_l: float


def _half_sizes(scn: Scenario) -> dict[int, tuple[float, float]]:
    """Car id -> (half width, half length) of its body [m]."""
    fleet = fleet_for(scn)
    ids = fleet_car_ids(scn).tolist()
    if fleet is None:
        return dict.fromkeys(ids, (scn.car.width_m / 2, scn.car.length_m / 2))
    return {i: (float(w) / 2, float(le) / 2) for i, w, le in zip(ids, fleet.width_m, fleet.length_m)}


def _cars(scn: Scenario) -> list[_Car]:
    """Every car's start (a formation slot as :mod:`sandbox.run.initial` places it, before jitter)."""
    half = _half_sizes(scn)
    if scn.formation is None:
        return [_Car(c.id, c.x_m, c.y_m, 0.0, f"cars[{i}]", *half[c.id]) for i, c in enumerate(scn.cars)]
    f = scn.formation
    gap = scn.laws.y.g_m / scn.laws.W
    out = []
    for lvl, ids in enumerate(formation_car_ids(f.levels, f.per_level), start=1):
        for cid, xf in zip(ids, sorted(f.x_f[lvl - 1])):
            out.append(_Car(cid, scn.laws.x.g_m * xf, (f.levels - lvl) * gap + scn.car.length_m, f.jitter_m,
                            "formation.x_f", *half[cid]))
    return out


def _leader_y0(scn: Scenario, cars: list[_Car]) -> float:
    gap = scn.laws.y.g_m / scn.laws.W
    if scn.leader.y_m is not None:
        return scn.leader.y_m
    return max((c.y_m for c in cars), default=0.0) + gap


def _leader_travel(scn: Scenario, t_s: float) -> float:
    """How far the leader has gone at ``t_s`` [m] (v0 and every set_leader_speed, ramps linear)."""
    v, t, dist = scn.leader.speed_mps, 0.0, 0.0
    ramp: tuple[float, float, float, float] | None = None  # t0, t1, v0, v1

    def speed(at: float) -> float:
        if ramp is None or at <= ramp[0]:
            return v
        if at >= ramp[1]:
            return ramp[3]
        return ramp[2] + (ramp[3] - ramp[2]) * (at - ramp[0]) / (ramp[1] - ramp[0])

    def advance(to: float) -> None:
        nonlocal t, dist
        to = min(to, t_s)
        if to <= t:
            return
        points = [t, to] + ([p for p in ramp[:2] if t < p < to] if ramp else [])
        points.sort()
        dist += sum((b - a) * (speed(a) + speed(b)) / 2 for a, b in zip(points, points[1:]))
        t = to

    for ev in scn.events:
        if ev.action != "set_leader_speed":
            continue
        advance(ev.at_s)
        v = speed(ev.at_s)
        ramp = (ev.at_s, ev.at_s + ev.ramp_s, v, ev.speed_mps) if ev.ramp_s > 0 else None
        if ramp is None:
            v = ev.speed_mps
    advance(t_s)
    return dist


def _span(road: RoadGeometry, y_lo: float, y_hi: float) -> tuple[float, float]:
    """The left wall's largest x and the right wall's smallest x over ``[y_lo, y_hi]`` [m]."""
    out = []
    for ys, xs, pick in ((road.left_y_m, road.left_x_m, max), (road.right_y_m, road.right_x_m, min)):
        ends = np.interp([y_lo, y_hi], ys, xs)
        i0, i1 = np.searchsorted(ys, y_lo, "right"), np.searchsorted(ys, y_hi, "left")
        inner = xs[i0:i1]
        out.append(float(pick(pick(ends), pick(inner)) if inner.size else pick(ends)))
    return out[0], out[1]


def _walls_text(road: RoadGeometry, lo: float, hi: float, y_lo: float, y_hi: float) -> str:
    if road.straight:
        return ""
    where = f"y = {y_lo:.4g}" if y_hi - y_lo < 1e-9 else f"y = {y_lo:.4g}..{y_hi:.4g}"
    return f" (at {where} m the walls are at x = {lo:.4g} and {hi:.4g} m)"


def check_places(scn: Scenario, chk: Checker) -> None:
    """The checks of the module's description other than :func:`check_cars_on_road`, into ``chk.problems``."""
    road = road_geometry(scn.road.width_m, scn.road.left, scn.road.right)
    cars = _cars(scn)
    index = {chk.marks.line(f"events[{i}]"): i for i in range(len(scn.events))}
    obstacles = [(f"obstacles[{i}]", o, 0.0) for i, o in enumerate(scn.obstacles)]
    obstacles += [(f"events[{index[e.line]}]" if e.line in index else "events", e.obstacle, e.at_s)
                  for e in scn.events if e.action == "add_obstacle"]
    for path, ob, at_s in obstacles:
        if ob.shape == "circle":
            hx = hy = ob.radius_m
        else:
            hx, hy = ob.width_m / 2, ob.length_m / 2
        lo, hi = _span(road, ob.y_m - hy, ob.y_m + hy)
        if not (lo <= ob.x_m - hx and ob.x_m + hx <= hi):
            chk.fail(f"{path}.x_m", f"obstacle {ob.name} is off the road: its body must lie between the walls, "
                     f"x_m in [{fmt_number(lo + hx)}, {fmt_number(hi - hx)}]"
                     f"{_walls_text(road, lo, hi, ob.y_m - hy, ob.y_m + hy)} (got {show_value(ob.x_m)})")
            continue
        if at_s == 0.0:
            for car in cars:
                if _overlaps(ob, car, car.half_w, car.half_l):
                    what = "car" if scn.formation is None else "the slot of car"
                    jit = f" (with jitter {fmt_number(car.jitter_m)} m)" if car.jitter_m else ""
                    chk.fail(f"{path}", f"obstacle {ob.name} overlaps {what} {car.id}{jit} at the start")
                    break
    _events(scn, chk, road, cars, index)


def check_cars_on_road(scn: Scenario, chk: Checker) -> None:
    """Every car's start between the walls at its y (called with the other checks of the cars'
    start, by :func:`sandbox.io.validation.geometry.check_geometry`)."""
    road = road_geometry(scn.road.width_m, scn.road.left, scn.road.right)
    cars = _cars(scn)
    if scn.formation is not None and road.straight and road.left_x_m[0] == 0.0 and road.right_x_m[0] == road.width_m:
        return  # walls at 0 and width_m: geometry.check_geometry's formation.x_f check says it per level
    for car in cars:
        j, half_w, half_l = car.jitter_m, car.half_w, car.half_l
        lo, hi = _span(road, car.y_m - j - half_l, car.y_m + j + half_l)
        if lo + half_w <= car.x_m - j and car.x_m + j <= hi - half_w:
            continue
        if scn.formation is None:
            chk.fail(f"{car.path}.x_m", f"car {car.id} is off the road: must be in [{fmt_number(lo + half_w)}, "
                     f"{fmt_number(hi - half_w)}]{_walls_text(road, lo, hi, car.y_m - half_l, car.y_m + half_l)} "
                     f"(got {show_value(car.x_m)})")
        else:
            chk.fail("formation.x_f", f"car {car.id} starts off the road: x = {car.x_m:.4g} m "
                     f"(±{fmt_number(j)} jitter) at y = {car.y_m:.4g} m, where the walls leave x in "
                     f"[{lo + half_w:.4g}, {hi - half_w:.4g}] m for a car's centre")
            return


def _overlaps(ob, car: _Car, half_w: float, half_l: float) -> bool:
    """Whether the obstacle can touch the car's body anywhere its jitter can put it."""
    hx, hy = half_w + car.jitter_m, half_l + car.jitter_m
    dx, dy = abs(ob.x_m - car.x_m), abs(ob.y_m - car.y_m)
    if ob.shape == "box":
        return dx < hx + ob.width_m / 2 and dy < hy + ob.length_m / 2
    ex, ey = max(dx - hx, 0.0), max(dy - hy, 0.0)
    return math.hypot(ex, ey) < ob.radius_m


def g_x_at(scn: Scenario, car: int, t_s: float) -> float:
    """The car's g_x at ``t_s``: laws.x.g_m, then every set_g_x up to ``t_s`` in time order."""
    g = scn.laws.x.g_m
    for ev in scn.events:
        if ev.action == "set_g_x" and ev.at_s <= t_s and (not ev.cars or car in ev.cars):
            g = ev.g_m
    return g


def _events(scn: Scenario, chk: Checker, road: RoadGeometry, cars: list[_Car], index: dict) -> None:
    by_id = {c.id: c for c in cars}
    leader0 = _leader_y0(scn, cars)
    gap = scn.laws.y.g_m / scn.laws.W
    top = max([scn.leader.speed_mps] + [e.speed_mps for e in scn.events if e.action == "set_leader_speed"])
    max_speed = max(50.0, 20.0 * (top + 1.0))
    for ev in scn.events:
        path = f"events[{index[ev.line]}]" if ev.line in index else "events"
        if ev.action == "lane_change":
            if ev.car not in by_id:  # an open road: a car that enters later (the run checks it when it fires)
                continue
            car = by_id[ev.car]
            half_w = car.half_w
            r0 = car.y_m - leader0
            if ev.to_level is not None and scn.formation is not None and ev.to_level > scn.formation.levels + 1:
                chk.fail(f"{path}.to.level", f"must be <= {scn.formation.levels + 1} (the formation's "
                         f"{scn.formation.levels} levels, or one behind the last) (got {ev.to_level})")
                continue
            r1 = -ev.to_level * gap if ev.to_level is not None else r0
            y_end = leader0 + _leader_travel(scn, ev.end_s) + r1
            dy, dx = abs(r1 - r0), abs(ev.to_x_m - car.x_m)
            need = max(dy, dx) / ev.duration_s
            if need + top > max_speed:
                key = "to.level" if dy >= dx else "to.x_m"
                chk.fail(f"{path}.{key}", f"car {ev.car} would move {max(dy, dx):.4g} m in {fmt_number(ev.duration_s)} s "
                         f"({need:.3g} m/s on top of the leader's {fmt_number(top)} m/s), faster than the run's "
                         f"speed guard ({max_speed:g} m/s) allows; give a longer duration_s (got "
                         f"{show_value(ev.to_level if key == 'to.level' else ev.to_x_m)})")
                continue
            lo, hi = _span(road, y_end - car.half_l, y_end + car.half_l)
            if not lo + half_w <= ev.to_x_m <= hi - half_w:
                chk.fail(f"{path}.to.x_m", f"car {ev.car}'s lane change ends off the road: x_m must be in "
                         f"[{lo + half_w:.4g}, {hi - half_w:.4g}]{_walls_text(road, lo, hi, y_end, y_end)} "
                         f"(got {show_value(ev.to_x_m)})")
        elif ev.action == "set_x_f" and scn.road.boundary != "none":
            for cid, xf in zip(ev.cars, ev.values):
                if cid not in by_id:  # an open road: a car that enters later
                    continue
                car = by_id[cid]
                half_w = car.half_w
                y = car.y_m + _leader_travel(scn, ev.at_s)
                lo, hi = _span(road, y - car.half_l, y + car.half_l)
                x = float(np.interp(y, road.left_y_m, road.left_x_m)) + g_x_at(scn, cid, ev.at_s) * xf
                if not lo + half_w <= x <= hi - half_w:
                    chk.fail(f"{path}.x_f", f"car {cid}'s new x_f = {fmt_number(xf)} puts it at x = left wall + "
                             f"g_x x_f = {x:.4g} m at t = {fmt_number(ev.at_s)} s, off the road: x must be in "
                             f"[{lo + half_w:.4g}, {hi - half_w:.4g}]{_walls_text(road, lo, hi, y, y)} "
                             f"(got [{', '.join(fmt_number(v) for v in ev.values)}])")
                    break
