"""Ramps in the pymunk world (issue 23, docs/ramps.md): the road's wall opened where a ramp joins it, the
ramp's own walls (separating wall, outer wall, taper) as static segments, and bodies turned to their
heading. Engine glue: the geometry is :mod:`sandbox.model.ramps`'.
"""

from __future__ import annotations

import numpy as np
import pymunk

from sandbox.engine.world import WALL, World
from sandbox.model.ramps import RampGeometry, headings

__all__ = ["build_ramps", "turn_bodies"]

_CAT_WALL = 0b010


def _segment(space: pymunk.Space, a, b, r: float) -> pymunk.Segment:
    seg = pymunk.Segment(space.static_body, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])), float(r))
    seg.collision_type = WALL
    seg.friction = 0.0
    seg.elasticity = 0.0
    seg.filter = pymunk.ShapeFilter(categories=_CAT_WALL)
    return seg


def build_ramps(world: World, ramps: tuple[RampGeometry, ...], road_width_m: float) -> None:
    """Open the road's wall on each ramp's side along its open stretch and add the ramp's walls.

    The road's walls are vertical chunks just outside x = 0 and x = width (:meth:`World._add_walls`); a
    chunk that overlaps an open stretch is replaced by its parts outside it."""
    if not ramps:
        return
    space = world.space
    walls = list(world.walls)
    mid = 0.5 * road_width_m
    for g in ramps:
        keep: list[pymunk.Segment] = []
        for seg in walls:
            right = seg.a.x > mid
            if right != (g.sign > 0):
                keep.append(seg)
                continue
            y1, y2 = sorted((seg.a.y, seg.b.y))
            lo, hi = g.open_from_y_m, g.open_to_y_m
            if y2 <= lo or y1 >= hi:
                keep.append(seg)
                continue
            space.remove(seg)
            x, r = seg.a.x, seg.radius
            for a, b in ((y1, min(y2, lo)), (max(y1, hi), y2)):
                if b - a > 1e-9:
                    # shortened by the radius at the opening, so the round cap does not reach into it
                    a2 = a + r if a == hi else a
                    b2 = b - r if b == lo else b
                    if b2 > a2:
                        part = _segment(space, (x, a2), (x, b2), r)
                        space.add(part)
                        keep.append(part)
        walls = keep
    for g in ramps:
        for p in g.pieces:
            seg = _segment(space, (p.x1, p.y1), (p.x2, p.y2), p.radius_m)
            space.add(seg)
            walls.append(seg)
    world.walls = walls


def turn_bodies(world: World, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    """Every active car's body (and so its box) turned to its heading (:func:`sandbox.model.ramps.headings`),
    in row order; returns the angles. Bodies have infinite moment: nothing else turns them."""
    ang = headings(vx, vy)
    for body, a in zip(world.bodies, ang.tolist()):
        if body.angle != a:
            body.angle = a
    return ang
