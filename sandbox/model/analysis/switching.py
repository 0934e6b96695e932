"""Stability under switching (Theorem 5.1): the paper's P form, and a common Lyapunov function.

Pure numpy/scipy. The paper's ``P = diag(I/q, R)`` cannot work (the top-left
block of ``Gamma^T P + P Gamma`` is identically zero, :func:`paper_form_check`);
a block-diagonal common Lyapunov function is searched instead
(:func:`common_lyapunov`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from sandbox.model.analysis.assumptions import Check, car_depths, fmt_list
from sandbox.model.analysis.spectrum import gamma_matrix, reduced_laplacian
from sandbox.model.graphs import Graph, in_weight

__all__ = ["Certificate", "common_lyapunov", "paper_form_check"]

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
    return Check(False, f"Gamma^T P + P Gamma has a top-left block of {worst_tl:g} for every R, so it is never "
                        f"negative definite: with q = {q:.4g} its largest eigenvalue over R = I and a random R is "
                        f"{max_eig:.3g}; the only R that makes it semidefinite, L~^-T/(kq), has relative asymmetry "
                        f"{asym:.3g}, so it is not symmetric unless L~ is")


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
    with np.errstate(divide="ignore", over="ignore"):  # a subnormal gain gives inf: the caller refuses it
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
                           f"car indices {fmt_list(cars.tolist())} have no in-neighbour in some graph")
    if np.any(spread > 1e-9 * np.maximum(W.max(axis=0), 1.0)):
        cars = np.flatnonzero(spread > 1e-9)
        return Certificate(False, None, len(graphs), None,
                           f"in-weights change between graphs at car indices {fmt_list(cars.tolist())}: "
                           "no block-diagonal common P of this form")
    depth, cycle = car_depths(graphs, n)
    if depth is None:
        return Certificate(False, None, len(graphs), None,
                           f"the union of the graphs has a directed cycle through car indices {fmt_list(cycle)}: "
                           "no shared topological order")
    P0 = _local_P0(k * W[0], b * W[0])
    if not np.all(np.isfinite(P0)):  # k W or b W so small (a subnormal gain) that P0 overflows
        return Certificate(False, None, len(graphs), None,
                           f"the local Lyapunov solution P0 is not finite for k = {k:g}, b = {b:g} (gains too "
                           "small for a block-diagonal P of this form)")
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
                try:
                    worst = max(worst, float(np.linalg.eigvalsh(F + F.T).max()))
                except np.linalg.LinAlgError:  # LAPACK did not converge (entries of extreme range): no proof
                    worst = math.inf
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
