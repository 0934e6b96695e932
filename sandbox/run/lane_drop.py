"""A lane drop in the tick of an open road whose walls narrow (:mod:`sandbox.model.lane_drop`).

Called by :class:`sandbox.run.tick.Pipeline` at two points, only for an open road whose wall lines leave some
lateral slot no room (:meth:`LaneDrop.needed`):

1. after sensing (:meth:`LaneDrop.graph`): every car within ``ZONE_M`` of its slot's end moves to the next slot
   inward (x_f - 1; eq. (4) then moves it across) when that slot is free beside it; a car that cannot yet brakes
   for its stop line: its Y in-edges are replaced by one from its own virtual leader node (weight W) placed
   ``g_y / W`` ahead of the stop line at speed 0, so eq. (2) stops it there (the consensus law: only while the
   stop line is nearer than the spacing its cars ahead ask for; IDM: the node is added, and IDM follows the
   nearest node ahead);
2. after the node values (:meth:`LaneDrop.fill`): those virtual leader nodes are placed.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.graphs import NodeLayout, make_graph
from sandbox.model.idm import IDM_DEFAULTS
from sandbox.model.lane_drop import merge_clear, slot_ends
from sandbox.model.road import road_geometry
from sandbox.model.sensing import Sensed
from sandbox.spec.scenario import Scenario

__all__ = ["LaneDrop"]


class LaneDrop:
    """Slot ends, merges and stop lines of one open-road run."""

    ZONE_M = 150.0
    """How far before its slot's end a car may move over [m]."""
    MARGIN_M = 0.5
    """Lateral room a slot keeps from each wall line, and the stop line's distance before the end [m]."""

    def __init__(self, scn: Scenario):
        road = road_geometry(scn.road.width_m, scn.road.left, scn.road.right)
        self.g_x = float(scn.laws.x.g_m)
        n_slots = max(1, int(math.floor(scn.road.width_m / self.g_x))) if self.g_x > 0 else 0
        self.table = slot_ends(road, self.g_x, scn.car.width_m, float(scn.road.length_m), n_slots, self.MARGIN_M)
        self.L, self.w = scn.car.length_m, scn.car.width_m
        self.W = scn.laws.W
        law = scn.laws.y
        self.consensus = law.model == "consensus"
        self.model = law.model
        if self.consensus:
            self.gap_m = max(self.L + 2.0, 0.5 * law.g_m / self.W)
        else:
            p = {**IDM_DEFAULTS, **dict(law.params)}
            self.gap_m = max(self.L + float(p["s0"]), 0.5 * law.g_m / self.W)
        b, k = law.b * self.W, law.k * self.W
        self.lam = (b - math.sqrt(max(b * b - 4 * k, 0.0))) / 2 if b > 0 else 1.0
        self.settling: set[int] = set()
        """Ids of cars that moved over and are not yet at their new slot's centre (0.2 m, 0.2 m/s)."""
        self.node_offset = None
        self.rows = np.zeros(0, dtype=np.int64)
        self.y_stop = np.zeros(0)
        self.merges = 0
        self.most_waiting = 0
        at_entry = self.table.ends[1:, 0]
        self.first_end_m = float(np.min(at_entry[at_entry > 0], initial=math.inf))

    @staticmethod
    def needed(scn: Scenario) -> bool:
        """An open road with wall lines that end a slot somewhere before the exit (slots counted from the left
        wall: ``road.boundary: left``, the default; with another boundary the walls are only walls)."""
        if (scn.road.length_m is None or not (scn.road.left or scn.road.right) or scn.laws.x.g_m <= 0
                or scn.road.boundary != "left"):
            return False
        return bool(np.isfinite(LaneDrop(scn).first_end_m))

    def graph(self, sensed: Sensed, layout: NodeLayout, ids: np.ndarray, st, xf: np.ndarray, left_x: np.ndarray,
              g_y: np.ndarray, open_road) -> Sensed:
        """Merges (``xf`` of the cars and the open road's record of it change in place) and stop lines."""
        n = layout.n_cars
        self.rows = np.zeros(0, dtype=np.int64)
        if n == 0:
            return sensed
        slot = np.rint(xf[:n]).astype(np.int64)
        end = self.table.end_ahead(slot, st.y)
        # a car still moving over keeps the stop line of the slot it is leaving until it is within 0.4 m of its
        # new slot's centre (the body's slot: the highest slot whose centre it has not left by 0.6 g_x)
        body = np.maximum(np.floor((st.x - left_x) / self.g_x + 0.9).astype(np.int64), slot) if self.g_x > 0 else slot
        stop_end = np.minimum(end, self.table.end_ahead(body, st.y))
        near = np.flatnonzero(end - st.y < self.ZONE_M)
        moving = np.flatnonzero((body != slot) & (stop_end - st.y < self.ZONE_M))
        if near.size == 0 and moving.size == 0 and not self.settling:
            return sensed
        widths = np.full(n, self.w)
        goal = left_x + self.g_x * xf[:n]
        blocked = []
        for i in near[np.argsort(-st.y[near])]:  # front first: a merge blocks the same gap for the next
            target = int(slot[i]) - 1
            x_t = float(left_x[i] + self.g_x * target)
            if (target >= 1 and bool(self.table.fits(np.array([target]), st.y[i: i + 1])[0])
                    and merge_clear(st.x, st.y, widths, int(i), x_t, self.gap_m, goal)):
                xf[i] = float(target)
                goal[i] = x_t
                slot[i] = target
                open_road.xf[int(ids[i])] = float(target)
                self.merges += 1
            else:
                blocked.append(int(i))
        if self.settling:
            rows_s = np.searchsorted(ids, np.fromiter(self.settling, dtype=np.int64))
            rows_s = rows_s[(rows_s < n)]
            rows_s = rows_s[np.isin(ids[rows_s], list(self.settling))]
            done = rows_s[(np.abs(st.x[rows_s] - goal[rows_s]) < 0.2) & (np.abs(st.vx[rows_s]) < 0.2)]
            self.settling = set(int(c) for c in ids[rows_s]) - set(int(c) for c in ids[done])
        self.settling |= set(int(c) for c in ids[np.flatnonzero(body != slot)])
        moving = np.flatnonzero(np.isin(ids, list(self.settling))) if self.settling else np.zeros(0, np.int64)
        blocked = sorted(set(blocked) | set(int(i) for i in np.flatnonzero(body != slot)))
        if moving.size:  # eq. (4) takes a car moving over to its new slot from its level's left boundary car
            sensed = sensed._replace(x=self._across(sensed, moving, layout))
        if not blocked:
            return sensed
        rows = np.array(blocked, dtype=np.int64)
        y_stop = stop_end[rows] - self.L / 2 - self.MARGIN_M
        g = sensed.y
        # A car waiting at the end of its slot is not in the way of the cars in the other slots (drivers pass a
        # car waiting at the end of a lane): its out-edges to cars of another slot go, so that they pass it and
        # leave it a gap; a car moving over already belongs to its new slot.
        waiting = np.array([r for r in rows if body[r] == slot[r]], dtype=np.int64)
        if waiting.size:
            from_waiting = np.isin(g.src, waiting)
            other = np.zeros(g.src.shape[0], dtype=bool)
            ok = from_waiting & (g.tgt < n)
            other[ok] = slot[g.src[ok]] != slot[g.tgt[ok]]
            if other.any():
                g = self._without(g, other, layout)
        if self.consensus:
            # the stop line binds when it is nearer than the spacing target of the car's in-neighbours
            node_y = np.concatenate((st.y, np.full(layout.size - n, np.nan)))
            tgt_mask = np.isin(g.tgt, rows)
            bind = np.ones(rows.shape[0], dtype=bool)
            for k, r in enumerate(rows):
                e = tgt_mask & (g.tgt == r)
                src = g.src[e]
                if src.size and np.all(src < n):
                    target = float(np.sum(g.w[e] * node_y[src]) / self.W - g_y[r] / self.W)
                    # or when it is near enough that eq. (2) could not stop there without overshoot from this
                    # speed (the slow root lambda of s^2 + bW s + kW: stop within v / lambda)
                    bind[k] = y_stop[k] < target or y_stop[k] - st.y[r] < st.vy[r] / self.lam
            rows, y_stop = rows[bind], y_stop[bind]
            keep = ~np.isin(g.tgt, rows)
            src, tgt, w = g.src[keep], g.tgt[keep], g.w[keep]
            self.node_offset = np.asarray(g_y, dtype=float)[rows] / self.W
        else:
            src, tgt, w = g.src, g.tgt, g.w
            self.node_offset = np.full(rows.shape[0], self.L)
        self.most_waiting = max(self.most_waiting, len(blocked))
        self.rows, self.y_stop = rows, y_stop
        if rows.size == 0:
            return sensed._replace(y=g)
        src = np.concatenate((src, layout.virtual_leader(0) + rows))
        tgt = np.concatenate((tgt, rows))
        w = np.concatenate((w, np.full(rows.shape[0], self.W)))
        y = make_graph(src, tgt, w, layout.size, canonical=False, equal_split=g.equal_split)
        return sensed._replace(y=y)

    def _across(self, sensed: Sensed, moving: np.ndarray, layout: NodeLayout):
        """The X graph with each moving car's in-edges replaced by one from its level's left boundary car
        (weight W): a car alone at its level senses nobody across, and would otherwise stay where it is."""
        g = sensed.x
        keep = ~np.isin(g.tgt, moving)
        src = np.concatenate((g.src[keep], layout.boundary_left(np.asarray(sensed.levels)[moving])))
        tgt = np.concatenate((g.tgt[keep], moving))
        w = np.concatenate((g.w[keep], np.full(moving.shape[0], self.W)))
        return make_graph(src, tgt, w, layout.size, canonical=False, equal_split=g.equal_split)

    def _without(self, g, drop: np.ndarray, layout: NodeLayout):
        """``g`` without the edges ``drop``; each car that lost an edge has its remaining in-weights scaled back to
        W, and a car left with none is a head again (the consensus law: its virtual leader; IDM: the free road)."""
        hit = np.unique(g.tgt[drop])
        src, tgt, w = g.src[~drop], g.tgt[~drop], g.w[~drop].copy()
        touched = np.isin(tgt, hit)
        if touched.any():
            sums = np.bincount(tgt[touched], weights=w[touched], minlength=layout.size)
            w[touched] *= self.W / sums[tgt[touched]]
        alone = np.setdiff1d(hit, tgt)
        if alone.size and self.consensus:
            src = np.concatenate((src, layout.virtual_leader(0) + alone))
            tgt = np.concatenate((tgt, alone))
            w = np.concatenate((w, np.full(alone.shape[0], self.W)))
        return make_graph(src, tgt, w, layout.size, canonical=False, equal_split=g.equal_split)

    def fill(self, nodes, layout: NodeLayout) -> None:
        """The stop lines' nodes: each blocked car's virtual leader, at speed 0."""
        if self.rows.size == 0:
            return
        v = layout.virtual_leader(0) + self.rows
        nodes.y[v] = self.y_stop + self.node_offset
        nodes.vy[v] = 0.0
        nodes.vx[v] = 0.0

    def summary(self) -> dict:
        return {"law": self.model, "merges": self.merges, "most_waiting_to_merge": self.most_waiting,
                "first_slot_end_y_m": self.first_end_m, "zone_m": self.ZONE_M, "merge_gap_m": self.gap_m,
                "rule": "a car within zone_m of its slot's end moves one slot inward when no car is within "
                        "merge_gap_m of it there; until then it brakes for a stop line before the end"}
