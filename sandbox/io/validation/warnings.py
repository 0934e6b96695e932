"""Warnings about a valid scenario: it runs, but not as its author probably meant.

Each warning is computed from the geometry the file gives, before anything runs, and is reported
as ``file:line: warning: key.path: message`` (``laneless validate`` prints them, exit 0):

* **jitter against the level tolerance.** A formation's cars start at their slots plus a uniform
  jitter in [-jitter_m, jitter_m] on x and y (``sandbox.run.initial``), so two cars of one level
  can start up to ``2 jitter_m`` apart in y. Above ``sensing.level_tol_m`` they need not count as
  level with each other: their X edge follows who is ahead instead of the side (B1, A5), and a
  level-mate close enough laterally can even fall inside the other's Y cone (A4: a level deeper).
* **jitter against B4.** With the configuration ``car c at +jitter_m in y and moved away from its
  boundary walls, its level-mates at -jitter_m, the level above at +jitter_m``, car c has no
  level-mate level with it or ahead of it, so its only possible X in-neighbours are a boundary
  node within ``sensing.x.range_m`` and the cars of the level above within that range. When neither
  is in range, c has no X in-edge at t = 0: no lateral path to a boundary node (B4 fails).
  Judged for the cone rule's X graph with a half-plane view (``sensing.x.cone_deg`` = 180, the
  only case where level-mates give X edges side by side).
* **a lane change whose x_m contradicts x_f.** When a lane change gives both ``to.x_m`` and
  ``to.x_f``, the law pulls the car to ``left wall + g_x x_f`` once it rejoins; an ``x_m``
  elsewhere is left again at once.
"""

from __future__ import annotations

import math

from sandbox.io.checker import Checker, fmt_number
from sandbox.io.validation.places import g_x_at
from sandbox.spec.scenario import Scenario, formation_car_ids

__all__ = ["scenario_warnings"]


def scenario_warnings(scn: Scenario, chk: Checker) -> None:
    """Every warning of a valid scenario, into ``chk.warnings``."""
    if scn.formation is not None:
        _jitter(scn, chk)
    _lane_changes(scn, chk)


def _fmt_ids(ids: list[int], limit: int = 10) -> str:
    text = ", ".join(map(str, ids[:limit]))
    return text + (f" and {len(ids) - limit} more" if len(ids) > limit else "")


def _wall_range(pts: tuple, default: float) -> tuple[float, float]:
    """Smallest and largest x of a wall line (a straight wall: its x)."""
    xs = [p[1] for p in pts] or [default]
    return min(xs), max(xs)


def _jitter(scn: Scenario, chk: Checker) -> None:
    f, s = scn.formation, scn.sensing
    j, tol = f.jitter_m, s.level_tol_m
    if f.per_level < 2 or not 2 * j > tol:
        return
    g_x = scn.laws.x.g_m
    rows = [sorted(g_x * v for v in row) for row in f.x_f]
    # Level-mates that can see each other in the Y cone: dy = 2j, dx as small as the jitter allows.
    half = math.radians(s.y.cone_deg) / 2
    y_pairs = 0
    for xs in rows:
        for a, b in zip(xs, xs[1:]):
            dx = max(0.0, b - a - 2 * j)
            if math.hypot(dx, 2 * j) <= s.y.range_m and 2 * j >= math.hypot(dx, 2 * j) * math.cos(half):
                y_pairs += 1
    also = (f"; {y_pairs} pair(s) of neighbouring level-mates are then close enough to see each other in "
            f"the Y cone, which puts the one behind a level deeper (A4)") if y_pairs else ""
    chk.warn("formation.jitter_m", f"two cars of one level can start up to 2 x jitter_m = {fmt_number(2 * j)} m "
             f"apart in y, more than sensing.level_tol_m = {fmt_number(tol)} m: they need not count as level with "
             f"each other at t = 0, and their X edge then follows who is ahead, not the side (B1, A5){also} "
             f"(got {fmt_number(j)})")
    lost = _b4_lost(scn, rows)
    if lost:
        ids = formation_car_ids(f.levels, f.per_level)
        cars = sorted(ids[lvl][rank] for lvl, rank in lost)
        sides = {"left": "the left boundary", "both": "either boundary"}[scn.road.boundary]
        chk.warn("formation.jitter_m", f"cars {_fmt_ids(cars)} can start with no lateral path to a boundary node "
                 f"(B4 fails at t = 0): each can start ahead of all its level-mates by more than "
                 f"sensing.level_tol_m = {fmt_number(tol)} m (up to 2 x jitter_m = {fmt_number(2 * j)} m) and more "
                 f"than sensing.x.range_m = {fmt_number(s.x.range_m)} m from {sides} and from every car of the level "
                 f"above, and then has no X in-neighbour (got {fmt_number(j)})")


def _b4_lost(scn: Scenario, rows: list[list[float]]) -> list[tuple[int, int]]:
    """(level index, rank in the level) of the cars that the configuration of the module docstring
    leaves without an X in-edge."""
    f, s = scn.formation, scn.sensing
    if scn.road.boundary == "none" or s.x.cone_deg < 180:
        return []
    j, reach = f.jitter_m, s.x.range_m
    gap = scn.laws.y.g_m / scn.laws.W
    # The walls' farthest-out x (a car is out of a wall's range at every y when it is out at these).
    left = _wall_range(scn.road.left, 0.0)[0]
    right = _wall_range(scn.road.right, scn.road.width_m)[1]
    out = []
    for lvl, xs in enumerate(rows):
        for rank, x in enumerate(xs):
            if scn.road.boundary == "left":
                candidates = [x + j]
            else:  # both: move towards the middle, as far as the jitter allows
                candidates = [min(max(0.5 * (left + right), x - j), x + j)]
            for xc in candidates:
                far_wall = xc - left > reach and (scn.road.boundary == "left" or right - xc > reach)
                above = rows[lvl - 1] if lvl > 0 else []
                far_above = all(math.hypot(abs(xc - xm) + j, gap) > reach for xm in above)
                if far_wall and far_above:
                    out.append((lvl, rank))
                    break
    return out


def _lane_changes(scn: Scenario, chk: Checker) -> None:
    lo, hi = _wall_range(scn.road.left, 0.0)
    index = {chk.marks.line(f"events[{i}]"): i for i in range(len(scn.events))}
    for ev in scn.events:
        if ev.action != "lane_change" or ev.to_x_f is None:
            continue
        g_x = g_x_at(scn, ev.car, ev.end_s)
        wall = ev.to_x_m - g_x * ev.to_x_f  # the left wall's x at which x_m and x_f agree
        tol = 1e-9 * max(1.0, abs(ev.to_x_m), abs(g_x * ev.to_x_f))
        if lo - tol <= wall <= hi + tol:
            continue
        if lo == hi:
            target = f"left wall {fmt_number(lo)} m + g_x x x_f = {lo + g_x * ev.to_x_f:.6g} m"
        else:
            target = (f"left wall + g_x x x_f = {lo + g_x * ev.to_x_f:.6g} to {hi + g_x * ev.to_x_f:.6g} m "
                      "(the left wall line's x range)")
        path = f"events[{index[ev.line]}].to.x_m" if ev.line in index else "events"
        chk.warn(path, f"car {ev.car}'s lane change ends at x_m = {fmt_number(ev.to_x_m)} m, but to.x_f = "
                 f"{fmt_number(ev.to_x_f)} with g_x = {fmt_number(g_x)} m puts it at {target}: once it rejoins, "
                 f"the law pulls it there (got {fmt_number(ev.to_x_m)})")
