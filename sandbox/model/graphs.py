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

from sandbox.model import kernels

__all__ = [
    "Graph",
    "NodeLayout",
    "edge_fingerprint",
    "edited_graph",
    "empty_graph",
    "in_weight",
    "laplacian_apply",
    "laplacian_dense",
    "levels_from_edges",
    "make_graph",
    "split_weights",
    "target_hash_sums",
]


class NodeLayout(NamedTuple):
    """Index layout of the node space: cars, leader, boundary cars, obstacles.

    ``[0, n_cars)`` are the cars in ascending id order; then the leader; then
    the left boundary car of levels 1..n_cars; then the right ones; then the
    obstacles; then (open roads, ``n_virtual`` > 0) one virtual leader per head
    car (:mod:`sandbox.model.heads`). With a fleet that never changes the layout
    is fixed for a run so edges keep their meaning. With a fleet that changes
    (docs/fleet-engine.md) a layout is one tick's: it costs nothing to build
    (``NodeLayout(n)``), and a node index means the same node only under the
    same layout, so a graph compared across ticks must be compared with the
    fleet's change in view (an entry or an exit is a graph switch).
    """

    n_cars: int
    n_obstacles: int = 0
    n_virtual: int = 0
    """Virtual leaders of head cars (0: the paper's one leader, node ``leader``)."""
    n_ghosts: int = 0
    """A ring's ghost copies of its cars (docs/rings.md): ``2 n_cars`` on a ring, car ``i``'s copy one
    length ahead (:meth:`ghost`, ``i``) and one behind (``n_cars + i``); 0 on a straight road."""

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

    def virtual_leader(self, index):
        """Node index of the virtual leader of head ``index`` (0-based)."""
        return 3 * self.n_cars + 1 + self.n_obstacles + index

    def ghost(self, index):
        """Node index of ghost ``index`` (a ring's car ``index`` one length ahead; ``n_cars + index``: behind)."""
        return 3 * self.n_cars + 1 + self.n_obstacles + self.n_virtual + index

    @property
    def size(self) -> int:
        return 3 * self.n_cars + 1 + self.n_obstacles + self.n_virtual + self.n_ghosts

    # Slices of the node arrays (every caller uses these, never the index arithmetic).

    @property
    def cars(self) -> slice:
        """The cars, in ascending id order."""
        return slice(0, self.n_cars)

    @property
    def lefts(self) -> slice:
        """The left boundary cars of levels 1..n_cars."""
        return slice(self.n_cars + 1, 2 * self.n_cars + 1)

    @property
    def rights(self) -> slice:
        """The right boundary cars of levels 1..n_cars."""
        return slice(2 * self.n_cars + 1, 3 * self.n_cars + 1)

    @property
    def boundaries(self) -> slice:
        """Both boundary sets, left then right."""
        return slice(self.n_cars + 1, 3 * self.n_cars + 1)

    @property
    def obstacles(self) -> slice:
        """The obstacle nodes."""
        return slice(3 * self.n_cars + 1, 3 * self.n_cars + 1 + self.n_obstacles)

    @property
    def virtual_leaders(self) -> slice:
        """The virtual leaders of head cars."""
        return slice(3 * self.n_cars + 1 + self.n_obstacles, 3 * self.n_cars + 1 + self.n_obstacles + self.n_virtual)

    @property
    def ghosts(self) -> slice:
        """A ring's ghost copies of its cars (ahead, then behind)."""
        return slice(self.size - self.n_ghosts, self.size)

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
        if node < 3 * n + 1 + self.n_obstacles:
            return f"O{node - 3 * n - 1}"
        if node >= self.size - self.n_ghosts:  # a ring's ghost is its car, one length away
            return int(car_ids[(node - (self.size - self.n_ghosts)) % n])
        return f"V{node - 3 * n - 1 - self.n_obstacles}"


_MIX1 = np.uint64(0x9E3779B97F4A7C15)
_MIX2 = np.uint64(0xBF58476D1CE4E5B9)


def _edge_hashes(src: np.ndarray, tgt: np.ndarray, n_nodes: int) -> np.ndarray:
    """Mixed 64-bit keys ``tgt * n_nodes + src`` of the edges (uint64 arithmetic, modulo 2^64)."""
    # (in place, through one scratch array; an int64 array's uint64 view is its astype(np.uint64): the same bits)
    h = tgt.astype(np.uint64)
    h *= np.uint64(n_nodes)
    h += src.view(np.uint64) if src.dtype == np.int64 else src.astype(np.uint64)
    h *= _MIX1
    t = np.right_shift(h, np.uint64(31))
    h ^= t
    h *= _MIX2
    np.right_shift(h, np.uint64(29), out=t)
    h ^= t
    return h


def _fingerprint(h: np.ndarray) -> tuple[int, int, int]:
    return (int(h.shape[0]), int(h.sum(dtype=np.uint64)), int(np.bitwise_xor.reduce(h)) if h.size else 0)


def edge_fingerprint(src: np.ndarray, tgt: np.ndarray, n_nodes: int) -> tuple[int, int, int]:
    """An order-independent fingerprint of an edge set: (count, sum, xor) of
    mixed 64-bit edge keys. Equal sets give equal fingerprints; different
    sets collide with probability about 2^-64 (used only to detect switches)."""
    return _fingerprint(_edge_hashes(src, tgt, n_nodes))


def target_hash_sums(src: np.ndarray, tgt: np.ndarray, n_nodes: int, h: np.ndarray | None = None) -> np.ndarray:
    """Per target node, the sum of 40-bit hashes of its incoming edges.

    Exact in float64 for up to 8,192 in-edges per target, so a target with the
    same in-edges always gives the same sum, and one whose in-edges changed a
    different sum but by a 2^-40 coincidence: the switch log diffs only the
    targets whose sums differ.
    """
    if h is None:
        h = _edge_hashes(src, tgt, n_nodes)
    return np.bincount(tgt, weights=np.right_shift(h, np.uint64(24)).astype(np.float64, copy=False),
                       minlength=n_nodes)


class Graph(NamedTuple):
    """Directed weighted edges ``src -> tgt``.

    Edges are in no particular order unless the graph is canonical (sorted
    by target, then source: :meth:`canonical`); ``fp`` is the edge set's
    fingerprint (:func:`edge_fingerprint`), so comparing two ticks' graphs
    costs no sort.
    """

    src: np.ndarray
    tgt: np.ndarray
    w: np.ndarray
    fp: tuple | None = None
    tsum: np.ndarray | None = None
    """Per-target hash sums of the in-edges (:func:`target_hash_sums`), when known."""
    equal_split: bool = False
    """Every target's in-edges carry W / in-degree (sensing's ``equal`` split): a target's weights
    follow from its in-edge set, so a target whose :attr:`tsum` is unchanged kept its weights."""

    @property
    def n_edges(self) -> int:
        return int(self.src.shape[0])

    def canonical(self) -> Graph:
        """The same graph with edges sorted by (target, source)."""
        order = np.lexsort((self.src, self.tgt))
        return Graph(self.src[order], self.tgt[order], self.w[order], self.fp, self.tsum, self.equal_split)

    def same_edges(self, other: Graph) -> bool:
        """True when both graphs have the same edge set (weights ignored)."""
        if self.src.shape != other.src.shape:
            return False
        if self.fp is not None and other.fp is not None:
            return self.fp == other.fp
        a, b = self.canonical(), other.canonical()
        return bool(np.array_equal(a.src, b.src) and np.array_equal(a.tgt, b.tgt))

    def triples(self, layout: NodeLayout, car_ids) -> list[list]:
        """Edges as ``[source, target, weight]`` with summary ids, sorted by (target, source)."""
        g = self.canonical()
        return [
            [layout.label(int(s), car_ids), int(car_ids[t]), float(w)]
            for s, t, w in zip(g.src, g.tgt, g.w)
        ]


def empty_graph() -> Graph:
    z = np.zeros(0, dtype=np.int64)
    return Graph(z, z.copy(), np.zeros(0), (0, 0, 0))


def make_graph(src: np.ndarray, tgt: np.ndarray, w: np.ndarray, n_nodes: int | None = None,
               canonical: bool = True, equal_split: bool = False) -> Graph:
    """Build a graph with its fingerprint; sorted by (target, source) when ``canonical``.

    ``n_nodes`` bounds the node indices (the layout's size); ``equal_split`` declares that ``w``
    is W / in-degree on every target (:attr:`Graph.equal_split`).
    """
    src = np.asarray(src, dtype=np.int64)
    tgt = np.asarray(tgt, dtype=np.int64)
    w = np.asarray(w, dtype=np.float64)
    if n_nodes is None:
        n_nodes = int(max(src.max(initial=0), tgt.max(initial=0))) + 1
    h = _edge_hashes(src, tgt, n_nodes)
    fp = _fingerprint(h)
    tsum = target_hash_sums(src, tgt, n_nodes, h)
    if canonical:
        order = np.argsort(tgt * n_nodes + src)
        src, tgt, w = src[order], tgt[order], w[order]
    return Graph(src, tgt, w, fp, tsum, equal_split)


def edited_graph(g: Graph, in_degree: np.ndarray, src: np.ndarray, tgt: np.ndarray, added: tuple, removed: tuple,
                 total_w: float) -> tuple[Graph, np.ndarray]:
    """``make_graph(src, tgt, split_weights(tgt, total_w, n), size, canonical=False, equal_split=True)`` (``n``
    the cars, ``size`` the nodes of ``g``) and the in-degrees of ``tgt``, for the edges ``src -> tgt`` of the
    equal-split graph ``g`` (``in_degree``: its in-degree per car) with the edges ``added`` put in and
    ``removed`` taken out, each ``(src, tgt)``: the very arrays, from ``g``'s. The fingerprint's sum and xor are
    updated modulo 2^64 (as ``h.sum(dtype=uint64)`` wraps); the per-target hash sums are exact integers in
    float64 (up to 8,192 in-edges a target, :func:`target_hash_sums`), so adding the new edges' and taking
    away the gone ones' gives the new edges' sums; each target's weight is W / its in-degree."""
    size = g.tsum.shape[0] if g.tsum is not None else 0
    if src.shape[0] == 0 or g.tsum is None or g.tsum.dtype != np.float64:  # (an empty graph's sums are integers)
        n = in_degree.shape[0]
        return (make_graph(src, tgt, split_weights(tgt, total_w, n), size or None, canonical=False,
                           equal_split=True), np.bincount(tgt, minlength=n))
    (a_src, a_tgt), (r_src, r_tgt) = added, removed
    a_h, r_h = _edge_hashes(a_src, a_tgt, size), _edge_hashes(r_src, r_tgt, size)
    count, total, xor = g.fp
    total = (total - int(r_h.sum(dtype=np.uint64)) + int(a_h.sum(dtype=np.uint64))) % (1 << 64)
    xor ^= int(np.bitwise_xor.reduce(r_h)) ^ int(np.bitwise_xor.reduce(a_h))
    tsum = g.tsum.copy()
    np.subtract.at(tsum, r_tgt, np.right_shift(r_h, np.uint64(24)).astype(np.float64))
    np.add.at(tsum, a_tgt, np.right_shift(a_h, np.uint64(24)).astype(np.float64))
    deg = in_degree.copy()
    np.subtract.at(deg, r_tgt, 1)
    np.add.at(deg, a_tgt, 1)
    return Graph(src, tgt, total_w / deg.take(tgt), (int(src.shape[0]), total, xor), tsum, True), deg


def laplacian_apply(g: Graph, values: np.ndarray, n_cars: int) -> np.ndarray:
    """Car rows of ``L v`` for node values ``v``: ``sum_j w_ij (v_i - v_j)``."""
    if getattr(values, "dtype", None) != np.float64:  # (other dtypes: numpy's own promotions, as written)
        return np.bincount(g.tgt, weights=g.w * (values[g.tgt] - values[g.src]), minlength=n_cars)
    d = values.take(g.tgt)  # (take and in place: the values of w * (values[tgt] - values[src]))
    d -= values.take(g.src)
    d *= g.w
    return np.bincount(g.tgt, weights=d, minlength=n_cars)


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
        # (raw = 1: total_w * raw / norm[tgt] is total_w / indegree, the in-degree a count, exact in float64)
        return total_w / np.bincount(tgt, minlength=n_cars).take(tgt)
    norm = np.bincount(tgt, weights=raw, minlength=n_cars)
    return total_w * raw / norm[tgt]


def levels_by_hops(src: np.ndarray, tgt: np.ndarray, roots: np.ndarray, n_cars: int) -> np.ndarray:
    """Levels (A4) as the paper counts them: hops from the leader along the shortest chain of cars ahead.

    ``roots`` (cars that see no car) are level 1; every other car is one more
    than the lowest level among the cars it sees (breadth-first search from
    the roots). With a finite cone range a car that falls behind a level-mate
    keeps its level (it still sees the row ahead), so a formation recovers its
    rows after a disturbance; a car that sees two rows ahead joins the nearer
    row's successors. Cars not reachable from a root get level 0.

    Vectorised: each round assigns every unlevelled target of the frontier.
    """
    level = np.zeros(n_cars, dtype=np.int64)
    level[roots] = 1
    if src.size == 0:
        return level
    order = np.argsort(src, kind="stable")
    t_sorted = tgt[order]
    bounds = np.searchsorted(src[order], np.arange(n_cars + 1), side="left")
    starts, ends = bounds[:-1], bounds[1:]
    frontier = np.asarray(roots, dtype=np.int64)
    depth = 1
    while frontier.size:
        counts = ends[frontier] - starts[frontier]
        total = int(counts.sum())
        if total == 0:
            break
        idx = np.repeat(starts[frontier] - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(total)
        nxt = np.unique(t_sorted[idx])
        nxt = nxt[level[nxt] == 0]
        depth += 1
        level[nxt] = depth
        frontier = nxt
    return level


def levels_from_edges(src: np.ndarray, tgt: np.ndarray, roots: np.ndarray, n_cars: int) -> np.ndarray:
    """Levels (A4): hops from the leader counted along the longest chain of cars ahead.

    ``src -> tgt`` are car-to-car Y edges (car indices); ``roots`` are the cars
    that see no car and follow the leader (level 1). A car's level is one more
    than the highest level among the cars it sees, so that A5 ("influence
    reaches one level at most") can prune an edge from two levels ahead:
    counting the shortest chain instead would put a car that sees two rows
    ahead into the row in front of it and drive both rows to the same y.
    The Y graph is acyclic (edges point strictly backwards in y), so this is
    well defined; cars on a cycle (fixed graphs only) get level 0.

    Vectorised Kahn's algorithm: each round releases every car whose
    in-neighbours all have a level; there are as many rounds as levels
    (:func:`sandbox.model.kernels.longest_levels` runs the same rounds in C,
    ~60x faster at 10,000 cars: integers, the same levels).
    """
    level = np.zeros(n_cars, dtype=np.int64)
    kernel = kernels.longest_levels
    if kernel is not None and kernel(src, tgt, n_cars, level):
        return level
    indeg = np.bincount(tgt, minlength=n_cars) if tgt.size else np.zeros(n_cars, dtype=np.int64)
    frontier = np.flatnonzero(indeg == 0)
    if src.size == 0:
        level[frontier] = 1
        return level
    order = np.argsort(src, kind="stable")
    t_sorted = tgt.take(order)
    bounds = np.searchsorted(src.take(order), np.arange(n_cars + 1), side="left")
    starts, ends = bounds[:-1], bounds[1:]
    depth = 1
    # One round a level: the frontier's out-edges gathered (only the frontier's successors are touched: a
    # full-length bincount per round made a formation of L levels cost L x N), their targets' in-degrees
    # lowered by the edges from the frontier, the targets reaching zero the next frontier. Method calls and
    # in-place ufuncs only: a formation of 100,000 cars has 2,500 rounds, and numpy's Python-level helpers
    # (np.r_, np.diff, np.append) cost more than the work of a round.
    while frontier.size:
        level[frontier] = depth
        first = starts.take(frontier)
        counts = ends.take(frontier)
        counts -= first
        total = int(counts.sum())
        if total == 0:
            break
        # (the edge positions: each frontier car's run starts..ends, concatenated in frontier order)
        base = counts.cumsum()
        np.subtract(first, base, out=base)
        base += counts
        idx = base.repeat(counts)
        idx += np.arange(total)
        hit = t_sorted.take(idx)
        hit.sort()
        new = np.empty(total, dtype=bool)  # the first of each run of equal targets
        new[0] = True
        np.not_equal(hit[1:], hit[:-1], out=new[1:])
        at = new.nonzero()[0]
        dec = np.empty(at.shape[0], dtype=np.int64)  # each target's edges from the frontier
        np.subtract(at[1:], at[:-1], out=dec[:-1])
        dec[-1] = total - at[-1]
        hit = hit.take(at)
        left = indeg.take(hit)
        left -= dec
        indeg[hit] = left
        frontier = hit.compress(left == 0)
        depth += 1
    return level
