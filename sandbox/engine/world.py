"""The pymunk world: car bodies, road walls, contacts. Engine glue, no rerun.

* Every car is a dynamic body with a box shape (``width_m`` across the road,
  ``length_m`` along it) and infinite moment, so it never rotates: the
  paper's model moves cars in X and Y independently.
* The road walls are thick segments just outside x = 0 and x = width
  (their inner faces are the wall lines), in chunks along the road. When the
  road has fewer hash cells of wall than cars they are on one kinematic body
  that never moves (infinite mass, like a static body to the solver): in the
  space's one dynamic index, rehashed each step, so a step with no static
  shape skips pymunk's second broad-phase pass, in which every car queries the
  static index (about a quarter of the step at 10,000 cars). A long road with
  few cars (a platoon of 1,000 over 18 km) keeps them static, where that pass
  is the cheaper of the two.
* Gravity 0, no damping, the baseline solver pinned for determinism, and the
  spatial hash as the space's index.
* Contacts that begin are counted by collision handlers; the callbacks only
  append to a list (they never change the simulation).
* All body states are read in one C loop and all forces written in one, over the
  cars' bodies in row order: :mod:`sandbox.engine._bodies` calls Chipmunk's own
  accessors (``cpBodySetForce``, ``cpBodyGetPosition``, ``cpBodyGetVelocity``) where
  it is built, pymunk's batch API (``pymunk.batch``, which visits every body of the
  space) where it is not; the two give the same bits (tests/run/test_graphs2_world.py).
* A fleet that changes (issue 22; not yet reachable from scenarios, see
  docs/fleet-engine.md): every car is a *slot* (a body and its box), and a
  slot is activated when a car enters (:meth:`World.enter`: placed, sized,
  added to the space) and deactivated when it leaves (:meth:`World.leave`:
  removed from the space, so it has no contacts, is sensed by nobody and
  costs nothing per step). Freed slots are reused; when none is free the
  slots double (amortised O(1) per entry). Car ids are never reused: every
  activation gets the next id. :meth:`World.read` returns the *active* cars
  only, in ascending id order (the car rows); a run whose fleet never
  changes has ids 0..n-1 equal to its rows, exactly as before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pymunk
import pymunk.batch as pb

from sandbox.model import kernels
from sandbox.model.state import WorldState

__all__ = ["CAR", "Contact", "FleetCounts", "OBSTACLE", "WALL", "World", "WorldState"]

CAR, WALL, OBSTACLE = 1, 2, 3
_CAT_CAR, _CAT_WALL, _CAT_OBSTACLE = 0b001, 0b010, 0b100
_KIND = {WALL: "car_wall", OBSTACLE: "car_obstacle", CAR: "car_car"}


class Contact(NamedTuple):
    """A contact that began during a physics step."""

    kind: str
    """car_car, car_wall or car_obstacle."""
    a: int
    """Car id of the first car (:attr:`World.ids`; equal to its row while the fleet has not changed:
    :meth:`World.rows_of` maps ids to rows)."""
    b: int
    """Car id of the second car, or -1 for a wall, obstacle index for an obstacle."""
    impulse: float
    """Contact impulse of the first step of contact [N s] (0 when separated at once)."""



class _Accessors(NamedTuple):
    """:mod:`sandbox.engine._bodies` and the addresses of the Chipmunk functions it calls (pymunk's cffi module)."""

    module: object
    set_force: int
    """``cpBodySetForce``."""
    get_position: int
    """``cpBodyGetPosition``."""
    get_velocity: int
    """``cpBodyGetVelocity``."""


def _accessors() -> _Accessors | None:
    """The compiled body accessors, or None: not built, turned off (``LANELESS_KERNELS=0``), or a pymunk whose
    functions are not declared with the signatures the C code calls them with (a cpVect of two doubles)."""
    if not kernels.ENABLED:
        return None
    try:
        from pymunk._chipmunk import ffi, lib

        from sandbox.engine import _bodies
    except ImportError:  # (not built: no compiler at install time)
        return None
    want = {"cpBodySetForce": "void(*)(struct cpBody *, struct cpVect)",
            "cpBodyGetPosition": "struct cpVect(*)(struct cpBody *)",
            "cpBodyGetVelocity": "struct cpVect(*)(struct cpBody *)"}
    try:
        fns = {name: ffi.addressof(lib, name) for name in want}
        if (ffi.sizeof("cpVect") != 16 or ffi.typeof("cpFloat") is not ffi.typeof("double")
                or any(ffi.typeof(f).cname != want[name] for name, f in fns.items())):
            return None
        return _Accessors(_bodies, *(int(ffi.cast("uintptr_t", fns[name])) for name in want))
    except (AttributeError, TypeError, ffi.error):
        return None


_ACCESSORS = _accessors()


def _address(body: pymunk.Body) -> int:
    """The address of a body's ``cpBody`` (what :mod:`sandbox.engine._bodies` takes; 0 without it)."""
    if _ACCESSORS is None:
        return 0
    from pymunk._chipmunk import ffi

    return int(ffi.cast("uintptr_t", body._body))


class _BatchCall:
    """``pymunk.batch.set_space_bodies(space, fields, buf)`` (``put``) or ``get_space_bodies`` (else), the very C
    call with the very arguments, its cffi struct made once: pymunk 7.4's functions allocate one and set its
    fields on every call (about 1 us of the 7 a write of 1,000 bodies costs). Falls back to the functions
    themselves if pymunk's internals differ."""

    __slots__ = ("space", "buf", "fields", "put", "_call")

    def __init__(self, space: pymunk.Space, buf: pb.Buffer, fields: pb.BodyFields, put: bool):
        self.space, self.buf, self.fields, self.put = space, buf, fields, put
        try:
            from pymunk._chipmunk import ffi, lib

            data = ffi.new("pmBatchedData *")
            data.fields = fields.value
            data.floatArray = buf._float_arr
            data.intArray = buf._int_arr
            fn = "pmSpaceBodySetIteratorFuncBatched" if put else "pmSpaceBodyGetIteratorFuncBatched"
            self._call = (lib.cpSpaceEachBody, space._space, ffi.addressof(lib, fn), data, buf._float_arr)
        except (ImportError, AttributeError, TypeError):  # (another pymunk: its own functions)
            self._call = None

    def __call__(self) -> None:
        call = self._call
        if call is None:
            (pb.set_space_bodies if self.put else pb.get_space_bodies)(self.space, self.fields, self.buf)
            return
        each, space, fn, data, arr = call
        if not self.put:
            each(space, fn, data)  # (appends to the buffer, as get_space_bodies)
            return
        num = arr.num  # (as set_space_bodies: the records are read from the start, the count restored)
        arr.num = 0
        each(space, fn, data)
        arr.num = num


def _checked_masses(masses: np.ndarray) -> None:
    """Every car's mass finite and > 0 (pymunk's check of a dynamic body; chipmunk aborts the process on a body
    made with an infinite one), as a ValueError naming the cars."""
    good = (masses > 0.0) & (masses < math.inf)
    if not bool(np.all(good)):
        bad = np.flatnonzero(~good)[:8]
        raise ValueError(f"World: car masses must be finite and > 0 (car indices {bad.tolist()}: "
                         f"{masses[bad].tolist()})")


def _checked_here(space: pymunk.Space, bodies: list) -> None:
    """pymunk checks every body added since its last step on that step (a dynamic body's mass in (0, inf), its
    moment > 0: four property reads a body, ~8 ms of the first tick at 10,000 cars, ~80 ms at 100,000). The
    cars' bodies had that check before they were made (:func:`_checked_masses`; their moment is infinite)
    and leave pymunk's list; anything else added stays on it."""
    pending = getattr(space, "_bodies_to_check", None)  # (pymunk 7: the set its step checks, then clears)
    if isinstance(pending, set):
        pending.difference_update(bodies)


class FleetCounts(NamedTuple):
    """How many cars the world has seen: ``entered == left + active`` at every instant."""

    entered: int
    """Activations so far, the cars present at construction included."""
    left: int
    """Deactivations so far."""
    active: int
    """Cars in the space now."""


class World:
    """Bodies and contacts of one run; the only writer of physical state.

    Car slots: slot ``s`` owns one body and its box shape, built once (at
    construction, or when the slots double) and reused by every car that
    occupies it. The active cars' rows are their ascending ids (``ids``); an
    exit only marks its row, and the rows are compacted once, on the next
    read or step (one vectorised O(n) pass on a tick with a change, beside
    the O(n) batched read every tick does anyway).
    """

    def __init__(self, x0, y0, vx0, vy0, *, car_length_m: float | np.ndarray, car_width_m: float | np.ndarray,
                 mass_kg: float | np.ndarray, road_width_m: float, y_min_m: float, y_max_m: float,
                 wall_thickness_m: float = 2.0, hash_cell_m: float | None = None):
        """``car_length_m``, ``car_width_m`` and ``mass_kg`` are one number for every car or one per
        car (in car-index order: vehicle classes). The cars get ids (and rows) 0..n-1."""
        n = len(x0)
        per_car = any(np.ndim(v) for v in (car_length_m, car_width_m, mass_kg))
        lengths = np.broadcast_to(np.asarray(car_length_m, dtype=float), (n,))
        widths = np.broadcast_to(np.asarray(car_width_m, dtype=float), (n,))
        masses = np.broadcast_to(np.asarray(mass_kg, dtype=float), (n,))
        self.mass_kg = masses.copy() if per_car else mass_kg
        #: Body sizes per car when they differ by car (None: every car ``car_width_m`` x ``car_length_m``).
        self.car_widths_m = widths.copy() if per_car else None
        self.car_lengths_m = lengths.copy() if per_car else None
        # The size and mass of a car that enters without its own: the cars' (their mean with classes).
        if not per_car:
            self._default = (float(car_width_m), float(car_length_m), float(mass_kg))
        else:
            self._default = tuple(float(np.mean(v)) if n else 1.0 for v in (widths, lengths, masses))
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.solver_mode = pymunk.space.SolverMode.BASELINE
        space.threads = 1
        cell = hash_cell_m or (max(float(lengths.max(initial=0.0)), float(widths.max(initial=0.0))) * 2.0
                               if per_car else max(car_length_m, car_width_m) * 2.0)
        if not cell > 0:  # no car at construction: the default body's size
            cell = 2.0 * max(self._default[0], self._default[1])
        self._cell = cell
        self._hash_count = max(1000, 10 * n)
        space.use_spatial_hash(cell, self._hash_count)
        self.space = space
        self._contacts: list[Contact] = []
        self._car_of: dict[pymunk.Shape, int] = {}
        self._obstacle_of: dict[pymunk.Shape, int] = {}
        # Slots: one body and shape each; per slot its size and mass, and the id of the car in it (-1: free).
        self._slot_body: list[pymunk.Body] = []
        self._slot_shape: list[pymunk.Poly] = []
        self._slot_w = np.empty(n)
        self._slot_l = np.empty(n)
        self._slot_m = np.empty(n)
        self._slot_car = np.full(n, -1, dtype=np.int64)
        self._free: list[int] = []
        self._car_filter_mask = pymunk.ShapeFilter.ALL_MASKS()
        _checked_masses(masses)
        for i in range(n):
            if per_car:
                body = pymunk.Body(float(masses[i]), math.inf)
                size = (float(widths[i]), float(lengths[i]))
            else:
                body = pymunk.Body(mass_kg, math.inf)
                size = (car_width_m, car_length_m)
            body.position = (float(x0[i]), float(y0[i]))
            body.velocity = (float(vx0[i]), float(vy0[i]))
            shape = self._box(body, size, i)
            space.add(body, shape)
            self._car_of[shape] = i
            self._slot_body.append(body)
            self._slot_shape.append(shape)
            self._slot_w[i], self._slot_l[i], self._slot_m[i] = size[0], size[1], body.mass
            self._slot_car[i] = i
        _checked_here(space, self._slot_body)
        # Rows: the active cars in ascending id order (a growable buffer; ``_dead`` marks rows that left).
        self._row_slot = np.arange(n, dtype=np.int64)
        self._row_id = np.arange(n, dtype=np.int64)
        self._row_dead = np.zeros(n, dtype=bool)
        self._n_rows = n
        self._next_id = n
        self._entered, self._left = n, 0
        self._stale = False  # rows not yet compacted / batch rows not yet remapped
        self._serial_of_body = {b.id: i for i, b in enumerate(self._slot_body)}
        self._slot_bid = np.array([b.id for b in self._slot_body], dtype=np.uintp)  # BODY_ID per slot
        self._slot_addr = np.array([_address(b) for b in self._slot_body], dtype=np.uintp)  # cpBody * per slot
        self._addrs = self._slot_addr.copy()  # (the active rows' bodies, for sandbox.engine._bodies)
        self.direct = _ACCESSORS is not None
        """Whether reads and force writes go through :mod:`sandbox.engine._bodies` (else pymunk's batch API; a
        test may set it False to compare the two)."""
        self.direct_reads = 0
        """Reads that :mod:`sandbox.engine._bodies` served (:meth:`read`; for tests)."""
        self._add_walls(road_width_m, y_min_m, y_max_m, wall_thickness_m, cell)
        for other in (CAR, WALL, OBSTACLE):
            space.on_collision(CAR, other, begin=self._on_begin, post_solve=self._on_post_solve)
        self._buf = pb.Buffer()
        self._fields = pb.BodyFields.BODY_ID | pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
        self._fields_pv = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY  # (read: the bodies known, :meth:`read`)
        self._ids = self._slot_bid.copy()
        self._rows: np.ndarray | None = None
        self._rows_span: tuple[int, int] | None = None  # (lo, hi) when the cars are batch rows lo..hi-1 in order
        self._fxy: tuple[np.ndarray, np.ndarray] | None = None  # the force views of rows lo..hi-1 (x, y)
        self._guess: np.ndarray | None = None
        self._row_ids: np.ndarray | None = None
        self._force_buf = pb.Buffer()
        self._force_writer: _BatchCall | None = None
        self._lean_read: _BatchCall | None = None
        self._last_read: tuple | None = None  # (the WorldState the last read returned, its (4, n) array)
        self.lean_reads = 0
        """Reads that took positions and velocities only (:meth:`read`; for tests)."""
        self._forces = np.zeros(0)
        self._impulse: dict[tuple[str, int, int], float] = {}

    # -- construction ------------------------------------------------------

    def _box(self, body: pymunk.Body, size: tuple[float, float], car_id: int) -> pymunk.Poly:
        shape = pymunk.Poly.create_box(body, size)
        shape.collision_type = CAR
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(group=car_id + 1, categories=_CAT_CAR, mask=self._car_filter_mask)
        return shape

    def _add_walls(self, width: float, y0: float, y1: float, r: float, cell: float) -> None:
        """Wall segments of radius ``r`` whose inner faces are x = 0 and x = width (static, or on a kinematic body
        at rest when the road has fewer hash cells of wall than cars)."""
        chunk = max(50.0, 40 * cell)
        ys = np.arange(y0, y1 + chunk, chunk)
        # Where the walls cost less (the module's docstring): static shapes make every car query the static
        # index each step (~ one hash lookup a car); shapes of a kinematic body at rest are rehashed each step
        # instead (~ one a wall cell). The trajectories are the same either way (tests/run/test_determinism.py).
        wall_cells = 2.0 * (y1 - y0) / cell
        if wall_cells <= len(self._slot_body):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            self.space.add(body)
        else:  # a long road with few cars (a platoon): the static index
            body = self.space.static_body
        self.walls: list[pymunk.Segment] = []
        for x in (-r, width + r):
            for a, b in zip(ys[:-1], ys[1:]):
                seg = pymunk.Segment(body, (x, float(a)), (x, float(b)), r)
                seg.collision_type = WALL
                seg.friction = 0.0
                seg.elasticity = 0.0
                seg.filter = pymunk.ShapeFilter(categories=_CAT_WALL)
                self.walls.append(seg)
        self.space.add(*self.walls)

    # -- a fleet that changes ----------------------------------------------

    @property
    def capacity(self) -> int:
        """Slots so far (active or free; a slot's body is built when a car first takes it)."""
        return len(self._slot_body)

    def _grow(self) -> None:
        """Double the slots (at least one). A new slot's body and box are built when a car first takes it
        (:meth:`enter`), so a doubling costs no body at once: O(1) per entry, not a spike of n bodies."""
        old = self.capacity
        new = max(1, 2 * old)
        w, ln, m = self._default
        self._slot_body.extend([None] * (new - old))
        self._slot_shape.extend([None] * (new - old))
        self._slot_w = np.concatenate((self._slot_w, np.full(new - old, w)))
        self._slot_l = np.concatenate((self._slot_l, np.full(new - old, ln)))
        self._slot_m = np.concatenate((self._slot_m, np.full(new - old, m)))
        self._slot_car = np.concatenate((self._slot_car, np.full(new - old, -1, dtype=np.int64)))
        self._slot_bid = np.concatenate((self._slot_bid, np.zeros(new - old, dtype=np.uintp)))
        self._slot_addr = np.concatenate((self._slot_addr, np.zeros(new - old, dtype=np.uintp)))
        self._free.extend(range(new - 1, old - 1, -1))  # lowest slot first
        self._follow_hash()

    def _follow_hash(self) -> None:
        """The hash's cell count follows the cars on the road, about 10 cells a car as at construction
        (rebuilt at a slot doubling, and when the cars reach twice the count's: O(n) once per doubling,
        amortised O(1)). A count that followed the slots (twice the cars after a doubling) made pymunk's
        step about 25 % slower at 10,000 cars."""
        cars = self._entered - self._left + 1
        if 10 * cars > self._hash_count:
            self._hash_count = 10 * cars
            self.space.use_spatial_hash(self._cell, self._hash_count)

    def enter(self, x_m: float, y_m: float, vx_mps: float, vy_mps: float, *, width_m: float | None = None,
              length_m: float | None = None, mass_kg: float | None = None) -> int:
        """A car enters: a free slot's body placed at (x, y) with that velocity, sized and weighed
        (default: the mean of the cars at construction), added to the space. Returns its new id.

        O(1) amortised: a slot is reused when one is free, the slots double otherwise; its box is
        rebuilt only when the slot's last car had another size.
        """
        w = float(width_m) if width_m is not None else self._default[0]
        ln = float(length_m) if length_m is not None else self._default[1]
        m = float(mass_kg) if mass_kg is not None else self._default[2]
        if not (0 < w < math.inf and 0 < ln < math.inf and 0 < m < math.inf):
            raise ValueError(f"World.enter: width, length and mass must be finite and > 0 (got {w}, {ln}, {m})")
        if not all(math.isfinite(v) for v in (x_m, y_m, vx_mps, vy_mps)):
            raise ValueError(f"World.enter: position and velocity must be finite (got {x_m}, {y_m}, {vx_mps}, "
                             f"{vy_mps})")
        if not self._free:
            self._grow()
        slot = self._free.pop()
        car_id = self._next_id
        self._next_id += 1
        body = self._slot_body[slot]
        if body is None:  # a slot's first car: its body and box now
            body = self._slot_body[slot] = pymunk.Body(m, math.inf)
            self._slot_shape[slot] = shape = self._box(body, (w, ln), car_id)
            self._slot_w[slot], self._slot_l[slot] = w, ln
            self._slot_bid[slot] = body.id
            self._slot_addr[slot] = _address(body)
        elif w != self._slot_w[slot] or ln != self._slot_l[slot]:
            self._slot_shape[slot].body = None  # the slot's last box leaves its body (else body.shapes keeps it)
            shape = self._box(body, (w, ln), car_id)
            self._slot_shape[slot] = shape
            self._slot_w[slot], self._slot_l[slot] = w, ln
        else:
            shape = self._slot_shape[slot]
            shape.filter = pymunk.ShapeFilter(group=car_id + 1, categories=_CAT_CAR, mask=self._car_filter_mask)
        body.mass = m
        self._slot_m[slot] = m
        body.position = (float(x_m), float(y_m))
        body.velocity = (float(vx_mps), float(vy_mps))
        body.force = (0.0, 0.0)
        self.space.add(body, shape)
        self._car_of[shape] = car_id
        self._serial_of_body[body.id] = car_id
        self._slot_car[slot] = car_id
        self._append_row(slot, car_id)
        self._entered += 1
        self._stale = True
        if 5 * (self._entered - self._left) > self._hash_count:
            self._follow_hash()
        return car_id

    def _append_row(self, slot: int, car_id: int) -> None:
        k = self._n_rows
        if k == self._row_slot.shape[0]:
            size = max(1, 2 * k)
            self._row_slot = np.resize(self._row_slot, size)
            self._row_id = np.resize(self._row_id, size)
            self._row_dead = np.resize(self._row_dead, size)
        self._row_slot[k], self._row_id[k], self._row_dead[k] = slot, car_id, False
        self._n_rows = k + 1

    def leave(self, car_id: int) -> None:
        """Car ``car_id`` leaves: its body and box leave the space (no contacts, no sensing, no cost
        per step) and its slot is free for a later car, which gets a new id. O(1) on the Python side
        (its row is only marked; rows are compacted on the next read or step); pymunk's own removal
        scans its body array (C, a few microseconds at 10,000 cars: benchmarks/fleet_engine.py)."""
        k = int(np.searchsorted(self._row_id[: self._n_rows], car_id))
        if k >= self._n_rows or self._row_id[k] != car_id or self._row_dead[k]:
            raise KeyError(f"World.leave: car {car_id} is not on the road")
        slot = int(self._row_slot[k])
        body, shape = self._slot_body[slot], self._slot_shape[slot]
        self.space.remove(body, shape)
        del self._car_of[shape]
        del self._serial_of_body[body.id]
        self._slot_car[slot] = -1
        self._row_dead[k] = True
        self._free.append(slot)
        self._left += 1
        self._stale = True

    def counts(self) -> FleetCounts:
        """Cars entered, left and active (``entered == left + active``)."""
        return FleetCounts(self._entered, self._left, self._entered - self._left)

    def sync(self) -> None:
        """Compact the rows now (after entries and exits): ``car_widths_m``, ``car_lengths_m`` and ``mass_kg``
        are then the active rows'. Reads and steps do this themselves."""
        self._sync()

    def _sync(self) -> None:
        """Compact the rows after entries and exits (once per tick with a change)."""
        if not self._stale:
            return
        k = self._n_rows
        keep = np.flatnonzero(~self._row_dead[:k])
        m = keep.shape[0]
        self._row_slot[:m] = self._row_slot[keep]
        self._row_id[:m] = self._row_id[keep]
        self._row_dead[:m] = False
        self._n_rows = m
        slots = self._row_slot[:m]
        self._ids = self._slot_bid[slots]
        self._addrs = self._slot_addr[slots]
        self.mass_kg = self._slot_m[slots]  # fancy indexing: fresh arrays
        self.car_widths_m = self._slot_w[slots]
        self.car_lengths_m = self._slot_l[slots]
        # Where each row's body was in the last batch output (-1: entered since): the row map's guess.
        guess = np.full(m, -1, dtype=np.int64)
        if self._rows is not None:
            mapped = keep < self._rows.shape[0]
            guess[mapped] = self._rows[keep[mapped]]
        self._guess = guess
        self._rows = None
        self._stale = False

    @property
    def n(self) -> int:
        """Active cars."""
        return self._entered - self._left

    @property
    def ids(self) -> np.ndarray:
        """Ids of the active cars, ascending: row r of :meth:`read` is car ``ids[r]``."""
        self._sync()
        return self._row_id[: self._n_rows].copy()

    def rows_of(self, car_ids) -> np.ndarray:
        """Rows of active car ids (-1 for an id not on the road)."""
        self._sync()
        ids = self._row_id[: self._n_rows]
        q = np.asarray(car_ids, dtype=np.int64)
        r = np.searchsorted(ids, q)
        rc = np.minimum(r, max(ids.shape[0] - 1, 0))
        ok = (r < ids.shape[0]) & (ids[rc] == q) if ids.shape[0] else np.zeros(q.shape, dtype=bool)
        return np.where(ok, r, -1)

    def car_of_body(self, body_id: int) -> int:
        """Car id of a body's ``BODY_ID`` (batch output), -1 for the static body or a parked slot."""
        return self._serial_of_body.get(int(body_id), -1)

    @property
    def bodies(self) -> list[pymunk.Body]:
        """The active cars' bodies, in row order."""
        self._sync()
        return [self._slot_body[s] for s in self._row_slot[: self._n_rows]]

    # -- contacts ----------------------------------------------------------

    def _pair(self, arbiter: pymunk.Arbiter) -> tuple[str, int, int]:
        sa, sb = arbiter.shapes
        a = self._car_of.get(sa, -1)
        if sb.collision_type == CAR:
            b = self._car_of.get(sb, -1)
        elif sb.collision_type == OBSTACLE:
            b = self._obstacle_of.get(sb, -1)
        else:
            b = -1
        return _KIND[sb.collision_type], a, b

    def _on_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        self._contacts.append(Contact(*self._pair(arbiter), 0.0))

    def _on_post_solve(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        key = self._pair(arbiter)
        impulse = float(arbiter.total_impulse.length)
        if impulse > self._impulse.get(key, 0.0):
            self._impulse[key] = impulse

    def drain_contacts(self) -> list[Contact]:
        """Contacts begun since the last call, with the largest impulse seen
        on that pair since then (append-only log, emptied here). Cars are named by id."""
        out = [c._replace(impulse=self._impulse.get(c[:3], 0.0)) for c in self._contacts]
        self._contacts = []
        self._impulse.clear()
        return out

    # -- state -------------------------------------------------------------

    def read(self) -> WorldState:
        """Positions and velocities of the active cars, in row (ascending id) order, in one C loop (or one batched
        read)."""
        self._sync()
        acc = _ACCESSORS
        if self.direct and acc is not None:
            v = np.empty((4, self._n_rows))
            if acc.module.get_states(acc.get_position, acc.get_velocity, self._addrs, v):
                self.direct_reads += 1
                st = WorldState(v[0], v[1], v[2], v[3])
                self._last_read = (st, v)
                return st
        buf = self._buf
        buf.clear()
        if self._rows is not None:
            # Since the row map the bodies changed only if their count did: cars enter and leave through this
            # class (the map is then dropped: _sync), and other code adds static shapes only (obstacles, ramp
            # walls), which can only make space.static_body appear in the output or leave it. So with the
            # same count the same bodies come in the same order: positions and velocities only, no BODY_ID.
            lean = self._lean_read
            if lean is None or lean.space is not self.space:
                lean = self._lean_read = _BatchCall(self.space, buf, self._fields_pv, False)
            lean()
            vals = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 4)
            if vals.shape[0] == self._row_ids.shape[0]:
                self.lean_reads += 1
                span = self._rows_span
                v = (vals[span[0]:span[1]] if span is not None else vals[self._rows]).T.copy()
                st = WorldState(v[0], v[1], v[2], v[3])
                self._last_read = (st, v)
                return st
            buf.clear()
        pb.get_space_bodies(self.space, self._fields, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        vals = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 4)
        rows = self._row_map(ids)
        span = self._rows_span
        # One gather (a slice when the cars are one run of batch rows) and one copy; rows x, y, vx, vy contiguous.
        v = (vals[span[0]:span[1]] if span is not None else vals[rows]).T.copy()
        st = WorldState(v[0], v[1], v[2], v[3])
        self._last_read = (st, v)
        return st

    def block_of(self, state: WorldState) -> np.ndarray | None:
        """The ``(4, n)`` array whose rows are ``state``'s x, y, vx, vy when ``state`` is the very object the last
        :meth:`read` returned (its four arrays are that array's rows), else None."""
        last = self._last_read
        return last[1] if last is not None and last[0] is state else None

    def _row_map(self, ids: np.ndarray) -> np.ndarray:
        """Rows of the batch output holding the active cars in row order (recomputed only when the
        output's bodies or their order change: an entry, an exit, a static body appearing).

        The output lists every body of the space, ``space.static_body`` included when static shapes
        exist (FACTS.md), in pymunk's order, which a removal permutes; rows are matched by
        ``BODY_ID`` with one sorted search (vectorised, O(n log n) in C, on a change only)."""
        if (self._rows is None or self._row_ids is None or self._row_ids.shape != ids.shape
                or not bool((self._row_ids == ids).all())):  # (np.array_equal, without its wrapper)
            rows = self._match(ids)
            assert rows.shape[0] == self._ids.shape[0] and np.array_equal(ids[rows], self._ids), \
                "a car body is missing from the space"
            self._rows = rows
            self._row_ids = ids.copy()
            if self._forces.shape[0] != ids.shape[0] * 2:
                self._forces = np.zeros(ids.shape[0] * 2)
                self._force_buf = pb.Buffer()
                self._force_buf.set_float_buf(self._forces)
            else:
                self._forces[:] = 0.0  # rows of no car stay zero until the next change (World.step)
            k = rows.shape[0]
            self._rows_span = ((int(rows[0]), int(rows[0]) + k)
                               if k and np.array_equal(rows, np.arange(rows[0], rows[0] + k)) else None)
            f, span = self._forces.reshape(-1, 2), self._rows_span  # (the cars' force columns as views, made once)
            self._fxy = None if span is None else (f[span[0]:span[1], 0], f[span[0]:span[1], 1])
        return self._rows

    def _match(self, ids: np.ndarray) -> np.ndarray:
        """Batch row of every active car's body. After entries and exits most bodies are where they
        were (pymunk appends a body it adds and moves its last body into a removed one's place), so the
        last rows are checked first (vectorised) and only the bodies that moved are looked up."""
        guess = self._guess if self._guess is not None and self._guess.shape == self._ids.shape else None
        if guess is not None and ids.shape[0]:
            g = np.clip(guess, 0, ids.shape[0] - 1)
            ok = (guess >= 0) & (ids[g] == self._ids)
            bad = np.flatnonzero(~ok)
            if bad.shape[0] <= 64:
                rows = g.copy()
                if bad.shape[0]:
                    claimed = np.zeros(ids.shape[0], dtype=bool)
                    claimed[g[ok]] = True
                    free = np.flatnonzero(~claimed)
                    where = dict(zip(ids[free].tolist(), free.tolist()))
                    rows[bad] = [where.get(b, 0) for b in self._ids[bad].tolist()]
                self._guess = None
                return rows
        self._guess = None
        if not ids.shape[0]:
            return np.zeros(0, dtype=np.int64)
        order = np.argsort(ids, kind="stable")
        at = np.minimum(np.searchsorted(ids, self._ids, sorter=order), ids.shape[0] - 1)
        return order[at].astype(np.int64)

    def step(self, ax: np.ndarray, ay: np.ndarray, dt_s: float, substeps: int) -> None:
        """Apply force = mass x acceleration (each car's own mass) and advance one control period.

        ``ax``, ``ay`` are per active car, in row order. pymunk clears ``Body.force``
        after every step, so the same control force is written again before each
        of the ``substeps`` physics steps.
        """
        acc = _ACCESSORS
        if self.direct and acc is not None:
            if self._stale:
                self._sync()
            m = self.mass_kg
            if type(m) is not float and type(m) is not np.ndarray:
                m = float(m)
            put, fn, bodies, space = acc.module.set_forces, acc.set_force, self._addrs, self.space
            if put(fn, bodies, ax, ay, m):  # (False, nothing written: inputs of another kind; the batch write below)
                if substeps == 1:
                    space.step(dt_s)
                    return
                h = dt_s / substeps
                space.step(h)
                for _ in range(substeps - 1):
                    put(fn, bodies, ax, ay, m)
                    space.step(h)
                return
        if self._stale or self._rows is None:
            self._sync()
            self._row_map(self._current_ids())
        fxy = self._fxy
        if fxy is not None:  # the cars are one run of batch rows (the usual case): views, no gathers
            np.multiply(ax, self.mass_kg, out=fxy[0])
            np.multiply(ay, self.mass_kg, out=fxy[1])
        else:
            # Rows of no car (the static body, obstacles, parked slots) keep the zero written when the row
            # map was made.
            rows, f = self._rows, self._forces.reshape(-1, 2)
            f[rows, 0] = self.mass_kg * ax
            f[rows, 1] = self.mass_kg * ay
        space, write = self.space, self._writer()
        if substeps == 1:
            write()
            space.step(dt_s)
            return
        h = dt_s / substeps
        for _ in range(substeps):
            write()
            space.step(h)

    def _writer(self) -> _BatchCall:
        """The force write of the current force buffer (made again when the row map makes a new buffer)."""
        w = self._force_writer
        if w is None or w.buf is not self._force_buf or w.space is not self.space:
            w = self._force_writer = _BatchCall(self.space, self._force_buf, pb.BodyFields.FORCE, True)
        return w

    def _current_ids(self) -> np.ndarray:
        buf = pb.Buffer()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, buf)
        return np.frombuffer(buf.int_buf(), dtype=np.uintp).copy()
