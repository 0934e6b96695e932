"""The switch log: every change of an influence graph, as the edges that
appeared and disappeared. Pure numpy.

Section V treats the Y and X laws as switched systems: the graphs change
whenever a car enters or leaves a cone (and when an obstacle appears). At
every switch each car redistributes its weights so its in-weight stays W
(Theorem 5.1); the sensing module does that. This module only records the
switches: on a tick whose graph differs from the previous tick's, the edge
sets are diffed (vectorised, over edge keys ``src * size + tgt``) and kept as
a :class:`Switch`. Ticks without a switch cost nothing here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sandbox.model.graphs import Graph, NodeLayout, target_hash_sums

__all__ = ["Switch", "SwitchLog", "edge_diff"]


class Switch(NamedTuple):
    """One switch of one graph."""

    tick: int
    t_s: float
    axis: str
    """'y' or 'x'."""
    appeared: np.ndarray
    """``(k, 2)`` node indices (src, tgt) of edges that are new at ``tick``."""
    disappeared: np.ndarray
    """``(k, 2)`` node indices of edges present at ``tick - 1`` and gone at ``tick``."""

    def as_dict(self, layout: NodeLayout, car_ids) -> dict:
        """Summary form, with the ids of :meth:`NodeLayout.label` (car ids, 0, B<l>, BR<l>, O<i>)."""
        lab = lambda e: [layout.label(int(e[0]), car_ids), layout.label(int(e[1]), car_ids)]  # noqa: E731
        return {"tick": self.tick, "t_s": self.t_s, "axis": self.axis,
                "appeared": [lab(e) for e in self.appeared], "disappeared": [lab(e) for e in self.disappeared]}

    def text(self, layout: NodeLayout, car_ids, limit: int = 12) -> str:
        """One line for the recording's event log."""

        def fmt(edges: np.ndarray) -> str:
            parts = [f"{layout.label(int(s), car_ids)}->{layout.label(int(t), car_ids)}" for s, t in edges[:limit]]
            more = f" (+{edges.shape[0] - limit} more)" if edges.shape[0] > limit else ""
            return (", ".join(parts) + more) if parts else "none"

        return (f"switch {self.axis.upper()} graph: +{self.appeared.shape[0]} edges [{fmt(self.appeared)}], "
                f"-{self.disappeared.shape[0]} edges [{fmt(self.disappeared)}]")


def _sums(g: Graph, size: int) -> np.ndarray:
    if g.tsum is not None and g.tsum.shape[0] == size:
        return g.tsum
    return target_hash_sums(g.src, g.tgt, size)


def edge_diff(before: Graph, after: Graph, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Edges of ``after`` not in ``before`` and of ``before`` not in ``after``, as ``(k, 2)`` arrays.

    Only the targets whose in-edges changed are diffed (found by per-target
    hash sums in one pass), so a switch that moves a few edges of a large
    graph costs O(edges), not a sort of every edge.
    """
    changed = _sums(before, size) != _sums(after, size)
    changed |= np.bincount(before.tgt, minlength=size) != np.bincount(after.tgt, minlength=size)
    mb, ma = changed[before.tgt], changed[after.tgt]
    kb = before.src[mb].astype(np.int64) * size + before.tgt[mb]
    ka = after.src[ma].astype(np.int64) * size + after.tgt[ma]
    new = np.setdiff1d(ka, kb, assume_unique=True)
    gone = np.setdiff1d(kb, ka, assume_unique=True)
    return np.column_stack((new // size, new % size)), np.column_stack((gone // size, gone % size))


class SwitchLog:
    """All switches of a run; ``counts`` per axis go into the summary's ``switches``."""

    def __init__(self, layout: NodeLayout, car_ids: np.ndarray, keep: int = 100_000):
        self.layout = layout
        self.car_ids = car_ids
        self.keep = keep
        """At most this many switches are kept (all are counted)."""
        self.switches: list[Switch] = []
        self.counts = {"y": 0, "x": 0}

    def record(self, tick: int, t_s: float, axis: str, before: Graph, after: Graph) -> Switch:
        """Diff two consecutive graphs of ``axis`` (call only when they differ)."""
        new, gone = edge_diff(before, after, self.layout.size)
        sw = Switch(tick, t_s, axis, new, gone)
        self.counts[axis] += 1
        if len(self.switches) < self.keep:
            self.switches.append(sw)
        return sw

    def summary(self, limit: int = 200) -> dict:
        """Counts, and the first ``limit`` switches with their edges."""
        return {
            **self.counts,
            "log": [s.as_dict(self.layout, self.car_ids) for s in self.switches[:limit]],
            "log_truncated": len(self.switches) > limit or sum(self.counts.values()) > len(self.switches),
        }
