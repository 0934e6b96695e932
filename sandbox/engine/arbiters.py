"""Every contact pair of the space in one batched call (``pymunk.batch.get_space_arbiters``).

The contact guard asks for the deepest penetration of a tick; this module
reads the arbiters and maps their bodies to car rows, so no other layer
needs pymunk.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pymunk.batch as pb

__all__ = ["ArbiterReader", "Penetration"]

_FIELDS = (pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID | pb.ArbiterFields.CONTACT_COUNT
           | pb.ArbiterFields.DISTANCE_1 | pb.ArbiterFields.DISTANCE_2)


class Penetration(NamedTuple):
    """The deepest contact of a tick."""

    depth_m: float
    """How far the two shapes overlap [m] (0 when nothing touches)."""
    row_a: int
    """Car row of the first body (at the time of the read), or -1 for a wall or an obstacle."""
    row_b: int
    """Car row of the second body, or -1 for a wall or an obstacle."""


NO_PENETRATION = Penetration(0.0, -1, -1)


class ArbiterReader:
    """Reads the contact distances of every arbiter of a world's space."""

    def __init__(self, world) -> None:
        self.space = world.space
        self._world = world
        self._buf = pb.Buffer()

    def deepest(self) -> Penetration:
        buf = self._buf
        buf.clear()
        pb.get_space_arbiters(self.space, _FIELDS, buf)
        ints = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        if ints.size == 0:
            return NO_PENETRATION
        return self.deepest_of(ints.reshape(-1, 3), np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 2))

    def deepest_of(self, ints: np.ndarray, dist: np.ndarray) -> Penetration:
        """The deepest contact of arbiters given as rows (body a id, body b id, contact count) and their two
        contact distances (negative: overlapping)."""
        count = ints[:, 2].astype(np.int64)
        d = np.where(np.arange(2)[None, :] < count[:, None], dist, np.inf).min(axis=1)
        # The deepest pair, the same in every run: pymunk's arbiter order is not (it differs between two
        # processes), so of equally deep pairs the one with the lowest rows wins, and a pair is named car
        # rows ascending, a wall or an obstacle (-1) last.
        ties = np.flatnonzero(d == d.min())
        best = min(self._pair(int(ints[k, 0]), int(ints[k, 1])) for k in ties.tolist())
        return Penetration(max(0.0, -float(d[ties[0]])), *best)

    def _pair(self, body_a: int, body_b: int) -> tuple[int, int]:
        """The two rows of an arbiter's bodies in the order a penetration names them (see :meth:`deepest`)."""
        a, b = self._row(body_a), self._row(body_b)
        return (a, b) if (a < 0) < (b < 0) or ((a < 0) == (b < 0) and a <= b) else (b, a)

    def _row(self, body_id: int) -> int:
        """Current car row of a body (asked of the world, so cars that entered or left are named right)."""
        car = self._world.car_of_body(body_id)
        return int(self._world.rows_of([car])[0]) if car >= 0 else -1
