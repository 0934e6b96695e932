"""Cone sensing on a ring (docs/rings.md): the cone rule of :mod:`sandbox.model.sensing` on a periodic road.

A ring of length ``L`` is the road ``0 <= y < L`` with its ends glued. Every car within the sensing
reach ``R`` of an end gets a *ghost*: a copy of its position one length ahead (``y + L``, for cars
with ``y < R``) or behind (``y - L``, for ``y >= L - R``). The cars and their ghosts go through the
one batched query and the cone tests of :func:`sandbox.model.sensing.sense`, so a car near ``L``
sees the car just past the seam as its ghost, exactly as it would see a car ahead on a straight
road. Edges into ghosts are dropped; an edge out of a ghost becomes an edge out of that ghost's
node in the run's layout (:meth:`sandbox.model.graphs.NodeLayout.ghost`), whose values are its car's
shifted by one length, so every Laplacian difference and every gap is the arc distance. With
``R < L / 2`` (validation refuses more) no pair of cars is seen both ways round.

A ring has no leader: there are no levels (every car is level 1, sensing's ``level_rule = 'none'``,
A5's one-level pruning off: a car follows every car inside its Y cone and range), and a car that sees
nobody ahead gets no Y edge (no leader to follow). The boundary cars of B2 are the one level's.

Pure numpy (through :mod:`sandbox.model.sensing`).
"""

from __future__ import annotations

import numpy as np

from sandbox.model.graphs import Graph, NodeLayout, make_graph
from sandbox.model.sensing import Sensed, SensingParams, sense

__all__ = ["fill_ghosts", "ghost_rows", "ring_layout", "sense_ring"]


def ring_layout(n_cars: int, n_obstacles: int = 0) -> NodeLayout:
    """The node layout of a ring of ``n_cars``: the straight road's, plus one ghost ahead and one behind per car."""
    return NodeLayout(n_cars, n_obstacles, n_ghosts=2 * n_cars)


def ghost_rows(y: np.ndarray, length_m: float, reach_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the cars copied one length ahead (``y < reach``) and one length behind (``y >= L - reach``)."""
    return np.flatnonzero(y < reach_m), np.flatnonzero(y >= length_m - reach_m)


def _remap(g: Graph, node_map: np.ndarray, n_cars: int, size: int) -> Graph:
    keep = (g.tgt < n_cars) & (node_map[g.src] >= 0)
    return make_graph(node_map[g.src[keep]], g.tgt[keep], g.w[keep], size, canonical=False,
                      equal_split=g.equal_split)


def sense_ring(x: np.ndarray, y: np.ndarray, left_x: np.ndarray, right_x: np.ndarray, layout: NodeLayout,
               p: SensingParams, length_m: float) -> Sensed:
    """Both influence graphs of a ring's cars at one instant, over ``layout`` (:func:`ring_layout`).

    Stages: (1) the ghosts of the cars within reach of the seam; (2) the cone rule over cars and ghosts
    (one k-d tree query, no levels); (3) edges into ghosts and from the leader dropped, ghost sources
    mapped to their ghost nodes, boundary cars to the layout's level-1 ones.
    """
    n = x.shape[0]
    reach = max(p.y_range_m, p.x_range_m)
    up, down = ghost_rows(y, length_m, reach)
    rows = np.concatenate((np.arange(n), up, down))
    ya = np.concatenate((y, y[up] + length_m, y[down] - length_m))
    m = rows.shape[0]
    aug = NodeLayout(m)
    s = sense(x[rows], ya, left_x[rows], right_x[rows], aug, p._replace(level_rule="none"), None)
    node_map = np.full(aug.size, -1, dtype=np.int64)
    node_map[:n] = np.arange(n)
    node_map[n:n + up.shape[0]] = layout.ghost(up)
    node_map[n + up.shape[0]:m] = layout.ghost(n + down)
    if n:
        node_map[aug.boundary_left(1)] = layout.boundary_left(1)
        node_map[aug.boundary_right(1)] = layout.boundary_right(1)
    levels = np.ones(n, dtype=np.int64)
    return Sensed(_remap(s.y, node_map, n, layout.size), _remap(s.x, node_map, n, layout.size), levels,
                  1 if n else 0, rows[s.leftmost], rows[s.rightmost])


def fill_ghosts(node_x: np.ndarray, node_y: np.ndarray, node_vx: np.ndarray, node_vy: np.ndarray,
                layout: NodeLayout, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray,
                length_m: float) -> None:
    """Every ghost node's values: its car's, one length ahead (first ``n``) or behind (next ``n``)."""
    g = layout.ghosts
    n = layout.n_cars
    node_x[g] = np.concatenate((x, x))
    node_y[g] = np.concatenate((y + length_m, y - length_m))
    node_vx[g] = np.concatenate((vx, vx))
    node_vy[g] = np.concatenate((vy, vy))
    assert g.stop - g.start == 2 * n
