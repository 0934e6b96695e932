"""Two-dimensional time-to-collision (TTC) and deceleration-to-avoid (DRAC) between axis-aligned boxes.

SUMO's SSM device defines both for one car following another in a lane (docs/near-misses.md quotes it):
``TTC = gap / (v_follower - v_leader)`` when the follower is faster, and
``DRAC = (v_follower - v_leader)^2 / (2 gap)``. Without lanes a conflict may come from any side, so
here, for two boxes ``a`` and ``b`` that keep their current velocities:

1. Relative motion: ``d = p_b - p_a`` (centres), ``u = v_b - v_a``; the boxes overlap on axis ``k``
   while ``|d_k + u_k t| <= s_k``, ``s_k`` the sum of the two half-sizes on that axis (closed
   intervals: touching counts).
2. Per axis, the interval of times of overlap: ``[(e_k - s_k) / |u_k|, (e_k + s_k) / |u_k|]`` with
   ``e_k = -d_k sign(u_k)`` (the distance still to travel towards the other box); with ``u_k = 0``
   every time when ``|d_k| <= s_k``, else none.
3. ``TTC = max(lo_x, lo_y, 0)`` when that is ``<= min(hi_x, hi_y)`` (both intervals overlap at some
   ``t >= 0``), else infinite: the first instant at which the boxes touch. Already overlapping: 0.
   One car in line behind another gives back SUMO's ``gap / closing speed`` exactly.
4. ``DRAC = |u|^2 / (2 |u| TTC) = |u| / (2 TTC)``: the closing speed squared over twice the gap
   measured along the relative velocity (the distance ``|u| TTC`` the relative motion covers before
   the bodies touch), i.e. the constant deceleration of the relative motion that brings it to rest
   just at contact. Zero without a conflict; infinite for a pair touching now while closing (TTC = 0).

Exact (interval intersection per axis, no time stepping), vectorised over candidate pairs, numpy only.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["PairTTC", "box_ttc", "drac", "pair_ttc", "horizon_reach", "pair_sizes",
           "per_car_max", "per_car_min", "within_horizon"]


class PairTTC(NamedTuple):
    """TTC and DRAC of each candidate pair (same order as the pairs)."""

    ttc_s: np.ndarray
    """Time until the two boxes touch at their current velocities [s]; inf: never; 0: touching now."""
    drac_mps2: np.ndarray
    """Deceleration of the relative motion that avoids the contact [m/s^2] (module docstring, step 4)."""


def _axis(d: np.ndarray, u: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit times of the overlap on one axis (module docstring, step 2)."""
    au = np.abs(u)
    e = -d * np.sign(u)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lo = (e - s) / au  # u = 0: -s / 0 = -inf (s > 0)
        hi = (e + s) / au  # u = 0: +inf
    still = au == 0
    if still.any():
        apart = still & (np.abs(d) > s)
        lo[apart] = np.inf
        hi[apart] = -np.inf
    return lo, hi


def box_ttc(dx: np.ndarray, dy: np.ndarray, dvx: np.ndarray, dvy: np.ndarray, sx, sy) -> np.ndarray:
    """Time-to-collision [s] of boxes whose centres differ by ``(dx, dy)`` [m] and velocities by ``(dvx, dvy)``
    [m/s] (the second box's less the first's); ``sx``/``sy``: sums of the half-sizes across / along the road [m],
    one for all pairs or one per pair. Infinite when they never touch, 0 when they touch now."""
    dx, dy, dvx, dvy = (np.asarray(v, dtype=np.float64) for v in (dx, dy, dvx, dvy))
    sx = np.broadcast_to(np.asarray(sx, dtype=np.float64), dx.shape)
    sy = np.broadcast_to(np.asarray(sy, dtype=np.float64), dx.shape)
    lox, hix = _axis(dx, dvx, sx)
    loy, hiy = _axis(dy, dvy, sy)
    enter = np.maximum(np.maximum(lox, loy), 0.0)
    leave = np.minimum(hix, hiy)
    return np.where(enter <= leave, enter, np.inf)


def drac(ttc_s: np.ndarray, dvx: np.ndarray, dvy: np.ndarray) -> np.ndarray:
    """Deceleration to avoid [m/s^2]: ``|u| / (2 TTC)`` = ``|u|^2 / (2 gap along u)``; 0 with no conflict,
    inf at TTC 0 while closing (0 for bodies pressed together without relative motion)."""
    ttc_s = np.asarray(ttc_s, dtype=np.float64)
    out = np.zeros(ttc_s.shape)
    finite = np.flatnonzero(np.isfinite(ttc_s))  # usually few: the rest need no speed at all
    if finite.size:
        ux, uy, t = np.asarray(dvx)[finite], np.asarray(dvy)[finite], ttc_s[finite]
        speed = np.sqrt(ux * ux + uy * uy)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[finite] = np.where(speed > 0, speed / (2.0 * t), 0.0)
    return out


def pair_ttc(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, width_m, length_m,
             a: np.ndarray, b: np.ndarray) -> PairTTC:
    """TTC and DRAC of the pairs ``(a, b)`` of cars (indices) with centres ``x, y`` [m], velocities ``vx, vy``
    [m/s] and sizes ``width_m`` (across, x) / ``length_m`` (along, y) [m], one for all cars or one per car."""
    dvx = vx[b] - vx[a]
    dvy = vy[b] - vy[a]
    sx = pair_sizes(width_m, a, b)
    sy = pair_sizes(length_m, a, b)
    t = box_ttc(x[b] - x[a], y[b] - y[a], dvx, dvy, sx, sy)
    return PairTTC(t, drac(t, dvx, dvy))


def horizon_reach(d: np.ndarray, u: np.ndarray, s, horizon_s: float) -> np.ndarray:
    """Per pair, on one axis: False only where :func:`pair_ttc` gives a TTC above ``horizon_s`` or infinite, so
    that after the horizon cut its TTC is inf and its DRAC 0, as if the pair were not there. ``d``, ``u``:
    the pairs' centre offsets and relative velocities on the axis (``x[b] - x[a]``, ``vx[b] - vx[a]``, as
    :func:`pair_ttc` computes them; ``u`` is overwritten), ``s`` their sums of half-sizes on it (pair_ttc's
    ``sx`` / ``sy``). ``horizon_s``: a positive normal float (``horizon_s * (1 + 2**-30)`` finite).

    The test is ``D <= M`` with ``D = fl(|d| - s)``, ``K = fl(H (1 + 2^-30))``, ``M = fl(K |u|)``. Proof that
    ``D > M`` (or a NaN) means a TTC above ``H``: ``_axis``'s ``e = -d sign(u)`` is exactly ``|d|`` or ``-|d|``
    (a product by 1, -1 or a signed 0).

    * ``|u| = 0``: ``M = 0``, and ``D > 0`` means ``|d| > s`` (a rounded difference has the exact sign), where
      ``_axis`` gives the empty interval ``[inf, -inf]``: the boxes never overlap on this axis, TTC inf.
    * ``|u| > 0``: ``D > M`` implies ``D > K |u| (1 - 2^-53)`` in the reals: where ``K |u|`` is normal,
      ``M >= K |u| (1 - 2^-53)``; where it is subnormal, ``M >= K |u| - 2^-1075`` and the float ``D > M`` is
      at least ``M + 2^-1074`` (no two floats are closer), so ``D > K |u|``; where ``M`` overflows, ``D > M``
      is false. Hence ``D / |u| > K (1 - 2^-53) >= H (1 + 2^-30) (1 - 2^-53)^2 > H (1 + 2^-31)``, and the
      rounded quotient ``q = fl(D / |u|) >= fl(H (1 + 2^-31)) > H`` (rounding is monotonic and ``H 2^-31`` is
      thousands of ulps of ``H``).
      - Closing on this axis (``e = |d|``): ``_axis``'s ``e - s`` rounds to ``D``, its entry time is ``q > H``,
        so TTC = ``max(lo_x, lo_y, 0)`` is above ``H`` or inf.
      - Opening (``e = -|d|``): ``_axis``'s exit time is ``fl(fl(s - |d|) / |u|) = -q < 0`` (rounding to
        nearest is symmetric), so the exit ``min(hi_x, hi_y) < 0 <=`` the entry: TTC inf.
    * A NaN in a pair's figures fails ``D <= M``, as it should: :func:`box_ttc` gives the pair inf
      (``np.maximum`` carries the NaN into the entry time, and ``NaN <= leave`` is false).

    Six passes over the pairs (an axis of :func:`pair_ttc` is about fifteen, with the horizon cut)."""
    u = np.asarray(u, dtype=np.float64)  # (as box_ttc converts it)
    np.abs(u, out=u)
    u *= float(horizon_s) * (1.0 + 2.0 ** -30)
    gap = np.abs(np.asarray(d, dtype=np.float64))
    gap -= np.asarray(s, dtype=np.float64)
    return gap <= u


def pair_sizes(size, a: np.ndarray, b: np.ndarray):
    """:func:`pair_ttc`'s sum of half-sizes of the pairs ``(a, b)`` on one axis: one size for all cars as it is,
    per-car sizes as each pair's mean (the very values)."""
    return size if type(size) is float or np.ndim(size) == 0 else 0.5 * (size[a] + size[b])


def within_horizon(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, width_m, length_m,
                   a: np.ndarray, b: np.ndarray, horizon_s: float, dx: np.ndarray | None = None) -> np.ndarray:
    """The indices (ascending) into the pairs ``(a, b)`` of those whose :func:`pair_ttc` TTC may be at most
    ``horizon_s`` (:func:`horizon_reach` on x, then on y for the pairs x keeps; cars abreast are ruled out by
    x alone): every pair left out has a TTC above ``horizon_s`` or infinite. ``dx``: ``x[b] - x[a]`` when the
    caller has it."""
    if dx is None:
        dx = x.take(b) - x.take(a)
    keep = np.flatnonzero(horizon_reach(dx, vx.take(b) - vx.take(a), pair_sizes(width_m, a, b), horizon_s))
    if keep.size == 0:
        return keep
    every = keep.size == a.shape[0]
    if not every:
        a, b = a.take(keep), b.take(keep)
    on_y = np.flatnonzero(horizon_reach(y.take(b) - y.take(a), vy.take(b) - vy.take(a), pair_sizes(length_m, a, b),
                                        horizon_s))
    return on_y if every else keep.take(on_y)


def per_car_min(n: int, a: np.ndarray, b: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each car's smallest value over the pairs it is in (inf for a car in none)."""
    out = np.full(n, np.inf)
    keep = np.isfinite(values)  # most pairs have none: reduce only the rest
    if keep.any():
        v = values[keep]
        np.minimum.at(out, a[keep], v)
        np.minimum.at(out, b[keep], v)
    return out


def per_car_max(n: int, a: np.ndarray, b: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each car's largest value over the pairs it is in (0 for a car in none; values >= 0)."""
    out = np.zeros(n)
    keep = values > 0
    if keep.any():
        v = values[keep]
        np.maximum.at(out, a[keep], v)
        np.maximum.at(out, b[keep], v)
    return out
