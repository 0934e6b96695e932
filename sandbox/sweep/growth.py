"""Does a run's error decay or grow? A measured verdict and growth rate, for the delay sweeps.

The run summary gives the errors at the final tick only, and one value of an oscillating error
says little about its trend. :class:`GrowthObserver` (an observer of the run, read-only) keeps, every
tick, the formation's largest speed error ``e(t) = max_i max(|v_y,i - v_0|, |v_x,i|)`` [m/s]: the
speed error needs no equilibrium positions (every car's equilibrium speed is the leader's along
the road and 0 across it, with or without a reaction delay), and it weights the oscillating modes
that a delay destabilises (``|s| e``) over the slow real mode (about ``-k/b``). At the end,
:func:`measure_growth` splits the run into ``windows`` equal windows and takes the largest error
of each (the envelope; a window should span a few periods of the slowest oscillation):

* ``rate_per_s``: the least-squares slope of ``log`` envelope over the windows of the run's
  second half (the initial transient gone) [1/s]; windows whose envelope is below ``floor_mps``
  (rounding noise) are left out, and with fewer than two above it the slope is taken over every
  window above it after the first (a run that decayed to the floor is ``decays``);
* ``final_over_initial``: the last window's envelope over the first's;
* ``verdict``: ``grows`` when ``rate_per_s > 0`` or ``final_over_initial > 1``, else ``decays``.
  A run that faults (speeds beyond the guard's bound) is unstable whatever its envelope says: the
  reader of the table (:mod:`sandbox.sweep.onset`) counts status ``fault`` as grows.

Its summary section is ``growth`` (figures ``growth.rate_per_s``, ``growth.final_over_initial``,
``growth.verdict``, ...). A sweep variant carries the observer when the sweep measures a
``growth.`` figure (:mod:`sandbox.sweep.variant`); ``laneless run`` does not.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["FLOOR_MPS", "GROWTH_PREFIX", "WINDOWS", "Growth", "GrowthObserver", "measure_growth", "wants_growth"]

#: Windows the run is split into for the envelope.
WINDOWS = 16
#: Envelopes below this are rounding noise, not a trend [m/s] (speeds of order 1-10 m/s carry ~1e-15).
FLOOR_MPS = 1e-9
#: Figures of the ``growth`` section are measured by names with this prefix.
GROWTH_PREFIX = "growth."


def wants_growth(measure) -> bool:
    """True when a sweep measures a figure of the ``growth`` section."""
    return any(str(m).startswith(GROWTH_PREFIX) for m in measure)


class Growth(NamedTuple):
    """The measured trend of one run's speed-error envelope."""

    verdict: str
    """``grows`` or ``decays`` (module docstring)."""
    rate_per_s: float
    """Slope of log envelope over the second half [1/s] (NaN when fewer than two windows are above the floor)."""
    final_over_initial: float
    """Envelope of the last window over that of the first [-]."""
    initial_mps: float
    """Envelope of the first window [m/s]."""
    final_mps: float
    """Envelope of the last window [m/s]."""
    fit_windows: int
    """Windows the slope was fitted over."""
    window_s: float
    """Length of one window [s]."""

    def as_dict(self) -> dict:
        return self._asdict()


def measure_growth(t_s: np.ndarray, err: np.ndarray, windows: int = WINDOWS, floor_mps: float = FLOOR_MPS) -> Growth:
    """The verdict and rate of an error history ``err`` sampled at times ``t_s`` (module docstring)."""
    t = np.asarray(t_s, dtype=float)
    e = np.abs(np.asarray(err, dtype=float))
    if t.size < 2 * windows:
        windows = max(t.size // 2, 1)
    if t.size == 0:
        return Growth("decays", math.nan, math.nan, math.nan, math.nan, 0, 0.0)
    parts = np.array_split(np.arange(t.size), windows)
    env = np.array([e[p].max() for p in parts])
    mid = np.array([(t[p[0]] + t[p[-1]]) / 2 for p in parts])
    above = env > floor_mps
    half = np.arange(windows) >= windows // 2
    use = above & half
    if use.sum() < 2:
        use = above & (np.arange(windows) >= 1)
    rate = math.nan
    if use.sum() >= 2:
        rate = float(np.polyfit(mid[use], np.log(env[use]), 1)[0])
    ratio = float(env[-1] / env[0]) if env[0] > 0 else (math.inf if env[-1] > 0 else math.nan)
    grows = (math.isfinite(rate) and rate > 0 and env[-1] > floor_mps) or (math.isfinite(ratio) and ratio > 1) \
        or ratio == math.inf
    width = float((t[-1] - t[0]) / windows) if t.size > 1 else 0.0
    return Growth("grows" if grows else "decays", rate, ratio, float(env[0]), float(env[-1]), int(use.sum()), width)


class GrowthObserver:
    """Keeps the largest speed error of every tick (read-only) and measures its trend at the end."""

    def __init__(self, windows: int = WINDOWS, floor_mps: float = FLOOR_MPS):
        self.windows = windows
        self.floor_mps = floor_mps
        self._t: list[float] = []
        self._e: list[float] = []

    def on_tick(self, view) -> None:
        st = view.state
        if st.vy.size == 0:
            return
        ey = float(np.abs(st.vy - view.leader_vy).max())
        ex = float(np.abs(st.vx).max())
        self._t.append(float(view.t_s))
        self._e.append(max(ey, ex))

    def summary(self) -> dict:
        g = measure_growth(np.array(self._t), np.array(self._e), self.windows, self.floor_mps)
        return {"growth": g.as_dict()}
