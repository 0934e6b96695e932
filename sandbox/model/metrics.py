"""Spacing errors against what Theorems 3.1 and 4.1 predict. Pure math: numpy, and one compiled loop that gives
its very bits (:data:`sandbox.model.kernels.frame_errors`, or the numpy code where it declines)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sandbox.model import kernels

__all__ = ["TheoryErrors", "delayed_spacing_targets", "spacing_speed_errors", "theory_errors"]


class TheoryErrors(NamedTuple):
    level_gap_m: float
    """The predicted gap between consecutive levels, g_y / W [m]."""
    max_level_gap_error_m: float
    """Largest |gap - g_y/W| over consecutive levels and leader-to-level-1 [m].
    A level's position is the mean y of its cars."""
    max_lateral_error_m: float
    """Largest |x_i - x_boundary - g_x x_f,i| [m]."""
    max_speed_error_mps: float
    """Largest |v_y,i - v0| and |v_x,i| [m/s]."""
    max_same_level_spread_m: float
    """Largest y difference between two cars of one level [m]."""

    def as_dict(self) -> dict:
        return {k: float(v) for k, v in self._asdict().items()}


def theory_errors(x, y, vx, vy, levels, leader_y: float, v0: float, x_f, left_x,
                  g_y, g_x: float, W: float) -> TheoryErrors:
    """Errors of the current state against the paper's predicted equilibrium.

    ``levels`` are hops from the leader (1-based); ``left_x`` the left wall at
    each car's y (the boundary car's x). ``g_y`` may be per car; the level gap
    uses its mean.
    """
    x, y, vx, vy = (np.asarray(a, dtype=float) for a in (x, y, vx, vy))
    levels = np.asarray(levels, dtype=np.int64)
    gap = float(np.mean(g_y)) / W if np.size(g_y) else float(np.asarray(g_y, dtype=float).sum()) / W
    if x.size == 0:
        return TheoryErrors(gap, 0.0, 0.0, 0.0, 0.0)
    if kernels.frame_errors is not None:  # (a recorded tick's errors in one pass, ~25 numpy calls fewer)
        got = kernels.frame_errors(levels, y, vx, vy, float(leader_y), float(v0), gap, x, np.asarray(left_x),
                                   np.asarray(x_f), np.asarray(g_x))
        if got is not None:
            return TheoryErrors(gap, *got)
    n_lv = int(levels.max())
    count = np.bincount(levels, minlength=n_lv + 1)[1:]
    mean_y = np.bincount(levels, weights=y, minlength=n_lv + 1)[1:] / np.maximum(count, 1)
    fronts = np.concatenate(([leader_y], mean_y[:-1]))
    present = count > 0
    gap_err = np.abs(fronts - mean_y - gap)[present]
    lat_err = np.abs(x - np.asarray(left_x) - g_x * np.asarray(x_f))
    speed_err = np.maximum(np.abs(vy - v0), np.abs(vx))
    if int(count.max()) <= 1:
        # At most one car a level (single file): each present level's max and min are its car's y, so the
        # spreads are y - y (0, or NaN for a non-finite y, whatever the order): no ufunc.at passes.
        spread = y - y
    elif not (y == 0).any():
        spread = _level_spreads(y, levels, n_lv)[1:][present]
    else:  # (a y of exactly 0: which zero a max or min of 0.0 and -0.0 is depends on the order taken)
        spread = _level_spreads_at(y, levels, n_lv)[1:][present]
    return TheoryErrors(
        gap,
        float(gap_err.max()) if gap_err.size else 0.0,
        float(lat_err.max()),
        float(speed_err.max()),
        float(spread.max()) if spread.size else 0.0,
    )


def spacing_speed_errors(y, vx, vy, levels, leader_y: float, v0: float, g_y, W: float) -> tuple[float, float, float]:
    """``(level_gap_m, max_level_gap_error_m, max_speed_error_mps)`` of :func:`theory_errors` (the same
    expressions, in the same order), without its lateral errors and same-level spreads (the ``law.*``
    figures of a consensus run need only these three)."""
    y, vx, vy = (np.asarray(a, dtype=float) for a in (y, vx, vy))
    levels = np.asarray(levels, dtype=np.int64)
    gap = float(np.mean(g_y)) / W if np.size(g_y) else float(np.asarray(g_y, dtype=float).sum()) / W
    if y.size == 0:
        return gap, 0.0, 0.0
    if kernels.frame_errors is not None:
        got = kernels.frame_errors(levels, y, vx, vy, float(leader_y), float(v0), gap, None, None, None, None)
        if got is not None:
            return gap, got[0], got[2]
    n_lv = int(levels.max())
    count = np.bincount(levels, minlength=n_lv + 1)[1:]
    mean_y = np.bincount(levels, weights=y, minlength=n_lv + 1)[1:] / np.maximum(count, 1)
    fronts = np.concatenate(([leader_y], mean_y[:-1]))
    gap_err = np.abs(fronts - mean_y - gap)[count > 0]
    speed_err = np.maximum(np.abs(vy - v0), np.abs(vx))
    return gap, float(gap_err.max()) if gap_err.size else 0.0, float(speed_err.max())


def _level_spreads_at(y: np.ndarray, levels: np.ndarray, n_lv: int) -> np.ndarray:
    """Per level 0..n_lv, the largest minus the smallest y of its cars (-inf for a level with no car)."""
    ymax = np.full(n_lv + 1, -np.inf)
    ymin = np.full(n_lv + 1, np.inf)
    np.maximum.at(ymax, levels, y)
    np.minimum.at(ymin, levels, y)
    return ymax - ymin


def _level_spreads(y: np.ndarray, levels: np.ndarray, n_lv: int) -> np.ndarray:
    """:func:`_level_spreads_at` by ``ufunc.reduceat`` over the cars in level order (the rows themselves when
    they are in level order, as a formation's are; else a stable sort) instead of ``ufunc.at`` (~20-40 ns a
    car): a max or a min of the same values, NaN included (the caller keeps ``ufunc.at`` when a y is 0, so no
    0.0 ties with -0.0)."""
    if bool((levels[1:] >= levels[:-1]).all()):
        ys, lv = y, levels
    else:
        key = levels.astype(np.uint16) if n_lv < 1 << 16 else levels  # (levels >= 0: bincount took them)
        order = key.argsort(kind="stable")
        ys, lv = y.take(order), levels.take(order)
    starts = (lv[1:] != lv[:-1]).nonzero()[0]
    starts += 1
    starts = np.concatenate((np.zeros(1, dtype=starts.dtype), starts))
    out = np.full(n_lv + 1, -np.inf)
    out[lv.take(starts)] = np.maximum.reduceat(ys, starts) - np.minimum.reduceat(ys, starts)
    return out


def delayed_spacing_targets(g_y, graph, n_cars: int, n_moving_nodes: int, v0: float, tau_s: float) -> np.ndarray:
    """The g_y whose Theorem 3.1 equilibrium a neighbour-only delay ``tau_s`` holds: ``g_y + W'_i v0 tau``.

    A car tracking its sources' positions from ``tau`` ago while all move at ``v0`` sees each
    ``v0 tau`` behind where it is: eq. (2) with ``y_j(t - tau) = y_j(t) - v0 tau`` is eq. (2) with
    ``g_y`` replaced by ``g_y + W'_i v0 tau``, ``W'_i`` the car's in-weight on moving sources (the
    nodes below ``n_moving_nodes``: all but the obstacles), so every level gap becomes
    ``g_y/W + v0 tau``. A reaction delay (own state included) shifts every term alike and moves
    nothing. ``tau_s = 0`` returns ``g_y`` itself.
    """
    if not tau_s:
        return g_y
    moving = graph.src < n_moving_nodes
    w_moving = np.bincount(graph.tgt[moving], weights=graph.w[moving], minlength=n_cars)[:n_cars]
    return np.broadcast_to(np.asarray(g_y, dtype=float), (n_cars,)) + w_moving * (v0 * tau_s)
