"""Cone sensing from one batched spatial index, and the influence graphs it gives.

Each tick every car's candidate neighbours come from a single k-d tree over
all car centres (``scipy.spatial.cKDTree.query_pairs``), never from a loop
over all pairs. The exact cone tests then run on the candidate pairs in numpy:

* Y (A1): node j influences car i when j lies inside i's forward cone
  (half-angle ``cone_deg / 2`` about +y) within ``range_m``. A car with no
  car in its Y cone follows the leader (node 0). Levels are hops from the
  leader along the longest chain of cars ahead (A4), recomputed from these
  raw edges every tick, and only edges from the level directly above are
  kept (A5: influence reaches one level).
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
import time
from typing import NamedTuple

import numpy as np

from sandbox.model.graphs import (
    Graph,
    NodeLayout,
    edited_graph,
    levels_by_hops,
    levels_from_edges,
    make_graph,
    split_weights,
)
from sandbox.model.pair_delta import PairDelta, pair_offsets
from sandbox.model.verlet import FleetChange, VerletPairs, candidate_pairs, displacement, reference_copy

__all__ = ["SensingCache", "SensingParams", "Sensed", "candidate_pairs", "sense"]


class SensingParams(NamedTuple):
    """The cone rule's parameters: the cones of ``sensing.y`` / ``sensing.x``, the keys of ``sensing``
    of the same name, and ``laws.W``, ``laws.split``, ``road.boundary`` (each key's doc and default
    are its description's, sandbox.io.schema; tests/io/test_key_descriptions.py checks the defaults)."""

    y_cone_deg: float
    y_range_m: float
    x_cone_deg: float
    x_range_m: float
    level_tol_m: float
    W: float
    split: str = "equal"
    boundary: str = "left"
    level_rule: str = "longest"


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


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal(a, b)`` of two arrays (NaN unequal), without its wrapper."""
    return a.shape == b.shape and bool((a == b).all())


class SensingCache:
    """What one tick's sensing may reuse from earlier ticks.

    * A Verlet neighbour list: the k-d tree is queried with the range plus a
      ``skin``, and that candidate list is reused for as long as no car has
      moved more than ``skin / 2`` relative to the formation's common motion.
      Then every pair now within range was within range + skin at the query,
      so the list still holds every candidate, and the exact cone tests on it
      give exactly the graphs a fresh query would. Cars moving in lockstep
      (what the paper's laws produce) rarely force a new query.
    * The last levels, as a warm start for the next tick's (see :func:`_levels`).

    A fleet that changes (docs/fleet-engine.md): pass each tick's car ids
    (``sense(..., ids=...)``, or :meth:`follow`). On a tick whose rows are not
    the previous tick's cars, the reused graphs are dropped (they are one
    computation, O(n + pairs), the cost of any tick the cache cannot reuse),
    the levels' warm start is moved to the new rows (O(n)), and the Verlet
    list is renumbered on exits only or re-queried on an entry
    (:meth:`sandbox.model.verlet.VerletPairs.follow`). Without ids the cache
    assumes the rows are the same cars every tick (a fleet that never changes).
    """

    __slots__ = ("levels", "verlet", "reuses", "graph_s", "fleet_changes", "_sensed", "_mx0", "_my0", "_margin",
                 "_walls", "_backoff", "_skip", "_y", "y_reuses", "_lv", "delta", "_xg", "x_switch")

    def __init__(self, skin_m: float | None = None) -> None:
        self.levels: np.ndarray | None = None
        self.verlet = VerletPairs(skin_m)
        """The candidate pairs (:mod:`sandbox.model.verlet`)."""
        self.reuses = 0
        """How many ticks reused the previous graphs unchanged (for benchmarks)."""
        self.graph_s = 0.0
        """Seconds spent building graphs from the cone tests (levels, pruning, weights), for benchmarks."""
        self.fleet_changes = 0
        """Ticks whose cars differed from the previous tick's (entries or exits)."""
        self._sensed: Sensed | None = None
        self._mx0 = self._my0 = self._margin = self._walls = None
        self._backoff = 0
        self._skip = 0
        self._y: tuple | None = None
        """The last Y graph and what it was built from (:func:`_same_y_edges`)."""
        self.y_reuses = 0
        """Ticks whose raw Y edges were the last tick's, so the Y graph and levels were kept (for benchmarks)."""
        self._lv: tuple | None = None
        """The last levels array, its level count and :func:`_level_runs` (the same while it is kept)."""
        self.delta = PairDelta()
        """The pair decisions carried between ticks (:mod:`sandbox.model.pair_delta`)."""
        self._xg: tuple | None = None
        """The last carried tick's car-pair X edges, levels, layout, walls seen and the X graph built from them."""
        self.x_switch: tuple | None = None
        """After :func:`sense`: ``(last X graph, this X graph, edges that appeared, edges that disappeared)`` when this
        tick's X graph is the last carried tick's with only X range pairs flipped (the same levels, layout and walls
        seen: the wall edges are the last graph's), each ``(k, 2)`` in :func:`sandbox.model.switches.edge_diff`'s
        order (:attr:`sandbox.model.pair_delta.PairDelta.known`), else None."""

    def follow(self, ids: np.ndarray) -> FleetChange | None:
        """This tick's rows are cars ``ids`` (ascending); returns the change, None when the same cars."""
        ch = self.verlet.follow(ids)
        if ch is None:
            return None
        self.fleet_changes += 1
        self._sensed = None
        self._y = None
        self.delta.reset()
        self._xg = None
        self._margin = None
        self._mx0 = self._my0 = self._walls = None
        # A change is a failed reuse for the back-off too: else, on a run of ticks with a change, the margins
        # (the costliest part of a full computation) were computed on every one of them and never used.
        self._backoff = min(64, 2 * self._backoff + 1)
        self._skip = self._backoff
        if self.levels is not None and self.levels.shape[0] == ch.old_rows.shape[0] + ch.left:
            self.levels = ch.remap(self.levels, 0)
        else:
            self.levels = None
        return ch

    @property
    def queries(self) -> int:
        """How many k-d tree queries were made (for benchmarks)."""
        return self.verlet.queries

    def reuse(self, x: np.ndarray, y: np.ndarray, left_x: np.ndarray, right_x: np.ndarray) -> Sensed | None:
        """Last tick's sensing, when no cone decision can have changed since.

        Each pair's every decision (in range, ahead, inside the cone, level
        with, left of) flips only when the pair's relative position crosses a
        line or circle; per car, ``_margin`` holds half the smallest distance
        of its pairs to any of those boundaries, capped so the Verlet list
        stays valid. If every car moved less than that relative to the
        common motion, and less than its wall margin in absolute x (walls,
        the left-most car of each level), every decision is unchanged, hence
        the graphs, levels, weights and boundary cars are exactly the previous ones.
        """
        prev = self._sensed
        if prev is None or self._margin is None or self._mx0.shape != x.shape:
            return None
        ddx, moved2 = displacement(x, y, self._mx0, self._my0)  # (shared with a list of the same reference)
        # (the array methods and == for np.all and np.array_equal: the same answers, without their wrappers)
        ok = bool((np.abs(ddx) < self._walls[0]).all())
        ok = ok and bool((moved2 < self._margin).all())
        ok = ok and _same(left_x, self._walls[1]) and _same(right_x, self._walls[2])
        if not ok:
            self._margin = None
            self._backoff = min(64, 2 * self._backoff + 1)
            self._skip = self._backoff
            return None
        self._backoff = 0
        self.reuses += 1
        return prev

    def remember(self, sensed: Sensed, x: np.ndarray, y: np.ndarray, left_x: np.ndarray,
                 right_x: np.ndarray, margin_fn, wall_fn) -> None:
        """Store a full computation; margins are computed unless backing off."""
        self._sensed = sensed
        if self._skip > 0:
            self._skip -= 1
            self._margin = None
            return
        v = self.verlet
        verlet_left = 0.5 * v.skin(v.radius) - np.sqrt(v.moved2(x, y))
        self._margin = np.minimum(0.5 * margin_fn(), verlet_left) - 1e-9
        np.maximum(self._margin, 0.0, out=self._margin)
        self._margin *= self._margin  # compared with squared deviations
        self._mx0, self._my0 = reference_copy(x), reference_copy(y)
        self._walls = (wall_fn() - 1e-9, left_x.copy(), right_x.copy())

    def pairs(self, x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        return self.verlet.pairs(x, y, radius)


def _levels(ys: np.ndarray, yt: np.ndarray, roots_mask: np.ndarray, n: int, cache: SensingCache | None,
            rule: str = "longest") -> np.ndarray:
    """Levels (A4) over the raw Y edges ``ys -> yt``: the longest chain from the leader, or (``rule = 'hops'``)
    the shortest.

    The fixed point of ``level_i = 1`` (roots) / ``1 + max_{j -> i} level_j``
    (``min`` for hops) is unique on the Y graph, which is acyclic (edges point
    strictly backwards in y). Last tick's levels are tried first: one
    vectorised relaxation confirms them when nothing changed; a few more
    repair small changes; otherwise Kahn's algorithm (longest,
    :func:`sandbox.model.graphs.levels_from_edges`) or a breadth-first search
    (hops, :func:`sandbox.model.graphs.levels_by_hops`) recomputes them.
    """
    hops = rule == "hops"
    full = levels_by_hops if hops else levels_from_edges
    prev = cache.levels if cache is not None else None
    if prev is not None and prev.shape[0] == n and ys.size and not hops and _confirms(prev, ys, yt, roots_mask):
        level = prev  # (the loop's first relaxation would give prev: its break, without the ufunc.at)
    elif prev is not None and prev.shape[0] == n and ys.size:
        level = prev
        for _ in range(3):
            if hops:
                cand = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
                np.minimum.at(cand, yt, level[ys] + 1)
                cand[cand == np.iinfo(np.int64).max] = 0
            else:
                cand = np.zeros(n, dtype=np.int64)
                np.maximum.at(cand, yt, level[ys] + 1)
            cand[roots_mask] = 1
            if np.array_equal(cand, level):
                break
            level = cand
        else:
            level = full(ys, yt, np.flatnonzero(roots_mask), n)
    else:
        level = full(ys, yt, np.flatnonzero(roots_mask), n)
    if cache is not None:
        cache.levels = level
    return level


def _same_y_edges(last: tuple, a: np.ndarray, b: np.ndarray, in_y: np.ndarray, neg: np.ndarray, layout: NodeLayout,
                  p: SensingParams) -> bool:
    """Whether this tick's raw Y edges are the last tick's (``last``: :attr:`SensingCache._y`): the same
    candidate pair arrays (the Verlet list, kept as the very arrays between its queries), the same pairs in the
    Y cone (``in_y``) and the same car ahead in each (``neg``: dy < 0, read where ``in_y``), under the same
    layout and parameters."""
    if last[0] is not a or last[1] is not b or last[4] != layout or last[5] != p:
        return False
    if last[2] is in_y and last[3] is neg:  # (the very arrays: sandbox.model.pair_delta carried them)
        return True
    return _same(last[2], in_y) and not bool(((neg ^ last[3]) & in_y).any())


def _confirms(level: np.ndarray, ys: np.ndarray, yt: np.ndarray, roots_mask: np.ndarray) -> bool:
    """Whether one relaxation of the longest rule leaves ``level`` as it is (``cand == level`` in
    :func:`_levels`), from comparisons instead of ``np.maximum.at``: the relaxation gives a root 1 and
    any other car the largest ``level[j] + 1`` of its in-edges ``j -> i`` (0 without one), so it keeps
    ``level`` exactly when every root is at 1, no in-edge of another car exceeds its level and each such
    car has an in-edge that attains it (or, with none, is at 0)."""
    if not bool((level[roots_mask] == 1).all()):
        return False
    v = level.take(ys)
    v += 1
    lt = level.take(yt)
    other = ~roots_mask.take(yt)  # (an in-edge of a root decides nothing: the relaxation sets it to 1)
    if bool(((v > lt) & other).any()):
        return False
    fed = np.zeros(level.shape[0], dtype=bool)
    fed[yt] = True
    has = roots_mask | (~fed & (level == 0))
    has[yt.compress((v == lt) & other)] = True
    return bool(has.all())


def _ahead_behind(a: np.ndarray, b: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(car ahead, car behind) of each pair, ``dy = y_b - y_a``."""
    flip = dy < 0
    return np.where(flip, a, b), np.where(flip, b, a)


def _extreme_per_level(x: np.ndarray, levels: np.ndarray, n_levels: int, ufunc) -> np.ndarray:
    """Index of the car with the smallest (np.minimum) or largest x of each level 1..n_levels.

    Ties go to the highest car index, deterministically.
    """
    fill = np.inf if ufunc is np.minimum else -np.inf
    best = np.full(n_levels + 1, fill)
    ufunc.at(best, levels, x)
    hit = np.flatnonzero(x == best[levels])
    out = np.zeros(n_levels + 1, dtype=np.int64)
    out[levels[hit]] = hit
    return out[1:]


def _level_runs(levels: np.ndarray) -> tuple:
    """What :func:`_boundary_cars` needs of ``levels`` alone: the stable order of the cars by level (None when
    the rows are in level order already, as a formation's ids are), the first position of each level's run in
    that order and that level; one computation serves every tick that keeps the very ``levels`` array."""
    if bool((levels[1:] >= levels[:-1]).all()):
        order, lv = None, levels
    else:
        order = levels.argsort(kind="stable")
        lv = levels.take(order)
    starts = (lv[1:] != lv[:-1]).nonzero()[0]
    starts += 1
    starts = np.concatenate((np.zeros(1, dtype=starts.dtype), starts))
    return order, starts, lv.take(starts)


def _level_ends(levels: np.ndarray, n_levels: int, runs: tuple) -> tuple:
    """``runs`` (:func:`_level_runs` of ``levels``) with what :func:`_boundary_cars` needs for rows in level order
    whose x increases strictly along each level (a formation's ids, left to right in each row): where the level
    changes between consecutive rows, and its answer then, the first and the last row of each level's run.
    With x strictly increasing within a run, the run's first car is its level's one smallest x and its last the
    one largest (no tie for the highest index to win), which is what the general code finds; the two arrays
    are made once for the levels array and read-only (every tick that keeps ``levels`` returns the same)."""
    order, starts, present = runs
    if order is not None:
        return runs
    split = levels[1:] != levels[:-1]
    last = np.concatenate((starts[1:] - 1, np.full(1, levels.shape[0] - 1, dtype=starts.dtype)))
    lm, rm = np.zeros(n_levels + 1, dtype=np.int64), np.zeros(n_levels + 1, dtype=np.int64)
    lm[present], rm[present] = starts, last
    lm, rm = lm[1:], rm[1:]
    lm.flags.writeable = False
    rm.flags.writeable = False
    return order, starts, present, split, (lm, rm)


def _boundary_cars(x: np.ndarray, levels: np.ndarray, n_levels: int, runs: tuple | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``(_extreme_per_level(..., np.minimum), _extreme_per_level(..., np.maximum))``, the very same indices:
    each level's extreme x by ``ufunc.reduceat`` over the cars in level order (:func:`_level_runs`, ``runs``
    when known) instead of ``ufunc.at`` (slow: ~37 ns a car); a min or a max is the same whatever the order
    it is taken in (NaN included)."""
    n = x.shape[0]
    if n == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z.copy()
    order, starts, present = _level_runs(levels) if runs is None else runs[:3]
    if order is None and len(runs or ()) > 3:  # (rows in level order: :func:`_level_ends`)
        split, ends = runs[3], runs[4]
        if bool(((x[1:] > x[:-1]) | split).all()) and not math.isnan(x.sum()):  # (a NaN alone in its level: no)
            return ends
    xs = x if order is None else x.take(order)
    out = []
    for ufunc, fill in ((np.minimum, np.inf), (np.maximum, -np.inf)):
        best = np.full(n_levels + 1, fill)
        best[present] = ufunc.reduceat(xs, starts)
        hit = (x == best.take(levels)).nonzero()[0]
        o = np.zeros(n_levels + 1, dtype=np.int64)
        o[levels.take(hit)] = hit
        out.append(o[1:])
    return out[0], out[1]


def sense(
    x: np.ndarray,
    y: np.ndarray,
    left_x: np.ndarray,
    right_x: np.ndarray,
    layout: NodeLayout,
    p: SensingParams,
    cache: SensingCache | None = None,
    ids: np.ndarray | None = None,
    occluders: np.ndarray | None = None,
) -> Sensed:
    """Influence graphs of all cars at one instant.

    ``x``, ``y`` are car centres [m]; ``left_x``/``right_x`` are the wall lines
    at each car's y [m]. Returns both graphs over ``layout``'s node space.
    Each unordered candidate pair gives at most one Y edge and one X edge,
    from the car ahead to the car behind (or, for cars level with each other,
    from the boundary side outwards). ``ids``: the car id of each row (ascending), for a
    fleet that changes between ticks (:meth:`SensingCache.follow`); None: the same cars every tick.
    ``occluders``: (k, 4) wall segments x1, y1, x2, y2 no cone sees through (a ramp's separating wall,
    :func:`sandbox.model.ramps.blocked`): a pair whose connecting segment crosses one is no candidate; the
    previous tick's graphs are then never reused (a pair's visibility changes with no cone decision).
    """
    n = x.shape[0]
    if cache is not None:
        cache.x_switch = None
    if ids is not None and cache is not None:
        cache.follow(ids)
    reusable = cache is not None and p.split == "equal" and occluders is None
    if reusable:
        hit = cache.reuse(x, y, left_x, right_x)
        if hit is not None:
            return hit
    radius = max(p.y_range_m, p.x_range_m)
    a, b = cache.pairs(x, y, radius) if cache is not None else candidate_pairs(x, y, radius)
    if occluders is not None and occluders.shape[0] and a.shape[0]:
        from sandbox.model.ramps import blocked

        seen = ~blocked(x[a], y[a], x[b], y[b], occluders)
        a, b = a[seen], b[seen]
    equal = p.split == "equal"
    # The last ticks' pair decisions, the pairs near a boundary redone (sandbox.model.pair_delta), or None.
    delta = cache.delta if cache is not None and equal and occluders is None and p.boundary != "both" else None
    carried = delta.step(x, y, a, b, layout, p) if delta is not None else None
    if carried is not None:
        in_y, neg = carried
        dx = dy = ady = d2 = None
    else:
        # (take and compress for [] with indices and masks, and in-place arithmetic: the same values)
        dx, dy, d2 = pair_offsets(x, y, a, b)
        ady = np.abs(dy)

        # 1. Y cone (A1): the car ahead is inside the behind car's cone and range.
        cos_y = math.cos(math.radians(p.y_cone_deg) / 2)
        in_y = ady * ady >= d2 * ((cos_y * cos_y) * (1 - 1e-12))
        in_y &= d2 <= p.y_range_m ** 2
        in_y &= ady > 0
        neg = dy < 0  # (where in_y: the pair's car ahead is a, _ahead_behind)
    t_graph = time.perf_counter()
    flat = p.level_rule == "none"  # a ring (sandbox.model.ring_sensing): no leader to count levels from
    last_y = cache._y if cache is not None and equal else None
    if last_y is not None and _same_y_edges(last_y, a, b, in_y, neg, layout, p):
        if last_y[2] is not in_y:  # (the very arrays next time: PairDelta keeps them while no decision flips)
            cache._y = (a, b, in_y, neg, *last_y[4:])
        # The very raw Y edges of the last tick (same pairs, same cone hits, same car ahead in each): its levels
        # and Y graph are what steps 2 and 3 would compute again (the levels' fixed point is unique).
        y_graph, levels = last_y[6], last_y[7]
        cache.y_reuses += 1
    else:
        iy = in_y.nonzero()[0]
        flip_y = neg.take(iy)
        ia, ib = a.take(iy), b.take(iy)
        ys, yt = np.where(flip_y, ia, ib), np.where(flip_y, ib, ia)

        # 2. Levels (A4): cars that see no car follow the leader and form level 1.
        roots_mask = np.bincount(yt, minlength=n) == 0
        levels = np.ones(n, dtype=np.int64) if flat else _levels(ys, yt, roots_mask, n, cache, p.level_rule)

        # 3. A5: keep only Y edges from the level directly above (every edge when there are no levels).
        keep = np.ones(ys.shape[0], dtype=bool) if flat else levels[ys] == levels[yt] - 1
        roots = np.flatnonzero(roots_mask)
        y_src = np.concatenate((ys[keep], np.full(roots.shape[0], layout.leader, dtype=np.int64)))
        y_tgt = np.concatenate((yt[keep], roots))
        y_dist = None
        if not equal:
            y_dist = np.concatenate((np.sqrt(d2[iy][keep]), np.ones(roots.shape[0])))
        y_graph = make_graph(y_src, y_tgt, split_weights(y_tgt, p.W, n, y_dist, p.split), layout.size,
                             canonical=False, equal_split=equal)
        if cache is not None and equal:
            cache._y = (a, b, in_y, neg, layout, p, y_graph, levels)

    # 4. Boundary cars (B2): one per level on each walled side, at the y of
    #    the level's left-most (right-most) car.
    memo = cache._lv if cache is not None else None
    if memo is not None and memo[0] is levels:  # (the levels of the last tick, kept with its Y graph)
        n_levels, runs = memo[1], memo[2]
    else:
        n_levels = int(levels.max()) if n else 0
        runs = _level_ends(levels, n_levels, _level_runs(levels)) if n else None
        if cache is not None:
            cache._lv = (levels, n_levels, runs)
    leftmost, rightmost = _boundary_cars(x, levels, n_levels, runs)

    if carried is None:
        src, tgt, dist = _x_view(a, b, dx, dy, ady, d2, x, left_x, right_x, p, equal)
        if delta is not None:
            delta.build(x, y, a, b, dx, dy, ady, d2, in_y, neg, layout, p, cache.verlet.skin(radius))
    else:
        src, tgt = delta.x_pairs(levels)  # (the level filter applied)
        dist = None
    walls = []  # (side, gap to the wall, within the X range) of each walled side
    for side in ("left", "right"):
        if p.boundary == "both" or (p.boundary == "left" and side == "left"):
            gap = x - left_x if side == "left" else right_x - x
            walls.append((side, gap, gap <= p.x_range_m))
    last_x = cache._xg if carried is not None else None
    if last_x is not None and not (last_x[2] is levels and last_x[3] == layout
                                   and all(_same(w[2], seen) for w, seen in zip(walls, last_x[4]))):
        last_x = None  # (other levels, layout or walls seen: the X graph in full)
    change = delta.change if last_x is not None else None
    if last_x is not None and last_x[0] is src and last_x[1] is tgt:
        # The very car-pair edges (no decision flipped), levels and walls seen of the last tick: its X graph.
        x_graph = last_x[5]
    elif (last_x is not None and delta.known is not None and last_x[0] is delta.known[0]
          and _few_edit(last_x[5], src, delta.known)):
        # The list rebuilt, or edited (PairDelta._edited: then known holds change's very edges as rows), with only X
        # range pairs flipped (PairDelta.known): the last graph edited by those few edges with Python integers
        # (_edited_few: the very arrays of graphs.edited_graph and make_graph).
        tail_src, tail_tgt = last_x[7]
        x_src, x_tgt = np.concatenate((src, *tail_src)), np.concatenate((tgt, *tail_tgt))
        deg = last_x[6] if last_x[6] is not None else np.bincount(last_x[5].tgt, minlength=n)
        x_graph, deg = _edited_few(last_x[5], deg, x_src, x_tgt, delta.known[1], delta.known[2], p.W)
        cache._xg = (src, tgt, levels, layout, last_x[4], x_graph, deg, last_x[7])
    elif change is not None and last_x[0] is change[0]:
        # The edge list edited from the last tick's (PairDelta._edited): that graph's fingerprint, hash sums and
        # in-degrees edited by the edges put in and taken out (graphs.edited_graph: the very arrays).
        tail_src, tail_tgt = last_x[7]
        x_src, x_tgt = np.concatenate((src, *tail_src)), np.concatenate((tgt, *tail_tgt))
        deg = last_x[6] if last_x[6] is not None else np.bincount(last_x[5].tgt, minlength=n)
        x_graph, deg = edited_graph(last_x[5], deg, x_src, x_tgt, change[1], change[2], p.W)
        cache._xg = (src, tgt, levels, layout, last_x[4], x_graph, deg, last_x[7])
    else:
        if carried is None:
            lv_gap = levels.take(tgt)
            lv_gap -= levels.take(src)
            ok = lv_gap.view(np.uint64) <= 1  # (lv_gap == 0) | (lv_gap == 1), in one pass
            every = bool(ok.all())  # (the usual case: no pair two levels apart within the X range)
        else:
            every = True  # (PairDelta.x_pairs applied the same filter)
        xs, xt = (src, tgt) if every else (src.compress(ok), tgt.compress(ok))
        src_parts, tgt_parts = [xs], [xt]
        dist_parts = [] if equal else [np.sqrt(dist if every else dist[ok])]
        for side, gap, sees in walls:
            node = layout.boundary_left if side == "left" else layout.boundary_right
            src_parts.append(node(levels.compress(sees)))
            tgt_parts.append(sees.nonzero()[0])  # (np.arange(n)[sees])
            if dist_parts:
                dist_parts.append(np.maximum(gap[sees], 1e-9))
        x_src = np.concatenate(src_parts).astype(np.int64, copy=False)
        x_tgt = np.concatenate(tgt_parts).astype(np.int64, copy=False)
        x_dist = np.concatenate(dist_parts) if dist_parts else None
        x_graph = make_graph(x_src, x_tgt, split_weights(x_tgt, p.W, n, x_dist, p.split), layout.size,
                             canonical=False, equal_split=equal)
        if carried is not None:  # (and what an edit of the next tick needs: the wall edges; the in-degrees then)
            cache._xg = (src, tgt, levels, layout, [w[2] for w in walls], x_graph, None,
                         (src_parts[1:], tgt_parts[1:]))
    if last_x is not None and delta.known is not None and last_x[0] is delta.known[0] and x_graph is not last_x[5]:
        cache.x_switch = (last_x[5], x_graph, delta.known[1], delta.known[2])
    sensed = Sensed(y_graph, x_graph, levels, n_levels, leftmost, rightmost)
    if cache is not None:
        cache.graph_s += time.perf_counter() - t_graph
    if reusable:
        cache.remember(sensed, x, y, left_x, right_x,
                       lambda: _pair_margins(a, b, *_deltas(x, y, a, b, dx, dy, d2), n, p),
                       lambda: _wall_margins(x, left_x, right_x, levels, n_levels, p))
    return sensed


#: Up to this many edges put in and taken out, :func:`_edited_few` edits the last X graph (with more, or none, the
#: graph is built in full).
FEW_EDGES = 32

_M64 = (1 << 64) - 1
_MIX1, _MIX2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9  # (sandbox.model.graphs._edge_hashes' constants)


def _few_edit(g: Graph, src: np.ndarray, known: tuple) -> bool:
    """Whether :func:`_edited_few` applies: a few edges changed, on an equal-split graph whose fingerprint and
    float64 hash sums are known (graphs.edited_graph's own conditions), with edges left."""
    k = known[1].shape[0] + known[2].shape[0]
    return (0 < k <= FEW_EDGES and src.shape[0] > 0 and g.fp is not None and g.tsum is not None
            and g.tsum.dtype == np.float64 and g.equal_split)


def _edited_few(g: Graph, in_degree: np.ndarray, src: np.ndarray, tgt: np.ndarray, appeared: np.ndarray,
                disappeared: np.ndarray, total_w: float) -> tuple[Graph, np.ndarray]:
    """:func:`sandbox.model.graphs.edited_graph` of ``g`` with the ``(k, 2)`` rows ``appeared`` put in and
    ``disappeared`` taken out, for a few edges: each edge's 64-bit hash by Python integers modulo 2^64 (the
    very operations of ``_edge_hashes`` on uint64), the fingerprint's sum and xor and each target's hash sum
    (exact integers in float64) and in-degree edited one edge at a time; the weights W / in-degree of every
    edge of the new list. The very arrays (tests/model/test_graphs3_exact.py)."""
    size = g.tsum.shape[0]
    count, total, xor = g.fp
    tsum = g.tsum.copy()
    deg = in_degree.copy()
    for rows, sign in ((disappeared, -1), (appeared, 1)):
        for s, t in rows.tolist():
            h = ((t * size + s) * _MIX1) & _M64
            h ^= h >> 31
            h = (h * _MIX2) & _M64
            h ^= h >> 29
            total += sign * h
            xor ^= h
            if sign < 0:
                tsum[t] -= float(h >> 24)
                deg[t] -= 1
            else:
                tsum[t] += float(h >> 24)
                deg[t] += 1
    return Graph(src, tgt, total_w / deg.take(tgt), (int(src.shape[0]), total & _M64, xor), tsum, True), deg


def _x_view(a: np.ndarray, b: np.ndarray, dx: np.ndarray, dy: np.ndarray, ady: np.ndarray, d2: np.ndarray,
            x: np.ndarray, left_x: np.ndarray, right_x: np.ndarray, p: SensingParams, equal: bool) -> tuple:
    """The X view's car-pair edges ``(src, tgt, dist)`` before the level filter (step 5 of :func:`sense`;
    ``dist`` the squared distances of an unequal split, else None)."""
    # 5. X view (B1): the car ahead is in the behind car's forward half-plane
    #    (cone); cars level with each other influence one way, from the
    #    boundary side outwards; own level or the one above only (A5).
    #    Only the pairs within the (shorter) X range are looked at.
    cos_x = math.cos(math.radians(p.x_cone_deg) / 2)
    x_r2 = p.x_range_m ** 2
    near = (d2 <= x_r2).nonzero()[0]
    n_ady = ady.take(near)
    n_d2 = None if equal else d2.take(near)
    ahead = n_ady > p.level_tol_m
    tol = p.level_tol_m
    if not (tol > 0 and tol * tol > 4.0 * (x_r2 * (cos_x * cos_x))):  # (else the cone test is implied: below)
        n_d2 = d2.take(near) if n_d2 is None else n_d2
        ahead &= n_ady * n_ady >= n_d2 * (cos_x * cos_x) * (1 - 1e-12)
    # A near pair has n_d2 <= x_r2, and rounding is monotone: n_ady > tol > 0 gives fl(n_ady^2) >= fl(tol^2) >
    # 4 fl(x_r2 cos^2) >= fl(fl(n_d2 cos^2) (1 - 1e-12)), so a wide cone (180 degrees: cos^2 ~ 4e-33) asks nothing
    # more of a pair than to be ahead by more than level_tol_m.
    sel = near.compress(ahead)
    flip = dy.take(sel) < 0
    sa, sb = a.take(sel), b.take(sel)
    src, tgt = np.where(flip, sa, sb), np.where(flip, sb, sa)  # (_ahead_behind)
    dist = None if equal else n_d2.compress(ahead)  # (distances only weigh an unequal split)
    if p.x_cone_deg >= 180.0:
        beside = near.compress(n_ady <= p.level_tol_m)
        pdx = dx.take(beside)
        nz = pdx != 0
        if not nz.all():  # (cars exactly level in x too: rare)
            beside, pdx = beside.compress(nz), pdx.compress(nz)
        pa, pb = a.take(beside), b.take(beside)
        rightward = pdx > 0
        left_car = np.where(rightward, pa, pb)  # the car with the smaller x
        right_car = np.where(rightward, pb, pa)
        beside_d2 = None if equal else d2.take(beside)
        if p.boundary == "both":
            mid = 0.5 * (left_x + right_x)
            to_right = x[right_car] <= mid[right_car]
            to_left = x[left_car] > mid[left_car]
            src = np.concatenate((src, left_car[to_right], right_car[to_left]))
            tgt = np.concatenate((tgt, right_car[to_right], left_car[to_left]))
            if not equal:
                dist = np.concatenate((dist, beside_d2[to_right], beside_d2[to_left]))
        else:
            src = np.concatenate((src, left_car))
            tgt = np.concatenate((tgt, right_car))
            if not equal:
                dist = np.concatenate((dist, beside_d2))
    return src, tgt, dist


def _wall_margins(x: np.ndarray, left_x: np.ndarray, right_x: np.ndarray, levels: np.ndarray, n_levels: int,
                  p: SensingParams) -> np.ndarray:
    """Per car, the absolute lateral motion that could change a decision made
    against the walls (wall within X range, which half of the road: with both
    boundaries only, the one case that asks) or which
    car is the left-most / right-most of its level (the boundary cars' y)."""
    m = np.minimum(np.abs(x - left_x - p.x_range_m), np.abs(right_x - x - p.x_range_m))
    if p.boundary == "both":  # which half of the road a car is in decides a direction only with both boundaries
        np.minimum(m, np.abs(x - 0.5 * (left_x + right_x)), out=m)
    # (rows already in (level, x) order, as a formation's ids are: lexsort's order is the identity, so the
    # same gaps without the sort and the gathers; x NaN anywhere fails the test and takes the sort)
    if bool(((levels[1:] > levels[:-1]) | ((levels[1:] == levels[:-1]) & (x[1:] >= x[:-1]))).all()):
        order, xs, lv = None, x, levels
    else:
        order = np.lexsort((x, levels))
        xs, lv = x[order], levels[order]
    # Each car moving less than half the gap to its x-neighbours in its level
    # keeps the order of x within the level, hence its left-most car.
    gap = np.where(lv[1:] == lv[:-1], 0.5 * np.diff(xs), np.inf)
    per = np.minimum(np.concatenate(([np.inf], gap)), np.concatenate((gap, [np.inf])))
    if order is None:
        return np.minimum(m, per)
    bound = np.empty(x.shape[0])
    bound[order] = per
    return np.minimum(m, bound)


def _deltas(x, y, a, b, dx, dy, d2) -> tuple:
    """``(dx, dy, d2)`` of the pairs as :func:`sense` computes them (given, or computed now)."""
    if dx is None:
        dx, dy, d2 = pair_offsets(x, y, a, b)
    return dx, dy, d2


def _pair_margins(a, b, dx, dy, d2, n: int, p: SensingParams) -> np.ndarray:
    """Per car, the smallest distance of any of its pairs' relative positions to a
    boundary where a sensing decision flips (see :meth:`SensingCache.reuse`).

    Boundaries: the range circles (``|d - r|``), the lines |dy| = level_tol
    (``||dy| - tol|``; with tol = 0 also dy = 0), the line dx = 0 for pairs
    level with each other (``|dx|``: left or right decides the direction),
    and the lines bounding each cone narrower than 180 degrees
    (``||dx| cos h - |dy| sin h|``, the distance to the two lines through the
    cone's edges, a lower bound of the distance to the edges themselves). A
    180-degree cone's edge is dy = 0, which decides nothing once |dy| is
    known to stay on one side of level_tol.
    """
    d = np.sqrt(d2)
    adx, ady = np.abs(dx), np.abs(dy)
    m = np.minimum(np.abs(d - p.y_range_m), np.abs(d - p.x_range_m))
    # Whether a pair is level with each other, and (for the Y cone) ahead at all.
    np.minimum(m, np.abs(ady - p.level_tol_m), out=m)
    if p.level_tol_m <= 0 or p.y_cone_deg >= 180.0:
        np.minimum(m, ady, out=m)  # ahead or behind: the edge of a 180-degree cone
    # Left or right matters only between cars level with each other.
    np.minimum(m, np.where(ady <= p.level_tol_m, adx, np.inf), out=m)
    for cone in {p.y_cone_deg, p.x_cone_deg}:
        if cone >= 180.0:
            continue  # the half-plane's edge is dy = 0: covered above
        h = math.radians(cone) / 2
        np.minimum(m, np.abs(adx * math.cos(h) - ady * math.sin(h)), out=m)
    per_car = np.full(n, np.inf)
    np.minimum.at(per_car, a, m)
    np.minimum.at(per_car, b, m)
    return per_car
