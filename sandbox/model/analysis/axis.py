"""One axis on one graph (:func:`analyse_axis`), and both axes of one instant (:func:`analyse_pair`).

Pure numpy/scipy: the spectrum, the Ren-Atkins condition and the assumptions
of each axis, and the equilibrium both axes have together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from sandbox.model.analysis.assumptions import Check, check_assumptions, graph_levels
from sandbox.model.analysis.equilibrium import Equilibrium, equilibrium
from sandbox.model.analysis.spectrum import (
    DENSE_LIMIT,
    RenAtkins,
    acyclic_by_chain,
    gamma_matrix,
    gamma_roots,
    laplacian_spectrum,
    reduced_laplacian,
    ren_atkins,
    settling_time_s,
)
from sandbox.model.discrete import DiscreteStability, _modes, describe_instability, discrete_stability
from sandbox.model.graphs import Graph, NodeLayout, in_weight

__all__ = ["AxisAnalysis", "PairAnalysis", "analyse_axis", "analyse_pair"]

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
    discrete: DiscreteStability | None = None
    """Stability of the per-tick map the simulator integrates (None: no control period given)."""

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
            **({"discrete": discrete_dict(self.discrete)} if self.discrete is not None else {}),
        }


def discrete_dict(d: DiscreteStability) -> dict:
    """The per-tick map's figures in summary form."""
    return {"spectral_radius": float(d.spectral_radius), "rate_per_s": float(d.rate_per_s),
            "largest_stable_dt_s": float(d.largest_stable_dt_s), "stable": bool(d.stable),
            "continuous_rate_per_s": float(d.continuous_rate_per_s)}


def discrete_check(mu, k: float, b: float, dt_s: float, substeps: int) -> tuple[DiscreteStability, Check]:
    """The per-tick map's stability over the modes ``mu`` (:mod:`sandbox.model.discrete`) and its assumption.

    A discrete instability is an assumption failure like the others (``discrete_stability``)."""
    modes = distinct_modes(mu)  # (what each of discrete's functions reduces mu to first: once here)
    d = discrete_stability(modes, b, k, dt_s, substeps)
    if d.stable:
        detail = (f"the per-tick map is stable (spectral radius {d.spectral_radius:.6g}, "
                  f"largest stable dt {d.largest_stable_dt_s:.4g} s)")
    else:
        detail = describe_instability(modes, b, k, dt_s, substeps) or ""
    return d, Check(bool(d.stable), detail)


def distinct_modes(mu) -> np.ndarray:
    """``sandbox.model.discrete._modes(mu)``, the very array, and what that reduction gives again (it is
    idempotent: the distinct values of distinct sorted values are themselves, a real result stays real), so
    :func:`discrete_stability` and :func:`describe_instability` give the same on it as on ``mu``.

    Shortcut: a complex ``mu`` with every imaginary part zero and every real part finite and nonzero (the
    spectrum of an acyclic car graph: its in-weights) is ``np.unique(mu.real)``: the complex sort orders by the
    real part when the imaginary parts are all equal, equal finite nonzero floats are the same bits (no
    signed zero or NaN for either unique to choose between), so both keep the same values in the same order
    (``_modes`` then takes the real parts of its unique complex values and uniques those, already distinct)."""
    a = np.asarray(mu)
    if a.ndim == 1 and a.dtype == np.complex128 and a.size:
        re = a.real
        if not a.imag.any() and np.isfinite(re).all() and re.all():
            return np.unique(re)
    return _modes(mu)


def _complex_list(z) -> list:
    out = []
    for v in np.asarray(z, dtype=complex):
        out.append(float(v.real) if abs(v.imag) < 1e-12 * max(1.0, abs(v)) else [float(v.real), float(v.imag)])
    return out


def analyse_axis(axis: str, g: Graph, layout: NodeLayout, ids, *, k: float, b: float, W: float,
                 levels: np.ndarray | None = None, cross_check: bool | None = None,
                 dt_s: float | None = None, substeps: int = 1, leaderless: bool = False,
                 chain: np.ndarray | None = None) -> AxisAnalysis:
    """Analyse one axis ('y' or 'x') of one graph.

    ``levels`` are the cars' levels (hops from the leader over the Y graph);
    for 'y' they are computed from ``g`` when not given. ``cross_check`` runs
    the dense eigenvalue computation of Gamma (default: when n <= 400).
    ``dt_s`` (the control period) and ``substeps`` add the stability of the
    per-tick map the simulator integrates (``discrete``, and the assumption
    ``discrete_stability``) over the same eigenvalues of L~. ``leaderless`` (a ring: no leader, ``L~`` is the
    cars' whole Laplacian) takes out the consensus mode, one eigenvalue 0, the common motion
    (:func:`sandbox.model.ring.leaderless_spectrum`): the other modes are judged, and the dense
    cross-check is not run (its zero eigenvalue is that mode). Its sources must be cars: map a ring's
    ghost nodes first (:func:`sandbox.model.ring.car_sources`).

    ``chain``: per car, integers that may rise along every car edge (the X graph's own levels); the Y axis
    tries ``levels``. Where they do (:func:`acyclic_by_chain`: an acyclic car graph, no self-loop), the
    spectrum is the in-weights as :func:`laplacian_spectrum` returns it, without building ``L~`` (unless the
    cross-check or a ring needs it), and the spanning tree is checked along the chain first
    (:func:`check_assumptions`).
    """
    n = layout.n_cars
    if levels is None:
        levels = graph_levels(g, n, layout.leader) if axis == "y" else np.ones(n, dtype=np.int64)
    levels = np.asarray(levels, dtype=np.int64)
    if chain is None and axis == "y":
        chain = levels
    if cross_check is None:
        cross_check = n <= DENSE_LIMIT
    wi = None
    if n and not leaderless and not cross_check and acyclic_by_chain(g, n, chain):
        wi = in_weight(g, n)  # (L~'s diagonal: laplacian_spectrum's mu, its every block a single car)
        L, mu, acyclic = None, wi.astype(complex), True
    else:
        L = reduced_laplacian(g, n)
        mu, acyclic = laplacian_spectrum(L)
    if leaderless and n:
        from sandbox.model.ring import leaderless_spectrum

        mu, cross_check = leaderless_spectrum(L).modes, False
    lam = gamma_roots(mu, k, b)
    margin = float(lam.real.max()) if lam.size else -math.inf
    if np.any(np.abs(mu) < 1e-12):
        margin = max(margin, 0.0)
    if wi is None:
        wi = in_weight(g, n)
    margin_direct = residual = None
    if cross_check and n:
        G = gamma_matrix(L.toarray(), k, b)
        direct = np.linalg.eigvals(G)
        margin_direct = float(direct.real.max())
        norm = max(np.linalg.norm(G, 2), 1e-300)
        uniq = np.unique(np.round(lam, 12))
        residual = max(float(sla.svdvals(G - z * np.eye(2 * n))[-1]) for z in uniq[:64]) / norm
    checks = check_assumptions(axis, g, layout, ids, W, levels, wi, chain=chain)
    disc = None
    if dt_s is not None and n:
        disc, checks["discrete_stability"] = discrete_check(mu, k, b, dt_s, substeps)
    return AxisAnalysis(axis, k, b, W, mu, lam, margin, margin_direct, residual, acyclic,
                        ren_atkins(mu, k, b), wi, float(wi.max() - wi.min()) if n else 0.0,
                        checks, levels, disc)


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
                 cross_check: bool | None = None, dt_s: float | None = None, substeps: int = 1) -> PairAnalysis:
    """Analyse the Y and X graphs of one instant (levels from the Y graph when not given).

    With ``dt_s`` (and ``substeps``) each axis also reports its per-tick map (:attr:`AxisAnalysis.discrete`)."""
    n = layout.n_cars
    if levels is None:
        levels = np.maximum(graph_levels(gy, n, layout.leader), 1)
    ay = analyse_axis("y", gy, layout, ids, k=ky, b=by, W=W, levels=levels, cross_check=cross_check,
                      dt_s=dt_s, substeps=substeps)
    ax = analyse_axis("x", gx, layout, ids, k=kx, b=bx, W=W, levels=levels, cross_check=cross_check,
                      dt_s=dt_s, substeps=substeps)
    eq = equilibrium(gy, gx, layout, g_y=g_y, g_x=g_x, W=W, C=C, node_x=node_x, v0=v0, levels=levels,
                     x_boundary=x_boundary, x_f=x_f)
    return PairAnalysis(ay, ax, eq)
