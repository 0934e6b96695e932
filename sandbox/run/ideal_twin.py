"""The ideal twin as an observer: the paper's linear system integrated beside the run, and its gap.

With delays the twin applies the run's delays (:mod:`sandbox.model.ideal`).

:class:`IdealTwinObserver` steps :class:`sandbox.model.ideal.IdealTwin` on the
run's graphs and targets every tick, and records it under ``world/ideal`` with
the largest car-to-twin distance ``metrics/ideal/gap_m``. It never changes the
simulation.
"""

from __future__ import annotations

import numpy as np

from sandbox.model.ideal import IdealTwin
from sandbox.model.state import XY
from sandbox.run.records import TickView
from sandbox.run.sink import NullSink, Sink
from sandbox.run.view_memo import ExternalAny
from sandbox.spec.scenario import CarSpec, Delays, LawSpec, TimeSpec

__all__ = ["IdealTwinObserver"]

#: Colour of the twin's boxes (RGBA).
TWIN_RGBA = (40, 160, 40, 110)


class IdealTwinObserver:
    """Integrates the paper's linear system on the run's graphs and targets (:class:`sandbox.model.ideal.IdealTwin`)."""

    def __init__(self, laws: LawSpec, time: TimeSpec, car: CarSpec, sink: Sink | None = None,
                 exact_limit: int = 100, *, delays: Delays, external_any: ExternalAny | None = None):
        self.laws = laws
        self._external_any = external_any or ExternalAny()
        # The run's delays in whole ticks (scn.delays): the twin applies them too.
        self.delay_ticks = (delays.reaction_ticks, delays.sensing_ticks)
        self.dt_s, self.substeps = time.dt_s, time.substeps
        self.every = time.record_every
        self.last_tick = time.ticks
        self.half = np.array([car.width_m / 2, car.length_m / 2])
        self.sink = sink or NullSink()
        self.exact_limit = exact_limit
        self.twin: IdealTwin | None = None
        self.max_gap = 0.0
        self.max_gap_t = 0.0
        self.final_gap = 0.0
        self._labels = None

    def on_tick(self, view: TickView) -> None:
        st = view.state
        if self.twin is None:
            lw = self.laws
            self.twin = IdealTwin(st.x, st.y, st.vx, st.vy, ky=lw.y.k, by=lw.y.b, kx=lw.x.k, bx=lw.x.b,
                                  dt_s=self.dt_s, substeps=self.substeps, exact_limit=self.exact_limit,
                                  reaction_ticks=self.delay_ticks[0], sensing_ticks=self.delay_ticks[1])
            self._labels = np.array(view.ids, dtype=np.int64)  # (the boxes' labels: the car ids, as texts)
        if self._external_any(view):
            # A car driven as an external input (lane change) is an input of the linear system too.
            e = np.flatnonzero(view.external)
            n = self.twin.y.n
            for ax, q, p in ((self.twin.y, st.y, st.vy), (self.twin.x, st.x, st.vx)):
                ax.z[e], ax.z[n + e] = q[e], p[e]
        tw = self.twin
        recorded = view.tick % self.every == 0 or view.tick >= self.last_tick
        if recorded:  # (the twin before this tick's step: its x and y columns, the one size of every box)
            self.sink.boxes(view.tick, view.t_s, "world/ideal/cars", XY(tw.x.q, tw.y.q), self.half, self._labels,
                            TWIN_RGBA)
        if view.tick < self.last_tick:  # the gap before the step, then the step
            g = tw.gap_then_step(st.x, st.y, view.sensed.y, view.sensed.x, view.node_y, view.node_vy, view.node_x,
                                 view.node_vx, view.g_y, view.g_x, view.C)
        else:
            g = tw.max_gap_m(st.x, st.y)
        self.final_gap = g
        if g > self.max_gap:
            self.max_gap, self.max_gap_t = g, view.t_s
        if recorded:
            self.sink.scalars(view.tick, view.t_s, {"ideal/gap_m": g})

    def summary(self) -> dict:
        return {"ideal_gap_m": self.max_gap,
                "ideal": {"max_gap_m": self.max_gap, "max_gap_t_s": self.max_gap_t, "final_gap_m": self.final_gap,
                          "method": self.twin.method if self.twin else None}}
