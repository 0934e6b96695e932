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

__all__ = ["Switch", "SwitchLog", "edge_diff", "target_counts"]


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
            # (tolist: the nodes as Python ints, what int() of each numpy row's entries gives)
            parts = [f"{layout.label(s, car_ids)}->{layout.label(t, car_ids)}" for s, t in edges[:limit].tolist()]
            more = f" (+{edges.shape[0] - limit} more)" if edges.shape[0] > limit else ""
            return (", ".join(parts) + more) if parts else "none"

        return (f"switch {self.axis.upper()} graph: +{self.appeared.shape[0]} edges [{fmt(self.appeared)}], "
                f"-{self.disappeared.shape[0]} edges [{fmt(self.disappeared)}]")


def _sums(g: Graph, size: int) -> np.ndarray:
    if g.tsum is not None and g.tsum.shape[0] == size:
        return g.tsum
    return target_hash_sums(g.src, g.tgt, size)


def target_counts(g: Graph, size: int) -> np.ndarray:
    """In-degree of every node of ``g`` (length ``size``): what :func:`edge_diff` compares besides the sums."""
    return np.bincount(g.tgt, minlength=size)


_SMALL = 512
"""Up to this many keys on the changed targets, the set difference is taken with Python sets (np.isin's
sort and its wrappers cost more than the few hundred hashes)."""


def edge_diff(before: Graph, after: Graph, size: int, before_counts: np.ndarray | None = None,
              after_counts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Edges of ``after`` not in ``before`` and of ``before`` not in ``after``, as ``(k, 2)`` arrays.

    Only the targets whose in-edges changed are diffed (found by per-target
    hash sums and in-degrees in one pass), so a switch that moves a few edges of a large
    graph costs O(edges), not a sort of every edge. Each graph's edges are a set (no edge twice);
    the new edges come in ``after``'s order, the gone ones in ``before``'s. ``before_counts`` /
    ``after_counts``: :func:`target_counts` of the graphs when known (the switch log keeps the last one).
    """
    changed = _sums(before, size) != _sums(after, size)
    cb = target_counts(before, size) if before_counts is None else before_counts
    ca = target_counts(after, size) if after_counts is None else after_counts
    changed |= cb != ca
    # (take and flatnonzero for the masks' [], on the changed targets' edges only: the same keys, in order)
    ib = changed.take(before.tgt).nonzero()[0]
    ia = changed.take(after.tgt).nonzero()[0]
    kb = before.src.take(ib).astype(np.int64) * size + before.tgt.take(ib)
    ka = after.src.take(ia).astype(np.int64) * size + after.tgt.take(ia)
    if ka.shape[0] + kb.shape[0] <= _SMALL:  # (np.setdiff1d(.., assume_unique=True) keeps its first array's order)
        la, lb = ka.tolist(), kb.tolist()
        sa, sb = set(la), set(lb)
        # (divmod of the non-negative keys: the rows of column_stack((keys // size, keys % size)))
        new = [divmod(k, size) for k in la if k not in sb]
        gone = [divmod(k, size) for k in lb if k not in sa]
        return np.array(new, dtype=np.int64).reshape(-1, 2), np.array(gone, dtype=np.int64).reshape(-1, 2)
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
        self._last: dict[str, tuple] = {}
        """Per axis, the last ``after`` graph's target array and :func:`target_counts` (the next switch's
        ``before`` is that very graph when the graphs changed on consecutive ticks, or kept since)."""

    def record(self, tick: int, t_s: float, axis: str, before: Graph, after: Graph, known: tuple | None = None
               ) -> Switch:
        """Diff two consecutive graphs of ``axis`` (call only when they differ). ``known``: ``(before, after,
        appeared, disappeared)`` when the edges that came and went are known (sensing's
        :attr:`sandbox.model.sensing.SensingCache.x_switch`), used when ``before`` and ``after`` are those very
        graphs: the rows :func:`edge_diff` gives, in its order (tests/model/test_graphs3_exact.py)."""
        if known is not None and known[0] is before and known[1] is after:
            self._last.pop(axis, None)  # (no in-degrees of ``after``: the next diff counts them)
            sw = Switch(tick, t_s, axis, known[2], known[3])
        else:
            size = self.layout.size
            last = self._last.get(axis)
            cb = last[1] if last is not None and last[0] is before.tgt else None
            ca = target_counts(after, size)
            new, gone = edge_diff(before, after, size, cb, ca)
            self._last[axis] = (after.tgt, ca)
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
