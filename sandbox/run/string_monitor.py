"""String stability measured level by level, beside the predicted gain per level.

:class:`StringStabilityObserver` is active on runs of the paper's consensus laws (it reports nothing
when the formation never has more than one level). Every tick it measures, per level ``l``:

* the level gap ``gap_l(t) = ybar_{l-1}(t) - ybar_l(t)``, ``ybar_l`` the mean y of level ``l``'s cars
  (``ybar_0`` the leader's y), and its error against Theorem 3.1's ``g_y / W`` (the level's mean
  ``g_y`` in force; a level without cars is skipped and the next gap spans it);
* the level's speed error ``vbar_l(t) - v0(t)``;

and keeps the peak over time of both. Cost: two ``numpy.bincount`` over the cars (a third when
``g_y`` differs between cars, one more on the ticks whose levels changed: the level structure is
kept while sensing reuses its graphs; from its 8th tick the two level sums are bincount's very sums
by a CSR product, :class:`sandbox.model.binsums.BinSums`) and a few operations over the levels; no
Python per car (measured before that cache: 0.14 ms alone, 0.24-0.31 ms inside the default run, a
tick at 10,000 cars, about 2 % of that run's 17 ms tick; about 30 us a tick on the paper's 12 cars
then; with the CSR sums, inside the default switching run: 1,000 cars 16.5 -> 14.2 us, 10,000 cars
74.5 -> 44.3 us a tick).

Prediction (:mod:`sandbox.model.string_stability`): when every car of level ``l + 1`` follows level
``l`` with in-weight ``W``, the level-to-level transfer of positions is
``T(s) = W (b s + k) / (s^2 + W (b s + k))`` ((S1); ``T(z)`` of (S3) on the per-tick map the run
integrates), so the gap error of level ``l`` is ``(1 - T) T^(l-1)`` times the leader's position
disturbance: the ratio of the gap errors of consecutive levels is ``T``. ``peak = ||T||_inf`` bounds
the growth per level of the peak error of any disturbance (asymptotically in the level); a sinusoidal
leader speed at the peak frequency reaches it in the steady state, a pulse or a step does not (its
measured ratio stays below ``peak``, a bound, not a prediction). The prediction has no delays, no
saturation and no contacts: the summary says when the run had delays (``delays_ignored``).

Summary key ``string_stability``: ``predicted`` (``peak_gain_per_level`` continuous and sampled, their
frequencies, ``amplification_after_levels`` = peak ** levels) and ``measured``
(``peak_gap_error_m_per_level``, ``peak_speed_error_mps_per_level``, ``ratio_per_level`` = peak error
of level l over level l - 1, ``geometric_mean_ratio`` = (last / first) ** (1 / (levels - 1)),
``amplification`` = last / first). The recording gets ``metrics/string/first_level_gap_error_m`` and
``metrics/string/last_level_gap_error_m`` (the current errors of the first and the last level) on the
recorded frames only; the per-level peaks go into the summary, which the CLI stores in the recording
(``run/summary``) for ``laneless figures``.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model import kernels
from sandbox.model.binsums import BinSums
from sandbox.model.binsums import supported as binsums_supported
from sandbox.model.string_stability import sampled_peak_gain, string_gain
from sandbox.run.records import TickView
from sandbox.run.sink import NullSink, Sink
from sandbox.run.view_memo import ExternalAny
from sandbox.spec.scenario import Delays, LawSpec, TimeSpec

__all__ = ["StringStabilityObserver"]


_SUMS_TICKS = 8
"""Ticks of one kept level structure from which its level sums are a :class:`BinSums` (at 1,000 cars its sort
costs ~20 us, each tick's two sums ~3.6 us less than bincount's: paid back after ~6 ticks)."""


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class StringStabilityObserver:
    """Peak gap and speed errors per level against the predicted string gain (module docstring)."""

    def __init__(self, laws: LawSpec, time: TimeSpec, sink: Sink | None = None, *, delays: Delays,
                 external_any: ExternalAny | None = None):
        self.sink = sink or NullSink()
        self._external_any = external_any or ExternalAny()
        self.W = float(laws.W)
        self.b, self.k = float(laws.y.b), float(laws.y.k)
        self.dt_s, self.substeps = float(time.dt_s), int(time.substeps)
        self.every = max(int(time.record_every), 1)
        self.delays_s = {"reaction_delay_s": delays.reaction_s, "sensing_delay_s": delays.sensing_s}
        self.continuous = string_gain(self.b, self.k, self.W)
        try:
            self.sampled = sampled_peak_gain(self.b, self.k, self.W, self.dt_s, self.substeps)
        except ValueError:  # an unstable tick map (refused at load time for the cone rule)
            self.sampled = None
        self.peak_gap = np.zeros(0)
        self.peak_speed = np.zeros(0)
        self.seen = np.zeros(0, dtype=bool)
        """Levels that had cars on some tick."""
        self._levels_of = None
        """The levels array the cached level structure below was built from (the same object while
        sensing reuses its graphs, see ``SensingCache.reuse``)."""
        self._structure: tuple | None = None
        self._offset: tuple | None = None
        """(span, gbar, span * gbar / W) of the last tick with one g_y for everyone (the gaps' targets)."""
        self._sums: list | None = None
        """[structure, ticks seen, BinSums or None] of the kept level structure: its level sums by
        :class:`sandbox.model.binsums.BinSums` (bincount's very sums) from its :data:`_SUMS_TICKS`-th tick."""
        self._work: np.ndarray | None = None
        """:meth:`_compiled`'s scratch."""
        self._uniform_of: tuple | None = None
        """((dtype, shape, bytes) of g_y, whether every car has the same g_y) of :meth:`_uniform`'s last answer."""

    def _grow(self, n: int) -> None:
        if n > self.peak_gap.size:
            pad = n - self.peak_gap.size
            self.peak_gap = np.concatenate((self.peak_gap, np.zeros(pad)))
            self.peak_speed = np.concatenate((self.peak_speed, np.zeros(pad)))
            self.seen = np.concatenate((self.seen, np.zeros(pad, dtype=bool)))

    def _level_structure(self, view: TickView, n: int) -> tuple:
        """``(lv, size, idx, c, span, at, run)`` of this tick's levels, rebuilt only when they change
        (``run``: ``at`` as a slice when the levels with cars are consecutive, else None)."""
        src = view.sensed.levels
        external = self._external_any(view)
        if not external and src is self._levels_of and self._structure is not None:
            return self._structure
        lv = np.where(view.external, 0, src) if external else src  # lane-changers are inputs, not members
        size = n + 1
        cnt = np.bincount(lv, minlength=size)[:size]
        idx = np.flatnonzero(cnt[1:]) + 1  # the levels with cars
        span = np.diff(idx, prepend=0)  # levels each gap spans (1 unless a level is empty)
        at = idx - 1
        run = slice(int(at[0]), int(at[-1]) + 1) if idx.size and int(at[-1] - at[0]) + 1 == idx.size else None
        structure = (lv, size, idx, cnt[idx], span, at, run)
        self._levels_of, self._structure = (None, None) if external else (src, structure)
        if idx.size:
            self._grow(n)
            self.seen[idx - 1] = True
        return structure

    def _level_sums(self, lv: np.ndarray, size: int, idx: np.ndarray) -> BinSums | None:
        """``np.bincount(lv, weights=v, minlength=size)[idx]`` as a :class:`BinSums`, from the :data:`_SUMS_TICKS`-th
        tick of a kept level structure on (None: bincount)."""
        structure = self._structure
        if structure is None or structure[0] is not lv:  # (not kept: lane changers this tick)
            return None
        s = self._sums
        if s is None or s[0] is not structure:
            self._sums = [structure, 1, None]
            return None
        if s[1] < _SUMS_TICKS:
            s[1] += 1
            if s[1] == _SUMS_TICKS and binsums_supported():
                try:
                    s[2] = BinSums(lv, size, idx)
                except ValueError:  # (levels beyond the structure's: bincount, as it is)
                    pass
        return s[2]

    def _uniform(self, g: np.ndarray) -> bool:
        """``g.size and (g == g[0]).all()``, kept while g's bytes are the last answer's (the run refills it in place:
        the same bytes are the same values, so the same answer; a compare of bytes costs ~0.3 us, the test ~2 us)."""
        key = (g.dtype, g.shape, g.tobytes())
        c = self._uniform_of
        if c is None or c[0] != key:
            c = self._uniform_of = (key, bool(g.size and (g == g[0]).all()))
        return c[1]

    def _compiled(self, view: TickView, lv: np.ndarray, size: int, idx: np.ndarray, c: np.ndarray,
                  span: np.ndarray) -> bool:
        """:meth:`on_tick`'s errors and peaks by :func:`sandbox.model.kernels.string_levels` (the same operations in
        the same order, the level sums bincount's); False (nothing written) where the kernel declines (a non-finite
        value, inputs of another kind), and the numpy code runs the tick."""
        g = view.g_y
        if self._uniform(g):
            gbar = float(g[0])
            o = self._offset
            if o is None or o[0] is not span or o[1] != gbar:
                o = self._offset = (span, gbar, span * gbar / self.W)
            target = o[2]
        else:
            target = span * (np.bincount(lv, weights=g, minlength=size)[idx] / c) / self.W
        work = self._work
        if work is None or work.shape[0] < 2 * size:
            work = self._work = np.empty(2 * size)
        st = view.state
        errs = kernels.string_levels(lv, st.y, st.vy, size, idx, c, target, view.leader_y, view.leader_vy,
                                     self.peak_gap, self.peak_speed, work)
        if errs is None:
            return False
        if idx.size > 1 and (view.tick % self.every == 0 or view.last):
            self.sink.scalars(view.tick, view.t_s, {"string/first_level_gap_error_m": errs[0],
                                                    "string/last_level_gap_error_m": errs[1]})
        return True

    def on_tick(self, view: TickView) -> None:
        n = int(view.sensed.n_levels)
        if n < 1:
            return
        lv, size, idx, c, span, at, run = self._level_structure(view, n)
        if idx.size == 0:
            return
        st = view.state
        if kernels.string_levels is not None and self._compiled(view, lv, size, idx, c, span):
            return
        sums = self._level_sums(lv, size, idx)
        if sums is not None:
            ybar = sums(st.y) / c
            vbar = sums(st.vy) / c
        else:
            ybar = np.bincount(lv, weights=st.y, minlength=size)[idx] / c
            vbar = np.bincount(lv, weights=st.vy, minlength=size)[idx] / c
        g = view.g_y
        if self._uniform(g):  # one g_y for everyone (the usual case): no per-level mean needed
            gbar = float(g[0])
        else:
            gbar = np.bincount(lv, weights=g, minlength=size)[idx] / c
        ahead_y = np.empty_like(ybar)
        ahead_y[0] = view.leader_y
        ahead_y[1:] = ybar[:-1]
        if isinstance(gbar, float):  # (the targets' term, kept while the levels and g_y are)
            o = self._offset
            if o is None or o[0] is not span or o[1] != gbar:
                o = self._offset = (span, gbar, span * gbar / self.W)
            target = o[2]
        else:
            target = span * gbar / self.W
        err = np.abs(ahead_y - ybar - target)
        verr = np.abs(vbar - view.leader_vy)
        if run is not None:  # consecutive levels: the peaks in place, through a view (the same values)
            peak = self.peak_gap[run]
            np.maximum(peak, err, out=peak)
            peak = self.peak_speed[run]
            np.maximum(peak, verr, out=peak)
        else:
            self.peak_gap[at] = np.maximum(self.peak_gap[at], err)
            self.peak_speed[at] = np.maximum(self.peak_speed[at], verr)
        if idx.size > 1 and (view.tick % self.every == 0 or view.last):
            self.sink.scalars(view.tick, view.t_s, {"string/first_level_gap_error_m": float(err[0]),
                                                    "string/last_level_gap_error_m": float(err[-1])})

    def summary(self) -> dict:
        levels = np.flatnonzero(self.seen) + 1
        if levels.size < 2:
            return {}
        L = int(levels[-1])
        gap = self.peak_gap[levels - 1]
        speed = self.peak_speed[levels - 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = gap[1:] / gap[:-1]
        first, last = float(gap[0]), float(gap[-1])
        amp = last / first if first > 0 else math.nan
        hops = int(levels[-1] - levels[0])
        geo = amp ** (1.0 / hops) if first > 0 and last > 0 else math.nan
        cont, samp = self.continuous, self.sampled
        predicted = {
            "axis": "y",
            "gains": {"b": self.b, "k": self.k, "W": self.W, "dt_s": self.dt_s, "substeps": self.substeps},
            "peak_gain_per_level": {"continuous": cont.peak, "sampled": samp.peak if samp else None},
            "peak_rad_s": {"continuous": cont.peak_rad_s, "sampled": samp.peak_rad_s if samp else None},
            "amplification_after_levels": {"levels": L, "continuous": cont.peak ** L,
                                           "sampled": samp.peak ** L if samp else None},
            "bound": "||T||_inf bounds the growth per level of any disturbance's peak error; a sinusoidal "
                     "leader speed at the peak frequency reaches it, a pulse or a step stays below it",
        }
        if any(self.delays_s.values()):
            predicted["delays_ignored"] = dict(self.delays_s)
        measured = {
            "levels": levels.tolist(),
            "peak_gap_error_m_per_level": gap.tolist(),
            "peak_speed_error_mps_per_level": speed.tolist(),
            "ratio_per_level": [_finite(r) for r in ratio],
            "geometric_mean_ratio": _finite(geo),
            "amplification": _finite(amp),
        }
        return {"string_stability": {"predicted": predicted, "measured": measured}}
