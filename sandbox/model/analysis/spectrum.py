"""The reduced Laplacian, the spectrum of Gamma, the Ren-Atkins gain condition and the settling time.

Pure numpy/scipy (Sections III and IV):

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
* the settling time of the slowest mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from sandbox.model.graphs import Graph, in_weight

__all__ = [
    "DENSE_LIMIT",
    "SETTLING_FRACTION",
    "RenAtkins",
    "acyclic_by_chain",
    "car_edges",
    "complex_quadratic_stable",
    "diagonal_laplacian",
    "gamma_matrix",
    "gamma_roots",
    "laplacian_spectrum",
    "reduced_laplacian",
    "ren_atkins",
    "settling_time_s",
]

#: A mode has settled when it has decayed to this fraction of its start (2 %).
SETTLING_FRACTION = 0.02
#: Largest car count for which dense cross-checks (eigvals of Gamma) are run.
DENSE_LIMIT = 400
_REL_TOL = 1e-9


@dataclass(frozen=True)
class RenAtkins:
    """The gain condition for complex Laplacian eigenvalues (see module docstring)."""

    holds: bool
    gain_ratio: float
    """b^2 / k of the axis."""
    bound: float
    """The largest beta^2 / (alpha |mu|^2) over the eigenvalues mu (0 when all are real)."""
    detail: str



def car_edges(g: Graph, n: int) -> np.ndarray:
    return (g.src < n) & (g.tgt < n)


def reduced_laplacian(g: Graph, n_cars: int) -> sp.csr_matrix:
    """``L~``: car rows and car columns of the Laplacian (sources outside the cars are inputs).

    ``L~_ii`` is car i's total in-weight (from every source, cars or not),
    ``L~_ij = -w_ij`` for a car j -> car i edge (Section II-A, eq. (3)).
    """
    n = n_cars
    car = car_edges(g, n)
    rows = np.concatenate((np.arange(n), g.tgt[car]))
    cols = np.concatenate((np.arange(n), g.src[car]))
    vals = np.concatenate((in_weight(g, n), -g.w[car]))
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def acyclic_by_chain(g: Graph, n_cars: int, chain) -> bool:
    """True only when ``chain`` (one integer per car, e.g. the levels) rises strictly along every car-to-car
    edge of ``g``: then the car graph has no self-loop and no directed cycle (a cycle would have to rise back
    to where it started), so every strongly connected component of ``L~``'s off-diagonal part is one car
    (:func:`laplacian_spectrum` says acyclic and returns the diagonal) and ``L~``'s diagonal is the in-weights
    alone (no self-loop adds to it). False: not shown (the general code decides)."""
    if chain is None:
        return False
    c = np.asarray(chain)
    if c.shape != (n_cars,) or c.dtype.kind not in "iu":
        return False
    if not g.n_edges:
        return True
    low, high = np.iinfo(np.int64).min, np.iinfo(np.int64).max
    if (n_cars and not low < int(c.min()) <= int(c.max()) < high) or min(int(g.src.min()), int(g.tgt.min())) < 0:
        return False
    # (per node, the value an edge end reads: a car its chain value; any other node the lowest value as a source
    # and the highest as a target, so an edge with an end off the cars passes, as car_edges leaves it out)
    size = max(int(g.src.max()), int(g.tgt.max()), n_cars - 1) + 1
    at_src = np.full(size, low, dtype=np.int64)
    at_src[:n_cars] = c
    at_tgt = at_src.copy()
    at_tgt[n_cars:] = high
    return bool((at_tgt.take(g.tgt) > at_src.take(g.src)).all())


def diagonal_laplacian(g: Graph, n_cars: int) -> sp.csr_matrix:
    """The reduced Laplacian of an acyclic car graph without its off-diagonal part: the in-weights on the
    diagonal, in :func:`reduced_laplacian`'s dtype (what :func:`laplacian_spectrum` and a diagonal read of
    ``L~`` see of an acyclic one without self-loops, :func:`acyclic_by_chain`)."""
    wi = in_weight(g, n_cars)
    wi = wi.astype(np.result_type(wi.dtype, g.w.dtype), copy=False)  # (reduced_laplacian's concatenation's)
    at = np.arange(n_cars)
    return sp.csr_matrix((wi, at, np.arange(n_cars + 1)), shape=(n_cars, n_cars))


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

