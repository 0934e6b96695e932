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
        self.road_width_m, self.g_x_m = road_width_m, g_x_m
        self.x = np.zeros(size)
        self.y = np.zeros(size)
        self.vx = np.zeros(size)
        self.vy = np.zeros(size)
        self.xf = np.zeros(size)
        self.xf[layout.cars] = x_f
        # Boundary cars: the left wall is x_f = 0, the right one the road width in units of g_x.
        self.xf[layout.rights] = right_boundary_xf(road_width_m, g_x_m)
        self.x[layout.rights] = road_width_m
        self._bufs: np.ndarray | None = None
        """(5, capacity) buffers behind x, y, vx, vy, xf once the fleet has changed (:meth:`follow`)."""
        self.follows = 0
        """Fleet changes followed in place (the arrays are never rebuilt for one)."""
        self._extremes_of: tuple | None = None

    def follow(self, layout: NodeLayout, x_f: np.ndarray) -> None:
        """The node arrays of a new fleet's ``layout`` (an open road, after cars entered or left), in place: the
        arrays become views of buffers with room to spare (doubled when outgrown, so O(1) amortised
        allocation per entry) and hold what a fresh :class:`NodeValues` of ``layout`` holds where it is read:
        the cars' x_f, the boundary cars' x (walls) and x_f, zero x speed of every node that is no car
        (the X law reads the boundary cars' vx). The cars' and the leaders' values are the graphs stage's,
        every tick; the obstacle nodes and the walls' are :meth:`sandbox.run.traffic.Traffic.follow`'s."""
        size = layout.size
        if self._bufs is None or self._bufs.shape[1] < size:
            self._bufs = np.zeros((5, max(size, 2 * (self._bufs.shape[1] if self._bufs is not None else size))))
        b = self._bufs
        self.layout = layout
        self.x, self.y, self.vx, self.vy, self.xf = b[0, :size], b[1, :size], b[2, :size], b[3, :size], b[4, :size]
        n = layout.n_cars
        self.x[n:] = 0.0
        self.x[layout.rights] = self.road_width_m
        self.vx[n:] = 0.0
        self.xf[:n] = x_f
        self.xf[n:] = 0.0
        self.xf[layout.rights] = right_boundary_xf(self.road_width_m, self.g_x_m)
        self.follows += 1

    def fill(self, st: WorldState, sensed: Sensed, leader_y: float, v0: float) -> None:
        lay = self.layout
        cars = lay.cars
        self.x[cars], self.y[cars], self.vx[cars], self.vy[cars] = st.x, st.y, st.vx, st.vy
        self.y[lay.leader], self.vy[lay.leader] = leader_y, v0
        # B2 (ii): a boundary car has the y and y-speed of its level's left-most car. The boundary cars of levels
        # 1..n_levels are one run of nodes on each side (boundary_left(level) = n_cars + level): slices.
        left, right, k = lay.boundary_left(1), lay.boundary_right(1), sensed.n_levels
        lm, rm = self._extremes(sensed.leftmost, sensed.rightmost)
        self.y[left:left + k] = st.y[lm]
        self.vy[left:left + k] = st.vy[lm]
        if rm is None:  # one car a level (a platoon): its left-most car is its right-most, the same values
            self.y[right:right + k] = self.y[left:left + k]
            self.vy[right:right + k] = self.vy[left:left + k]
        else:
            self.y[right:right + k] = st.y[rm]
            self.vy[right:right + k] = st.vy[rm]

    def _extremes(self, leftmost: np.ndarray, rightmost: np.ndarray) -> tuple:
        """``(leftmost, rightmost)`` as :meth:`fill` reads them: ``leftmost`` as a slice when it is ``0, 1, ...``
        (the same rows in the same order), ``rightmost`` as None when it equals ``leftmost``. Worked out once
        for the arrays of a sensing seen a second time (a reused sensing keeps its arrays, never written);
        the arrays as they are the first time (a sensing of every tick costs nothing more)."""
        last = self._extremes_of
        if last is None or last[0] is not leftmost or last[1] is not rightmost:
            self._extremes_of = (leftmost, rightmost, None)
            return leftmost, rightmost
        if last[2] is not None:
            return last[2]
        k = leftmost.shape[0]
        lm = slice(0, k) if k and leftmost[0] == 0 and leftmost[-1] == k - 1 and bool(
            (leftmost == np.arange(k)).all()) else leftmost
        out = (lm, None if np.array_equal(leftmost, rightmost) else rightmost)
        self._extremes_of = (leftmost, rightmost, out)
        return out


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
        self._fresh: np.ndarray | None = None
        """Nodes with no past since a fleet change (entered cars, their virtual leaders, new levels' boundary
        cars): the next push gives them its values at every age, as the first push does every node."""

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
        if self._fresh is not None:
            f = self._fresh
            self.buf[:, :, f] = np.stack((nodes.x[f], nodes.y[f], nodes.vx[f], nodes.vy[f]))
            self._fresh = None
        self.count += 1

    def follow(self, old: NodeLayout, new: NodeLayout, kept_rows: np.ndarray) -> None:
        """An open road's fleet changed from layout ``old`` to ``new``: every stored age moves to the new node
        indices (the kept cars' rows ``kept_rows`` in order, then the entered cars; the leader; the boundary
        cars level by level; each kept car's virtual leader with its car). What has no past (entered cars
        and their virtual leaders, boundary cars of levels beyond the old count) takes the next push's
        values at every age. One vectorised gather per change (O(depth x nodes)). Obstacle nodes keep their ages."""
        n0, n1 = old.n_cars, new.n_cars
        k, m = kept_rows.shape[0], min(n0, n1)
        src = np.full(new.size, -1, dtype=np.int64)
        src[:k] = kept_rows
        src[new.leader] = old.leader
        src[n1 + 1: n1 + 1 + m] = np.arange(n0 + 1, n0 + 1 + m)  # left boundary cars, levels 1..m
        src[2 * n1 + 1: 2 * n1 + 1 + m] = np.arange(2 * n0 + 1, 2 * n0 + 1 + m)  # right ones
        if new.n_obstacles:
            src[new.obstacles] = np.arange(old.obstacle(0), old.obstacle(0) + old.n_obstacles)
        if new.n_virtual and old.n_virtual:
            src[new.virtual_leader(0): new.virtual_leader(0) + k] = old.virtual_leader(0) + kept_rows
        have = src >= 0
        buf = np.empty((self.buf.shape[0], 4, new.size))
        buf[:, :, have] = self.buf[:, :, src[have]]
        self.buf = buf
        fresh = np.flatnonzero(~have)
        if self._fresh is not None:  # (two changes before a push: still fresh, at their new indices)
            moved = np.full(old.size, False)
            moved[self._fresh] = True
            fresh = np.union1d(fresh, np.flatnonzero(have)[moved[src[have]]])
        self._fresh = fresh if fresh.size else None

    def ago(self, d: int) -> np.ndarray:
        assert 0 <= d < self.buf.shape[0] and self.count > 0, (d, self.count)
        return self.buf[(self.count - 1 - d) % self.buf.shape[0]]
