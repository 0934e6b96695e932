"""Cone sensing from one batched spatial index, and the influence graphs it gives.

Each tick every car's candidate neighbours come from a single k-d tree over
all car centres (``scipy.spatial.cKDTree.query_pairs``), never from a loop
over all pairs. The exact cone tests then run on the candidate pairs in numpy:

* Y (A1): node j influences car i when j lies inside i's forward cone
  (half-angle ``cone_deg / 2`` about +y) within ``range_m``. A car with no
  car in its Y cone follows the leader (node 0). Levels are hops from the
  leader (A4), recomputed from these raw edges every tick, and only edges
  from the level directly above are kept (A5: influence reaches one level).
* X (B1, B2): node j influences car i when j lies in i's forward half-plane
  (``cone_deg`` = 180) within ``range_m`` and in i's level or the one above.
  Cars level with each other (``|dy| <= level_tol_m``) influence each other
  one way only, from the boundary side outwards (Section VII's unidirectional
  communication), so rounding cannot flip the graph between ticks. The
  boundary car of the car's level counts when its wall is within range.

Every car's in-weights are then split so they sum to exactly W (A7), which is
the premise of Theorems 3.1 and 5.1 and holds whenever the graph switches.

This module is pure computation on arrays (numpy and scipy only).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from .graphs import Graph, NodeLayout, levels_from_edges, make_graph, split_weights

__all__ = ["SensingParams", "Sensed", "sense"]


class SensingParams(NamedTuple):
    y_cone_deg: float
    y_range_m: float
    x_cone_deg: float
    x_range_m: float
    level_tol_m: float
    W: float
    split: str = "equal"
    boundary: str = "left"
    """'left', 'both' or 'none': where the fictitious boundary cars are."""


class Sensed(NamedTuple):
    """What the cones give at one instant."""

    y: Graph
    x: Graph
    levels: np.ndarray
    """Hops from the leader of every car (1 = follows the leader)."""
    n_levels: int
    leftmost: np.ndarray
    """Car index of the left-most car of each level 1..n_levels."""
    rightmost: np.ndarray


def candidate_pairs(x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Ordered (viewer, target) pairs of cars closer than ``radius``, both ways.

    One k-d tree over all cars, one pair query: O(N log N + pairs).
    """
    n = x.shape[0]
    if n < 2:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    tree = cKDTree(np.column_stack((x, y)), balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    if pairs.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    a = pairs[:, 0].astype(np.int64)
    b = pairs[:, 1].astype(np.int64)
    return np.concatenate((a, b)), np.concatenate((b, a))


def _lateral_order_ok(dx: np.ndarray, viewer_x: np.ndarray, left_x: np.ndarray, right_x: np.ndarray,
                      boundary: str) -> np.ndarray:
    """Same-level rule: may a level-with neighbour at offset ``dx`` influence the viewer?

    Influence runs from the boundary side outwards: from the left wall to the
    right for ``left`` and ``none``; with walls on both sides, outwards from
    whichever wall is nearer the viewer.
    """
    if boundary != "both":
        return dx < 0
    nearer_left = (viewer_x - left_x) <= (right_x - viewer_x)
    return np.where(nearer_left, dx < 0, dx > 0)


def sense(
    x: np.ndarray,
    y: np.ndarray,
    left_x: np.ndarray,
    right_x: np.ndarray,
    layout: NodeLayout,
    p: SensingParams,
) -> Sensed:
    """Influence graphs of all cars at one instant.

    ``x``, ``y`` are car centres [m]; ``left_x``/``right_x`` are the wall lines
    at each car's y [m]. Returns both graphs over ``layout``'s node space.
    """
    n = x.shape[0]
    radius = max(p.y_range_m, p.x_range_m)
    vi, tj = candidate_pairs(x, y, radius)
    dx = x[tj] - x[vi]
    dy = y[tj] - y[vi]
    d = np.hypot(dx, dy)

    # 1. Y cone (A1): strictly ahead, inside the half-angle, within range.
    cos_y = math.cos(math.radians(p.y_cone_deg) / 2)
    in_y = (d <= p.y_range_m) & (dy > 0) & (dy >= d * cos_y - 1e-12)
    ys, yt, yd = tj[in_y], vi[in_y], d[in_y]

    # 2. Levels (A4): cars that see no car follow the leader and form level 1.
    sees_car = np.zeros(n, dtype=bool)
    sees_car[yt] = True
    roots = np.flatnonzero(~sees_car)
    levels = levels_from_edges(ys, yt, roots, n)

    # 3. A5: keep only Y edges from the level directly above.
    keep = levels[ys] == levels[yt] - 1
    ys, yt, yd = ys[keep], yt[keep], yd[keep]
    y_src = np.concatenate((ys, np.full(roots.shape[0], layout.leader, dtype=np.int64)))
    y_tgt = np.concatenate((yt, roots))
    leader_gap = np.ones(roots.shape[0])
    y_w = split_weights(y_tgt, p.W, n, np.concatenate((yd, leader_gap)), p.split)
    y_graph = make_graph(y_src, y_tgt, y_w)

    # 4. Boundary cars (B2): one per level on each walled side, at the y of
    #    the level's left-most (right-most) car.
    n_levels = int(levels.max()) if n else 0
    order = np.lexsort((x, levels))
    lv_sorted = levels[order]
    first = np.searchsorted(lv_sorted, np.arange(1, n_levels + 1), side="left")
    last = np.searchsorted(lv_sorted, np.arange(1, n_levels + 1), side="right") - 1
    leftmost = order[first]
    rightmost = order[last]

    # 5. X view (B1): forward half-plane within range, own level or the one above.
    cos_x = math.cos(math.radians(p.x_cone_deg) / 2)
    level_with = np.abs(dy) <= p.level_tol_m
    ahead = (dy > p.level_tol_m) & (dy >= d * cos_x - 1e-12)
    beside = level_with & (p.x_cone_deg >= 180.0) & _lateral_order_ok(
        dx, x[vi], left_x[vi], right_x[vi], p.boundary)
    lv_gap = levels[vi] - levels[tj]
    in_x = (d <= p.x_range_m) & (ahead | beside) & ((lv_gap == 0) | (lv_gap == 1))
    xs, xt, xd = tj[in_x], vi[in_x], d[in_x]
    src_parts, tgt_parts, dist_parts = [xs], [xt], [xd]
    cars = np.arange(n)
    if p.boundary in ("left", "both"):
        gap = x - left_x
        sees = gap <= p.x_range_m
        src_parts.append(layout.boundary_left(levels[sees]))
        tgt_parts.append(cars[sees])
        dist_parts.append(np.maximum(gap[sees], 1e-9))
    if p.boundary == "both":
        gap = right_x - x
        sees = gap <= p.x_range_m
        src_parts.append(layout.boundary_right(levels[sees]))
        tgt_parts.append(cars[sees])
        dist_parts.append(np.maximum(gap[sees], 1e-9))
    x_src = np.concatenate(src_parts).astype(np.int64)
    x_tgt = np.concatenate(tgt_parts).astype(np.int64)
    x_w = split_weights(x_tgt, p.W, n, np.concatenate(dist_parts), p.split)
    x_graph = make_graph(x_src, x_tgt, x_w)
    return Sensed(y_graph, x_graph, levels, n_levels, leftmost, rightmost)
