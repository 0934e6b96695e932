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
do). On a cyclic graph (e.g. ``scenarios/cyclic_lateral_graph.yaml``) it does change. With equal
in-weights ``w`` (``D = w I``, the cone rule's normal case) (D5) factors over the modes ``mu`` of L~
into ``z^d ((z - 1)^2 + w q(z)) - (w - mu) q(z)``; otherwise this module computes it numerically from
the eigenvalues of the delayed per-tick map (state ``(e, e_v)`` of every car plus the last ``d``
values of ``sigma``: dimension ``n (d + 2)``), with a stated cap.

Margins without bisection. Both (D4) and the factors of (D5) are ``P_d(z) = z^d F(z) + gamma q(z)``
with ``F`` of degree 2. The angles where ``|F| = |gamma q|`` on the unit circle do not depend on ``d``
(roots of a quadratic in ``cos theta``); from them the argument principle counts the roots of ``P_d``
inside the circle at every ``d`` in O(crossings) (:class:`_Crossings`), which gives the smallest
destabilising delay by a scan whose length is bounded before it starts (:func:`first_unstable_delay`)
and the radius at any delay at bounded cost (:func:`_two_term_radius`).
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
    "NeighbourDelayMargin",
    "NeighbourDelayVerdict",
    "SampledDelayMargin",
    "crossover_rad_s",
    "delay_margin",
    "delay_margin_s",
    "delayed_char_poly",
    "delayed_map",
    "delayed_radius",
    "delayed_stability",
    "equal_in_weights",
    "first_unstable_delay",
    "neighbour_delay_margin",
    "neighbour_delay_margin_ticks",
    "neighbour_delay_verdict",
    "neighbour_delayed_map",
    "neighbour_delayed_radius",
    "sampled_delay_margin",
]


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
    modes (roots of (D4); ``d = 0`` equals ``discrete.spectral_radius``; any ``d`` costs at most
    a root solve of degree :data:`ROOTS_MAX_DEGREE`)."""
    mu = _modes(mus)
    if mu.size == 0:
        return 0.0
    delayed_char_poly(mu[0], b, k, dt_s, substeps, 0)  # the arguments' checks
    return float(max(_two_term_radius(*_reaction_form(z, b, k, dt_s, substeps), d) for z in mu))


def sampled_delay_margin(mus, b: float, k: float, dt_s: float, substeps: int,
                         max_ticks: int | None = None) -> SampledDelayMargin:
    """Largest reaction delay in whole ticks keeping every mode of (D4) inside the unit circle.

    Stages: (1) ``d = 0`` (the undelayed tick map, ``discrete``); (2) per mode, the smallest
    destabilising delay from the unit-circle crossings of (D4) (:func:`first_unstable_delay`: the
    crossing angles in closed form, then a count of the roots inside the circle at every ``d`` up
    to an a-priori bound, O(crossings) per ``d``; never a bisection, so a stability that comes back
    at a longer delay does not hide the first loss); (3) the radii at the margin and one tick past
    it (:func:`delayed_radius`). The scan goes to at most ``max_ticks`` (default
    :data:`MARGIN_MAX_TICKS`); a margin at that cap is reported as the cap.
    """
    _check_dt(dt_s, substeps)
    cap = MARGIN_MAX_TICKS if max_ticks is None else int(max_ticks)
    mu = _modes(mus)
    r0 = delayed_radius(mu, b, k, dt_s, substeps, 0)
    if r0 >= 1:
        return SampledDelayMargin(-1, math.nan, math.nan, r0)
    first = math.inf
    for z in mu:
        F, gamma, q = _reaction_form(z, b, k, dt_s, substeps)
        d = first_unstable_delay(F, gamma, q, min(cap, first - 1) if math.isfinite(first) else cap)
        if d is not None:
            first = min(first, d)
    if not math.isfinite(first) or first > cap:  # stable up to the cap (or for every delay)
        return SampledDelayMargin(cap, cap * dt_s, delayed_radius(mu, b, k, dt_s, substeps, cap), math.nan)
    if first <= 0:  # the crossings find d = 0 unstable where its roots gave r0 just under 1 (a tick map this close
        # to the unit circle, e.g. a subnormal-sized gain): no delay is kept, as for r0 >= 1
        return SampledDelayMargin(-1, math.nan, math.nan, r0)
    lo = int(first) - 1
    return SampledDelayMargin(lo, lo * dt_s, delayed_radius(mu, b, k, dt_s, substeps, lo),
                              delayed_radius(mu, b, k, dt_s, substeps, lo + 1))


# -- the unit-circle crossings of z^d F(z) + gamma q(z) ------------------------------------

#: The delay scans (reaction and neighbour-only margins) stop at this many ticks: a margin past it is
#: reported as "larger than" it. Each tick scanned costs O(crossings) (at most 4), so the cap costs
#: well under a second; the a-priori bound of :func:`first_unstable_delay` is usually far smaller.
MARGIN_MAX_TICKS = 1_000_000
#: Up to this degree (d + 2) a delayed spectral radius is from ``numpy.roots``; above it from counting
#: the roots inside circles of radius rho (:func:`_two_term_radius`), which costs O(1) in d.
ROOTS_MAX_DEGREE = 100
#: The dense neighbour-delay scan (unequal in-weights on a cyclic graph) stops before the sum of the cubes of
#: the delayed maps' dimensions passes this (about a second of eigenvalues on a 2-core machine).
DENSE_SCAN_BUDGET = 2e8

_TWO_PI = 2.0 * math.pi


def _reaction_form(mu: complex, b: float, k: float, dt_s: float, substeps: int):
    """(D4) as ``z^d F(z) + gamma q(z)``: ``F = (z - 1)^2``, ``gamma = mu``, ``q`` (ascending powers)."""
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    q1 = k * c + b * dt_s
    q = np.array([k * dt_s * dt_s - q1, q1])
    return np.array([1.0, -2.0, 1.0]), complex(mu), q


def _neighbour_form(mu: complex, w: float, b: float, k: float, dt_s: float, substeps: int):
    """(D5) for equal in-weights ``w`` (``D = w I``, ``N = w I - L~``), per mode ``mu`` of L~:
    ``z^d ((z - 1)^2 + w q(z)) - (w - mu) q(z)``, as ``z^d F + gamma q``."""
    F0, _, q = _reaction_form(mu, b, k, dt_s, substeps)
    F = F0.copy()
    F[:2] += w * q
    return F, complex(mu) - w, q


def _cheb_abs2(p: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients in ``u = cos(theta)`` of ``|p(e^{i theta})|^2`` (``p`` real, ascending)."""
    c = np.zeros(p.size)
    c[0] = float(p @ p)
    for m in range(1, p.size):
        c[m] = 2.0 * float(p[m:] @ p[:-m])
    return c


def _princ(x):
    """The principal value of an angle, in [-pi, pi)."""
    return (np.asarray(x) + math.pi) % _TWO_PI - math.pi


@dataclass(frozen=True)
class _Crossings:
    """Where ``|F| = |gamma q|`` on the unit circle (independent of d), and what the count of the roots
    of ``P_d = z^d F + gamma q`` inside the circle needs at every d (argument principle, arc by arc)::

        2 pi N_in(d) = 2 pi N_in(0) + d L_F + sum_j s_j (princ(d theta_j + phi_j) - princ(phi_j))

    ``L_F`` the length of the arcs where ``|F| > |gamma q|``; ``theta_j`` the crossings, ``s_j`` +1
    where such an arc starts and -1 where one ends, ``phi_j = arg F - arg(gamma q)`` there. On an arc
    where ``|F|`` dominates, ``arg P_d`` is ``d theta + arg F`` plus a term in (-pi/2, pi/2) fixed by the
    ends; elsewhere it is ``arg(gamma q)`` plus one. ``P_d`` is stable iff ``N_in(d) = d + deg F`` and
    no root lies on the circle (``princ = -pi`` at a crossing).
    """

    n0: int
    """Roots of P_0 = F + gamma q inside the circle."""
    deg: int
    theta: np.ndarray
    phi: np.ndarray
    s: np.ndarray
    length_f: float

    def stable(self, d: np.ndarray) -> np.ndarray:
        d = np.asarray(d, dtype=float)
        arg = _princ(d[:, None] * self.theta[None, :] + self.phi[None, :])
        n_in = self.n0 + (d * self.length_f + arg @ self.s - float(self.s @ _princ(self.phi))) / _TWO_PI
        on_circle = np.any(np.abs(arg) > math.pi - 1e-9, axis=1) if self.theta.size else np.zeros(d.shape, bool)
        return (np.abs(n_in - (d + self.deg)) < 0.5) & ~on_circle

    def bound(self) -> float:
        """A delay past which ``P_d`` is surely unstable (the count falls behind ``d + deg``), inf if never."""
        if self.length_f >= _TWO_PI:
            return math.inf
        return math.floor((self.theta.size * _TWO_PI + _TWO_PI * (self.n0 - self.deg + 1))
                          / (_TWO_PI - self.length_f)) + 2


def _crossings(F: np.ndarray, gamma: complex, q: np.ndarray) -> _Crossings:
    """The crossing data of ``z^d F + gamma q`` (class docstring): the angles are the roots in
    ``u = cos(theta)`` of ``|F|^2 - |gamma|^2 |q|^2``, a polynomial of the degree of F (closed form)."""
    from numpy.polynomial import chebyshev as cheb

    F, q = np.asarray(F, dtype=float), np.asarray(q, dtype=float)
    p0 = np.zeros(max(F.size, q.size), dtype=complex)
    p0[:F.size] += F
    p0[:q.size] += gamma * q
    r0 = np.roots(p0[::-1])
    n0 = int(np.sum(np.abs(r0) < 1))
    cf, cq = _cheb_abs2(F), _cheb_abs2(q)
    h = np.zeros(max(cf.size, cq.size))
    h[:cf.size] += cf
    h[:cq.size] -= abs(gamma) ** 2 * cq
    u = cheb.chebroots(h) if np.any(h[1:] != 0) else np.zeros(0)
    u = np.real(u[np.abs(np.imag(u)) < 1e-12]) if np.iscomplexobj(u) else u
    # Simple roots strictly inside (-1, 1): u = +-1 and double roots touch without crossing.
    u = np.unique(u[(u > -1) & (u < 1)])
    theta = np.sort(np.concatenate((np.arccos(u), _TWO_PI - np.arccos(u))))
    if theta.size == 0:
        f_dom = bool(cheb.chebval(0.0, h) > 0)
        return _Crossings(n0, F.size - 1, theta, theta.copy(), theta.copy(), _TWO_PI if f_dom else 0.0)
    ends = np.append(theta[1:], theta[0] + _TWO_PI)
    f_dom = cheb.chebval(np.cos((theta + ends) / 2), h) > 0  # the arc after each crossing
    z = np.exp(1j * theta)
    phi = np.angle(np.polyval(F[::-1], z)) - np.angle(gamma * np.polyval(q[::-1], z))
    return _Crossings(n0, F.size - 1, theta, phi, np.where(f_dom, 1.0, -1.0),
                      float(np.sum((ends - theta)[f_dom])))


def first_unstable_delay(F, gamma: complex, q, cap: int) -> float | None:
    """The smallest delay ``d >= 0`` (ticks) with a root of ``z^d F(z) + gamma q(z)`` on or outside the
    unit circle: 0 when ``F + gamma q`` is not stable, ``inf`` when no delay destabilises it
    (``|F| > |gamma q|`` on the whole circle), None when none does up to ``cap``.

    The cost is known before the scan: ``min(cap, bound)`` counts (:class:`_Crossings`), in chunks.
    """
    cr = _crossings(np.asarray(F, dtype=float), complex(gamma), np.asarray(q, dtype=float))
    if cr.n0 != cr.deg:
        return 0
    bound = cr.bound()
    if not math.isfinite(bound) and cr.length_f >= _TWO_PI:
        return math.inf
    top = int(min(bound, cap))
    chunk = 1 << 16
    for lo in range(1, top + 1, chunk):
        d = np.arange(lo, min(lo + chunk, top + 1))
        bad = ~cr.stable(d)
        if bad.any():
            return int(d[int(np.argmax(bad))])
    return None


def _two_term_radius(F, gamma: complex, q, d: int) -> float:
    """Largest root modulus of ``z^d F + gamma q``: ``numpy.roots`` up to :data:`ROOTS_MAX_DEGREE`, above
    it the radius rho where the count of roots inside ``|z| < rho`` reaches ``d + deg F`` (the crossings
    of ``rho^d z^d F(rho z) + gamma q(rho z)`` on the unit circle; 60 halvings of the radius)."""
    F, q = np.asarray(F, dtype=float), np.asarray(q, dtype=float)
    d = int(d)
    if d + F.size - 1 <= ROOTS_MAX_DEGREE:
        g = complex(gamma)
        coef = np.zeros(d + F.size, dtype=complex if g.imag else float)
        coef[:F.size] = F[::-1]
        coef[-q.size:] += (g if g.imag else g.real) * q[::-1]
        return float(np.abs(np.roots(coef)).max())

    def all_inside(rho: float) -> bool:
        scale = d * math.log(rho)
        if scale < -700:  # rho^d underflows: the d new roots are outside rho
            return False
        # rho^d z^d F(rho z) + gamma q(rho z), divided by rho^d (same roots; no overflow for rho > 1)
        Fr = F * rho ** np.arange(F.size)
        qr = q * rho ** np.arange(q.size) * math.exp(-scale)
        size = max(float(np.max(np.abs(Fr))), abs(gamma) * float(np.max(np.abs(qr))))
        if not math.isfinite(size):  # far beyond the Cauchy bound of the roots: every root is inside
            return True
        if size > 0:  # one scale for both terms (same roots): |F|^2 must not overflow in the crossings
            Fr, qr = Fr / size, qr / size
        cr = _crossings(Fr, complex(gamma), qr)
        return bool(cr.stable(np.array([d]))[0])

    lo, hi = 0.0, 1.0 + float(np.max(np.abs(np.concatenate((F[:-1], abs(gamma) * q))) / abs(F[-1])))
    for _ in range(60):
        mid = (lo + hi) / 2
        if all_inside(mid):
            hi = mid
        else:
            lo = mid
    return hi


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


@dataclass(frozen=True)
class NeighbourDelayMargin:
    """The neighbour-only delay margin of a graph in ticks, and how it was found."""

    ticks: float
    """Largest d with every delay 0..d stable: ``inf`` when no delay destabilises, -1 when unstable
    without delay, the cap when the scan stopped there (``capped``)."""
    capped: bool
    cap: int
    method: str
    """``acyclic`` (structure), ``crossings`` (equal in-weights: the unit-circle crossings of each
    mode of (D5)) or ``dense`` (unequal in-weights: a scan of the delayed map's eigenvalues)."""


def equal_in_weights(diag: np.ndarray) -> bool:
    return bool(diag.size) and float(np.ptp(diag)) <= 1e-12 * max(1.0, float(np.abs(diag).max()))


def neighbour_delay_margin(L_reduced, b: float, k: float, dt_s: float, substeps: int,
                           max_ticks: int | None = None) -> NeighbourDelayMargin:
    """Largest neighbour-only delay in ticks with every delay 0..d stable (sampled system), with a cost
    known before it starts.

    Stages: (1) acyclic car graph: ``inf`` when the undelayed map is stable (structure, module
    docstring); (2) equal in-weights ``w`` (the cone rule's normal case): (D5) factors over the modes
    ``mu`` of L~ into ``z^d ((z - 1)^2 + w q) - (w - mu) q``, and the smallest destabilising delay of
    each comes from its unit-circle crossings (:func:`first_unstable_delay`, never a bisection:
    stability may come back at a longer delay), up to ``max_ticks`` (default :data:`MARGIN_MAX_TICKS`);
    (3) unequal in-weights: a scan ``d = 0, 1, ...`` of the dense delayed map's eigenvalues, up to
    the delay where its dimension ``n (d + 2)`` would pass :data:`DELAYED_MAP_DENSE_DIM` or the sum
    of the cubes of the dimensions :data:`DENSE_SCAN_BUDGET` (or ``max_ticks``), known before it starts.
    """
    _check_dt(dt_s, substeps)
    Ls = sp.csr_matrix(L_reduced)
    mu, acyclic = laplacian_spectrum(Ls)
    diag = Ls.diagonal()
    cap = MARGIN_MAX_TICKS if max_ticks is None else int(max_ticks)
    r0 = spectral_radius(mu, b, k, dt_s, substeps) if mu.size else 0.0
    if r0 >= 1:
        return NeighbourDelayMargin(-1, False, cap, "acyclic" if acyclic else "crossings")
    if acyclic:
        return NeighbourDelayMargin(math.inf, False, cap, "acyclic")
    if equal_in_weights(diag):
        w = float(diag[0])
        first = math.inf
        for z in _modes(mu):
            d = first_unstable_delay(*_neighbour_form(z, w, b, k, dt_s, substeps),
                                     min(cap, first - 1) if math.isfinite(first) else cap)
            if d is not None:
                first = min(first, d)
        if first == math.inf:
            # inf from every mode: delay-independent; None somewhere: stable up to the cap.
            every = all(first_unstable_delay(*_neighbour_form(z, w, b, k, dt_s, substeps), 0) == math.inf
                        for z in _modes(mu))
            return NeighbourDelayMargin(math.inf if every else cap, not every, cap, "crossings")
        return NeighbourDelayMargin(int(first) - 1, False, cap, "crossings")
    n = Ls.shape[0]
    top, spent = 0, 0
    while top < cap and n * (top + 3) <= DELAYED_MAP_DENSE_DIM and spent + (n * (top + 3)) ** 3 <= DENSE_SCAN_BUDGET:
        top += 1
        spent += (n * (top + 2)) ** 3
    for d in range(1, top + 1):
        if neighbour_delayed_radius(Ls, b, k, dt_s, substeps, d) >= 1:
            return NeighbourDelayMargin(d - 1, False, top, "dense")
    return NeighbourDelayMargin(top, True, top, "dense")


def neighbour_delay_margin_ticks(L_reduced, b: float, k: float, dt_s: float, substeps: int,
                                 max_ticks: int = 200) -> float:
    """:attr:`NeighbourDelayMargin.ticks` of :func:`neighbour_delay_margin` (``max_ticks`` if capped)."""
    return neighbour_delay_margin(L_reduced, b, k, dt_s, substeps, max_ticks).ticks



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
    reaction delay alone, the roots of (D4) with ``d = d_r`` (:func:`delayed_radius`, bounded cost at
    any delay); (1b) cyclic, no reaction delay, equal in-weights: (D5) per mode; (2) cyclic graph of at most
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
    diag = sp.csr_matrix(L_reduced).diagonal()
    if dr == 0 and equal_in_weights(diag):
        # Equal in-weights: (D5) factors over the modes (z^d ((z-1)^2 + w q) - (w - mu) q), any delay.
        w = float(diag[0])
        r = float(max(_two_term_radius(*_neighbour_form(z, w, b, k, dt_s, substeps), ds) for z in mu))
        return DelayedStability(True, r < 1, r, f"cyclic car graph, neighbour-only delay {ds} tick(s): spectral "
                                f"radius {r:.6g} over {mu.size} distinct mode(s) (equal in-weights: (D5) per mode)")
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
