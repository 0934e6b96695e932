"""Theorem 3.1 per component of an open road's Y graph, analysed incrementally as the fleet changes.

Pure numpy/scipy (issue 22, item 8). On an open road every car that senses nobody ahead is a *head*
whose only in-neighbour is its own virtual leader ``g_y / W`` ahead at the free speed
(:mod:`sandbox.model.heads`). The reduced Laplacian ``L~`` of the cars is then block diagonal over the
weakly connected components of the car-to-car Y graph: each component, with the virtual leaders of its
heads as its leaders, is the paper's system, and Theorem 3.1 is judged per component:

* **stability**: the eigenvalues ``mu`` of the component's ``L~`` give the roots of
  ``lambda^2 + b mu lambda + k mu = 0`` (margin: the largest real part), and the per-tick map the
  simulator integrates (:mod:`sandbox.model.discrete`). Sensing's Y edges point strictly backwards,
  so ``L~`` is triangular in a topological order and ``mu`` are its diagonal, the in-weights (no
  eigen-solve); a cyclic component (never from sensing) gets a dense eigen-solve up to
  :data:`DENSE_CARS` cars;
* **the assumptions** per component: a directed path from a virtual leader to every car (A3 with the
  heads' virtual leaders as roots: *a path to a head*), every in-weight W, influence from the level
  directly above only (A5), no other sources (obstacles, the scenario's leader);
* **the predicted spacing**: each level ``g_y / W`` behind the one above, measured from the
  component's own head (Theorem 3.1 with the head's virtual leader as node 0);
  :func:`predicted_positions` solves the equilibrium of the current fleet (every car's place given
  where its heads are now; with several heads, a car settles at the weighted mean of the level ahead
  minus ``g_y / W``).

:class:`ComponentAnalysis` keeps a cache of verdicts keyed by a component's canonical hash (its cars'
ids and levels, its edges as id pairs with their weights, its spacing targets): ids are never reused,
so a component the fleet change did not touch has the same key under the new node indices and is not
analysed again. One update costs O(cars + edges) of numpy (the labels and the hashes) plus an analysis
of each component not seen before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csc_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.sparse.linalg import spsolve

from sandbox.model.analysis.assumptions import Check, fmt_list
from sandbox.model.analysis.axis import discrete_check
from sandbox.model.analysis.spectrum import gamma_roots
from sandbox.model.graphs import Graph, NodeLayout, levels_from_edges

__all__ = ["CHECKS", "DENSE_CARS", "ComponentAnalysis", "ComponentVerdict", "Components", "analyze_open_road",
           "predicted_positions"]

#: Largest cyclic component whose eigenvalues are computed densely (a cycle never comes from sensing).
DENSE_CARS = 400
_W_TOL = 1e-9
_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xBF58476D1CE4E5B9)
_M3 = np.uint64(0x94D049BB133111EB)
_LO32 = np.uint64(0xFFFFFFFF)
#: Changed rows above which an update on an unchanged fleet takes the full path.
INCREMENTAL_ROWS = 512
#: The check names a component's verdict can fail (the summary's ``assumptions_failed`` keys).
CHECKS = ("y.path_to_head", "y.equal_in_weight", "y.one_level", "y.other_sources", "y.stability",
          "y.discrete_stability")


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 of each element (uint64, wrapping)."""
    x = x + _M1
    x = (x ^ (x >> np.uint64(30))) * _M2
    x = (x ^ (x >> np.uint64(27))) * _M3
    return x ^ (x >> np.uint64(31))


def _u64(a) -> np.ndarray:
    return np.asarray(a).astype(np.int64).view(np.uint64)


def _group_sums(labels: np.ndarray, h: np.ndarray, count: int) -> np.ndarray:
    """Per label, the sum of the uint64 hashes ``h`` modulo 2^64: two float bincounts of the 32-bit halves
    (each half sum is exact in float64 for up to 2^21 terms per label), combined modulo 2^64."""
    if h.shape[0] >= 1 << 21:
        out = np.zeros(count, dtype=np.uint64)
        np.add.at(out, labels, h)
        return out
    lo = np.bincount(labels, weights=(h & _LO32).astype(np.float64), minlength=count)
    hi = np.bincount(labels, weights=(h >> np.uint64(32)).astype(np.float64), minlength=count)
    return lo.astype(np.uint64) + (hi.astype(np.uint64) << np.uint64(32))


class ComponentVerdict(NamedTuple):
    """Theorem 3.1 judged on one component (see the module docstring)."""

    n_cars: int
    first_car: int
    """The lowest car id in it (names the component in the summary)."""
    n_heads: int
    """Its head cars (those following a virtual leader)."""
    n_levels: int
    acyclic: bool
    mu: tuple[complex, ...]
    """The distinct eigenvalues of its reduced Laplacian (empty: not computed)."""
    margin: float
    """Largest real part of the roots of ``lambda^2 + b mu lambda + k mu`` [1/s] (NaN: not computed)."""
    stable: bool
    spectral_radius: float | None
    """Of the per-tick map (None: no control period given)."""
    spacing_m: float
    """The predicted level spacing ``g_y / W`` behind its own head [m]."""
    checks: dict
    """Name -> :class:`Check` (the names of :data:`CHECKS`)."""
    no_path: tuple[int, ...]
    """Ids of its cars with no directed path from a virtual leader (no path to a head)."""

    @property
    def failing(self) -> tuple[str, ...]:
        return tuple(k for k, c in self.checks.items() if not c.holds)

    def as_dict(self) -> dict:
        return {"cars": self.n_cars, "first_car": self.first_car, "heads": self.n_heads, "levels": self.n_levels,
                "acyclic": self.acyclic, "laplacian_eigenvalues": [_cnum(z) for z in self.mu],
                "margin": _num(self.margin), "stable": self.stable, "spectral_radius": self.spectral_radius,
                "predicted_level_spacing_m": self.spacing_m,
                "assumptions_failed": {k: c.detail for k, c in self.checks.items() if not c.holds}}


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _cnum(z: complex):
    z = complex(z)
    return z.real if z.imag == 0 else [z.real, z.imag]


class Components(NamedTuple):
    """The components of one graph: labels per car row, their keys, and their verdicts."""

    labels: np.ndarray
    """Component of each car row."""
    keys: np.ndarray
    """Canonical hash of each component (uint64, index = label)."""
    verdicts: list
    """:class:`ComponentVerdict` of each component (index = label)."""
    new: np.ndarray
    """Labels of the components not in the previous update (by key)."""
    margin: np.ndarray
    """Each component's margin, in key order (NaN: not computed)."""
    mask: np.ndarray
    """Each component's failing checks as bits of :data:`CHECKS`, in key order."""
    head: np.ndarray
    """Per car row: a head (its in-edge comes from its virtual leader)."""

    def failing_verdicts(self) -> list:
        """The verdicts of the components failing any check."""
        labs = np.argsort(self.keys, kind="stable")[self.mask != 0]
        return [self.verdicts[lab] for lab in labs.tolist()]


class _Rows(NamedTuple):
    """Per car row, what the keys and the normal-case verdict need (kept from one update to the next)."""

    c: np.ndarray
    """Its part of its component's key: its own hash plus its in-edges' (uint64, summed modulo 2^64)."""
    hes: np.ndarray
    """Its in-edges' part of ``c`` (their hashes as id pairs with their weights, summed modulo 2^64)."""
    sig: np.ndarray
    """A 40-bit hash sum of its in-edges' sources by id (a virtual leader and another source by kind), exact in
    float64: equal from one update to the next when its in-edges are (a 2^-40 coincidence aside)."""
    deg: np.ndarray
    """Its in-degree."""
    abnormal: np.ndarray
    """An in-weight not W, an influence from other than the level directly above, another source or no in-edge."""
    head: np.ndarray
    """Its in-edge comes from its virtual leader."""


def _sig_of(src, tgt, ids, n, vl0, m=None) -> np.ndarray:
    """Per target row, the sum of 40-bit hashes of its in-edges' sources (a car by its id, every virtual
    leader by one tag, another source by its kind), exact in float64 for up to 8,192 in-edges
    (:attr:`_Rows.sig`); ``tgt`` may be any bins, ``m`` of them (default ``n``)."""
    sc = np.minimum(src, n - 1)
    if src.shape[0] < n:  # a few rows' in-edges: hash their sources only
        val = (_mix(_u64(ids[sc]) ^ _M3) >> np.uint64(24)).astype(np.float64)
    else:
        val = (_mix(_u64(ids) ^ _M3) >> np.uint64(24)).astype(np.float64)[sc]
    other = np.flatnonzero(src >= n)
    if other.size:
        so = src[other]
        tag = np.where(so >= vl0, -(1 << 40), -1 - (so - n))
        val[other] = (_mix(_u64(tag) ^ _M3) >> np.uint64(24)).astype(np.float64)
    m = n if m is None else m
    return np.bincount(tgt, weights=val, minlength=m)[:m]


def _follow_partition(src, tgt, n: int, plabels: np.ndarray, pcount: int, removed: set, added: set,
                      depth: int = 2):
    """``(labels, count)`` of the graph ``src -> tgt`` from the last partition ``plabels`` (-1: a row that
    entered since, after every old row) when its car-to-car edges differ by ``removed`` and ``added``
    (row pairs); None when that cannot be shown cheaply (then the caller finds the components).

    An added edge joins its ends' components (two old ones: None); a removed edge leaves the partition
    as it was when its ends are still connected: a path of at most ``2 depth`` edges of ``src -> tgt``
    between them, found by a search from both ends, ``depth`` steps each, one pass over the edges a
    step for all removed edges at once. The numbering is scipy's: in the order of each component's lowest
    row: the old components keep theirs, a component of new rows only follows by its lowest row, and
    :meth:`ComponentAnalysis._moved_partition` numbers them again after an exit)."""
    parent: dict = {}

    def find(k):
        while parent.get(k, k) != k:
            k = parent[k]
        return k

    def key(r):
        lab = int(plabels[r])
        return ("L", lab) if lab >= 0 else ("N", r)

    for s_, t_ in added:
        a, b = find(key(s_)), find(key(t_))
        if a != b:
            if a[0] == "L" and b[0] == "L":
                return None  # two old components merge
            if a[0] == "L":
                a, b = b, a
            parent[a] = b  # a new row's set joins the other (an old component's label wins)
    if removed:
        pairs = [(s_, t_) for s_, t_ in removed]
        sides = [[{t_}, {s_}] for s_, t_ in pairs]
        front = [[{t_}, {s_}] for s_, t_ in pairs]
        for _ in range(depth):
            nodes = set().union(*(f for fs in front for f in fs))
            q = np.zeros(n, dtype=bool)
            q[list(nodes)] = True
            e_in = np.flatnonzero(q[tgt] & (src < n))
            e_out = np.flatnonzero(q[np.minimum(src, n - 1)] & (src < n))
            nb: dict = {}
            for a, b in zip(src[e_in].tolist(), tgt[e_in].tolist()):
                nb.setdefault(b, []).append(a)
            for a, b in zip(src[e_out].tolist(), tgt[e_out].tolist()):
                nb.setdefault(a, []).append(b)
            for k, fs in enumerate(front):
                if sides[k] is None:
                    continue
                for side in (0, 1):
                    grown = {v for u in fs[side] for v in nb.get(u, ())} - sides[k][side]
                    sides[k][side] |= grown
                    fs[side] = grown
                if sides[k][0] & sides[k][1]:
                    sides[k] = None  # its ends are still connected
            if all(sd is None for sd in sides):
                break
        if any(sd is not None for sd in sides):
            return None
    labels = plabels.copy()
    fresh = np.flatnonzero(labels < 0)
    count = pcount
    if fresh.size:
        named: dict = {}
        for r in fresh.tolist():  # ascending: a new component's label in the order of its lowest row
            root = find(("N", r))
            if root[0] == "L":
                labels[r] = root[1]
            else:
                if root not in named:
                    named[root] = count
                    count += 1
                labels[r] = named[root]
    return labels, count


def _label(src: np.ndarray, tgt: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """``(labels, count)``: the weakly connected components of the car-to-car edges (scipy's numbering: in
    the order of each component's lowest row). The matrix's duplicates are not summed (connectivity only)."""
    car_e = src < n
    m = coo_matrix((np.ones(int(np.count_nonzero(car_e))), (src[car_e], tgt[car_e])), shape=(n, n))
    m.has_canonical_format = True
    count, labels = connected_components(m.tocsr(), directed=True, connection="weak")
    return labels.astype(np.int64), int(count)


class ComponentAnalysis:
    """Verdicts per component, cached by each component's canonical hash (see the module docstring).

    ``analyses`` counts the components analysed (cache misses; ``full`` of them by the general path,
    the rest in the cone rule's normal case, where every car's in-weight is W and every influence comes
    from the level directly above or from the own virtual leader: then ``L~`` is triangular with W on
    its diagonal and the verdict is the same constant for every component), ``reused`` the components
    an update found unchanged since the update before (same key), ``cache_hits`` the changed
    components whose key had been analysed before (a graph the run had visited)."""

    def __init__(self, *, k: float, b: float, W: float, dt_s: float | None = None, substeps: int = 1,
                 cache_size: int = 100_000):
        self.k, self.b, self.W, self.dt_s, self.substeps = k, b, W, dt_s, substeps
        self.cache: dict[int, ComponentVerdict] = {}
        self.cache_size = cache_size
        self._discrete: dict[tuple, tuple] = {}
        self.analyses = self.full = self.reused = self.cache_hits = self.updates = 0
        self._prev_keys = np.zeros(0, dtype=np.uint64)
        self._prev_margin, self._prev_mask = np.zeros(0), np.zeros(0, dtype=np.int64)
        self._normal: tuple | None = None
        self._state: tuple | None = None

    def _normal_const(self) -> tuple:
        """(margin, spectral radius, checks) of a component in the normal case (mu = W only), computed once."""
        if self._normal is None:
            W = self.W
            mu = np.array([W], dtype=complex)
            margin = float(gamma_roots(mu, self.k, self.b).real.max())
            checks = {"y.path_to_head": Check(True, "every car has a directed path from a head's virtual leader"),
                      "y.equal_in_weight": Check(True, f"every in-weight is W = {W:g}"),
                      "y.one_level": Check(True, "every influence comes from the level directly above (a head's "
                                           "from its virtual leader)"),
                      "y.other_sources": Check(True, "no source but cars and virtual leaders"),
                      "y.stability": Check(margin < 0, f"margin {margin:.4g} 1/s (mu = W = {W:g} only)")}
            radius = None
            if self.dt_s is not None:
                d, checks["y.discrete_stability"] = self._discrete_of(mu, ())
                radius = float(d.spectral_radius)
            self._normal = (margin, radius, checks)
        return self._normal

    def _discrete_of(self, mu: np.ndarray, cars: tuple) -> tuple:
        key = tuple(np.round(mu, 12).tolist())
        d = self._discrete.get(key)
        if d is None:
            d = self._discrete[key] = discrete_check(mu, self.k, self.b, self.dt_s, self.substeps)
        return d if d[1].holds else (d[0], Check(False, d[1].detail, cars))

    # -- one update ---------------------------------------------------------------

    def update(self, gy: Graph, layout: NodeLayout, ids: np.ndarray, levels: np.ndarray, g_y) -> Components:
        """The components of ``gy`` (node indices of ``layout``; ``ids`` the car id of each row) and their verdicts.

        On an unchanged fleet (same ids, levels and targets as the last update, ``gy`` with its per-target
        hash sums :attr:`Graph.tsum` and the equal split) only the rows whose in-edges changed are
        recomputed, and the components are found again only when a car-to-car edge was removed or joins
        two components (:meth:`_incremental`); the figures are those of the full pass."""
        self.updates += 1
        if len(self.cache) > self.cache_size:  # forget everything (the next update analyses every component)
            self.cache.clear()
            self._prev_keys = np.zeros(0, dtype=np.uint64)
        n = layout.n_cars
        ids = np.asarray(ids, dtype=np.int64)
        levels = np.asarray(levels, dtype=np.int64)
        g_yv = np.broadcast_to(np.asarray(g_y, dtype=float), (n,))
        src, tgt = gy.src, gy.tgt
        if n == 0:
            self._state = None
            self._prev_keys = np.zeros(0, dtype=np.uint64)
            self._prev_margin, self._prev_mask = np.zeros(0), np.zeros(0, dtype=np.int64)
            z = np.zeros(0, dtype=np.int64)
            return Components(z, self._prev_keys, [], z, self._prev_margin, self._prev_mask, z.astype(bool))
        inc = self._incremental(gy, layout, ids, levels, g_yv)
        if inc is None:
            inc = self._refleet(gy, layout, ids, levels, g_yv)
        if inc is None:
            rows = self._row_terms(src, tgt, gy.w, ids, levels, g_yv, n, layout)
            labels, count = _label(src, tgt, n)
        else:
            rows, labels, count = inc
        # (a graph's arrays are never written after it is made: kept, not copied)
        self._state = (src, tgt, gy.equal_split, layout, ids.copy(), levels.copy(), g_yv.copy(),
                       None if gy.tsum is None else gy.tsum[:n], rows, labels, count)
        if count == 1:  # (sums modulo 2^64, as the grouped ones)
            sums, sizes, edges = rows.c.sum(keepdims=True), np.array([n]), rows.deg.sum(keepdims=True)
        else:
            sums = _group_sums(labels, rows.c, count)
            sizes = np.bincount(labels, minlength=count)
            edges = np.bincount(labels, weights=rows.deg, minlength=count)
        keys = _mix(sums ^ _mix(sizes.astype(np.uint64) * np.uint64(1 << 32) + edges.astype(np.uint64)))
        order = np.argsort(keys, kind="stable")
        sk = keys[order]
        prev = self._prev_keys
        pos = np.minimum(np.searchsorted(prev, sk), max(prev.shape[0] - 1, 0))
        kept = prev[pos] == sk if prev.size else np.zeros(count, dtype=bool)
        self.reused += int(kept.sum())
        new = np.sort(order[~kept])
        keylist = keys.tolist()
        verdicts: list = [None] * count
        missing = []
        cache = self.cache
        for lab in new.tolist():
            v = cache.get(keylist[lab])
            if v is None:
                missing.append(lab)
            else:
                self.cache_hits += 1
                verdicts[lab] = v
        if missing:
            for lab, v in zip(missing, self._analyse_many(missing, labels, count, rows, ids, levels, g_yv, gy,
                                                          layout)):
                verdicts[lab] = v
                cache[keylist[lab]] = v
        # Per component (in key order): its margin and its failing checks as bits of CHECKS, the kept
        # components' from the last update's arrays, the new ones' from their verdicts.
        margin = np.empty(count)
        mask = np.empty(count, dtype=np.int64)
        if prev.size:
            margin[kept] = self._prev_margin[pos[kept]]
            mask[kept] = self._prev_mask[pos[kept]]
        fresh = np.flatnonzero(~kept)
        for i, lab in zip(fresh.tolist(), order[fresh].tolist()):
            v = verdicts[lab]
            margin[i] = v.margin
            mask[i] = sum(1 << CHECKS.index(name) for name in v.failing)
        self._prev_keys, self._prev_margin, self._prev_mask = sk, margin, mask
        return Components(labels, keys, _Lazy(verdicts, keylist, cache), new, margin, mask, rows.head)

    def _incremental(self, gy: Graph, layout: NodeLayout, ids, levels, g_yv):
        """``(rows, labels, count)`` of ``gy`` from the last update's when only some cars' in-edges changed
        on an unchanged fleet (None: take the full pass). A target whose hash sum :attr:`Graph.tsum` is
        unchanged kept its in-edges (a 2^-40 coincidence aside, as for the switch log) and, with the equal
        split, its weights; its levels and its sources' levels are unchanged too, so its row terms are. The
        partition changes only if a car-to-car edge into a changed row was removed or joins two components."""
        last = self._state
        if last is None:
            return None
        psrc, ptgt, p_equal, play, pids, plev, pg_y, ptsum, prows, plabels, pcount = last
        n = layout.n_cars
        if (play != layout or gy.tsum is None or ptsum is None or not (gy.equal_split and p_equal)
                or gy.tsum.shape[0] < n or not np.array_equal(ids, pids) or not np.array_equal(levels, plev)
                or not np.array_equal(g_yv, pg_y)):
            return None
        changed = np.flatnonzero(gy.tsum[:n] != ptsum)
        if changed.size == 0:
            return prows, plabels, pcount
        if changed.size > INCREMENTAL_ROWS:
            return None
        mark = np.zeros(n, dtype=bool)
        mark[changed] = True
        e = np.flatnonzero(mark[gy.tgt])
        s_new, t_new = gy.src[e], gy.tgt[e]
        terms = self._row_terms(s_new, t_new, gy.w[e], ids, levels, g_yv, n, layout, changed)
        rows = _Rows(*(a.copy() for a in prows))
        for a, b in zip(rows, terms):
            a[changed] = b
        pe = np.flatnonzero(mark[ptgt])
        ps, pt = psrc[pe], ptgt[pe]
        pc, nc = ps < n, s_new < n
        old = set(zip(ps[pc].tolist(), pt[pc].tolist()))
        new = set(zip(s_new[nc].tolist(), t_new[nc].tolist()))
        got = _follow_partition(gy.src, gy.tgt, n, plabels, pcount, old - new, new - old)
        return rows, *(got if got is not None else _label(gy.src, gy.tgt, n))

    def _row_terms(self, src, tgt, w, ids, levels, g_yv, n, layout, rows=None) -> _Rows:
        """Per car row (of ``rows``, default every row), from its in-edges among ``src -> tgt``: its part of
        its component's key (its id, level and g_y and its in-edges as id pairs with their weights, summed
        modulo 2^64), its in-edges' signature, its in-degree, and what the normal-case verdict needs
        (:meth:`_flags_of`)."""
        sel = slice(None) if rows is None else rows
        vl0 = layout.virtual_leaders.start
        car_e = src < n
        sc = np.minimum(src, n - 1)
        s_id = np.where(car_e, ids[sc], -1 - (src - n))  # a source that is no car: its kind
        s_id = np.where(src >= vl0, -(1 << 40), s_id)  # every virtual leader is its head's own: one tag
        he = _mix(_mix(_u64(s_id) * _M3 + _u64(ids[tgt])) ^ np.asarray(w, dtype=float).view(np.uint64))
        if rows is None:
            loc, m = tgt, n
        else:  # the rows' own positions (``rows`` ascending, every edge into one of them): bins of len(rows)
            loc, m = np.searchsorted(rows, tgt), rows.shape[0]
        hes = _group_sums(loc, he, m)[:m]
        deg, abnormal, head = self._flags_of(src, tgt, w, levels, n, layout, loc, m)
        return _Rows(self._own(ids[sel], levels[sel], g_yv[sel]) + hes, hes, _sig_of(src, loc, ids, n, vl0, m),
                     deg, abnormal, head)

    @staticmethod
    def _own(ids, levels, g_yv) -> np.ndarray:
        """Each car's own hash: its id, level and g_y."""
        return _mix(_u64(ids) * _M2 + _u64(levels) * _M3 + (np.ascontiguousarray(g_yv).view(np.uint64) ^ _M1))

    def _flags_of(self, src, tgt, w, levels, n, layout, loc=None, m=None) -> tuple:
        """Per car row ``(in-degree, abnormal, head)``: abnormal when an in-weight is not W, an influence
        comes from other than the level directly above (a head's from other than its virtual leader), from
        another source, or there is no in-edge. ``loc``/``m``: each edge's bin and the bins (default: the
        target rows, ``n``)."""
        if loc is None:
            loc, m = tgt, n
        W = self.W
        vl0 = layout.virtual_leaders.start
        car_e = src < n
        vl_e = (src >= vl0) & (src < layout.size)
        other_e = ~car_e & ~vl_e
        deg = np.bincount(loc, minlength=m)[:m]
        wi = np.bincount(loc, weights=w, minlength=m)[:m]
        lt = levels[tgt]
        viol = np.where(car_e, levels[np.minimum(src, n - 1)] != lt - 1, np.where(vl_e, lt != 1, True))
        abnormal = ((np.abs(wi - W) > _W_TOL * max(W, 1.0)) | (np.bincount(loc[viol], minlength=m)[:m] > 0)
                    | (np.bincount(loc[other_e], minlength=m)[:m] > 0) | (deg == 0))
        return deg, abnormal, np.bincount(loc[vl_e], minlength=m)[:m] > 0

    def _refleet(self, gy: Graph, layout: NodeLayout, ids, levels, g_yv):
        """``(rows, labels, count)`` after a fleet change (an entry or an exit: the rows moved), from the last
        update's rows paired by id (ascending on both sides; None: take the full pass). A car whose in-edges'
        signature (:attr:`_Rows.sig`) is unchanged keeps its in-edges' hashes, in-degree and flags (its
        sources are the same cars: with their levels unchanged, so are its flags; otherwise the flags of
        every row are recomputed); its own hash is recomputed (its level may have changed). The components
        are found again."""
        last = self._state
        if last is None:
            return None
        _, _, p_equal, play, pids, plev, _, _, prows, _, _ = last
        n = layout.n_cars
        if not (gy.equal_split and p_equal) or pids.shape[0] == 0 or n < 2 or pids.shape[0] < 2:
            return None
        if not (bool(np.all(ids[1:] > ids[:-1])) and bool(np.all(pids[1:] > pids[:-1]))):
            return None
        src, tgt, w = gy.src, gy.tgt, gy.w
        pos = np.minimum(np.searchsorted(pids, ids), pids.shape[0] - 1)
        matched = pids[pos] == ids
        sig = _sig_of(src, tgt, ids, n, layout.virtual_leaders.start)
        changed = np.flatnonzero(~(matched & (sig == prows.sig[pos])))
        if changed.size > INCREMENTAL_ROWS:
            return None
        hes, deg = prows.hes[pos], prows.deg[pos]
        abnormal, head = prows.abnormal[pos], prows.head[pos]
        if changed.size:
            mark = np.zeros(n, dtype=bool)
            mark[changed] = True
            e = np.flatnonzero(mark[tgt])
            terms = self._row_terms(src[e], tgt[e], w[e], ids, levels, g_yv, n, layout, changed)
            hes[changed], deg[changed] = terms.hes, terms.deg
            abnormal[changed], head[changed] = terms.abnormal, terms.head
        if not np.array_equal(levels[matched], plev[pos[matched]]):  # levels moved: every row's flags again
            deg, abnormal, head = self._flags_of(src, tgt, w, levels, n, layout)
        got = self._moved_partition(gy, n, last, pos, matched, changed)
        labels, count = got if got is not None else _label(src, tgt, n)
        return _Rows(self._own(ids, levels, g_yv) + hes, hes, sig, deg, abnormal, head), labels, count

    @staticmethod
    def _moved_partition(gy: Graph, n: int, last: tuple, pos: np.ndarray, matched: np.ndarray,
                         changed: np.ndarray):
        """The partition after a fleet change from the last one's (None: find the components): the car-to-car
        edges into the changed rows, old against new, paired by id; every car that left counts as removed
        with its edges, so its remaining neighbours in its old component must still be connected
        (:func:`_follow_partition`); then scipy's numbering again (by each component's lowest row)."""
        psrc, ptgt, *_, plabels, pcount = last
        pm = plabels.shape[0]
        row_of = np.full(pm, -1, dtype=np.int64)  # last update's row -> this one's (-1: the car left)
        row_of[pos[matched]] = np.flatnonzero(matched)
        lab = np.full(n, -1, dtype=np.int64)
        lab[matched] = plabels[pos[matched]]
        src, tgt = gy.src, gy.tgt
        mark = np.zeros(n, dtype=bool)
        mark[changed] = True
        e = np.flatnonzero(mark[tgt])
        s_new, t_new = src[e], tgt[e]
        nc = s_new < n
        new = set(zip(s_new[nc].tolist(), t_new[nc].tolist()))
        kept = changed[matched[changed]]
        markp = np.zeros(pm, dtype=bool)
        markp[pos[kept]] = True
        pe = np.flatnonzero(markp[ptgt] & (psrc < pm))
        ps, pt = row_of[psrc[pe]], row_of[ptgt[pe]]
        ok = ps >= 0  # (an edge from a car that left: its neighbours below)
        old = set(zip(ps[ok].tolist(), pt[ok].tolist()))
        removed = old - new
        gone = row_of < 0
        if gone.any():
            car_pe = psrc < pm
            ee = np.flatnonzero(car_pe & (gone[np.minimum(psrc, pm - 1)] | gone[ptgt]))
            ends = np.concatenate((row_of[psrc[ee]], row_of[ptgt[ee]]))
            ends = np.unique(ends[ends >= 0])
            prev: dict = {}
            for r, la in zip(ends.tolist(), lab[ends].tolist()):
                if la in prev:  # must still be connected to the one before it in its component (rows ascending:
                    removed.add((prev[la], r))  # mostly a neighbour across the road, a short path away)
                prev[la] = r
        got = _follow_partition(src, tgt, n, lab, pcount, removed, new - old)
        if got is None:
            return None
        labels, count = got
        if count == 1:
            return labels, 1
        low = np.full(count, n, dtype=np.int64)
        low[labels[::-1]] = np.arange(n - 1, -1, -1)  # (the last write wins: each label's lowest row)
        present = np.flatnonzero(low < n)
        order = present[np.argsort(low[present], kind="stable")]
        remap = np.empty(count, dtype=np.int64)
        remap[order] = np.arange(order.shape[0])
        return remap[labels], int(order.shape[0])

    def _analyse_many(self, labs, labels, count, terms: _Rows, ids, levels, g_yv, gy, layout) -> list:
        """The verdicts of components ``labs``: the normal case from per-component sums of the cars' flags
        (no matrix, no loop over cars), the others by :meth:`analyse_one`."""
        n = layout.n_cars
        labs_a = np.asarray(labs, dtype=np.int64)
        per = lambda x: np.bincount(labels, weights=x, minlength=count)  # noqa: E731
        size = np.bincount(labels, minlength=count)
        if count == 1:
            n_abn, n_head = np.array([terms.abnormal.sum()]), np.array([terms.head.sum()])
        else:
            n_abn, n_head = per(terms.abnormal)[labs_a], per(terms.head)[labs_a]
        if count == 1:
            top, first = np.array([levels.max()]), np.array([ids.min()])
        else:
            top = np.zeros(count, dtype=np.int64)
            np.maximum.at(top, labels, levels)
            first = np.full(count, np.iinfo(np.int64).max)
            np.minimum.at(first, labels, ids)
        gsum = per(g_yv)[labs_a]
        margin, radius, checks = self._normal_const()
        out = []
        slow = []
        for j, lab in enumerate(labs):
            self.analyses += 1
            if n_abn[j] == 0:
                out.append(ComponentVerdict(int(size[lab]), int(first[lab]), int(n_head[j]), int(top[lab]), True,
                                            (complex(self.W),), margin, bool(margin < 0 and (radius is None
                                                                                              or radius < 1.0)),
                                            radius, float(gsum[j] / size[lab]) / self.W, checks, ()))
            else:
                out.append(None)
                slow.append(j)
        for j in slow:
            self.full += 1
            lab = labs[j]
            rows = np.flatnonzero(labels == lab)
            edges = np.flatnonzero(labels[gy.tgt] == lab)
            out[j] = self.analyse_one(rows, gy.src[edges], gy.tgt[edges], gy.w[edges], ids, levels, g_yv, n, layout)
        return out

    def analyse_one(self, rows: np.ndarray, src: np.ndarray, tgt: np.ndarray, w: np.ndarray, ids: np.ndarray,
                    levels: np.ndarray, g_yv: np.ndarray, n: int, layout: NodeLayout) -> ComponentVerdict:
        """Theorem 3.1 on the component of car ``rows`` (ascending) whose in-edges are ``src -> tgt``
        (weights ``w``), by the general path: reachability, in-weights, levels, the spectrum."""
        W, k, b = self.W, self.k, self.b
        m = rows.shape[0]
        lt = np.searchsorted(rows, tgt)
        car = src < n
        vl = (src >= layout.virtual_leaders.start) & (src < layout.size)
        other = ~car & ~vl
        ls = np.searchsorted(rows, src[car])
        cid = ids[rows]
        wi = np.bincount(lt, weights=w, minlength=m)
        heads = np.unique(lt[vl])
        lv = levels[rows]
        checks: dict[str, Check] = {}
        # A path to a head: reachable from a root standing for every virtual leader of the component.
        root = m
        gs = np.concatenate([ls, np.full(heads.shape[0], root)])
        gt = np.concatenate([lt[car], heads])
        adj = coo_matrix((np.ones(gs.shape[0]), (gs, gt)), shape=(m + 1, m + 1)).tocsr()
        reach = np.zeros(m + 1, dtype=bool)
        reach[breadth_first_order(adj, root, directed=True, return_predecessors=False)] = True
        lost = cid[~reach[:m]]
        checks["y.path_to_head"] = Check(lost.size == 0, "every car has a directed path from a head's virtual "
                                         "leader" if lost.size == 0 else f"cars {fmt_list(lost.tolist())} have no "
                                         "path to a head (no virtual leader reaches them)", tuple(lost.tolist()))
        off = np.abs(wi - W) > _W_TOL * max(W, 1.0)
        checks["y.equal_in_weight"] = Check(not off.any(), f"every in-weight is W = {W:g}" if not off.any() else
                                            f"cars {fmt_list(cid[off].tolist())} have in-weights "
                                            f"{fmt_list([round(float(v), 6) for v in wi[off]])}, not W = {W:g}",
                                            tuple(cid[off].tolist()))
        bad = np.zeros(m, dtype=bool)
        bad[lt[car][lv[ls] != lv[lt[car]] - 1]] = True
        bad[lt[vl][lv[lt[vl]] != 1]] = True
        checks["y.one_level"] = Check(not bad.any(), "every influence comes from the level directly above (a head's "
                                      "from its virtual leader)" if not bad.any() else
                                      f"cars {fmt_list(cid[bad].tolist())} are influenced beyond one level",
                                      tuple(cid[bad].tolist()))
        ob = np.unique(lt[other])
        checks["y.other_sources"] = Check(ob.size == 0, "no source but cars and virtual leaders" if ob.size == 0
                                          else f"cars {fmt_list(cid[ob].tolist())} follow a node that is no car "
                                          "and no virtual leader (an obstacle or the scenario's leader)",
                                          tuple(cid[ob].tolist()))
        # The spectrum of L~: triangular in a topological order when acyclic (mu = the in-weights).
        rank = levels_from_edges(ls, lt[car], np.zeros(0, dtype=np.int64), m)
        acyclic = bool(m == 0 or rank.min() > 0)
        if acyclic:
            mu = np.unique(np.round(wi, 12)).astype(complex)
        elif m <= DENSE_CARS:
            L = np.zeros((m, m))
            np.add.at(L, (lt, lt), w)
            np.add.at(L, (lt[car], ls), -w[car])
            mu = np.unique(np.round(np.linalg.eigvals(L), 9))
        else:
            mu = np.zeros(0, dtype=complex)
        radius = None
        if mu.size:
            margin = float(gamma_roots(mu, k, b).real.max())
            checks["y.stability"] = Check(margin < 0, f"margin {margin:.4g} 1/s (largest real part of the roots of "
                                          f"lambda^2 + b mu lambda + k mu over mu of L~)",
                                          () if margin < 0 else tuple(cid.tolist()[:20]))
            if self.dt_s is not None:
                d, checks["y.discrete_stability"] = self._discrete_of(mu, tuple(cid.tolist()[:20]))
                radius = float(d.spectral_radius)
        else:
            margin = math.nan
            checks["y.stability"] = Check(True, f"not computed: a cyclic component of {m} cars (> {DENSE_CARS})")
        stable = bool(mu.size and margin < 0 and (radius is None or radius < 1.0))
        spacing = float(np.mean(g_yv[rows])) / W if m else math.nan
        return ComponentVerdict(m, int(cid[0]) if m else -1, int(heads.shape[0]), int(np.unique(lv).shape[0]),
                                acyclic, tuple(complex(z) for z in mu), margin, stable, radius, spacing, checks,
                                tuple(lost.tolist()))


class _Lazy(list):
    """The verdicts of an update, the unchanged components' fetched from the cache when first read."""

    def __init__(self, verdicts: list, keys: list, cache: dict):
        super().__init__(verdicts)
        self._keys, self._cache = keys, cache

    def __getitem__(self, i):
        v = super().__getitem__(i)
        if v is None:
            v = self._cache.get(self._keys[i])
            super().__setitem__(i, v)
        return v

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]


def predicted_positions(gy: Graph, layout: NodeLayout, node_y: np.ndarray, g_y) -> np.ndarray:
    """The equilibrium of the current fleet: every car's y given where its heads' virtual leaders are now.

    Solves ``L~ y = S y_src - g_y`` (eq. (2) at rest, every speed equal): a head (whose virtual leader
    is ``g_y / W`` ahead of it) stays where it is, a car of one head's component sits ``(l - 1) g_y / W``
    behind it. A car with no in-edge keeps its place (NaN would hide the others)."""
    n = layout.n_cars
    if n == 0:
        return np.zeros(0)
    src, tgt, w = gy.src, gy.tgt, gy.w
    car = src < n
    wi = np.bincount(tgt, weights=w, minlength=n)[:n]
    rhs = np.bincount(tgt[~car], weights=w[~car] * node_y[src[~car]], minlength=n)[:n] - np.broadcast_to(
        np.asarray(g_y, dtype=float), (n,))
    none = wi == 0
    diag = np.where(none, 1.0, wi)
    rhs = np.where(none, node_y[:n], rhs)
    rows = np.concatenate([np.arange(n), tgt[car]])
    cols = np.concatenate([np.arange(n), src[car]])
    vals = np.concatenate([diag, -w[car]])
    keep = ~np.concatenate([np.zeros(n, dtype=bool), none[tgt[car]]])
    A = csc_matrix((vals[keep], (rows[keep], cols[keep])), shape=(n, n))
    return np.asarray(spsolve(A, rhs), dtype=float).reshape(n)


def analyze_open_road(scn, init) -> dict:
    """``laneless analyze`` of an open road: Theorem 3.1 per component of the scenario's *initial* fleet.

    The cone rule on the initial state (``init``: ids, x, y, as :class:`sandbox.model.analysis.StartState`),
    each head's edge from the scenario's leader replaced by one from its own virtual leader (as the run
    does, :func:`sandbox.run.open_road.with_virtual_leaders`); every component judged as the live monitor
    judges it. The fleet changes once the run starts: the run's summary (``analysis``) judges every fleet after."""
    from sandbox.model.analysis.scenario import sensing_params
    from sandbox.model.graphs import make_graph
    from sandbox.model.sensing import sense

    n = int(init.ids.shape[0])
    layout = NodeLayout(n, 0, n)
    lw = scn.laws
    out: dict = {"scenario": scn.name, "open_road": True, "fleet": "initial", "cars": n,
                 "predicted_level_spacing_m": lw.y.g_m / lw.W,
                 "note": "the scenario's initial fleet; cars enter and leave once the run starts, and the run's "
                         "monitor judges every fleet after (summary analysis, laneless run)"}
    ca = ComponentAnalysis(k=lw.y.k, b=lw.y.b, W=lw.W, dt_s=scn.time.dt_s, substeps=scn.time.substeps)
    if n == 0:
        out.update(components=[], stable=True, assumptions_failed={})
        return out
    w_road = scn.road.width_m
    sensed = sense(np.asarray(init.x, dtype=float), np.asarray(init.y, dtype=float), np.zeros(n), np.full(n, w_road),
                   layout, sensing_params(scn))
    g = sensed.y
    src = g.src.copy()
    lead = src == layout.leader
    src[lead] = layout.virtual_leader(0) + g.tgt[lead]
    gy = make_graph(src, g.tgt, g.w, layout.size, canonical=False, equal_split=g.equal_split)
    comps = ca.update(gy, layout, init.ids, sensed.levels, lw.y.g_m)
    sizes = np.bincount(comps.labels)
    verdicts = [comps.verdicts[int(lab)] for lab in np.argsort(-sizes, kind="stable")]
    failed: dict = {}
    for v in verdicts:
        for name in v.failing:
            failed.setdefault(name, v.checks[name].detail)
    out.update(components=[v.as_dict() for v in verdicts], stable=all(v.stable for v in verdicts),
               heads=int(comps.head.sum()), assumptions_failed=failed)
    return out
