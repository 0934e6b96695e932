"""Levels, depths and the assumptions the theorems rest on.

Pure numpy/scipy: A3/B4 (a directed spanning tree rooted at the leader / at a
boundary node), equal in-weight W (Theorems 3.1, 5.1), A5 (influence within
one level), A4's levels over the Y graph, and the obstacle Corollary of
Section V. Each assumption is a :class:`Check` naming the cars or edges that
break it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from sandbox.model.analysis.spectrum import car_edges
from sandbox.model.graphs import Graph, NodeLayout, levels_from_edges

__all__ = ["Check", "car_depths", "check_assumptions", "fmt_list", "graph_levels"]

@dataclass(frozen=True)
class Check:
    """One assumption: does it hold, and which cars/edges break it."""

    holds: bool
    detail: str
    cars: tuple[int, ...] = ()
    """Ids of the cars that break it (empty when it holds, or when no car is to blame)."""

    def as_dict(self) -> dict:
        return {"holds": bool(self.holds), "detail": self.detail}



def _reach(g: Graph, n_nodes: int, roots: np.ndarray) -> np.ndarray:
    """Nodes reachable from ``roots`` along the directed edges.

    One breadth-first search in compiled code (``scipy.sparse.csgraph``) from an extra node with an edge to
    every root: the nodes it reaches are the roots' (a frontier of sparse-row slices per hop cost ~50 us a
    hop, ~20 ms on a 10,000-car formation's 250 levels)."""
    seen = np.zeros(n_nodes, dtype=bool)
    seen[roots] = True
    if g.n_edges == 0:
        return seen
    roots = np.asarray(roots, dtype=np.int64).reshape(-1)
    src = np.concatenate((np.asarray(g.src, dtype=np.int64), np.full(roots.shape[0], n_nodes, dtype=np.int64)))
    tgt = np.concatenate((np.asarray(g.tgt, dtype=np.int64), roots))
    A = sp.csr_matrix((np.ones(src.shape[0]), (src, tgt)), shape=(n_nodes + 1, n_nodes + 1))
    order = csg.breadth_first_order(A, n_nodes, directed=True, return_predecessors=False)
    seen[order[order < n_nodes]] = True
    return seen


def graph_levels(g: Graph, n_cars: int, leader: int) -> np.ndarray:
    """Levels of the cars over a Y graph (A4), 1-based; 0 for a car no path from the leader reaches.

    On a one-level graph this is the number of hops from the leader. With
    influence over several levels, hops would merge levels (a car two levels
    back is two hops away along its direct edge and three along the chain), so
    on an acyclic car graph a level is the longest path from the leader, which
    equals the hop count whenever A5 holds. A cyclic Y graph falls back to hops.
    """
    n = n_cars
    seen = _reach(g, max(n, leader + 1, int(g.src.max(initial=0)) + 1), np.array([leader]))[:n]
    car = car_edges(g, n) & seen[np.minimum(g.src, n - 1)] if n else car_edges(g, n)
    sub = Graph(g.src[car], g.tgt[car], g.w[car])
    depth, cycle = car_depths([sub], n)
    level = np.zeros(n, dtype=np.int64)
    if depth is not None:
        from_leader = np.zeros(n, dtype=bool)
        from_leader[g.tgt[g.src == leader]] = True
        # Longest path: relax in topological order (depth order is one).
        order = np.argsort(depth, kind="stable")
        A = sp.csr_matrix((np.ones(sub.n_edges), (sub.tgt, sub.src)), shape=(n, n))
        for i in order:
            if not seen[i]:
                continue
            preds = A.indices[A.indptr[i]:A.indptr[i + 1]]
            best = int(level[preds].max()) + 1 if preds.size and level[preds].max() > 0 else 0
            level[i] = max(best, 1 if from_leader[i] else 0)
        return level
    size = max(int(max(g.src.max(initial=0), g.tgt.max(initial=0))) + 1, leader + 1)
    if g.n_edges == 0:
        return level
    A = sp.csr_matrix((np.ones(g.n_edges), (g.src, g.tgt)), shape=(size, size))
    frontier = np.array([leader])
    hops = 0
    mark = np.zeros(size, dtype=bool)
    mark[leader] = True
    while frontier.size:
        hops += 1
        nxt = np.unique(A[frontier].indices)
        nxt = nxt[(~mark[nxt]) & (nxt < n)]
        mark[nxt] = True
        level[nxt] = hops
        frontier = nxt
    return level


def car_depths(graphs: list[Graph], n_cars: int) -> tuple[np.ndarray | None, list]:
    """Longest-path depth of every car in the union of the graphs' car-to-car edges.

    Returns ``(depth, cycle)``: ``depth`` is None and ``cycle`` names cars of a
    directed cycle when the union is not acyclic (no shared topological order).
    """
    n = n_cars
    src = np.concatenate([g.src[car_edges(g, n)] for g in graphs]) if graphs else np.zeros(0, np.int64)
    tgt = np.concatenate([g.tgt[car_edges(g, n)] for g in graphs]) if graphs else np.zeros(0, np.int64)
    if src.size == 0:
        return np.zeros(n, dtype=np.int64), []
    # Kahn's algorithm over the union (one vectorised round per depth, touching only the frontier's successors).
    level = levels_from_edges(src, tgt, np.zeros(0, dtype=np.int64), n)
    if not level.all():  # a car never released: the union has a directed cycle
        A = sp.csr_matrix((np.ones(src.size), (src, tgt)), shape=(n, n))
        n_comp, label = csg.connected_components(A, directed=True, connection="strong")
        sizes = np.bincount(label)
        c = int(np.argmax(sizes))
        return None, np.flatnonzero(label == c).tolist()
    return level - 1, []


def fmt_list(items, limit: int = 8) -> str:
    items = list(items)
    text = ", ".join(str(i) for i in items[:limit])
    return text + (f", ... ({len(items)} in all)" if len(items) > limit else "")


def reached_along_chain(g: Graph, n_cars: int, size: int, roots: np.ndarray, chain) -> bool:
    """True only when every car is reachable from ``roots`` along ``g``'s edges (what :func:`_reach` would say of
    cars 0..n-1), shown by ``chain`` (per car an integer >= 1, e.g. its level): set a root's value to 0 and any
    other node's to -1; when every car that is not a root has an in-edge from a node whose value is its own
    minus 1, induction on the value reaches it: a car of value v >= 1 has an in-neighbour of value v - 1 >= 0,
    a root (reached) or a car of value v - 1 (reached). False: not shown (search)."""
    if chain is None or n_cars == 0:
        return False
    c = np.asarray(chain)
    if c.shape != (n_cars,) or c.dtype.kind not in "iu" or int(c.min()) < 1:
        return False
    pot = np.full(size, -1, dtype=np.int64)
    pot[:n_cars] = c
    pot[roots] = 0
    to_car = g.tgt < n_cars
    t = g.tgt[to_car]
    step = pot[g.src[to_car]] == pot[t] - 1
    hit = np.zeros(n_cars, dtype=bool)
    hit[t[step]] = True
    hit[roots[roots < n_cars]] = True
    return bool(hit.all())


def check_assumptions(axis: str, g: Graph, layout: NodeLayout, ids, W: float, levels: np.ndarray,
                 wi: np.ndarray, chain: np.ndarray | None = None) -> dict[str, Check]:
    """The assumptions of one axis on one graph (module docstring). ``chain``: per car, integers along which the
    spanning tree may be shown without a search (:func:`reached_along_chain`; the levels for Y)."""
    n = layout.n_cars
    lab = lambda node: layout.label(int(node), ids)  # noqa: E731
    out: dict[str, Check] = {}
    # A3 (Y) / B4 (X): directed spanning tree from the leader / a boundary node.
    if axis == "y":
        roots = np.array([layout.leader])
        root_name = "the leader (node 0)"
    else:
        roots = np.arange(layout.boundaries.start, layout.boundaries.stop)
        root_name = "a boundary node"
    obstacle = g.src >= layout.obstacles.start
    any_obstacle = bool(obstacle.any())
    # (no obstacle source: the graph itself, the very edges the copies would hold)
    tree_g = Graph(g.src[~obstacle], g.tgt[~obstacle], g.w[~obstacle]) if any_obstacle else g
    if reached_along_chain(tree_g, n, layout.size, roots, chain):
        seen = np.ones(n, dtype=bool)  # (every car reached: what the search would find)
    else:
        seen = _reach(tree_g, layout.size, roots)[:n]
    missing = np.flatnonzero(~seen)
    out["spanning_tree"] = Check(
        missing.size == 0,
        f"every car has a directed path from {root_name}" if missing.size == 0 else
        f"cars {fmt_list(int(ids[i]) for i in missing)} have no directed path from {root_name}",
        tuple(int(ids[i]) for i in missing))
    # Equal in-weight W (Theorems 3.1, 5.1).
    off = np.flatnonzero(np.abs(wi - W) > 1e-9 * max(W, 1.0))
    out["equal_in_weight"] = Check(
        off.size == 0,
        f"every car's in-weight is W = {W:g}" if off.size == 0 else
        f"in-weight differs from W = {W:g} at cars {fmt_list(f'{int(ids[i])} ({wi[i]:.4g})' for i in off)}",
        tuple(int(ids[i]) for i in off))
    # A5: influence within one level.
    car = car_edges(g, n)
    s, t = g.src[car], g.tgt[car]
    if axis == "y":
        ls, lt = levels[s], levels[t]  # (each gathered once: the same values as levels[s], levels[t] each time)
        bad = ls != lt - 1
        bad |= (ls == 0) | (lt == 0)
        lead = g.src == layout.leader
        bad_lead = np.flatnonzero(lead & (levels[np.minimum(g.tgt, n - 1)] != 1))
        rule = "from the level directly above"
    else:
        gap = levels[t] - levels[s]
        bad = (gap != 0) & (gap != 1)
        bnd = (g.src >= layout.boundaries.start) & (g.src < layout.boundaries.stop)
        blv = np.where(g.src < layout.rights.start, g.src - layout.boundary_left(0),
                       g.src - layout.boundary_right(0))
        bgap = levels[np.minimum(g.tgt, n - 1)] - blv
        bad_lead = np.flatnonzero(bnd & (bgap != 0) & (bgap != 1))
        rule = "from the car's own level or the one above"
    bad_edges = [f"{lab(a)}->{lab(b)} (levels {levels[a]}->{levels[b]})" for a, b in zip(s[bad], t[bad])]
    bad_edges += [f"{lab(g.src[e])}->{lab(g.tgt[e])}" for e in bad_lead]
    bad_cars = np.unique(np.concatenate((t[bad], g.tgt[bad_lead]))).astype(np.int64)
    out["one_level"] = Check(
        not bad_edges,
        f"every influence comes {rule}" if not bad_edges else
        f"edges reaching beyond one level: {fmt_list(bad_edges)}",
        tuple(int(ids[i]) for i in bad_cars if i < n))
    # Corollary (Section V, Obstacles).
    obs_t = np.unique(g.tgt[obstacle])
    other = np.zeros(n, dtype=bool)
    other[g.tgt[~obstacle] if any_obstacle else g.tgt] = True
    lonely = obs_t[~other[obs_t]]
    out["obstacle_corollary"] = Check(
        lonely.size == 0,
        ("no car sees an obstacle" if obs_t.size == 0 else
         f"every car that sees an obstacle also sees another node (cars {fmt_list(int(ids[i]) for i in obs_t)})")
        if lonely.size == 0 else
        f"cars {fmt_list(int(ids[i]) for i in lonely)} see only an obstacle",
        tuple(int(ids[i]) for i in lonely))
    return out

