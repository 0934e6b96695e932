"""Delay margins of the consensus laws: reaction delay and neighbour-only (sensing) delay.

Pure numpy/scipy: the delay margins of the cars beyond the paper's ideal ones.

Reaction delay (a car acts on the whole state, its own included, as it was ``tau`` ago). The
paper's eq. (2) ``dv/dt = -k L y - b L v - k g_y 1`` (eq. (4) for x, with ``k_x, b_x``) becomes,
for one eigen-mode ``mu`` of the reduced Laplacian ``L~`` (eq. (6): ``Gamma`` is block-diagonal
over the modes), in error coordinates::

    s^2 + mu (b s + k) e^{-s tau} = 0                                          (D1)

Continuous margin. ``(D1)`` is ``1 + G(s) e^{-s tau} = 0`` with the loop gain
``G(s) = mu (b s + k) / s^2``. A root crosses the imaginary axis at ``s = i w`` (``w`` of either
sign for complex ``mu``) iff ``|G(i w)| = 1`` and the phase condition holds:

    |mu|^2 (b^2 w^2 + k^2) = w^4                                               (D2)
    => w_c^2 = (|mu|^2 b^2 + sqrt(|mu|^4 b^4 + 4 |mu|^2 k^2)) / 2

``|G(i w)|`` decreases strictly in ``|w|``, so there is one crossover ``w_c``. For real
``mu > 0`` the phase margin is ``PM = pi + arg G(i w_c) = atan(b w_c / k)`` and

    tau_max = PM / w_c = atan(b w_c / k) / w_c                                 (D3)

(the delay margin of a loop with one gain crossover: Astrom & Murray, *Feedback Systems*, 2nd ed.,
Sec. 10.3 "stability margins", ``tau_m = phi_m / omega_gc``; the delay enters as the phase lag
``-w tau``). For complex ``mu`` the phase condition at ``s = +i w_c`` is
``mu (k + i b w_c) e^{-i w_c tau} = w_c^2 > 0``, i.e. ``tau = (arg mu + atan2(b w_c, k) - 2 pi n) / w_c``,
and at ``s = -i w_c`` ``tau = (2 pi n - arg mu + atan2(b w_c, k)) / w_c``; the margin is the smallest
positive of these (for real ``mu`` both give (D3)). With ``P(s) = s^2``, ``Q(s) = mu (b s + k)``
the direction of a crossing at ``s = i w`` is ``sign Re (ds/dtau) = sign d/dw (|P(i w)|^2 - |Q(i w)|^2)``
(Cooke & van den Driessche, J. Math. Anal. Appl. 120 (1986) 152-162; Gu, Kharitonov & Chen,
*Stability of Time-Delay Systems*, 2003, Sec. 2.3): ``w^4 - |mu|^2 (b^2 w^2 + k^2)`` rises through
0 at ``w_c``, so every crossing is from left to right and the stable delays are exactly ``[0, tau_max)``, provided the undelayed mode is
stable (``continuous_rate_per_s < 0``); otherwise the margin is 0.

Sampled margin. The sandbox computes the command once per tick of ``dt`` and holds it over
``m`` pymunk substeps (``sandbox.model.discrete``: ``x <- A0 x + B a`` with ``A0 = [[1, dt], [0, 1]]``,
``B = [c, dt]``, ``c = dt^2 (m-1)/(2m)``, and ``A(mu) = A0 - mu B K``, ``K = [k, b]``). With the
command from the state ``d`` whole ticks ago, ``a_t = -mu K x_{t-d}``, the z-transform gives

    z^d (z - 1)^2 + mu q(z) = 0,     q(z) = (k c + b dt)(z - 1) + k dt^2          (D4)

(degree ``d + 2``; the state ``(x_t, ..., x_{t-d})`` adds only roots at ``z = 0``; ``d = 0`` is the
characteristic polynomial ``z^2 - tr A z + det A`` of ``discrete.tick_map``). The sampled margin is
the largest ``d`` with every root of (D4), over every mode, inside the unit circle.

Neighbour-only delay (only the neighbours' measured positions and speeds are ``tau`` old, the own
state is current). Split ``L~ = D - N`` (``D`` = in-weights on the diagonal, ``N`` = the car-car
weights): ``a(t) = -(D sigma(t) - N sigma(t - tau))`` per axis with ``sigma = k e + b e_v`` (the
leader's part only shifts the equilibrium by ``v0 tau``). The characteristic
function is ``det(s^2 I + (b s + k)(D - N e^{-s tau}))``; sampled, with the delay in ticks,

    det( z^d (z - 1)^2 I + q(z) (z^d D - N) ) = 0                               (D5)

On an acyclic car graph a topological order makes ``N`` strictly lower triangular, so (D5) is the
product of the undelayed factors ``(z - 1)^2 + q(z) D_ii``: the diagonal (the undelayed self terms)
carries the spectrum and stability does not change for any delay (the transient and the spacing
do). On a cyclic graph (e.g. ``scenarios/cyclic_lateral_graph.yaml``) it does change; this module
computes it numerically for the sampled system, from the eigenvalues of the delayed per-tick map
(state ``(e, e_v)`` of every car plus the last ``d`` values of ``sigma``: dimension ``n (d + 2)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from sandbox.model.analysis.spectrum import laplacian_spectrum
from sandbox.model.discrete import continuous_rate_per_s, spectral_radius

__all__ = [
    "DelayMargin",
    "DelayedStability",
    "NeighbourDelayVerdict",
    "SampledDelayMargin",
    "crossover_rad_s",
    "delay_margin",
    "delay_margin_s",
    "delayed_char_poly",
    "delayed_map",
    "delayed_radius",
    "delayed_stability",
    "neighbour_delay_margin_ticks",
    "neighbour_delay_verdict",
    "neighbour_delayed_map",
    "neighbour_delayed_radius",
    "sampled_delay_margin",
]

_MAX_TICKS = 4096
"""Default cap on the delay searched in ticks."""


@dataclass(frozen=True)
class DelayMargin:
    """The continuous reaction-delay margin over a set of modes (module docstring, (D3))."""

    tau_max_s: float
    """Largest tau with every mode of (D1) stable (the stable set is [0, tau_max)) [s]."""
    crossover_rad_s: float
    """Gain crossover |w_c| of the worst mode, where |G(i w_c)| = 1 [rad/s]."""
    phase_margin_rad: float
    """w_c tau_max: the phase margin of the worst mode [rad] (atan(b w_c / k) for real mu)."""
    worst_mu: complex
    """The mode that sets the margin."""


@dataclass(frozen=True)
class SampledDelayMargin:
    """The reaction-delay margin of the sampled system in whole ticks (module docstring, (D4))."""

    max_stable_ticks: int
    """Largest d with every mode stable (-1: unstable even without delay; the cap if never unstable)."""
    max_stable_s: float
    """max_stable_ticks * dt [s] (nan when -1)."""
    radius_at_max: float
    """Spectral radius at d = max_stable_ticks (< 1) [-]."""
    radius_past_max: float
    """Spectral radius at d = max_stable_ticks + 1 (>= 1 unless the cap was reached) [-]."""


@dataclass(frozen=True)
class NeighbourDelayVerdict:
    """What a neighbour-only delay of ``delay_ticks`` does to the sampled system (module docstring, (D5))."""

    acyclic: bool
    """The car graph has no cycle: L~ is triangular in a topological order."""
    stable: bool
    """Spectral radius of the delayed per-tick map < 1."""
    spectral_radius: float
    """Of the delayed per-tick map (equal to the undelayed one on an acyclic graph) [-]."""
    undelayed_radius: float
    """Of the per-tick map without the delay [-]."""
    reason: str
    """One sentence: why (structure, or the numeric computation)."""


# -- continuous ------------------------------------------------------------------------


def _check_gains(b: float, k: float) -> None:
    if not (math.isfinite(b) and b > 0 and math.isfinite(k) and k > 0):
        raise ValueError(f"gains: b and k must be finite and > 0 (got b = {b!r}, k = {k!r})")


def _check_dt(dt_s: float, substeps: int) -> None:
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s: must be a finite number > 0 (got {dt_s!r})")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps: must be an integer >= 1 (got {substeps!r})")


def crossover_rad_s(mu: complex, b: float, k: float) -> float:
    """``w_c > 0`` with ``|mu (b i w_c + k)| = w_c^2`` ((D2)) [rad/s]."""
    a = abs(complex(mu))
    w2 = (a * a * b * b + math.sqrt(a ** 4 * b ** 4 + 4 * a * a * k * k)) / 2
    return math.sqrt(w2)


def delay_margin_s(mu: complex, b: float, k: float) -> float:
    """Continuous reaction-delay margin of one mode of (D1) [s]: (D3) for real mu, the phase
    branches of the module docstring for complex mu; 0 when the undelayed mode is not stable."""
    _check_gains(b, k)
    mu = complex(mu)
    if continuous_rate_per_s([mu], b, k) >= 0:
        return 0.0
    w = crossover_rad_s(mu, b, k)
    phi = math.atan2(b * w, k)
    if mu.imag == 0:
        return phi / w  # (D3): PM = atan(b w_c / k)
    arg = math.atan2(mu.imag, mu.real)
    best = math.inf
    for base in (arg + phi, phi - arg):  # s = +i w_c, s = -i w_c
        t = base % (2 * math.pi)  # smallest non-negative of base - 2 pi n
        if t == 0:
            t = 2 * math.pi
        best = min(best, t / w)
    return best


def _modes(mus) -> np.ndarray:
    mu = np.atleast_1d(np.asarray(mus)).ravel()
    # One mode for every car (the cone rule's normal case, in-weight W): no sort of n values.
    mu = mu[:1] if mu.size > 1 and bool(np.all(mu == mu[0])) else np.unique(mu)
    if np.iscomplexobj(mu) and np.all(mu.imag == 0):
        mu = mu.real
    return mu


def delay_margin(mus, b: float, k: float) -> DelayMargin:
    """The smallest continuous reaction-delay margin over the modes ``mus`` (eigenvalues of L~;
    pass ``W`` for a one-level graph with equal in-weight, every mode is W)."""
    mu = _modes(mus)
    if mu.size == 0:
        return DelayMargin(math.inf, math.nan, math.nan, complex(math.nan))
    taus = [delay_margin_s(z, b, k) for z in mu]
    j = int(np.argmin(taus))
    w = crossover_rad_s(mu[j], b, k)
    return DelayMargin(float(taus[j]), w, float(taus[j]) * w, complex(mu[j]))


# -- sampled, reaction delay -------------------------------------------------------------


def delayed_char_poly(mu: complex, b: float, k: float, dt_s: float, substeps: int, d: int) -> np.ndarray:
    """Coefficients (highest power first) of (D4): ``z^d (z-1)^2 + mu q(z)``, degree d + 2."""
    _check_dt(dt_s, substeps)
    if int(d) != d or d < 0:
        raise ValueError(f"d: the delay in ticks must be an integer >= 0 (got {d!r})")
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    q1, q0 = mu * (k * c + b * dt_s), mu * (k * dt_s * dt_s - k * c - b * dt_s)
    coef = np.zeros(int(d) + 3, dtype=complex if np.iscomplexobj(np.asarray(mu)) else float)
    coef[:3] = (1.0, -2.0, 1.0)
    coef[-2] += q1
    coef[-1] += q0
    return coef


def delayed_radius(mus, b: float, k: float, dt_s: float, substeps: int, d: int) -> float:
    """Spectral radius of the sampled system with the command from ``d`` ticks ago, over the
    modes (roots of (D4); ``d = 0`` equals ``discrete.spectral_radius``)."""
    mu = _modes(mus)
    if mu.size == 0:
        return 0.0
    return float(max(np.abs(np.roots(delayed_char_poly(z, b, k, dt_s, substeps, d))).max() for z in mu))


def sampled_delay_margin(mus, b: float, k: float, dt_s: float, substeps: int,
                         max_ticks: int = _MAX_TICKS) -> SampledDelayMargin:
    """Largest reaction delay in whole ticks keeping every mode of (D4) inside the unit circle.

    Stages: (1) ``d = 0`` (the undelayed tick map, ``discrete``); (2) doubling until a ``d`` is
    unstable (or ``max_ticks``); (3) bisection between the last stable and first unstable ``d``.
    The bisection assumes the stable delays form one run ``0..d_max``, as they do for the
    continuous system (one crossover, module docstring); ``tests/test_delay_theory.py`` checks it
    by a full scan for the paper's and a faster set of gains.
    """
    _check_dt(dt_s, substeps)

    def rho(d: int) -> float:
        return delayed_radius(mus, b, k, dt_s, substeps, d)

    r0 = rho(0)
    if r0 >= 1:
        return SampledDelayMargin(-1, math.nan, math.nan, r0)
    lo, r_lo = 0, r0
    hi = 1
    while True:
        if hi >= max_ticks:
            hi = max_ticks
            r_hi = rho(hi)
            if r_hi < 1:
                return SampledDelayMargin(hi, hi * dt_s, r_hi, math.nan)
            break
        r_hi = rho(hi)
        if r_hi >= 1:
            break
        lo, r_lo = hi, r_hi
        hi *= 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        r_mid = rho(mid)
        if r_mid < 1:
            lo, r_lo = mid, r_mid
        else:
            hi, r_hi = mid, r_mid
    return SampledDelayMargin(lo, lo * dt_s, r_lo, r_hi)


# -- neighbour-only delay -----------------------------------------------------------------


def delayed_map(L_reduced, b: float, k: float, dt_s: float, substeps: int, reaction_ticks: int,
                sensing_ticks: int) -> np.ndarray:
    """The per-tick map of a formation with both delays (dense): the car's own state ``d_r`` ticks
    old, its car sources' ``d_r + d_s`` (a reaction delay with a neighbour-only delay on top).

    State ``[e (n), e_v (n), sigma_{t-1} (n), ..., sigma_{t-D} (n)]``, ``D = d_r + d_s``, with
    ``sigma = k e + b e_v``; the command ``a_t = -(D_w sigma_{t-d_r} - N sigma_{t-d_r-d_s})``
    (``D_w`` the in-weights, ``N = D_w - L~``; module docstring), held over ``m`` substeps as in
    ``discrete.tick_map``. ``d_r = d_s = 0`` gives ``A0 - B K L~`` (no delay); ``d_r = 0`` is (D5);
    one car (``L~ = [[mu]]``, ``N = 0``) with ``d_s = 0`` is (D4)'s companion form. A command
    disturbance ``u_t`` (measurement noise) enters as ``[c I; dt I; 0]`` (the first ``2n`` rows).
    """
    _check_dt(dt_s, substeps)
    L = np.asarray(L_reduced.toarray() if sp.issparse(L_reduced) else L_reduced, dtype=float)
    n = L.shape[0]
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    Dw = np.diag(np.diag(L))
    N = Dw - L
    dr, ds = int(reaction_ticks), int(sensing_ticks)
    if dr < 0 or ds < 0:
        raise ValueError(f"delays: must be whole ticks >= 0 (got reaction {dr}, sensing {ds})")
    depth = dr + ds
    size = n * (depth + 2)
    M = np.zeros((size, size))
    eye = np.eye(n)

    def add_sigma(cmd: np.ndarray, age: int, weight: np.ndarray) -> None:
        """``cmd += weight @ sigma_{t-age}``: the current state for age 0, else the buffer's slot."""
        if age == 0:
            cmd[:, :n] += k * weight
            cmd[:, n:2 * n] += b * weight
        else:
            cmd[:, (age + 1) * n:(age + 2) * n] += weight

    cmd = np.zeros((n, size))  # the command as a row block over the state
    add_sigma(cmd, dr, -Dw)
    add_sigma(cmd, depth, N)
    M[:n, :n] = eye
    M[:n, n:2 * n] = dt_s * eye
    M[:n] += c * cmd
    M[n:2 * n, n:2 * n] = eye
    M[n:2 * n] += dt_s * cmd
    if depth > 0:
        M[2 * n:3 * n, :n] = k * eye  # sigma_t goes into the buffer
        M[2 * n:3 * n, n:2 * n] = b * eye
        for j in range(1, depth):
            M[(j + 2) * n:(j + 3) * n, (j + 1) * n:(j + 2) * n] = eye
    return M


def neighbour_delayed_map(L_reduced, b: float, k: float, dt_s: float, substeps: int, d: int) -> np.ndarray:
    """The per-tick map of a formation with neighbour-only delay of ``d`` ticks (dense): (D5)'s,
    :func:`delayed_map` with no reaction delay (state ``[e, e_v, sigma_{t-1}, ..., sigma_{t-d}]``)."""
    return delayed_map(L_reduced, b, k, dt_s, substeps, 0, d)


def neighbour_delayed_radius(L_reduced, b: float, k: float, dt_s: float, substeps: int, d: int) -> float:
    """Spectral radius of :func:`neighbour_delayed_map` (numeric, dense eigenvalues) [-]."""
    M = neighbour_delayed_map(L_reduced, b, k, dt_s, substeps, d)
    return float(np.abs(np.linalg.eigvals(M)).max()) if M.size else 0.0


def neighbour_delay_verdict(L_reduced, b: float, k: float, dt_s: float, substeps: int,
                            delay_ticks: int) -> NeighbourDelayVerdict:
    """Stability of the sampled system under a neighbour-only delay of ``delay_ticks``.

    Acyclic car graph: from the structure (the diagonal of L~ carries the spectrum of (D5); the
    radius is ``discrete.spectral_radius`` of the in-weights), whatever the delay. Cyclic: the
    eigenvalues of the delayed per-tick map, computed numerically (dimension ``n (d + 2)``).
    """
    _check_dt(dt_s, substeps)
    Ls = sp.csr_matrix(L_reduced)
    mu, acyclic = laplacian_spectrum(Ls)
    diag = Ls.diagonal()
    if acyclic:
        r = spectral_radius(diag, b, k, dt_s, substeps) if diag.size else 0.0
        reason = ("acyclic car graph: L~ is triangular in a topological order, its diagonal (the "
                  "undelayed self terms) carries the spectrum, so a neighbour-only delay of "
                  f"{delay_ticks} tick(s) does not change stability (only the transient and the spacing)")
        return NeighbourDelayVerdict(True, r < 1, r, r, reason)
    r0 = spectral_radius(mu, b, k, dt_s, substeps)
    r = neighbour_delayed_radius(Ls, b, k, dt_s, substeps, delay_ticks)
    reason = (f"cyclic car graph: computed numerically from the eigenvalues of the delayed per-tick "
              f"map (dimension {Ls.shape[0] * (int(delay_ticks) + 2)}): spectral radius {r:.6g} "
              f"with a {delay_ticks}-tick neighbour delay against {r0:.6g} without")
    return NeighbourDelayVerdict(False, r < 1, r, r0, reason)


def neighbour_delay_margin_ticks(L_reduced, b: float, k: float, dt_s: float, substeps: int,
                                 max_ticks: int = 200) -> float:
    """Largest neighbour-only delay in ticks with every delay 0..d stable (sampled system).

    ``inf`` on an acyclic graph whose undelayed map is stable (structure, module docstring);
    ``-1`` when unstable without delay; otherwise a full scan ``d = 0, 1, ...`` of the numeric
    radius up to ``max_ticks`` (stability switches are possible for neighbour delay, so no
    bisection), returning ``max_ticks`` if none failed.
    """
    v = neighbour_delay_verdict(L_reduced, b, k, dt_s, substeps, 0)
    if not v.stable:
        return -1
    if v.acyclic:
        return math.inf
    for d in range(1, int(max_ticks) + 1):
        if neighbour_delayed_radius(L_reduced, b, k, dt_s, substeps, d) >= 1:
            return d - 1
    return int(max_ticks)



# -- both delays on one graph (the live monitor) -----------------------------------------

#: Above this many cars a cyclic graph's neighbour-delayed map is not computed (dense, n (d + 2)).
NEIGHBOUR_DELAY_DENSE_CARS = 50
#: Above this dimension ``n (d_r + d_s + 2)`` the delayed map's eigenvalues are not computed (a dense
#: eigen-solve at each switch of a cyclic graph: 0.2-0.4 s at 600 on this 2-core machine).
DELAYED_MAP_DENSE_DIM = 600


@dataclass(frozen=True)
class DelayedStability:
    """Stability of the sampled system on one graph with the run's delays (reaction ``d_r``, neighbour ``d_s`` ticks)."""

    computed: bool
    stable: bool | None
    """Spectral radius < 1 (None: not computed)."""
    spectral_radius: float | None
    detail: str


def delayed_stability(mus, acyclic: bool, L_reduced, b: float, k: float, dt_s: float, substeps: int,
                      reaction_ticks: int, sensing_ticks: int,
                      dense_cars: int = NEIGHBOUR_DELAY_DENSE_CARS) -> DelayedStability:
    """The sampled system with a reaction delay of ``reaction_ticks`` and a neighbour-only delay of
    ``sensing_ticks`` on top (the car's own state ``d_r`` ticks old, its sources' ``d_r + d_s``).

    Stages: (1) acyclic car graph (or no neighbour delay): ``N`` is strictly triangular in a
    topological order, so the spectrum is that of the modes ``mus`` (the diagonal of L~) under the
    reaction delay alone, the roots of (D4) with ``d = d_r``; (2) cyclic graph of at most
    ``dense_cars`` cars: the eigenvalues of :func:`delayed_map` with both delays
    (dimension ``n (d_r + d_s + 2)``, at most :data:`DELAYED_MAP_DENSE_DIM`); (3) otherwise not
    computed (the detail says why).
    """
    dr, ds = int(reaction_ticks), int(sensing_ticks)
    mu = _modes(mus)
    if acyclic or ds == 0:
        r = delayed_radius(mu, b, k, dt_s, substeps, dr)
        why = ("" if ds == 0 else f"; the neighbour-only delay of {ds} tick(s) does not change it "
               "(acyclic car graph: the diagonal of L~ carries the spectrum)")
        return DelayedStability(True, r < 1, r, f"reaction delay {dr} tick(s): spectral radius {r:.6g} over "
                                f"{mu.size} distinct mode(s) (roots of (D4)){why}")
    n = int(L_reduced.shape[0])
    dim = n * (dr + ds + 2)
    if n <= dense_cars and dim <= DELAYED_MAP_DENSE_DIM:
        M = delayed_map(L_reduced, b, k, dt_s, substeps, dr, ds)
        r = float(np.abs(np.linalg.eigvals(M)).max()) if M.size else 0.0
        which = (f"neighbour-only delay {ds} tick(s)" if dr == 0
                 else f"reaction delay {dr} tick(s) and neighbour-only delay {ds} tick(s)")
        return DelayedStability(True, r < 1, r, f"cyclic car graph, {which}: spectral radius {r:.6g} of the "
                                f"delayed per-tick map (dimension {M.shape[0]})")
    why = (f"more than {dense_cars} cars ({n})" if n > dense_cars
           else f"a delayed map of {dim} > {DELAYED_MAP_DENSE_DIM} dimensions (n (d_r + d_s + 2))")
    return DelayedStability(False, None, None, f"cyclic car graph: the delayed stability is not computed for {why}")
