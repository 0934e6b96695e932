"""Candidate pairs of cars from one k-d tree, kept as a Verlet list between queries.

Used by sensing (the cone tests) and by the contact guard (the smallest gap):
both need every pair of cars closer than some radius, every tick, and both
are exact whatever the list holds, as long as it holds every such pair.

The list is the pairs within ``radius + skin`` at the last query. It stays
valid while no car has moved more than ``skin / 2`` relative to the
formation's common motion (a common translation changes no distance): then
every pair now within ``radius`` was within ``radius + skin`` at the query.
Cars moving in lockstep (what the paper's laws produce) rarely force a query.

A fleet that changes (docs/fleet-engine.md): :meth:`VerletPairs.follow` is
given the car ids of each tick's rows. Exits only: the list is renumbered
(pairs of departed cars dropped, O(pairs)), and it stays valid, because the
argument above holds for any common motion. An entry keeps the list too: at the
next look the entered cars get reference positions that move with the common
motion and their pairs within ``radius + skin`` of those (the last query's tree,
the cars entered since, each other), so the same argument holds for them
(O(entries log n), :meth:`VerletPairs._extend`); no query on a tick with an entry.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sandbox.model.kdtree import cKDTree

__all__ = ["FleetChange", "TickMemo", "VerletPairs", "candidate_pairs", "deviation2", "displacement", "fleet_change",
           "reference_copy", "tick_memo"]


def candidate_pairs(x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Unordered pairs (a, b), a < b, of cars closer than ``radius``.

    One k-d tree over all cars, one pair query: O(N log N + pairs).
    """
    if x.shape[0] < 2:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    tree = cKDTree(np.column_stack((x, y)), balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    if pairs.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    return pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)


def _pairs_and_tree(x: np.ndarray, y: np.ndarray, radius: float):
    """:func:`candidate_pairs` and the k-d tree it queried (None for fewer than two cars); the tree of this
    tick's positions is built once for every list that queries them (:func:`_tree_of`)."""
    z = np.zeros(0, dtype=np.int64)
    if x.shape[0] < 2:
        return z, z, (cKDTree(np.column_stack((x, y))) if x.shape[0] else None)
    tree = _tree_of(x, y)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    if pairs.size == 0:
        return z, z, tree
    return pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64), tree


def _tree_of(x: np.ndarray, y: np.ndarray) -> cKDTree:
    """The k-d tree :func:`candidate_pairs` builds on ``x``, ``y``; when they are this tick's positions
    (:class:`TickMemo`), the one tree of them every list queries this tick (sensing's, the contact guard's
    and the near-miss monitor's lists take theirs at the same tick on the first tick and often after): the
    same data and build, so the same tree and the same pairs, built once (~1.5 ms at 10,000 cars)."""
    m = tick_memo
    shared = x is m.x and y is m.y
    if shared and m.tree is not None:
        return m.tree
    tree = cKDTree(np.column_stack((x, y)), balanced_tree=False, compact_nodes=False)
    if shared:
        m.tree = tree
    return tree


def deviation2(ddx: np.ndarray, ddy: np.ndarray) -> np.ndarray:
    """Squared displacements less the common mean motion (translation-free)."""
    n = ddx.shape[0]
    cx = ddx.sum() / n if n else 0.0
    cy = ddy.sum() / n if n else 0.0
    ex = ddx - cx
    ey = ddy - cy
    ex *= ex  # (in place: the values of ex * ex + ey * ey)
    ey *= ey
    ex += ey
    return ex


class TickMemo:
    """One tick's displacement tests and k-d tree shared (sensing's reuse test, the contact guard's and the
    near-miss monitor's Verlet lists: each compares the cars with its own reference snapshot, and in a platoon
    two of them took theirs at the same tick; each list queried afresh queries the one tree of the tick's
    positions, :func:`_tree_of`).

    Only for the positions registered with :meth:`begin` (the run's snapshot of this tick, which nothing
    writes: :meth:`sandbox.run.tick.Pipeline.snapshot`): a reference copy of them is made once and shared
    (:func:`reference_copy`, read-only), and the displacement from one reference is computed once
    (:func:`displacement`). Any other array, or the same ones after the next :meth:`begin`, is computed
    afresh, exactly as without the memo: the values are the very same floating-point operations."""

    __slots__ = ("x", "y", "copies", "moved", "tree")

    def __init__(self) -> None:
        self.x = self.y = None
        self.copies: dict[int, tuple] = {}
        self.moved: dict[int, tuple] = {}
        self.tree: cKDTree | None = None

    def begin(self, x: np.ndarray | None, y: np.ndarray | None) -> None:
        """This tick's positions (None: none registered); everything shared for the last tick is forgotten."""
        self.x, self.y = x, y
        self.copies, self.moved = {}, {}
        self.tree = None


#: The memo of the tick being run (:class:`TickMemo`).
tick_memo = TickMemo()


def reference_copy(a: np.ndarray) -> np.ndarray:
    """``a.copy()``, read-only; the same copy for every caller this tick when ``a`` is this tick's x or y."""
    m = tick_memo
    if a is not m.x and a is not m.y:
        return a.copy()
    hit = m.copies.get(id(a))
    if hit is not None and hit[0] is a:
        return hit[1]
    c = a.copy()
    c.flags.writeable = False
    m.copies[id(a)] = (a, c)
    return c


def displacement(x: np.ndarray, y: np.ndarray, x0: np.ndarray, y0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(x - x0, deviation2(x - x0, y - y0))``: the displacement in x and the squared displacements net of
    the common motion; computed once a tick per reference when ``x``, ``y`` are this tick's (callers read
    the arrays, never write them)."""
    m = tick_memo
    mine = x is m.x and y is m.y and x is not None
    if mine:
        hit = m.moved.get(id(x0))
        if hit is not None and hit[0] is x0 and hit[1] is y0:
            return hit[2], hit[3]
    ddx = x - x0
    d2 = deviation2(ddx, y - y0)
    if mine:
        m.moved[id(x0)] = (x0, y0, ddx, d2)
    return ddx, d2


class FleetChange(NamedTuple):
    """How one tick's car rows relate to the previous tick's (rows are ascending car ids)."""

    old_rows: np.ndarray
    """Previous rows of the cars still on the road."""
    new_rows: np.ndarray
    """Their rows now (same order)."""
    entered: int
    """Cars now on the road that were not before."""
    left: int
    """Cars on the road before that are not now."""
    n_new: int
    """Cars now."""

    def remap(self, values: np.ndarray, fill) -> np.ndarray:
        """Per-car ``values`` of the previous rows moved to the current rows; entered cars get ``fill``."""
        out = np.full(self.n_new, fill, dtype=values.dtype)
        out[self.new_rows] = values[self.old_rows]
        return out


def fleet_change(old_ids: np.ndarray, new_ids: np.ndarray) -> FleetChange:
    """Match two ticks' ascending, unique car ids (O(n))."""
    _, old_rows, new_rows = np.intersect1d(old_ids, new_ids, assume_unique=True, return_indices=True)
    return FleetChange(old_rows.astype(np.int64), new_rows.astype(np.int64), int(new_ids.shape[0] - new_rows.shape[0]),
                       int(old_ids.shape[0] - old_rows.shape[0]), int(new_ids.shape[0]))


class VerletPairs:
    """The pairs closer than ``radius``, re-queried only when the list may have gone stale.

    ``skin_m`` None: a skin of ``max(0.5, 0.1 radius)``.
    """

    __slots__ = ("skin_m", "a", "b", "x0", "y0", "radius", "queries", "ids", "renumbered", "_tree", "_tree_rows",
                 "_extra", "_pending", "extended")

    def __init__(self, skin_m: float | None = None) -> None:
        self.skin_m = skin_m
        self.a = self.b = self.x0 = self.y0 = None
        self.radius = -1.0
        self.queries = 0
        """How many k-d tree queries were made (for benchmarks)."""
        self.ids: np.ndarray | None = None
        """Car ids of the rows the list is numbered in (only when :meth:`follow` is used)."""
        self.renumbered = 0
        """How many fleet changes kept the list (renumbered, no query; entries then extend it)."""
        self.extended = 0
        """How many entry changes extended the list with the entered cars' pairs (no full query)."""
        self._tree: cKDTree | None = None
        """The last query's k-d tree over the reference positions ``(x0, y0)`` of its rows."""
        self._tree_rows = self._extra = self._pending = None

    def invalidate(self) -> None:
        """Forget the list: the next :meth:`pairs` queries afresh."""
        self.a = None
        self._tree = self._pending = None

    def follow(self, ids: np.ndarray, change: FleetChange | None = None) -> FleetChange | None:
        """This tick's rows are cars ``ids`` (ascending): renumber or drop the list when they changed.

        Returns the change (None when the rows are the same cars). The first call only records."""
        ids = np.asarray(ids)
        prev = self.ids
        self.ids = ids.copy()
        if prev is None or (prev.shape == ids.shape and np.array_equal(prev, ids)):
            return None
        ch = change if change is not None else fleet_change(prev, ids)
        if self.a is None:
            return ch
        if self._pending is not None or self._tree is None:  # (two changes without a look in between)
            self.invalidate()
            return ch
        new_of_old = np.full(prev.shape[0], -1, dtype=np.int64)
        new_of_old[ch.old_rows] = ch.new_rows
        a, b = new_of_old[self.a], new_of_old[self.b]
        keep = (a >= 0) & (b >= 0)
        self.a, self.b = a[keep], b[keep]
        x0, y0 = np.full(ch.n_new, np.nan), np.full(ch.n_new, np.nan)
        x0[ch.new_rows], y0[ch.new_rows] = self.x0[ch.old_rows], self.y0[ch.old_rows]
        self.x0, self.y0 = x0, y0
        tr = self._tree_rows
        # (an empty road before the change: no row to map, every tree row is gone)
        self._tree_rows = (np.where(tr >= 0, new_of_old[np.maximum(tr, 0)], -1) if new_of_old.size
                           else np.full_like(tr, -1))
        ex = new_of_old[self._extra]
        self._extra = ex[ex >= 0]
        if ch.entered:
            # Entered cars: their pairs are added at the next look (their positions are not known here).
            fresh = np.ones(ch.n_new, dtype=bool)
            fresh[ch.new_rows] = False
            self._pending = np.flatnonzero(fresh)
        self.renumbered += 1
        return ch

    def _extend(self, x: np.ndarray, y: np.ndarray) -> None:
        """The entered cars' pairs, so the list stays valid without a query (exact, as the module's argument).

        Each entered car gets the reference position ``x - c`` (``c`` the cars' common displacement since
        the query, which its own displacement then equals, so ``c`` is unchanged); its pairs are the cars
        whose reference positions are within ``radius + skin`` of its own: the query's tree (the cars on the
        road at the query), the cars entered since (few) and each other. Then every pair now within
        ``radius`` is in the list while no car has moved more than ``skin / 2`` from its reference net of
        ``c``, exactly as for the cars of the query. O(entries log n + their pairs)."""
        p = self._pending
        self._pending = None
        old = np.ones(x.shape[0], dtype=bool)
        old[p] = False
        m = int(old.sum())
        cx = float((x[old] - self.x0[old]).sum() / m) if m else 0.0
        cy = float((y[old] - self.y0[old]).sum() / m) if m else 0.0
        self.x0[p], self.y0[p] = x[p] - cx, y[p] - cy
        r = self.radius + self.skin(self.radius)
        ref = np.column_stack((self.x0[p], self.y0[p]))
        hits = self._tree.query_ball_point(ref, r, return_sorted=False)
        cnt = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
        pa = [np.repeat(p, cnt)]
        pb = [self._tree_rows[np.fromiter((j for h in hits for j in h), dtype=np.int64, count=int(cnt.sum()))]
              if cnt.sum() else np.zeros(0, dtype=np.int64)]
        others = np.concatenate((self._extra, p))  # entered since the query (and each other): by hand
        if others.size:
            dx = self.x0[p][:, None] - self.x0[others][None, :]
            dy = self.y0[p][:, None] - self.y0[others][None, :]
            i, j = np.nonzero(dx * dx + dy * dy <= r * r)
            pa.append(p[i])
            pb.append(others[j])
        a, b = np.concatenate(pa), np.concatenate(pb)
        ok = (b >= 0) & (a != b)
        a, b = a[ok], b[ok]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = np.unique(lo * x.shape[0] + hi)  # (a pair of two entered cars is found from both sides)
        self.a = np.concatenate((self.a, key // x.shape[0]))
        self.b = np.concatenate((self.b, key % x.shape[0]))
        self._extra = np.concatenate((self._extra, p))
        self.extended += 1

    def skin(self, radius: float) -> float:
        return self.skin_m if self.skin_m is not None else max(0.5, 0.1 * radius)

    def moved2(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Each car's squared displacement since the last query, net of the common motion."""
        return displacement(x, y, self.x0, self.y0)[1]

    def settle(self, x: np.ndarray, y: np.ndarray) -> None:
        """Add the pairs of the cars that entered since the last look (:meth:`_extend`), now that their positions
        ``x``, ``y`` are known; :meth:`valid` does this itself (for callers that test the list their own way)."""
        if self._pending is not None and self.a is not None and self.x0.shape == x.shape:
            self._extend(x, y)

    def valid(self, x: np.ndarray, y: np.ndarray, radius: float) -> bool:
        """The list still holds every pair closer than ``radius``."""
        if self._pending is not None and self.a is not None and self.radius == radius and self.x0.shape == x.shape:
            self._extend(x, y)
        if self.a is None or self.radius != radius or self.x0.shape != x.shape or self._pending is not None:
            return False
        moved2 = self.moved2(x, y)  # (its max without np.max's wrapper; none moved: valid, as initial=0 gave)
        return not moved2.size or float(moved2.max()) <= (0.5 * self.skin(radius)) ** 2

    def query(self, x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """A fresh list (pairs within ``radius + skin``)."""
        self.a, self.b, self._tree = _pairs_and_tree(x, y, radius + self.skin(radius))
        self._tree_rows = np.arange(x.shape[0], dtype=np.int64)
        self._extra = np.zeros(0, dtype=np.int64)
        self._pending = None
        self.x0, self.y0 = reference_copy(x), reference_copy(y)  # (read-only: follow() replaces them)
        self.radius = radius
        self.queries += 1
        return self.a, self.b

    def pairs(self, x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Every pair closer than ``radius`` is among these (a superset, a < b)."""
        if self.valid(x, y, radius):
            return self.a, self.b
        return self.query(x, y, radius)
