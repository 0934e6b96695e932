"""Observers of an open road (issue 22): the detectors, and the notice of what is not computed.

:class:`DetectorObserver` feeds :class:`sandbox.model.detectors.Detectors` (loops and sections) once per
tick with the cars on the road, pairing each car with its own previous sample by id, so entries and exits
are handled; each closed interval's figures are streamed as time series under the detector's own entity
(``metrics/detectors/<name>/...``) and the summary's ``detectors.<name>`` gives the whole run and every
interval. :class:`OpenTheoryMonitor` is the live theory of an open road: Theorem 3.1 judged per
component of the Y graph rooted at its head cars, incrementally (an entry or an exit is a graph switch;
only the components whose graph changed are analysed, :mod:`sandbox.model.analysis.components`).
:class:`OpenRoadNotice` stands in for the observers that cannot follow a changing fleet yet (the ideal
twin, the string-stability and noise monitors, the law monitor; the theory monitor too with a law
other than the paper's): the summary and ``laneless run`` say they are off and why, never a silently
wrong figure.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.analysis import settling_time_s
from sandbox.model.analysis.components import ComponentAnalysis, predicted_positions
from sandbox.model.detectors import Detectors, LoopSpec, SectionSpec
from sandbox.run.open_road import NOT_COMPUTED
from sandbox.run.sink import NullSink, Sink, as_sink
from sandbox.run.theory import _Failure
from sandbox.spec.scenario import LawSpec, Scenario, TimeSpec

__all__ = ["ENTRY_CHECK", "DetectorObserver", "OpenRoadNotice", "OpenTheoryMonitor"]

#: The observers an open road switches off, as the summary names them.
OFF = ("theory monitor", "ideal twin", "string-stability monitor", "noise monitor", "law monitor")
#: The assumption an entering car fails when, on its first tick on the road, no virtual leader reaches it.
ENTRY_CHECK = "y.entry_path_to_head"
#: Components listed in full in the summary (the rest are counted).
COMPONENTS_KEPT = 20


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class DetectorObserver:
    """The run's loops and sections (``detectors:``)."""

    CLASS = "car"

    def __init__(self, scn: Scenario, recorder=None):
        self.specs = {d.name: d for d in scn.detectors}
        loops = [LoopSpec(d.name, d.y_m, d.interval_s) for d in scn.detectors if d.kind == "loop"]
        sections = [SectionSpec(d.name, d.from_y_m, d.to_y_m, d.interval_s) for d in scn.detectors
                    if d.kind == "section"]
        self._loops, self._sections = loops, sections
        self.det = Detectors(loops, sections, [self.CLASS], [scn.car.length_m])
        """One class (``car:``'s body) until the first tick says the open road's classes."""
        self._classes = False
        self.sink = as_sink(recorder)
        self._streamed = dict.fromkeys(self.specs, 0)
        """Intervals of each detector already streamed."""

    def on_tick(self, view) -> None:
        n = view.ids.shape[0]
        st = view.state
        cls = getattr(view, "vehicle_class", None)
        if cls is not None and not self._classes:  # the open road's classes: counted per class from the start
            if self.det._prev is None:
                self.det = Detectors(self._loops, self._sections, view.class_names, view.class_lengths_m)
            self._classes = True
        k = np.asarray(cls, dtype=np.int64) if cls is not None else np.zeros(n, dtype=np.int64)
        self.det.update(view.t_s, view.ids, st.y, st.vy, k, np.ones(n, dtype=bool))
        first = self.det.first_s
        for name, d in self.specs.items():
            closed = int((view.t_s - first) // d.interval_s + 1e-9) if view.t_s > first else 0
            if closed > self._streamed[name]:
                self._stream(view.tick, view.t_s, name, d, closed)

    def _stream(self, tick: int, t_s: float, name: str, d, closed: int) -> None:
        figs = (self.det.loop_intervals(name) if d.kind == "loop" else self.det.section_intervals(name))
        for f in figs[self._streamed[name]: closed]:
            values = {f"detectors/{name}/flow_veh_per_h": f.flow_veh_per_h}
            if math.isfinite(f.mean_speed_mps):
                values[f"detectors/{name}/mean_speed_mps"] = f.mean_speed_mps
            if d.kind == "section":
                values[f"detectors/{name}/density_veh_per_km"] = f.density_veh_per_km
            self.sink.scalars(tick, t_s, values)
        self._streamed[name] = closed

    def _figures(self, f, kind: str) -> dict:
        out = {"start_s": f.start_s, "end_s": f.end_s, "flow_veh_per_h": _num(f.flow_veh_per_h),
               "mean_speed_mps": _num(f.mean_speed_mps)}
        if kind == "loop":
            out.update(count=int(f.count), occupancy=_num(f.occupancy))
        else:
            out["density_veh_per_km"] = _num(f.density_veh_per_km)
        if len(self.det.names) > 1:  # several vehicle classes: each one's figures, in the same units
            keys = (("count", "flow_veh_per_h", "mean_speed_mps", "occupancy") if kind == "loop"
                    else ("flow_veh_per_h", "density_veh_per_km", "mean_speed_mps"))
            out["per_class"] = {name: {k: (int(v) if k == "count" else _num(float(v))) for k, v in zip(keys, vals)}
                                for name, vals in f.per_class.items()}
        return out

    def summary(self) -> dict:
        out = {}
        if not math.isfinite(self.det.last_s) or not self.det.last_s > self.det.first_s:
            return {"detectors": {name: {"kind": d.kind, "intervals": []} for name, d in self.specs.items()}}
        for name, d in self.specs.items():
            if d.kind == "loop":
                total, intervals = self.det.loop_total(name), self.det.loop_intervals(name)
                where = {"y_m": d.y_m}
            else:
                total, intervals = self.det.section_total(name), self.det.section_intervals(name)
                where = {"from_y_m": d.from_y_m, "to_y_m": d.to_y_m}
            out[name] = {"kind": d.kind, **where, "interval_s": d.interval_s, **self._figures(total, d.kind),
                         "intervals": [self._figures(f, d.kind) for f in intervals]}
        return {"detectors": out}


class OpenRoadNotice:
    """The observers an open road switches off, and why (summary ``not_computed``, and ``analysis`` when
    the theory monitor is off too: ``theory=False``, a law other than the paper's)."""

    def __init__(self, theory: bool = False):
        self.theory = theory

    def on_tick(self, view) -> None:
        pass

    def summary(self) -> dict:
        off = OFF[1:] if self.theory else OFF
        out = {"not_computed": [{"observer": name, "why": NOT_COMPUTED} for name in off]}
        if not self.theory:
            out["analysis"] = {"applies": False, "detail": f"{NOT_COMPUTED}: the live theory monitor, the ideal "
                               "twin, the string-stability, noise and law monitors are off"}
        return out


class OpenTheoryMonitor:
    """Theorem 3.1 per component of an open road, live (see the module docstring and docs/open-roads.md).

    At tick 0, at every Y switch of the sensing and at every fleet change (an entry or an exit: the
    cars' ids differ from the last tick's), the components of the Y graph are found and each one not
    seen unchanged at the last analysis is judged (:class:`ComponentAnalysis`); ``summary()`` gives
    the counts (``fleet_switches``, ``sensing_switches``, analyses against reused components), the
    worst margin, the assumptions failed (the components' and :data:`ENTRY_CHECK`), and the predicted
    equilibrium of the fleet at the last tick against the measured positions.
    """

    def __init__(self, laws: LawSpec, time: TimeSpec, sink: Sink | None = None):
        self.sink = sink or NullSink()
        self.W = laws.W
        self.g_over_W = laws.y.g_m / laws.W
        self.comp = ComponentAnalysis(k=laws.y.k, b=laws.y.b, W=laws.W, dt_s=time.dt_s, substeps=time.substeps)
        self.fleet_switches = self.sensing_switches = 0
        self._ids: np.ndarray | None = None
        self._max_id = -1
        self._entered_s: dict[int, float] = {}
        """Each car's first time on the road (the initial fleet's: the first tick's)."""
        self._entered = 0
        self._entry_failed: list[int] = []
        self._failing: dict[str, str] = {}
        self._failures: dict[str, _Failure] = {}
        self._tick = 0
        self._worst = -math.inf
        self._best = math.inf
        self._now = None
        self._last_view = None
        self._largest = 0
        self._most = 0

    def on_tick(self, view) -> None:
        self._tick = view.tick
        ids = view.ids
        first = self._ids is None
        # The fleet changed when the cars' ids differ from the last tick's (an entry or an exit).
        fleet = not first and not (ids.shape == self._ids.shape and np.array_equal(ids, self._ids))
        if first or fleet or view.y_changed:
            self.fleet_switches += fleet
            self.sensing_switches += bool(view.y_changed and not fleet and not first)
            self._analyse(view, first=first)
            if first or fleet:
                self._ids = np.array(ids, copy=True)
        self._last_view = view

    def _analyse(self, view, first: bool) -> None:
        lay, ids = view.layout, view.ids
        comps = self.comp.update(view.sensed.y, lay, ids, view.sensed.levels, view.g_y)
        self._now = comps
        if comps.margin.size:
            m = comps.margin[np.isfinite(comps.margin)]
            if m.size:
                self._worst, self._best = max(self._worst, float(m.max())), min(self._best, float(m.min()))
        self._largest = max(self._largest, int(np.bincount(comps.labels).max(initial=0)) if comps.labels.size else 0)
        self._most = max(self._most, int(comps.keys.shape[0]))
        now: dict[str, tuple[str, tuple]] = {}
        if comps.mask.any():
            for v in comps.failing_verdicts():
                for name in v.failing:
                    c = v.checks[name]
                    detail, cars = now.get(name, (c.detail, ()))
                    now[name] = (detail, cars + c.cars)
        # Entering cars: ids above every id seen so far (ids are never reused and grow with each entry).
        newer = ids[ids > self._max_id]
        entering = newer if not first else ids[:0]
        self._entered_s.update(dict.fromkeys(newer.tolist(), view.t_s))
        if ids.size:
            self._max_id = max(self._max_id, int(ids.max()))
        if entering.size:
            self._entered += int(entering.size)
            lost = set(now.get("y.path_to_head", ("", ()))[1])
            bad = [int(c) for c in entering.tolist() if c in lost]
            if bad:
                self._entry_failed.extend(bad)
                now[ENTRY_CHECK] = (f"cars {', '.join(map(str, bad[:8]))} entered with no path to a head (no "
                                    "virtual leader reaches them in the Y graph of their first tick)", tuple(bad))
        self._track(view, now)
        values = {"stability/y_components": float(comps.keys.shape[0])}
        if comps.margin.size and np.isfinite(comps.margin).any():
            values["stability/y_margin"] = float(np.nanmax(comps.margin))
        self.sink.scalars(view.tick, view.t_s, values)

    def _track(self, view, now: dict) -> None:
        for name, (detail, cars) in now.items():
            log = self._failures.get(name)
            if name not in self._failing:
                self.sink.event(view.tick, view.t_s, f"theory: {name} starts failing: {detail}", "WARN")
                log = self._failures.setdefault(name, _Failure(view.t_s, detail))
                log.start(view.tick, view.t_s, detail, cars)
            else:
                log.update(cars)
        for name in self._failing:
            if name not in now:
                self.sink.event(view.tick, view.t_s, f"theory: {name} holds again", "INFO")
                self._failures[name].stop(view.tick, view.t_s)
        self._failing = {k: v[0] for k, v in now.items()}

    def _equilibrium(self) -> dict:
        """The predicted equilibrium of the last tick's fleet against the measured positions."""
        view = self._last_view
        out: dict = {"predicted_level_spacing_m": self.g_over_W,
                     "rule": "each level g_y/W behind the one above, from the component's own head(s); "
                             "predicted for the fleet of the last tick with its heads where they are"}
        if view is None or view.layout.n_cars == 0:
            return out
        y_star = predicted_positions(view.sensed.y, view.layout, view.node_y, view.g_y)
        err = np.abs(np.asarray(view.state.y) - y_star)
        out.update(t_s=view.t_s, cars=int(err.size), max_error_m=float(err.max()),
                   median_error_m=float(np.median(err)))
        # The cars on the road for longer than the slowest mode's settling time (to 2 %) should be there.
        settle = settling_time_s(self._worst) if math.isfinite(self._worst) else math.inf
        age = view.t_s - np.array([self._entered_s.get(int(i), view.t_s) for i in view.ids.tolist()])
        old = age > settle
        out["settled"] = {"settling_time_s": _num(settle), "cars": int(old.sum()),
                          "max_error_m": float(err[old].max()) if old.any() else None}
        return out

    def summary(self) -> dict:
        comps = self._now
        if comps is None:
            return {"analysis": {"applies": True, "detail": "no tick observed"}}
        ca = self.comp
        at_end = comps.verdicts
        sizes = np.bincount(comps.labels) if comps.labels.size else np.zeros(0, dtype=np.int64)
        listed = [at_end[int(lab)].as_dict() for lab in np.argsort(-sizes, kind="stable")[:COMPONENTS_KEPT]]
        stable_now = bool(np.all(comps.margin[np.isfinite(comps.margin)] < 0)) if comps.margin.size else True
        failed = {name: f.as_dict(self._tick) for name, f in self._failures.items()}
        return {"analysis": {
            "applies": True,
            "scope": "per component: each weakly connected component of the Y graph, rooted at its head cars' "
                     "virtual leaders, is the paper's system (Theorem 3.1 per component)",
            "fleet_switches": self.fleet_switches,
            "sensing_switches": self.sensing_switches,
            "components": {"analyses": ca.analyses, "reused": ca.reused, "cache_hits": ca.cache_hits,
                           "updates": ca.updates, "at_end": int(comps.keys.shape[0]),
                           "heads_at_end": int(comps.head.sum()),
                           "largest_cars": self._largest, "most": self._most, "largest_at_end": listed},
            "stable_throughout": bool(self._worst < 0) and "y.stability" not in failed
            and "y.discrete_stability" not in failed,
            "stable_at_end": stable_now,
            "y_margin": {"worst": _num(self._worst), "best": _num(self._best)},
            "entry": {"cars_entered": self._entered, "without_path_to_head": len(self._entry_failed),
                      "first_cars": self._entry_failed[:20],
                      "rule": "an entering car fails when, on its first tick on the road, no head's virtual leader "
                              "reaches it in the Y graph"},
            "assumptions_failed": failed,
            "equilibrium": self._equilibrium(),
        }}
