"""String stability, noise propagation and the saturation bound of the consensus laws.

Pure numpy/scipy: the theory of the cars beyond the paper's ideal ones (string stability, noise, saturation).

String stability. In the paper's eq. (2) ``dv/dt = -k L y - b L v - k g_y 1`` a car of level
``l + 1`` follows the cars of level ``l`` with total in-weight ``W``; when the level moves as one
(``y_l``) the car's error obeys ``s^2 Y_{l+1} = W (b s + k) (Y_l - Y_{l+1})``, so the level-to-level
transfer is

    T(s) = W (b s + k) / (s^2 + W (b s + k))                                   (S1)

(the predecessor-following transfer of double-integrator consensus; Seiler, Pant & Hedrick,
"Disturbance propagation in vehicle strings", IEEE TAC 49(10), 2004, eq. (4) and Sec. III). The
lateral law eq. (4) (``dv_x/dt = -k_x L^x x - b_x L^x v_x + k_x g_x C``) has the same form with
``(b_x, k_x)`` from car to car outwards from the wall: call the same functions with its gains.
With ``p = W b``, ``q = W k``, ``x = w^2``::

    |T(i w)|^2 = (q^2 + p^2 x) / ((q - x)^2 + p^2 x)

whose derivative in ``x`` vanishes at ``p^2 x^2 + 2 q^2 x - 2 q^3 = 0``:

    x* = q^2 (sqrt(1 + 2 p^2 / q) - 1) / p^2,    peak = |T(i sqrt(x*))|          (S2)

``x* > 0`` for every ``k > 0``: the peak exceeds 1, so the string amplifies (Seiler et al.:
a double integrator with predecessor following is never string stable). After ``n`` identical
levels the transfer is ``T^n`` and ``||T^n||_inf = peak^n`` exactly (``|T^n| = |T|^n``).

Sampled (``sandbox.model.discrete``: command held over ``m`` substeps): with
``q(z) = (k c + b dt)(z - 1) + k dt^2``, ``c = dt^2 (m-1)/(2m)``, the tick map gives
``K X = q(z) / (z-1)^2 U`` for ``K = [k, b]``, so ``U = -W (K X - K X_pred)`` yields

    T(z) = W q(z) / ((z - 1)^2 + W q(z))                                        (S3)

(the denominator is the characteristic polynomial of ``discrete.tick_map``), peak over ``|z| = 1``
by a log-spaced sweep in ``theta`` refined by a bounded scalar search.

Noise. A car measures each neighbour ``j`` (weight ``w_j``, sum ``W``) with white noise of std
``sigma_p``, ``sigma_v`` drawn every tick, independent per neighbour; the command is
``a = -sum_j w_j (k (e - e_j - n_pj) + b (e_v - e_vj - n_vj))``. Per tick ``x <- A(W) x + B u``,
``u = sum_j w_j (k n_pj + b n_vj)`` of variance ``sum_j w_j^2 (k^2 sigma_p^2 + b^2 sigma_v^2)``. The
steady covariance solves the discrete Lyapunov equation ``P = A P A^T + B B^T var(u)``
(``scipy.linalg.solve_discrete_lyapunov``). For a whole formation: the same with ``L~`` (state
``[e, e_v]`` over the cars, each car's own independent measurement noise on each neighbour).
With delays (``laws.reaction_delay_s``, ``sensing.delay_s``) the noise is drawn afresh every tick
and added to what the car measures, however old: it still enters the command of the current tick,
so the same ``B`` drives the delayed per-tick map (``delay.delayed_map``, state ``[e, e_v]`` plus
the buffered ``sigma``), and the covariance of ``[e, e_v]`` is the leading ``2n x 2n`` block.

Saturation. The command is linear in the initial error, so the largest scale ``s`` of an initial
error ``(e0, ev0)`` whose linear solution keeps ``|a| <= a_max`` is ``a_max / sup_t |a_unit(t)|``.
Continuous (one mode, ``a = -W (k e + b e_v)``, ``a = c1 e^{l1 t} + c2 e^{l2 t}``): the supremum is
at ``t = 0`` or at the first stationary point of ``a`` (a damped oscillation's successive extrema
shrink; a sum of two real exponentials has at most one). Sampled (a chain of ``levels``
identical levels, each following the one ahead): direct iteration of the per-tick map, stopped by
a Lyapunov bound on every later command.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from sandbox.model.discrete import spectral_radius, tick_map

__all__ = [
    "NoiseSpread",
    "StringGain",
    "formation_noise_covariance",
    "noise_spread",
    "sampled_peak_gain",
    "sampled_transfer",
    "saturation_scale",
    "saturation_scale_sampled",
    "string_gain",
    "transfer",
]

_SWEEP_POINTS = 4000


@dataclass(frozen=True)
class StringGain:
    """The level-to-level gain of (S1) and what it predicts after ``levels`` levels."""

    peak: float
    """sup_w |T(i w)| [-] ((S2)); > 1 for every k > 0."""
    peak_rad_s: float
    """The frequency of the peak [rad/s]."""
    levels: int
    amplification: float
    """peak ** levels = ||T^levels||_inf: the worst amplification of a sinusoid after that many levels [-]."""


@dataclass(frozen=True)
class NoiseSpread:
    """Steady-state spread of one follower's error under measurement noise."""

    position_std_m: float
    speed_std_mps: float
    covariance: np.ndarray
    """2x2 steady covariance of (e, e_v) [m^2, m^2/s, m^2/s^2]."""


def _check_gains(b: float, k: float, W: float) -> None:
    if not all(math.isfinite(v) and v > 0 for v in (b, k, W)):
        raise ValueError(f"gains: b, k and W must be finite and > 0 (got b = {b!r}, k = {k!r}, W = {W!r})")


def transfer(w_rad_s, b: float, k: float, W: float) -> np.ndarray:
    """``T(i w)`` of (S1), vectorised over ``w`` [-]."""
    s = 1j * np.asarray(w_rad_s, dtype=float)
    num = W * (b * s + k)
    return num / (s * s + num)


def string_gain(b: float, k: float, W: float, levels: int = 1) -> StringGain:
    """Peak of ``|T(i w)|`` in closed form ((S2)) and its ``levels``-th power."""
    _check_gains(b, k, W)
    p, q = W * b, W * k
    if p * p > 0.0:
        x = q * q * (math.sqrt(1 + 2 * p * p / q) - 1) / (p * p)
    else:  # b W so small that its square underflows: the same root in the form that has no 0 / 0 (x -> q)
        x = 2.0 * q / (1.0 + math.sqrt(1.0 + 2.0 * p * p / q))
    w = math.sqrt(x)
    peak = float(abs(transfer(w, b, k, W)))
    return StringGain(peak, w, int(levels), peak ** int(levels))


def sampled_transfer(theta_rad, b: float, k: float, W: float, dt_s: float, substeps: int) -> np.ndarray:
    """``T(e^{i theta})`` of (S3) for the per-tick map (theta = w dt, per tick) [-]."""
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    z = np.exp(1j * np.asarray(theta_rad, dtype=float))
    qz = (k * c + b * dt_s) * (z - 1) + k * dt_s * dt_s
    return W * qz / ((z - 1) ** 2 + W * qz)


def sampled_peak_gain(b: float, k: float, W: float, dt_s: float, substeps: int, levels: int = 1) -> StringGain:
    """Peak of ``|T(e^{i theta})|`` over ``theta in (0, pi]`` ((S3)); ``peak_rad_s = theta / dt``.

    Stages: (1) a log-spaced sweep of theta from 1e-9 pi to pi; (2) a bounded scalar search
    between the sweep's neighbours of the best point. Requires a stable tick map.
    """
    best, best_t = _sampled_peak(b, k, W, dt_s, substeps)
    return StringGain(best, float(best_t / dt_s), int(levels), best ** int(levels))


@functools.lru_cache(maxsize=64, typed=True)
def _sampled_peak(b: float, k: float, W: float, dt_s: float, substeps: int) -> tuple[float, float]:
    """The peak of :func:`sampled_peak_gain` and its theta, kept per (b, k, W, dt, substeps): a pure function of
    them (the run's monitors and its first figures ask it for the same gains; ``typed``: an int is not its float,
    equal keys are the same numbers but -0.0, which the gains check refuses before anything is kept)."""
    _check_gains(b, k, W)
    if spectral_radius([W], b, k, dt_s, substeps) >= 1:
        raise ValueError(f"sampled_peak_gain: the per-tick map is unstable for b = {b:g}, k = {k:g}, "
                         f"W = {W:g}, dt = {dt_s:g} s, substeps = {substeps} (no finite peak)")
    th = np.pi * np.logspace(-9, 0, _SWEEP_POINTS)
    g = np.abs(sampled_transfer(th, b, k, W, dt_s, substeps))
    j = int(np.argmax(g))
    lo, hi = th[max(j - 1, 0)], th[min(j + 1, th.size - 1)]
    res_x, res_fun = _minimize_bounded(lambda t: -abs(sampled_transfer(t, b, k, W, dt_s, substeps)), lo, hi,
                                       xatol=1e-14 * hi)
    best_t, best = (res_x, -res_fun) if -res_fun > g[j] else (th[j], g[j])
    return float(best), best_t


def _minimize_bounded(func, x1: float, x2: float, xatol: float = 1e-5, maxiter: int = 500) -> tuple[float, float]:
    """Brent's bounded scalar minimisation, ``(x, f(x))``: step for step what
    ``scipy.optimize.minimize_scalar(func, bounds=(x1, x2), method="bounded")`` does (scipy's
    ``_minimize_scalar_bounded``, BSD-licensed, without its messages), so the figures are the same to the
    last bit, without importing scipy.optimize (about a tenth of a second of every run's start-up)."""
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = x1, x2
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = func(x)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * np.abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while np.abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = 1
        if np.abs(e) > tol1:  # a parabolic fit
            golden = 0
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = np.abs(q)
            r = e
            e = rat
            if (np.abs(p) < np.abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = np.sign(xm - xf) + ((xm - xf) == 0)
                    rat = tol1 * si
            else:
                golden = 1
        if golden:  # a golden-section step
            e = a - xf if xf >= xm else b - xf
            rat = golden_mean * e
        si = np.sign(rat) + (rat == 0)
        x = xf + si * np.maximum(np.abs(rat), tol1)
        fu = func(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * np.abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf, fx


# -- noise -------------------------------------------------------------------------------


def noise_spread(b: float, k: float, W: float, dt_s: float, substeps: int,
                 sigma_p_m: float, sigma_v_mps: float, weights=None) -> NoiseSpread:
    """Steady-state std of one follower's (e, e_v) when the neighbours it measures sit at their
    equilibrium and each measurement carries white noise per tick (module docstring).

    ``weights``: the in-weights of the noisy neighbours (default ``[W]``, one neighbour); they
    sum to ``W``, the in-weight of the law.
    """
    _check_gains(b, k, W)
    w = np.array([W] if weights is None else weights, dtype=float)
    if abs(w.sum() - W) > 1e-9 * W:
        raise ValueError(f"weights: must sum to W = {W:g} (got {w.sum():g})")
    if spectral_radius([W], b, k, dt_s, substeps) >= 1:
        raise ValueError("noise_spread: the per-tick map is unstable (no steady state)")
    m = int(substeps)
    A = tick_map(W, b, k, dt_s, m)
    B = np.array([dt_s * dt_s * (m - 1) / (2 * m), dt_s])
    var_u = float(np.sum(w * w)) * (k * k * sigma_p_m ** 2 + b * b * sigma_v_mps ** 2)
    P = sla.solve_discrete_lyapunov(A, np.outer(B, B) * var_u)
    return NoiseSpread(math.sqrt(P[0, 0]), math.sqrt(P[1, 1]), P)


def formation_noise_covariance(L_reduced, b: float, k: float, dt_s: float, substeps: int,
                               sigma_p_m: float, sigma_v_mps: float, weights_squared=None,
                               reaction_ticks: int = 0, sensing_ticks: int = 0, weight_cov=()) -> np.ndarray:
    """Steady covariance (2n x 2n, order ``[e, e_v]``) of a formation under measurement noise.

    ``x <- A x + [c I; dt I] u`` with ``A = [[I - c k L~, dt I - c b L~], [-dt k L~, I - dt b L~]]``
    (``discrete.tick_map`` with ``mu`` replaced by ``L~``), ``u_i = sum_j w_ij (k n_pij + b n_vij)``
    independent over cars of variance ``s_i (k^2 sigma_p^2 + b^2 sigma_v^2)``; ``s_i = sum_j w_ij^2`` over the
    neighbours car ``i`` measures (leader included), given as ``weights_squared`` (default: the
    square of the diagonal of L~, one neighbour per car). With ``reaction_ticks`` or
    ``sensing_ticks``, ``A`` is :func:`sandbox.model.delay.delayed_map` (dimension
    ``n (d_r + d_s + 2)``, module docstring) and the result its leading ``2n x 2n`` block.

    ``weight_cov``: random weights (dropout, :func:`sandbox.model.measurement.dropout_moments`):
    per car ``(i, sources, Cov(w'_i))``, with ``L_reduced`` and ``weights_squared`` the mean graph's
    and ``E[sum_j w'_ij^2]``. The weights' fluctuation adds to car ``i``'s command the white term
    ``-sum_j delta_ij (sigma_i - sigma_j)`` (own ``sigma`` ``d_r`` ticks old, a car source's ``d_r +
    d_s``, a non-car source's 0) of variance ``sum_jl Cov_jl f_j P f_l^T``, ``f_j`` the functional
    of the state giving ``sigma_i - sigma_j``: the covariance solves ``P = A P A^T + B diag(q0 +
    c(P)) B^T``, by Lyapunov solves repeated until ``P`` stops changing (the mean-square moments,
    exact for the linear loop). Raises ``ValueError`` when the map is unstable (no steady state)
    or the repetition does not settle (not mean-square stable).
    """
    L = np.asarray(L_reduced.toarray() if sp.issparse(L_reduced) else L_reduced, dtype=float)
    n = L.shape[0]
    m = int(substeps)
    c = dt_s * dt_s * (m - 1) / (2 * m)
    eye = np.eye(n)
    if reaction_ticks or sensing_ticks:
        from sandbox.model.delay import delayed_map

        A = delayed_map(L, b, k, dt_s, m, reaction_ticks, sensing_ticks)
    else:
        A = np.block([[eye - c * k * L, dt_s * eye - c * b * L], [-dt_s * k * L, eye - dt_s * b * L]])
    if A.size and np.abs(np.linalg.eigvals(A)).max() >= 1:
        raise ValueError("formation_noise_covariance: the per-tick map is unstable (no steady state)")
    s = np.diag(L) ** 2 if weights_squared is None else np.asarray(weights_squared, dtype=float)
    Bm = np.zeros((A.shape[0], n))
    Bm[:n], Bm[n:2 * n] = c * eye, dt_s * eye
    q0 = s * (k * k * sigma_p_m ** 2 + b * b * sigma_v_mps ** 2)
    P = sla.solve_discrete_lyapunov(A, (Bm * q0) @ Bm.T)
    if len(weight_cov):
        P = _with_random_weights(A, Bm, q0, P, weight_cov, n, b, k, int(reaction_ticks), int(sensing_ticks))
    return P[:2 * n, :2 * n]


def _sigma_row(size: int, n: int, i: int, age: int, b: float, k: float) -> np.ndarray:
    """The functional of the (delayed) state giving car ``i``'s ``sigma`` ``age`` ticks ago."""
    r = np.zeros(size)
    if age == 0:
        r[i], r[n + i] = k, b
    else:
        r[(age + 1) * n + i] = 1.0
    return r


def _with_random_weights(A, Bm, q0, P, weight_cov, n: int, b: float, k: float, dr: int, ds: int,
                         rtol: float = 1e-10, max_rounds: int = 200) -> np.ndarray:
    """The fixed point of ``P = A P A^T + B diag(q0 + c(P)) B^T`` (formation_noise_covariance)."""
    size = A.shape[0]
    terms = []
    for i, sources, C in weight_cov:
        own = _sigma_row(size, n, int(i), dr, b, k)
        F = np.array([own - (_sigma_row(size, n, int(j), dr + ds, b, k) if j < n else 0.0) for j in sources])
        terms.append((int(i), F, np.asarray(C, dtype=float)))
    for _ in range(max_rounds):
        q = q0.copy()
        for i, F, C in terms:
            q[i] += float(np.sum(C * (F @ P @ F.T)))
        new = sla.solve_discrete_lyapunov(A, (Bm * q) @ Bm.T)
        scale = float(np.abs(new).max())
        if not np.isfinite(scale):
            break
        if float(np.abs(new - P).max()) <= rtol * scale:
            return new
        P = new
    raise ValueError("formation_noise_covariance: the covariance under random weights does not settle "
                     "(the loop is not mean-square stable)")


# -- saturation ---------------------------------------------------------------------------


def _peak_command_continuous(b: float, k: float, W: float, e0: float, ev0: float) -> float:
    """sup_t |a(t)| of one continuous mode from (e0, ev0), a = -W (k e + b e_v) (module docstring)."""
    G = np.array([[0.0, 1.0], [-W * k, -W * b]])
    C = np.array([-W * k, -W * b])
    x0 = np.array([e0, ev0], dtype=float)
    a0, a1 = C @ x0, C @ G @ x0  # a(0), a'(0)
    best = abs(a0)
    disc = (W * b) ** 2 - 4 * W * k
    if abs(disc) <= 1e-12 * (W * b) ** 2:  # repeated root: a = (c1 + c2 t) e^{l t}
        lam = -W * b / 2
        c1, c2 = a0, a1 - lam * a0
        if c2 != 0:
            t = -(c2 + lam * c1) / (lam * c2)
            if t > 0:
                best = max(best, abs((c1 + c2 * t) * math.exp(lam * t)))
        return best
    # a(t) = c1 e^{l1 t} + c2 e^{l2 t}:  c1 + c2 = a0, l1 c1 + l2 c2 = a1
    l1, l2 = np.linalg.eigvals(G).astype(complex)
    c1 = (a1 - l2 * a0) / (l1 - l2)
    c2 = a0 - c1
    if c1 == 0 or c2 == 0:
        return best
    # stationary: l1 c1 e^{l1 t} + l2 c2 e^{l2 t} = 0  <=>  e^{(l1 - l2) t} = -l2 c2 / (l1 c1)
    r = complex(-l2 * c2 / (l1 * c1))
    dl = complex(l1 - l2)
    if disc > 0:
        if r.real > 0:
            t = math.log(r.real) / dl.real
            if t > 0:
                best = max(best, abs((c1 * np.exp(l1 * t) + c2 * np.exp(l2 * t)).real))
        return best
    # complex pair l = sigma +- i w1, dl = 2 i w1: t = (arg r + 2 pi n) / (2 w1), one stationary
    # point every pi / w1 (a damped sinusoid), whose |a| shrink: the first t > 0 is enough
    spacing = 2 * math.pi / abs(dl.imag)
    t = (np.log(r) / dl).real % spacing
    if t == 0:
        t = spacing
    val = (c1 * np.exp(l1 * t) + c2 * np.exp(l2 * t)).real
    return max(best, abs(val))


def saturation_scale(b: float, k: float, W: float, a_max_mps2: float,
                     e0_m: float = 1.0, ev0_mps: float = 0.0) -> float:
    """Largest ``s`` with ``|a(t)| <= a_max`` for the continuous linear solution from
    ``s (e0, ev0)`` (one mode, in-weight W): ``a_max / sup_t |a_unit(t)|`` (closed form).

    A leader's speed step ``dv`` is ``(e0, ev0) = (0, -1)`` with ``s = dv``; an initial gap error
    ``e`` is ``(1, 0)``. ``inf`` for a zero direction.
    """
    _check_gains(b, k, W)
    if not (a_max_mps2 > 0):
        raise ValueError(f"a_max_mps2: must be > 0 (got {a_max_mps2!r})")
    peak = _peak_command_continuous(b, k, W, e0_m, ev0_mps)
    return math.inf if peak == 0 else a_max_mps2 / peak


def _chain_map(b, k, W, dt_s, m, levels):
    """Per-tick map of ``levels`` identical levels, level l following level l-1 (level 0 the leader)."""
    n = int(levels)
    L = W * (np.eye(n) - np.eye(n, k=-1))
    c = dt_s * dt_s * (m - 1) / (2 * m)
    eye = np.eye(n)
    A = np.block([[eye - c * k * L, dt_s * eye - c * b * L], [-dt_s * k * L, eye - dt_s * b * L]])
    C = -np.hstack([k * L, b * L])  # commands of every level
    return A, C


def saturation_scale_sampled(b: float, k: float, W: float, dt_s: float, substeps: int, a_max_mps2: float,
                             e0_m: float = 1.0, ev0_mps: float = 0.0, levels: int = 1,
                             max_ticks: int = 10_000_000) -> float:
    """Largest ``s`` with every level's command ``|a_t| <= a_max`` on the per-tick map of a chain
    of ``levels`` levels, every level starting at ``s (e0, ev0)`` (a leader's speed step moves
    them all alike).

    Stages: (1) iterate ``x <- A x`` in blocks of 1024 ticks (powers of A applied at once);
    (2) stop when the Lyapunov bound ``sup_{t' >= t} |a_i| <= sqrt(C_i P^{-1} C_i^T x^T P x)``
    (``A^T P A - P = -I``) falls below the peak found; (3) ``a_max / peak``.
    """
    _check_gains(b, k, W)
    m = int(substeps)
    if spectral_radius([W], b, k, dt_s, m) >= 1:
        raise ValueError("saturation_scale_sampled: the per-tick map is unstable")
    A, C = _chain_map(b, k, W, dt_s, m, levels)
    n = int(levels)
    x = np.concatenate([np.full(n, e0_m), np.full(n, ev0_mps)]).astype(float)
    P = sla.solve_discrete_lyapunov(A.T, np.eye(2 * n))
    Pinv = np.linalg.inv(P)
    cpc = np.sqrt(np.einsum("ij,jk,ik->i", C, Pinv, C))
    block = 1024
    powers = np.empty((block, 2 * n, 2 * n))
    powers[0] = np.eye(2 * n)
    for j in range(1, block):
        powers[j] = A @ powers[j - 1]
    Ab = A @ powers[-1]
    peak, t = 0.0, 0
    while t < max_ticks:
        xs = powers @ x  # states at ticks t .. t + block - 1
        peak = max(peak, float(np.abs(xs @ C.T).max()))
        x = Ab @ x
        t += block
        if (cpc * math.sqrt(max(x @ P @ x, 0.0))).max() <= peak:
            break
    return math.inf if peak == 0 else a_max_mps2 / peak
