"""Demand on an open road: sources that generate arrivals, queue them and insert cars where they fit. Pure numpy.

Not yet wired into a run (issue 22; the plan is ``docs/open-roads.md``). A caller builds one
:class:`DemandSource` per ``demand:`` entry and, every tick, (1) :meth:`DemandSource.arrive` up to the
tick's time, (2) :meth:`DemandSource.insert` against the cars near the entry, (3) adds the returned
:class:`Insertion` records as cars. :class:`Demand` does (1) and (2) for every source in order, so a car
placed by one source blocks the next source in the same tick.

**Arrivals.** A source with rate ``r`` veh/h has the mean headway ``h = 3600 / r`` s whatever its
distribution: ``poisson`` draws exponential headways (mean h, variance h^2; arrivals a Poisson process),
``uniform`` draws U(0, 2h) (mean h, variance h^2/3: the widest uniform law with mean h), ``fixed`` is h
exactly. The first arrival is one headway after ``from_s`` (for ``fixed``: at ``from_s + h``); arrivals
after ``until_s`` are not made (the window is ``from_s < t <= until_s``). Arrivals are generated lazily:
:meth:`DemandSource.arrive` makes only those up to the time asked for (headways are drawn in blocks of
:data:`BLOCK`, so a tick costs O(1) amortised; nothing is precomputed for the run).

**Random streams.** Source ``i`` of a run with seed ``s`` owns three generators,
``default_rng([s, DEMAND_STREAM, i, k])`` for k = 0 (headways), 1 (lateral positions), 2 (classes), so
adding a source, a mix or lateral slots to one source changes nothing in another, and the arrival times
of a source do not depend on its class mix or on the traffic (nothing is drawn at insertion).

**Where across the road.** With lateral slots (``x_m``, a tuple of centre positions) the car at the head
of the queue tries the slots in turn, starting after the slot used last (round robin), and takes the
first that fits. Without slots each arrival draws its centre x once, uniform over
``[x_min + w/2, x_max - w/2]`` for its class's width w, and waits for that place.

**Insertion check** (:func:`fits`). A candidate at ``(x, y_entry)`` with its class's length and width
conflicts with a car near the entry when their bodies overlap across the road
(``|dx| < (w_c + w_j) / 2``) and they are closer along the road than the law's spacing
(``|dy| < required``, :class:`Spacing`). Only the queue's head is tried (FIFO: no overtaking in a queue);
after an insertion the new car is one of the cars near the entry and the next head is tried, so several
cars may enter in one tick (a level of m slots at once).

**Counts** (:meth:`DemandSource.counts`): demanded (arrivals made), inserted, waiting (in the queue) and
the longest wait: the largest insertion time minus arrival time over the inserted cars, or the current
wait of the queue's head when that is longer (the head has waited longest: the queue is FIFO).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["BLOCK", "DEMAND_STREAM", "HEADWAYS", "Demand", "DemandCounts", "DemandSource", "DemandSpec",
           "Insertion", "NearCars", "Spacing", "fits", "fits_each", "mean_headway_s"]

#: Second entropy word of every source's generators: ``default_rng([seed, DEMAND_STREAM, i, k])`` (ASCII "dem").
DEMAND_STREAM = 0x64656D
#: Headways (and lateral positions, classes) drawn per generator call.
BLOCK = 256
#: The headway distributions, each with mean ``3600 / rate_veh_per_h``.
HEADWAYS = ("poisson", "uniform", "fixed")


@dataclass(frozen=True, kw_only=True)
class DemandSpec:
    """One source (the future ``demand:`` entry; names as issue 22 gives them)."""

    rate_veh_per_h: float
    speed_mps: float
    """Entry speed along the road [m/s]."""
    headway: str = "poisson"
    from_s: float = 0.0
    until_s: float = math.inf
    x_m: tuple[float, ...] | None = None
    """Lateral slots (car centres) [m]; None: uniform over the width."""
    vehicle_class: str | None = None
    """The one class of every car (``class``); with ``mix`` None."""
    mix: tuple[tuple[str, float], ...] | None = None
    """``(class, share)`` pairs; each arrival's class drawn with these probabilities."""

    def __post_init__(self):
        r = self.rate_veh_per_h
        if not (isinstance(r, (int, float)) and math.isfinite(r) and r >= 0):
            raise ValueError(f"rate_veh_per_h: must be a finite number >= 0 (got {r!r})")
        if self.headway not in HEADWAYS:
            raise ValueError(f"headway: must be one of {list(HEADWAYS)} (got {self.headway!r})")
        if not (math.isfinite(self.speed_mps) and self.speed_mps >= 0):
            raise ValueError(f"speed_mps: must be a finite number >= 0 (got {self.speed_mps!r})")
        if not (math.isfinite(self.from_s) and self.until_s >= self.from_s):
            raise ValueError(f"from_s, until_s: need a finite from_s <= until_s "
                             f"(got {self.from_s!r}, {self.until_s!r})")
        if (self.vehicle_class is None) == (self.mix is None):
            raise ValueError("give exactly one of class and mix")
        if self.mix is not None and (not self.mix or any(not (s >= 0 and math.isfinite(s)) for _, s in self.mix)
                                     or sum(s for _, s in self.mix) <= 0):
            raise ValueError(f"mix: shares must be finite, >= 0, with a positive sum (got {self.mix!r})")
        if self.x_m is not None and len(self.x_m) == 0:
            raise ValueError("x_m: give at least one lateral slot, or leave it out for uniform over the width")


def mean_headway_s(rate_veh_per_h: float) -> float:
    """``3600 / rate`` [s]; infinite for a zero rate."""
    return math.inf if rate_veh_per_h == 0 else 3600.0 / rate_veh_per_h


class Spacing(NamedTuple):
    """The law's own spacing along the road between a candidate and a car near the entry.

    Required centre distance ``d = gap_m + time_gap_s * v`` (v the entry speed); with ``bumper`` the gap is
    between bumpers and ``(L_c + L_j) / 2`` is added, otherwise ``d`` is centre to centre and floored at
    ``(L_c + L_j) / 2`` (bodies never overlap).
    """

    gap_m: float
    time_gap_s: float = 0.0
    bumper: bool = False
    cone_tan: float = 0.0
    """With a Y cone (``tan`` of its half angle, > 0): a car near the entry also conflicts when the candidate
    would sense it ahead, ``|dx| <= |dy| cone_tan`` and ``|dy| > level_tol_m``, closer than the spacing,
    whatever the lateral overlap: the consensus law spaces every car it senses ahead, not only the one in
    its own track. 0: lateral overlap only."""
    level_tol_m: float = 0.0
    """|dy| under which a car in the cone is level with the candidate (no spacing between them)."""

    @classmethod
    def consensus(cls, g_y_m: float, W: float, cone_deg: float | None = None, level_tol_m: float = 0.0) -> Spacing:
        """The paper's law: the level gap ``g_y / W`` centre to centre (Theorem 3.1, claim 3); with
        ``cone_deg``, against every car the candidate would sense ahead in its Y cone (:attr:`cone_tan`)."""
        tan = 0.0 if cone_deg is None else math.tan(math.radians(min(cone_deg, 179.999)) / 2)
        return cls(g_y_m / W, 0.0, False, tan, level_tol_m)

    @classmethod
    def idm(cls, s0_m: float, T_s: float) -> Spacing:
        """IDM: the desired gap ``s0 + v T`` between bumpers (IDM's ``s*`` at zero closing speed)."""
        return cls(s0_m, T_s, True)

    def required_m(self, speed_mps: float, length_m: float, other_length_m: np.ndarray) -> np.ndarray:
        half = 0.5 * (length_m + np.asarray(other_length_m, dtype=float))
        d = self.gap_m + self.time_gap_s * speed_mps
        return d + half if self.bumper else np.maximum(d, half)


class NearCars(NamedTuple):
    """The cars near the entry, as arrays (the caller picks them, e.g. ``y < entry + reach``)."""

    x_m: np.ndarray
    y_m: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray

    @classmethod
    def empty(cls) -> NearCars:
        z = np.zeros(0)
        return cls(z, z, z, z)

    def plus(self, x_m: float, y_m: float, length_m: float, width_m: float) -> NearCars:
        return NearCars(np.append(self.x_m, x_m), np.append(self.y_m, y_m), np.append(self.length_m, length_m),
                        np.append(self.width_m, width_m))


def fits_each(xs_m: np.ndarray, y_m: float, length_m: float, width_m: float, speed_mps: float, near: NearCars,
              spacing: Spacing) -> np.ndarray:
    """:func:`fits` for candidates at each of ``xs_m`` (one line across the road) at once: a bool per candidate
    (one vectorised test over candidates x cars near the entry, not one call per lateral slot)."""
    xs = np.asarray(xs_m, dtype=float)
    if near.x_m.size == 0:
        return np.ones(xs.shape[0], dtype=bool)
    adx = np.abs(near.x_m[None, :] - xs[:, None])
    lateral = adx < 0.5 * (width_m + near.width_m)
    ady = np.abs(near.y_m - y_m)
    along = ady < spacing.required_m(speed_mps, length_m, near.length_m)
    if spacing.cone_tan > 0:
        lateral |= (ady > spacing.level_tol_m) & (adx <= ady * spacing.cone_tan)
    return ~np.any(lateral & along, axis=1)


def fits(x_m: float, y_m: float, length_m: float, width_m: float, speed_mps: float, near: NearCars,
         spacing: Spacing) -> bool:
    """Whether a candidate at ``(x_m, y_m)`` conflicts with no car of ``near`` (vectorised over ``near``)."""
    if near.x_m.size == 0:
        return True
    lateral = np.abs(near.x_m - x_m) < 0.5 * (width_m + near.width_m)
    ady = np.abs(near.y_m - y_m)
    along = ady < spacing.required_m(speed_mps, length_m, near.length_m)
    if spacing.cone_tan > 0:
        lateral |= (ady > spacing.level_tol_m) & (np.abs(near.x_m - x_m) <= ady * spacing.cone_tan)
    return not bool(np.any(lateral & along))


class Insertion(NamedTuple):
    """A car the source places: where, how fast, which class, when it arrived and when it entered."""

    source: int
    class_name: str
    x_m: float
    y_m: float
    speed_mps: float
    length_m: float
    width_m: float
    arrival_s: float
    insert_s: float


class DemandCounts(NamedTuple):
    demanded: int
    inserted: int
    waiting: int
    max_wait_s: float


class _Stream:
    """A generator read in blocks: ``next()`` returns one draw, O(1) amortised."""

    def __init__(self, rng: np.random.Generator, draw):
        self._rng, self._draw, self._buf, self._k = rng, draw, np.zeros(0), 0

    def next(self):
        if self._k == self._buf.shape[0]:
            self._buf, self._k = self._draw(self._rng, BLOCK), 0
        self._k += 1
        return self._buf[self._k - 1]


class DemandSource:
    """One source's arrivals, FIFO queue and counts (see the module docstring).

    ``classes`` maps every class name the source may use to its ``(length_m, width_m)``; ``x_min_m`` and
    ``x_max_m`` are the walls at the entry line (for uniform lateral positions).
    """

    def __init__(self, spec: DemandSpec, index: int, seed: int, classes: Mapping[str, tuple[float, float]],
                 x_min_m: float, x_max_m: float, entry_y_m: float = 0.0):
        self.spec, self.index, self.entry_y_m = spec, index, entry_y_m
        names = [spec.vehicle_class] if spec.mix is None else [n for n, _ in spec.mix]
        missing = [n for n in names if n not in classes]
        if missing:
            raise ValueError(f"unknown vehicle class {missing[0]!r} (known: {sorted(classes)})")
        self._names = names
        self._sizes = [tuple(map(float, classes[n])) for n in names]
        rngs = [np.random.default_rng([seed, DEMAND_STREAM, index, k]) for k in range(3)]
        h = mean_headway_s(spec.rate_veh_per_h)
        self._h = h
        if spec.headway == "poisson":
            self._headways = _Stream(rngs[0], lambda g, n: g.exponential(h, n))
        elif spec.headway == "uniform":
            self._headways = _Stream(rngs[0], lambda g, n: g.uniform(0.0, 2.0 * h, n))
        else:
            self._headways = None
        self._unit = _Stream(rngs[1], lambda g, n: g.random(n))
        if spec.mix is None:
            self._classes = None
        else:
            p = np.array([s for _, s in spec.mix], dtype=float)
            cum = np.cumsum(p / p.sum())
            cum[-1] = 1.0
            self._classes = _Stream(rngs[2], lambda g, n: np.searchsorted(cum, g.random(n), side="right"))
        self._x_min, self._x_max = float(x_min_m), float(x_max_m)
        self._made = 0
        self._next_s = self._draw_after(spec.from_s)
        self._queue: deque[tuple[float, int, float]] = deque()
        self._slot = 0
        self._slots_x = np.zeros(0) if spec.x_m is None else np.asarray(spec.x_m, dtype=float)
        self.demanded = 0
        self.inserted = 0
        self._max_wait_s = 0.0

    def _draw_after(self, t: float) -> float:
        if math.isinf(self._h):
            return math.inf
        if self._headways is None:  # fixed: from_s + n h, without the drift of a running sum
            return self.spec.from_s + (self._made + 1) * self._h
        return t + float(self._headways.next())

    @property
    def next_arrival_s(self) -> float:
        """Time of the next arrival not yet made (inf when the window is over)."""
        return self._next_s if self._next_s <= self.spec.until_s else math.inf

    def arrive(self, t_s: float) -> int:
        """Make every arrival at or before ``t_s`` (each enters the queue); returns how many."""
        made = 0
        until = self.spec.until_s
        while self._next_s <= t_s and self._next_s <= until:
            k = 0 if self._classes is None else int(self._classes.next())
            if self.spec.x_m is None:
                w = self._sizes[k][1]
                lo, hi = self._x_min + 0.5 * w, self._x_max - 0.5 * w
                x = lo + (hi - lo) * float(self._unit.next()) if hi > lo else 0.5 * (self._x_min + self._x_max)
            else:
                x = math.nan
            self._queue.append((self._next_s, k, x))
            self._made += 1
            self._next_s = self._draw_after(self._next_s)
            made += 1
        self.demanded += made
        return made

    def insert(self, t_s: float, near: NearCars, spacing: Spacing) -> tuple[list[Insertion], NearCars]:
        """Insert from the queue's head while the head fits; returns the insertions and ``near`` with them."""
        out: list[Insertion] = []
        spec, y = self.spec, self.entry_y_m
        free: dict[int, np.ndarray] = {}
        """Per class of queue head: which lateral slots fit, against ``near`` as it grows this call (each
        insertion narrows them by its own car only: O(slots) per insertion, not O(slots x near))."""
        while self._queue:
            arrival, k, x = self._queue[0]
            length, width = self._sizes[k]
            if spec.x_m is None:
                chosen = x if fits(x, y, length, width, spec.speed_mps, near, spacing) else None
            else:
                chosen = None
                n = self._slots_x.shape[0]
                ok = free.get(k)
                if ok is None:
                    ok = free[k] = fits_each(self._slots_x, y, length, width, spec.speed_mps, near, spacing)
                if ok.any():  # the first slot that fits, counting round from the one after the last used
                    slot = (self._slot + int(np.argmax(np.roll(ok, -self._slot)))) % n
                    chosen, self._slot = spec.x_m[slot], (slot + 1) % n
            if chosen is None:
                break
            self._queue.popleft()
            self.inserted += 1
            self._max_wait_s = max(self._max_wait_s, t_s - arrival)
            out.append(Insertion(self.index, self._names[k], float(chosen), y, spec.speed_mps, length, width,
                                 arrival, t_s))
            near = near.plus(chosen, y, length, width)
            if free:  # the new car is the only change to near
                one = NearCars(np.array([chosen]), np.array([y]), np.array([length]), np.array([width]))
                for kk, okk in free.items():
                    lk, wk = self._sizes[kk]
                    okk &= fits_each(self._slots_x, y, lk, wk, spec.speed_mps, one, spacing)
        return out, near

    def counts(self, t_s: float) -> DemandCounts:
        """demanded, inserted, waiting and the longest wait at time ``t_s``."""
        head = t_s - self._queue[0][0] if self._queue else 0.0
        return DemandCounts(self.demanded, self.inserted, len(self._queue), max(self._max_wait_s, head))


class Demand:
    """Every source of a run, stepped together (sources in their listed order)."""

    def __init__(self, specs: Sequence[DemandSpec], seed: int, classes: Mapping[str, tuple[float, float]],
                 x_min_m: float, x_max_m: float, entry_y_m: float = 0.0):
        self.sources = [DemandSource(s, i, seed, classes, x_min_m, x_max_m, entry_y_m) for i, s in enumerate(specs)]

    def waiting(self, t_s: float) -> bool:
        """Make every source's arrivals up to ``t_s``; whether any car waits (else :meth:`step` at ``t_s``
        inserts nothing, and the caller need not gather the cars near the entry)."""
        for src in self.sources:
            src.arrive(t_s)
        return any(src._queue for src in self.sources)

    def step(self, t_s: float, near: NearCars, spacing: Spacing) -> list[Insertion]:
        """Arrivals up to ``t_s``, then insertions from each source against ``near`` and each other."""
        out: list[Insertion] = []
        for src in self.sources:
            src.arrive(t_s)
            placed, near = src.insert(t_s, near, spacing)
            out += placed
        return out

    def counts(self, t_s: float) -> list[DemandCounts]:
        return [s.counts(t_s) for s in self.sources]
