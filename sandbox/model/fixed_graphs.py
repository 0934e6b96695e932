"""Hand-drawn influence graphs (the scenario's ``graphs:`` key) and periodic impulses (``impulses:``).

Pure numpy. A fixed graph replaces the cone rule on its axis for the whole run:
the cone still runs for the other axis, and with a fixed Y graph the levels
(A4) are hops from the leader over that graph, so the boundary cars of B2
follow them.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.analysis.assumptions import graph_levels
from sandbox.model.analysis.impulses import rotation_targets
from sandbox.model.graphs import Graph, NodeLayout, make_graph
from sandbox.model.sensing import Sensed
from sandbox.spec.scenario import FixedGraphSpec, GraphsSpec, ImpulseSpec

__all__ = ["FixedGraphs", "RotatingImpulse", "node_index", "resolve"]


def node_index(label, ids: np.ndarray, layout: NodeLayout) -> int:
    """Node of a summary id: car id, 0 (leader), B<l>, BR<l>, O<i>."""
    if isinstance(label, str):
        if label.startswith("BR"):
            return layout.boundary_right(int(label[2:]))
        if label.startswith("B"):
            return layout.boundary_left(int(label[1:]))
        if label.startswith("O"):
            return layout.obstacle(int(label[1:]))
        raise ValueError(f"unknown node id {label!r}")
    if label == 0:
        return layout.leader
    pos = int(np.searchsorted(ids, label))
    assert pos < ids.shape[0] and ids[pos] == label, f"car id {label} not in the run"
    return pos


def resolve(spec: FixedGraphSpec, ids: np.ndarray, layout: NodeLayout, W: float) -> Graph:
    """The spec's edges over the run's node space (weights normalised to W per car if asked)."""
    src = np.array([node_index(s, ids, layout) for s, _, _ in spec.edges], dtype=np.int64)
    tgt = np.array([node_index(t, ids, layout) for _, t, _ in spec.edges], dtype=np.int64)
    w = np.array([w for _, _, w in spec.edges], dtype=float)
    if spec.normalize:
        norm = np.bincount(tgt, weights=w, minlength=layout.n_cars)
        w = W * w / norm[tgt]
    return make_graph(src, tgt, w)


class FixedGraphs:
    """Applies ``graphs:`` to what the cones sensed, every tick (no allocation beyond the level pass)."""

    def __init__(self, graphs: GraphsSpec, W: float, ids: np.ndarray, layout: NodeLayout):
        self.layout = layout
        self.y = resolve(graphs.y, ids, layout, W) if graphs.y is not None else None
        self.x = resolve(graphs.x, ids, layout, W) if graphs.x is not None else None
        self._levels = None
        if self.y is not None:
            lv = graph_levels(self.y, layout.n_cars, layout.leader)
            self._levels = np.maximum(lv, 1)

    @staticmethod
    def needed(graphs: GraphsSpec | None) -> bool:
        """Whether a scenario's ``graphs:`` replaces the cone rule on any axis."""
        return graphs is not None and (graphs.y is not None or graphs.x is not None)

    def apply(self, sensed: Sensed, x: np.ndarray) -> Sensed:
        y_graph = self.y if self.y is not None else sensed.y
        x_graph = self.x if self.x is not None else sensed.x
        if self._levels is None:
            return sensed._replace(y=y_graph, x=x_graph)
        levels = self._levels
        n_levels = int(levels.max()) if levels.size else 0
        order = np.lexsort((x, levels))
        lv_sorted = levels[order]
        first = np.searchsorted(lv_sorted, np.arange(1, n_levels + 1), side="left")
        last = np.searchsorted(lv_sorted, np.arange(1, n_levels + 1), side="right") - 1
        # A level no car has keeps a valid (if meaningless) index.
        first = np.minimum(first, levels.size - 1)
        last = np.clip(last, 0, levels.size - 1)
        return Sensed(y_graph, x_graph, levels, n_levels, order[first], order[last])


class RotatingImpulse:
    """``impulses.rotate_y``: every ``every_s``, reset each car's g_y so the Y position error rotates
    by ``angle_deg`` in pairs of cars (see :func:`sandbox.model.analysis.rotation_targets`)."""

    def __init__(self, spec: ImpulseSpec, dt_s: float, layout: NodeLayout):
        self.every = max(1, int(round(spec.every_s / dt_s)))
        self.first = int(math.ceil(spec.from_s / dt_s - 1e-9))
        self.last = int(math.floor(spec.until_s / dt_s + 1e-9))
        self.angle = math.radians(spec.angle_deg)
        self.layout = layout
        self.count = 0

    def due(self, tick: int) -> bool:
        return self.first <= tick <= self.last and (tick - self.first) % self.every == 0 and tick > 0

    def apply(self, tick: int, gy: Graph, y_nodes: np.ndarray, g_y: np.ndarray) -> bool:
        """Rewrite ``g_y`` in place when a jump is due; True when it jumped."""
        if not self.due(tick):
            return False
        g_y[:] = rotation_targets(gy, self.layout.n_cars, self.layout.leader, y_nodes, g_y, self.angle)
        self.count += 1
        return True
