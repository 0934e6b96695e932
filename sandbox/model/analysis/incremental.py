"""Every switch of a run analysed at a cost proportional to the change (the live monitor's analysis).

Pure numpy/scipy. :class:`IncrementalAnalysis` keeps, per axis and per car, what the full
analysis (:func:`sandbox.model.analysis.analyse_pair`, the reference) derives from a graph:
the in-weights, whether the car's in-edges disqualify the *normal case* (a source the axis
does not allow, or an edge reaching beyond one level, A5), and a topological rank of the
car-to-car edges. On a switch only the targets whose in-edges changed are updated (found from
the per-target hash sums :attr:`sandbox.model.graphs.Graph.tsum` that every graph carries from
its construction, as :func:`sandbox.model.switches.edge_diff` does), and everything else follows
without a matrix:

* **the normal case** of the cone rule: every in-weight is W, the sources are the leader and
  cars of the level directly above (Y) or boundary nodes and cars of the own level or the one
  above (X), and the car graph is acyclic. Then ``L~`` is triangular in the rank order with W on
  its diagonal, so every eigenvalue is ``mu = W`` (no eigen-solve), the spanning tree holds (a
  car's in-edges, followed backwards in an acyclic graph, end at the leader or a boundary node),
  and so do A5 and the obstacle Corollary (no obstacle sources);
* **the equilibrium in closed form**: Y (Theorem 3.1) a car of level l sits ``l g_y / W``
  behind the leader (uniform g_y; on the one-level graph each level's in-edges come from the
  level above, which sits ``(l-1) g_y / W`` behind, by induction); X (Theorem 4.1) ``x = x_left
  + g_x x_f`` (the left boundary node of the car's level), verified by one Laplacian product
  ``L~ x = g_x C + S x_src`` (residual as :func:`sandbox.model.analysis.solve_reduced` checks
  it) and solved by ``solve_reduced`` when it does not hold (held C, curved walls, per-car g_x);
* **the switching certificate** (:class:`CertificateTracker`): Theorem 5.1's common Lyapunov
  function ``P = blockdiag(eps^rank P0)`` exists for a set of graphs whose union is acyclic
  and in which every car keeps its in-weight (:func:`sandbox.model.analysis.common_lyapunov`);
  a new graph extends it when its new edges respect the running union's topological rank and
  its changed targets keep their in-weights; eps comes from a Gershgorin bound that holds for
  every graph covered (see :class:`CertificateTracker`; its row sums follow the switches in batches, the
  very sums and maximum of one switch at a time, :meth:`CertificateTracker._flush`).

:meth:`IncrementalAnalysis.analyse` with ``lazy_eq`` (the live monitor) leaves a switch's equilibrium to be
solved when it is first read (a recorded frame, an impulse, the summary): most switches' never is.

Graphs outside the normal case (fixed graphs, cycles, unequal weights, obstacles) fall back to
the full analysis per axis (:func:`sandbox.model.analysis.analyse_axis`) and to
``solve_reduced``; the per-car state is still updated, so the next normal switch is fast again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sandbox.model import kernels
from sandbox.model.analysis.assumptions import Check, car_depths, fmt_list
from sandbox.model.analysis.axis import AxisAnalysis, PairAnalysis, analyse_axis, discrete_check
from sandbox.model.analysis.equilibrium import Equilibrium, level_gaps, solve_reduced, y_offsets
from sandbox.model.analysis.spectrum import gamma_roots, reduced_laplacian, ren_atkins
from sandbox.model.analysis.switching import Certificate, _local_P0
from sandbox.model.graphs import Graph, NodeLayout, edge_fingerprint, laplacian_apply, levels_from_edges

__all__ = ["EPS_GRID", "AxisTracker", "CertificateTracker", "IncrementalAnalysis", "graph_key"]

#: The eps values tried for the certificate, as :func:`sandbox.model.analysis.common_lyapunov` tries them.
EPS_GRID = (0.5, 0.1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10, 1e-12)
_W_TOL = 1e-9
_WHOLE_ROWS = 4096
"""Cars up to which the certificate's coupling delta adds its sums into every row (n-length passes cost
less than finding the touched rows there); above it, only the touched rows."""
_FAR = -(1 << 40)
"""A level no node has: an edge from a node with this table entry never counts as one level (AxisTracker)."""
_SPACING = 1 << 20
"""Gap between consecutive ranks after a recount of the union's order."""
_QUEUE_SWITCHES, _QUEUE_EDGES = 256, 1 << 16
"""The certificate's queued coupling deltas are applied after this many switches or edges (or when read)."""
_FLUSH_CELLS = 1 << 21
"""Largest matrices (touched rows x parts per row) one application of the queue builds (more: it halves the queue)."""
_FLUSH_GROUPS = np.array([4, 32, 256])
"""Bounds of the groups of rows by the parts that touched them (one matrix each) when the queue is applied."""


def graph_key(g: Graph, size: int) -> tuple:
    """The identity of a graph's edge set: its fingerprint (count, sum, xor of mixed edge keys).

    Weights are not part of it: the cone rule's weights follow from the edges (W split over a
    car's in-neighbours), and a weight-only change is not a switch."""
    return g.fp if g.fp is not None else edge_fingerprint(g.src, g.tgt, size)


class _Label:
    """The certificate's name of one axis's graph, ``"<label> Y graph"``, made only when it is asked for."""

    __slots__ = ("label", "axis")

    def __init__(self, label, axis: str):
        self.label, self.axis = label, axis

    def __call__(self) -> str:
        label = self.label() if callable(self.label) else self.label
        return f"{label} {self.axis.upper()} graph".strip()


def _same_float(a: float, b: float) -> bool:
    """``a`` and ``b`` are the same float to the bit (the sign of zero too; NaN never)."""
    return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))


def _per_car(g, n: int) -> np.ndarray:
    """``np.broadcast_to(np.asarray(g, dtype=float), (n,))``: the array itself when it already is one value per car."""
    if isinstance(g, np.ndarray) and g.dtype == np.float64 and g.shape == (n,):
        return g
    return np.broadcast_to(np.asarray(g, dtype=float), (n,))


def _kept(a):
    """``a`` as it is now: an array copied (the run refills some in place), a number as it is (immutable); an array
    over an immutable bytes object (a read-only snapshot, :func:`np.frombuffer`) as it is."""
    if isinstance(a, np.ndarray):
        return a if type(a.base) is bytes and not a.flags.writeable else a.copy()
    return a if isinstance(a, (int, float)) else np.array(a)


def _sorted_insert(u: np.ndarray, add: np.ndarray) -> np.ndarray:
    """``np.insert(u, np.searchsorted(u, add), add)`` for sorted ``u`` and sorted ``add`` (numpy's insert
    costs ~10 us in its argument handling): the merged sorted keys."""
    k = add.shape[0]
    out = np.empty(u.shape[0] + k, dtype=u.dtype)
    at = u.searchsorted(add) + np.arange(k)
    keep = np.ones(out.shape[0], dtype=bool)
    keep[at] = False
    out[at] = add
    out[keep] = u
    return out


_FEW = 32
"""Up to this many edges or keys, :meth:`CertificateTracker.add` tests and sorts them as Python numbers (a ``tolist``
and ``max``, ``sorted(set(...))``: ~1 us less than the array calls; above it, those calls as they were)."""

_FEW_INSERTS = (4, 1500, 32)
""":func:`_sorted_insert_few` copies the runs between the new keys (slices, ~0.6 us each) for up to
``max(4, min(32, len(u) // 1500))`` keys, else masks (measured: about even at 8 keys into 2,600, at 16 into 25,000 wins
by half)."""


def _sorted_insert_few(u: np.ndarray, add: np.ndarray) -> np.ndarray:
    """:func:`_sorted_insert` (the very merged keys): for a few keys, the runs of ``u`` between their places copied
    as slices (one memcpy each) rather than through a mask over the whole merged array."""
    k = add.shape[0]
    few, per, most = _FEW_INSERTS
    if k > max(few, min(most, u.shape[0] // per)):
        return _sorted_insert(u, add)
    out = np.empty(u.shape[0] + k, dtype=u.dtype)
    lo = 0
    for i, (at, key) in enumerate(zip(u.searchsorted(add).tolist(), add.tolist())):
        out[lo + i:at + i] = u[lo:at]
        out[at + i] = key
        lo = at
    out[lo + k:] = u[lo:]
    return out


def _unique_ints(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` of a few integers by one sort (numpy's unique costs ~5 us of argument handling)."""
    a = np.sort(a)
    if a.shape[0] > 1:
        keep = np.empty(a.shape[0], dtype=bool)
        keep[0] = True
        np.not_equal(a[1:], a[:-1], out=keep[1:])
        a = a[keep]
    return a


def _same_values(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal(a, b)``: integer arrays of one dtype by their bytes (one memcmp), others by ``==``."""
    if a.shape != b.shape:
        return False
    if a.dtype == b.dtype and a.dtype.kind in "iub":
        return a.tobytes() == b.tobytes()
    return bool((a == b).all())


def _changed_targets(before: Graph | None, after: Graph, size: int) -> np.ndarray | None:
    """Boolean mask of the nodes whose in-edges differ, or None when it cannot be told cheaply."""
    if before is None or before.tsum is None or after.tsum is None:
        return None
    if before.tsum.shape[0] != size or after.tsum.shape[0] != size:
        return None
    return before.tsum != after.tsum


def confirmed_levels(cand: np.ndarray, s: np.ndarray, t: np.ndarray, n: int) -> np.ndarray | None:
    """A copy of ``cand`` when it is ``levels_from_edges(s, t, [], n)`` (car edges ``s -> t``), else None.

    The first graph's recount counts the longest-chain levels of its car edges; for the Y graph the
    sensing stage counted the very same levels in the same tick (the raw Y edges' levels, and the Y graph
    keeps only the edges from the level directly above, which include every car's longest-chain edge).
    Rather than rely on that, this proves it in O(edges): with (i) every ``cand >= 1``, (ii)
    ``cand[t] == cand[s] + 1`` on every edge and (iii) ``cand == 1`` at every car without an in-edge,
    ``cand`` rises along every edge, so the graph is acyclic and Kahn's algorithm releases every car;
    its level is 1 at a car without in-edges and ``1 + max`` of its in-neighbours' otherwise. By
    induction in topological order ``cand`` equals it: (iii) at the sources, and at any other car every
    in-neighbour has ``cand = cand_t - 1`` (ii), so ``1 + max = cand_t``. Any of (i)-(iii) failing: None
    (count in full)."""
    cand = np.asarray(cand)
    if n == 0 or cand.shape != (n,) or cand.dtype != np.int64 or s.shape != t.shape:
        return None
    if int(cand.min()) < 1:
        return None
    if s.size and not np.array_equal(cand.take(t), cand.take(s) + 1):
        return None
    has_in = np.zeros(n, dtype=bool)
    has_in[t] = True
    if (cand[~has_in] != 1).any():
        return None
    return cand.copy()


class AxisTracker:
    """One axis's per-car state over the graphs a run goes through (see the module docstring)."""

    def __init__(self, axis: str, layout: NodeLayout, W: float):
        n = layout.n_cars
        self.axis, self.layout, self.n, self.W = axis, layout, n, W
        self.size = layout.size  # (a NamedTuple's property: computed at every read)
        self.g: Graph | None = None
        self.prev_g: Graph | None = None
        """The graph before :attr:`g` (what :attr:`changed` is relative to)."""
        self.levels: np.ndarray | None = None
        self.wi = np.zeros(n)
        self.wi.flags.writeable = False
        self.off = np.zeros(n, dtype=bool)
        """In-weight differs from W."""
        self.bad = np.zeros(n, dtype=bool)
        """An in-edge disqualifies the normal case (source not allowed, or beyond one level)."""
        self.rank = np.ones(n, dtype=np.int64)
        """A topological rank of the car edges (rank[src] < rank[tgt] on every one), when acyclic."""
        self.acyclic = True
        self._rank_valid = False
        self._sig = np.zeros(n)
        self._node_w = 1.0 + (np.arange(layout.size) % 997) / 997.0
        """Per source node, the factor of its edges in the weighted signature (as ``1 + (src % 997) / 997``)."""
        self.n_off = self.n_bad = 0
        self.changed: np.ndarray | None = None
        """Targets whose in-edges changed at the last update (None: every target was recomputed)."""
        self.T: np.ndarray | None = None
        """The changed targets' indices (with :attr:`changed`)."""
        self.at: np.ndarray | None = None
        """Positions in :attr:`g` of the changed targets' in-edges (with :attr:`changed`)."""
        self.edges: tuple | None = None
        """``(src, tgt, w)`` of :attr:`g` at :attr:`at`, when there are changed targets (None otherwise)."""
        self.updates = self.full_updates = 0
        self._table: tuple[np.ndarray, np.ndarray] | None = None
        """(levels, per-node level table) of :meth:`_violations`, kept while the levels array is the same object."""
        self._none = np.zeros(layout.size, dtype=bool)
        self._none.flags.writeable = False
        self._no_edges = np.zeros(0, dtype=np.int64)
        self._no_edges.flags.writeable = False

    @property
    def normal(self) -> bool:
        return self.n > 0 and self.n_off == 0 and self.n_bad == 0 and self.acyclic

    def _level_table(self, levels: np.ndarray) -> np.ndarray:
        """Per node, the level an in-edge from it counts from (:meth:`_violations`): a far-off value where
        no edge from that node is allowed. Y: a car of level > 0 its level, the leader 0; X: a car its
        level, a boundary node its level's."""
        c = self._table
        if c is not None and c[0] is levels:
            return c[1]
        lay, n = self.layout, self.n
        tab = np.full(lay.size, _FAR, dtype=np.int64)
        if self.axis == "y":
            tab[:n] = np.where(levels > 0, levels, _FAR)
            tab[lay.leader] = 0
        else:
            tab[:n] = levels
            tab[lay.lefts] = np.arange(1, n + 1)
            tab[lay.rights] = np.arange(1, n + 1)
        self._table = (levels, tab)
        return tab

    def _violations(self, s: np.ndarray, t: np.ndarray, levels: np.ndarray) -> np.ndarray:
        """The edges s -> t that disqualify the normal case: Y a source other than a car of the level directly
        above (level > 0) or the leader for level 1; X a source other than a car or boundary node of the
        target's level or the one above. One lookup per edge end (the level table) and one compare: the
        level difference ``lt - table[s]`` must be 1 (Y) or 0 or 1 (X, as an unsigned compare)."""
        d = levels[t] - self._level_table(levels)[s]
        if self.axis == "y":
            return d != 1
        return d.view(np.uint64) > 1

    def update(self, g: Graph, levels: np.ndarray) -> None:
        """Take the next graph: recompute only the targets whose in-edges changed (all when the
        levels changed, or when the graph carries no per-target sums).

        A target has changed when its edge set's hash sum differs (:attr:`Graph.tsum`) or when
        the weights on its in-edges do. Under the equal split (:attr:`Graph.equal_split`, both
        graphs) a target's weights follow from its edge set, so the hash sums say it all and only
        the changed targets' in-edges are summed; otherwise a per-target weighted signature (one
        ``bincount`` over every edge) finds the weight-only changes and the in-weights are summed whole.
        Per target, the sums run over the same edges in the same order either way (bit-identical)."""
        if kernels.axis_update is not None and self._update_compiled(g, levels):
            return
        n, size = self.n, self.layout.size
        self.updates += 1
        changed = _changed_targets(self.g, g, size)
        if (changed is not None and self.levels is not None and levels is not self.levels
                and not np.array_equal(levels, self.levels)):
            changed = None  # A5 depends on the levels of every edge's ends
        equal = changed is not None and g.equal_split and self.g.equal_split
        if changed is None or not equal:
            self.wi = np.bincount(g.tgt, weights=g.w, minlength=n)[:n]
            self.wi.flags.writeable = False  # (never written: a change makes a new array; the analyses share it)
            sig = np.bincount(g.tgt, weights=g.w * self._node_w[g.src], minlength=n)[:n]
            if changed is not None:
                if self._sig is None:
                    changed = None  # no signature of the last graph (it came under the equal split)
                else:
                    changed = changed.copy()
                    changed[:n] |= sig != self._sig
            self._sig = sig
        else:
            self._sig = None
        self.prev_g = self.g
        self.g, self.levels = g, levels
        if changed is None:
            self.full_updates += 1
            self.changed = self.T = self.at = self.edges = None
            self.off = np.abs(self.wi - self.W) > _W_TOL * max(self.W, 1.0)
            self.n_off = int(np.count_nonzero(self.off))
            viol = self._violations(g.src, g.tgt, levels)
            self.bad = np.bincount(g.tgt[viol], minlength=n)[:n] > 0
            self.n_bad = int(self.bad.sum())
            return
        ct = changed[:n]
        self.changed = changed
        self.T = T = ct.nonzero()[0]
        self.at = None
        self.edges = None
        if T.size == 0:
            self.at = self._no_edges
            if not equal:
                self.off = np.abs(self.wi - self.W) > _W_TOL * max(self.W, 1.0)
                self.n_off = int(np.count_nonzero(self.off))
            return
        self.at = at = changed.take(g.tgt).nonzero()[0]  # (take: changed[g.tgt], ~20 % less on thousands of edges)
        s, t = g.src[at], g.tgt[at]
        self.edges = (s, t, g.w[at])
        if equal:
            wi_T = np.bincount(t, weights=self.edges[2], minlength=n)[T]
            # (the same in-weights: the same array, and off as it is; count_nonzero(!=) is not (==).all(), ~0.6 us less)
            if np.count_nonzero(wi_T != self.wi[T]):
                self.wi = self.wi.copy()  # earlier analyses may hold the last array
                self.wi[T] = wi_T
                self.wi.flags.writeable = False  # the analyses share it (IncrementalAnalysis._normal_axis)
                off_T = np.abs(wi_T - self.W) > _W_TOL * max(self.W, 1.0)
                if self.n_off or off_T.any():  # (none off before nor now: nothing to count)
                    self.n_off += int(np.count_nonzero(off_T)) - int(np.count_nonzero(self.off[T]))
                    self.off[T] = off_T
        else:
            self.off = np.abs(self.wi - self.W) > _W_TOL * max(self.W, 1.0)
            self.n_off = int(np.count_nonzero(self.off))
        viol = self._violations(s, t, levels)
        if self.n_bad or np.count_nonzero(viol):  # (no target bad before nor now: nothing to count; viol.any())
            bad_new = np.zeros(n, dtype=bool)
            bad_new[t[viol]] = True
            self.n_bad += int(bad_new[T].sum()) - int(self.bad[T].sum())
            self.bad[T] = bad_new[T]

    def _update_compiled(self, g: Graph, levels: np.ndarray) -> bool:
        """:meth:`update`'s common path by the compiled kernel (:data:`sandbox.model.kernels.axis_update`): the
        targets' hash sums known, the levels those of the last graph, both graphs under the equal split. It leaves
        the very state the numpy code leaves (its rare sub-cases, an in-weight that moved and violations to count,
        by the numpy code's own lines on the kernel's outputs); False, with nothing written, where the switch is
        of another kind or the kernel declines (then the numpy code runs)."""
        h = self.g
        if h is None or not (g.equal_split and h.equal_split) or type(levels) is not np.ndarray:
            return False
        if levels is not self.levels and self.levels is not None and not np.array_equal(levels, self.levels):
            return False  # (the levels changed: every target is recomputed)
        old = self._table
        if old is not None and old[0] is levels:
            tab = old[1]
        elif levels.dtype == np.int64 and levels.shape == (self.n,):
            tab = self._level_table(levels)
        else:
            return False
        # (the kernel checks the rest: both hash sums float64 of the layout's size, every kind, length and index)
        changed = np.empty(self.size, bool)
        r = kernels.axis_update(h.tsum, g.tsum, changed, g.src, g.tgt, g.w, levels, tab, self.wi, self.axis == "y",
                                np.empty, np.intp, g.src.dtype, g.tgt.dtype, g.w.dtype)
        if r is None:
            self._table = old
            return False
        T, at, s, t, w, flags = r
        n = self.n
        self.updates += 1
        self._sig = None
        self.prev_g = h
        self.g, self.levels = g, levels
        self.changed, self.T = changed, T
        if at is None:  # (no target changed)
            self.at, self.edges = self._no_edges, None
            self._table = old  # (the numpy code reads no level table then)
            return True
        self.at, self.edges = at, (s, t, w)
        if flags & 1:  # an in-weight moved: update's lines
            wi_T = np.bincount(t, weights=w, minlength=n)[T]
            self.wi = self.wi.copy()
            self.wi[T] = wi_T
            self.wi.flags.writeable = False
            off_T = np.abs(wi_T - self.W) > _W_TOL * max(self.W, 1.0)
            if self.n_off or off_T.any():
                self.n_off += int(np.count_nonzero(off_T)) - int(np.count_nonzero(self.off[T]))
                self.off[T] = off_T
        if self.n_bad or flags & 2:  # a target bad before or now: update's lines
            viol = self._violations(s, t, levels)
            bad_new = np.zeros(n, dtype=bool)
            bad_new[t[viol]] = True
            self.n_bad += int(bad_new[T].sum()) - int(self.bad[T].sum())
            self.bad[T] = bad_new[T]
        return True

    def same(self, g: Graph, levels: np.ndarray) -> bool:
        """``g`` has the last graph's edges in the same order with the same weights, on the same levels."""
        h = self.g
        if h is None or self.levels is None:
            return False
        if h is not g and (h.fp is None or h.fp != g.fp or h.equal_split != g.equal_split
                           or not (_same_values(h.tgt, g.tgt) and _same_values(h.src, g.src)
                                   and _same_values(h.w, g.w))):
            return False
        return levels is self.levels or np.array_equal(levels, self.levels)

    def keep(self, g: Graph) -> None:
        """Take ``g``, the last graph again (:meth:`same`): no target changed."""
        self.updates += 1
        self.prev_g, self.g = self.g, g
        self.changed = self._none  # (read-only: no one writes the masks, update copies before it changes one)
        self.T = self.at = self._no_edges
        self.edges = None

    def check_acyclic(self, known: bool) -> None:
        """Settle :attr:`acyclic` after :meth:`update`: ``known`` says that the graph lies in an acyclic
        union (the certificate's); otherwise the changed in-edges are checked against this axis's own
        rank, recomputed (Kahn) when one goes against it."""
        if known:
            self.acyclic = True
            self._rank_valid = False
            return
        g, n = self.g, self.n
        if self.changed is None or not self._rank_valid:
            self._rerank(g)
            return
        m = self.changed[g.tgt] & (g.src < n)
        if not self.acyclic or np.any(self.rank[g.src[m]] >= self.rank[g.tgt[m]]):
            self._rerank(g)

    def _rerank(self, g: Graph) -> None:
        n = self.n
        car = g.src < n
        rank = levels_from_edges(g.src[car], g.tgt[car], np.zeros(0, dtype=np.int64), n)
        self.acyclic = bool(n == 0 or rank.min() > 0)
        self._rank_valid = self.acyclic
        if self.acyclic:
            self.rank = rank


class CertificateTracker:
    """A common Lyapunov function over every graph added so far, extended graph by graph.

    ``P = blockdiag_i(eps^rank_i P0_i)`` as in :func:`sandbox.model.analysis.common_lyapunov`,
    with ``P0_i`` from car i's in-weight (the same in every graph) and ``rank`` a topological
    order of the union of the graphs' car-to-car edges (``rank_t - rank_s >= 1`` on each). With
    P0 solving each car's 2x2 Lyapunov equation exactly, the scaled ``Gamma^T P + P Gamma`` of a
    graph is ``-I + E``, E holding the edge couplings scaled by ``eps^((rank_t - rank_s)/2) <=
    sqrt(eps)``; Gershgorin gives ``lambda_max <= -1 + sqrt(eps) R(g)`` with R(g) the largest
    row sum of the unscaled |couplings|. So the certificate holds for every graph covered once
    ``sqrt(eps) max_g R(g) < 1``: the tracker keeps the largest R (updated per changed target),
    the union's edges and its rank, and names the first graph it cannot cover (a changed
    in-weight, a car without in-neighbour, or a cycle in the union).
    """

    def __init__(self, n_cars: int, k: float, b: float, eps_grid=EPS_GRID):
        self.n, self.k, self.b, self.eps_grid = n_cars, k, b, tuple(eps_grid)
        self.Wc: np.ndarray | None = None
        self.P0: np.ndarray | None = None
        self.union = np.zeros(0, dtype=np.int64)
        """Sorted keys ``src * n + tgt`` of the union's car-to-car edges."""
        self._ends = np.full(1, n_cars * n_cars, dtype=np.int64)
        """:attr:`union` with one key above every edge's appended (a search never runs off its end)."""
        self._pk: np.ndarray | None = None
        """``|P0[:, 0, 1]| k``, ``|P0[:, 0, 1]| b``, ``|P0[:, 1, 1]| k``, ``|P0[:, 1, 1]| b`` per car (P0 is fixed)."""
        self._slot = np.zeros(n_cars, dtype=np.intp)
        """Scratch of :meth:`_couplings_delta` (what it holds between calls does not matter)."""
        self.rank = np.full(n_cars, _SPACING, dtype=np.int64)
        self._R = 0.0
        self._rq_v = np.zeros(n_cars)
        self._rp_v = np.zeros(n_cars)
        self._queue: list[tuple] = []
        """The coupling deltas not yet applied to the row sums (:meth:`_flush`), in switch order: each switch's
        ``(old edges, new edges)`` counts, the edges themselves in :attr:`_buf`."""
        self._buf: tuple | None = None
        """(src, tgt, w) buffers of the queued edges, part after part (:meth:`_defer`); :attr:`_filled` of them used."""
        self._filled = 0
        self._queued = 0
        """Edges in :attr:`_queue`."""
        self._wi_ok: np.ndarray | None = None
        """A read-only in-weight array every car of which is within the tolerance of :attr:`Wc` (checked whole)."""
        self._tol: np.ndarray | None = None
        self._lazy = False
        self._against = (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64))
        """:meth:`_switch`'s scratch for the new edges against the ranks (grown as a switch needs)."""
        self.levels: np.ndarray | None = None
        """:func:`levels_from_edges` of the union's car edges at the last recount."""
        self.first_levels: tuple | None = None
        """(the first graph, the levels of its car edges: the first recount's) when the first graph had car edges."""
        self.level_hint: np.ndarray | None = None
        """Candidate levels for the next recount (:func:`confirmed_levels`: used only when it proves them;
        then cleared)."""
        self._g: Graph | None = None
        self.graphs = 0
        """Distinct graphs covered."""
        self.failed: str | None = None
        """Why the first graph not covered is not (None: every graph added is covered)."""
        self.first_uncovered: str | None = None

    # The row sums and their running maximum are read through these: the deltas queued since the last read
    # are applied first (:meth:`_flush`).
    @property
    def R_max(self) -> float:
        """The largest coupling row sum over every graph covered (R of the class docstring)."""
        if self._queue:
            self._flush()
        return self._R

    @R_max.setter
    def R_max(self, value: float) -> None:
        if self._queue:
            self._flush()
        self._R = value

    @property
    def _rq(self) -> np.ndarray:
        if self._queue:
            self._flush()
        return self._rq_v

    @_rq.setter
    def _rq(self, value: np.ndarray) -> None:
        if self._queue:
            self._flush()
        self._rq_v = value

    @property
    def _rp(self) -> np.ndarray:
        if self._queue:
            self._flush()
        return self._rp_v

    @_rp.setter
    def _rp(self, value: np.ndarray) -> None:
        if self._queue:
            self._flush()
        self._rp_v = value

    def _defer(self, old: tuple, new: tuple) -> None:
        """Queue one switch's coupling delta (applied by :meth:`_flush`, in order, before anyone reads the sums): its
        edges (old, then new) appended to three flat buffers, :attr:`_queue` holding each part's length (the flush
        reads the buffers as the concatenation of the parts' arrays it was, with no array kept per part)."""
        m0, m1 = old[0].shape[0], new[0].shape[0]
        k = self._filled
        end = k + m0 + m1
        bs, bt, bw = self._room(end)
        bs[k:k + m0], bt[k:k + m0], bw[k:k + m0] = old
        bs[k + m0:end], bt[k + m0:end], bw[k + m0:end] = new
        self._queued_part(m0, m1)

    def _room(self, end: int) -> tuple:
        """The queue's (src, tgt, w) buffers with room for ``end`` edges (grown, what they hold kept)."""
        buf, k = self._buf, self._filled
        if buf is None or end > buf[0].shape[0]:
            cap = max(4096, 2 * end)
            grown = (np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), np.empty(cap))
            if buf is not None:
                for a, b in zip(grown, buf):
                    a[:k] = b[:k]
            buf = self._buf = grown
        return buf

    def _defer_old_of(self, changed: np.ndarray, o: Graph, new: tuple) -> bool:
        """:meth:`_defer` of (``o``'s car edges into the targets ``changed`` marks, ``new``), the old edges written
        straight into the queue's buffers by :func:`sandbox.model.kernels.edges_into` (the edges :meth:`add` takes,
        in their order); False (nothing queued) where there is no kernel or it declines."""
        kernel = kernels.edges_into
        if kernel is None:
            return False
        k, m1 = self._filled, new[0].shape[0]
        bs, bt, bw = self._room(k + o.tgt.shape[0] + m1)
        m0 = kernel(changed, o.src, o.tgt, o.w, self.n, bs[k:], bt[k:], bw[k:])
        if m0 is None:
            return False
        end = k + m0 + m1
        bs[k + m0:end], bt[k + m0:end], bw[k + m0:end] = new
        self._queued_part(m0, m1)
        return True

    def _queued_part(self, m0: int, m1: int) -> None:
        """One switch's parts (``m0`` old edges, ``m1`` new) written after the queue's: count them, and flush when
        the queue is full."""
        self._filled += m0 + m1
        self._queue.append((m0, m1))
        self._queued += m0 + m1
        if len(self._queue) >= _QUEUE_SWITCHES or self._queued >= _QUEUE_EDGES:
            self._flush()

    def _flush(self) -> None:
        """Apply the queued coupling deltas: the row sums and the running maximum :meth:`_couplings_delta` and
        :meth:`add` would have left after the same switches, bit for bit, in a few passes over all of them.

        Per switch and part (old edges, then new), each row's two bincount sums (over the edges with the row as
        target, as source; in edge order from +0.0) are one compact bincount over all the queued edges (a bin is a
        (part, row) pair, so it receives the very edges in the very order). Each row then adds its parts' sums in
        switch order: a sequential ``add.accumulate`` down a matrix column that starts with the row's sum and is
        padded with +0.0 (x + 0.0 is x: no sum is -0.0). The running maximum takes each row's value after each
        switch that touched it (not the one between a switch's two parts, which the per-switch code never saw):
        the rows a switch does not touch keep values already in the maximum, and a maximum of finite values does
        not depend on the order. Any non-finite value: the queued switches are replayed one by one instead."""
        q = self._queue
        k = self._filled
        self._queue, self._queued, self._filled = [], 0, 0
        if not q or self.n == 0:
            return
        bs, bt, bw = self._buf
        lens = np.array([m for part in q for m in part], dtype=np.int64)
        kernel = kernels.coupling_flush
        if kernel is not None:  # (switch by switch in C: the sums and the maximum _apply gives, bit for bit)
            R = kernel(self._rq_v, self._rp_v, self._pk.reshape(-1), bs[:k], bt[:k], bw[:k], lens, self._R)
            if R is not None:
                self._R = R
                return
        # (views of the buffers, read before the next _defer writes them: _apply defers nothing)
        self._apply(q, lens, bs[:k], bt[:k], bw[:k])

    def _apply(self, q: list, lens: np.ndarray, s: np.ndarray, t: np.ndarray, w: np.ndarray) -> None:
        """:meth:`_flush` of the switches ``q`` (their parts' lengths ``lens``, old then new each) whose edges are
        ``s -> t`` with weights ``w``, the parts one after the other."""
        M = int(lens.sum())
        if M == 0:
            return
        j = np.repeat(np.arange(lens.shape[0], dtype=np.int64), lens)  # the part of each edge (even: old)
        aw = np.abs(w)
        old = (j & 1) == 0
        aw[old] *= -1.0
        bq = self._pk[:, t]
        bq *= aw
        bqq, bqp, bpq, bpp = bq
        P = lens.shape[0]
        keys = np.concatenate((t * P + j, s * P + j))  # (row, part): the bins come sorted by row, then part
        bins, inv = np.unique(keys, return_inverse=True)
        inv = inv.reshape(-1)
        B = bins.shape[0]
        xq = np.bincount(inv[:M], bqq + bqp, B) + np.bincount(inv[M:], bqq + bpq, B)
        xp = np.bincount(inv[:M], bpq + bpp, B) + np.bincount(inv[M:], bqp + bpp, B)
        row, part = bins // P, bins % P
        start = np.ones(B, dtype=bool)
        start[1:] = row[1:] != row[:-1]
        first = start.nonzero()[0]
        rows = row[first]
        grp = np.cumsum(start) - 1
        pos = np.arange(B) - first[grp]
        # A value between a switch's two parts (old, then new on the same row) is not a switch's result.
        between = np.zeros(B, dtype=bool)
        between[:-1] = ((part[:-1] & 1) == 0) & ~start[1:] & (part[1:] == part[:-1] + 1)
        # Per touched row a column: its sum, then its parts' sums in switch order, padded with +0.0, accumulated down
        # the columns (each sequentially, all in one pass). Rows are grouped by how many parts touched them (a few
        # rows touched by most switches would pad every other column): one matrix per group.
        R = rows.shape[0]
        cnt = np.diff(first, append=B)
        cls = np.searchsorted(_FLUSH_GROUPS, cnt)  # (a row of cnt parts: the first group whose bound is >= cnt)
        groups = []
        for c in np.unique(cls).tolist():
            G = (cls == c).nonzero()[0]
            groups.append((G, int(cnt[G].max()) + 1))
        if sum(G.shape[0] * width for G, width in groups) > _FLUSH_CELLS and len(q) > 1:  # half the switches
            half = len(q) // 2
            cut = int(lens[:2 * half].sum())
            self._apply(q[:half], lens[:2 * half], s[:cut], t[:cut], w[:cut])
            self._apply(q[half:], lens[2 * half:], s[cut:], t[cut:], w[cut:])
            return
        new = (np.empty(R), np.empty(R))
        tops = [-math.inf, -math.inf]
        ecls = cls[grp]
        col = np.empty(R, dtype=np.int64)
        for G, width in groups:
            ent = (ecls == cls[G[0]]).nonzero()[0]
            col[G] = np.arange(G.shape[0])
            cell = (pos[ent] + 1) * G.shape[0] + col[grp[ent]]
            done = cell[~between[ent]]  # (a row's last part is never between two: at least one per column)
            for k, (sums, x) in enumerate(((self._rq_v, xq), (self._rp_v, xp))):
                mat = np.zeros((width, G.shape[0]))
                mat[0] = sums[rows[G]]
                mat.reshape(-1)[cell] = x[ent]
                np.add.accumulate(mat, axis=0, out=mat)
                if not np.isfinite(mat).all():
                    at = 0
                    for m0, m1 in q:  # (NaN and infinities: the per-switch code and its maximum, as they were)
                        mid, end = at + m0, at + m0 + m1
                        top = self._couplings_delta((s[at:mid], t[at:mid], w[at:mid]), (s[mid:end], t[mid:end],
                                                                                         w[mid:end]))
                        if top is not None:
                            self._R = max(self._R, *top)
                        at = end
                    return
                new[k][G] = mat[-1]
                tops[k] = max(tops[k], float(mat.reshape(-1)[done].max()))
        self._rq_v[rows], self._rp_v[rows] = new
        self._R = max(self._R, *tops)

    def _couplings(self, s, t, w, sign: float) -> None:
        """Add (sign = 1) or remove (-1) the row sums of edges s -> t (car edges only)."""
        P0, k, b, n = self.P0, self.k, self.b, self.n
        aw = sign * np.abs(w)
        if self._pk is not None and self._pk.shape[1] == n:  # (|P0 entry| k or b per car, gathered: the same products)
            pk = self._pk
            bqq, bqp, bpq, bpp = pk[0].take(t) * aw, pk[1].take(t) * aw, pk[2].take(t) * aw, pk[3].take(t) * aw
        else:
            p01, p11 = np.abs(P0[t, 0, 1]), np.abs(P0[t, 1, 1])
            bqq, bqp, bpq, bpp = p01 * k * aw, p01 * b * aw, p11 * k * aw, p11 * b * aw
        self._rq_v += np.bincount(t, bqq + bqp, n) + np.bincount(s, bqq + bpq, n)
        self._rp_v += np.bincount(t, bpq + bpp, n) + np.bincount(s, bqp + bpp, n)

    def _couplings_delta(self, old: tuple, new: tuple) -> tuple[float, float] | None:
        """Remove the row sums of the ``old`` edges (s, t, w) and add the ``new`` ones, touching only their
        ends; returns the largest touched row sums (q, p), None when no edge ends anywhere. Per row, the same
        sums as two :meth:`_couplings` calls (bit-identical): each touched row starts from its sum, adds the
        old edges' terms summed in their order, then the new ones'.

        The touched rows are found without a sort: every end writes its position into a scratch slot per
        car, so all ends of one car read back the same position (one of theirs), which is that car's row
        in the compact sums; the elementwise terms of the old and the new edges are computed together."""
        if self._pk is None:
            self._terms()
        m, mn = old[0].shape[0], new[0].shape[0]
        if m + mn == 0:
            return None
        if self.n <= _WHOLE_ROWS:
            return self._couplings_rows(old, new)
        ends = np.concatenate((old[0], old[1], new[0], new[1]))
        size = ends.shape[0]
        at = np.arange(size)
        slot = self._slot
        slot[ends] = at
        row = slot[ends]  # every end's compact row: the position one end of its car wrote
        first = row == at  # that end (one per car)
        # Each edge's four terms, the old and the new edges in one set of passes ...
        sums = self._edge_terms(old, new, m)
        # ... and the row sums as two _couplings calls: the old edges' first, then the new ones'.
        rq, rp = self._rq_v[ends], self._rp_v[ends]
        for rs, rt, part in ((row[:m], row[m:2 * m], slice(0, m)),
                             (row[2 * m:2 * m + mn], row[2 * m + mn:], slice(m, None))):
            rq += np.bincount(rt, sums[0][part], size) + np.bincount(rs, sums[2][part], size)
            rp += np.bincount(rt, sums[1][part], size) + np.bincount(rs, sums[3][part], size)
        cars, rq, rp = ends[first], rq[first], rp[first]
        self._rq_v[cars], self._rp_v[cars] = rq, rp
        return float(rq.max()), float(rp.max())

    def _terms(self) -> None:
        """:attr:`_pk` from P0 (fixed after the first graph); the deltas are queued (:attr:`_lazy`) when every factor
        is finite (with an infinite one the per-switch code's NaN would steer its maximum: it runs as it was)."""
        P0, k, b = self.P0, self.k, self.b
        p01, p11 = np.abs(P0[:, 0, 1]), np.abs(P0[:, 1, 1])
        self._pk = np.stack((p01 * k, p01 * b, p11 * k, p11 * b))
        self._lazy = bool(np.isfinite(self._pk).all())

    def _edge_terms(self, old: tuple, new: tuple, m: int) -> tuple:
        """The row-sum terms of the ``m`` old edges (negated) then the new ones: each the one elementwise
        product of :meth:`_couplings` (|P0 entry| k or b, times sign |w|, -1.0 * x being -x), as the four sums
        (q at the target, p at the target, q at the source, p at the source)."""
        t = np.concatenate((old[1], new[1]))
        aw = np.abs(np.concatenate((old[2], new[2])))
        aw[:m] *= -1.0
        bq = self._pk[:, t]
        bq *= aw
        bqq, bqp, bpq, bpp = bq
        return bqq + bqp, bpq + bpp, bqq + bpq, bqp + bpp

    def _couplings_rows(self, old: tuple, new: tuple) -> tuple[float, float]:
        """:meth:`_couplings_delta` on every row (up to :data:`_WHOLE_ROWS` cars fewer passes than the compact
        rows): a row no edge ends at gets ``+ (0.0 + 0.0)``, which leaves its sum as it is (a sum is never -0.0,
        each starts at +0.0); the largest row sums over every row, the rows not touched being already in the
        running maximum or below it."""
        n, m = self.n, old[0].shape[0]
        sums = self._edge_terms(old, new, m)
        for (s_, t_), part in ((old[:2], slice(0, m)), (new[:2], slice(m, None))):
            self._rq_v += np.bincount(t_, sums[0][part], n) + np.bincount(s_, sums[2][part], n)
            self._rp_v += np.bincount(t_, sums[1][part], n) + np.bincount(s_, sums[3][part], n)
        return float(self._rq_v.max()), float(self._rp_v.max())

    def add(self, g: Graph, wi: np.ndarray, changed: np.ndarray | None, label, new: bool,
            at: np.ndarray | None = None, T: np.ndarray | None = None, edges: tuple | None = None) -> None:
        """Extend over ``g`` (``label`` names it, a text or a callable giving it; ``wi`` its in-weights,
        ``changed`` the targets whose in-edges changed since
        the last graph added, None: all; ``new``: not seen before, counted in :attr:`graphs`; ``at``:
        the positions in ``g`` of the changed targets' in-edges, ``T`` the changed cars and ``edges`` ``g``'s
        (src, tgt, w) at ``at``, when known)."""
        n = self.n
        if self.failed is not None:
            return
        first = self.Wc is None
        if first:
            self.Wc = wi.copy()
            if n and np.any(self.Wc <= 0):
                cars = np.flatnonzero(self.Wc <= 0)
                self._fail(label, f"car indices {fmt_list(cars.tolist())} have no in-neighbour")
                return
            self.P0 = _local_P0(self.k * self.Wc, self.b * self.Wc) if n else np.zeros((0, 2, 2))
            self._pk = None
            self._terms()
            self._tol = _W_TOL * np.maximum(self.Wc, 1.0)
        whole = changed is None or first
        if whole:
            T = np.arange(n)
            m = np.flatnonzero((g.tgt < n) & (g.src < n))  # (the car edges, in edge order: no filter below)
        else:
            if T is None:
                T = np.flatnonzero(changed[:n])
            m = at if at is not None else np.flatnonzero(changed[g.tgt])
        if T.size and not self._weights_ok(wi):
            spread = np.abs(wi[T] - self.Wc[T])
            bad = spread > _W_TOL * np.maximum(self.Wc[T], 1.0)
            if bad.any():
                self._fail(label, f"in-weights change between graphs at car indices "
                                  f"{fmt_list(T[bad].tolist())}: no block-diagonal common P of this form")
                return
        if not whole and edges is not None and m is at and T.size and self._lazy and self._g is not None:
            done = self._switch(changed, edges, label)  # (compiled: the union step and the deferral in one call)
            if done is not None:
                if done:
                    self._g = g
                    self.graphs += bool(new)
                return
        s, t, w = edges if edges is not None and not whole and m is at else (g.src[m], g.tgt[m], g.w[m])
        if not whole and (s.shape[0] > _FEW or (s.shape[0] and max(s.tolist()) >= n)):  # (a few, all cars: s[s < n]
            # is s itself)
            car = s < n
            s, t, w = s[car], t[car], w[car]
        grown = None if first else self._grow_union(s, t, label)  # (compiled: the same keys, the same repair)
        if grown is False:
            return
        if grown is None:
            keys = s * n + t
            u, ends = self.union, self._ends
            # (the key above every edge ends the sorted keys: a search past the union finds it, never an edge)
            # (the first graph into the empty union: every key is new, the search would find every position; its
            # ranks come from the recount below, which needs no edge against them)
            every = bool(first and keys.shape[0] and not u.shape[0])
            fresh = None if every else (ends[ends.searchsorted(keys)] != keys).nonzero()[0]
            if every or fresh.size:
                fs, ft = (s, t) if every else (s[fresh], t[fresh])
                # Sorted insert of the few new keys (a union1d would re-sort the whole union every switch).
                if every or fresh.shape[0] > _FEW:
                    add = _unique_ints(keys if every else keys[fresh])
                else:  # (a few keys: Python's sort of the distinct ones, ~1 us less than _unique_ints' four array
                    # calls)
                    add = np.array(sorted(set(keys[fresh].tolist())), dtype=np.int64)
                # (into the ends: every key is below the one past them, so each goes where it goes in the union, which
                # is the ends but the last, a view; the first keys into the empty union are the union)
                self._ends = np.concatenate((add, ends[-1:])) if every else _sorted_insert_few(ends, add)
                self.union = self._ends[:-1]
                against = None if first else (self.rank[fs] >= self.rank[ft]).nonzero()[0]
                if first or against.size > max(self.n // 8, 64):
                    ok = self._recount()
                    if first:  # (the first graph's car edges are the union: their longest-path levels, kept)
                        self.first_levels = (g, self.levels)
                else:
                    ok = not against.size or self._repair(fs[against], ft[against])
                if not ok:
                    self._fail(label, self._cycle_text())
                    return
        # Row sums of the current graph: remove the changed targets' old in-edges, add the new ones.
        top = None
        if whole or self._g is None:
            if self._queue:
                self._flush()
            self._rq_v[:] = 0.0
            self._rp_v[:] = 0.0
            self._couplings(s, t, w, 1.0)
            if n:
                top = float(self._rq_v.max()), float(self._rp_v.max())
        elif T.size and not (self._lazy and self._defer_old_of(changed, self._g, (s, t, w))):
            o = self._g
            old = self._old_edges(changed, o)
            if old is None:
                mo = changed.take(o.tgt).nonzero()[0]  # (changed[o.tgt])
                os_ = o.src[mo]
                if mo.shape[0] > _FEW or (mo.shape[0] and max(os_.tolist()) >= n):  # (mo[o.src[mo] < n]: mo itself)
                    car = os_ < n
                    mo, os_ = mo[car], os_[car]
                old = (os_, o.tgt[mo], o.w[mo])
            if self._lazy:  # (applied when the sums are read, or every few hundred switches: _flush)
                self._defer(old, (s, t, w))
            else:
                top = self._couplings_delta(old, (s, t, w))
        self._g = g
        if top is not None:  # the rows not touched are already in the running maximum
            self.R_max = max(self.R_max, *top)
        self.graphs += bool(new)

    def _switch(self, changed: np.ndarray, edges: tuple, label) -> bool | None:
        """:meth:`add`'s common switch by :func:`sandbox.model.kernels.cert_switch`: the changed targets' in-edges
        ``edges`` (any source) give their car edges to the union (:meth:`_grow_union`'s step) and, with the old graph's
        car edges into those targets, to the queue (:meth:`_defer_old_of`'s), in one call. True: done; False: done and
        failed (a cycle: nothing queued, as :meth:`add` returns before it queues); None: no kernel or it declined
        (nothing written but scratch), and :meth:`add` does the switch its own way."""
        kernel = kernels.cert_switch
        if kernel is None:
            return None
        s, t, w = edges
        o, k, e = self._g, self._filled, s.shape[0]
        bs, bt, bw = self._room(k + o.tgt.shape[0] + e)
        fs, ft = self._against
        if fs.shape[0] < e:
            fs, ft = self._against = np.empty(2 * e, dtype=np.int64), np.empty(2 * e, dtype=np.int64)
        got = kernel(self._ends, s, t, w, self.n, self.rank, fs, ft, changed, o.src, o.tgt, o.w, bs, bt, bw, k,
                     np.empty, np.int64)
        if got is None:
            return None
        out, fresh, against, m0, m1 = got
        if fresh and not self._grown(out, fs[:against], ft[:against], label):
            return False
        self._queued_part(m0, m1)
        return True

    def _grown(self, ends: np.ndarray, fs: np.ndarray, ft: np.ndarray, label) -> bool:
        """The union's keys grown to ``ends`` (the key above them last), then the new edges ``fs -> ft`` that went
        against the ranks repaired, or the ranks counted again past ``max(n // 8, 64)`` of them; False (and the
        certificate failed): a cycle."""
        self._ends = ends
        self.union = ends[:-1]
        if fs.shape[0] > max(self.n // 8, 64):
            ok = self._recount()
        else:
            ok = not fs.shape[0] or self._repair(fs, ft)
        if not ok:
            self._fail(label, self._cycle_text())
        return ok

    def _grow_union(self, s: np.ndarray, t: np.ndarray, label) -> bool | None:
        """:meth:`add`'s union step after the first graph by :func:`sandbox.model.kernels.union_add`: the car edges
        ``s -> t`` whose keys the union lacks go into it (the same sorted keys), and those against the ranks are
        repaired, or counted again past ``max(n // 8, 64)`` of them, as :meth:`add` does. True: done; False: done and
        failed (a cycle); None: no kernel or it declined (nothing written), and :meth:`add` does the step."""
        kernel = kernels.union_add
        if kernel is None:
            return None
        m = s.shape[0]
        ends = self._ends
        out = np.empty(ends.shape[0] + m, dtype=np.int64)
        fs, ft = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        got = kernel(ends, s, t, self.n, self.rank, out, fs, ft)
        if got is None:
            return None
        length, fresh, against = got
        return not fresh or self._grown(out[:length], fs[:against], ft[:against], label)

    def _old_edges(self, changed: np.ndarray, o: Graph) -> tuple | None:
        """``o``'s edges from a car into the targets ``changed`` marks, in edge order (:meth:`add`'s old edges), by
        :func:`sandbox.model.kernels.edges_into`; None where there is no kernel or it declines."""
        kernel = kernels.edges_into
        if kernel is None:
            return None
        m = o.tgt.shape[0]
        s, t, w = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m)
        k = kernel(changed, o.src, o.tgt, o.w, self.n, s, t, w)
        if k is None:
            return None
        return s[:k], t[:k], w[:k]

    def _weights_ok(self, wi: np.ndarray) -> bool:
        """Every car's in-weight in ``wi`` is within the tolerance of :attr:`Wc` (then so are the changed targets'
        that :meth:`add` checks): known for the read-only array last found so, else checked over every car (the
        same per-car expressions); False: check the changed targets as before."""
        if wi is self._wi_ok:
            return True
        if wi.flags.writeable or self._tol is None or wi.shape != self._tol.shape:
            return False
        if (np.abs(wi - self.Wc) > self._tol).any():
            return False
        self._wi_ok = wi
        return True

    def _fail(self, label, why: str) -> None:
        self.failed, self.first_uncovered = why, label() if callable(label) else label

    def _union_edges(self) -> tuple[np.ndarray, np.ndarray]:
        return self.union // max(self.n, 1), self.union % max(self.n, 1)

    def _repair(self, srcs, tgts) -> bool:
        """Restore ``rank[s] < rank[t]`` on every union edge after edges s -> t went against it; False: a cycle.

        Ranks are spaced (``_SPACING`` apart after a recount), so raising a target just above
        its new source rarely reaches its successors: the repair visits only the cars whose rank
        must rise (a path back to the edge's source is a cycle). Past ``n`` visits it recounts
        the ranks from the union (Kahn), which also decides acyclicity. ``srcs``, ``tgts``: the edges' ends
        (integer arrays or lists). The walk runs compiled where it can (:func:`sandbox.model.kernels.rank_repair`:
        the same walk, step for step, so the same ranks)."""
        rank, limit, n, u = self.rank, max(self.n, 64), self.n, self.union
        kernel = kernels.rank_repair
        if kernel is not None:
            done = kernel(rank, u, n, np.asarray(srcs, dtype=np.int64), np.asarray(tgts, dtype=np.int64), limit)
            if done is not None:
                return True if done else self._recount()
        if isinstance(srcs, np.ndarray):
            srcs, tgts = srcs.tolist(), np.asarray(tgts).tolist()
        search = u.searchsorted
        visits = 0
        for s0, t0 in zip(srcs, tgts):
            stack = [(t0, int(rank[s0]) + 1)]
            push = stack.append
            while stack:
                v, r = stack.pop()
                if rank[v] >= r:
                    continue
                if v == s0:
                    return self._recount()
                rank[v] = r
                visits += 1
                if visits > limit:
                    return self._recount()
                base = v * n
                lo = search(base)  # v's out-edges in the union (two scalar searches: ~0.6 us less than one of a pair)
                hi = search(base + n)
                if lo == hi:
                    continue
                up = r + 1
                # (the children as Python ints minus v * n: the same integers as (u[lo:hi] - v * n).tolist())
                for c in u[lo:hi].tolist():
                    c -= base
                    if rank[c] <= r:
                        push((c, up))
        return True

    def _recount(self) -> bool:
        s, t = self._union_edges()
        hint, self.level_hint = self.level_hint, None
        rank = confirmed_levels(hint, s, t, self.n) if hint is not None else None
        if rank is None:
            rank = levels_from_edges(s, t, np.zeros(0, dtype=np.int64), self.n)
        self.levels = rank
        if self.n and rank.min() <= 0:
            return False
        self.rank = rank.astype(np.int64) * _SPACING
        return True

    def _cycle_text(self) -> str:
        s, t = self._union_edges()
        _, cycle = car_depths([Graph(s, t, np.ones(s.shape[0]))], self.n)
        return (f"the union of the graphs has a directed cycle through car indices {fmt_list(cycle)}: "
                "no shared topological order")

    def eps(self) -> tuple[float | None, float | None]:
        """The largest eps of the grid the bound certifies, and the bound there (-1 + sqrt(eps) R)."""
        for eps in self.eps_grid:
            bound = -1.0 + math.sqrt(eps) * self.R_max
            if bound < 0:
                return float(eps), bound
        return None, -1.0 + math.sqrt(self.eps_grid[-1]) * self.R_max

    def certificate(self) -> Certificate:
        """The certificate over every graph covered (or why the first one not covered is not)."""
        if self.graphs == 0 and self.failed is None:
            return Certificate(False, None, 0, None, "no graphs")
        if self.failed is not None:
            return Certificate(False, None, self.graphs, None,
                               f"covers the first {self.graphs} graph(s); {self.first_uncovered}: {self.failed}")
        eps, bound = self.eps()
        # The spaced ranks, compacted to 0, 1, 2, ... in the same order (still rank_t > rank_s on every edge).
        depth = np.unique(self.rank, return_inverse=True)[1].astype(np.int64).reshape(-1)
        if eps is None:
            return Certificate(False, None, self.graphs, bound,
                               f"no eps in {list(self.eps_grid)} makes the Gershgorin bound negative "
                               f"(largest coupling row sum {self.R_max:.4g})")
        return Certificate(True, eps, self.graphs, bound,
                           f"P = blockdiag(eps^rank P0), eps = {eps:g}, max rank {int(depth.max(initial=0))}: "
                           f"Gamma^T P + P Gamma < 0 on all {self.graphs} graph(s) (Gershgorin bound {bound:.3g})",
                           depth, self.P0)


class _LazyPair(PairAnalysis):
    """A :class:`PairAnalysis` whose equilibrium is solved when :attr:`eq` is first read (then kept)."""

    def __init__(self, y: AxisAnalysis, x: AxisAnalysis, solve):
        # (what object.__setattr__ does past the frozen dataclass's __setattr__: the instance's dict, ~0.5 us less)
        self.__dict__.update(y=y, x=x, _solve=solve, _eq=None)

    @property
    def eq(self) -> Equilibrium:
        if self._eq is None:
            object.__setattr__(self, "_eq", self._solve())
            object.__setattr__(self, "_solve", None)
        return self._eq


@dataclass
class _AxisConst:
    """What the normal case gives for an axis, computed once."""

    margin: float
    gamma: np.ndarray
    ren: object
    checks: dict
    discrete: object
    gammas: np.ndarray | None = None
    """The roots repeated for every car (read-only, shared by every normal analysis)."""


@dataclass
class _XResidual:
    """The X closed form's check on one graph (:meth:`IncrementalAnalysis.equilibrium`), with its inputs."""

    g: Graph
    inputs: tuple
    """Byte images of the inputs besides the graph and C (boundary node x, g_x, x_f, levels)."""
    src_sum: np.ndarray
    """``S x_src`` per car."""
    lap: np.ndarray
    """``(L v)`` per car, v the node x with the cars at the closed form."""


class IncrementalAnalysis:
    """The analysis of every switch of a run (see the module docstring); :meth:`analyse` returns
    the same :class:`PairAnalysis` as :func:`sandbox.model.analysis.analyse_pair`, to round-off."""

    def __init__(self, layout: NodeLayout, *, ky: float, by: float, kx: float, bx: float, W: float,
                 dt_s: float | None = None, substeps: int = 1, eps_grid=EPS_GRID):
        n = layout.n_cars
        self.layout, self.n, self.W = layout, n, W
        self.size = layout.size  # (a NamedTuple's property: computed at every read)
        self.gains = {"y": (ky, by), "x": (kx, bx)}
        self.dt_s, self.substeps = dt_s, substeps
        self.axes = {a: AxisTracker(a, layout, W) for a in ("y", "x")}
        self.certs = {a: CertificateTracker(n, *self.gains[a], eps_grid=eps_grid) for a in ("y", "x")}
        self._const: dict[str, _AxisConst] = {}
        self.analysed: dict[str, set] = {"y": set(), "x": set()}
        """The distinct graphs (edge sets) analysed per axis."""
        self.fast = {"y": 0, "x": 0}
        self.full = {"y": 0, "x": 0}
        self._last: dict[str, tuple[str, AxisAnalysis]] = {}
        """Per axis, the last analysis and its path ('fast', 'full', or 'forced': full on a normal graph)."""
        self._mu: np.ndarray | None = None
        self._xeq: _XResidual | None = None
        self._ygaps: tuple | None = None
        self._ytargets: tuple | None = None
        """(g_y bytes, uniform, g_y[0] / W, mean g_y / W) of the last equilibrium's g_y."""
        self._yclosed: tuple | None = None
        """(levels, the targets of :meth:`_y_targets`, -, d, paper offsets) of the last Y closed form
        (read-only arrays)."""
        self._xclosed: tuple | None = None
        self._eq_last: tuple | None = None
        """(its fields' objects, v0, detail, the Equilibrium) of the last equilibrium."""
        self._pair_last: PairAnalysis | None = None
        self._normal_last: dict[str, tuple] = {}
        """Per axis, (in-weights, levels, analysis) of the last normal-case analysis on read-only in-weights."""
        """(inputs, cand, max |cand|, paper x) of the last X closed form: functions of its inputs only."""

    # -- the normal case's constants ---------------------------------------------------

    def _normal_const(self, axis: str) -> _AxisConst:
        c = self._const.get(axis)
        if c is None:
            k, b = self.gains[axis]
            W = self.W
            lam = gamma_roots(np.array([W]), k, b)
            root = "the leader (node 0)" if axis == "y" else "a boundary node"
            rule = "from the level directly above" if axis == "y" else "from the car's own level or the one above"
            checks = {"spanning_tree": Check(True, f"every car has a directed path from {root}"),
                      "equal_in_weight": Check(True, f"every car's in-weight is W = {W:g}"),
                      "one_level": Check(True, f"every influence comes {rule}"),
                      "obstacle_corollary": Check(True, "no car sees an obstacle")}
            disc = None
            if self.dt_s is not None:
                disc, checks["discrete_stability"] = discrete_check(np.array([W]), k, b, self.dt_s, self.substeps)
            c = _AxisConst(float(lam.real.max()), lam, ren_atkins(np.array([W]), k, b), checks, disc)
            self._const[axis] = c
        return c

    def _normal_axis(self, axis: str, levels: np.ndarray) -> AxisAnalysis:
        wi = self.axes[axis].wi
        last = self._normal_last.get(axis)
        if last is not None and last[0] is wi and last[1] is levels:
            return last[2]  # (read-only in-weights, levels never written: every field would be the same)
        if wi.flags.writeable:  # (the tracker's read-only in-weights are never written: shared, not copied)
            wi = wi.copy()
        else:
            self._normal_last[axis] = (wi, levels, self._normal_new(axis, wi, levels))
            return self._normal_last[axis][2]
        return self._normal_new(axis, wi, levels)

    def _normal_new(self, axis: str, wi: np.ndarray, levels: np.ndarray) -> AxisAnalysis:
        n, W = self.n, self.W
        k, b = self.gains[axis]
        c = self._normal_const(axis)
        if self._mu is None:
            self._mu = np.full(n, W, dtype=complex)
            self._mu.flags.writeable = False
        if c.gammas is None:
            c.gammas = np.repeat(c.gamma, n)
            c.gammas.flags.writeable = False
        return AxisAnalysis(axis, k, b, W, self._mu, c.gammas, c.margin, None, None, True, c.ren, wi,
                            float(wi.max() - wi.min()), dict(c.checks), levels, c.discrete)

    # -- one switch ---------------------------------------------------------------------

    def analyse(self, gy: Graph, gx: Graph, ids, *, levels: np.ndarray, g_y, g_x, C: np.ndarray,
                node_x: np.ndarray, v0: float, x_f: np.ndarray, full: bool = False,
                cross_check: bool | None = None, label="", lazy_eq: bool = False) -> PairAnalysis:
        """Analyse the graphs in force after a switch; ``full`` forces the reference analysis on both axes.

        ``label`` names the graphs in the certificate's message (a text, or a callable giving it: made only
        when the certificate needs it); :attr:`analysed` keeps the distinct
        edge sets (:func:`graph_key`) per axis. ``lazy_eq`` (not with ``full``): the pair's equilibrium is
        solved when it is first read (:class:`_LazyPair`: the very Equilibrium values of this switch, its inputs
        copied now), so a switch whose equilibrium no one reads before the next one costs no solve."""
        levels = np.asarray(levels, dtype=np.int64)
        out = {}
        for axis, g in (("y", gy), ("x", gx)):
            tr = self.axes[axis]
            last = self._last.get(axis)
            if (tr.g is g and levels is tr.levels and last is not None and not full
                    and last[0] == ("fast" if tr.normal else "full")):
                # The very graph and levels the tracker holds (the axis did not switch): what the branch below
                # finds by tr.same, its key already counted (analysed when the tracker took it).
                tr.keep(g)
                getattr(self, last[0])[axis] += 1
                out[axis] = last[1]
                continue
            key = graph_key(g, self.size)
            is_new = key not in self.analysed[axis]
            self.analysed[axis].add(key)
            h = tr.g  # (another edge set, the usual switch: tr.same is False on the fingerprints, no call)
            if (last is not None and not full and (h is g or (h is not None and h.fp is not None and h.fp == g.fp))
                    and tr.same(g, levels) and last[0] == ("fast" if tr.normal else "full")):
                # The axis did not switch (the other one did): the same graph gives the same analysis,
                # and the trackers' state is already this graph's.
                tr.keep(g)
                getattr(self, last[0])[axis] += 1
                out[axis] = last[1]
                continue
            tr.update(g, levels)
            cert = self.certs[axis]
            if axis == "y" and cert.Wc is None:  # (the first Y graph: sensing's levels, proved or not used)
                cert.level_hint = levels
            cert.add(g, tr.wi, tr.changed, _Label(label, axis), is_new, at=tr.at,
                     T=tr.T if tr.at is not None else None, edges=tr.edges)
            tr.check_acyclic(known=cert.failed is None)
            if tr.normal and not full:
                self.fast[axis] += 1
                out[axis] = self._normal_axis(axis, levels)
                self._last[axis] = ("fast", out[axis])
            else:
                self.full[axis] += 1
                k, b = self.gains[axis]
                first = cert.first_levels  # (the X graph's own levels when it is the first graph: a chain to try)
                out[axis] = analyse_axis(axis, g, self.layout, ids, k=k, b=b, W=self.W, levels=levels,
                                         cross_check=cross_check, dt_s=self.dt_s, substeps=self.substeps,
                                         chain=first[1] if axis == "x" and first is not None and first[0] is g
                                         else None)
                self._last[axis] = ("forced" if tr.normal else "full", out[axis])
        if lazy_eq and not full:
            return _LazyPair(out["y"], out["x"], self._deferred(gy, gx, levels, g_y, g_x, C, node_x, v0, x_f))
        eq = self.equilibrium(gy, gx, levels=levels, g_y=g_y, g_x=g_x, C=C, node_x=node_x, v0=v0, x_f=x_f)
        last = self._pair_last
        if last is not None and last.y is out["y"] and last.x is out["x"] and last.eq is eq:
            return last  # (frozen, its three parts the very same objects)
        self._pair_last = PairAnalysis(out["y"], out["x"], eq)
        return self._pair_last

    def _deferred(self, gy: Graph, gx: Graph, levels: np.ndarray, g_y, g_x, C, node_x, v0, x_f):
        """:meth:`equilibrium` of these inputs as a call for later: what it reads of the trackers (whether each axis
        is in the normal case on its graph) decided now, the arrays the run refills in place copied (the levels
        are never written, the graphs never change); the X residual's cached sums are keyed by their graph and
        inputs, so solving later gives the same values (its rows summed whole when the trackers moved on)."""
        ty, tx = self.axes["y"], self.axes["x"]
        # (_current: analyse has just given the trackers these very graphs, tr.g is g: whether each is normal)
        current = ((ty.normal and ty.g is gy) or self._current("y", gy),
                   (tx.normal and tx.g is gx) or self._current("x", gx))
        g_y, g_x, C, node_x, x_f = _kept(g_y), _kept(g_x), _kept(C), _kept(node_x), _kept(x_f)
        v0 = float(v0)

        def solve() -> Equilibrium:
            return self.equilibrium(gy, gx, levels=levels, g_y=g_y, g_x=g_x, C=C, node_x=node_x, v0=v0, x_f=x_f,
                                    current=current)

        return solve

    def _current(self, axis: str, g: Graph) -> bool:
        """The axis is in the normal case on ``g`` (the graph last analysed, or one with its edges)."""
        tr = self.axes[axis]
        if not tr.normal or tr.g is None:
            return False
        return tr.g is g or (g.fp is not None and tr.g.fp == g.fp and np.array_equal(tr.g.w, g.w))

    def equilibrium(self, gy: Graph, gx: Graph, *, levels: np.ndarray, g_y, g_x, C: np.ndarray,
                    node_x: np.ndarray, v0: float, x_f: np.ndarray, current: tuple | None = None) -> Equilibrium:
        """:func:`sandbox.model.analysis.equilibrium` on the graphs last given to :meth:`analyse`:
        closed form in the normal case, ``solve_reduced`` otherwise (``current``: whether Y and X are in the normal
        case on their graphs, as :meth:`_current` said when they were analysed; None: ask it now)."""
        n, lay = self.n, self.layout
        cur_y, cur_x = (self._current("y", gy), self._current("x", gx)) if current is None else current
        g_yv, g_xv = _per_car(g_y, n), _per_car(g_x, n)
        detail = []
        d = None
        targets = self._y_targets(g_yv)
        _, uniform, y0, gap = targets
        closed = None
        if cur_y and uniform:
            closed = self._y_closed(levels, targets)
            d = closed[3]
        else:
            d, why = y_offsets(gy, lay, g_yv)
            if why:
                detail.append(why)
        paper_off = closed[4] if closed is not None else levels * gap
        gaps = self._level_gaps(d, levels)
        x = None
        Cv = np.asarray(C, dtype=float)
        inputs = xc = None
        if cur_x:
            # Theorem 4.1: x = x_left + g_x x_f, checked by one Laplacian product (as solve_reduced checks).
            inputs = (node_x[n:].tobytes(), g_xv.tobytes(), x_f.tobytes(), levels.tobytes())
            xc = self._xclosed
            if xc is None or xc[0] != inputs:  # the closed form and the paper's x depend on these inputs only
                cand = node_x[lay.boundary_left(np.maximum(levels, 1))] + g_xv * x_f
                paper_x = g_xv * x_f
                cand.flags.writeable = paper_x.flags.writeable = False
                vals = np.array(node_x, dtype=float)
                vals[lay.cars] = cand  # every node's x with the cars at the closed form
                ext = np.array(node_x, dtype=float)
                ext[lay.cars] = 0.0  # the inputs' x: a car source adds a zero term (+0.0 leaves any sum as it is)
                xc = self._xclosed = (inputs, cand, float(np.abs(cand).max(initial=0.0)), paper_x, vals, ext)
            cand = xc[1]
            # (the closed form's own inputs tuple: the residual's cache, made from it, compares by identity)
            rhs, res = self._x_residual(gx, cand, node_x, g_xv, Cv, x_f, levels, xc[0], xc)
            scale = max(float(np.abs(rhs).max(initial=0.0)), 1.0)
            if float(np.abs(res).max(initial=0.0)) <= 1e-8 * scale * max(1.0, xc[2]):
                x = cand
        else:
            rhs = g_xv * Cv + self._x_inputs(gx, node_x)
        if x is None:
            x = solve_reduced(reduced_laplacian(gx, n), rhs)
        if x is None:
            detail.append("L~^x is singular: no unique X equilibrium")
        paper_x = xc[3] if xc is not None else g_xv * x_f
        v, text = float(v0), "; ".join(detail)
        # The last equilibrium again when every field is the very same object or value (read-only arrays,
        # the same cached level gaps, v0 to the bit): a frozen dataclass costs ~2 us to build.
        parts = (d, paper_off, None if d is None else self._ygaps[2], targets, x, paper_x, levels)
        last = self._eq_last
        if (last is not None and text == last[2] and _same_float(v, last[1])
                and all(a is b for a, b in zip(parts, last[0]))):
            return last[3]
        eq = Equilibrium(d, paper_off, gaps, gap, x, paper_x, v, levels, text)
        self._eq_last = (parts, v, text, eq)
        return eq

    def _y_targets(self, g_yv: np.ndarray) -> tuple:
        """(g_y's bytes, whether every car has the same g_y, g_y[0] / W, the mean g_y / W; NaN without cars),
        the same tuple while g_y's bytes are the same."""
        key = g_yv.tobytes()
        c = self._ytargets
        if c is None or c[0] != key:
            n, W = self.n, self.W
            uniform = n == 0 or float(g_yv.min()) == float(g_yv.max())
            y0 = float(g_yv[0]) / W if n else math.nan
            gap = float(np.mean(g_yv)) / W if n else math.nan
            c = self._ytargets = (key, uniform, y0, gap)
        return c

    def _y_closed(self, levels: np.ndarray, targets: tuple) -> tuple:
        """The Y closed form ``d = levels g_y[0] / W`` and the paper's offsets ``levels * gap``, kept (read-only)
        while the levels array is the same object (never written) and the targets the same (:meth:`_y_targets`)."""
        c = self._yclosed
        if c is not None and c[0] is levels and c[1] is targets:
            return c
        d = levels * targets[2] if self.n else np.zeros(0)
        paper = levels * targets[3]
        d.flags.writeable = paper.flags.writeable = False
        self._yclosed = c = (levels, targets, None, d, paper)
        return c

    def _level_gaps(self, d: np.ndarray | None, levels: np.ndarray) -> list[float]:
        """:func:`level_gaps` of ``d``, kept while ``d`` and the levels are (the closed form's between level changes)."""
        if d is None:
            return []
        c = self._ygaps
        if c is not None and d is c[3] and levels is c[4]:  # the very arrays (d read-only, the levels never written)
            return list(c[2])
        if c is not None and c[1].shape == d.shape and np.array_equal(c[0], levels) and np.array_equal(c[1], d):
            self._ygaps = (*c[:3], d if not d.flags.writeable else None, levels)
            return list(c[2])
        gaps = level_gaps(d, levels)
        self._ygaps = (levels.copy(), d.copy(), tuple(gaps), d if not d.flags.writeable else None, levels)
        return gaps

    def _x_inputs(self, gx: Graph, node_x: np.ndarray, m=None) -> np.ndarray:
        """``S x_src`` (the boundary and obstacle inputs of eq. (13)) per car; over the edges ``m`` only when given."""
        src_x = gx.src >= self.n
        if m is not None:
            src_x &= m
        return np.bincount(gx.tgt[src_x], weights=gx.w[src_x] * node_x[gx.src[src_x]], minlength=self.n)

    def _x_sums(self, gx: Graph, node_x: np.ndarray, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(_x_inputs(gx, node_x), laplacian_apply(gx, vals, n))``, in one compiled pass over the edges where it can
        (:func:`sandbox.model.kernels.x_residual_sums`: the same sums in the same order)."""
        n, kernel = self.n, kernels.x_residual_sums
        if kernel is not None:
            src_sum, lap = np.empty(n), np.empty(n)
            if kernel(gx.tgt, gx.src, gx.w, vals, node_x, n, lap, src_sum):
                return src_sum, lap
        return self._x_inputs(gx, node_x), laplacian_apply(gx, vals, n)

    def _x_residual(self, gx: Graph, cand: np.ndarray, node_x: np.ndarray, g_xv: np.ndarray, C: np.ndarray,
                    x_f: np.ndarray, levels: np.ndarray, inputs: tuple | None = None,
                    closed: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The right-hand side ``g_x C + S x_src`` and the residual ``L~ cand - g_x C`` of the X closed form on ``gx``.

        The two per-car sums over the edges (``S x_src`` and ``L cand``) are kept with the inputs they
        were made from; when those inputs (boundary node x, g_x, x_f, levels: not C, which moves with
        every switch) are the last check's and the X tracker knows which targets changed since that
        check's graph, only the changed targets' rows are summed again: each row sums the same edges
        in the same order as the whole product (bit-identical)."""
        n, tr = self.n, self.axes["x"]
        if inputs is None:
            inputs = (node_x[n:].tobytes(), g_xv.tobytes(), x_f.tobytes(), levels.tobytes())
        c = self._xeq
        src_sum = lap = None
        if c is not None and (c.inputs is inputs or c.inputs == inputs):
            if c.g is gx:
                src_sum, lap = c.src_sum, c.lap
            elif tr.g is gx and tr.at is not None and c.g is tr.prev_g:
                T, at = tr.T, tr.at
                src_sum, lap = c.src_sum, c.lap
                if T.size:
                    s, t, w = tr.edges if tr.edges is not None else (gx.src[at], gx.tgt[at], gx.w[at])
                    # (the cached sums are this cache's own: written in place)
                    if closed is not None and closed[1] is cand:  # node tables of the closed form (its inputs)
                        vals, ext = closed[4], closed[5]
                        src_sum[T] = np.bincount(t, weights=w * ext[s], minlength=n)[T]
                        lap[T] = np.bincount(t, weights=w * (vals[t] - vals[s]), minlength=n)[T]
                    else:
                        b = s >= n
                        src_sum[T] = np.bincount(t[b], weights=w[b] * node_x[s[b]], minlength=n)[T]
                        vs = np.where(s < n, cand[np.minimum(s, n - 1)], node_x[s])
                        lap[T] = np.bincount(t, weights=w * (cand[t] - vs), minlength=n)[T]
        if lap is None:
            if closed is not None and closed[1] is cand:  # (the closed form's node table: these very values, made once)
                vals = closed[4]
            else:
                vals = np.array(node_x, dtype=float)
                vals[self.layout.cars] = cand
            src_sum, lap = self._x_sums(gx, node_x, vals)
        self._xeq = _XResidual(gx, inputs, src_sum, lap)
        gC = g_xv * C
        return gC + src_sum, lap - gC
