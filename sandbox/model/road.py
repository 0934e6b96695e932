"""Road geometry along the road: walls that narrow and widen. Pure numpy.

A road is two wall lines, each a polyline of ``(y_m, x_m)`` points with
strictly increasing y, constant beyond its ends (``road.left`` and
``road.right`` in a scenario; a missing side is the straight line x = 0 or
x = width_m). The fictitious boundary cars of B2 sit on these lines: the left
boundary car of level l is at ``left_x(y)`` of that level's left-most car, so
when the wall moves in, the whole level's lateral equilibrium
``x_i = x_boundary + g_x x_f,i`` (Theorem 4.1) moves with it.

Section V motivates the narrowing case: cars must come closer (a new ``g_x``
or ``x_f``, an impulse effect of Section VI) before the wall does, or they
meet it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["RoadGeometry", "road_geometry"]


class RoadGeometry(NamedTuple):
    """Wall lines of a road; ``straight`` roads cost nothing per tick."""

    width_m: float
    """Full lateral extent: both walls lie in [0, width_m] [m]."""
    left_y_m: np.ndarray
    left_x_m: np.ndarray
    right_y_m: np.ndarray
    right_x_m: np.ndarray

    @property
    def straight(self) -> bool:
        """True when both walls are constant (x = const along the whole road)."""
        return bool(np.ptp(self.left_x_m) == 0.0 and np.ptp(self.right_x_m) == 0.0)

    def left_x(self, y_m) -> np.ndarray:
        """x of the left wall line at ``y_m`` [m] (vectorised, piecewise linear)."""
        return np.interp(y_m, self.left_y_m, self.left_x_m)

    def right_x(self, y_m) -> np.ndarray:
        """x of the right wall line at ``y_m`` [m]."""
        return np.interp(y_m, self.right_y_m, self.right_x_m)

    def width_at(self, y_m) -> np.ndarray:
        """Free width between the wall lines at ``y_m`` [m]."""
        return self.right_x(y_m) - self.left_x(y_m)

    def wall_lines(self, y_min_m: float, y_max_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Both wall lines over ``[y_min_m, y_max_m]`` as ``(k, 2)`` arrays of ``(x, y)``
        points (the break points inside the span plus both ends), for the walls'
        static bodies and for drawing."""
        out = []
        for ys, xs in ((self.left_y_m, self.left_x_m), (self.right_y_m, self.right_x_m)):
            inner = ys[(ys > y_min_m) & (ys < y_max_m)]
            yy = np.concatenate(([y_min_m], inner, [y_max_m]))
            out.append(np.column_stack((np.interp(yy, ys, xs), yy)))
        return out[0], out[1]


def road_geometry(width_m: float, left=(), right=()) -> RoadGeometry:
    """Build the geometry from a scenario's ``road`` (``left``/``right``: ``(y_m, x_m)`` points)."""

    def line(pts, default: float) -> tuple[np.ndarray, np.ndarray]:
        if not pts:
            return np.array([0.0, 1.0]), np.array([default, default])
        a = np.asarray(pts, dtype=float).reshape(-1, 2)
        if a.shape[0] == 1:
            return np.array([a[0, 0], a[0, 0] + 1.0]), np.array([a[0, 1], a[0, 1]])
        return a[:, 0].copy(), a[:, 1].copy()

    ly, lx = line(left, 0.0)
    ry, rx = line(right, float(width_m))
    return RoadGeometry(float(width_m), ly, lx, ry, rx)
