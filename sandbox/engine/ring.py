"""A ring road for the pymunk world: a periodic straight road whose seam contacts do not see.

The ring of length ``L`` is the straight road ``0 <= y < L`` with its ends glued (docs/rings.md):

* Every car body carries, besides its box, a *ghost box*: the same box one length behind
  (local offset ``(0, -L)``), on the same body. A car just past the seam (y near 0) and a car
  just before it (y near L) touch through the latter's ghost box: a real pymunk contact between
  the two bodies, with its impulse on both, counted by the same collision handlers as any other.
* Ghost boxes collide with cars' own boxes only (category ``_CAT_GHOST``, mask ``_CAT_CAR``): never
  with walls (the car's own box already does, so no wall contact is felt twice) nor with other
  ghosts (two cars' boxes already do).
* After every read a body whose centre left ``[0, L)`` is moved by one length (its boxes with it),
  so ``y`` is always the arc length. That move hands a contact from one pair of boxes to the other
  (a ghost box and a box), which pymunk reports as a new contact; the ring counts contacts per pair of
  cars (or car and wall) and reports one only when the pair was touching through no box before, so
  a contact that rides over the seam is one contact.
* The walls are straight segments from just behind 0 to just past L, as on a straight road.

Bodies never rotate (infinite moment), as on every road of this sandbox: on the periodic road the
road's tangent is +y everywhere, so no body needs turning and forces act along the tangent (y) and the
normal (x) as they are. A fleet that changes (entries, exits) is not supported on a ring.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pymunk

from sandbox.engine.world import _CAT_CAR, CAR, OBSTACLE, WALL, Contact, World
from sandbox.model.state import WorldState

__all__ = ["RING_WALL_MARGIN_M", "RingWorld"]

#: Road built before 0 and past the ring's length, so a box across the seam is always between walls [m].
RING_WALL_MARGIN_M = 50.0

_CAT_GHOST = 0b1000


class RingWorld(World):
    """The world of a ring of length ``ring_length_m``: cars' ``y`` in ``[0, L)``, contacts across the seam."""

    def __init__(self, x0, y0, vx0, vy0, *, ring_length_m: float, **kw):
        self.ring_length_m = float(ring_length_m)
        y0 = np.mod(np.asarray(y0, dtype=float), self.ring_length_m)
        super().__init__(x0, y0, vx0, vy0, y_min_m=-RING_WALL_MARGIN_M,
                         y_max_m=self.ring_length_m + RING_WALL_MARGIN_M, **kw)
        self.ghosts: list[pymunk.Poly] = []
        for slot, body in enumerate(self._slot_body):
            car = int(self._slot_car[slot])
            ghost = self._ghost_box(body, (float(self._slot_w[slot]), float(self._slot_l[slot])), car)
            self.space.add(ghost)
            self._car_of[ghost] = car
            self.ghosts.append(ghost)
        self._touching: Counter = Counter()
        for other in (CAR, WALL, OBSTACLE):
            self.space.on_collision(CAR, other, begin=self._on_begin_ring, post_solve=self._on_post_solve,
                                    separate=self._on_separate_ring)

    def _ghost_box(self, body: pymunk.Body, size: tuple[float, float], car_id: int) -> pymunk.Poly:
        hw, hl, L = size[0] / 2, size[1] / 2, self.ring_length_m
        shape = pymunk.Poly(body, [(-hw, -hl - L), (hw, -hl - L), (hw, hl - L), (-hw, hl - L)])
        shape.collision_type = CAR
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(group=car_id + 1, categories=_CAT_GHOST, mask=_CAT_CAR)
        return shape

    def enter(self, *args, **kw) -> int:  # noqa: D102 - refused
        raise NotImplementedError("a ring's fleet does not change (issue 23): no entries")

    def leave(self, car_id: int) -> None:  # noqa: D102 - refused
        raise NotImplementedError("a ring's fleet does not change (issue 23): no exits")

    # -- contacts: one per pair of cars (or car and wall), whichever boxes touch --------------

    def _key(self, arbiter: pymunk.Arbiter) -> tuple[str, int, int]:
        kind, a, b = self._pair(arbiter)
        if kind == "car_car" and b < a:
            a, b = b, a
        return kind, a, b

    def _on_begin_ring(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        key = self._key(arbiter)
        if self._touching[key] == 0:
            self._contacts.append(Contact(*self._pair(arbiter), 0.0))
        self._touching[key] += 1

    def _on_separate_ring(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        key = self._key(arbiter)
        self._touching[key] -= 1
        if self._touching[key] <= 0:
            del self._touching[key]

    # -- state: y is the arc length ------------------------------------------------------------

    def read(self) -> WorldState:
        """As :meth:`World.read`, every car's ``y`` in ``[0, L)``: a body past either end is moved by one length."""
        st = super().read()
        L = self.ring_length_m
        out = np.flatnonzero((st.y >= L) | (st.y < 0.0))
        if out.size == 0:
            return st
        y = st.y.copy()
        y[out] = np.mod(y[out], L)
        y[out[y[out] >= L]] = 0.0  # mod of a tiny negative number rounds to L
        slots = self._row_slot[: self._n_rows]
        for r in out.tolist():
            self._slot_body[int(slots[r])].position = (float(st.x[r]), float(y[r]))
        return WorldState(st.x, y, st.vx, st.vy)
