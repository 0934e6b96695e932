"""Static bodies that scenarios add to the pymunk world: obstacles and wall lines. Engine glue.

* An obstacle (Section V) is a static circle or box on the space's static
  body, collision type :data:`sandbox.engine.world.OBSTACLE`, so the world's contact
  handlers count ``car_obstacle`` contacts with its index. It is added when it
  appears (declared at the start, or an ``add_obstacle`` event) and removed
  by ``remove_obstacle``.
* Wall lines that narrow or widen (:mod:`sandbox.model.road`) replace the world's
  straight walls: thick static segments whose inner faces follow each
  polyline (each segment is offset outwards along its normal by its radius).

Nothing here runs on a tick without an event.
"""

from __future__ import annotations

import numpy as np
import pymunk

from sandbox.engine.world import OBSTACLE, WALL, World

__all__ = ["ObstacleBodies", "replace_walls"]

_CAT_WALL, _CAT_OBSTACLE = 0b010, 0b100


class ObstacleBodies:
    """Obstacle shapes of one run, indexed like the obstacle nodes of the layout."""

    def __init__(self, world: World, specs):
        """``specs``: every obstacle of the run (``scenario.ObstacleSpec``), in node order."""
        self.world = world
        self.specs = list(specs)
        self.shapes: dict[int, pymunk.Shape] = {}

    def _shape(self, i: int) -> pymunk.Shape:
        o = self.specs[i]
        body = self.world.space.static_body
        if o.shape == "circle":
            shape = pymunk.Circle(body, o.radius_m, offset=(o.x_m, o.y_m))
        else:
            hw, hl = o.width_m / 2, o.length_m / 2
            shape = pymunk.Poly(body, [(o.x_m - hw, o.y_m - hl), (o.x_m + hw, o.y_m - hl),
                                       (o.x_m + hw, o.y_m + hl), (o.x_m - hw, o.y_m + hl)])
        shape.collision_type = OBSTACLE
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(categories=_CAT_OBSTACLE)
        return shape

    def add(self, i: int) -> None:
        """Put obstacle ``i`` on the road (no-op when it is there)."""
        if i in self.shapes:
            return
        shape = self._shape(i)
        self.world.space.add(shape)
        # The world's contact handlers name an obstacle by this index.
        self.world._obstacle_of[shape] = i
        self.shapes[i] = shape

    def remove(self, i: int) -> None:
        shape = self.shapes.pop(i, None)
        if shape is None:
            return
        self.world.space.remove(shape)
        self.world._obstacle_of.pop(shape, None)


def replace_walls(world: World, left_line: np.ndarray, right_line: np.ndarray, thickness_m: float = 2.0,
                  chunk_m: float = 100.0) -> None:
    """Replace the world's walls by segments whose inner faces follow two polylines.

    ``left_line``/``right_line`` are ``(k, 2)`` arrays of ``(x, y)`` points with
    increasing y (:meth:`sandbox.model.road.RoadGeometry.wall_lines`).
    """
    space = world.space
    old = getattr(world, "walls", [])
    if old:
        space.remove(*old)
    r = thickness_m
    walls: list[pymunk.Segment] = []
    for line, outward in ((left_line, -1.0), (right_line, 1.0)):
        pts = np.asarray(line, dtype=float)
        for a, b in zip(pts[:-1], pts[1:]):
            d = b - a
            length = float(np.hypot(*d))
            if length == 0.0:
                continue
            # Outward normal: to the left of travel for the left wall, to the right for the right one.
            nrm = outward * np.array([d[1], -d[0]]) / length
            k = max(1, int(np.ceil(length / chunk_m)))
            for j in range(k):
                p = a + d * (j / k) + r * nrm
                q = a + d * ((j + 1) / k) + r * nrm
                seg = pymunk.Segment(space.static_body, (float(p[0]), float(p[1])), (float(q[0]), float(q[1])), r)
                seg.collision_type = WALL
                seg.friction = 0.0
                seg.elasticity = 0.0
                seg.filter = pymunk.ShapeFilter(categories=_CAT_WALL)
                walls.append(seg)
    space.add(*walls)
    world.walls = walls
