"""A ring's own figures (docs/rings.md): spacing against L/N, and the stop-and-go wave of Sugiyama's experiment.

Pure numpy. On a ring there is no leader and there are no levels, so the straight road's theory errors
(level gaps against ``g_y/W`` behind the leader, speed against ``v0``) are replaced by
:func:`ring_errors`: each car's arc gap to the car ahead against the ring's equilibrium spacing ``L/N``,
and each car's speed against the fleet's mean (the common speed, the Laplacian's zero mode).

The wave (:func:`wave_speed_mps`): at every sample, where along the ring the slowest car is; unwrapped
round the loop and fitted with a straight line in time (least squares), its slope is the jam's speed
against the ground: negative when the wave runs backwards, as on every real road (Sugiyama et al. 2008:
about -20 km/h).
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.metrics import TheoryErrors

__all__ = ["arc_gaps", "ring_errors", "wave_speed_mps"]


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
