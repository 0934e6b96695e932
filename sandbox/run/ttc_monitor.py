"""Near misses: the two-dimensional time-to-collision (TTC) and deceleration-to-avoid (DRAC) of every nearby pair.

:class:`NearMissMonitor` is an observer of every run (:mod:`sandbox.run.assembly`). Every tick it computes,
with :func:`sandbox.model.ttc.pair_ttc` (bodies as the axis-aligned boxes pymunk simulates, each car its
class's size), the TTC and DRAC of every pair of cars whose centres are within the range (the larger of
``sensing.y.range_m`` and ``sensing.x.range_m``, never less than the largest body diagonal, so touching
pairs always count); a TTC above the horizon (:data:`HORIZON_S`) counts as no conflict (inf).

The pairs come from a :class:`sandbox.model.verlet.VerletPairs` list (the k-d tree with a skin that
sensing and the contact guard use, re-queried only when some car moved more than half the skin relative
to the formation) within a radius that any pair touching within the horizon must be inside: the largest
body diagonal plus the horizon times the largest possible relative speed (the sum of the two largest
deviations of a car's velocity from the mean velocity), capped at the range. In lockstep that is about a
body diagonal, so the cost stays a few per cent of the tick at 10,000 cars (docs/near-misses.md), and the
result is the exact minimum over every pair within range. Of those pairs only the ones that may touch within
the horizon on both axes reach ``pair_ttc`` (:func:`sandbox.model.ttc.horizon_reach`, a proven superset: the
others would come out inf / 0 after the horizon cut, which no figure takes), so cars abreast cost a few passes.
Read-only: nothing here changes the run.

On a ring road (docs/rings.md) the pairs across the seam are looked at too, at their arc distance: the
cars within the radius of either end are paired with the other end's, shifted by the ring's length (the
range is below half the ring, so no pair is looked at both ways round).

Recorded (on the recorded ticks and the last one): ``metrics/ttc`` holds one ``ttc_s`` and one
``drac_mps2`` per car (ascending id, as ``world/cars``): the car's smallest TTC and largest DRAC over its
pairs (inf / 0 without a conflict); ``metrics/ttc/min_s`` and ``metrics/ttc/max_drac_mps2`` the tick's
extremes as time series (``min_s`` only when some pair is in conflict).

Summary key ``near_misses``: ``min_ttc_s`` (the run's smallest TTC over every tick; None in JSON when no
pair was ever on a collision course) and ``min_ttc_at`` (tick, t_s, the midpoint ``x_m``/``y_m`` of the
two centres, the two car ids, their closing speed), ``max_drac_mps2`` / ``max_drac_at`` (over pairs not
yet touching), ``range_m`` and the definitions. ``expect.min_ttc_s`` bounds ``min_ttc_s`` from below.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from sandbox.model.extremes import extremes
from sandbox.model.ttc import PairTTC, horizon_reach, pair_sizes, pair_ttc, per_car_max, per_car_min, within_horizon
from sandbox.model.verlet import VerletPairs
from sandbox.run.guards import common_size
from sandbox.run.records import TickView
from sandbox.spec.scenario import Scenario

__all__ = ["NearMissMonitor", "largest_deviation_bound", "top_two_deviations"]

#: Conflicts further ahead in time than this are not conflicts: their TTC counts as infinite [s]
#: (SUMO's SSM device records a conflict only below its TTC threshold, 3 s by default).
HORIZON_S = 10.0

DEFINITION = {
    "ttc": "first time t >= 0 at which the two axis-aligned bodies overlap on both axes if both keep their "
           "velocities (SUMO SSM's gap / closing speed for one car behind another)",
    "horizon": "a TTC above horizon_s counts as infinite (no conflict); pairs beyond range_m are not looked at",
    "drac": "|v_rel| / (2 TTC) = closing speed^2 / (2 gap along the relative velocity) (SUMO SSM's DRAC in 1D)",
}


def largest_deviation_bound(vx: np.ndarray, vy: np.ndarray, mx: float, my: float) -> float:
    """An upper bound on ``sqrt(max((vx - mx)**2 + (vy - my)**2))`` as numpy rounds it, from four reductions:
    each rounded step is monotonic, so every ``fl(vx_i - mx)`` lies between ``fl(min - mx)`` and
    ``fl(max - mx)``, and so on up to the square root."""
    (x0, x1), (y0, y1) = extremes(vx), extremes(vy)  # (the snapshot's, remembered: sandbox.model.extremes)
    ex = max(float(x1 - mx), float(mx - x0))
    ey = max(float(y1 - my), float(my - y0))
    return math.sqrt(ex * ex + ey * ey)


def top_two_deviations(vx: np.ndarray, vy: np.ndarray, mx: float, my: float) -> float:
    """The sum of the two largest ``sqrt((vx - mx)**2 + (vy - my)**2)`` (0 for fewer than two cars), the very value
    of ``float(np.partition(dev, n - 2)[n - 2:].sum())``: the squares in place (``ex * ex + ey * ey``, the same
    roundings), the two largest of them by two ``argmax`` (the square root is monotonic, so the roots of the two
    largest squares are the two largest roots, ties included), and a two-term sum is one rounded addition
    whichever the order (numpy's starts from +0, which changes no non-negative term)."""
    n = vx.shape[0]
    if n < 2:
        return 0.0
    ex = vx - mx
    ey = vy - my
    ex *= ex
    ey *= ey
    ex += ey
    k = int(ex.argmax())
    first = float(ex[k])
    ex[k] = -np.inf
    second = float(ex[int(ex.argmax())])
    return math.sqrt(first) + math.sqrt(second)


class _Worst(NamedTuple):
    value: float
    tick: int
    t_s: float
    x_m: float
    y_m: float
    a: int
    b: int
    closing_mps: float


_SUM = np.add.reduce  # (a 1-D array's sum(), the same pass, without the method's Python layers)
_NONE = _Worst(math.inf, -1, math.nan, math.nan, math.nan, -1, -1, math.nan)
_NO_PAIRS = PairTTC(np.zeros(0), np.zeros(0))


class NearMissMonitor:
    """Observer: per-pair 2D TTC and DRAC every tick, per-car series on recorded ticks, the run's extremes."""

    def __init__(self, radius_m: float, width_m, length_m, record_every: int = 1, recorder: Any = None, *,
                 horizon_s: float = HORIZON_S, ring_length_m: float | None = None):
        self.width_m = width_m
        self.length_m = length_m
        self.radius_m = float(radius_m)
        """The range: pairs whose centres are farther apart are not looked at [m]."""
        self.horizon_s = float(horizon_s)
        self.ring_length_m = ring_length_m
        """A ring's length: pairs across the seam at their arc distance (None: a straight road)."""
        self.diagonal_m = 0.0
        self.every = max(int(record_every), 1)
        self._pairs = VerletPairs()
        self._log = getattr(recorder, "near_misses", None)
        self._scalars = getattr(recorder, "scalars", None)
        self._ids: np.ndarray | None = None
        self.min_ttc = _NONE
        self.max_drac = _Worst(0.0, -1, math.nan, math.nan, math.nan, -1, -1, math.nan)

    @classmethod
    def for_scenario(cls, scn: Scenario, recorder: Any = None) -> NearMissMonitor:
        """The monitor of a run of ``scn`` (its sensing ranges, car size and record period)."""
        radius = max(scn.sensing.y.range_m, scn.sensing.x.range_m)
        return cls(radius, scn.car.width_m, scn.car.length_m, scn.time.record_every, recorder,
                   ring_length_m=scn.road.ring_length_m)

    def _attach(self, view: TickView) -> None:
        self._ids = np.asarray(view.ids)
        world = view.world
        if world is not None and getattr(world, "car_widths_m", None) is not None:
            self.width_m, self.length_m = common_size(world.car_widths_m, world.car_lengths_m)  # vehicle classes
        self.diagonal_m = math.hypot(float(np.max(self.width_m)), float(np.max(self.length_m)))
        self.radius_m = max(self.radius_m, self.diagonal_m)

    def _candidates(self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray):
        """The pairs that can touch within the horizon (a superset from the Verlet list) and the radius they need.

        Any pair touching at ``t <= H`` has centres closer than ``diagonal + |u| H`` now, and the relative
        speed ``|u|`` of any pair is at most the sum of the two largest deviations of a car's velocity from
        the mean velocity; the radius is that, capped at the range. In lockstep it is about a body diagonal."""
        n = x.shape[0]
        mx, my = _SUM(vx) / n, _SUM(vy) / n  # (vx.mean(), bit for bit, without its Python layers)
        v = self._pairs
        if v.a is not None and v.a.size == 0 and self.ring_length_m is None:
            # No pair listed (cars in lockstep, a platoon): ``need`` then only decides whether to query afresh,
            # and twice the largest deviation bounds the two largest' sum (sqrt and rounding are monotonic), so
            # the list stands, unchanged, when it is valid and that bound is within its radius. The largest
            # deviation is bounded by the extremes' (every rounded step is monotonic: fl(vx_i - mx) lies between
            # fl(min - mx) and fl(max - mx), and so on up to the squared sum), four reductions instead of the
            # deviations' seven passes; a looser bound only sends the tick down the general path below.
            bound = min(self.radius_m, self.diagonal_m + 2.0 * largest_deviation_bound(vx, vy, mx, my) * self.horizon_s)
            if bound <= v.radius and v.valid(x, y, v.radius):
                return v.a, v.b, bound
        top2 = top_two_deviations(vx, vy, mx, my)
        need = min(self.radius_m, self.diagonal_m + top2 * self.horizon_s)
        if v.a is None or need > v.radius or not v.valid(x, y, v.radius):
            v.query(x, y, min(self.radius_m, 1.25 * need + 1.0))
        return v.a, v.b, need

    def _near(self, x, y, vx, vy, a: np.ndarray, b: np.ndarray, need: float) -> tuple[np.ndarray, np.ndarray]:
        """The candidate pairs whose centres are within ``need`` and that may touch within the horizon.

        The pairs beyond ``need`` are not looked at; of the others, those :func:`sandbox.model.ttc.horizon_reach`
        rules out on x or on y would have a TTC above the horizon or inf, which the horizon cut in
        :meth:`on_tick` makes inf with a DRAC of 0: no extreme, no per-car series and no scalar takes them, so
        leaving them out changes nothing (and the pairs kept are in the same order). The three tests are
        elementwise, so their order is free: x first (cars abreast fail it), then the distance and y on the
        pairs it keeps."""
        dx = x.take(b)
        dx -= x.take(a)  # (x[b] - x[a])
        u = vx.take(b)
        u -= vx.take(a)
        keep = horizon_reach(dx, u, pair_sizes(self.width_m, a, b), self.horizon_s).nonzero()[0]  # (flatnonzero)
        if keep.size < a.shape[0]:
            a, b, dx = a.take(keep), b.take(keep), dx.take(keep)
            if not a.size:
                return a, b
        dy = y.take(b)
        dy -= y.take(a)
        d2 = dx * dx
        d2 += dy * dy  # (dx * dx + dy * dy)
        keep = (d2 <= need * need).nonzero()[0]
        if keep.size < a.shape[0]:
            a, b, dy = a.take(keep), b.take(keep), dy.take(keep)
            if not a.size:
                return a, b
        u = vy.take(b)
        u -= vy.take(a)
        keep = horizon_reach(dy, u, pair_sizes(self.length_m, a, b), self.horizon_s).nonzero()[0]
        if keep.size < a.shape[0]:
            a, b = a.take(keep), b.take(keep)
        return a, b

    def _follow(self, view: TickView) -> None:
        """A fleet that changed (an open road, issue 22): this tick's ids and body sizes, the pair list renumbered
        (the extremes so far name car ids already)."""
        self._ids = np.asarray(view.ids)
        world = view.world
        widths = getattr(world, "car_widths_m", None) if world is not None else None
        if widths is not None and len(widths):
            self.width_m, self.length_m = common_size(world.car_widths_m, world.car_lengths_m)
        elif widths is not None:  # an empty road: a size for no car (keep the largest, a scalar)
            self.width_m, self.length_m = float(np.max(self.width_m)), float(np.max(self.length_m))
        if self._pairs.ids is None:  # never told the rows' ids: the list cannot be renumbered
            self._pairs.invalidate()
        self._pairs.follow(self._ids)

    def on_tick(self, view: TickView) -> None:
        if self._ids is None:
            self._attach(view)
        elif view.ids is not self._ids and not np.array_equal(view.ids, self._ids):
            self._follow(view)
        st = view.state
        x, y, vx, vy = st.x, st.y, st.vx, st.vy
        n = x.shape[0]
        if n >= 2:
            a, b, need = self._candidates(x, y, vx, vy)
            if a.size:
                a, b = self._near(x, y, vx, vy, a, b, need)
        else:
            a = b = np.zeros(0, dtype=np.int64)
        rows = None
        if self.ring_length_m is not None and n >= 2:
            x, y, vx, vy, a, b, rows = self._seam(x, y, vx, vy, a, b, need)
            if a.size:  # (the pairs across the seam: the same test; the others pass it again)
                keep = within_horizon(x, y, vx, vy, self.width_m, self.length_m, a, b, self.horizon_s)
                if keep.size < a.size:
                    a, b = a.take(keep), b.take(keep)
        # No pair near enough (cars in lockstep, a platoon): the empty result without the ~20 array operations.
        res = pair_ttc(x, y, vx, vy, self.width_m, self.length_m, a, b) if a.size else _NO_PAIRS
        if rows is not None:  # back from the ghost copies to the cars
            a, b = rows[a], rows[b]
        if a.size:
            late = res.ttc_s > self.horizon_s
            if late.any():
                res.ttc_s[late] = np.inf
                res.drac_mps2[late] = 0.0
        tick, t_s = view.tick, view.t_s
        finite = np.zeros(0)
        if a.size:
            k = int(np.argmin(res.ttc_s))
            if res.ttc_s[k] < self.min_ttc.value:
                self.min_ttc = self._worst(res.ttc_s[k], tick, t_s, st, a[k], b[k])
            finite = np.where(np.isfinite(res.drac_mps2), res.drac_mps2, 0.0)
            j = int(np.argmax(finite))
            if finite[j] > self.max_drac.value:
                self.max_drac = self._worst(finite[j], tick, t_s, st, a[j], b[j])
        if tick % self.every == 0 or view.last:
            if self._log is not None:
                self._log(tick, t_s, per_car_min(n, a, b, res.ttc_s), per_car_max(n, a, b, res.drac_mps2))
            if self._scalars is not None:
                values = {"ttc/max_drac_mps2": float(finite.max(initial=0.0))}
                lowest = float(res.ttc_s.min(initial=np.inf))
                if math.isfinite(lowest):
                    values["ttc/min_s"] = lowest
                self._scalars(tick, t_s, values)

    def _seam(self, x, y, vx, vy, a, b, need: float):
        """The ring's pairs across the seam added: the cars within ``need`` of the start get ghost copies one
        length ahead (rows ``n ..``), paired with the cars within ``need`` of the end. Returns the arrays with
        the copies, the pairs over them and the car row of every entry (``rows``)."""
        n, L = x.shape[0], float(self.ring_length_m)
        lo, hi = np.flatnonzero(y < need), np.flatnonzero(y >= L - need)
        rows = np.concatenate((np.arange(n), lo))
        if lo.size == 0 or hi.size == 0:
            return x, y, vx, vy, a, b, rows
        sa, sb = np.repeat(hi, lo.size), n + np.tile(np.arange(lo.size), hi.size)
        keep = hi.repeat(lo.size) != np.tile(lo, hi.size)
        sa, sb = sa[keep], sb[keep]
        xg, yg = np.concatenate((x, x[lo])), np.concatenate((y, y[lo] + L))
        dx, dy = xg[sb] - xg[sa], yg[sb] - yg[sa]
        near = dx * dx + dy * dy <= need * need
        return (xg, yg, np.concatenate((vx, vx[lo])), np.concatenate((vy, vy[lo])),
                np.concatenate((a, sa[near])), np.concatenate((b, sb[near])), rows)

    def _worst(self, value, tick, t_s, st, i, j) -> _Worst:
        """The pair ``(i, j)`` (car rows) at this tick (on a ring a pair across the seam: its midpoint the short
        way round)."""
        i, j = int(i), int(j)
        closing = math.hypot(float(st.vx[j] - st.vx[i]), float(st.vy[j] - st.vy[i]))
        y_mid = 0.5 * float(st.y[i] + st.y[j])
        if self.ring_length_m is not None and abs(float(st.y[j] - st.y[i])) > 0.5 * self.ring_length_m:
            y_mid = (y_mid + 0.5 * self.ring_length_m) % self.ring_length_m  # the short way round
        return _Worst(float(value), tick, float(t_s), 0.5 * float(st.x[i] + st.x[j]), y_mid,
                      int(self._ids[i]), int(self._ids[j]), closing)

    @staticmethod
    def _at(w: _Worst) -> dict | None:
        if w.tick < 0:
            return None
        return {"tick": w.tick, "t_s": w.t_s, "x_m": w.x_m, "y_m": w.y_m, "cars": [w.a, w.b],
                "closing_speed_mps": w.closing_mps}

    def summary(self) -> dict:
        return {"near_misses": {
            "min_ttc_s": self.min_ttc.value,
            "min_ttc_at": self._at(self.min_ttc),
            "max_drac_mps2": self.max_drac.value,
            "max_drac_at": self._at(self.max_drac),
            "range_m": self.radius_m,
            "horizon_s": self.horizon_s,
            "definition": dict(DEFINITION),
        }}
