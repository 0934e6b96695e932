"""The ring road's theory: a Y graph with no leader, its consensus mode, and the laws' stability on it.

Pure numpy (scipy only for the strongly connected components of a general graph). Cars are
indexed in order along the ring; car ``i`` follows car ``i + 1`` (the car ahead) and car ``N - 1``
follows car ``0`` across the seam.

**The single-file ring's Laplacian** ``L = W (I - S)`` (``S`` the cyclic shift, ``(S y)_i = y_{i+1}``)
is circulant: its eigenvalues are ``mu_j = W (1 - exp(-2 pi i j / N))``, ``j = 0..N-1`` (the set is
closed under conjugation, so the sign of the exponent does not matter). ``mu_0 = 0``, eigenvector
``1``, is the **consensus mode**: the whole fleet translating and changing speed together. It is the
motion the ring is meant to have, not an instability, and is excluded; the other ``N - 1`` modes are
the cars' relative motion. For a general sensed ring graph (a directed graph with no leader) the
zero eigenvalue's multiplicity is the number of *root components* (strongly connected components
no edge enters from outside): one when the graph has a directed spanning tree (always when it is
strongly connected), and that one zero is excluded. A second zero means two groups that do not
hear each other (no spanning tree): their relative position never settles, which is reported.

**Continuous.** Each mode of the paper's eq. (2), ``dv/dt = -k L y - b L v - k g_y 1``, obeys
``s^2 + b mu s + k mu = 0``. Ren and Atkins' condition (exact for the complex quadratic, Routh-Hurwitz)
is ``Re mu > 0`` and ``b^2/k > Im(mu)^2 / (Re(mu) |mu|^2)``. With ``theta = 2 pi j / N``,
``Re mu = W (1 - cos theta)``, ``Im mu = W sin theta``, ``|mu|^2 = 2 W Re mu``, so
``Im(mu)^2 / (Re(mu) |mu|^2) = sin^2 theta / (2 W (1 - cos theta)^2) = cot^2(theta/2) / (2 W)``, largest
at ``j = 1``: the single-file ring is stable iff

    cot(pi / N) < b sqrt(2 W / k)                                                    (R1)

i.e. ``N < N* = pi / atan(1 / (b sqrt(2W/k)))`` (about ``pi b sqrt(2W/k)`` for large N): the consensus
law is stable on a ring only below a critical car count. It does not depend on the ring's length.

**Per tick.** The sandbox holds the command over ``time.substeps`` explicit pymunk steps
(:mod:`sandbox.model.discrete`): each mode maps by ``A(mu)`` of :func:`sandbox.model.discrete.tick_map`.
``A(0) = [[1, dt], [0, 1]]`` (a double eigenvalue 1, a Jordan block: translation and common speed)
is the consensus mode's and is excluded; the ring is stable per tick when every other mode's map
has spectral radius below 1. Its critical N comes from a scan (``ln(radius)/dt`` per N).

**The speed reference.** Summing eq. (2) over a ring of length ``L_r`` (the gaps add up to ``L_r``):
the mean acceleration is ``k (W L_r / N - g_y)``. Unless ``g_y / W = L_r / N`` the spring term never
vanishes and the whole fleet keeps accelerating (or braking) at that rate; the analysis reports it.

**IDM on a ring** (Wilson and Ward 2011, "Car-following models: fifty years of linear stability
analysis", Sec. 3, eq. (3.7); Treiber and Kesting, *Traffic Flow Dynamics*, 2013, Sec. 15.4): with
``dv_n/dt = f(s_n, Dv_n, v_n)``, ``s_n = y_{n+1} - y_n - car length``, ``Dv_n = v_{n+1} - v_n``, at the
ring's equilibrium gap ``s_e = L_r/N - car length`` and the speed ``v_e`` at which IDM holds it, a
perturbation ``e_n = exp(lambda t + i n theta)`` gives
``lambda^2 = f_s (e^{i theta} - 1) + f_Dv lambda (e^{i theta} - 1) + f_v lambda``; with
``mu = 1 - e^{i theta}``:

    lambda^2 + (f_Dv mu - f_v) lambda + f_s mu = 0,    theta_j = 2 pi j / N            (R2)

(the consensus law's equation with ``b mu -> f_Dv mu - f_v``, ``k mu -> f_s mu``). ``j = 0`` has the
roots 0 (translation, excluded) and ``f_v`` (the common speed, which IDM does pull back: judged).
The long-wave limit ``theta -> 0`` is the string condition ``f_v^2 - 2 f_Dv f_v - 2 f_s >= 0``; a
finite ring has only the discrete ``theta_j`` and can be stable although the string condition fails
(its longest wave, ``theta_1 = 2 pi / N``, is too short to grow). Per tick the same map as the
consensus law's with those coefficients (IDM's command is also held over the tick).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sandbox.model.discrete import tick_map

__all__ = [
    "LeaderlessSpectrum",
    "RingGraphStability",
    "RingModes",
    "ahead_weights",
    "car_sources",
    "critical_cars_continuous",
    "critical_cars_per_tick",
    "idm_ring_critical_cars",
    "idm_ring_length_band",
    "idm_ring_modes",
    "idm_ring_report",
    "leaderless_spectrum",
    "ring_consensus_modes",
    "ring_consensus_report",
    "ring_eigenvalues",
    "ring_graph_stability",
    "ren_atkins_bound",
    "ring_laplacian",
    "ring_report",
]

#: Largest car count the per-tick critical-N scan goes to.
SCAN_MAX_CARS = 20000
#: Modes listed as the least stable in a report.
LEAST_STABLE = 4


# -- the graph ----------------------------------------------------------------------------------------


def _weights(n: int, W: float, weights) -> np.ndarray:
    """The in-weights on the cars 1, 2, ... ahead (sum W; capped at the n - 1 other cars)."""
    w = np.array([W], float) if weights is None else np.asarray(weights, float)
    w = w[: max(int(n) - 1, 0)]
    return w * (W / w.sum()) if w.size and w.sum() > 0 else w


def ahead_weights(range_m: float, spacing_m: float, n: int, W: float = 1.0, split: str = "equal") -> np.ndarray:
    """The in-weights a car gives the cars ``1, 2, ...`` ahead when the ring's cars are equally spaced at
    ``spacing_m`` and it senses every car within ``range_m`` along the road (sum W; empty: it sees none).
    ``split`` as ``laws.split``: ``equal`` (W / m each) or ``inverse_distance`` (proportional to 1 / (r s))."""
    m = min(int(math.floor(range_m / spacing_m * (1 + 1e-12))), int(n) - 1)
    if m < 1:
        return np.zeros(0)
    r = np.arange(1, m + 1, dtype=float)
    raw = np.ones(m) if split == "equal" else 1.0 / r
    return raw * (W / raw.sum())


def ring_laplacian(n: int, W: float = 1.0, weights=None) -> np.ndarray:
    """Dense Laplacian of the ring: ``L_ii = W``, ``L_{i, i+r mod n} = -w_r`` (car i follows the cars ahead with
    the in-weights ``weights`` on the cars 1, 2, ... ahead, sum W; default the single file: ``W`` on car i+1)."""
    if int(n) != n or n < 1:
        raise ValueError(f"n: a ring needs at least one car (got {n!r})")
    n = int(n)
    w = _weights(n, W, weights)
    L = np.zeros((n, n))
    if n > 1:
        L += w.sum() * np.eye(n)
        for r, wr in enumerate(w, start=1):
            L[np.arange(n), (np.arange(n) + r) % n] -= wr
    return L  # one car: it follows itself, no relative motion


def ring_eigenvalues(n: int, W: float = 1.0, weights=None) -> np.ndarray:
    """``mu_j = W (1 - exp(-2 pi i j / n))`` for ``j = 0..n-1`` (``mu_0 = 0``, the consensus mode); with
    ``weights`` on the cars ``r = 1, 2, ...`` ahead, ``mu_j = sum_r w_r (1 - exp(-2 pi i j r / n))``."""
    j = np.arange(int(n))
    w = _weights(n, W, weights)
    mu = np.zeros(int(n), dtype=complex)
    for r, wr in enumerate(w, start=1):
        mu += wr * (1.0 - np.exp(-2j * np.pi * j * r / n))
    mu[0] = 0.0
    return mu


@dataclass(frozen=True)
class LeaderlessSpectrum:
    """Eigenvalues of a leaderless Laplacian with the consensus mode taken out."""

    modes: np.ndarray
    """The eigenvalues judged (all but one zero: one per car minus one)."""
    root_components: int
    """Strongly connected components no edge enters from outside: the multiplicity of eigenvalue 0."""
    strongly_connected: bool
    detail: str

    @property
    def spanning_tree(self) -> bool:
        """One root component: every car is reached from it, consensus is possible."""
        return self.root_components == 1


def leaderless_spectrum(L) -> LeaderlessSpectrum:
    """The spectrum of a leaderless car Laplacian (dense or sparse, rows sum to 0) minus its consensus mode.

    From the structure: the strongly connected components make ``L`` block triangular; a root
    component's block is a Laplacian of a strongly connected graph (exactly one zero eigenvalue),
    any other block has in-weight from outside (no zero). Exactly one zero (that of the first root
    component) is removed; the other root components' zeros stay, so a graph without a spanning tree
    is judged not stable.
    """
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csg

    A = sp.csr_matrix(L)
    n = A.shape[0]
    if n == 0:
        return LeaderlessSpectrum(np.zeros(0, complex), 0, True, "no cars")
    rows = np.abs(np.asarray(A.sum(axis=1))).ravel()
    if rows.max() > 1e-9 * max(1.0, float(np.abs(A.diagonal()).max())):
        raise ValueError("not a leaderless Laplacian: its rows do not sum to 0 (in-weight from nodes that are not "
                         "cars: a leader, or a ring's ghost nodes not mapped to their cars, see car_sources)")
    off = A.copy()
    off.setdiag(0)
    off.eliminate_zeros()
    n_comp, label = csg.connected_components(off, directed=True, connection="strong")
    coo = off.tocoo()  # row = target, col = source
    entered = np.zeros(n_comp, dtype=bool)
    cross = label[coo.row] != label[coo.col]
    entered[label[coo.row[cross]]] = True
    roots = np.flatnonzero(~entered)
    out = []
    dropped = False
    for c in range(n_comp):
        idx = np.flatnonzero(label == c)
        ev = np.linalg.eigvals(A[idx][:, idx].toarray()).astype(complex) if idx.size > 1 else \
            np.array([A[idx[0], idx[0]]], dtype=complex)
        if not entered[c] and not dropped:
            ev = np.delete(ev, int(np.argmin(np.abs(ev))))
            dropped = True
        elif not entered[c]:
            ev[int(np.argmin(np.abs(ev)))] = 0.0  # exactly zero: this component's own common motion
        out.append(ev)
    modes = np.concatenate(out) if out else np.zeros(0, complex)
    sc = n_comp == 1
    if sc:
        detail = "strongly connected: one zero eigenvalue, the consensus mode (common motion), excluded"
    elif roots.size == 1:
        detail = (f"not strongly connected ({n_comp} components) but one root component reaches every car: "
                  "one zero eigenvalue, the consensus mode, excluded")
    else:
        detail = (f"not strongly connected: {roots.size} root components (no directed spanning tree), so "
                  f"eigenvalue 0 has multiplicity {roots.size}; one is the consensus mode, the other "
                  f"{roots.size - 1} are groups that never settle relative to each other")
    return LeaderlessSpectrum(modes, int(roots.size), sc, detail)


def car_sources(g, n_cars: int, layout=None):
    """The graph with every source that stands for a car mapped to that car: a ring's ghost nodes (copies
    of a car one length ahead or behind, ``layout.ghosts``: the first ``n`` ghosts the cars ahead, the next
    ``n`` behind) become edges from the car itself, so the Laplacian is the cars' own and rows sum to 0.
    Edges from other nodes (leader, boundary cars, obstacles) are dropped. Without a layout that has
    ``ghosts``, only the car-to-car edges are kept."""
    from sandbox.model.graphs import Graph

    src, tgt, w = (np.asarray(a) for a in (g.src, g.tgt, g.w))
    car_of = src.copy()
    car_of[src >= n_cars] = -1
    ghosts = getattr(layout, "ghosts", None)
    if ghosts is not None:
        in_ghost = (src >= ghosts.start) & (src < ghosts.stop)
        car_of[in_ghost] = (src[in_ghost] - ghosts.start) % n_cars
    keep = (car_of >= 0) & (tgt < n_cars)
    return Graph(src=car_of[keep], tgt=tgt[keep], w=w[keep])


def _graph_laplacian(g, n: int) -> np.ndarray:
    """Dense car Laplacian of a :class:`sandbox.model.graphs.Graph` (car-to-car edges only: no leader)."""
    src, tgt, w = (np.asarray(a) for a in (g.src, g.tgt, g.w))
    car = (src < n) & (tgt < n)
    L = np.zeros((n, n))
    np.add.at(L, (tgt[car], src[car]), -w[car])
    np.add.at(L, (tgt[car], tgt[car]), w[car])
    return L


# -- the consensus law on the modes --------------------------------------------------------------------


def _roots(p, q):
    """Both roots of ``s^2 + p s + q = 0`` (vectorised, complex)."""
    p, q = np.asarray(p, complex), np.asarray(q, complex)
    r = np.sqrt(p * p - 4 * q)
    return (-p + r) / 2, (-p - r) / 2


def _continuous_rates(p, q) -> np.ndarray:
    s1, s2 = _roots(p, q)
    return np.maximum(s1.real, s2.real)


def _tick_rates(p, q, dt_s: float, substeps: int) -> np.ndarray:
    """Per mode ``ln(spectral radius of A) / dt`` with ``a = -q e - p e_v`` held over the tick [1/s]."""
    p, q = np.atleast_1d(np.asarray(p, complex)), np.atleast_1d(np.asarray(q, complex))
    if p.size == 0:
        return np.zeros(0)
    tick_map(1.0, 1.0, 1.0, dt_s, substeps)  # validates dt_s and substeps
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    # tick_map(1, p, q, dt, m) = [[1 - q c, dt - p c], [-q dt, 1 - p dt]]: its eigenvalues from trace and det.
    tr = 2 - q * c - p * dt_s
    det = (1 - q * c) * (1 - p * dt_s) + q * dt_s * (dt_s - p * c)
    root = np.sqrt(tr * tr - 4 * det)
    rho = np.maximum(np.abs((tr + root) / 2), np.abs((tr - root) / 2))
    with np.errstate(divide="ignore"):
        return np.log(rho) / dt_s


@dataclass(frozen=True)
class RingModes:
    """Per relative mode (consensus mode excluded): the eigenvalue and its continuous and per-tick rates."""

    j: np.ndarray
    """Mode index (wave number ``theta_j = 2 pi j / N``); -1 for modes of a general graph."""
    mu: np.ndarray
    continuous_rate_per_s: np.ndarray
    """max Re of the mode's two roots [1/s]."""
    tick_rate_per_s: np.ndarray | None
    """ln(spectral radius of the mode's per-tick map) / dt [1/s] (None: no control period)."""

    @property
    def continuous_stable(self) -> bool:
        return bool(np.all(self.continuous_rate_per_s < 0))

    @property
    def tick_stable(self) -> bool | None:
        return None if self.tick_rate_per_s is None else bool(np.all(self.tick_rate_per_s < 0))

    def least_stable(self, count: int = LEAST_STABLE) -> list[dict]:
        key = self.tick_rate_per_s if self.tick_rate_per_s is not None else self.continuous_rate_per_s
        order = np.argsort(-key, kind="stable")
        seen, out = set(), []
        for i in order:  # one of each conjugate pair
            pair = (round(float(self.mu[i].real), 9), round(abs(float(self.mu[i].imag)), 9))
            if pair in seen:
                continue
            seen.add(pair)
            out.append({"j": int(self.j[i]), "mu": _cplx(self.mu[i]),
                        "continuous_rate_per_s": float(self.continuous_rate_per_s[i]),
                        **({"tick_rate_per_s": float(self.tick_rate_per_s[i])}
                           if self.tick_rate_per_s is not None else {})})
            if len(out) == count:
                break
        return out


def ring_consensus_modes(n: int, b: float, k: float, W: float = 1.0, dt_s: float | None = None,
                         substeps: int = 1, weights=None) -> RingModes:
    """The ring's relative modes ``j = 1..n-1`` under the consensus law (continuous, per tick); single file
    unless ``weights`` (on the cars 1, 2, ... ahead) say otherwise."""
    mu = ring_eigenvalues(n, W, weights)[1:]
    j = np.arange(1, int(n))
    tick = None if dt_s is None else _tick_rates(mu * b, mu * k, dt_s, substeps)
    return RingModes(j, mu, _continuous_rates(mu * b, mu * k), tick)


def ren_atkins_bound(n: int, W: float = 1.0) -> float:
    """``max_j Im(mu)^2 / (Re(mu) |mu|^2) = cot^2(pi/n) / (2W)``: the ring needs ``b^2/k`` above it (R1)."""
    return 0.0 if n <= 2 else 1.0 / math.tan(math.pi / n) ** 2 / (2 * W)


def critical_cars_continuous(b: float, k: float, W: float = 1.0) -> tuple[int, float]:
    """``(largest stable N, N*)`` from (R1): stable iff ``N < N* = pi / atan(1 / (b sqrt(2W/k)))``."""
    if not (b > 0 and k > 0 and W > 0):
        raise ValueError(f"b, k, W: must be > 0 for a stable ring (got b = {b!r}, k = {k!r}, W = {W!r})")
    c = b * math.sqrt(2 * W / k)
    n_star = math.pi / math.atan(1.0 / c)
    largest = math.ceil(n_star) - 1
    return max(largest, 2), n_star


def critical_cars_per_tick(b: float, k: float, W: float, dt_s: float | None, substeps: int,
                           n_max: int | None = None, weights=None) -> dict:
    """The per-tick map's critical car count, by a scan over ``N = 2, 3, ...`` of the relative modes
    (``dt_s`` None: the continuous modes; ``weights``: on the cars 1, 2, ... ahead, else single file).

    Returns ``{"largest_stable": N or 0 (not even 2 cars), "first_unstable": N or None (none up to the
    scan's end), "stable_again_above": [N, ...] (stable counts above the first unstable one, if any),
    "scanned_to": N}``. The scan goes to twice the continuous N* plus 16 (at most :data:`SCAN_MAX_CARS`).
    """
    _, n_star = critical_cars_continuous(b, k, W)
    top = n_max if n_max is not None else min(SCAN_MAX_CARS, int(2 * n_star) + 16)
    largest, first, again = 0, None, []
    if weights is not None and len(weights) > 1:
        top = max(top, 4 * top)  # seeing further moves the boundary out
    for n in range(2, top + 1):
        mu = ring_eigenvalues(n, W, weights)[1:]
        rates = _continuous_rates(mu * b, mu * k) if dt_s is None else _tick_rates(mu * b, mu * k, dt_s, substeps)
        ok = bool(np.all(rates < 0))
        if ok and first is None:
            largest = n
        elif ok:
            again.append(n)
        elif first is None:
            first = n
    return {"largest_stable": largest, "first_unstable": first, "stable_again_above": again[:8],
            "scanned_to": top}


def ring_consensus_report(n: int, b: float, k: float, W: float, dt_s: float, substeps: int,
                          length_m: float | None = None, g_y_m: float | None = None, weights=None) -> dict:
    """The consensus law on a ring of ``n`` cars: modes, both verdicts, both critical counts (single file, or
    ``weights`` on the cars 1, 2, ... ahead: then the critical counts are scans at those weights)."""
    w = _weights(n, W, weights)
    single = w.size <= 1
    modes = ring_consensus_modes(n, b, k, W, dt_s, substeps, None if single else w)
    cont_n, n_star = critical_cars_continuous(b, k, W)
    if not single:
        cont_n, n_star = critical_cars_per_tick(b, k, W, None, substeps, weights=w)["largest_stable"], math.nan
    tick = critical_cars_per_tick(b, k, W, dt_s, substeps, weights=None if single else w)
    ratio = b * b / k
    mu = modes.mu
    bound = ren_atkins_bound(n, W) if single else float((mu.imag ** 2 / (mu.real * np.abs(mu) ** 2)).max())
    graph = ("single file: each car follows the car ahead with weight W, the last the first across the seam"
             if single else f"each car follows the {w.size} cars ahead with weights "
                            f"{', '.join(f'{x:.4g}' for x in w)} (the sensing range at the ring's spacing)")
    out = {
        "graph": graph, "ahead_weights": [float(x) for x in w],
        "cars": int(n), "b": b, "k": k, "W": W, "dt_s": dt_s, "substeps": int(substeps),
        "consensus_mode": "mu_0 = 0 (translation and common speed; per tick the double eigenvalue 1): excluded",
        "least_stable_modes": modes.least_stable(),
        "continuous": {"stable": modes.continuous_stable,
                       "rate_per_s": float(modes.continuous_rate_per_s.max(initial=-math.inf)),
                       "ren_atkins": {"gain_ratio": ratio, "bound": bound, "holds": ratio > bound,
                                      "detail": (f"cot(pi/N) = {_cot(n):.6g} vs b sqrt(2W/k) = "
                                                 f"{b * math.sqrt(2 * W / k):.6g}") if single else
                                      f"b^2/k = {ratio:.6g} vs max Im(mu)^2/(Re(mu)|mu|^2) = {bound:.6g}"},
                       "largest_stable_cars": cont_n, "critical_cars_exact": n_star},
        "per_tick": {"stable": modes.tick_stable,
                     "rate_per_s": float(modes.tick_rate_per_s.max(initial=-math.inf)),
                     "spectral_radius": float(math.exp(dt_s * modes.tick_rate_per_s.max(initial=-math.inf))),
                     "largest_stable_cars": tick["largest_stable"], "first_unstable_cars": tick["first_unstable"],
                     "stable_again_above": tick["stable_again_above"], "scanned_to_cars": tick["scanned_to"]},
    }
    if g_y_m is not None:
        spacing = g_y_m / W
        out["law_spacing_m"] = spacing
        out["continuous"]["largest_stable_length_m"] = cont_n * spacing
        out["per_tick"]["largest_stable_length_m"] = tick["largest_stable"] * spacing
        if length_m is not None:
            drift = k * (W * length_m / n - g_y_m)
            out["speed_reference"] = {
                "ring_spacing_m": length_m / n, "law_spacing_m": spacing, "mean_accel_mps2": drift,
                "holds": abs(drift) <= 1e-9 * max(1.0, k * g_y_m),
                "detail": ("g_y/W equals the ring's length over N: the spring term vanishes at equilibrium"
                           if abs(drift) <= 1e-9 * max(1.0, k * g_y_m) else
                           f"g_y/W = {spacing:.6g} m but length/N = {length_m / n:.6g} m: the whole fleet "
                           f"keeps {'accelerating' if drift > 0 else 'braking'} at k (W length/N - g_y) = "
                           f"{drift:.4g} m/s^2 (no speed reference without a leader)")}
    return out


# -- a general sensed ring graph (the live monitor) ------------------------------------------------------


@dataclass(frozen=True)
class RingGraphStability:
    """The consensus law on a leaderless car graph, its consensus mode excluded."""

    spectrum: LeaderlessSpectrum
    modes: RingModes

    @property
    def stable(self) -> bool:
        """Continuous: every relative mode decays."""
        return self.modes.continuous_stable

    @property
    def tick_stable(self) -> bool | None:
        return self.modes.tick_stable

    def as_dict(self) -> dict:
        m = self.modes
        return {"stable": self.stable, "tick_stable": self.tick_stable,
                "margin": float(m.continuous_rate_per_s.max(initial=-math.inf)),
                "tick_rate_per_s": None if m.tick_rate_per_s is None else float(m.tick_rate_per_s.max(
                    initial=-math.inf)),
                "root_components": self.spectrum.root_components,
                "strongly_connected": self.spectrum.strongly_connected, "detail": self.spectrum.detail,
                "least_stable_modes": m.least_stable()}


def ring_graph_stability(graph_or_laplacian, n_cars: int, b: float, k: float, dt_s: float | None = None,
                         substeps: int = 1, layout=None) -> RingGraphStability:
    """Stability of the consensus law on a sensed ring graph (no leader): what the live monitor calls.

    ``graph_or_laplacian`` is a :class:`sandbox.model.graphs.Graph` (its car-to-car edges, and with the
    run's ``layout`` its ghost nodes' edges as edges from their cars: :func:`car_sources`) or a square
    car Laplacian. The consensus mode is excluded (:func:`leaderless_spectrum`); the other modes are
    judged continuously and, with ``dt_s``, on the per-tick map.
    """
    if hasattr(graph_or_laplacian, "src"):
        L = _graph_laplacian(car_sources(graph_or_laplacian, int(n_cars), layout), int(n_cars))
    else:
        L = graph_or_laplacian
    spec = leaderless_spectrum(L)
    mu = spec.modes
    tick = None if dt_s is None else _tick_rates(mu * b, mu * k, dt_s, substeps)
    return RingGraphStability(spec, RingModes(np.full(mu.shape, -1), mu, _continuous_rates(mu * b, mu * k), tick))


# -- IDM on a ring ------------------------------------------------------------------------------------------


def _idm_equilibrium_speed(gap_m: float, p: Mapping[str, float]) -> float:
    """The speed at which IDM holds the bumper gap ``gap_m`` behind a car at the same speed [m/s] (0 at or
    below the jam distance s0)."""
    from sandbox.model.idm import equilibrium_gap_m

    if gap_m <= p["s0"]:
        return 0.0
    lo, hi = 0.0, p["v0"]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if equilibrium_gap_m(mid, p) < gap_m:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def idm_ring_modes(n: int, length_m: float, car_length_m: float, params: Mapping[str, float],
                   dt_s: float | None = None, substeps: int = 1) -> dict:
    """IDM linearised on a single-file ring of ``n`` cars and length ``length_m`` (R2), every mode.

    Returns the equilibrium (gap, speed, partials) and a :class:`RingModes` of the ``n`` judged modes:
    ``j = 0`` (the common speed, root ``f_v``; the translation root 0 is excluded) and ``j = 1..n-1``.
    """
    from sandbox.model.idm import idm_params, idm_partials

    p = idm_params(dict(params))
    gap = length_m / n - car_length_m
    if not gap > 0:
        raise ValueError(f"ring: {n} cars of {car_length_m:g} m do not fit on {length_m:g} m")
    v_e = _idm_equilibrium_speed(gap, p)
    if v_e <= 0:
        raise ValueError(f"ring: the equilibrium gap {gap:.4g} m is not above IDM's jam distance s0 = {p['s0']:g} m: "
                         "no moving equilibrium")
    f_s, f_dv, f_v = idm_partials(gap, v_e, p)
    return {"gap_m": gap, "v_e_mps": v_e, "f_s": f_s, "f_dv": f_dv, "f_v": f_v,
            "string_condition": f_v * f_v - 2 * f_dv * f_v - 2 * f_s,
            "modes": _idm_modes(n, f_s, f_dv, f_v, dt_s, substeps)}


def _idm_modes(n: int, f_s: float, f_dv: float, f_v: float, dt_s: float | None, substeps: int) -> RingModes:
    """(R2) on the ring's wave numbers for given partials: j = 0 (the common speed, root f_v) and j = 1..n-1."""
    j = np.arange(1, int(n))
    mu = 1.0 - np.exp(-2j * np.pi * j / n)
    pp, qq = f_dv * mu - f_v, f_s * mu
    cont = np.concatenate(([f_v], _continuous_rates(pp, qq)))
    tick = None
    if dt_s is not None:
        common = math.log(abs(1 + f_v * dt_s)) / dt_s if 1 + f_v * dt_s != 0 else -math.inf
        tick = np.concatenate(([common], _tick_rates(pp, qq, dt_s, substeps)))
    return RingModes(np.arange(int(n)), np.concatenate(([0.0], mu)), cont, tick)


def idm_ring_critical_cars(spacing_m: float, car_length_m: float, params: Mapping[str, float],
                           dt_s: float | None = None, substeps: int = 1, n_max: int = 2000) -> int | None:
    """At a fixed spacing (density), the smallest ring (car count) on which IDM is unstable (None: none up to
    ``n_max``). Per tick with ``dt_s``, else continuous. Longer rings add longer waves, the ones that grow."""
    r = idm_ring_modes(2, 2 * spacing_m, car_length_m, params)  # the partials depend on the spacing only
    for n in range(2, n_max + 1):
        m = _idm_modes(n, r["f_s"], r["f_dv"], r["f_v"], dt_s, substeps)
        ok = m.continuous_stable if dt_s is None else m.tick_stable
        if not ok:
            return n
    return None


def idm_ring_length_band(n: int, car_length_m: float, params: Mapping[str, float], dt_s: float | None = None,
                         substeps: int = 1, points: int = 240) -> list[tuple[float, float]]:
    """For ``n`` cars, the ring lengths on which IDM is unstable, as ``[(from_m, to_m), ...]`` (a scan of the
    lengths from the jam spacing to where the equilibrium speed is 99 % of v0, ends refined by bisection)."""
    from sandbox.model.idm import equilibrium_gap_m, idm_params

    p = idm_params(dict(params))
    lo_len = n * (car_length_m + p["s0"]) * 1.0001
    hi_len = n * (car_length_m + equilibrium_gap_m(0.99 * p["v0"], p))

    def unstable(length: float) -> bool:
        m = idm_ring_modes(n, length, car_length_m, p, dt_s, substeps)["modes"]
        return not (m.continuous_stable if dt_s is None else m.tick_stable)

    grid = np.geomspace(lo_len, hi_len, points)
    flags = [unstable(x) for x in grid]
    bands, start = [], None

    def edge(a: float, b: float) -> float:
        fa = unstable(a)
        for _ in range(40):
            mid = 0.5 * (a + b)
            if unstable(mid) == fa:
                a = mid
            else:
                b = mid
        return 0.5 * (a + b)

    for i, f in enumerate(flags):
        if f and start is None:
            start = grid[0] if i == 0 else edge(grid[i - 1], grid[i])
        if not f and start is not None:
            bands.append((float(start), float(edge(grid[i - 1], grid[i]))))
            start = None
    if start is not None:
        bands.append((float(start), float(grid[-1])))
    return bands


def idm_ring_report(n: int, length_m: float, car_length_m: float, params: Mapping[str, float], dt_s: float,
                    substeps: int) -> dict:
    """IDM's linear stability on the ring (R2): equilibrium, least stable modes, both verdicts, the critical
    car count at this spacing and the unstable ring lengths for this car count."""
    from sandbox.model.idm import idm_params

    r = idm_ring_modes(n, length_m, car_length_m, params, dt_s, substeps)
    m = r.pop("modes")
    spacing = length_m / n
    out = {**r, "cars": int(n), "length_m": length_m, "params": idm_params(dict(params)),
           "excluded": "the translation root lambda = 0 of j = 0 (per tick its eigenvalue 1); j = 0's other root "
                       "is f_v, the common speed, judged",
           "least_stable_modes": m.least_stable(),
           "continuous": {"stable": m.continuous_stable, "rate_per_s": float(m.continuous_rate_per_s.max()),
                          "critical_cars_at_spacing": idm_ring_critical_cars(spacing, car_length_m, params),
                          "unstable_lengths_m": idm_ring_length_band(n, car_length_m, params)},
           "per_tick": {"stable": m.tick_stable, "rate_per_s": float(m.tick_rate_per_s.max()),
                        "critical_cars_at_spacing": idm_ring_critical_cars(spacing, car_length_m, params, dt_s,
                                                                           substeps),
                        "unstable_lengths_m": idm_ring_length_band(n, car_length_m, params, dt_s, substeps)},
           "string_stable": r["string_condition"] >= 0}
    return out


def ring_report(n: int, length_m: float, car_length_m: float, laws, dt_s: float, substeps: int,
                y_range_m: float | None = None) -> dict:
    """What ``laneless analyze`` gives for a ring of ``n`` cars on ``length_m`` (``laws``: a
    :class:`~sandbox.spec.scenario.LawSpec` or anything with ``W``, ``split`` and ``y.{model, b, k, g_m,
    params}``). The consensus law's graph at the ring's equal spacing: with ``y_range_m``, every car within
    the Y range ahead (:func:`ahead_weights`: a ring has no levels, so A5 prunes nothing and a single-file
    car's cone holds every car straight ahead in range); without it, the single file. IDM follows the
    nearest car ahead: always the single file."""
    W, y = laws.W, laws.y
    weights = None
    if y_range_m is not None and n > 1:
        weights = ahead_weights(y_range_m, length_m / n, n, W, getattr(laws, "split", "equal"))
    several = y.model == "consensus" and weights is not None and weights.size > 1
    mu = ring_eigenvalues(n, W, weights if several else None)
    out: dict = {"cars": int(n), "length_m": float(length_m), "spacing_m": float(length_m) / n,
                 "y_model": y.model,
                 "laplacian": {"form": (f"mu_j = sum_r w_r (1 - exp(-2 pi i j r / N)) over the {weights.size} cars "
                                        "ahead in the Y range" if several else
                                        "mu_j = W (1 - exp(-2 pi i j / N)), the single file"),
                               "consensus_mode": "mu_0 = 0: the common motion, excluded",
                               "smallest_nonzero_abs": float(np.abs(mu[1:]).min()) if n > 1 else None,
                               "largest_abs": float(np.abs(mu).max())}}
    if y.model == "consensus" and n > 1 and weights is not None and weights.size == 0:
        out["consensus"] = {"error": f"no car sees the car ahead: the Y range {y_range_m:g} m is shorter than the "
                                     f"ring's spacing {length_m / n:.4g} m (each car drives on alone)"}
    elif y.model == "consensus" and n > 1:
        out["consensus"] = ring_consensus_report(n, y.b, y.k, W, dt_s, substeps, length_m, y.g_m,
                                                 None if weights is None or weights.size <= 1 else weights)
    elif y.model == "idm" and n > 1 and weights is not None and weights.size == 0:
        out["idm"] = {"error": f"no car sees the car ahead: the Y range {y_range_m:g} m is shorter than the ring's "
                               f"spacing {length_m / n:.4g} m (each car drives on IDM's free-road term alone)"}
    elif y.model == "idm" and n > 1:
        try:
            out["idm"] = idm_ring_report(n, length_m, car_length_m, dict(y.params), dt_s, substeps)
        except ValueError as exc:
            out["idm"] = {"error": str(exc)}
    return out


# -- small helpers ------------------------------------------------------------------------------------------


def _cot(n: int) -> float:
    return 0.0 if n <= 2 else 1.0 / math.tan(math.pi / n)


def _cplx(z) -> float | list:
    z = complex(z)
    return z.real if abs(z.imag) < 1e-12 * max(1.0, abs(z)) else [z.real, z.imag]
