"""The pymunk world: car bodies, road walls, contacts. Engine glue, no rerun.

* Every car is a dynamic body with a box shape (``width_m`` across the road,
  ``length_m`` along it) and infinite moment, so it never rotates: the
  paper's model moves cars in X and Y independently.
* The road walls are thick static segments just outside x = 0 and x = width
  (their inner faces are the wall lines), in chunks along the road.
* Gravity 0, no damping, the baseline solver pinned for determinism, and the
  spatial hash as the space's index.
* Contacts that begin are counted by collision handlers; the callbacks only
  append to a list (they never change the simulation).
* All body states are read in one batched call and all forces written in one
  (``pymunk.batch``), so the per-tick cost does not grow with Python loops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pymunk
import pymunk.batch as pb

from sandbox.model.state import WorldState

__all__ = ["CAR", "Contact", "OBSTACLE", "WALL", "World", "WorldState"]

CAR, WALL, OBSTACLE = 1, 2, 3
_CAT_CAR, _CAT_WALL, _CAT_OBSTACLE = 0b001, 0b010, 0b100
_KIND = {WALL: "car_wall", OBSTACLE: "car_obstacle", CAR: "car_car"}


class Contact(NamedTuple):
    """A contact that began during a physics step."""

    kind: str
    """car_car, car_wall or car_obstacle."""
    a: int
    """Car index of the first car."""
    b: int
    """Car index of the second car, or -1 for a wall, obstacle index for an obstacle."""
    impulse: float
    """Contact impulse of the first step of contact [N s] (0 when separated at once)."""


class World:
    """Bodies and contacts of one run; the only writer of physical state."""

    def __init__(self, x0, y0, vx0, vy0, *, car_length_m: float | np.ndarray, car_width_m: float | np.ndarray,
                 mass_kg: float | np.ndarray, road_width_m: float, y_min_m: float, y_max_m: float,
                 wall_thickness_m: float = 2.0, hash_cell_m: float | None = None):
        """``car_length_m``, ``car_width_m`` and ``mass_kg`` are one number for every car or one per
        car (in car-index order: vehicle classes)."""
        n = len(x0)
        self.n = n
        per_car = any(np.ndim(v) for v in (car_length_m, car_width_m, mass_kg))
        lengths = np.broadcast_to(np.asarray(car_length_m, dtype=float), (n,))
        widths = np.broadcast_to(np.asarray(car_width_m, dtype=float), (n,))
        masses = np.broadcast_to(np.asarray(mass_kg, dtype=float), (n,))
        self.mass_kg = masses.copy() if per_car else mass_kg
        #: Body sizes per car when they differ by car (None: every car ``car_width_m`` x ``car_length_m``).
        self.car_widths_m = widths.copy() if per_car else None
        self.car_lengths_m = lengths.copy() if per_car else None
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.solver_mode = pymunk.space.SolverMode.BASELINE
        space.threads = 1
        cell = hash_cell_m or (max(float(lengths.max(initial=0.0)), float(widths.max(initial=0.0))) * 2.0
                               if per_car else max(car_length_m, car_width_m) * 2.0)
        space.use_spatial_hash(cell, max(1000, 10 * n))
        self.space = space
        self._contacts: list[Contact] = []
        self._car_of: dict[pymunk.Shape, int] = {}
        self._obstacle_of: dict[pymunk.Shape, int] = {}
        self.bodies: list[pymunk.Body] = []
        car_filter_mask = pymunk.ShapeFilter.ALL_MASKS()
        for i in range(n):
            if per_car:
                body = pymunk.Body(float(masses[i]), math.inf)
                size = (float(widths[i]), float(lengths[i]))
            else:
                body = pymunk.Body(mass_kg, math.inf)
                size = (car_width_m, car_length_m)
            body.position = (float(x0[i]), float(y0[i]))
            body.velocity = (float(vx0[i]), float(vy0[i]))
            shape = pymunk.Poly.create_box(body, size)
            shape.collision_type = CAR
            shape.friction = 0.0
            shape.elasticity = 0.0
            shape.filter = pymunk.ShapeFilter(group=i + 1, categories=_CAT_CAR, mask=car_filter_mask)
            space.add(body, shape)
            self._car_of[shape] = i
            self.bodies.append(body)
        self._add_walls(road_width_m, y_min_m, y_max_m, wall_thickness_m, cell)
        for other in (CAR, WALL, OBSTACLE):
            space.on_collision(CAR, other, begin=self._on_begin, post_solve=self._on_post_solve)
        self._buf = pb.Buffer()
        self._fields = pb.BodyFields.BODY_ID | pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
        self._ids = np.array([b.id for b in self.bodies], dtype=np.uintp)
        self._rows: np.ndarray | None = None
        self._row_ids: np.ndarray | None = None
        self._force_buf = pb.Buffer()
        self._forces = np.zeros(0)
        self._impulse: dict[tuple[str, int, int], float] = {}

    # -- construction ------------------------------------------------------

    def _add_walls(self, width: float, y0: float, y1: float, r: float, cell: float) -> None:
        """Static wall segments of radius ``r`` whose inner faces are x = 0 and x = width."""
        chunk = max(50.0, 40 * cell)
        ys = np.arange(y0, y1 + chunk, chunk)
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
        on that pair since then (append-only log, emptied here)."""
        out = [c._replace(impulse=self._impulse.get(c[:3], 0.0)) for c in self._contacts]
        self._contacts = []
        self._impulse.clear()
        return out

    # -- state -------------------------------------------------------------

    def read(self) -> WorldState:
        """Positions and velocities of all cars, in car-index order, in one batched read."""
        buf = self._buf
        buf.clear()
        pb.get_space_bodies(self.space, self._fields, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        vals = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 4)
        rows = self._row_map(ids)
        v = vals[rows].T.copy()  # one gather and one copy; rows x, y, vx, vy are contiguous
        return WorldState(v[0], v[1], v[2], v[3])

    def _row_map(self, ids: np.ndarray) -> np.ndarray:
        """Rows of the batch output holding cars 0..n-1 (recomputed only when the order changes)."""
        if self._row_ids is None or self._row_ids.shape != ids.shape or not np.array_equal(self._row_ids, ids):
            pos = {int(v): r for r, v in enumerate(ids)}
            self._rows = np.array([pos[int(i)] for i in self._ids], dtype=np.int64)
            self._row_ids = ids.copy()
            self._forces = np.zeros(ids.shape[0] * 2)
            self._force_buf = pb.Buffer()
            self._force_buf.set_float_buf(self._forces)
        return self._rows

    def step(self, ax: np.ndarray, ay: np.ndarray, dt_s: float, substeps: int) -> None:
        """Apply force = mass x acceleration (each car's own mass) and advance one control period.

        pymunk clears ``Body.force`` after every step, so the same control
        force is written again before each of the ``substeps`` physics steps.
        """
        rows = self._rows if self._rows is not None else self._row_map(self._current_ids())
        f = self._forces.reshape(-1, 2)
        f[:] = 0.0
        f[rows, 0] = self.mass_kg * ax
        f[rows, 1] = self.mass_kg * ay
        h = dt_s / substeps
        for _ in range(substeps):
            pb.set_space_bodies(self.space, pb.BodyFields.FORCE, self._force_buf)
            self.space.step(h)

    def _current_ids(self) -> np.ndarray:
        buf = pb.Buffer()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, buf)
        return np.frombuffer(buf.int_buf(), dtype=np.uintp).copy()
