"""Road geometry: the wall lines of ``road.left`` / ``road.right``, and the cross-field checks of a
whole scenario (cars on the road, no overlaps at the start, room between levels); the stability of the integration is
:mod:`.stability`."""

from __future__ import annotations

from typing import Any

import numpy as np

from sandbox.io.checker import Checker, fmt_number, is_finite_number, show_value
from sandbox.io.validation.places import check_cars_on_road
from sandbox.model.road import road_geometry
from sandbox.model.vehicles import fleet_car_ids, fleet_for
from sandbox.spec.scenario import MAX_ROAD_M, MAX_WALL_POINTS, Scenario, formation_car_ids

__all__ = ["check_geometry", "road_walls"]


def _polyline(raw: Any, path: str, chk: Checker, lo: float, hi: float) -> tuple[tuple[float, float], ...] | None:
    """A wall line as ``[[y_m, x_m], ...]`` with strictly increasing y, x inside [lo, hi]."""
    if not isinstance(raw, list) or not raw:
        chk.fail(path, f"must be a list of [y_m, x_m] points (got {show_value(raw)})")
        return None
    if len(raw) > MAX_WALL_POINTS:
        chk.fail(path, f"lists {len(raw)} points; a wall line has at most {MAX_WALL_POINTS:,}")
        return None
    pts = []
    for i, p in enumerate(raw):
        if not isinstance(p, list) or len(p) != 2 or not all(is_finite_number(v) for v in p):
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


def road_walls(r: dict, width_m: float | None, car_w: float | None, chk: Checker) -> tuple[tuple, tuple]:
    if width_m is None:
        return (), ()
    left = _polyline(r["left"], "road.left", chk, 0.0, width_m) if "left" in r else ()
    right = _polyline(r["right"], "road.right", chk, 0.0, width_m) if "right" in r else ()
    if left is None or right is None:
        return (), ()
    if car_w is not None and (left or right):
        # The free width is piecewise linear between the break points of both lines: its least value
        # is at one of them (linear time: one interpolation per point, not a search per point).
        road = road_geometry(width_m, left, right)
        ys = np.union1d(road.left_y_m if left else [], road.right_y_m if right else [])
        narrow = np.flatnonzero(road.width_at(ys) <= car_w)
        if narrow.size:
            y = float(ys[narrow[0]])
            chk.fail("road.right" if right else "road.left",
                     f"at y = {fmt_number(y)} m the road is {float(road.width_at(y)):.3g} m wide, narrower than a car "
                     f"({fmt_number(car_w)} m)")
    return left, right


def check_geometry(scn: Scenario, chk: Checker) -> None:
    """Cross-field checks: cars on the road, no overlaps, room between levels (each body its vehicle
    class's size when the cars name classes)."""
    fleet = fleet_for(scn)
    ids = fleet_car_ids(scn)
    if fleet is None:
        widths = np.full(ids.shape, scn.car.width_m)
        lengths = np.full(ids.shape, scn.car.length_m)
    else:
        widths, lengths = fleet.width_m, fleet.length_m
    size_of = {int(i): (float(w), float(le)) for i, w, le in zip(ids, widths, lengths)}
    widest = float(widths.max(initial=scn.car.width_m))
    longest = float(lengths.max(initial=scn.car.length_m))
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
    if widest >= scn.road.width_m:
        key = "car.width_m" if fleet is None else "vehicle_classes"
        chk.fail(key, f"must be narrower than road.width_m={fmt_number(scn.road.width_m)} (got {show_value(widest)})")
    check_cars_on_road(scn, chk)
    if scn.cars:
        xy = np.array([(c.x_m, c.y_m) for c in scn.cars])
        wl = np.array([size_of[c.id] for c in scn.cars])
        order = np.lexsort((xy[:, 0], xy[:, 1]))
        # Overlap check on sorted y: only neighbours within the longest car's length can touch.
        ys = xy[order, 1]
        for a in range(len(order)):
            b = a + 1
            while b < len(order) and ys[b] - ys[a] < longest:
                i, j = order[a], order[b]
                if (abs(xy[i, 0] - xy[j, 0]) < (wl[i, 0] + wl[j, 0]) / 2
                        and abs(xy[i, 1] - xy[j, 1]) < (wl[i, 1] + wl[j, 1]) / 2):
                    chk.fail(f"cars[{j}]", f"car {scn.cars[j].id} overlaps car {scn.cars[i].id} at the start")
                b += 1
            if len(chk.problems) > 20:
                break
    if scn.formation is not None:
        f = scn.formation
        gap = scn.laws.y.g_m / scn.laws.W
        if scn.formation.levels > 1 and gap - 2 * f.jitter_m < longest:
            chk.fail("laws.y.g_m", f"level gap g_y/W = {gap:.3g} m leaves no room for cars of length "
                     f"{fmt_number(longest)} m with jitter {fmt_number(f.jitter_m)} m")
        for lvl, (row, level_ids) in enumerate(zip(f.x_f, formation_car_ids(f.levels, f.per_level))):
            xs = sorted(scn.laws.x.g_m * v for v in row)
            # Slot r of the level (x ascending) holds its r-th car id (sandbox.run.initial).
            ws = [size_of[i][0] for i in level_ids]
            if xs[0] - f.jitter_m < ws[0] / 2 or xs[-1] + f.jitter_m > scn.road.width_m - ws[-1] / 2:
                chk.fail("formation.x_f", f"level {lvl + 1} puts cars at x = {xs[0]:.3g}..{xs[-1]:.3g} m "
                         f"(±{fmt_number(f.jitter_m)} jitter), off a road of width {fmt_number(scn.road.width_m)} m")
                break
            if any(b - a - 2 * f.jitter_m < (wa + wb) / 2 for a, b, wa, wb in zip(xs, xs[1:], ws, ws[1:])):
                what = (f"a car width ({fmt_number(scn.car.width_m)} m)" if fleet is None
                        else "half the sum of two neighbours' class widths")
                chk.fail("formation.x_f", f"level {lvl + 1}: cars closer than {what} once jitter is applied")
                break
