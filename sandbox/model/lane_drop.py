"""A lane drop on a laneless open road: where a narrowing leaves a lateral slot no room, and when a car in it
may move over (issue 22, the ``bottleneck`` scenario; docs/open-roads.md). Pure numpy.

On an open road a car keeps the lateral slot it entered in: its formation value x_f, so eq. (4) holds it at
``x = left_x(y) + g_x x_f`` (the left wall is the boundary). Where the walls narrow (``road.left`` /
``road.right``) a slot may stop fitting: its car would touch a wall. A laneless road has no lane markings,
so the narrowing itself says where a slot ends:

* **Slot ends.** Slot j (x_f = j) fits at y when its car's body keeps ``margin_m`` from both wall lines:
  ``left_x(y) + margin + w/2 <= left_x(y) + g_x j <= right_x(y) - margin - w/2``. :class:`SlotEnds`
  tabulates, on a grid along the road, the first y at or after each grid point where each slot does not fit
  (``inf``: the slot fits to the exit).
* **Stop line.** A car whose slot ends ahead stops with its front ``margin_m`` before the end:
  ``y_stop = y_end - L/2 - margin_m``, as at the end of a dropped lane.
* **Merge.** Within ``zone_m`` of its slot's end a car moves to the next slot inward (x_f - 1) as soon as
  that slot is free beside it: no car overlapping the target slot across the road within ``gap_m`` centre to
  centre along it (:func:`merge_clear`). Until then it brakes for its stop line.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sandbox.model.road import RoadGeometry

__all__ = ["SlotEnds", "merge_clear", "slot_ends"]


class SlotEnds(NamedTuple):
    """The first y at or after each grid point where each slot stops fitting."""

    y_grid: np.ndarray
    """Grid along the road [m], ascending, uniform step."""
    ends: np.ndarray
    """``ends[j, k]``: the first grid y >= ``y_grid[k]`` where slot j does not fit (``inf``: none) [m];
    row 0 (x_f = 0, on the left wall) never fits."""
    step_m: float

    @property
    def n_slots(self) -> int:
        return self.ends.shape[0] - 1

    @property
    def any_end(self) -> bool:
        """Whether some slot 1..n_slots ends somewhere on the road (otherwise nothing to do)."""
        return bool(np.isfinite(self.ends[1:, 0]).any())

    def end_ahead(self, slot: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """The end of each car's slot at or ahead of its y (``inf`` past the grid or for a slot that fits) [m]."""
        slot = np.asarray(slot, dtype=np.int64)
        k = np.clip(np.ceil((np.asarray(y_m, dtype=float) - self.y_grid[0]) / self.step_m).astype(np.int64), 0,
                    self.y_grid.shape[0] - 1)
        out = np.full(slot.shape, np.inf)
        ok = (slot >= 1) & (slot <= self.n_slots)
        out[ok] = self.ends[slot[ok], k[ok]]
        beyond = np.asarray(y_m) > self.y_grid[-1]
        out[beyond & ok] = np.inf
        return out

    def fits(self, slot: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Whether each slot fits at each y (its end ahead is farther than y)."""
        return self.end_ahead(slot, y_m) > np.asarray(y_m, dtype=float) + self.step_m


def slot_ends(road: RoadGeometry, g_x_m: float, car_width_m: float, length_m: float, n_slots: int,
              margin_m: float = 0.5, step_m: float = 0.5) -> SlotEnds:
    """Tabulate where slots 1..``n_slots`` (x_f = j, centre ``left_x + g_x j``) stop fitting on ``[0, length_m]``."""
    if step_m <= 0 or length_m <= 0:
        raise ValueError("step_m and length_m must be > 0")
    y = np.arange(0.0, length_m + step_m, step_m)
    left, right = road.left_x(y), road.right_x(y)
    half = car_width_m / 2 + margin_m
    ends = np.full((n_slots + 1, y.shape[0]), np.inf)
    ends[0] = y
    for j in range(1, n_slots + 1):
        cx = left + g_x_m * j
        bad = (cx - half < left) | (cx + half > right)
        # first bad index at or after k: a reverse running minimum of the bad positions
        pos = np.where(bad, y, np.inf)
        ends[j] = np.minimum.accumulate(pos[::-1])[::-1]
    return SlotEnds(y, ends, float(step_m))


def merge_clear(x_m: np.ndarray, y_m: np.ndarray, width_m: np.ndarray, i: int, x_target_m: float,
                gap_m: float, x_goal_m: np.ndarray | None = None) -> bool:
    """Whether car ``i``'s target slot ``x_target_m`` is free beside it: no other car whose body overlaps a car
    at ``x_target_m`` across the road (``|x_j - x_target| < (w_i + w_j)/2``), where it is or where it is going
    (``x_goal_m``: its slot's centre, for cars still moving over), lies within ``gap_m`` along the road
    (``|y_j - y_i| < gap_m``, centres)."""
    reach = (width_m[i] + width_m) / 2
    across = np.abs(x_m - x_target_m) < reach
    if x_goal_m is not None:
        across |= np.abs(x_goal_m - x_target_m) < reach
    hit = across & (np.abs(y_m - y_m[i]) < gap_m)
    hit[i] = False
    return not bool(hit.any())
