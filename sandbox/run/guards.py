"""Reliability guards: contacts measured every tick, tunnelling stopped, interrupts honoured.

Observers of the tick loop (:class:`sandbox.run.tick.Observer`; pymunk's
arbiters are read by :mod:`sandbox.engine.arbiters`): nothing here changes
the simulation, a guard only measures it or stops it.

:class:`ContactGuard` measures, every tick and vectorised over all cars:

* contacts that begin, per kind, and the largest contact impulse (from the
  world's collision handlers, ``TickView.new_contacts``);
* the smallest gap between two car bodies and between a car body and a wall
  face. Cars are axis-aligned boxes (infinite moment), so the gap of a pair
  is the distance from their centre offset to the box of half-sizes
  (car width, car length); negative when they overlap. Candidate pairs come
  from a k-d tree over the car centres (as in sensing), never all pairs,
  kept as a Verlet list between rebuilds (:class:`GapTracker`); when no
  listed pair is close enough to be sure, the nearest centre of every car
  gives an upper bound ``u`` on the smallest gap, and any pair with gap <= u
  has centres closer than u + the car's diagonal, so one radius query over
  that bound finds the exact minimum (:func:`min_box_gap`); on a ring road the pairs across the seam
  are measured at their arc distance too (:class:`RingGapTracker`), so ``min_gap_m`` is the ring's
  smallest box gap anywhere on the loop;
* the deepest penetration, from the contact distances of every arbiter in the
  space (``pymunk.batch.get_space_arbiters``, one call);
* the cars that left the road: more than ``off_road_tol_m`` of the body past
  a wall face, or the centre outside the walled stretch of road;
* tunnelling: a car whose centre is past a wall face went through (or was
  driven into) the wall; the run stops with a :class:`SimulationFault`
  naming the tick and the cars.

The figures go to the summary's ``contacts`` section and, at recorded ticks
and at every tick where a contact begins, to the recording as
``metrics/min_gap_m``, ``metrics/min_wall_gap_m``, ``metrics/max_penetration_m``
and ``metrics/contacts`` (contacts begun so far).

:class:`InterruptGuard` turns a stop request (set from a signal handler by
the CLI) into a clean end of the run at the next tick boundary, or at once while a user's law runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from sandbox.engine.arbiters import ArbiterReader
from sandbox.model.extremes import extremes
from sandbox.model.kdtree import cKDTree
from sandbox.model.ramps import geometry, outer_lines
from sandbox.model.road import road_geometry
from sandbox.model.verlet import VerletPairs, deviation2
from sandbox.run.records import SimulationFault, TickView
from sandbox.spec.scenario import CarSpec, RoadSpec, Scenario, TimeSpec

__all__ = ["ContactGuard", "GapTracker", "InterruptGuard", "OFF_ROAD_TOL_M", "RingGapTracker", "box_gaps",
           "common_size", "min_box_gap"]

#: How far a car body may be past a wall face before it counts as off the road [m].
#: pymunk's contact solver keeps a pressed car within its collision slop (0.1 m).
OFF_ROAD_TOL_M = 0.3
_KINDS = ("car_car", "car_wall", "car_obstacle")


def box_gaps(dx: np.ndarray, dy: np.ndarray, width_m: float, length_m: float) -> np.ndarray:
    """Gap between two equal axis-aligned boxes whose centres differ by (dx, dy) [m].

    Euclidean distance between the bodies when apart; when they overlap, minus
    the smallest depth that separates them.
    """
    ox = np.abs(dx) - width_m
    oy = np.abs(dy) - length_m
    if ox.size and float(ox.max()) <= 0.0:
        # No pair apart sideways (single file): where oy > 0 the gap is hypot(0, oy) = oy = max(ox, oy), else
        # max(ox, oy) as below; the same values without the five passes (a NaN makes the test false).
        return np.maximum(ox, oy)
    apart = np.hypot(np.maximum(ox, 0.0), np.maximum(oy, 0.0))
    return np.where((ox > 0) | (oy > 0), apart, np.maximum(ox, oy))


def _pair(size, a, b):
    """The size box_gaps takes for pairs (a, b): the common size, or the mean of each pair's per-car sizes."""
    return size if np.ndim(size) == 0 else (size[a] + size[b]) / 2


def common_size(widths: np.ndarray, lengths: np.ndarray):
    """Per-car sizes, or one size when every car has the same (the same figures: a pair's mean of two equal
    sizes is that size; the cheaper common-size tests then apply)."""
    w, ln = np.asarray(widths, dtype=float), np.asarray(lengths, dtype=float)
    if w.size and w.min() == w.max() and ln.min() == ln.max():
        return float(w[0]), float(ln[0])
    return widths, lengths


def _diagonal(width_m, length_m) -> float:
    """The largest body's diagonal [m] (vehicle classes: per-car sizes)."""
    return math.hypot(float(np.max(width_m)), float(np.max(length_m)))


def min_box_gap(x: np.ndarray, y: np.ndarray, width_m, length_m) -> tuple[float, int, int]:
    """Smallest gap between any two cars and the car indices of that pair (inf, -1, -1 for < 2 cars).

    ``width_m``/``length_m`` are one size for all cars or one per car (vehicle classes).

    One k-d tree, one nearest-neighbour query and one radius query: O(N log N + close pairs).
    """
    n = x.shape[0]
    if n < 2:
        return math.inf, -1, -1
    pts = np.column_stack((x, y))
    tree = cKDTree(pts, balanced_tree=False, compact_nodes=False)
    _, nn = tree.query(pts, k=2)
    j = nn[:, 1]
    j = np.where(j == np.arange(n), nn[:, 0], j)
    rows = np.arange(n)
    upper = float(box_gaps(x - x[j], y - y[j], _pair(width_m, rows, j), _pair(length_m, rows, j)).min())
    radius = max(upper, 0.0) + _diagonal(width_m, length_m) + 1e-9
    pairs = tree.query_pairs(radius, output_type="ndarray")
    if pairs.size == 0:  # only possible through rounding: fall back on the bound's pair
        i = int(np.argmin(box_gaps(x - x[j], y - y[j], _pair(width_m, rows, j), _pair(length_m, rows, j))))
        return upper, i, int(j[i])
    a, b = pairs[:, 0], pairs[:, 1]
    g = box_gaps(x[a] - x[b], y[a] - y[b], _pair(width_m, a, b), _pair(length_m, a, b))
    k = int(np.argmin(g))
    return float(g[k]), int(pairs[k, 0]), int(pairs[k, 1])


def _one_value(v) -> bool:
    """``np.ndim(v) == 0``; a float without np.ndim's call (its ``asarray`` of a float costs ~1 us)."""
    return type(v) is float or np.ndim(v) == 0


class GapTracker:
    """The smallest car-to-car gap every tick, exact, from a Verlet list of close pairs.

    The pairs whose centres are within ``diagonal + skin_m`` are listed by a
    :class:`sandbox.model.verlet.VerletPairs` (the same list sensing uses),
    reused while the cars' displacements since it was built, net of their
    common translation (which changes no distance), stay below half the skin.
    With ``u`` the largest such displacement, every pair whose gap is at most
    ``skin_m - 2u`` is in the list, so when the list's smallest gap is within
    that bound it is the exact minimum; otherwise (cars far apart) the tracker
    falls back on :func:`min_box_gap`, and the list then reaches that far
    (``diagonal + extra + skin_m``, ``extra`` the last exact minimum, resized
    when the list is rebuilt anyway): the bound becomes ``extra + skin_m - 2u``,
    so cars that keep their distances (a platoon) cost O(N + listed pairs)
    every tick, not a k-d tree. Cost per tick: O(N + listed pairs).
    """

    def __init__(self, width_m: float, length_m: float, skin_m: float = 3.0):
        self.width_m = width_m
        self.length_m = length_m
        self.skin_m = skin_m
        self.diagonal_m = _diagonal(width_m, length_m)
        self._pairs = VerletPairs(skin_m)
        self._exact: tuple[float, np.ndarray, np.ndarray] | None = None
        self._run_of: tuple | None = None  # (a, b, their slices or themselves): _runs
        self._extra = 0.0
        """How far beyond the diagonal the pair list reaches [m]."""

    @property
    def rebuilds(self) -> int:
        """How many times the pair list was queried afresh."""
        return self._pairs.queries

    def follow(self, ids: np.ndarray, width_m, length_m) -> None:
        """A fleet that changed (an open road): the pair list follows the rows' ids (renumbered, extended with
        the entered cars' pairs at the next tick: :meth:`sandbox.model.verlet.VerletPairs.follow`) instead of
        a fresh k-d tree; no lower bound is carried across the change."""
        if self._pairs.ids is None:  # never told the rows' ids: the list cannot be renumbered
            self._pairs.invalidate()
        self._pairs.follow(ids)
        self.width_m, self.length_m = width_m, length_m
        self.diagonal_m = _diagonal(width_m, length_m)
        self._exact = None

    def lower_bound(self, x: np.ndarray, y: np.ndarray) -> float:
        """A lower bound on the smallest gap now, from the last exact value.

        No distance between two cars changes by more than twice the largest
        displacement net of the common motion, so the gap is at least the
        last exact minimum less that. Costs O(N), no pairs at all.
        """
        if self._exact is None or self._exact[1].shape != x.shape:
            return -math.inf
        m0, x0, y0 = self._exact
        return m0 - 2.0 * math.sqrt(float(deviation2(x - x0, y - y0).max()))  # (the method: np.max's wrapper costs)

    def __call__(self, x: np.ndarray, y: np.ndarray, same_x: bool = False) -> tuple[float, int, int]:
        """(smallest gap [m], car index a, car index b); (inf, -1, -1) for fewer than two cars. ``same_x``: every
        car's x is the same value (single file on one line), known to the caller."""
        if x.shape[0] < 2:
            return math.inf, -1, -1
        out = self._exact_min(x, y, same_x)
        self._exact = (out[0], x.copy(), y.copy())
        return out

    def _exact_min(self, x: np.ndarray, y: np.ndarray, same_x: bool = False) -> tuple[float, int, int]:
        # The list reaches ``extra`` beyond the diagonal: sized, whenever it is rebuilt anyway, to the last exact
        # minimum, so cars that keep their distances (a platoon, a formation far apart) are certified from the
        # list instead of a fresh k-d tree every tick.
        v = self._pairs
        radius = self.diagonal_m + self._extra
        if v.radius == radius:
            v.settle(x, y)  # (cars that entered: their pairs join the list, no k-d tree)
        # VerletPairs.valid, with the displacements kept for the bound (one pass over the cars, not two).
        moved = (float(v.moved2(x, y).max(initial=0.0))
                 if v.a is not None and v.radius == radius and v.x0.shape == x.shape else math.inf)
        if moved <= (0.5 * v.skin(radius)) ** 2:
            a, b = v.a, v.b
        else:
            if self._exact is not None:
                self._extra = max(0.0, self._exact[0])
            a, b = v.query(x, y, self.diagonal_m + self._extra)
            moved = 0.0
        bound = self._extra + self.skin_m - 2 * math.sqrt(moved)
        if a.size:
            ia, ib = self._runs(a, b)
            if same_x and _one_value(self.width_m) and _one_value(self.length_m):
                # Every dx is 0: box_gaps' ox is -width for every pair and its gaps are np.maximum(-width, oy),
                # which is oy itself when every oy is above -width (no two bodies overlapping lengthwise).
                oy = np.abs(y[ia] - y[ib]) - self.length_m
                k = int(oy.argmin())
                if oy[k] > -self.width_m:
                    if oy[k] <= bound:
                        return float(oy[k]), int(a[k]), int(b[k])
                    ia = None  # (the list cannot certify it: the fall-back below, as box_gaps' would)
            if ia is not None:
                g = box_gaps(x[ia] - x[ib], y[ia] - y[ib], _pair(self.width_m, a, b), _pair(self.length_m, a, b))
                k = int(g.argmin())  # (the method: np.argmin's wrapper costs more than the pass)
                if g[k] <= bound:
                    return float(g[k]), int(a[k]), int(b[k])
        out = min_box_gap(x, y, self.width_m, self.length_m)
        if out[0] > self._extra and math.isfinite(out[0]):
            self._extra = out[0]  # the next tick's list holds this pair (a new radius: queried afresh)
        return out


    def _runs(self, a: np.ndarray, b: np.ndarray) -> tuple:
        """``(a, b)`` as slices when the pairs are consecutive cars in order (a platoon's list: ``b = a + 1``,
        ``a`` a run of step +1 or -1), else as they are: ``x[a]`` and ``x[slice]`` are the same values in the
        same order, without the four gathers. Worked out once per list (its arrays are replaced, never
        written, when it changes)."""
        last = self._run_of
        if last is not None and last[0] is a and last[1] is b:
            return last[2]
        out = (a, b)
        m = a.shape[0]
        if m >= 2 and b.shape[0] == m:
            a0, step = int(a[0]), int(a[1]) - int(a[0])
            if step in (1, -1) and bool((a == a0 + step * np.arange(m)).all()) and bool((b == a + 1).all()):
                def run(start: int) -> slice:
                    stop = start + step * m
                    return slice(start, stop if stop >= 0 else None, step)

                out = (run(a0), run(a0 + 1))
        self._run_of = (a, b, out)
        return out


class RingGapTracker(GapTracker):
    """:class:`GapTracker` on a ring of length ``ring_length_m`` (y in ``[0, L)``, docs/rings.md): the pairs across
    the seam count at their arc distance.

    The straight gaps (the tracker's) are never below the arc gaps, and a pair across the seam whose gap
    ``g`` beats the straight minimum ``u`` has both centres within ``g + length < u + diagonal`` of the
    seam; so the cars that close to either end, one end's shifted by ``L``, are paired and measured, and the
    smaller of both minima is exact. The lower bound between exact measures holds for arc distances too (a
    car that wraps round moves by ``L``, so the bound drops and the next tick measures)."""

    def __init__(self, width_m: float, length_m: float, ring_length_m: float, skin_m: float = 3.0):
        super().__init__(width_m, length_m, skin_m)
        self.ring_length_m = float(ring_length_m)

    def _exact_min(self, x: np.ndarray, y: np.ndarray, same_x: bool = False) -> tuple[float, int, int]:
        best = super()._exact_min(x, y, same_x)
        L = self.ring_length_m
        reach = min(0.5 * L, max(best[0], 0.0) + self.diagonal_m + 1e-9)
        lo, hi = np.flatnonzero(y < reach), np.flatnonzero(y >= L - reach)
        if lo.size == 0 or hi.size == 0:
            return best
        a, b = np.repeat(hi, lo.size), np.tile(lo, hi.size)  # a few cars at each end
        keep = a != b
        a, b = a[keep], b[keep]
        g = box_gaps(x[b] - x[a], y[b] + L - y[a], _pair(self.width_m, a, b), _pair(self.length_m, a, b))
        if g.size == 0:
            return best
        k = int(np.argmin(g))
        return (float(g[k]), int(a[k]), int(b[k])) if g[k] < best[0] else best


class Extreme(NamedTuple):
    """The most extreme value of one figure in a run, when and between whom."""

    value: float
    tick: int
    a: int | str
    """Car index (gaps) or name (impulses, penetrations) of the first party; -1 or "" when none."""
    b: int | str = -1
    """The second party (a car, "wall" or an obstacle node), when there is one."""


class ContactGuard:
    """Observer measuring contacts, gaps, penetration and road departures; stops on tunnelling.

    ``recorder`` may be any recorder; when it has a ``scalars(tick, t_s, values)``
    method (``RerunRecorder``) the per-tick figures are recorded as time series.
    """

    def __init__(self, car: CarSpec, road: RoadSpec, time: TimeSpec, recorder: Any = None, *,
                 off_road_tol_m: float = OFF_ROAD_TOL_M):
        self.width_m = car.width_m
        self.length_m = car.length_m
        self._car_size = (car.width_m, car.length_m)
        self.road_width_m = road.width_m
        # Wall lines that narrow or widen (road.left / road.right); None: x = 0 and x = width_m.
        self._road = road_geometry(road.width_m, road.left, road.right) if road.left or road.right else None
        # Ramps (issue 23) widen the road on their side: their lanes' outer walls are the wall lines there.
        self._ramps = (tuple(geometry(r, road.width_m, 2.0) for r in road.ramps)
                       if getattr(road, "ramps", ()) else None)
        self.record_every = time.record_every
        self.off_road_tol_m = off_road_tol_m
        self.ring_length_m = getattr(road, "ring_length_m", None)
        """A ring's length: gaps across the seam are arc gaps (None: a straight road)."""
        self._gaps = self._tracker(car.width_m, car.length_m)
        self._scalars = getattr(recorder, "scalars", None)
        self._ids: np.ndarray | None = None
        self._changing = False
        """The fleet has changed (an open road): contacts name world ids, mapped through the world's rows."""
        self._world = None
        self._arbiters: ArbiterReader | None = None
        self._y_range: tuple[float, float] | None = None
        self.begun: Mapping[str, int] = dict.fromkeys(_KINDS, 0)
        """Contacts begun so far, per kind: the run's count (``TickView.contacts_begun``), reported here."""
        self.max_impulse = Extreme(0.0, -1, "", "")
        self.min_gap = Extreme(math.inf, -1, -1, -1)
        self.min_wall_gap = Extreme(math.inf, -1, -1)
        self.max_penetration = Extreme(0.0, -1, "", "")
        self.off_road: dict[int, int] = {}
        """Car id -> first tick it was off the road."""
        self.ticks = 0
        self._bound_misses = 0
        """Ticks in a row on which the gap's lower bound could not rule the tick out."""

    # -- per tick -------------------------------------------------------

    @classmethod
    def for_scenario(cls, scn: Scenario, recorder: Any = None, **kwargs) -> ContactGuard:
        """The guard of a run of ``scn`` (its car, road and time parts)."""
        return cls(scn.car, scn.road, scn.time, recorder, **kwargs)

    def _tracker(self, width_m, length_m) -> GapTracker:
        if self.ring_length_m is not None:
            return RingGapTracker(width_m, length_m, self.ring_length_m)
        return GapTracker(width_m, length_m)

    def _attach(self, view: TickView) -> None:
        self._ids = np.asarray(view.ids)
        world = view.world
        if world is not None and getattr(world, "car_widths_m", None) is not None:
            # Vehicle classes: each body its own size (gaps per pair, wall gaps per car).
            self.width_m, self.length_m = common_size(world.car_widths_m, world.car_lengths_m)
            self._gaps = self._tracker(self.width_m, self.length_m)
        if world is not None:
            self._arbiters = ArbiterReader(world)
            ys = [v for seg in getattr(world, "walls", ()) for v in (seg.a.y, seg.b.y)]
            self._y_range = (min(ys), max(ys)) if ys else None

    def _contact_car(self, world_id: int) -> int | str:
        """A contact's car (a world id) as a car id."""
        if not self._changing:
            return self._name(world_id)
        row = int(self._world.rows_of([world_id])[0])
        return int(self._ids[row]) if row >= 0 else f"world id {world_id} (left the road)"

    def _name(self, row: int) -> int | str:
        """Car id of a car index; -1 (a static body: a wall, or an obstacle for penetrations) is "wall"."""
        return "wall" if row < 0 else int(self._ids[row])

    def _follow(self, view: TickView) -> None:
        """A fleet that changed (an open road): the rows' ids, their body sizes, the gap list renumbered.
        The extremes so far already name car ids (:meth:`_name` at the tick they were found)."""
        ids = np.asarray(view.ids)
        world = view.world
        widths = getattr(world, "car_widths_m", None) if world is not None else None
        if widths is not None and len(widths):
            self.width_m, self.length_m = common_size(world.car_widths_m, world.car_lengths_m)
        else:  # an empty road (or one size for all): the car spec's body
            self.width_m, self.length_m = self._car_size
        if type(self._gaps) is GapTracker:  # the pair list follows the ids (no lower bound carried across)
            self._gaps.follow(ids, self.width_m, self.length_m)
        else:
            self._gaps = self._tracker(self.width_m, self.length_m)  # no lower bound carried across the change
        self._ids = ids
        self._world = world
        self._changing = True

    def on_tick(self, view: TickView) -> None:
        if self._ids is None:
            self._attach(view)
        elif view.ids is not self._ids and not np.array_equal(view.ids, self._ids):
            self._follow(view)
        tick, ids = view.tick, self._ids
        self.ticks = tick
        x, y = view.state.x, view.state.y
        hw = self.width_m / 2

        # Tunnelling: a centre past a wall face.
        lo = self._road.left_x(y) if self._road is not None else 0.0
        hi = self._road.right_x(y) if self._road is not None else self.road_width_m
        if self._ramps is not None:
            lo, hi = outer_lines(self._ramps, y, self.road_width_m)
        # One size for every car between straight walls: the extremes of x and y decide every per-car test
        # below exactly (each figure is monotonic in x), so the common case costs four reductions.
        plain = (self._road is None and self._ramps is None and _one_value(hw)
                 and x.shape[0] > 0)
        if plain:
            x_lo, x_hi = extremes(x)  # (the snapshot's, remembered: sandbox.model.extremes)
        tunnelled = False
        if not plain or x_lo < lo or x_hi > hi:
            left = x < lo
            right = x > hi
            tunnelled = bool(left.any() or right.any())
        if tunnelled:
            parts = []
            if left.any():
                where = "x < 0 m" if self._road is None else "x < the wall line at their y"
                parts.append(f"cars {ids[left][:10].tolist()} at x = {np.round(x[left][:10], 3).tolist()} m "
                             f"are past the left wall ({where})")
            if right.any():
                where = f"x > {self.road_width_m:g} m" if self._road is None else "x > the wall line at their y"
                parts.append(f"cars {ids[right][:10].tolist()} at x = {np.round(x[right][:10], 3).tolist()} m "
                             f"are past the right wall ({where})")
            for i in np.flatnonzero(left | right):
                self.off_road.setdefault(int(ids[i]), tick)
            raise SimulationFault(tick, "tunnelling: " + "; ".join(parts) + " (went through the wall or were "
                                  "driven into it)")

        # Contacts that began during the last step.
        new = view.new_contacts
        if new:
            self.begun = view.contacts_begun
        for c in new:
            if c.impulse > self.max_impulse.value:
                other = ("wall" if c.kind == "car_wall" else (f"O{c.b}" if c.kind == "car_obstacle"
                                                              else self._contact_car(c.b)))
                self.max_impulse = Extreme(float(c.impulse), tick, self._contact_car(c.a), other)

        # Gaps between cars and to the walls. The run's smallest car gap stays
        # exact: the pairs are measured whenever the gap is recorded or a
        # cheap lower bound says this tick could beat the smallest so far.
        record_now = self._scalars is not None and (tick % self.record_every == 0 or bool(new))
        # The bound only saves work when it can rule a tick out: after 8 ticks in a row where it could not (cars
        # in lockstep at their closest), it is tried every 8th tick only (the exact minimum is measured anyway).
        skip_bound = self._bound_misses >= 8 and tick % 8 != 0
        if record_now or skip_bound or self._gaps.lower_bound(x, y) <= self.min_gap.value:
            if not (record_now or skip_bound):
                self._bound_misses += 1
            gap, a, b = self._gaps(x, y, plain and x_lo == x_hi)
            if gap < self.min_gap.value:  # named by car id at once (the rows change on an open road)
                self.min_gap = Extreme(gap, tick, int(ids[a]), int(ids[b]))
        else:
            gap = math.nan
            self._bound_misses = 0
        out = False
        if plain:
            wall_gap = min(x_lo - hw - lo, hi - x_hi - hw)
            out = (wall_gap < -self.off_road_tol_m or (self._y_range is not None and (
                extremes(y)[0] < self._y_range[0] or extremes(y)[1] > self._y_range[1])))
        if not plain or wall_gap < self.min_wall_gap.value or out:
            wall = np.minimum(x - hw - lo, hi - x - hw)
            w = int(np.argmin(wall)) if wall.size else -1
            wall_gap = float(wall[w]) if wall.size else math.inf
        if wall_gap < self.min_wall_gap.value:
            self.min_wall_gap = Extreme(wall_gap, tick, int(ids[w]))

        # Cars off the road: body past a wall face, or outside the walled stretch.
        if not plain or out:
            off = wall < -self.off_road_tol_m
            if self._y_range is not None:
                off |= (y < self._y_range[0]) | (y > self._y_range[1])
        if (not plain or out) and off.any():
            for i in np.flatnonzero(off):
                self.off_road.setdefault(int(ids[i]), tick)

        # Penetration depth from every arbiter's contact distances.
        depth = self._penetration(view, tick)

        if record_now:
            values = {"max_penetration_m": depth, "contacts": float(sum(self.begun.values()))}
            if math.isfinite(gap):
                values["min_gap_m"] = gap
            if math.isfinite(wall_gap):
                values["min_wall_gap_m"] = wall_gap
            self._scalars(tick, view.t_s, values)

    def _penetration(self, view: TickView, tick: int) -> float:
        if self._arbiters is None:
            return 0.0
        deepest = self._arbiters.deepest()
        if deepest.depth_m > self.max_penetration.value:
            self.max_penetration = Extreme(deepest.depth_m, tick, self._name(deepest.row_a),
                                           self._name(deepest.row_b))
        return deepest.depth_m

    # -- results --------------------------------------------------------

    def summary(self) -> dict:
        gap, wall, imp, pen = self.min_gap, self.min_wall_gap, self.max_impulse, self.max_penetration
        begun = dict(self.begun)
        begun["total"] = sum(self.begun.values())
        return {"contacts": {
            "begun": begun,
            "max_impulse_Ns": imp.value,
            "max_impulse_at": {"tick": imp.tick, "cars": [imp.a, imp.b]} if imp.tick >= 0 else None,
            "min_gap_m": gap.value,
            "min_gap_at": ({"tick": gap.tick, "cars": [gap.a, gap.b]} if gap.tick >= 0 and gap.a >= 0 else None),
            "min_wall_gap_m": wall.value,
            "min_wall_gap_at": {"tick": wall.tick, "car": wall.a} if wall.tick >= 0 and wall.a >= 0 else None,
            "max_penetration_m": pen.value,
            "max_penetration_at": {"tick": pen.tick, "between": [pen.a, pen.b]} if pen.tick >= 0 else None,
            "cars_off_road": sorted(self.off_road),
            "off_road_since_tick": {str(k): v for k, v in sorted(self.off_road.items())},
            "off_road_tol_m": self.off_road_tol_m,
        }}


class InterruptGuard:
    """Ends the run cleanly at the next tick once :meth:`request` was called.

    A signal handler only sets a flag (a Python exception raised inside a
    pymunk callback would be swallowed); the tick loop turns it into its
    normal interrupted ending, so the recorder and summary get everything up
    to that tick.
    """

    def __init__(self) -> None:
        self.requested: str | None = None
        self.immediate = False
        """True while the run executes a user's law (``sandbox.run.tick``): the signal handler then raises
        ``KeyboardInterrupt`` at once, since the law may not return (a law that sleeps); the tick it
        interrupts had not yet acted, so the run still ends on its last whole tick."""

    def request(self, why: str = "interrupted") -> None:
        self.requested = why

    def on_tick(self, view: TickView) -> None:
        if self.requested is not None:
            raise KeyboardInterrupt(self.requested)

    def summary(self) -> dict:
        return {}
