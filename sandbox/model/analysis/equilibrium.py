"""Where the linear system settles, and where the paper says it settles.

Pure numpy/scipy: the paper's prediction (gap g_y/W per level, ``x = x_boundary
+ g_x x_f``, ``v = v0``) and the equilibrium the linear system really has,
solved from ``L~ d = g_y`` (offsets behind the leader) and
``L~ x = g_x C + S x_sources`` (eq. (13) with the boundary inputs).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sandbox.model.analysis.assumptions import graph_levels
from sandbox.model.analysis.spectrum import reduced_laplacian
from sandbox.model.graphs import Graph, NodeLayout
from sandbox.model.laws import right_boundary_xf

__all__ = ["Equilibrium", "equilibrium", "level_gaps", "node_xf", "solve_reduced"]


def level_gaps(offset_m: np.ndarray, levels: np.ndarray) -> list[float]:
    """Leader to level 1, then level to level, of the mean offset behind the leader per level [m].

    ``offset_m`` is each car's distance behind the leader, ``levels`` its
    level (1-based); a level without cars is skipped.
    """
    if not levels.size:
        return []
    n_lv = int(levels.max())
    cnt = np.bincount(levels, minlength=n_lv + 1)
    mean = np.bincount(levels, weights=offset_m, minlength=n_lv + 1) / np.maximum(cnt, 1)
    gaps, prev = [], 0.0
    for lv in range(1, n_lv + 1):
        if cnt[lv]:
            gaps.append(float(mean[lv] - prev))
            prev = mean[lv]
    return gaps

def node_xf(layout: NodeLayout, x_f: np.ndarray, road_width_m: float, g_x: float) -> np.ndarray:
    """x_f of every node on a straight road: the cars' own, 0 at the left boundary, the right boundary's
    from :func:`sandbox.model.laws.right_boundary_xf` (as the run fills them)."""
    xf = np.zeros(layout.size)
    xf[layout.cars] = x_f
    xf[layout.rights] = right_boundary_xf(road_width_m, g_x)
    return xf


@dataclass(frozen=True)
class Equilibrium:
    """Where the linear system settles, and where the paper says it settles."""

    y_offset_m: np.ndarray | None
    """Solved distance of every car behind the leader, d = L~^-1 g_y [m] (None: no moving equilibrium)."""
    paper_offset_m: np.ndarray
    """The paper's: level l sits l g_y/W behind the leader [m]."""
    level_gaps_m: list
    """Solved gaps: leader to level 1, then level to level (mean offsets per level) [m]."""
    paper_gap_m: float
    """g_y / W [m] (mean g_y when per car)."""
    x_m: np.ndarray | None
    """Solved lateral positions [m] (None when L~^x is singular)."""
    paper_x_m: np.ndarray
    """x_boundary + g_x x_f [m]."""
    v_mps: float
    levels: np.ndarray
    detail: str = ""

    def as_dict(self, ids) -> dict:
        keys = _id_keys(ids)
        d = {
            "paper_level_gap_m": self.paper_gap_m,
            "level_gaps_m": [float(v) for v in self.level_gaps_m],
            "v_mps": self.v_mps,
            "x_m": _by_id(ids, keys, self.x_m),
            "paper_x_m": _by_id(ids, keys, self.paper_x_m, none=False),
            "offset_behind_leader_m": _by_id(ids, keys, self.y_offset_m),
        }
        if self.y_offset_m is not None and len(self.level_gaps_m):
            d["max_gap_deviation_from_paper_m"] = float(np.max(np.abs(np.asarray(self.level_gaps_m)
                                                                      - self.paper_gap_m)))
        if self.x_m is not None:
            d["max_x_deviation_from_paper_m"] = float(np.max(np.abs(self.x_m - self.paper_x_m))) \
                if self.x_m.size else 0.0
        if self.detail:
            d["detail"] = self.detail
        return d


def _id_keys(ids) -> list[str] | None:
    """``[str(int(i)) for i in ids]`` for an integer id array (``tolist`` gives those very ints), else None."""
    if isinstance(ids, np.ndarray) and ids.ndim == 1 and ids.dtype.kind in "iu":
        return list(map(str, ids.tolist()))
    return None


def _by_id(ids, keys: list[str] | None, values, none: bool = True) -> dict:
    """``{str(int(i)): float(v) for i, v in zip(ids, values)}`` (``none``: None for every car when ``values`` is
    None); ``keys``: :func:`_id_keys` of ``ids``. With the keys and a float array, from ``tolist``: the very
    floats ``float(v)`` gives, zipped in the same order (the shorter ends it, a repeated id keeps its last)."""
    if none and values is None:
        values = [None] * len(ids)
        if keys is not None:
            return dict(zip(keys, values))
        return {str(int(i)): v for i, v in zip(ids, values)}
    if keys is not None and isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype.kind == "f":
        return dict(zip(keys, values.tolist()))
    return {str(int(i)): float(v) for i, v in zip(ids, values)}


def solve_reduced(L: sp.spmatrix, rhs: np.ndarray) -> np.ndarray | None:
    """Solve ``L~ x = rhs``; None when L is singular (checked by the residual, no dense rank test)."""
    if L.shape[0] == 0:
        return np.zeros(0)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            if L.shape[0] <= 64:
                sol = np.linalg.solve(L.toarray(), rhs)
            else:
                sol = spla.spsolve(sp.csc_matrix(L), rhs)
        except (np.linalg.LinAlgError, RuntimeError):
            return None
    if not np.all(np.isfinite(sol)):
        return None
    scale = max(float(np.abs(rhs).max(initial=0.0)), 1.0)
    if float(np.abs(L @ sol - rhs).max(initial=0.0)) > 1e-8 * scale * max(1.0, float(np.abs(sol).max())):
        return None
    return sol


def y_offsets(gy: Graph, layout: NodeLayout, g_y: np.ndarray) -> tuple[np.ndarray | None, str | None]:
    """Eq. (9): the distance of every car behind the leader at equilibrium, ``d = L~^-1 g_y``, or None with
    the reason (a Y source other than the leader and the cars, e.g. an obstacle, leaves no equilibrium
    moving with the leader; a singular L~)."""
    n = layout.n_cars
    if ((gy.src >= n) & (gy.src != layout.leader)).any():
        return None, ("the Y graph has sources other than the leader and cars (obstacles): no equilibrium "
                      "moving with the leader")
    d = solve_reduced(reduced_laplacian(gy, n), g_y.copy())
    return (d, None) if d is not None else (None, "L~^y is singular: no unique Y equilibrium")


def equilibrium(gy: Graph, gx: Graph, layout: NodeLayout, *, g_y, g_x, W: float, C: np.ndarray,
                node_x: np.ndarray, v0: float, levels: np.ndarray | None = None,
                x_boundary: np.ndarray | None = None, x_f: np.ndarray | None = None) -> Equilibrium:
    """Solve the equilibria of eq. (2) and eq. (4) on the given graphs.

    Y (eq. (9)): ``sum_j w_ij (y_j - y_i) = g_y,i``; with ``y = y0 - d`` and the
    rows of L summing to zero this is ``L~ d = g_y`` (a Y source other than the
    leader, e.g. an obstacle, leaves no equilibrium moving with the leader).
    X (eq. (13)): ``L x = g_x C`` over the car rows, i.e.
    ``L~ x = g_x C + sum_{j not a car} w_ij x_j``.
    """
    n = layout.n_cars
    g_y = np.broadcast_to(np.asarray(g_y, dtype=float), (n,))
    g_xv = np.broadcast_to(np.asarray(g_x, dtype=float), (n,))
    if levels is None:
        levels = graph_levels(gy, n, layout.leader)
    detail = []
    d, why = y_offsets(gy, layout, g_y)
    if why:
        detail.append(why)
    gap = float(np.mean(g_y)) / W
    paper_off = levels * gap
    gaps = level_gaps(d, levels) if d is not None else []
    src_x = gx.src >= n
    rhs = g_xv * np.asarray(C, dtype=float) + np.bincount(gx.tgt[src_x], weights=gx.w[src_x] * node_x[gx.src[src_x]],
                                                          minlength=n)
    x = solve_reduced(reduced_laplacian(gx, n), rhs)
    if x is None:
        detail.append("L~^x is singular: no unique X equilibrium")
    xb = np.zeros(n) if x_boundary is None else x_boundary
    paper_x = xb + g_xv * (np.zeros(n) if x_f is None else x_f)
    return Equilibrium(d, paper_off, gaps, gap, x, paper_x, float(v0), levels, "; ".join(detail))
