"""Live theory: observers that analyse every graph a run visits and run the ideal twin beside it.

Pure numpy (no rerun, no pymunk): both observers write through a small sink
(:class:`Sink`) that the run's recorder implements; :class:`NullSink` drops
everything. They follow the ``Observer`` protocol of :mod:`sandbox.run.tick`
(``on_tick(view)``, ``summary()``) and never change the simulation.

:class:`TheoryMonitor`, at tick 0, at every graph switch (``view.y_changed`` /
``view.x_changed``) and at every impulse (a change of ``view.g_y``,
``view.g_x`` or, without a switch, ``view.C``):

* analyses the new graphs (:func:`sandbox.model.analysis.analyse_pair`) and streams
  ``metrics/stability/{y,x}_margin`` and ``.../{y,x}_in_weight_spread``;
* logs an event when an assumption starts or stops failing;
* at an impulse, checks Theorem 6.1's condition ``||y~(t+)|| <= ||y~(t)||``
  and the corrected ``V_P(z(t+)) <= V_P(z(t))`` (P: the certificate of the
  graph in force);
* every recorded frame, draws the predicted equilibrium as ghost boxes
  (``world/ghosts``, via the sink's ``ghosts``) and tracks the error against it, for the measured
  settling time;
* in ``summary()``: margins, assumptions, predicted vs measured equilibrium
  and settling time, and the common Lyapunov certificate over every graph seen.

:class:`IdealTwinObserver` integrates :class:`sandbox.model.ideal.IdealTwin` on the
same graphs and targets and records it under ``world/ideal`` with the gap
``metrics/ideal/gap_m``.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from sandbox.model.analysis import (
    SETTLING_FRACTION,
    Certificate,
    PairAnalysis,
    analyse_pair,
    common_lyapunov,
    equilibrium,
    impulse_check,
    paper_form_check,
    reduced_laplacian,
)
from sandbox.model.graphs import Graph
from sandbox.model.ideal import IdealTwin

__all__ = ["IdealTwinObserver", "NullSink", "Sink", "TheoryMonitor", "monitors"]

#: Most distinct graphs per axis kept for the switching certificate.
MAX_GRAPHS = 64
#: Above this many cars, switches are analysed at most once per recorded frame.
THROTTLE_CARS = 1000
#: Cars up to which each switch's analysis also runs the dense eigenvalue cross-check.
CROSS_CHECK_CARS = 64


class Sink(Protocol):
    """Where observers write (the run's recorder implements it)."""

    def scalars(self, tick: int, t_s: float, values: dict[str, float]) -> None: ...
    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None: ...
    def boxes(self, tick: int, t_s: float, path: str, centers: np.ndarray, half_sizes: np.ndarray,
              labels=None, color=None) -> None: ...
    def ghosts(self, tick: int, t_s: float, x_m, y_m, levels=None) -> None: ...


class NullSink:
    def scalars(self, tick, t_s, values) -> None:
        pass

    def event(self, tick, t_s, text, level="INFO") -> None:
        pass

    def boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None) -> None:
        pass

    def ghosts(self, tick, t_s, x_m, y_m, levels=None) -> None:
        pass


def as_sink(recorder) -> Sink:
    """The recorder if it can take scalars, events and boxes, else a sink that drops everything."""
    if recorder is not None and all(hasattr(recorder, m) for m in ("scalars", "event", "boxes", "ghosts")):
        return recorder
    return NullSink()


def _graph_key(g: Graph) -> tuple:
    return (g.src.tobytes(), g.tgt.tobytes(), np.round(g.w, 12).tobytes())


def _peak(errs: list) -> float | None:
    e = np.asarray(errs, dtype=float)
    return float(np.nanmax(e)) if e.size and np.isfinite(e).any() else None


def _settle_time(ts: list, errs: list) -> float | None:
    """First time after which the error stays within 2 % of its peak (None: never settles in the run).

    A peak under 1 um counts as settled from the start."""
    e = np.asarray(errs, dtype=float)
    ok = np.isfinite(e)  # NaN: no equilibrium then (e.g. an obstacle in the Y graph)
    if not ok.any():
        return None
    ts = np.asarray(ts, dtype=float)[ok]
    e = e[ok]
    peak = float(e.max())
    if peak <= 1e-6:  # at equilibrium all along (rounding noise only)
        return float(ts[0])
    above = np.flatnonzero(e > SETTLING_FRACTION * peak)
    if above.size == 0:
        return float(ts[0])
    last = int(above[-1])
    return None if last == e.size - 1 else float(ts[last + 1])


class TheoryMonitor:
    """Analyses every graph switch and impulse of a run (see the module docstring)."""

    def __init__(self, scn, sink: Sink | None = None):
        self.scn = scn
        self.sink = sink or NullSink()
        lw = scn.laws
        self.ky, self.by, self.kx, self.bx, self.W = lw.y.k, lw.y.b, lw.x.k, lw.x.b, lw.W
        self.every = scn.time.record_every
        self.last_tick = scn.time.ticks
        self.half = np.array([scn.car.width_m / 2, scn.car.length_m / 2])
        self.pair: PairAnalysis | None = None
        self.initial: PairAnalysis | None = None
        self._g = None  # (g_y, g_x, C) copies in force
        self._graphs = {"y": {}, "x": {}}
        self._failing: dict[str, str] = {}
        self._fail_log: dict[str, dict] = {}
        self._margins = {"y": [], "x": []}
        self._hist = {"t": [], "y": [], "x": []}
        self._certs: dict[tuple, Certificate] = {}
        self._impulses: list[dict] = []
        self._n_impulses = 0
        self._pending = False
        self._xw: bytes | None = None
        self._ext_prev = False
        self._imp_count: dict[str, dict] = {}
        self._impulse_t: list[float] = []
        self._analyses = 0
        self._final = None
        self._ids = None
        self._layout = None
        self._gy: Graph | None = None
        self._n = 0

    # -- analysis at switches and impulses ---------------------------------------------------

    def _analyse(self, view) -> PairAnalysis:
        n = view.layout.n_cars
        self._analyses += 1
        return analyse_pair(view.sensed.y, view.sensed.x, view.layout, view.ids, ky=self.ky, by=self.by,
                            kx=self.kx, bx=self.bx, W=self.W, g_y=view.g_y, g_x=view.g_x, C=view.C,
                            node_x=view.node_x, v0=view.leader_vy, x_f=view.node_xf[:n],
                            levels=view.sensed.levels, cross_check=n <= CROSS_CHECK_CARS)

    def _re_equilibrate(self, view, pair: PairAnalysis) -> PairAnalysis:
        n = view.layout.n_cars
        eq = equilibrium(view.sensed.y, view.sensed.x, view.layout, g_y=view.g_y, g_x=view.g_x, W=self.W,
                         C=view.C, node_x=view.node_x, v0=view.leader_vy, levels=pair.eq.levels,
                         x_f=view.node_xf[:n])
        return PairAnalysis(pair.y, pair.x, eq)

    def _errors(self, pair: PairAnalysis, view) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Position errors against the equilibrium of ``pair``: Y ``(y0 - y) - d``, X ``x - x*``."""
        st, eq = view.state, pair.eq
        ey = None if eq.y_offset_m is None else (view.leader_y - st.y) - eq.y_offset_m
        ex = None if eq.x_m is None else st.x - eq.x_m
        return ey, ex

    def _cert(self, axis: str, g: Graph) -> Certificate | None:
        key = (axis, _graph_key(g))
        if key not in self._certs:
            if len(self._certs) > 4 * MAX_GRAPHS:
                return None
            k, b = (self.ky, self.by) if axis == "y" else (self.kx, self.bx)
            self._certs[key] = common_lyapunov([g], self._n, k=k, b=b)
        return self._certs[key]

    def _remember(self, view) -> None:
        for axis, g in (("y", view.sensed.y), ("x", view.sensed.x)):
            seen = self._graphs[axis]
            if len(seen) < MAX_GRAPHS:
                seen.setdefault(_graph_key(g), g)

    def _stream(self, view, pair: PairAnalysis) -> None:
        self._margins["y"].append((view.t_s, pair.y.margin))
        self._margins["x"].append((view.t_s, pair.x.margin))
        self.sink.scalars(view.tick, view.t_s, {
            "stability/y_margin": pair.y.margin, "stability/x_margin": pair.x.margin,
            "stability/y_in_weight_spread": pair.y.in_weight_spread,
            "stability/x_in_weight_spread": pair.x.in_weight_spread})
        now = {k: v.detail for k, v in pair.failing().items()}
        for name, detail in now.items():
            if name not in self._failing:
                self.sink.event(view.tick, view.t_s, f"theory: {name} starts failing: {detail}", "WARN")
                log = self._fail_log.setdefault(name, {"first_t_s": view.t_s, "episodes": 0, "detail": detail})
                log["episodes"] += 1
                log["detail"] = detail
        for name in self._failing:
            if name not in now:
                self.sink.event(view.tick, view.t_s, f"theory: {name} holds again", "INFO")
        self._failing = now
        for axis, a in (("y", pair.y), ("x", pair.x)):
            if not a.stable:
                self.sink.event(view.tick, view.t_s, f"theory: {axis.upper()} graph not stable "
                                f"(margin {a.margin:.4g}; {a.ren_atkins.detail})", "WARN")

    def on_tick(self, view) -> None:
        n = view.layout.n_cars
        if self._ids is None:
            self._ids, self._layout, self._n = view.ids, view.layout, n
        # Byte images of the targets: comparing them costs ~0.1 us (an array compare ~1 us).
        g_now = (view.g_y.tobytes(), view.g_x.tobytes(), view.C.tobytes())
        xw = view.sensed.x.w.tobytes()
        ext_now = bool(view.external.any())
        ext = ext_now or self._ext_prev
        if self._ext_prev and not ext_now:
            self._pending = True  # the lane changer rejoined with its new x_f: analyse afresh
        self._ext_prev = ext_now
        impulse = False
        if self._g is not None:
            gy0, gx0, C0 = self._g
            # C also moves when the X weights are re-split on unchanged edges
            # (inverse_distance): only a change of x_f (C on unchanged weights) is an impulse.
            # While a car is an external input (a lane change), its x_f follows it and
            # C moves every tick: that is the input moving, not a jump of the targets.
            impulse = (gy0 != g_now[0] or gx0 != g_now[1]
                       or (not view.x_changed and not ext and xw == self._xw and C0 != g_now[2]))
        self._pending |= self.pair is None or view.y_changed or view.x_changed
        # Large formations switch often: analyse them at most once per recorded frame.
        frame = view.tick % self.every == 0 or view.tick >= self.last_tick
        switched = self._pending and (n <= THROTTLE_CARS or frame or self.pair is None)
        if switched:
            self._pending = False
        if switched or impulse:
            before = self.pair
            # Stability depends on the graphs only: an impulse alone re-solves the equilibrium.
            pair = self._analyse(view) if switched else self._re_equilibrate(view, before)
            if impulse and before is not None:
                self._impulse(view, before, pair)
            self.pair = pair
            self._gy = view.sensed.y
            if self.initial is None:
                self.initial = pair
            self._remember(view)
            self._stream(view, pair)
            self._g = g_now
        if self._g is not None and (view.x_changed or ext or xw != self._xw):
            self._g = (self._g[0], self._g[1], g_now[2])
        self._xw = xw
        if frame and ext_now and not (switched or impulse) and self.pair is not None:
            # The external car moves the equilibrium of the others: keep the ghosts current.
            self.pair = self._re_equilibrate(view, self.pair)
        if frame:
            self._frame(view)

    def _impulse(self, view, before: PairAnalysis, after: PairAnalysis) -> None:
        self._n_impulses += 1
        if len(self._impulse_t) < 10_000:
            self._impulse_t.append(view.t_s)
        st = view.state
        rec = {"t_s": view.t_s}
        for axis, p in (("y", st.vy - view.leader_vy), ("x", st.vx)):
            e0 = self._errors(before, view)[0 if axis == "y" else 1]
            e1 = self._errors(after, view)[0 if axis == "y" else 1]
            if e0 is None or e1 is None or np.array_equal(e0, e1):
                continue
            g = view.sensed.y if axis == "y" else view.sensed.x
            # Errors as y - y*, the sign convention of the analysis.
            chk = impulse_check(-e0 if axis == "y" else e0, -e1 if axis == "y" else e1, p, self._cert(axis, g))
            rec[axis] = chk.as_dict()
            lyap = chk.lyapunov_holds
            if chk.paper_holds and lyap is False:
                self.sink.event(view.tick, view.t_s,
                                f"theory: impulse on {axis.upper()}: ||e|| {chk.norm_before:.4g} -> {chk.norm_after:.4g} "
                                f"(Theorem 6.1's condition holds) but V_P {chk.V_before:.4g} -> {chk.V_after:.4g} "
                                "rises (the corrected condition fails)", "WARN")
            elif not chk.paper_holds:
                self.sink.event(view.tick, view.t_s,
                                f"theory: impulse on {axis.upper()}: ||e|| {chk.norm_before:.4g} -> "
                                f"{chk.norm_after:.4g} (Theorem 6.1's condition fails); V_P "
                                + ("n/a" if lyap is None else f"{chk.V_before:.4g} -> {chk.V_after:.4g}"), "INFO")
        for axis in ("y", "x"):
            if axis in rec:
                c = self._imp_count.setdefault(axis, {"jumps": 0, "paper_condition_held": 0,
                                                      "lyapunov_condition_held": 0, "lyapunov_condition_failed": 0,
                                                      "paper_held_but_lyapunov_failed": 0,
                                                      "norm_first": rec[axis]["norm_before"]})
                r = rec[axis]
                c["jumps"] += 1
                c["paper_condition_held"] += bool(r["paper_holds"])
                c["lyapunov_condition_held"] += r["lyapunov_holds"] is True
                c["lyapunov_condition_failed"] += r["lyapunov_holds"] is False
                c["paper_held_but_lyapunov_failed"] += bool(r["paper_holds"]) and r["lyapunov_holds"] is False
                c["norm_last"] = r["norm_after"]
        if len(self._impulses) < 20:
            self._impulses.append(rec)

    def _frame(self, view) -> None:
        pair = self.pair
        ey, ex = self._errors(pair, view)
        self._hist["t"].append(view.t_s)
        self._hist["y"].append(float(np.abs(ey).max()) if ey is not None and ey.size else math.nan)
        self._hist["x"].append(float(np.abs(ex).max()) if ex is not None and ex.size else math.nan)
        eq = pair.eq
        if eq.y_offset_m is not None and eq.x_m is not None:
            self.sink.ghosts(view.tick, view.t_s, eq.x_m, view.leader_y - eq.y_offset_m, view.sensed.levels)
        self._final = (view.t_s, np.array(view.state.x), np.array(view.state.y), view.leader_y,
                       np.array(view.sensed.levels))

    # -- summary -----------------------------------------------------------------------------

    def _measured(self) -> dict:
        if self._final is None or self.pair is None:
            return {}
        t, x, y, y0, levels = self._final
        n_lv = int(levels.max()) if levels.size else 0
        cnt = np.bincount(levels, minlength=n_lv + 1)
        mean = np.bincount(levels, weights=y0 - y, minlength=n_lv + 1) / np.maximum(cnt, 1)
        gaps, prev = [], 0.0
        for lv in range(1, n_lv + 1):
            if cnt[lv]:
                gaps.append(float(mean[lv] - prev))
                prev = mean[lv]
        eq = self.pair.eq
        out = {"t_s": t, "level_gaps_m": gaps,
               "x_m": {str(int(i)): float(v) for i, v in zip(self._ids, x)}}
        if eq.level_gaps_m and len(eq.level_gaps_m) == len(gaps):
            out["max_level_gap_error_m"] = float(np.max(np.abs(np.array(gaps) - np.array(eq.level_gaps_m))))
        if eq.x_m is not None:
            out["max_x_error_m"] = float(np.max(np.abs(x - eq.x_m))) if x.size else 0.0
        return out

    def summary(self) -> dict:
        if self.pair is None:
            return {"analysis": {"detail": "no tick observed"}}
        pair, init = self.pair, self.initial
        margins = {}
        for axis in ("y", "x"):
            ms = [m for _, m in self._margins[axis]]
            margins[axis] = {"initial": ms[0], "final": ms[-1], "worst": max(ms), "best": min(ms),
                             "analyses": len(ms)}
        settle = {}
        for axis in ("y", "x"):
            a_init = getattr(init, axis)
            a_fin = getattr(pair, axis)
            settle[axis] = {"predicted_s": a_init.settling_time_s, "predicted_final_graph_s": a_fin.settling_time_s,
                            "measured_s": _settle_time(self._hist["t"], self._hist[axis]),
                            "peak_error_m": _peak(self._hist[axis])}
            if self._impulse_t:
                # After the last impulse: the time to settle within 2 % of that segment's peak.
                t_last = self._impulse_t[-1]
                ts = np.asarray(self._hist["t"])
                seg = ts >= t_last
                m = _settle_time(ts[seg].tolist(), np.asarray(self._hist[axis])[seg].tolist())
                settle[axis]["last_impulse_t_s"] = t_last
                settle[axis]["measured_after_last_impulse_s"] = None if m is None else m - t_last
        lyap = {}
        n = self._n
        for axis in ("y", "x"):
            graphs = list(self._graphs[axis].values())
            k, b = (self.ky, self.by) if axis == "y" else (self.kx, self.bx)
            lyap[axis] = common_lyapunov(graphs, n, k=k, b=b).as_dict()
            lyap[axis]["graphs_capped"] = len(graphs) >= MAX_GRAPHS
        if n <= 400:
            lyap["paper_form"] = paper_form_check(reduced_laplacian(self._gy, n).toarray(), self.ky,
                                                  self.by).as_dict()
        imp = {"count": self._n_impulses, **self._imp_count, "first": self._impulses}
        return {"analysis": {
            "analyses": self._analyses,
            "graphs_seen": {a: len(self._graphs[a]) for a in ("y", "x")},
            "stable_throughout": all(m["worst"] < 0 for m in margins.values()),
            "margins": margins,
            "initial": init.as_dict(self._ids),
            "final": pair.as_dict(self._ids),
            "assumptions_failed": self._fail_log,
            "equilibrium": {"predicted": pair.eq.as_dict(self._ids), "measured": self._measured()},
            "settling_time_s": settle,
            "lyapunov": lyap,
            "impulses": imp,
        }}


class IdealTwinObserver:
    """Integrates the paper's linear system on the run's graphs and targets (:class:`sandbox.model.ideal.IdealTwin`)."""

    def __init__(self, scn, sink: Sink | None = None, exact_limit: int = 100):
        self.scn = scn
        self.sink = sink or NullSink()
        self.every = scn.time.record_every
        self.last_tick = scn.time.ticks
        self.half = np.array([scn.car.width_m / 2, scn.car.length_m / 2])
        self.exact_limit = exact_limit
        self.twin: IdealTwin | None = None
        self.max_gap = 0.0
        self.max_gap_t = 0.0
        self.final_gap = 0.0
        self._labels = None

    def on_tick(self, view) -> None:
        st = view.state
        if self.twin is None:
            lw = self.scn.laws
            self.twin = IdealTwin(st.x, st.y, st.vx, st.vy, ky=lw.y.k, by=lw.y.b, kx=lw.x.k, bx=lw.x.b,
                                  dt_s=self.scn.time.dt_s, substeps=self.scn.time.substeps,
                                  exact_limit=self.exact_limit)
            self._labels = [str(int(i)) for i in view.ids]
        if view.external.any():
            # A car driven as an external input (lane change) is an input of the linear system too.
            e = np.flatnonzero(view.external)
            n = self.twin.y.n
            for ax, q, p in ((self.twin.y, st.y, st.vy), (self.twin.x, st.x, st.vx)):
                ax.z[e], ax.z[n + e] = q[e], p[e]
        g = self.twin.max_gap_m(st.x, st.y)
        self.final_gap = g
        if g > self.max_gap:
            self.max_gap, self.max_gap_t = g, view.t_s
        if view.tick % self.every == 0 or view.tick >= self.last_tick:
            tw = self.twin
            centers = np.column_stack((tw.x.q, tw.y.q))
            self.sink.boxes(view.tick, view.t_s, "world/ideal/cars", centers,
                            np.broadcast_to(self.half, centers.shape), self._labels, (40, 160, 40, 110))
            self.sink.scalars(view.tick, view.t_s, {"ideal/gap_m": g})
        if view.tick < self.last_tick:
            self.twin.step(view.sensed.y, view.sensed.x, view.node_y, view.node_vy, view.node_x, view.node_vx,
                           view.g_y, view.g_x, view.C)

    def summary(self) -> dict:
        return {"ideal_gap_m": self.max_gap,
                "ideal": {"max_gap_m": self.max_gap, "max_gap_t_s": self.max_gap_t, "final_gap_m": self.final_gap,
                          "method": self.twin.method if self.twin else None}}


def monitors(scn, recorder=None) -> list:
    """The theory observers every run gets: the monitor and the ideal twin, writing to ``recorder``."""
    sink = as_sink(recorder)
    return [TheoryMonitor(scn, sink), IdealTwinObserver(scn, sink)]
