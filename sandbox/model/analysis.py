"""Stability and equilibrium analysis of one influence graph, and of a set of them.

Pure numpy/scipy. Everything is computed from the paper's linear model of the
laws (Sections III-VI), never from a simulation:

* the reduced Laplacian ``L~`` (car rows and car columns of the Laplacian; the
  leader, boundary cars and obstacles are inputs, eq. (3) and (5));
* ``Gamma = [[0, I], [-k L~, -b L~]]`` (eq. (6) and (11)) and its spectrum.
  Because ``det(lambda^2 I + lambda b L~ + k L~) = prod_mu (lambda^2 + b mu lambda + k mu)``
  (``L~`` is triangularisable, and each triangular factor gives one scalar
  quadratic), the eigenvalues of Gamma are the roots of
  ``lambda^2 + b mu lambda + k mu = 0`` for every eigenvalue ``mu`` of ``L~``.
  The eigenvalues of ``L~`` come from its structure: strongly connected
  components in topological order make ``L~`` block triangular, so a car in no
  directed cycle contributes its diagonal entry (its in-weight); only the
  cyclic blocks need an eigenvalue solver. A bare ``eigvals(Gamma)`` is only a
  cross-check: with equal in-weights every ``mu`` equals W and Gamma has
  Jordan blocks, around which floating-point eigenvalues scatter;
* the gain condition for complex ``mu = alpha + i beta`` (Ren and Atkins 2007,
  which the proof of Theorem 4.1 cites), derived here exactly: the complex
  quadratic ``s^2 + (a1 + i b1) s + (a0 + i b0)`` has both roots in the open
  left half-plane iff ``a1 > 0`` and ``a1 b1 b0 + a1^2 a0 - b0^2 > 0``
  (Routh-Hurwitz for complex coefficients). With ``a1 = b alpha, b1 = b beta,
  a0 = k alpha, b0 = k beta`` this is ``alpha > 0`` and
  ``b^2 / k > beta^2 / (alpha |mu|^2)``. For real ``mu`` only ``mu > 0`` is needed;
* the assumptions the theorems rest on: A3/B4 (directed spanning tree rooted at
  the leader / at a boundary node), equal in-weight W (Theorems 3.1, 5.1), A5
  (influence within one level), and the obstacle Corollary of Section V;
* the equilibrium: the paper's prediction (gap g_y/W per level, ``x = x_boundary
  + g_x x_f``, ``v = v0``) and the one the linear system really has, solved
  from ``L~ d = g_y`` (offsets behind the leader) and
  ``L~ x = g_x C + S x_sources`` (eq. (13) with the boundary inputs);
* the settling time of the slowest mode;
* stability under switching (Theorem 5.1): the paper's ``P = diag(I/q, R)``
  cannot work (the top-left block of ``Gamma^T P + P Gamma`` is identically
  zero); a block-diagonal common Lyapunov function is searched instead;
* impulses (Theorem 6.1): the paper's ``||y~(t+)|| <= ||y~(t)||`` and the
  sufficient condition ``V_P(z(t+)) <= V_P(z(t))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from sandbox.model.graphs import Graph, NodeLayout, in_weight, laplacian_apply

__all__ = [
    "AxisAnalysis",
    "Certificate",
    "Check",
    "Equilibrium",
    "ImpulseCheck",
    "RenAtkins",
    "SETTLING_FRACTION",
    "PairAnalysis",
    "analyse_axis",
    "analyse_pair",
    "car_depths",
    "common_lyapunov",
    "complex_quadratic_stable",
    "equilibrium",
    "gamma_matrix",
    "gamma_roots",
    "graph_levels",
    "impulse_check",
    "laplacian_spectrum",
    "node_xf",
    "paper_form_check",
    "reduced_laplacian",
    "ren_atkins",
    "rotation_targets",
    "settling_time_s",
]

#: A mode has settled when it has decayed to this fraction of its start (2 %).
SETTLING_FRACTION = 0.02
#: Largest car count for which dense cross-checks (eigvals of Gamma) are run.
DENSE_LIMIT = 400
_REL_TOL = 1e-9


@dataclass(frozen=True)
class Check:
    """One assumption: does it hold, and which cars/edges break it."""

    holds: bool
    detail: str

    def as_dict(self) -> dict:
        return {"holds": bool(self.holds), "detail": self.detail}


@dataclass(frozen=True)
class RenAtkins:
    """The gain condition for complex Laplacian eigenvalues (see module docstring)."""

    holds: bool
    gain_ratio: float
    """b^2 / k of the axis."""
    bound: float
    """The largest beta^2 / (alpha |mu|^2) over the eigenvalues mu (0 when all are real)."""
    detail: str


# --------------------------------------------------------------------------
# Laplacian and spectrum
# --------------------------------------------------------------------------


def _car_edges(g: Graph, n: int) -> np.ndarray:
    return (g.src < n) & (g.tgt < n)


def reduced_laplacian(g: Graph, n_cars: int) -> sp.csr_matrix:
    """``L~``: car rows and car columns of the Laplacian (sources outside the cars are inputs).

    ``L~_ii`` is car i's total in-weight (from every source, cars or not),
    ``L~_ij = -w_ij`` for a car j -> car i edge (Section II-A, eq. (3)).
    """
    n = n_cars
    car = _car_edges(g, n)
    rows = np.concatenate((np.arange(n), g.tgt[car]))
    cols = np.concatenate((np.arange(n), g.src[car]))
    vals = np.concatenate((in_weight(g, n), -g.w[car]))
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def laplacian_spectrum(L: sp.spmatrix) -> tuple[np.ndarray, bool]:
    """Eigenvalues of ``L~`` from its structure, and whether the car graph is acyclic.

    Strongly connected components give a block-triangular form: a singleton
    component contributes its diagonal entry exactly, a cyclic one the
    eigenvalues of its (small) diagonal block.
    """
    n = L.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex), True
    A = sp.csr_matrix(L)
    diag = A.diagonal()
    off = A.copy()
    off.setdiag(0)
    off.eliminate_zeros()
    n_comp, label = csg.connected_components(off, directed=True, connection="strong")
    mu = diag.astype(complex)
    if n_comp == n:
        return mu, True
    counts = np.bincount(label, minlength=n_comp)
    for c in np.flatnonzero(counts > 1):
        idx = np.flatnonzero(label == c)
        block = A[idx][:, idx].toarray()
        mu[idx] = np.linalg.eigvals(block)
    return mu, False


def gamma_roots(mu: np.ndarray, k: float, b: float) -> np.ndarray:
    """Roots of ``lambda^2 + b mu lambda + k mu = 0`` for each ``mu`` (2 per mu)."""
    mu = np.asarray(mu, dtype=complex)
    disc = np.sqrt((b * mu) ** 2 - 4.0 * k * mu)
    return np.concatenate(((-b * mu + disc) / 2.0, (-b * mu - disc) / 2.0))


def gamma_matrix(L: np.ndarray, k: float, b: float) -> np.ndarray:
    """Gamma = [[0, I], [-k L~, -b L~]] (eq. (6)), dense."""
    n = L.shape[0]
    return np.block([[np.zeros((n, n)), np.eye(n)], [-k * L, -b * L]])


def complex_quadratic_stable(a1: complex, a0: complex) -> bool:
    """Both roots of ``s^2 + a1 s + a0`` have negative real part (Routh-Hurwitz, complex form)."""
    r1, i1, r0, i0 = a1.real, a1.imag, a0.real, a0.imag
    return bool(r1 > 0 and r1 * i1 * i0 + r1 * r1 * r0 - i0 * i0 > 0)


def ren_atkins(mu: np.ndarray, k: float, b: float) -> RenAtkins:
    """Pass/fail of ``b^2/k > max beta^2 / (alpha |mu|^2)`` with ``alpha > 0`` for all mu."""
    mu = np.asarray(mu, dtype=complex)
    ratio = b * b / k
    alpha, beta = mu.real, mu.imag
    cplx = np.abs(beta) > _REL_TOL * np.maximum(np.abs(mu), 1.0)
    nonpos = alpha <= _REL_TOL * np.maximum(np.abs(mu), 1.0)
    if nonpos.any():
        return RenAtkins(False, ratio, math.inf,
                         f"{int(nonpos.sum())} Laplacian eigenvalue(s) with real part <= 0 "
                         f"(e.g. {_cfmt(mu[nonpos][0])}): no gains stabilise the axis")
    if not cplx.any():
        return RenAtkins(True, ratio, 0.0, "all Laplacian eigenvalues are real and positive: stable for every b, k > 0")
    need = beta[cplx] ** 2 / (alpha[cplx] * np.abs(mu[cplx]) ** 2)
    j = int(np.argmax(need))
    bound = float(need[j])
    worst = mu[cplx][j]
    ok = ratio > bound
    return RenAtkins(ok, ratio, bound,
                     f"complex eigenvalue {_cfmt(worst)} needs b^2/k > {bound:.4g}; "
                     f"b^2/k = {ratio:.4g}: {'holds' if ok else 'FAILS'}")


def settling_time_s(margin: float) -> float:
    """Time for the slowest mode ``exp(margin t)`` to decay to 2 % [s] (inf when not stable)."""
    if not margin < 0:
        return math.inf
    return math.log(1.0 / SETTLING_FRACTION) / -margin


def _cfmt(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}i"


# --------------------------------------------------------------------------
# Levels, depths and the assumptions
# --------------------------------------------------------------------------


def _reach(g: Graph, n_nodes: int, roots: np.ndarray) -> np.ndarray:
    """Nodes reachable from ``roots`` along the directed edges."""
    if g.n_edges == 0:
        seen = np.zeros(n_nodes, dtype=bool)
        seen[roots] = True
        return seen
    A = sp.csr_matrix((np.ones(g.n_edges), (g.src, g.tgt)), shape=(n_nodes, n_nodes))
    seen = np.zeros(n_nodes, dtype=bool)
    seen[roots] = True
    frontier = np.asarray(roots, dtype=np.int64)
    while frontier.size:
        nxt = np.unique(A[frontier].indices)
        nxt = nxt[~seen[nxt]]
        seen[nxt] = True
        frontier = nxt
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
    car = _car_edges(g, n) & seen[np.minimum(g.src, n - 1)] if n else _car_edges(g, n)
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
    src = np.concatenate([g.src[_car_edges(g, n)] for g in graphs]) if graphs else np.zeros(0, np.int64)
    tgt = np.concatenate([g.tgt[_car_edges(g, n)] for g in graphs]) if graphs else np.zeros(0, np.int64)
    if src.size == 0:
        return np.zeros(n, dtype=np.int64), []
    A = sp.csr_matrix((np.ones(src.size), (src, tgt)), shape=(n, n))
    A.sum_duplicates()
    indeg = np.diff(A.tocsc().indptr)
    depth = np.zeros(n, dtype=np.int64)
    frontier = np.flatnonzero(indeg == 0)
    remaining = indeg.copy()
    done = 0
    while frontier.size:
        done += frontier.size
        rows = A[frontier]
        tg = rows.indices
        if tg.size == 0:
            break
        src_rep = np.repeat(frontier, np.diff(rows.indptr))
        np.maximum.at(depth, tg, depth[src_rep] + 1)
        np.subtract.at(remaining, tg, 1)
        cand = np.unique(tg)
        frontier = cand[remaining[cand] == 0]
    if done < n:
        n_comp, label = csg.connected_components(A, directed=True, connection="strong")
        sizes = np.bincount(label)
        c = int(np.argmax(sizes))
        return None, np.flatnonzero(label == c).tolist()
    return depth, []


def _fmt_list(items, limit: int = 8) -> str:
    items = list(items)
    text = ", ".join(str(i) for i in items[:limit])
    return text + (f", ... ({len(items)} in all)" if len(items) > limit else "")


def _assumptions(axis: str, g: Graph, layout: NodeLayout, ids, W: float, levels: np.ndarray,
                 wi: np.ndarray) -> dict[str, Check]:
    n = layout.n_cars
    lab = lambda node: layout.label(int(node), ids)  # noqa: E731
    out: dict[str, Check] = {}
    # A3 (Y) / B4 (X): directed spanning tree from the leader / a boundary node.
    if axis == "y":
        roots = np.array([layout.leader])
        root_name = "the leader (node 0)"
    else:
        roots = np.arange(n + 1, 3 * n + 1)
        root_name = "a boundary node"
    obstacle = g.src >= 3 * n + 1
    tree_g = Graph(g.src[~obstacle], g.tgt[~obstacle], g.w[~obstacle])
    seen = _reach(tree_g, layout.size, roots)[:n]
    missing = np.flatnonzero(~seen)
    out["spanning_tree"] = Check(
        missing.size == 0,
        f"every car has a directed path from {root_name}" if missing.size == 0 else
        f"cars {_fmt_list(int(ids[i]) for i in missing)} have no directed path from {root_name}")
    # Equal in-weight W (Theorems 3.1, 5.1).
    off = np.flatnonzero(np.abs(wi - W) > 1e-9 * max(W, 1.0))
    out["equal_in_weight"] = Check(
        off.size == 0,
        f"every car's in-weight is W = {W:g}" if off.size == 0 else
        f"in-weight differs from W = {W:g} at cars {_fmt_list(f'{int(ids[i])} ({wi[i]:.4g})' for i in off)}")
    # A5: influence within one level.
    car = _car_edges(g, n)
    s, t = g.src[car], g.tgt[car]
    if axis == "y":
        bad = levels[s] != levels[t] - 1
        bad |= (levels[s] == 0) | (levels[t] == 0)
        lead = g.src == layout.leader
        bad_lead = np.flatnonzero(lead & (levels[np.minimum(g.tgt, n - 1)] != 1))
        rule = "from the level directly above"
    else:
        gap = levels[t] - levels[s]
        bad = (gap != 0) & (gap != 1)
        bnd = (g.src > n) & (g.src <= 3 * n)
        blv = np.where(g.src <= 2 * n, g.src - n, g.src - 2 * n)
        bgap = levels[np.minimum(g.tgt, n - 1)] - blv
        bad_lead = np.flatnonzero(bnd & (bgap != 0) & (bgap != 1))
        rule = "from the car's own level or the one above"
    bad_edges = [f"{lab(a)}->{lab(b)} (levels {levels[a]}->{levels[b]})" for a, b in zip(s[bad], t[bad])]
    bad_edges += [f"{lab(g.src[e])}->{lab(g.tgt[e])}" for e in bad_lead]
    out["one_level"] = Check(
        not bad_edges,
        f"every influence comes {rule}" if not bad_edges else
        f"edges reaching beyond one level: {_fmt_list(bad_edges)}")
    # Corollary (Section V, Obstacles).
    obs_t = np.unique(g.tgt[obstacle])
    other = np.zeros(n, dtype=bool)
    other[g.tgt[~obstacle]] = True
    lonely = obs_t[~other[obs_t]]
    out["obstacle_corollary"] = Check(
        lonely.size == 0,
        ("no car sees an obstacle" if obs_t.size == 0 else
         f"every car that sees an obstacle also sees another node (cars {_fmt_list(int(ids[i]) for i in obs_t)})")
        if lonely.size == 0 else
        f"cars {_fmt_list(int(ids[i]) for i in lonely)} see only an obstacle")
    return out


# --------------------------------------------------------------------------
# One axis
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class AxisAnalysis:
    """Stability of one axis on one graph."""

    axis: str
    k: float
    b: float
    W: float
    laplacian_eigenvalues: np.ndarray
    """Eigenvalues mu of L~ (one per car), from the structure."""
    gamma_eigenvalues: np.ndarray
    """Roots of lambda^2 + b mu lambda + k mu (two per car)."""
    margin: float
    """Largest real part of Gamma's eigenvalues [1/s]; < 0 means asymptotically stable."""
    margin_direct: float | None
    """The same from a dense eigvals(Gamma) (None above the dense limit)."""
    residual: float | None
    """max over the structural eigenvalues lambda of sigma_min(Gamma - lambda I) / ||Gamma||."""
    acyclic: bool
    ren_atkins: RenAtkins
    in_weight: np.ndarray
    in_weight_spread: float
    """max - min of the cars' in-weights."""
    assumptions: dict
    levels: np.ndarray = field(repr=False)

    @property
    def stable(self) -> bool:
        return bool(self.margin < 0)

    @property
    def settling_time_s(self) -> float:
        return settling_time_s(self.margin)

    def failing(self) -> dict[str, Check]:
        return {k: v for k, v in self.assumptions.items() if not v.holds}

    def as_dict(self) -> dict:
        mu = self.laplacian_eigenvalues
        return {
            "stable": self.stable,
            "margin": float(self.margin),
            "margin_direct": None if self.margin_direct is None else float(self.margin_direct),
            "eigen_residual": None if self.residual is None else float(self.residual),
            "laplacian_eigenvalues": _complex_list(mu),
            "gamma_eigenvalues_slowest": _complex_list(
                self.gamma_eigenvalues[np.argsort(-self.gamma_eigenvalues.real)][:4]),
            "acyclic": self.acyclic,
            "ren_atkins": {"holds": self.ren_atkins.holds, "gain_ratio": self.ren_atkins.gain_ratio,
                           "bound": self.ren_atkins.bound, "detail": self.ren_atkins.detail},
            "in_weight_spread": float(self.in_weight_spread),
            "settling_time_s": self.settling_time_s,
            "assumptions": {k: v.as_dict() for k, v in self.assumptions.items()},
        }


def _complex_list(z) -> list:
    out = []
    for v in np.asarray(z, dtype=complex):
        out.append(float(v.real) if abs(v.imag) < 1e-12 * max(1.0, abs(v)) else [float(v.real), float(v.imag)])
    return out


def analyse_axis(axis: str, g: Graph, layout: NodeLayout, ids, *, k: float, b: float, W: float,
                 levels: np.ndarray | None = None, cross_check: bool | None = None) -> AxisAnalysis:
    """Analyse one axis ('y' or 'x') of one graph.

    ``levels`` are the cars' levels (hops from the leader over the Y graph);
    for 'y' they are computed from ``g`` when not given. ``cross_check`` runs
    the dense eigenvalue computation of Gamma (default: when n <= 400).
    """
    n = layout.n_cars
    if levels is None:
        levels = graph_levels(g, n, layout.leader) if axis == "y" else np.ones(n, dtype=np.int64)
    levels = np.asarray(levels, dtype=np.int64)
    L = reduced_laplacian(g, n)
    mu, acyclic = laplacian_spectrum(L)
    lam = gamma_roots(mu, k, b)
    margin = float(lam.real.max()) if lam.size else -math.inf
    if np.any(np.abs(mu) < 1e-12):
        margin = max(margin, 0.0)
    wi = in_weight(g, n)
    margin_direct = residual = None
    if cross_check is None:
        cross_check = n <= DENSE_LIMIT
    if cross_check and n:
        G = gamma_matrix(L.toarray(), k, b)
        direct = np.linalg.eigvals(G)
        margin_direct = float(direct.real.max())
        norm = max(np.linalg.norm(G, 2), 1e-300)
        uniq = np.unique(np.round(lam, 12))
        residual = max(float(sla.svdvals(G - z * np.eye(2 * n))[-1]) for z in uniq[:64]) / norm
    return AxisAnalysis(axis, k, b, W, mu, lam, margin, margin_direct, residual, acyclic,
                        ren_atkins(mu, k, b), wi, float(wi.max() - wi.min()) if n else 0.0,
                        _assumptions(axis, g, layout, ids, W, levels, wi), levels)


# --------------------------------------------------------------------------
# Equilibrium
# --------------------------------------------------------------------------


def node_xf(layout: NodeLayout, x_f: np.ndarray, road_width_m: float, g_x: float) -> np.ndarray:
    """x_f of every node: cars' own, 0 at the left boundary, width/g_x at the right one (as the run uses)."""
    n = layout.n_cars
    xf = np.zeros(layout.size)
    xf[:n] = x_f
    xf[2 * n + 1: 3 * n + 1] = road_width_m / g_x if g_x > 0 else 0.0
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
        d = {
            "paper_level_gap_m": self.paper_gap_m,
            "level_gaps_m": [float(v) for v in self.level_gaps_m],
            "v_mps": self.v_mps,
            "x_m": {str(int(i)): (None if self.x_m is None else float(v)) for i, v in
                    zip(ids, self.x_m if self.x_m is not None else [None] * len(ids))},
            "paper_x_m": {str(int(i)): float(v) for i, v in zip(ids, self.paper_x_m)},
            "offset_behind_leader_m": {str(int(i)): (None if self.y_offset_m is None else float(v)) for i, v in
                                       zip(ids, self.y_offset_m if self.y_offset_m is not None else
                                           [None] * len(ids))},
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


def _solve(L: sp.spmatrix, rhs: np.ndarray) -> np.ndarray | None:
    """Solve ``L x = rhs``; None when L is singular (checked by the residual, no dense rank test)."""
    if L.shape[0] == 0:
        return np.zeros(0)
    import warnings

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
    foreign = (gy.src >= n) & (gy.src != layout.leader)
    d = None
    if foreign.any():
        detail.append("the Y graph has sources other than the leader and cars (obstacles): no equilibrium "
                      "moving with the leader")
    else:
        d = _solve(reduced_laplacian(gy, n), g_y.copy())
        if d is None:
            detail.append("L~^y is singular: no unique Y equilibrium")
    gap = float(np.mean(g_y)) / W
    paper_off = levels * gap
    gaps = []
    if d is not None and n:
        n_lv = int(levels.max())
        cnt = np.bincount(levels, minlength=n_lv + 1)
        mean = np.bincount(levels, weights=d, minlength=n_lv + 1) / np.maximum(cnt, 1)
        prev = 0.0
        for lv in range(1, n_lv + 1):
            if cnt[lv]:
                gaps.append(float(mean[lv] - prev))
                prev = mean[lv]
    src_x = gx.src >= n
    rhs = g_xv * np.asarray(C, dtype=float) + np.bincount(gx.tgt[src_x], weights=gx.w[src_x] * node_x[gx.src[src_x]],
                                                          minlength=n)
    x = _solve(reduced_laplacian(gx, n), rhs)
    if x is None:
        detail.append("L~^x is singular: no unique X equilibrium")
    xb = np.zeros(n) if x_boundary is None else x_boundary
    paper_x = xb + g_xv * (np.zeros(n) if x_f is None else x_f)
    return Equilibrium(d, paper_off, gaps, gap, x, paper_x, float(v0), levels, "; ".join(detail))


# --------------------------------------------------------------------------
# Switching: the paper's P form, and a common Lyapunov function
# --------------------------------------------------------------------------


def paper_form_check(L: np.ndarray, k: float, b: float, seed: int = 0) -> Check:
    """Theorem 5.1's ``P = diag(I/q, R)``: the top-left block of Gamma^T P + P Gamma is zero for every R.

    A symmetric matrix with a zero diagonal block is never negative definite,
    and it is semidefinite only if the off-diagonal block ``I/q - k L~^T R``
    vanishes, i.e. ``R = L~^-T / (k q)``, which is symmetric only when L~ is.
    Shown numerically with R = I and a random symmetric positive definite R.
    """
    n = L.shape[0]
    if n == 0:
        return Check(False, "no cars")
    lam_min = float(np.min(np.linalg.eigvals(L).real))
    q = 2.0 / (k * lam_min) if lam_min > 0 else 1.0
    G = gamma_matrix(L, k, b)
    rng = np.random.default_rng(seed)
    M0 = rng.normal(size=(n, n))
    worst_tl = 0.0
    max_eig = -math.inf
    for R in (np.eye(n), M0 @ M0.T + n * np.eye(n)):
        P = sla.block_diag(np.eye(n) / q, R)
        S = G.T @ P + P @ G
        worst_tl = max(worst_tl, float(np.abs(S[:n, :n]).max()))
        max_eig = max(max_eig, float(np.linalg.eigvalsh((S + S.T) / 2).max()))
    try:
        Rstar = np.linalg.inv(L).T / (k * q)
        asym = float(np.abs(Rstar - Rstar.T).max() / max(np.abs(Rstar).max(), 1e-300))
    except np.linalg.LinAlgError:
        asym = math.nan
    return Check(False, f"top-left block of Gamma^T P + P Gamma is {worst_tl:g} for every R (q = {q:.4g}), so it "
                        f"is never negative definite (largest eigenvalue {max_eig:.3g} > 0 for R = I and a random "
                        f"R); the R that makes it semidefinite, L~^-T/(kq), has relative asymmetry {asym:.3g}")


@dataclass(frozen=True)
class Certificate:
    """A common quadratic Lyapunov function for a set of graphs, or why none was found."""

    found: bool
    eps: float | None
    n_graphs: int
    worst_eig: float | None
    """Largest eigenvalue of the scaled Gamma^T P + P Gamma over the graphs (< 0 certifies)."""
    detail: str
    depth: np.ndarray | None = field(default=None, repr=False)
    P0: np.ndarray | None = field(default=None, repr=False)
    """Per-car 2x2 blocks, shape (n, 2, 2), before the eps^depth weights."""

    def as_dict(self) -> dict:
        return {"found": self.found, "eps": self.eps, "graphs": self.n_graphs,
                "worst_eigenvalue": self.worst_eig, "detail": self.detail}

    def P(self) -> np.ndarray:
        """The certificate as a dense matrix in the (positions, velocities) order of Gamma."""
        assert self.found and self.P0 is not None and self.depth is not None
        c = self.eps ** self.depth
        n = c.shape[0]
        P = np.zeros((2 * n, 2 * n))
        i = np.arange(n)
        P[i, i] = c * self.P0[:, 0, 0]
        P[i, n + i] = P[n + i, i] = c * self.P0[:, 0, 1]
        P[n + i, n + i] = c * self.P0[:, 1, 1]
        return P

    def value(self, q: np.ndarray, p: np.ndarray) -> float:
        """V_P(z) = z^T P z for the position and velocity errors, without a dense P."""
        c = self.eps ** self.depth
        P0 = self.P0
        return float(np.sum(c * (P0[:, 0, 0] * q * q + 2 * P0[:, 0, 1] * q * p + P0[:, 1, 1] * p * p)))


def _local_P0(kw: np.ndarray, bw: np.ndarray) -> np.ndarray:
    """Per car: P0 solving A0^T P0 + P0 A0 = -I for A0 = [[0, 1], [-k W_i, -b W_i]]."""
    # Closed form of the 2x2 Lyapunov equation (a = kW, c = bW):
    # P0 = [[(a^2 + a + c^2) / (2ac), 1/(2a)], [1/(2a), (1 + a) / (2ac)]].
    a, c = kw, bw
    P0 = np.empty((kw.shape[0], 2, 2))
    P0[:, 0, 0] = (a * a + a + c * c) / (2 * a * c)
    P0[:, 0, 1] = P0[:, 1, 0] = 1.0 / (2 * a)
    P0[:, 1, 1] = (1.0 + a) / (2 * a * c)
    return P0


def common_lyapunov(graphs: list[Graph], n_cars: int, *, k: float, b: float,
                    eps_grid=(0.5, 0.1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10, 1e-12),
                    dense_limit: int = 200) -> Certificate:
    """Search a block-diagonal common Lyapunov function for ``Gamma_sigma`` over ``graphs`` (Theorem 5.1).

    ``P = blockdiag_i(eps^depth_i P0_i)``, per car in its (position, velocity)
    pair, with ``P0_i`` the solution of the 2x2 Lyapunov equation of
    ``[[0, 1], [-k W_i, -b W_i]]`` and ``depth_i`` the longest path to car i in
    the union of the graphs' car-to-car edges. It exists when every car keeps
    its in-weight across the graphs (equal W in the paper) and the union is
    acyclic (one topological order): the coupling of an edge j -> i then
    appears scaled by ``eps^((depth_i - depth_j)/2) <= eps^(1/2)``.
    Each eps is verified: the scaled ``Gamma^T P + P Gamma`` must be negative
    definite on every graph.
    """
    n = n_cars
    graphs = list(graphs)
    if not graphs or n == 0:
        return Certificate(False, None, len(graphs), None, "no graphs")
    W = np.stack([in_weight(g, n) for g in graphs])
    spread = W.max(axis=0) - W.min(axis=0)
    if np.any(W.min(axis=0) <= 0):
        cars = np.flatnonzero(W.min(axis=0) <= 0)
        return Certificate(False, None, len(graphs), None,
                           f"car indices {_fmt_list(cars.tolist())} have no in-neighbour in some graph")
    if np.any(spread > 1e-9 * np.maximum(W.max(axis=0), 1.0)):
        cars = np.flatnonzero(spread > 1e-9)
        return Certificate(False, None, len(graphs), None,
                           f"in-weights change between graphs at car indices {_fmt_list(cars.tolist())}: "
                           "no block-diagonal common P of this form")
    depth, cycle = car_depths(graphs, n)
    if depth is None:
        return Certificate(False, None, len(graphs), None,
                           f"the union of the graphs has a directed cycle through car indices {_fmt_list(cycle)}: "
                           "no shared topological order")
    P0 = _local_P0(k * W[0], b * W[0])
    dense = n <= dense_limit
    if dense:
        Gs = [gamma_matrix(reduced_laplacian(g, n).toarray(), k, b) for g in graphs]
        i = np.arange(n)
        Ph = np.zeros((2 * n, 2 * n))
        Ph[i, i] = P0[:, 0, 0]
        Ph[i, n + i] = Ph[n + i, i] = P0[:, 0, 1]
        Ph[n + i, n + i] = P0[:, 1, 1]
        d2 = np.concatenate((depth, depth)).astype(float)
        gap = d2[:, None] - d2[None, :]
    worst = None
    for eps in eps_grid:
        worst = -math.inf
        for gi, g in enumerate(graphs):
            if dense:
                # Scaled by D^-1/2 on both sides (D = eps^depth): entry (i, j) of
                # P Gamma carries eps^((depth_i - depth_j)/2); computed on the
                # non-zero pattern only, so deep graphs neither under- nor overflow.
                PG = Ph @ Gs[gi]
                nz = PG != 0
                F = np.zeros_like(PG)
                F[nz] = PG[nz] * np.power(eps, gap[nz] / 2.0)
                worst = max(worst, float(np.linalg.eigvalsh(F + F.T).max()))
            else:
                worst = max(worst, _gershgorin_bound(g, n, P0, depth, eps, k, b))
            if worst >= 0:
                break
        if worst < 0:
            how = "largest scaled eigenvalue" if dense else "Gershgorin bound on the scaled matrix"
            return Certificate(True, float(eps), len(graphs), worst,
                               f"P = blockdiag(eps^depth P0), eps = {eps:g}, max depth {int(depth.max())}: "
                               f"Gamma^T P + P Gamma < 0 on all {len(graphs)} graph(s) ({how} {worst:.3g})",
                               depth, P0)
    return Certificate(False, None, len(graphs), worst,
                       f"no eps in {list(eps_grid)} gives Gamma^T P + P Gamma < 0 on every graph "
                       f"(largest eigenvalue {worst:.3g} at eps = {eps_grid[-1]:g})")


def _gershgorin_bound(g: Graph, n: int, P0: np.ndarray, depth: np.ndarray, eps: float, k: float,
                      b: float) -> float:
    """Upper bound on the largest eigenvalue of the scaled Gamma^T P + P Gamma, in O(edges).

    With P0 solving each car's Lyapunov equation exactly, the scaled matrix is
    ``-I + E`` where E holds only the car-to-car couplings: the block
    ``eps^((d_i - d_j)/2) P0_i [[0, 0], [k w, b w]]`` at (i, j) and its
    transpose at (j, i). Gershgorin: lambda_max <= -1 + max row sum of |E|.
    """
    car = (g.src < n) & (g.tgt < n)
    s_, t_, w = g.src[car], g.tgt[car], g.w[car]
    sc = np.power(eps, (depth[t_] - depth[s_]) / 2.0)
    p01, p11 = P0[t_, 0, 1], P0[t_, 1, 1]
    # Block rows (q, p) of car t, columns (q, p) of car s.
    bqq, bqp = sc * p01 * k * w, sc * p01 * b * w
    bpq, bpp = sc * p11 * k * w, sc * p11 * b * w
    rq = np.bincount(t_, np.abs(bqq) + np.abs(bqp), n) + np.bincount(s_, np.abs(bqq) + np.abs(bpq), n)
    rp = np.bincount(t_, np.abs(bpq) + np.abs(bpp), n) + np.bincount(s_, np.abs(bqp) + np.abs(bpp), n)
    return -1.0 + float(max(rq.max(initial=0.0), rp.max(initial=0.0)))


# --------------------------------------------------------------------------
# Impulses (Theorem 6.1)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ImpulseCheck:
    """One jump of the targets: Theorem 6.1's condition and the corrected one."""

    norm_before: float
    norm_after: float
    V_before: float | None
    V_after: float | None

    @property
    def paper_holds(self) -> bool:
        """||y~(t+)|| <= ||y~(t)|| (Theorem 6.1's condition)."""
        return self.norm_after <= self.norm_before * (1 + 1e-9) + 1e-12

    @property
    def lyapunov_holds(self) -> bool | None:
        """V_P(z(t+)) <= V_P(z(t)) with the certificate's P (None without one)."""
        if self.V_before is None or self.V_after is None:
            return None
        return self.V_after <= self.V_before * (1 + 1e-9) + 1e-12

    def as_dict(self) -> dict:
        return {"norm_before": self.norm_before, "norm_after": self.norm_after, "paper_holds": self.paper_holds,
                "V_before": self.V_before, "V_after": self.V_after, "lyapunov_holds": self.lyapunov_holds}


def impulse_check(q_before: np.ndarray, q_after: np.ndarray, p: np.ndarray,
                  cert: Certificate | None) -> ImpulseCheck:
    """Compare the position errors (and V_P) just before and after a jump; velocities are continuous."""
    V0 = V1 = None
    if cert is not None and cert.found:
        V0, V1 = cert.value(q_before, p), cert.value(q_after, p)
    return ImpulseCheck(float(np.linalg.norm(q_before)), float(np.linalg.norm(q_after)), V0, V1)


def rotation_targets(gy: Graph, n_cars: int, leader: int, y_nodes: np.ndarray, g_y: np.ndarray,
                     angle_rad: float) -> np.ndarray:
    """New per-car g_y that rotate the Y position error by ``angle_rad`` in each pair of cars (0,1), (2,3), ...

    The error is ``e = y - y*`` with ``y* = y0 - L~^-1 g``; the jump keeps the
    velocities, so ``||e||`` is unchanged (Theorem 6.1's condition holds with
    equality) while the state is rotated. The new targets are
    ``g' = -(L y*')`` over the car rows with ``y*' = y - R e`` and the leader at y0.
    """
    n = n_cars
    L = reduced_laplacian(gy, n)
    d = _solve(L, np.asarray(g_y, dtype=float).copy())
    y0 = y_nodes[leader]
    e = y_nodes[:n] - (y0 - d)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    re = e.copy()
    m = n - n % 2
    a, bb = e[0:m:2], e[1:m:2]
    re[0:m:2] = c * a - s * bb
    re[1:m:2] = s * a + c * bb
    target = y_nodes.copy()
    target[:n] = y_nodes[:n] - re
    return -laplacian_apply(gy, target, n)


# --------------------------------------------------------------------------
# Both axes of one instant
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class PairAnalysis:
    """Both axes of one pair of graphs, and the equilibrium they have."""

    y: AxisAnalysis
    x: AxisAnalysis
    eq: Equilibrium

    @property
    def settling_time_s(self) -> float:
        return max(self.y.settling_time_s, self.x.settling_time_s)

    def failing(self) -> dict[str, Check]:
        out = {f"y.{k}": v for k, v in self.y.failing().items()}
        out.update({f"x.{k}": v for k, v in self.x.failing().items()})
        if not self.y.ren_atkins.holds:
            out["y.ren_atkins"] = Check(False, self.y.ren_atkins.detail)
        if not self.x.ren_atkins.holds:
            out["x.ren_atkins"] = Check(False, self.x.ren_atkins.detail)
        return out

    def as_dict(self, ids) -> dict:
        y, x = self.y.as_dict(), self.x.as_dict()
        for d, a in ((y, self.y), (x, self.x)):
            d["assumptions"]["ren_atkins"] = {"holds": a.ren_atkins.holds, "detail": a.ren_atkins.detail}
        return {"y": y, "x": x, "equilibrium": self.eq.as_dict(ids), "settling_time_s": self.settling_time_s}


def analyse_pair(gy: Graph, gx: Graph, layout: NodeLayout, ids, *, ky: float, by: float, kx: float, bx: float,
                 W: float, g_y, g_x, C: np.ndarray, node_x: np.ndarray, v0: float, x_f: np.ndarray,
                 levels: np.ndarray | None = None, x_boundary: np.ndarray | None = None,
                 cross_check: bool | None = None) -> PairAnalysis:
    """Analyse the Y and X graphs of one instant (levels from the Y graph when not given)."""
    n = layout.n_cars
    if levels is None:
        levels = np.maximum(graph_levels(gy, n, layout.leader), 1)
    ay = analyse_axis("y", gy, layout, ids, k=ky, b=by, W=W, levels=levels, cross_check=cross_check)
    ax = analyse_axis("x", gx, layout, ids, k=kx, b=bx, W=W, levels=levels, cross_check=cross_check)
    eq = equilibrium(gy, gx, layout, g_y=g_y, g_x=g_x, W=W, C=C, node_x=node_x, v0=v0, levels=levels,
                     x_boundary=x_boundary, x_f=x_f)
    return PairAnalysis(ay, ax, eq)
