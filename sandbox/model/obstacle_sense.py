"""Obstacles as stationary nodes of both influence graphs (Section V, Obstacles). Pure numpy/scipy.

An obstacle is "a stationary car having zero velocity in both directions",
numbered after the other nodes: obstacle i is node ``layout.obstacle(i)``.
It is sensed by the same cones as a car:

* Y: inside a car's forward Y cone (A1) within range, it is one more
  in-neighbour of the car, at its fixed y and zero speed, so eq. (2) slows
  the car while it sees the obstacle (the paper's y-velocity figure).
  It does not change levels (A4): levels count hops over cars.
* X: in the car's forward half-plane (B1) within the X range, or level with
  it (``|dy| <= level_tol_m``, so a car still alongside the obstacle keeps
  seeing it), whatever the car's level. In eq. (4) the obstacle edge asks for
  the lateral distance g_x on the side the car is on: its term in
  ``C`` is ``w_io * s_io`` with ``s_io = sign(x_i - x_o)``, so the edge's
  equilibrium is ``x_i - x_o = s_io g_x`` (see :func:`obstacle_offsets`).

Weights (A7, Theorem 5.1): every car's in-weight stays W. With the setting
``sensing.obstacle_weight: equal`` (the default) an obstacle counts as one
more neighbour (``W / (d + m)`` each, for ``d`` other in-neighbours and ``m``
obstacles seen, the other weights scaled by ``d / (d + m)``); with a number
``phi`` in (0, 1) the obstacles seen share ``phi W`` and the other
in-neighbours keep ``(1 - phi)`` of their weights. A car that senses nothing
but obstacles puts all of W on them: that breaks the premise of the
Corollary of Section V, and :func:`add_obstacle_edges` reports those cars.
In Y this cannot happen (a car that sees no car follows the leader, node 0),
in X it can.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sandbox.model.graphs import Graph, NodeLayout, edge_fingerprint
from sandbox.model.kdtree import cKDTree

__all__ = ["ObstacleNodes", "add_obstacle_edges", "obstacle_offsets"]


class ObstacleNodes(NamedTuple):
    """Positions of every obstacle of a run and which are on the road now."""

    x_m: np.ndarray
    y_m: np.ndarray
    active: np.ndarray
    """bool per obstacle."""


def _pairs(x: np.ndarray, y: np.ndarray, obs: ObstacleNodes, radius: float):
    """(car, obstacle) pairs closer than ``radius``: one k-d tree query over the active obstacles."""
    idx = np.flatnonzero(obs.active)
    z = np.zeros(0, dtype=np.int64)
    if idx.size == 0 or x.size == 0:
        return z, z
    if idx.size * x.size <= 65536:
        dx = obs.x_m[idx][None, :] - x[:, None]
        dy = obs.y_m[idx][None, :] - y[:, None]
        car, k = np.nonzero(dx * dx + dy * dy <= radius * radius)
        return car.astype(np.int64), idx[k].astype(np.int64)
    cars = cKDTree(np.column_stack((x, y)))
    tree = cKDTree(np.column_stack((obs.x_m[idx], obs.y_m[idx])))
    m = cars.sparse_distance_matrix(tree, radius, output_type="ndarray")
    return m["i"].astype(np.int64), idx[m["j"].astype(np.int64)]


def _merge(g: Graph, car: np.ndarray, node: np.ndarray, n: int, W: float, share: float | None,
           n_nodes: int) -> tuple[Graph, np.ndarray]:
    """Add edges ``node -> car`` to ``g`` keeping every car's in-weight at W; returns the
    graph and the cars whose only in-neighbours are obstacles.

    Graphs are unordered edge sets with an additive fingerprint
    (:func:`sandbox.model.graphs.edge_fingerprint`): the new edges are appended and
    the fingerprint is extended with theirs, so nothing is sorted.
    """
    if car.size == 0:
        return g, np.zeros(0, dtype=np.int64)
    m = np.bincount(car, minlength=n).astype(float)
    d = np.bincount(g.tgt, minlength=n).astype(float)
    if share is None:
        keep = np.where(m > 0, d / np.maximum(d + m, 1.0), 1.0)
        w_obs = W / np.maximum(d + m, 1.0)
    else:
        keep = np.where(m > 0, np.where(d > 0, 1.0 - share, 0.0), 1.0)
        w_obs = np.where(d > 0, share * W, W) / np.maximum(m, 1.0)
    node = node.astype(np.int64)
    car = car.astype(np.int64)
    fp = None
    if g.fp is not None:
        c, s, x = edge_fingerprint(node, car, n_nodes)
        fp = (g.fp[0] + c, (g.fp[1] + s) % (1 << 64), g.fp[2] ^ x)
    src = np.concatenate((g.src, node))
    tgt = np.concatenate((g.tgt, car))
    w = np.concatenate((g.w * keep[g.tgt], w_obs[car]))
    return Graph(src, tgt, w, fp), np.flatnonzero((m > 0) & (d == 0))


def add_obstacle_edges(y_graph: Graph, x_graph: Graph, x: np.ndarray, y: np.ndarray, obs: ObstacleNodes,
                       layout: NodeLayout, *, y_cone_deg: float, y_range_m: float, x_cone_deg: float,
                       x_range_m: float, level_tol_m: float, W: float, share: float | None):
    """Both graphs with the obstacle edges added (see the module docstring).

    Returns ``(y_graph, x_graph, only_y, only_x)``: the new graphs and the car
    indices that sense nothing but obstacles in each.
    """
    n = x.shape[0]
    car, ob = _pairs(x, y, obs, max(y_range_m, x_range_m))
    if car.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return y_graph, x_graph, z, z
    dx = obs.x_m[ob] - x[car]
    dy = obs.y_m[ob] - y[car]
    d = np.hypot(dx, dy)
    cos_y = math.cos(math.radians(y_cone_deg) / 2)
    in_y = (d <= y_range_m) & (dy > 0) & (dy >= d * cos_y - 1e-12)
    cos_x = math.cos(math.radians(x_cone_deg) / 2)
    in_x = (d <= x_range_m) & (((dy > level_tol_m) & (dy >= d * cos_x - 1e-12)) | (np.abs(dy) <= level_tol_m))
    node = layout.obstacle(ob)
    gy, only_y = _merge(y_graph, car[in_y], node[in_y], n, W, share, layout.size)
    gx, only_x = _merge(x_graph, car[in_x], node[in_x], n, W, share, layout.size)
    return gy, gx, only_y, only_x


def obstacle_offsets(g: Graph, x_nodes: np.ndarray, xf_nodes: np.ndarray, slot_x: np.ndarray,
                     layout: NodeLayout, sides: bool = True) -> np.ndarray:
    """Correction to ``C = L x_f`` of eq. (4) for the obstacle edges, per car.

    ``L x_f`` over a graph with obstacle edges counts ``w_io (x_f,i - x_f,o)``
    for each; an obstacle has no formation slot, so that term is replaced by
    ``w_io s_io``, where ``s_io = sign(x_i - x_o)`` is the side car i is on
    (where it is exactly behind the obstacle, the side of its own slot
    ``slot_x``; then the right). With it the equilibrium of the edge is
    ``x_i - x_o = s_io g_x``: the car keeps g_x from the obstacle on its side.
    Add the result to ``L x_f``. With ``sides=False`` only the removal of
    the ``L x_f`` terms is returned (``L x_f`` plus it is the car-to-car part).
    """
    n = layout.n_cars
    base = layout.obstacle(0)
    mask = g.src >= base
    if not mask.any():
        return np.zeros(n)
    tgt, src, w = g.tgt[mask], g.src[mask], g.w[mask]
    if not sides:
        return np.bincount(tgt, weights=w * (xf_nodes[src] - xf_nodes[tgt]), minlength=n)
    gap = x_nodes[tgt] - x_nodes[src]
    side = np.where(np.abs(gap) < 1e-6, np.sign(slot_x[tgt] - x_nodes[src]), np.sign(gap))
    side[side == 0] = 1.0
    return np.bincount(tgt, weights=w * (side - xf_nodes[tgt] + xf_nodes[src]), minlength=n)
