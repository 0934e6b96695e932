"""The node arrays of a run and their history: what the graphs' sources are, now and some ticks ago.

:class:`NodeValues` holds the value of every node of the layout (cars, leader, boundary cars,
obstacles), refilled in place each tick by the graphs stage; :class:`NodeHistory` is the ring
buffer of those arrays over the last ticks that the delays (:class:`sandbox.spec.scenario.Delays`)
read in the decide stage.
"""

from __future__ import annotations

import numpy as np

from sandbox.model.graphs import NodeLayout
from sandbox.model.laws import right_boundary_xf
from sandbox.model.sensing import Sensed
from sandbox.model.state import WorldState
from sandbox.spec.scenario import Delays

__all__ = ["NodeHistory", "NodeValues"]


class NodeValues:
    """Values of every node in the layout (cars, leader, boundary cars, obstacles), refilled in place each tick."""

    def __init__(self, layout: NodeLayout, x_f: np.ndarray, road_width_m: float, g_x_m: float):
        size = layout.size
        self.layout = layout
        self.x = np.zeros(size)
        self.y = np.zeros(size)
        self.vx = np.zeros(size)
        self.vy = np.zeros(size)
        self.xf = np.zeros(size)
        self.xf[layout.cars] = x_f
        # Boundary cars: the left wall is x_f = 0, the right one the road width in units of g_x.
        self.xf[layout.rights] = right_boundary_xf(road_width_m, g_x_m)
        self.x[layout.rights] = road_width_m

    def fill(self, st: WorldState, sensed: Sensed, leader_y: float, v0: float) -> None:
        lay = self.layout
        cars = lay.cars
        self.x[cars], self.y[cars], self.vx[cars], self.vy[cars] = st.x, st.y, st.vx, st.vy
        self.y[lay.leader], self.vy[lay.leader] = leader_y, v0
        # B2 (ii): a boundary car has the y and y-speed of its level's left-most car. The boundary cars of levels
        # 1..n_levels are one run of nodes on each side (boundary_left(level) = n_cars + level): slices.
        left, right, k = lay.boundary_left(1), lay.boundary_right(1), sensed.n_levels
        self.y[left:left + k] = st.y[sensed.leftmost]
        self.vy[left:left + k] = st.vy[sensed.leftmost]
        self.y[right:right + k] = st.y[sensed.rightmost]
        self.vy[right:right + k] = st.vy[sensed.rightmost]


class NodeHistory:
    """A ring buffer of the node arrays (x, y, vx, vy) over the last ``depth`` ticks, for the delays.

    :meth:`push` stores this tick's values (the first push fills every slot with them: the initial
    state stands for every t < tau); :meth:`ago` is the ``(4, size)`` block of ``d`` ticks ago,
    ``d <= depth`` (a view: read, never write). One array copy per tick, no Python per car.
    """

    def __init__(self, size: int, depth: int):
        assert depth >= 1, depth
        self.buf = np.empty((depth + 1, 4, size))
        self.count = 0

    @classmethod
    def for_delays(cls, delays: Delays, size: int, consensus: bool) -> NodeHistory | None:
        """The buffer the run's delays need over ``size`` nodes; None without any delay (the decide stage is
        then exactly the undelayed one). A neighbour-only delay needs both laws to be the consensus ones
        (``consensus``): ValueError otherwise."""
        if delays.sensing_ticks and not consensus:
            raise ValueError("sensing.delay_s: a neighbour-only delay is implemented for the consensus law only")
        return cls(size, delays.depth) if delays.depth else None

    def push(self, nodes: NodeValues) -> None:
        slot = self.buf[self.count % self.buf.shape[0]] if self.count else self.buf
        slot[..., 0, :], slot[..., 1, :], slot[..., 2, :], slot[..., 3, :] = nodes.x, nodes.y, nodes.vx, nodes.vy
        self.count += 1

    def ago(self, d: int) -> np.ndarray:
        assert 0 <= d < self.buf.shape[0] and self.count > 0, (d, self.count)
        return self.buf[(self.count - 1 - d) % self.buf.shape[0]]
