"""What one car's cones see: the K nearest cars in its Y cone and in its X cone (pure maths).

The cones are the paper's (A1, B1), with the tests of :func:`sandbox.model.sensing.sense`: a car j is in
car i's Y cone when it is ahead (``dy > 0``), within ``y_range_m`` and inside the forward cone of
``y_cone_deg`` (``dy^2 >= d^2 cos^2(cone/2)``); in its X cone when it is within ``x_range_m`` and ahead by
more than ``level_tol_m`` inside the ``x_cone_deg`` cone, or, for a 180-degree X cone, level with it
(``|dy| <= level_tol_m``) beside it. Unlike :func:`~sandbox.model.sensing.sense`, which keeps only the
edges the influence graphs use (the level directly above, A5), this is the raw view of one car, sorted
by distance: what a learning agent (:mod:`sandbox.gym`) is given to observe.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["ConeView", "cone_view"]


class ConeView(NamedTuple):
    """The K nearest cars of one cone: rows ``(dx, dy, dvx, dvy)`` relative to the car (m, m/s), nearest
    first, zero-padded, and the mask of the rows that hold a car; ``rows``: their indices (-1 padding)."""

    relative: np.ndarray
    mask: np.ndarray
    rows: np.ndarray


def _nearest(idx: np.ndarray, d2: np.ndarray, i: int, x, dy_all, vx, vy, k: int) -> ConeView:
    order = idx[np.argsort(d2[idx], kind="stable")[:k]]
    out = np.zeros((k, 4))
    m = order.size
    out[:m, 0] = x[order] - x[i]
    out[:m, 1] = dy_all[order]
    out[:m, 2] = vx[order] - vx[i]
    out[:m, 3] = vy[order] - vy[i]
    mask = np.zeros(k, dtype=np.int8)
    mask[:m] = 1
    rows = np.full(k, -1, dtype=np.int64)
    rows[:m] = order
    return ConeView(out, mask, rows)


def cone_view(i: int, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, *, k: int,
              y_cone_deg: float, y_range_m: float, x_cone_deg: float, x_range_m: float,
              level_tol_m: float, period_m: float | None = None) -> tuple[ConeView, ConeView]:
    """The Y cone's and the X cone's K nearest cars of car row ``i`` (every other row is a car).

    ``period_m``: a ring's length (y is arc length in [0, period)): along-road offsets are taken the short
    way round, so a car sees the cars ahead across the seam."""
    reach = max(y_range_m, x_range_m)
    dy_all = y - y[i]
    if period_m is not None:
        dy_all = (dy_all + period_m / 2) % period_m - period_m / 2
    cand = np.flatnonzero(np.abs(dy_all) <= reach)  # one pass over every car; the cone tests on the few near
    cand = cand[cand != i]
    dx, dy = x[cand] - x[i], dy_all[cand]
    d2 = dx * dx + dy * dy
    cos_y = math.cos(math.radians(y_cone_deg) / 2)
    in_y = (dy > 0) & (dy * dy >= d2 * (cos_y * cos_y) * (1 - 1e-12)) & (d2 <= y_range_m ** 2)
    cos_x = math.cos(math.radians(x_cone_deg) / 2)
    near = d2 <= x_range_m ** 2
    in_x = near & (dy > level_tol_m) & (dy * dy >= d2 * (cos_x * cos_x) * (1 - 1e-12))
    if x_cone_deg >= 180.0:
        in_x |= near & (np.abs(dy) <= level_tol_m) & (dx != 0)
    full_d2 = np.empty(x.shape[0])
    full_d2[cand] = d2
    return (_nearest(cand[in_y], full_d2, i, x, dy_all, vx, vy, k),
            _nearest(cand[in_x], full_d2, i, x, dy_all, vx, vy, k))
