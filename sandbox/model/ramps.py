"""On- and off-ramps (issue 23, docs/ramps.md): their geometry, line of sight past their walls, and the
heading a turned body takes. Pure numpy: the engine builds the walls from :class:`RampGeometry`, the run
retargets cars with it.

Geometry of a ramp on side ``s`` (+1 right, -1 left) of a road of width ``W``: the road's wall line is
``x_w`` (``W`` or 0). The ramp lane runs beside it behind a separating wall of thickness
``2 SEPARATOR_RADIUS_M`` centred at ``x_w + s SEPARATOR_RADIUS_M`` (the road's own face stays at ``x_w``),
from ``x_w + 2 s r`` to ``x_w + s (2 r + width_m)``.

* **on**: lane, separating wall and outer wall from ``from_y_m`` to ``merge_y_m``; the road's wall is open
  from ``from_y_m`` to ``merge_y_m + taper_m``; the taper is the lane's outer wall closing in from the
  lane's outer edge at ``merge_y_m`` to the road's wall line at ``merge_y_m + taper_m``.
* **off**: the road's wall is open from ``diverge_y_m`` to ``diverge_y_m + taper_m`` (the opening), the
  ramp's outer wall diverges from the wall line at ``diverge_y_m`` to the lane's outer edge at the
  opening's end, then lane, separating and outer wall run on for :data:`TAIL_M`.

Sensing does not see through a separating wall (:func:`blocked`): a pair of cars whose connecting segment
crosses one is no candidate of either cone; where the wall has ended they see each other as anywhere.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["SEPARATOR_RADIUS_M", "TAIL_M", "RampGeometry", "WallPiece", "blocked", "geometry", "headings"]

#: Half the thickness of a separating wall [m].
SEPARATOR_RADIUS_M = 0.1
#: Length of an off-ramp's lane beyond its opening [m] (its cars have left by then: drawn and walled only).
TAIL_M = 50.0
#: Below this speed [m/s] a body keeps the road's direction (a heading of a car at rest is undefined).
HEADING_MIN_SPEED_MPS = 0.5


class WallPiece(NamedTuple):
    """A static wall segment: its centre line from (x1, y1) to (x2, y2) and its radius; ``face`` is the
    line the cars touch (drawn in the viewer and figures)."""

    x1: float
    y1: float
    x2: float
    y2: float
    radius_m: float
    role: str
    """separator, outer or taper."""
    face: tuple[tuple[float, float], tuple[float, float]]


class RampGeometry(NamedTuple):
    name: str
    kind: str
    sign: int
    wall_x_m: float
    """The road's wall line on the ramp's side."""
    lane_in_m: float
    lane_out_m: float
    centre_x_m: float
    """The ramp lane's centre line (where its cars enter; an exiting car's target in the opening)."""
    target_x_m: float
    """The lateral target inside the road (on: after the merge; off: from ``announce_m`` before the diverge)."""
    start_y_m: float
    """on: from_y_m; off: diverge_y_m - announce_m (where exiting cars get their target)."""
    wall_end_y_m: float
    """on: merge_y_m (the separating wall ends); off: diverge_y_m (the opening starts)."""
    taper_end_y_m: float
    """Where the taper (on) or the opening (off) ends."""
    open_from_y_m: float
    open_to_y_m: float
    """The stretch along which the road's own wall on this side is absent."""
    pieces: tuple[WallPiece, ...]

    @property
    def separators(self) -> tuple[WallPiece, ...]:
        return tuple(p for p in self.pieces if p.role == "separator")

    def taper_x(self, y_m: float) -> float:
        """An on-ramp's outer wall face at ``y_m``: the lane's outer edge up to the merge point, closing in
        linearly to the road's wall line at the taper's end."""
        frac = min(max((y_m - self.wall_end_y_m) / max(self.taper_end_y_m - self.wall_end_y_m, 1e-9), 0.0), 1.0)
        return self.lane_out_m + frac * (self.wall_x_m - self.lane_out_m)

    def outside(self, x: np.ndarray, half_width_m: np.ndarray | float) -> np.ndarray:
        """Whether a body of that half width lies wholly beyond the road's wall line on this side."""
        return self.sign * (np.asarray(x, dtype=float) - self.wall_x_m) > half_width_m


def _offset(x1: float, y1: float, x2: float, y2: float, r: float, sign: int) -> tuple[float, float, float, float]:
    """The centre line of a wall of radius r whose face is the segment, moved away from the road."""
    dx, dy = x2 - x1, y2 - y1
    n = math.hypot(dx, dy)
    nx, ny = dy / n, -dx / n
    if nx * sign < 0:
        nx, ny = -nx, -ny
    return x1 + r * nx, y1 + r * ny, x2 + r * nx, y2 + r * ny


def geometry(spec, road_width_m: float, wall_radius_m: float) -> RampGeometry:
    """A :class:`RampGeometry` of one ``road.ramps`` entry (:class:`sandbox.spec.scenario.RampSpec`)."""
    s = 1 if spec.side == "right" else -1
    xw = road_width_m if s > 0 else 0.0
    r, R = SEPARATOR_RADIUS_M, wall_radius_m
    lane_in, lane_out = xw + s * 2 * r, xw + s * (2 * r + spec.width_m)
    centre = 0.5 * (lane_in + lane_out)
    target = spec.target_x_m if spec.target_x_m is not None else xw - s * 0.5 * spec.width_m
    sep_x, out_x = xw + s * r, lane_out + s * R
    pieces = []

    def straight(role, x_face, y1, y2, rad, x_centre):
        pieces.append(WallPiece(x_centre, y1, x_centre, y2, rad, role, ((x_face, y1), (x_face, y2))))

    def sloped(xa, ya, xb, yb):
        c = _offset(xa, ya, xb, yb, R, s)
        pieces.append(WallPiece(*c, R, "taper", ((xa, ya), (xb, yb))))

    if spec.kind == "on":
        a, m, e = spec.from_y_m, spec.merge_y_m, spec.merge_y_m + spec.taper_m
        straight("separator", sep_x, a, m, r, sep_x)
        straight("outer", lane_out, a, m, R, out_x)
        sloped(lane_out, m, xw, e)
        return RampGeometry(spec.name, "on", s, xw, lane_in, lane_out, centre, target, a, m, e, a, e, tuple(pieces))
    d, e = spec.diverge_y_m, spec.diverge_y_m + spec.taper_m
    sloped(xw, d, lane_out, e)
    straight("separator", sep_x, e, e + TAIL_M, r, sep_x)
    straight("outer", lane_out, e, e + TAIL_M, R, out_x)
    return RampGeometry(spec.name, "off", s, xw, lane_in, lane_out, centre, target, max(d - spec.announce_m, 0.0),
                        d, e, d, e, tuple(pieces))


def blocked(xa: np.ndarray, ya: np.ndarray, xb: np.ndarray, yb: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Whether the segment from car a to car b crosses any wall segment (``walls``: (k, 4) rows x1, y1, x2, y2),
    vectorised over the pairs; touching an end counts as crossing (conservative)."""
    out = np.zeros(np.shape(xa), dtype=bool)
    px, py = xb - xa, yb - ya
    for x1, y1, x2, y2 in np.asarray(walls, dtype=float).reshape(-1, 4):
        qx, qy = x2 - x1, y2 - y1
        den = px * qy - py * qx
        ok = den != 0
        rx, ry = x1 - xa, y1 - ya
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rx * qy - ry * qx) / den
            u = (rx * py - ry * px) / den
        out |= ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return out


def headings(vx: np.ndarray, vy: np.ndarray, min_speed_mps: float = HEADING_MIN_SPEED_MPS) -> np.ndarray:
    """The body angle of a car turned to its heading [rad, counter-clockwise from the road's +y]: the box's
    long axis (+y in the body's frame) along the velocity, ``atan2(-vx, vy)``; 0 below ``min_speed_mps``."""
    vx, vy = np.asarray(vx, dtype=float), np.asarray(vy, dtype=float)
    moving = vx * vx + vy * vy > min_speed_mps * min_speed_mps
    return np.where(moving, np.arctan2(-vx, vy), 0.0)


def outer_lines(ramps: tuple[RampGeometry, ...], y: np.ndarray, road_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The outermost wall lines ``(left_x, right_x)`` at each y with the ramps: a ramp's lane (and its taper
    or opening, linearly) widens the road on its side; the separating walls inside are not counted."""
    y = np.asarray(y, dtype=float)
    lo, hi = np.zeros(y.shape), np.full(y.shape, float(road_width_m))
    for g in ramps:
        if g.kind == "on":
            a, m, e = g.open_from_y_m, g.wall_end_y_m, g.taper_end_y_m
            frac = np.clip((e - y) / max(e - m, 1e-9), 0.0, 1.0)
            edge = np.where((y >= a) & (y <= m), g.lane_out_m, g.wall_x_m + frac * (g.lane_out_m - g.wall_x_m))
            edge = np.where((y >= a) & (y <= e), edge, g.wall_x_m)
        else:
            d, e = g.wall_end_y_m, g.taper_end_y_m
            frac = np.clip((y - d) / max(e - d, 1e-9), 0.0, 1.0)
            edge = np.where((y >= d) & (y <= e + TAIL_M), g.wall_x_m + frac * (g.lane_out_m - g.wall_x_m), g.wall_x_m)
        if g.sign > 0:
            hi = np.maximum(hi, edge)
        else:
            lo = np.minimum(lo, edge)
    return lo, hi


def wall_lines(ramps: tuple[RampGeometry, ...], road_width_m: float, y0: float, y1: float) -> list[np.ndarray]:
    """The walls' faces as (k, 2) polylines of (x, y) for drawing: the road's two wall lines from ``y0`` to
    ``y1`` broken where a ramp opens them, then every ramp wall's face."""
    out = []
    for sign, x in ((-1, 0.0), (1, float(road_width_m))):
        cuts = sorted((g.open_from_y_m, g.open_to_y_m) for g in ramps if g.sign == sign)
        start = y0
        for a, b in cuts:
            if a > start:
                out.append(np.array([(x, start), (x, a)]))
            start = max(start, b)
        if y1 > start:
            out.append(np.array([(x, start), (x, y1)]))
    out += [np.array(p.face, dtype=float) for g in ramps for p in g.pieces]
    return out


def outlines(x: np.ndarray, y: np.ndarray, width_m, length_m, angle: np.ndarray) -> np.ndarray:
    """Closed outlines (n, 5, 2) of boxes centred at (x, y), ``width_m`` across and ``length_m`` along their
    long axis, turned by ``angle`` (:func:`headings`)."""
    n = np.shape(x)[0]
    hw = np.broadcast_to(np.asarray(width_m, dtype=float), (n,)) / 2
    hl = np.broadcast_to(np.asarray(length_m, dtype=float), (n,)) / 2
    lx = np.stack((-hw, hw, hw, -hw, -hw), axis=1)
    ly = np.stack((-hl, -hl, hl, hl, -hl), axis=1)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return np.stack((x[:, None] + c * lx - s * ly, y[:, None] + s * lx + c * ly), axis=2)
