"""Influence graphs as edge arrays, and the Laplacian products the laws need.

Pure numpy. A graph is a set of directed, weighted edges ``src -> tgt`` (the
paper's ``j -> i``: node j influences car i with weight ``w_ij``). Targets are
always cars; sources index the *node space* of a run (:class:`NodeLayout`):
the cars, the fictitious leader (node 0 of the paper), the fictitious boundary
cars of B2 (one per level and wall) and obstacles.

The Laplacian of Section II-A, restricted to the car rows, is never stored as
a matrix on the hot path: ``(L v)_i = sum_j w_ij (v_i - v_j)`` is one
``bincount`` over the edges, which is a sparse matrix-vector product.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "Graph",
    "NodeLayout",
    "empty_graph",
    "in_weight",
    "laplacian_apply",
    "laplacian_dense",
    "levels_from_edges",
    "split_weights",
]


class NodeLayout(NamedTuple):
    """Index layout of the node space: cars, leader, boundary cars, obstacles.

    ``[0, n_cars)`` are the cars in ascending id order; then the leader; then
    the left boundary car of levels 1..n_cars; then the right ones; then the
    obstacles. The layout is fixed for a run so edges keep their meaning.
    """

    n_cars: int
    n_obstacles: int = 0

    @property
    def leader(self) -> int:
        return self.n_cars

    def boundary_left(self, level):
        """Node index of the left boundary car of ``level`` (1-based)."""
        return self.n_cars + level

    def boundary_right(self, level):
        return 2 * self.n_cars + level

    def obstacle(self, index):
        return 3 * self.n_cars + 1 + index

    @property
    def size(self) -> int:
        return 3 * self.n_cars + 1 + self.n_obstacles

    def label(self, node: int, car_ids) -> int | str:
        """The id a node has in summaries: car id, 0 for the leader, B<l>, BR<l>, O<i>."""
        n = self.n_cars
        if node < n:
            return int(car_ids[node])
        if node == n:
            return 0
        if node <= 2 * n:
            return f"B{node - n}"
        if node <= 3 * n:
            return f"BR{node - 2 * n}"
        return f"O{node - 3 * n - 1}"


class Graph(NamedTuple):
    """Directed weighted edges ``src -> tgt`` sorted by (tgt, src)."""

    src: np.ndarray
    tgt: np.ndarray
    w: np.ndarray

    @property
    def n_edges(self) -> int:
        return int(self.src.shape[0])

    def same_edges(self, other: "Graph") -> bool:
        """True when both graphs have the same edge set (weights ignored)."""
        return (
            self.src.shape == other.src.shape
            and np.array_equal(self.src, other.src)
            and np.array_equal(self.tgt, other.tgt)
        )

    def triples(self, layout: NodeLayout, car_ids) -> list[list]:
        """Edges as ``[source, target, weight]`` with summary ids."""
        return [
            [layout.label(int(s), car_ids), int(car_ids[t]), float(w)]
            for s, t, w in zip(self.src, self.tgt, self.w)
        ]


def empty_graph() -> Graph:
    z = np.zeros(0, dtype=np.int64)
    return Graph(z, z.copy(), np.zeros(0))


def make_graph(src: np.ndarray, tgt: np.ndarray, w: np.ndarray) -> Graph:
    """Build a canonical graph (sorted by target, then source)."""
    order = np.lexsort((src, tgt))
    return Graph(src[order].astype(np.int64), tgt[order].astype(np.int64), w[order].astype(np.float64))


def laplacian_apply(g: Graph, values: np.ndarray, n_cars: int) -> np.ndarray:
    """Car rows of ``L v`` for node values ``v``: ``sum_j w_ij (v_i - v_j)``."""
    return np.bincount(g.tgt, weights=g.w * (values[g.tgt] - values[g.src]), minlength=n_cars)


def in_weight(g: Graph, n_cars: int) -> np.ndarray:
    """Total in-weight of every car (the Laplacian's diagonal)."""
    return np.bincount(g.tgt, weights=g.w, minlength=n_cars)


def laplacian_dense(g: Graph, n_nodes: int) -> np.ndarray:
    """Full Laplacian over ``n_nodes`` nodes (rows of non-targets are zero)."""
    L = np.zeros((n_nodes, n_nodes))
    np.add.at(L, (g.tgt, g.src), -g.w)
    np.add.at(L, (g.tgt, g.tgt), g.w)
    return L


def split_weights(tgt: np.ndarray, total_w: float, n_cars: int, dist: np.ndarray | None = None,
                  mode: str = "equal") -> np.ndarray:
    """Weights so that every car's in-weight is exactly ``total_w`` (A7, Theorem 5.1).

    ``equal`` gives each of a car's in-neighbours ``W / indegree``;
    ``inverse_distance`` makes the share proportional to 1/distance.
    """
    if tgt.size == 0:
        return np.zeros(0)
    if mode == "inverse_distance" and dist is not None:
        raw = 1.0 / np.maximum(dist, 1e-9)
    else:
        raw = np.ones(tgt.shape[0])
    norm = np.bincount(tgt, weights=raw, minlength=n_cars)
    return total_w * raw / norm[tgt]


def levels_from_edges(src: np.ndarray, tgt: np.ndarray, roots: np.ndarray, n_cars: int) -> np.ndarray:
    """Hops from the leader (A4) over car-to-car edges; ``roots`` are level 1.

    ``src`` and ``tgt`` are car indices. A car no path reaches gets level 0.
    Vectorised breadth-first pass: each round relaxes every edge at once, and
    there are as many rounds as levels.
    """
    level = np.zeros(n_cars, dtype=np.int64)
    level[roots] = 1
    if src.size == 0:
        return level
    # Sort edges by source so each frontier's out-edges are found by searchsorted.
    order = np.argsort(src, kind="stable")
    s_sorted, t_sorted = src[order], tgt[order]
    starts = np.searchsorted(s_sorted, np.arange(n_cars), side="left")
    ends = np.searchsorted(s_sorted, np.arange(n_cars), side="right")
    frontier = np.flatnonzero(level == 1)
    depth = 1
    while frontier.size:
        counts = ends[frontier] - starts[frontier]
        if counts.sum() == 0:
            break
        # Gather all out-edges of the frontier.
        idx = np.repeat(starts[frontier] - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(counts.sum())
        nxt = np.unique(t_sorted[idx])
        nxt = nxt[level[nxt] == 0]
        depth += 1
        level[nxt] = depth
        frontier = nxt
    return level
