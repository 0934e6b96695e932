"""Sensing's pair decisions carried from tick to tick, redoing only the pairs near a decision's boundary.

Every cone decision of a candidate pair (:func:`sandbox.model.sensing.sense`: in the Y cone and range, which
car is ahead, within the X range, ahead of or level with each other, left or right) flips only when the pair's
relative position crosses a line or a circle; :func:`sandbox.model.sensing._pair_margins` lists them. At a
tick where the general code has run (:meth:`PairDelta.build`), each pair's distance to those boundaries is
split in two: ``m_x`` to the X range circle, ``m_o`` to every other boundary. With ``tau`` a quarter of the
Verlet skin:

* a pair with both at least ``tau`` is *stable*: while every car has moved less than ``tau / 2`` since that
  tick, net of the cars' common motion, no pair's relative position moved by ``tau`` (it moves by at most
  the sum of its two cars' deviations), so none of its decisions changed;
* a pair with only ``m_x`` below ``tau`` (a car right behind another at the X range: most of a formation's
  switches) has every decision but "within the X range" fixed: only its squared distance is redone, by the
  very operations of the general code, and compared with the range;
* a pair with ``m_o`` below ``tau`` has every decision redone by the general code's formulas.

The decisions are kept as whole arrays over the candidate pairs (the Y cone hits, the sign of ``dy``, each
pair's X edge kind and its directed edge), replaced (never written) when one changes, so the Y graph's reuse
test and the X edge list see the very arrays of the last tick when nothing flipped. The X edges are then the
general code's: the pairs ahead in pair order, then the pairs level with each other in pair order. The slack
of 1e-9 m on the bound is the one :class:`sandbox.model.sensing.SensingCache` uses for its own reuse.
Pure numpy; only for an equal split without occluders and with one boundary side (else the general code).
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.verlet import displacement, reference_copy

__all__ = ["EDIT_PAIRS", "FEW_SPLICE", "PairDelta", "pair_offsets"]

def pair_offsets(x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple:
    """``(dx, dy, d2)`` of the pairs ``a``, ``b``: ``x[b] - x[a]``, ``y[b] - y[a]`` and ``dx * dx + dy * dy``, by the
    operations :func:`sandbox.model.sensing.sense` uses (take, and the arithmetic in place: the same values), so
    that a decision redone here is the general code's."""
    dy = y.take(b)
    dy -= y.take(a)
    dx = x.take(b)
    dx -= x.take(a)
    d2 = dx * dx
    d2 += dy * dy
    return dx, dy, d2


#: From this many candidate pairs up, a carried tick's X edge list is edited from the last one where the X range
#: pairs alone flipped (O(flips) searches and one copy of the list); below, rebuilt from the kinds (a few passes
#: over the pairs, about as cheap at 1,000 cars: measured in the commit).
EDIT_PAIRS = 20_000

#: Up to this many flipped pairs, :meth:`PairDelta._flipped` sorts them with Python lists (less than a dozen array
#: calls cost); more, with arrays.
FEW_FLIPS = 64


def _decide(a, b, dx, dy, ady, d2, p, in_y=None, neg=None) -> tuple:
    """The general code's decisions of the pairs ``a``, ``b`` (:func:`sandbox.model.sensing.sense`, equal
    split): ``(in_y, neg, kind_if_near, near, src, tgt)``: the Y cone hits, ``dy < 0``, the X edge each pair
    gives when within the X range (0 none, 1 ahead, 2 level with each other), whether it is within the X
    range, and that edge's source and target (meaningful where the kind is not 0). ``in_y`` and ``neg``
    when already computed (the same expressions)."""
    if in_y is None:
        cos_y = math.cos(math.radians(p.y_cone_deg) / 2)
        in_y = ady * ady >= d2 * ((cos_y * cos_y) * (1 - 1e-12))
        in_y &= d2 <= p.y_range_m ** 2
        in_y &= ady > 0
        neg = dy < 0
    cos_x = math.cos(math.radians(p.x_cone_deg) / 2)
    x_r2 = p.x_range_m ** 2
    tol = p.level_tol_m
    near = d2 <= x_r2
    ahead = ady > tol
    if not (tol > 0 and tol * tol > 4.0 * (x_r2 * (cos_x * cos_x))):  # (sense's test, on every pair)
        ahead &= ady * ady >= d2 * (cos_x * cos_x) * (1 - 1e-12)
    kind = ahead.astype(np.uint8)
    right = dx > 0
    if p.x_cone_deg >= 180.0:
        beside = ady <= tol
        beside &= dx != 0
        kind[beside] = 2
    fwd = np.where(ahead, neg, right)  # the edge runs a -> b (else b -> a)
    return in_y, neg, kind, near, np.where(fwd, a, b), np.where(fwd, b, a)


def _margins(dx, ady, d2, p) -> tuple[np.ndarray, np.ndarray]:
    """``(m_x, m_o)`` of every pair: the distance to the X range circle, and to every other boundary of
    :func:`sandbox.model.sensing._pair_margins` (the same terms)."""
    d = np.sqrt(d2)
    adx = np.abs(dx)
    m_x = np.abs(d - p.x_range_m)
    m_o = np.abs(d - p.y_range_m)
    np.minimum(m_o, np.abs(ady - p.level_tol_m), out=m_o)
    if p.level_tol_m <= 0 or p.y_cone_deg >= 180.0:
        np.minimum(m_o, ady, out=m_o)
    np.minimum(m_o, np.where(ady <= p.level_tol_m, adx, np.inf), out=m_o)
    for cone in {p.y_cone_deg, p.x_cone_deg}:
        if cone >= 180.0:
            continue
        h = math.radians(cone) / 2
        np.minimum(m_o, np.abs(adx * math.cos(h) - ady * math.sin(h)), out=m_o)
    return m_x, m_o


def _rows(src: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    """``(k, 2)`` int64 rows (src, tgt): what :func:`sandbox.model.switches.edge_diff` gives for these edges."""
    out = np.empty((src.shape[0], 2), dtype=np.int64)
    out[:, 0] = src
    out[:, 1] = tgt
    return out


#: Up to this many positions taken out and put in, :func:`_splice` copies slices; more, numpy's delete and insert.
FEW_SPLICE = 64


def _splice(arr: np.ndarray, gone: np.ndarray, put: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``np.insert(np.delete(arr, gone), put, values)``, the very array, for ``gone`` strictly increasing positions
    in ``arr`` and ``put`` non-decreasing positions in ``arr`` without them (``values[i]`` goes before the
    ``put[i]``-th element left, equal positions in the order given): with few positions, one concatenate of
    ``arr``'s slices between them and the values (numpy's two functions cost ~30 us each in their Python layers
    and boolean masks over the whole array at 10,000 cars)."""
    if gone.shape[0] + put.shape[0] > FEW_SPLICE or arr.ndim != 1:
        return np.insert(np.delete(arr, gone), put, values)
    values = np.asarray(values, dtype=arr.dtype)
    g, q_all = gone.tolist(), put.tolist()
    pieces, c, j, k = [], 0, 0, len(g)
    for i, q in enumerate(q_all):
        while j < k and g[j] <= q + j:  # (the gone positions before the q-th element left)
            pieces.append(arr[c:g[j]])
            c, j = g[j] + 1, j + 1
        pieces.append(arr[c:q + j])  # (q + j: that element's position in arr)
        pieces.append(values[i:i + 1])
        c = q + j
    for at in g[j:]:
        pieces.append(arr[c:at])
        c = at + 1
    pieces.append(arr[c:])
    return np.concatenate(pieces)


class PairDelta:
    """The pair decisions of the last tick, valid while the cars stay within ``tau / 2`` of the build tick's
    positions net of the common motion (module docstring). :meth:`step` gives this tick's ``(in_y, neg)``
    and :meth:`x_pairs` the X edges of the car pairs, or :meth:`step` says None (build again)."""

    __slots__ = ("key", "x0", "y0", "lim2", "in_y", "neg", "kind", "src", "tgt", "r", "ra", "rb", "r_near",
                 "r_kind", "g", "ga", "gb", "edges", "builds", "steps", "_wait", "_backoff", "_age", "_lv",
                 "_flips", "_ab", "edits", "change", "known")

    def __init__(self) -> None:
        self.key: tuple | None = None
        self._lv: tuple | None = None
        self._flips: list | None = None
        self._ab: tuple | None = None
        self.edits = 0
        """X edge lists edited from the last one (:meth:`_edited`; for tests)."""
        self.change: tuple | None = None
        """After :meth:`x_pairs`: ``(last src, (src, tgt) put in, (src, tgt) taken out)`` when it edited the list,
        else None."""
        self.known: tuple | None = None
        """After :meth:`x_pairs`: ``(last src, edges put in, edges taken out)``, each ``(k, 2)`` int64 rows (src, tgt),
        the put in ones in the new list's order and the taken out ones in the last list's, whenever the X range
        pairs alone flipped since the last list (edited or rebuilt), else None: the switch of the car-pair edges
        (:meth:`sandbox.model.switches.SwitchLog.record`)."""
        self.builds = 0
        """Ticks whose decisions were computed in full and kept (for benchmarks)."""
        self.steps = 0
        """Ticks whose decisions were carried (for benchmarks)."""
        self._wait = self._backoff = self._age = 0

    def reset(self) -> None:
        """Forget the decisions (a fleet change: the rows are other cars)."""
        self.key = None

    def step(self, x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray, layout, p) -> tuple | None:
        """This tick's ``(in_y, neg)`` over the candidate pairs ``a``, ``b`` (the kept arrays when no decision
        changed), or None when the decisions must be computed in full."""
        key = self.key
        if key is None or key[0] is not a or key[1] is not b or key[2] != layout or key[3] != p:
            return self._invalid()
        moved2 = displacement(x, y, self.x0, self.y0)[1]
        if moved2.size and not float(moved2.max()) < self.lim2:
            return self._invalid()
        if self.r.shape[0]:  # the X range alone: the squared distance as the general code computes it
            d2 = pair_offsets(x, y, self.ra, self.rb)[2]
            near = d2 <= p.x_range_m ** 2
            flip = near ^ self.r_near
            if bool(flip.any()):
                self.r_near = near
                kind = self.kind.copy()
                # (kind[r] = where(near, r_kind, 0), written where it changes: elsewhere on r it is already, as the
                # kinds at r are where(r_near, r_kind, 0) since the build and the pairs near another boundary, g,
                # are none of r's)
                at = flip.nonzero()[0]
                on = near.take(at)
                kind[self.r.take(at)] = np.where(on, self.r_kind.take(at), np.uint8(0))
                self.kind, self.edges = kind, None
                if self._flips is not None:  # (the X range pairs flipped since the last x_pairs)
                    self._flips.append((at, on))
        if self.g.shape[0]:  # every decision of the pairs near another boundary
            ga, gb = self.ga, self.gb
            dx, dy, d2 = pair_offsets(x, y, ga, gb)
            ady = np.abs(dy)
            in_y, neg, kind, near, src, tgt = _decide(ga, gb, dx, dy, ady, d2, p)
            kind = np.where(near, kind, np.uint8(0))
            g = self.g
            if bool((in_y != self.in_y.take(g)).any()) or bool(((neg != self.neg.take(g)) & in_y).any()):
                self.in_y, self.neg = self.in_y.copy(), self.neg.copy()
                self.in_y[g], self.neg[g] = in_y, neg
            on = kind != 0
            if (bool((kind != self.kind.take(g)).any()) or bool(((src != self.src.take(g)) & on).any())
                    or bool(((tgt != self.tgt.take(g)) & on).any())):
                self.kind, self.src, self.tgt = self.kind.copy(), self.src.copy(), self.tgt.copy()
                self.kind[g], self.src[g], self.tgt[g] = kind, src, tgt
                self.edges = self._lv = self._flips = None
        self.steps += 1
        self._age += 1
        return self.in_y, self.neg

    def _invalid(self) -> None:
        if self.key is not None:  # (a set of decisions that served few ticks: wait longer before the next)
            self._backoff = 0 if self._age >= 8 else min(64, 2 * self._backoff + 1)
            self._wait = self._backoff
        self.key = None
        return None

    def x_pairs(self, levels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The car pairs' X edges ``(src, tgt)`` in the general code's order after its level filter (A5: an edge
        within a level or from the level above, ``levels[tgt] - levels[src]`` 0 or 1, the general code's test
        on each pair's edge, worked out once per levels array): the same arrays while no decision changed."""
        lv = self._lv
        flips, self._flips = self._flips, []
        self.change = self.known = None
        if lv is None or lv[0] is not levels:
            gap = levels.take(self.tgt)
            gap -= levels.take(self.src)
            lv = self._lv = (levels, gap.view(np.uint64) <= 1)
            self.edges, flips = None, None
        if self.edges is None:
            last = self._ab
            if flips is not None and len(flips) == 1 and last is not None and self.kind.shape[0] >= EDIT_PAIRS:
                self.edges = self._edited(flips[0], lv[1])
                (ns, nt), (gs, gt) = self.change[1], self.change[2]
                self.known = (last[2], _rows(ns, nt), _rows(gs, gt))
            else:
                kind = self.kind * lv[1]
                ahead, level = (kind == 1).nonzero()[0], (kind == 2).nonzero()[0]
                order = np.concatenate((ahead, level))
                self.edges = (self.src.take(order), self.tgt.take(order))
                self._ab = (ahead, level, *self.edges)
                if flips is not None and len(flips) == 1 and last is not None:
                    self.known = (last[2], *self._flipped(flips[0], lv[1]))
        return self.edges

    def _flipped(self, flip: tuple, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The car-pair edges put in and taken out by the X range pairs ``flip`` (as :meth:`_edited` finds them),
        each ``(k, 2)``: the pairs ahead in pair order, then those level with each other in pair order (the
        lists' order: the kinds and edges of every other pair, and the level filter, are the last list's)."""
        at, on = flip
        pair = self.r.take(at)  # (at rises, so do r and the pairs)
        kind, good = self.r_kind.take(at), ok.take(pair)
        src, tgt = self.src.take(pair), self.tgt.take(pair)
        if pair.shape[0] <= FEW_FLIPS:
            put: tuple = ([], [])  # (ahead, level) edges, in pair order
            out: tuple = ([], [])
            for k, o, g, s, t in zip(kind.tolist(), on.tolist(), good.tolist(), src.tolist(), tgt.tolist()):
                if k and g:  # (a flip that gives or takes an edge)
                    (put if o else out)[k - 1].append((s, t))
            return (np.array(put[0] + put[1], dtype=np.int64).reshape(-1, 2),
                    np.array(out[0] + out[1], dtype=np.int64).reshape(-1, 2))
        real = (kind != 0) & good
        ahead = kind == 1
        new = np.concatenate(((real & on & ahead).nonzero()[0], (real & on & ~ahead).nonzero()[0]))
        old = np.concatenate(((real & ~on & ahead).nonzero()[0], (real & ~on & ~ahead).nonzero()[0]))
        return _rows(src.take(new), tgt.take(new)), _rows(src.take(old), tgt.take(old))

    def _edited(self, flip: tuple, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The X edge list after the X range pairs ``flip`` (their positions in ``r`` and whether each is now
        within range) flipped, from the last list: each pair's edge taken out of or put into its block (the
        pairs ahead, then those level with each other, each in pair order), the very arrays a rebuild gives."""
        at, on = flip
        pair, kind = self.r.take(at), self.r_kind.take(at)
        real = (kind != 0) & ok.take(pair)  # (a flip that gives or takes an edge)
        pair, on, kind = pair.compress(real), on.compress(real), kind.compress(real)
        ahead, level, src, tgt = self._ab
        first = kind == 1
        a_on, a_off = pair.compress(first & on), pair.compress(first & ~on)
        b_on, b_off = pair.compress(~first & on), pair.compress(~first & ~on)
        da, db = np.searchsorted(ahead, a_off), np.searchsorted(level, b_off)  # (each there: it had an edge)
        gone = np.concatenate((da, db + ahead.shape[0]))  # (positions in the last list)
        # (positions in the blocks without the gone pairs: a_off, b_off are sorted and each in its block, so the
        # pairs of a block without them below a value are those of the block below it less those of *_off)
        ia = np.searchsorted(ahead, a_on)
        ia -= np.searchsorted(a_off, a_on)
        ib = np.searchsorted(level, b_on)
        ib -= np.searchsorted(b_off, b_on)
        put = np.concatenate((ia, ib + (ahead.shape[0] - a_off.shape[0])))  # (in the list without the gone edges)
        new = np.concatenate((a_on, b_on))
        old = np.concatenate((a_off, b_off))
        self.change = (src, (self.src.take(new), self.tgt.take(new)), (self.src.take(old), self.tgt.take(old)))
        # (np.insert(np.delete(arr, gone), put, values) each, as one copy of slices: _splice)
        src = _splice(src, gone, put, self.change[1][0])
        tgt = _splice(tgt, gone, put, self.change[1][1])
        self._ab = (_splice(ahead, da, ia, a_on), _splice(level, db, ib, b_on), src, tgt)
        self.edits += 1
        return src, tgt

    def build(self, x, y, a, b, dx, dy, ady, d2, in_y, neg, layout, p, skin_m: float) -> None:
        """Keep this tick's decisions (``dx`` ... ``neg``: the general code's arrays over the pairs ``a``, ``b``),
        unless backing off or too many pairs are near a boundary for the shortcut to pay."""
        self.key = None
        if self._wait > 0:
            self._wait -= 1
            return
        tau = 0.25 * skin_m
        m = a.shape[0]
        _, _, kind, near, src, tgt = _decide(a, b, dx, dy, ady, d2, p, in_y, neg)
        m_x, m_o = _margins(dx, ady, d2, p)
        g_mask = m_o < tau
        r_mask = m_x < tau
        r_mask &= ~g_mask
        g = g_mask.nonzero()[0]
        r = r_mask.nonzero()[0]
        if 16 * g.shape[0] > m or 2 * (r.shape[0] + g.shape[0]) > m:
            self._backoff = min(64, 2 * self._backoff + 1)
            self._wait = self._backoff
            return
        self.x0, self.y0 = reference_copy(x), reference_copy(y)
        half = 0.5 * tau - 1e-9
        self.lim2 = half * half if half > 0 else 0.0
        self.in_y, self.neg = in_y, neg
        self.r_kind = kind.take(r)
        self.r_near = near.take(r)
        self.kind = np.where(near, kind, np.uint8(0))
        self.src, self.tgt = src, tgt
        self.r, self.ra, self.rb = r, a.take(r), b.take(r)
        self.g, self.ga, self.gb = g, a.take(g), b.take(g)
        self.edges = self._lv = self._flips = self._ab = None
        self.key = (a, b, layout, p)
        self.builds += 1
        self._age = 0
