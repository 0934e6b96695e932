"""Exact discrete-time stability of the system the sandbox integrates.

Pure numpy. The paper's laws, eq. (2) ``dv_y/dt = -k L^y y - b L^y v_y - k g_y 1`` and eq. (4)
``dv_x/dt = -k_x L^x x - b_x L^x v_x + k_x g_x C``, are continuous. The sandbox does not integrate
them continuously: ``sandbox.run.tick`` computes the command once per control period ``dt`` from
one snapshot and ``World.step`` holds it over ``m = time.substeps`` pymunk steps of ``h = dt/m``.
Each pymunk step moves a body with the velocity it had *before* the step and then updates the
velocity from the force (FACTS.md, "Integration order"; measured again for this module)::

    q <- q + h v          then          v <- v + h a        (a held for the whole tick)

In error coordinates ``e = y - y*``, ``e_v = v - v*`` (the leader moves at constant speed and is
advanced exactly) one eigen-mode ``mu`` of the reduced Laplacian ``L~`` has the command
``a = -mu k e - mu b e_v``. Summing the ``m`` substeps, ``v`` gains ``dt a`` and ``q`` gains
``dt v + c a`` with ``c = h^2 (0 + 1 + ... + m-1) = dt^2 (m-1)/(2m)``, so the per-tick map is::

    A(mu) = [[1 - mu k c,  dt - mu b c],
             [ -mu k dt,   1 - mu b dt]]

    tr A  = 2 - mu b dt - mu k dt^2 (m-1)/(2m)
    det A = 1 - mu b dt + mu k dt^2 (m+1)/(2m)

(``m = 1`` is explicit Euler; ``m -> inf`` is the exact zero-order hold of the continuous law.)
An equivalent form, used for complex ``mu``: the eigenvalues are ``z = 1 + dt w`` where ``w``
solves the continuous characteristic equation ``w^2 + mu b' w + mu k = 0`` with the damping
raised to ``b' = b + k dt (m-1)/(2m)``; for ``m = 1`` this is the familiar ``z = 1 + dt s``.

For a formation the whole map is ``A`` with ``mu`` replaced by ``L~`` (it is linear in ``mu``),
so its eigenvalues are those of ``A(mu)`` over the eigenvalues ``mu`` of ``L~``. With equal
in-weight ``W`` on a one-level graph every ``mu = W`` and ``L~`` is defective: the spectrum is
still that of ``A(W)``, so pass ``W`` (from the structure), not a bare ``eigvals`` of ``L~``.

Stability is ``spectral radius < 1`` (strict: a mode with ``mu = 0``, a car without a path to the
leader, has an eigenvalue 1 and is never asymptotically stable). For real ``mu`` Jury's conditions
on ``z^2 - tr z + det`` give the region in closed form:

    (J1) det < 1        <=>  b > k dt (m+1)/(2m)           (an underdamped pair leaves |z| = 1)
    (J2) det > -1
    (J3) 1 - tr + det = mu k dt^2 > 0  <=>  mu k > 0        (no eigenvalue at z = 1)
    (J4) 1 + tr + det = 4 - 2 mu b dt + mu k dt^2 / m > 0  (no real eigenvalue at z = -1)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DiscreteStability",
    "continuous_rate_per_s",
    "describe_instability",
    "discrete_stability",
    "jury_stable",
    "largest_stable_dt_s",
    "slowest_rate_per_s",
    "spectral_radius",
    "tick_map",
]

_SCAN_POINTS = 1024
"""Grid points of the dt scan for complex mu (before bisection)."""
_BISECT_STEPS = 80


@dataclass(frozen=True)
class DiscreteStability:
    """Stability of the per-tick map over all modes, for one (b, k, dt, substeps)."""

    spectral_radius: float
    """Largest |z| over the eigenvalues of A(mu) for every mode mu [-]."""
    rate_per_s: float
    """ln(spectral_radius) / dt: the slowest discrete mode as a rate [1/s], < 0 when stable."""
    largest_stable_dt_s: float
    """Upper end of the stable interval (0, dt_max) of control periods at this substeps [s]."""
    stable: bool
    """spectral_radius < 1."""
    continuous_rate_per_s: float
    """max Re(s) of s^2 + mu b s + mu k = 0 over the modes [1/s]: the continuous margin, for comparison."""


# -- checks -----------------------------------------------------------------


def _check(dt_s: float | None, substeps: int) -> None:
    if dt_s is not None and not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s: must be a finite number > 0 (got {dt_s!r})")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps: must be an integer >= 1 (got {substeps!r})")


def _modes(mus) -> np.ndarray:
    """Distinct eigenvalues as a flat array (real dtype when all are real)."""
    mu = np.unique(np.atleast_1d(np.asarray(mus)).ravel())
    if np.iscomplexobj(mu) and np.all(mu.imag == 0):
        mu = np.unique(mu.real)
    return mu


# -- the map ------------------------------------------------------------------


def tick_map(mu: complex, b: float, k: float, dt_s: float, substeps: int) -> np.ndarray:
    """The 2x2 per-tick map of one mode on (e, e_v) (module docstring; paper eq. (2)/(4)).

    Stages: (1) the command ``a = -mu k e - mu b e_v`` from the tick's snapshot; (2) ``m``
    pymunk steps of ``h = dt/m``, each ``q += h v`` then ``v += h a``, which sum to
    ``q += dt v + c a``, ``v += dt a`` with ``c = dt^2 (m-1)/(2m)``. Complex when ``mu`` is.
    """
    _check(dt_s, substeps)
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    mb, mk = mu * b, mu * k
    return np.array([[1 - mk * c, dt_s - mb * c],
                     [-mk * dt_s, 1 - mb * dt_s]])


def _tr_det(mu, b, k, dt, m):
    tr = 2 - mu * b * dt - mu * k * dt * dt * (m - 1) / (2 * m)
    det = 1 - mu * b * dt + mu * k * dt * dt * (m + 1) / (2 * m)
    return tr, det


def _radius_real(mu: np.ndarray, b, k, dt, m) -> np.ndarray:
    """Spectral radius of A(mu) for real mu, from trace and determinant (no eig solver)."""
    tr, det = _tr_det(mu, b, k, dt, m)
    disc = tr * tr - 4 * det
    with np.errstate(invalid="ignore"):
        real_pair = (np.abs(tr) + np.sqrt(np.maximum(disc, 0.0))) / 2
        complex_pair = np.sqrt(np.maximum(det, 0.0))
    return np.where(disc >= 0, real_pair, complex_pair)


def _radius_complex(mu: np.ndarray, b, k, dt, m) -> np.ndarray:
    """Spectral radius of A(mu) from the eigenvalues of the 2x2 maps (any mu)."""
    c = dt * dt * (m - 1) / (2 * m)
    a = np.empty(mu.shape + (2, 2), dtype=complex)
    a[..., 0, 0] = 1 - mu * k * c
    a[..., 0, 1] = dt - mu * b * c
    a[..., 1, 0] = -mu * k * dt
    a[..., 1, 1] = 1 - mu * b * dt
    return np.abs(np.linalg.eigvals(a)).max(axis=-1)


def spectral_radius(mus, b: float, k: float, dt_s: float, substeps: int) -> float:
    """Largest |z| over the eigenvalues of A(mu) for every mode mu in ``mus`` [-].

    Real modes use trace and determinant in closed form; complex modes the eigenvalues of
    the 2x2 map. An empty ``mus`` (no cars) gives 0.
    """
    _check(dt_s, substeps)
    mu = _modes(mus)
    if mu.size == 0:
        return 0.0
    if np.iscomplexobj(mu):
        return float(_radius_complex(mu, b, k, dt_s, int(substeps)).max())
    return float(_radius_real(mu, b, k, dt_s, int(substeps)).max())


def slowest_rate_per_s(mus, b: float, k: float, dt_s: float, substeps: int) -> float:
    """``ln(spectral radius) / dt`` [1/s]: the slowest discrete mode as a continuous rate.

    Negative when stable; comparable with :func:`continuous_rate_per_s` (max Re(s)), to which
    it tends as dt -> 0. ``-inf`` for a deadbeat map (radius 0) or no modes.
    """
    rho = spectral_radius(mus, b, k, dt_s, substeps)
    return -math.inf if rho == 0 else math.log(rho) / dt_s


def continuous_rate_per_s(mus, b: float, k: float) -> float:
    """max Re(s) over the roots of ``s^2 + mu b s + mu k = 0`` for every mode [1/s]."""
    mu = _modes(mus).astype(complex)
    if mu.size == 0:
        return -math.inf
    p, q = mu * b, mu * k
    root = np.sqrt(p * p - 4 * q)
    return float(np.maximum(((-p + root) / 2).real, ((-p - root) / 2).real).max())


# -- Jury -------------------------------------------------------------------------


def jury_stable(mu: float, b: float, k: float, dt_s: float, substeps: int) -> bool:
    """Jury's conditions for real ``mu`` (module docstring): |det| < 1 and |tr| < 1 + det."""
    _check(dt_s, substeps)
    mu = complex(mu)
    if mu.imag != 0:
        raise ValueError(f"mu: Jury's test here is for real mu (got {mu!r}); use spectral_radius")
    tr, det = _tr_det(mu.real, b, k, dt_s, int(substeps))
    return bool(abs(det) < 1 and abs(tr) < 1 + det)


def _first_root(a2: np.ndarray, a1: np.ndarray, a0: float) -> np.ndarray:
    """Smallest positive root of ``a2 t^2 - a1 t + a0`` (a2 > 0, a1 > 0, a0 > 0), inf if none.

    Written as ``2 a0 / (a1 + sqrt(a1^2 - 4 a2 a0))`` to avoid cancellation.
    """
    disc = a1 * a1 - 4 * a2 * a0
    with np.errstate(invalid="ignore", divide="ignore"):
        r = 2 * a0 / (a1 + np.sqrt(np.maximum(disc, 0.0)))
    return np.where(disc >= 0, r, np.inf)


def _largest_dt_real(mu: np.ndarray, b: float, k: float, m: int) -> np.ndarray:
    """Closed form per real mode: the first dt > 0 at which one of Jury's conditions fails.

    With ``p = mu b``, ``q = mu k``, ``alpha = (m+1)/(2m)``: the set of stable dt is empty
    unless p > 0 and q > 0 (J3 and small dt in J1); then it starts at 0 and ends at the
    smallest of (J1) ``p / (q alpha)``, (J4) the first root of ``(q/m) dt^2 - 2 p dt + 4``,
    (J2) the first root of ``q alpha dt^2 - p dt + 2`` (never the smallest: det = -1 needs an
    eigenvalue already outside the unit circle, kept as a guard).
    """
    p, q = mu * b, mu * k
    alpha = (m + 1) / (2 * m)
    ok = (p > 0) & (q > 0)
    p, q = np.where(ok, p, 1.0), np.where(ok, q, 1.0)
    j1 = p / (q * alpha)
    j4 = _first_root(q / m, 2 * p, 4.0)
    j2 = _first_root(q * alpha, p, 2.0)
    return np.where(ok, np.minimum(np.minimum(j1, j4), j2), 0.0)


def _radius_roots(mu: np.ndarray, b: float, k: float, dt: np.ndarray, m: int) -> np.ndarray:
    """Spectral radius via z = 1 + dt w, w^2 + mu (b + k dt (m-1)/(2m)) w + mu k = 0 (vectorised)."""
    beff = b + k * dt * (m - 1) / (2 * m)
    p, q = mu * beff, mu * k
    root = np.sqrt(p * p - 4 * q + 0j)
    w1, w2 = (-p + root) / 2, (-p - root) / 2
    return np.maximum(np.abs(1 + dt * w1), np.abs(1 + dt * w2))


def _largest_dt_complex(mu: np.ndarray, b: float, k: float, m: int) -> np.ndarray:
    """Bracketing search per complex mode: scan (0, U] on a grid, bisect the first crossing.

    ``U`` bounds the stable set: past it ``|det A| > 1``, so the radius exceeds 1. A stable
    window narrower than U / 1024 before the first detected crossing could be missed.
    """
    out = np.zeros(mu.shape)
    p_abs, q_abs = np.abs(mu * b), np.abs(mu * k)
    alpha = (m + 1) / (2 * m)
    for i, z in enumerate(mu):
        if continuous_rate_per_s([z], b, k) >= 0 or q_abs[i] == 0:
            continue  # not stable even for dt -> 0
        # |det| >= |mu| k alpha dt^2 - |mu| b dt - 1 > 1 beyond the positive root:
        upper = (p_abs[i] + math.sqrt(p_abs[i] ** 2 + 8 * q_abs[i] * alpha)) / (2 * q_abs[i] * alpha)
        grid = upper * np.arange(1, _SCAN_POINTS + 1) / _SCAN_POINTS
        bad = np.nonzero(_radius_roots(z, b, k, grid, m) >= 1)[0]
        j = int(bad[0]) if bad.size else _SCAN_POINTS - 1
        lo, hi = (grid[j - 1] if j > 0 else 0.0), grid[j]
        for _ in range(_BISECT_STEPS):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if _radius_roots(z, b, k, np.array(mid), m) < 1:
                lo = mid
            else:
                hi = mid
        out[i] = lo if lo > 0 else hi
    return out


def largest_stable_dt_s(mus, b: float, k: float, substeps: int) -> float:
    """Upper end of the interval (0, dt_max) of control periods keeping every mode stable [s].

    ``substeps`` is held fixed (each tick is ``substeps`` physics steps of ``dt/substeps``).
    The stable set in dt is an interval starting at 0 (for continuous-stable gains) that ends
    where an eigenvalue first reaches the unit circle; this returns that end (``0`` when no
    dt > 0 is stable, ``inf`` for no modes). Real modes: Jury in closed form
    (:func:`_largest_dt_real`); complex modes: a bracketing search on the eigenvalues.
    Rates: raising ``substeps`` relaxes (J1) from ``b > k dt`` (m = 1) to ``b > k dt / 2``
    (m -> inf, the zero-order hold), never further.
    """
    _check(None, substeps)
    mu = _modes(mus)
    if mu.size == 0:
        return math.inf
    m = int(substeps)
    if np.iscomplexobj(mu):
        is_real = mu.imag == 0
        dts = np.concatenate([_largest_dt_real(mu[is_real].real, b, k, m),
                              _largest_dt_complex(mu[~is_real], b, k, m)])
    else:
        dts = _largest_dt_real(mu, b, k, m)
    return float(dts.min())


# -- the record and the message -----------------------------------------------------


def discrete_stability(mus, b: float, k: float, dt_s: float, substeps: int) -> DiscreteStability:
    """Stability of the per-tick map for the modes ``mus`` (eigenvalues of L~; W for every
    mode of a one-level graph with equal in-weight W)."""
    rho = spectral_radius(mus, b, k, dt_s, substeps)
    return DiscreteStability(
        spectral_radius=rho,
        rate_per_s=-math.inf if rho == 0 else math.log(rho) / dt_s,
        largest_stable_dt_s=largest_stable_dt_s(mus, b, k, substeps),
        stable=rho < 1,
        continuous_rate_per_s=continuous_rate_per_s(mus, b, k),
    )


def _radius_text(rho: float) -> str:
    """Three decimals, more until the printed value is not 1 (1.002, 1.0000003)."""
    for digits in range(3, 16):
        text = f"{rho:.{digits}f}".rstrip("0").rstrip(".")
        if float(text) != 1.0:
            return text
    return repr(rho)


def describe_instability(mus, b: float, k: float, dt_s: float, substeps: int) -> str | None:
    """The validator's message when the per-tick map is not stable, else ``None``.

    ``the per-tick map is unstable for b = 0.01, k = 0.5, W = 1 (spectral radius 1.002);
    largest stable dt is 0.02 s``. ``W = ...`` when every mode is the same real mu (the
    equal-in-weight one-level case), else ``mu = ..., the worst of N modes,``.
    """
    st = discrete_stability(mus, b, k, dt_s, substeps)
    if st.stable:
        return None
    mu = _modes(mus)
    if mu.size == 1 and not np.iscomplexobj(mu):
        who = f"W = {float(mu[0]):g}"
    else:
        radii = (_radius_complex(mu.astype(complex), b, k, dt_s, int(substeps)) if np.iscomplexobj(mu)
                 else _radius_real(mu, b, k, dt_s, int(substeps)))
        worst = mu[int(np.argmax(radii))]
        text = f"{worst:g}" if not np.iscomplexobj(mu) else f"{complex(worst):.4g}"
        who = f"mu = {text}, the worst of {mu.size} modes,"
    if st.largest_stable_dt_s > 0:
        limit = f"largest stable dt is {st.largest_stable_dt_s:.4g} s"
    else:
        limit = "no control period is stable for these gains (the continuous system is not stable)"
    return (f"the per-tick map is unstable for b = {b:g}, k = {k:g}, {who} "
            f"(spectral radius {_radius_text(st.spectral_radius)}); {limit}")
