"""Traffic detectors: loops at a position and sections between two positions, per class and interval. Pure numpy.

Not yet wired into a run (issue 22; the plan is ``docs/open-roads.md``). :class:`Detectors` is fed once
per tick with the fleet as arrays (``ids``, ``y_m``, ``vy_mps``, ``class_index``, ``active``; slots of a
preallocated fleet, inactive slots ignored) and pairs each active car with its own previous sample by id
(same slot and same id is the O(cars) fast path; only cars that moved slot, entered or left go through a
sort). Between two samples a car's position, and for loops its speed, are taken as linear in time. A
car seen in one sample only (it entered or left in between) contributes nothing for that tick.

**Loop** at ``y_m`` (a line across the whole road; a laneless road has no lanes to split it by):

* a car is counted when its **front** (``y + L/2``, L its class's length) crosses ``y_m`` forwards between
  two samples (``front_prev < y_m <= front_now``); the crossing time is interpolated linearly within the
  tick, and the crossing falls in the interval that holds that time;
* its speed at the crossing is interpolated the same way; the time-mean speed of an interval is the
  arithmetic mean of the crossing speeds (NaN with no crossing);
* flow = count * 3600 / (the interval's observed duration) [veh/h];
* occupancy = the total time the cars' bodies cover the line (rear <= y_m <= front, exact for the
  piecewise-linear trajectory, split at interval boundaries) over the interval's duration. For a car at
  speed v this is L / v per car. It is a sum over cars: with cars side by side on the line it can exceed 1.

**Section** from ``from_y_m`` to ``to_y_m`` (length ``L_s``), by Edie's generalised definitions over the
space-time region ``L_s x T`` (T the interval's observed duration), on each car's **centre**:

* flow ``q = D / (L_s T)``, D the total distance the cars travel inside the section (signed along the
  road: a reversing car counts negatively);
* density ``k = TT / (L_s T)``, TT the total time the cars spend inside it;
* space-mean speed ``u = q / k = D / TT`` (NaN when nobody was inside).

Reported as veh/h, veh/km and m/s. Intervals start at the first sample's time and are ``interval_s``
long, each closed on the right (a crossing at an interval's end belongs to it); the last one ends at the
last sample (its figures are normalised by that shorter duration). The whole run is reported the same
way over [first sample, last sample].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Detectors", "LoopFigures", "LoopSpec", "SectionFigures", "SectionSpec", "inside_interval",
           "match_previous"]


class LoopSpec(NamedTuple):
    name: str
    y_m: float
    interval_s: float


class SectionSpec(NamedTuple):
    name: str
    from_y_m: float
    to_y_m: float
    interval_s: float


class LoopFigures(NamedTuple):
    """One interval (or the whole run) of a loop; ``per_class`` maps a class to ``(count, flow, mean speed,
    occupancy)`` in the same units."""

    start_s: float
    end_s: float
    count: int
    flow_veh_per_h: float
    mean_speed_mps: float
    occupancy: float
    per_class: dict[str, tuple[int, float, float, float]]


class SectionFigures(NamedTuple):
    """One interval (or the whole run) of a section; ``per_class`` maps a class to ``(flow, density, speed)``."""

    start_s: float
    end_s: float
    flow_veh_per_h: float
    density_veh_per_km: float
    mean_speed_mps: float
    per_class: dict[str, tuple[float, float, float]]


def match_previous(prev_ids: np.ndarray, prev_active: np.ndarray, ids: np.ndarray,
                   active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(now, prev)``: slot indices of the cars active in both samples, paired by id.

    Same slot and same id pair directly (O(cars)); the rest, both sides few in a fleet whose cars keep
    their slots, are paired through a sort.
    """
    if prev_ids.shape == ids.shape:
        same = active & prev_active & (ids == prev_ids)
        now_direct = np.flatnonzero(same)
        rest_now = np.flatnonzero(active & ~same)
        rest_prev = np.flatnonzero(prev_active & ~same)
    else:
        now_direct = np.zeros(0, dtype=np.int64)
        rest_now, rest_prev = np.flatnonzero(active), np.flatnonzero(prev_active)
    if rest_now.size == 0 or rest_prev.size == 0:
        return now_direct, now_direct
    order = np.argsort(prev_ids[rest_prev], kind="stable")
    sorted_ids = prev_ids[rest_prev][order]
    pos = np.searchsorted(sorted_ids, ids[rest_now])
    pos_c = np.minimum(pos, sorted_ids.size - 1)
    hit = sorted_ids[pos_c] == ids[rest_now]
    now = np.concatenate([now_direct, rest_now[hit]])
    prev = np.concatenate([now_direct, rest_prev[order[pos_c[hit]]]])
    return now, prev


def inside_interval(y0: np.ndarray, y1: np.ndarray, lo: float | np.ndarray, hi: float | np.ndarray,
                    t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """``(ta, tb)``: the times within [t0, t1] at which a point moving linearly from y0 to y1 is in [lo, hi].

    Empty where ``ta >= tb`` (a stationary point inside gets the whole tick).
    """
    dy = y1 - y0
    moving = dy != 0
    safe = np.where(moving, dy, 1.0)
    sa = (lo - y0) / safe
    sb = (hi - y0) / safe
    s_lo = np.clip(np.minimum(sa, sb), 0.0, 1.0)
    s_hi = np.clip(np.maximum(sa, sb), 0.0, 1.0)
    still_in = (y0 >= lo) & (y0 <= hi)
    s_lo = np.where(moving, s_lo, np.where(still_in, 0.0, 1.0))
    s_hi = np.where(moving, s_hi, np.where(still_in, 1.0, 0.0))
    dt = t1 - t0
    return t0 + s_lo * dt, t0 + s_hi * dt


class _Bins:
    """Growing per-interval, per-class sums of a few quantities."""

    def __init__(self, n_quantities: int, n_classes: int, interval_s: float):
        self.interval_s = interval_s
        self.data = np.zeros((8, n_quantities, n_classes))
        self.n_bins = 0

    def at(self, k: int) -> np.ndarray:
        if k >= self.data.shape[0]:
            grown = np.zeros((max(2 * self.data.shape[0], k + 1), *self.data.shape[1:]))
            grown[: self.data.shape[0]] = self.data
            self.data = grown
        self.n_bins = max(self.n_bins, k + 1)
        return self.data[k]

    def spread(self, q: int, ta: np.ndarray, tb: np.ndarray, weight: np.ndarray | None, cls: np.ndarray,
               origin: float, t0: float, t1: float) -> None:
        """Add ``weight * overlap`` (or the overlap) of each [ta, tb] with each interval the tick spans."""
        n_cls = self.data.shape[2]
        k0 = int((t0 - origin) // self.interval_s)
        k1 = max(k0, _bin_of(t1, origin, self.interval_s))
        for k in range(k0, k1 + 1):
            start = origin + k * self.interval_s
            overlap = np.clip(np.minimum(tb, start + self.interval_s) - np.maximum(ta, start), 0.0, None)
            if not overlap.any():
                continue
            w = overlap if weight is None else overlap * weight
            self.at(k)[q] += np.bincount(cls, weights=w, minlength=n_cls)


class _Loop:
    COUNT, SPEED, OCC = 0, 1, 2

    def __init__(self, spec: LoopSpec, n_classes: int):
        self.spec = spec
        self.bins = _Bins(3, n_classes, spec.interval_s)

    def accumulate(self, origin, t0, t1, y0, y1, v0, v1, cls, length):
        y_m, half = self.spec.y_m, 0.5 * length
        f0, f1 = y0 + half, y1 + half
        crossed = (f0 < y_m) & (f1 >= y_m)
        if crossed.any():
            s = (y_m - f0[crossed]) / (f1[crossed] - f0[crossed])
            tc = t0 + s * (t1 - t0)
            vc = v0[crossed] + s * (v1[crossed] - v0[crossed])
            k = _bin_of(tc, origin, self.spec.interval_s)
            c = cls[crossed]
            n_cls = self.bins.data.shape[2]
            for kk in np.unique(k):
                m = k == kk
                row = self.bins.at(int(kk))
                row[self.COUNT] += np.bincount(c[m], minlength=n_cls)
                row[self.SPEED] += np.bincount(c[m], weights=vc[m], minlength=n_cls)
        near = (np.minimum(y0, y1) - half <= y_m) & (np.maximum(y0, y1) + half >= y_m)
        if near.any():
            ta, tb = inside_interval(y0[near], y1[near], y_m - half[near], y_m + half[near], t0, t1)
            self.bins.spread(self.OCC, ta, tb, None, cls[near], origin, t0, t1)

    def figures(self, sums: np.ndarray, start: float, end: float, names) -> LoopFigures:
        dur = end - start
        count, speed, occ = sums[self.COUNT], sums[self.SPEED], sums[self.OCC]
        per = {}
        for j, name in enumerate(names):
            n = int(round(count[j]))
            per[name] = (n, _per_h(n, dur), float(speed[j] / n) if n else math.nan,
                         float(occ[j] / dur) if dur > 0 else math.nan)
        n = int(round(count.sum()))
        return LoopFigures(start, end, n, _per_h(n, dur), float(speed.sum() / n) if n else math.nan,
                           float(occ.sum() / dur) if dur > 0 else math.nan, per)


class _Section:
    DIST, TIME = 0, 1

    def __init__(self, spec: SectionSpec, n_classes: int):
        self.spec = spec
        self.bins = _Bins(2, n_classes, spec.interval_s)

    def accumulate(self, origin, t0, t1, y0, y1, v0, v1, cls, length):
        lo, hi = self.spec.from_y_m, self.spec.to_y_m
        near = (np.maximum(y0, y1) >= lo) & (np.minimum(y0, y1) <= hi)
        if not near.any():
            return
        ta, tb = inside_interval(y0[near], y1[near], lo, hi, t0, t1)
        speed = (y1[near] - y0[near]) / (t1 - t0)
        self.bins.spread(self.TIME, ta, tb, None, cls[near], origin, t0, t1)
        self.bins.spread(self.DIST, ta, tb, speed, cls[near], origin, t0, t1)

    def figures(self, sums: np.ndarray, start: float, end: float, names) -> SectionFigures:
        area = (self.spec.to_y_m - self.spec.from_y_m) * (end - start)

        def edie(d, tt):
            if area <= 0:
                return math.nan, math.nan, math.nan
            return float(d / area * 3600.0), float(tt / area * 1000.0), float(d / tt) if tt > 0 else math.nan

        per = {name: edie(sums[self.DIST][j], sums[self.TIME][j]) for j, name in enumerate(names)}
        q, k, u = edie(sums[self.DIST].sum(), sums[self.TIME].sum())
        return SectionFigures(start, end, q, k, u, per)


def _bin_of(t, origin: float, interval_s: float):
    """The interval holding time ``t``, intervals closed on the right, ``(start, end]`` (the first holds its start)."""
    k = np.maximum(np.ceil((np.asarray(t) - origin) / interval_s).astype(np.int64) - 1, 0)
    return int(k) if k.ndim == 0 else k


def _per_h(n: float, dur: float) -> float:
    return n * 3600.0 / dur if dur > 0 else math.nan


class Detectors:
    """Every loop and section of a run, fed one sample per tick (see the module docstring).

    ``class_names`` and ``class_length_m`` give each class index its name and body length [m].
    """

    _pair_by_slot = True
    """An unchanged fleet pairs each car with its own slot (no :func:`match_previous`, no gather)."""

    def __init__(self, loops: Sequence[LoopSpec], sections: Sequence[SectionSpec], class_names: Sequence[str],
                 class_length_m: Sequence[float]):
        for d in (*loops, *sections):
            if not (math.isfinite(d.interval_s) and d.interval_s > 0):
                raise ValueError(f"detector {d.name!r}: interval_s must be a finite number > 0 (got {d.interval_s!r})")
        for s in sections:
            if not (math.isfinite(s.from_y_m) and math.isfinite(s.to_y_m) and s.to_y_m > s.from_y_m):
                raise ValueError(f"detector {s.name!r}: need from_y_m < to_y_m (got {s.from_y_m!r}, {s.to_y_m!r})")
        self.names = tuple(class_names)
        self.class_length_m = np.asarray(class_length_m, dtype=float)
        self.loops = {s.name: _Loop(s, len(self.names)) for s in loops}
        self.sections = {s.name: _Section(s, len(self.names)) for s in sections}
        self._ranges = [(s.y_m, s.y_m) for s in loops] + [(s.from_y_m, s.to_y_m) for s in sections]
        self._half_max = 0.5 * float(self.class_length_m.max(initial=0.0))
        self._prev = None
        self.first_s = math.nan
        self.last_s = math.nan

    def update(self, t_s: float, ids, y_m, vy_mps, class_index, active) -> None:
        """One sample of the fleet at time ``t_s`` (later than the previous sample)."""
        ids = np.asarray(ids)
        y = np.asarray(y_m, dtype=float)
        vy = np.asarray(vy_mps, dtype=float)
        cls = np.asarray(class_index, dtype=np.int64)
        act = np.asarray(active, dtype=bool)
        if self._prev is None:
            self.first_s = t_s
        else:
            t0, p_ids, p_y, p_vy, p_act = self._prev
            if not t_s > t0:
                raise ValueError(f"detector samples must move forward in time (got {t_s!r} after {t0!r})")
            if (self._pair_by_slot and p_ids.shape == ids.shape and act.all() and p_act.all()
                    and np.array_equal(ids, p_ids)):
                y0, y1, v0, v1, c = p_y, y, p_vy, vy, cls  # every car in its own slot: no pairing, no gather
            else:
                now, prev = match_previous(p_ids, p_act, ids, act)
                y0, y1, v0, v1, c = p_y[prev], y[now], p_vy[prev], vy[now], cls[now]
            # Only the cars near a detector during the tick can add to it (the others add exact zeros, in the
            # same order): keep those, with the longest class's half length as the margin.
            near = self._near(y0, y1)
            if near is not None:
                y0, y1, v0, v1, c = y0[near], y1[near], v0[near], v1[near], c[near]
            if c.size:
                args = (self.first_s, t0, t_s, y0, y1, v0, v1, c, self.class_length_m[c])
                for d in (*self.loops.values(), *self.sections.values()):
                    d.accumulate(*args)
        self._prev = (t_s, ids.copy(), y.copy(), vy.copy(), act.copy())
        self.last_s = t_s

    def _near(self, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """Indices of the cars whose span over the tick comes within the longest half length of a detector's
        range (a superset of every car any loop or section counts); None: no detector."""
        if not self._ranges:
            return None
        lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
        keep = np.zeros(y0.shape[0], dtype=bool)
        for a, b in self._ranges:
            keep |= (hi + self._half_max >= a) & (lo - self._half_max <= b)
        return np.flatnonzero(keep)

    def _intervals(self, d) -> list:
        out = []
        n = _bin_of(self.last_s, self.first_s, d.spec.interval_s) + 1 if self.last_s > self.first_s else 0
        for k in range(n):
            start = self.first_s + k * d.spec.interval_s
            end = min(start + d.spec.interval_s, self.last_s)
            sums = d.bins.data[k] if k < d.bins.data.shape[0] else np.zeros(d.bins.data.shape[1:])
            out.append(d.figures(sums, start, end, self.names))
        return out

    def loop_intervals(self, name: str) -> list[LoopFigures]:
        return self._intervals(self.loops[name])

    def section_intervals(self, name: str) -> list[SectionFigures]:
        return self._intervals(self.sections[name])

    def loop_total(self, name: str) -> LoopFigures:
        d = self.loops[name]
        return d.figures(d.bins.data[: d.bins.n_bins].sum(axis=0), self.first_s, self.last_s, self.names)

    def section_total(self, name: str) -> SectionFigures:
        d = self.sections[name]
        return d.figures(d.bins.data[: d.bins.n_bins].sum(axis=0), self.first_s, self.last_s, self.names)
