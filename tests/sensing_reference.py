"""A brute-force reference for the cone sensing, written from the paper's text.

Deliberately independent of ``sandbox.model.sensing``: a loop over every ordered
pair of cars, angles measured with ``atan2`` in degrees (not cosines), levels
by a layer-by-layer sweep from the leader over plain lists. Slow (O(N^2)) and only meant
for tests on small formations.

The rules (A1, A4, A5, A7, B1, B2 and Section VII's one-way lateral influence):

* Y (A1): car j influences car i when j is strictly ahead (dy > 0), within
  ``y_range_m`` and at most ``y_cone_deg / 2`` off the +y axis. A car with no
  car in its Y cone follows the fictitious leader (node 0).
* Levels (A4): hops from the leader over those edges, along the longest chain
  (a layer-by-layer sweep), so that A5 pruning is meaningful.
* A5: of a car's Y edges only those from the level directly above are kept.
* X (B1): car j influences car i when j is within ``x_range_m``, in i's level
  or the one directly above, and either ahead (dy > level_tol_m, at most
  ``x_cone_deg / 2`` off +y) or level with i (|dy| <= level_tol_m, which needs
  a 180 deg view) and on i's boundary side (for a left boundary: to its left).
* B2: the boundary car of i's level influences i when the wall is within
  ``x_range_m`` of i.
* A7: every car splits W equally over its in-neighbours.

Sources are labelled like the run summary: a car id, ``0`` for the leader,
``"B<level>"`` / ``"BR<level>"`` for the left / right boundary car.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class RefParams(NamedTuple):
    y_cone_deg: float
    y_range_m: float
    x_cone_deg: float
    x_range_m: float
    level_tol_m: float
    W: float
    boundary: str = "left"
    road_width_m: float = 0.0


class RefGraphs(NamedTuple):
    y: dict
    """(source label, target id) -> weight."""
    x: dict
    levels: dict
    """car id -> level."""


def _off_axis_deg(dx: float, dy: float) -> float:
    """Angle between the direction (dx, dy) and the +y axis [deg]."""
    return math.degrees(math.atan2(abs(dx), dy))


def reference_graphs(ids, xs, ys, p: RefParams) -> RefGraphs:
    ids = [int(i) for i in ids]
    n = len(ids)
    # Y cones (A1), every ordered pair (viewer i, other j).
    raw_y: dict[int, list[int]] = {i: [] for i in range(n)}
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dx, dy = xs[j] - xs[i], ys[j] - ys[i]
            if dy > 0 and math.hypot(dx, dy) <= p.y_range_m and _off_axis_deg(dx, dy) <= p.y_cone_deg / 2:
                raw_y[i].append(j)
    # Levels (A4): hops from the leader, counted along the longest chain of cars
    # ahead, so that A5 ("influence reaches one level at most") can prune an edge
    # from two levels ahead. (Counting the shortest chain instead would put a car
    # that sees two rows ahead into the row in front of it, and drive both rows to
    # the same y.) Layer by layer from the leader, as a breadth-first sweep in
    # which a car joins once every car it sees has a level (Kahn's algorithm).
    level = [0] * n
    waiting = [len(raw_y[i]) for i in range(n)]
    frontier = [i for i in range(n) if waiting[i] == 0]
    depth = 1
    while frontier:
        for i in frontier:
            level[i] = depth
        nxt = []
        for j in frontier:
            for i in range(n):
                if j in raw_y[i]:
                    waiting[i] -= 1
                    if waiting[i] == 0:
                        nxt.append(i)
        frontier = nxt
        depth += 1
    assert all(lv > 0 for lv in level), "every car is reached: Y edges point strictly ahead"
    # Y graph with A5 pruning and an equal split of W (A7).
    y_graph: dict = {}
    for i in range(n):
        if not raw_y[i]:
            sources = [0]
        else:
            sources = [ids[j] for j in raw_y[i] if level[j] == level[i] - 1]
        for s in sources:
            y_graph[(s, ids[i])] = p.W / len(sources)
    # X graph (B1, B2, one-way lateral rule).
    x_graph: dict = {}
    for i in range(n):
        sources = []
        for j in range(n):
            if i == j:
                continue
            dx, dy = xs[j] - xs[i], ys[j] - ys[i]
            if math.hypot(dx, dy) > p.x_range_m or level[i] - level[j] not in (0, 1):
                continue
            if abs(dy) <= p.level_tol_m:
                if p.x_cone_deg < 180:
                    continue
                if p.boundary == "both":
                    nearer_left = xs[i] <= p.road_width_m - xs[i]
                    outwards = dx < 0 if nearer_left else dx > 0
                else:
                    outwards = dx < 0
                if outwards:
                    sources.append(ids[j])
            elif dy > 0 and _off_axis_deg(dx, dy) <= p.x_cone_deg / 2:
                sources.append(ids[j])
        if p.boundary in ("left", "both") and xs[i] <= p.x_range_m:
            sources.append(f"B{level[i]}")
        if p.boundary == "both" and p.road_width_m - xs[i] <= p.x_range_m:
            sources.append(f"BR{level[i]}")
        for s in sources:
            x_graph[(s, ids[i])] = p.W / len(sources)
    return RefGraphs(y_graph, x_graph, {ids[i]: level[i] for i in range(n)})


def triples_to_dict(triples) -> dict:
    """Summary edges ``[source, target, weight]`` as (source, target) -> weight."""
    out = {}
    for s, t, w in triples:
        key = (s, int(t))
        assert key not in out, f"edge {key} listed twice"
        out[key] = float(w)
    return out


def assert_same_graph(actual: dict, expected: dict, what: str, rel: float = 1e-12) -> None:
    """Exactly the same edges, and the same weights up to rounding."""
    missing = sorted(map(str, set(expected) - set(actual)))
    extra = sorted(map(str, set(actual) - set(expected)))
    assert not missing and not extra, f"{what}: missing edges {missing}, unexpected edges {extra}"
    for key, w in expected.items():
        assert math.isclose(actual[key], w, rel_tol=rel, abs_tol=1e-15), \
            f"{what}: edge {key} has weight {actual[key]!r}, expected {w!r}"
