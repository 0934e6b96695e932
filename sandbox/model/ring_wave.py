"""A ring's own figures (docs/rings.md): spacing against L/N, and the stop-and-go wave of Sugiyama's experiment.

Pure numpy. On a ring there is no leader and there are no levels, so the straight road's theory errors
(level gaps against ``g_y/W`` behind the leader, speed against ``v0``) are replaced by
:func:`ring_errors`: each car's arc gap to the car ahead against the ring's equilibrium spacing ``L/N``,
and each car's speed against the fleet's mean (the common speed, the Laplacian's zero mode).

The wave (:func:`wave_speed_mps`): at every sample, where along the ring the slowest car is; unwrapped
round the loop and fitted with a straight line in time (least squares), its slope is the jam's speed
against the ground: negative when the wave runs backwards, as on every real road (Sugiyama et al. 2008:
about -20 km/h).

The live ring theory's helpers (:mod:`sandbox.run.ring_monitor`): :func:`circulant_weights` recognises a
sensed car graph that is a circulant (every car follows the same cars ahead, in the ring's order, with the
same weights), whose modes have the closed form of :func:`sandbox.model.ring.ring_eigenvalues` (no dense
eigenvalue solve); :func:`idm_first_unstable_cars` is
:func:`sandbox.model.ring.idm_ring_critical_cars` for given partials, vectorised over the car counts.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.metrics import TheoryErrors

__all__ = ["arc_gaps", "circulant_weights", "idm_first_unstable_cars", "ring_errors", "wave_speed_mps"]


def arc_gaps(y: np.ndarray, length_m: float) -> np.ndarray:
    """Per car (row order), the arc distance from its centre to the centre of the next car ahead [m]."""
    n = y.shape[0]
    if n == 0:
        return np.zeros(0)
    order = np.argsort(y, kind="stable")
    ys = y[order]
    ahead = np.concatenate((ys[1:], ys[:1] + length_m))
    out = np.empty(n)
    out[order] = ahead - ys
    return out


def ring_errors(x, y, vx, vy, x_f, left_x, g_x: float, length_m: float) -> TheoryErrors:
    """The ring's errors: ``level_gap_m`` is ``L/N``; the gap error the largest ``|arc gap - L/N|``; the speed
    error the largest ``|v_y - mean v_y|`` or ``|v_x|``; the lateral error as on a straight road; no levels
    (``max_same_level_spread_m`` NaN)."""
    x, y, vx, vy = (np.asarray(a, dtype=float) for a in (x, y, vx, vy))
    n = y.shape[0]
    if n == 0:
        return TheoryErrors(math.nan, 0.0, 0.0, 0.0, math.nan)
    spacing = length_m / n
    gap_err = np.abs(arc_gaps(y, length_m) - spacing)
    lat_err = np.abs(x - np.asarray(left_x) - g_x * np.asarray(x_f))
    speed_err = np.maximum(np.abs(vy - vy.mean()), np.abs(vx))
    return TheoryErrors(spacing, float(gap_err.max()), float(lat_err.max()), float(speed_err.max()), math.nan)


def wave_speed_mps(t_s: np.ndarray, y_slowest_m: np.ndarray, length_m: float) -> float:
    """Speed of the jam against the ground [m/s] (negative: backwards): the least-squares slope of the slowest
    car's position over time, unwrapped round the ring (a step of more than half the ring between two
    samples is taken the short way). NaN with fewer than two samples."""
    t = np.asarray(t_s, dtype=float)
    if t.shape[0] < 2:
        return math.nan
    y = np.unwrap(np.asarray(y_slowest_m, dtype=float), period=length_m)
    slope, _ = np.polyfit(t - t.mean(), y, 1)
    return float(slope)


def circulant_weights(src: np.ndarray, tgt: np.ndarray, w: np.ndarray, y: np.ndarray, n: int,
                      rtol: float = 1e-12) -> np.ndarray | None:
    """The in-weights ``w_r`` on the cars ``r = 1..m`` ahead when the car graph (``src -> tgt`` car indices, the
    ghosts already mapped to their cars) is a circulant in the ring's order (by ``y``): every car has exactly
    the in-edges from the ``m`` cars ahead of it, with the same weight on the r-th ahead for every car. None
    when it is not (a car sees fewer or more, or other weights), or with no edges."""
    src, tgt, w = (np.asarray(a) for a in (src, tgt, w))
    if n < 2 or src.shape[0] == 0 or src.shape[0] % n:
        return None
    m = src.shape[0] // n
    if m >= n:
        return None
    pos = np.empty(n, dtype=np.int64)
    pos[np.argsort(y, kind="stable")] = np.arange(n)
    r = (pos[src] - pos[tgt]) % n
    if np.any(r == 0) or np.any(np.bincount(tgt, minlength=n) != m):
        return None
    order = np.lexsort((r, tgt))
    r, w = r[order].reshape(n, m), w[order].reshape(n, m)
    if not np.all(r == np.arange(1, m + 1)):
        return None
    if not np.allclose(w, w[0], rtol=rtol, atol=0.0):
        return None
    return w[0].astype(float)


def idm_first_unstable_cars(f_s: float, f_dv: float, f_v: float, dt_s: float | None = None, substeps: int = 1,
                            n_max: int = 2000) -> int | None:
    """The smallest ring (car count ``2..n_max``) on which IDM with these partials is unstable, as
    :func:`sandbox.model.ring.idm_ring_critical_cars` (per tick with ``dt_s``, else continuous), None when none
    is. A mode and its conjugate have the same rate, so only ``j <= n/2`` are evaluated, in blocks of car
    counts (an unstable ring is found in the first blocks)."""
    from sandbox.model.ring import _continuous_rates, _tick_rates  # the ring theory's own per-mode rates

    if dt_s is None:
        common = f_v
    else:
        common = math.log(abs(1 + f_v * dt_s)) / dt_s if 1 + f_v * dt_s != 0 else -math.inf
    if not common < 0:
        return 2
    lo = 2
    while lo <= n_max:
        hi = min(n_max, max(2 * lo, 64))
        ns = np.arange(lo, hi + 1)
        per = ns // 2
        n_of = np.repeat(ns, per)
        j = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per) + 1
        mu = 1.0 - np.exp(-2j * np.pi * j / n_of)
        pp, qq = f_dv * mu - f_v, f_s * mu
        rates = _continuous_rates(pp, qq) if dt_s is None else _tick_rates(pp, qq, dt_s, substeps)
        bad = np.flatnonzero(~(rates < 0))
        if bad.size:
            return int(n_of[bad[0]])
        lo = hi + 1
    return None
