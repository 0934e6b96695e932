"""Spacing errors against what Theorems 3.1 and 4.1 predict. Pure numpy."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["TheoryErrors", "theory_errors"]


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
    gap = float(np.mean(g_y)) / W
    if x.size == 0:
        return TheoryErrors(gap, 0.0, 0.0, 0.0, 0.0)
    n_lv = int(levels.max())
    count = np.bincount(levels, minlength=n_lv + 1)[1:]
    mean_y = np.bincount(levels, weights=y, minlength=n_lv + 1)[1:] / np.maximum(count, 1)
    fronts = np.concatenate(([leader_y], mean_y[:-1]))
    present = count > 0
    gap_err = np.abs(fronts - mean_y - gap)[present]
    lat_err = np.abs(x - np.asarray(left_x) - g_x * np.asarray(x_f))
    speed_err = np.maximum(np.abs(vy - v0), np.abs(vx))
    ymax = np.full(n_lv + 1, -np.inf)
    ymin = np.full(n_lv + 1, np.inf)
    np.maximum.at(ymax, levels, y)
    np.minimum.at(ymin, levels, y)
    spread = (ymax - ymin)[1:][present]
    return TheoryErrors(
        gap,
        float(gap_err.max()) if gap_err.size else 0.0,
        float(lat_err.max()),
        float(speed_err.max()),
        float(spread.max()) if spread.size else 0.0,
    )
