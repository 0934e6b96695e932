"""The ring's live theory (docs/rings.md): the sensed ring graph judged as ``laneless analyze`` judges the ring.

A ring has no leader and no levels, so the straight road's theory monitor cannot run on it; this monitor
stands in for it. At tick 0 and at every switch of the Y graph it judges the law in force:

* **the consensus law**: the sensed Y graph, its ghost nodes (the copies of a car one length ahead or
  behind that carry sensing across the seam) mapped back to their cars
  (:func:`sandbox.model.ring.car_sources`), the consensus mode ``mu_0 = 0`` excluded, the other modes
  judged continuously (``s^2 + b mu s + k mu = 0``) and on the per-tick map the sandbox integrates.
  A graph that is a circulant in the ring's order (every car follows the same cars ahead with the same
  weights: the single file, or every car seeing two ahead) gets the closed form
  ``mu_j = sum_r w_r (1 - exp(-2 pi i j r / N))`` (:func:`sandbox.model.ring.ring_consensus_modes`), any
  other the dense leaderless spectrum (:func:`sandbox.model.ring.ring_graph_stability`); and the
  consensus mode's drive on the graph at equal spacing (``speed_reference``: eq. (2) summed over the ring;
  zero only when the spring terms add up to ``g_y`` per car, as in the single file with ``g_y/W = L/N``);
* **IDM**: the ring's linearisation (R2) at its mean spacing ``L / N`` (constant: the fleet does not
  change on a ring) on the ring's wave numbers (:func:`sandbox.model.ring.idm_ring_modes`). IDM follows the
  nearest car ahead, so the sensed graph changes nothing while every car sees somebody ahead; a graph in
  which some car sees nobody is reported (that car drives on IDM's free-road term: not the linearisation);
* any other law: no linear theory (said so).

A switch is a change of the cars' graph (the sensed graph with its ghosts mapped to their cars): a car
crossing the seam changes which node (the car or its ghost) its follower sees, not whom it follows.
Verdicts are cached by the car graph (its edges and weights), so a graph that comes back costs a lookup.
Before the first tick's verdict the ring's *analysis at equal spacing* is computed as ``laneless analyze``
computes it (the graph ``sandbox.model.ring.ring_report`` assumes, and the critical car counts): the summary
gives both, ``ring.predicted.analyze`` and ``ring.predicted.live``.

Recorded: ``metrics/ring/predicted_rate_per_s`` and ``metrics/ring/predicted_tick_rate_per_s`` (the slowest
relative mode's rate, continuous and per tick) and ``metrics/ring/predicted_stable`` (1 stable per tick,
0 not) at tick 0 and at every switch; an event at tick 0 and whenever the verdict changes.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.ring import car_sources, idm_ring_modes, ring_consensus_modes, ring_graph_stability, ring_report
from sandbox.model.ring_wave import circulant_weights, idm_first_unstable_cars
from sandbox.run.sink import NullSink, Sink
from sandbox.spec.scenario import Scenario

__all__ = ["RingTheoryMonitor"]

#: Verdicts kept (graphs); the cache is emptied when it is full.
CACHE_SIZE = 512
#: Least stable modes kept per verdict in the summary.
MODES_KEPT = 2


def _num(v) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def _state(v: dict) -> tuple:
    """What a change of verdict is: the two stabilities and whether the fleet keeps its common speed."""
    ref = v.get("speed_reference")
    return v.get("stable"), v.get("tick_stable"), None if ref is None else ref["holds"]


def _word(stable) -> str:
    return "n/a" if stable is None else ("stable" if stable else "UNSTABLE")


class RingTheoryMonitor:
    """The ring's law judged live on the sensed graph (see the module docstring)."""

    def __init__(self, scn: Scenario, sink: Sink | None = None):
        self.sink = sink or NullSink()
        laws = self.laws = scn.laws
        self.y_range_m = scn.sensing.y.range_m
        self.model = laws.y.model
        self.W, self.b, self.k = laws.W, laws.y.b, laws.y.k
        self.params = dict(getattr(laws.y, "params", {}) or {})
        self.length_m = float(scn.road.ring_length_m)
        self.car_length_m = float(scn.car.length_m)
        self.dt_s, self.substeps = scn.time.dt_s, scn.time.substeps
        self.cache: dict[tuple, dict] = {}
        self.analyses = 0
        """Verdicts computed (graphs not in the cache)."""
        self.cache_hits = 0
        self.switches = 0
        """Switches of the cars' Y graph after tick 0 (ghosts mapped to their cars), each re-judged."""
        self.sensing_switches = 0
        """Ticks whose sensed Y graph changed over the layout's nodes (a car crossing the seam changes which
        node, car or ghost, its follower sees: no switch of the cars' graph)."""
        self._key: tuple | None = None
        self.verdict_changes = 0
        self.n = 0
        self.analyze: dict | None = None
        self.initial: dict | None = None
        self.current: dict | None = None
        self.worst_tick_rate = -math.inf
        self._idm: dict | None = None

    # -- per tick -------------------------------------------------------------------------------------

    def on_tick(self, view) -> None:
        first = self.current is None
        if not first and not view.y_changed:
            return
        if first:
            self.n = int(view.layout.n_cars)
            self.analyze = self._analyze(self.n)
        else:
            self.sensing_switches += 1
        car_graph = car_sources(view.sensed.y, self.n, view.layout).canonical()
        key = (car_graph.src.tobytes(), car_graph.tgt.tobytes(), np.round(np.asarray(car_graph.w, float), 12).tobytes())
        if key == self._key:
            return
        self.switches += not first
        self._key = key
        verdict = self.cache.get(key)
        if verdict is None:
            verdict = self._judge(car_graph, np.asarray(view.state.y), float(np.mean(view.g_y)))
            if len(self.cache) >= CACHE_SIZE:
                self.cache.clear()
            self.cache[key] = verdict
            self.analyses += 1
        else:
            self.cache_hits += 1
        previous = self.current
        self.current = verdict
        if first:
            self.initial = verdict
        rate = verdict.get("tick_rate_per_s")
        if rate is not None:
            self.worst_tick_rate = max(self.worst_tick_rate, rate)
        values = {}
        if verdict.get("rate_per_s") is not None:
            values["ring/predicted_rate_per_s"] = verdict["rate_per_s"]
        if rate is not None:
            values["ring/predicted_tick_rate_per_s"] = rate
        if verdict.get("tick_stable") is not None:
            values["ring/predicted_stable"] = float(verdict["tick_stable"])
        if values:
            self.sink.scalars(view.tick, view.t_s, values)
        same = previous is not None and _state(previous) == _state(verdict)
        if first or not same:
            self.verdict_changes += not first
            level = "WARN" if verdict.get("tick_stable") is False else "INFO"
            self.sink.event(view.tick, view.t_s, f"ring theory: {self._text(verdict)}", level)

    @staticmethod
    def _text(v: dict) -> str:
        if v.get("stable") is None:
            return v["detail"]
        ref = v.get("speed_reference")
        return (f"{v['graph']}: {_word(v['stable'])} continuous ({v['rate_per_s']:.4g} 1/s), "
                f"{_word(v['tick_stable'])} per tick ({v['tick_rate_per_s']:.4g} 1/s)"
                + ("" if ref is None or ref["holds"] else f"; {ref['detail']}"))

    # -- the verdicts -----------------------------------------------------------------------------------

    def _judge(self, g, y: np.ndarray, g_y: float) -> dict:
        n = self.n
        if self.model == "consensus":
            return {**self._consensus(g, y, n), "speed_reference": self._drift(g, y, n, g_y)}
        if self.model == "idm":
            return self._idm_verdict(g, n)
        return {"stable": None, "tick_stable": None, "rate_per_s": None, "tick_rate_per_s": None,
                "graph": f"{g.src.shape[0]} edges",
                "detail": f"laws.y.model {self.model}: a user's law, no linear theory on the ring"}

    def _consensus(self, g, y: np.ndarray, n: int) -> dict:
        w = circulant_weights(g.src, g.tgt, g.w, y, n)
        if w is not None:
            modes = ring_consensus_modes(n, self.b, self.k, float(w.sum()), self.dt_s, self.substeps,
                                         None if w.size == 1 else w)
            graph = ("single file (each car follows the car ahead)" if w.size == 1 else
                     f"circulant: each car follows the {w.size} cars ahead, weights "
                     + ", ".join(f"{x:.4g}" for x in w))
            extra = {"root_components": 1, "form": "closed form mu_j = sum_r w_r (1 - exp(-2 pi i j r / N))"}
        else:
            st = ring_graph_stability(g, n, self.b, self.k, self.dt_s, self.substeps)
            modes = st.modes
            graph = f"general ({g.src.shape[0]} car-to-car edges)"
            extra = {"root_components": st.spectrum.root_components, "form": st.spectrum.detail}
        return {"graph": graph, "edges": int(g.src.shape[0]), "stable": modes.continuous_stable,
                "tick_stable": modes.tick_stable,
                "rate_per_s": float(modes.continuous_rate_per_s.max(initial=-math.inf)),
                "tick_rate_per_s": float(modes.tick_rate_per_s.max(initial=-math.inf)),
                **extra, "least_stable_modes": modes.least_stable(MODES_KEPT)}

    def _drift(self, g, y: np.ndarray, n: int, g_y: float) -> dict:
        """The consensus mode's drive on this graph with the cars equally spaced: eq. (2) summed over the ring,
        ``k (sum over edges of w r L/N) / N - k g_y`` (an edge from the r-th car ahead spans r spacings). Zero
        for the single file with ``g_y/W = L/N``; a car that sees two ahead (or none) breaks it and the whole
        fleet keeps accelerating or braking, whatever the relative modes do."""
        pos = np.empty(n, dtype=np.int64)
        pos[np.argsort(y, kind="stable")] = np.arange(n)
        r = (pos[np.asarray(g.src)] - pos[np.asarray(g.tgt)]) % n
        drift = self.k * (float(np.sum(np.asarray(g.w) * r)) * self.length_m / n / n - g_y)
        holds = abs(drift) <= 1e-9 * max(1.0, self.k * abs(g_y))
        return {"mean_accel_mps2": drift, "holds": holds,
                "detail": "the spring term vanishes at equal spacing: the fleet keeps its common speed" if holds else
                          f"at equal spacing the whole fleet keeps {'accelerating' if drift > 0 else 'braking'} at "
                          f"{drift:.4g} m/s^2 (the consensus mode is driven: no speed reference on this graph)"}

    def _idm_modes(self, n: int) -> dict:
        if self._idm is None:
            try:
                self._idm = idm_ring_modes(n, self.length_m, self.car_length_m, self.params, self.dt_s,
                                           self.substeps)
            except ValueError as exc:
                self._idm = {"error": str(exc)}
        return self._idm

    def _idm_verdict(self, g, n: int) -> dict:
        r = self._idm_modes(n)
        if "error" in r:
            return {"stable": None, "tick_stable": None, "rate_per_s": None, "tick_rate_per_s": None,
                    "graph": "", "detail": r["error"]}
        alone = np.flatnonzero(np.bincount(np.asarray(g.tgt, dtype=np.int64), minlength=n) == 0)
        if alone.size:
            return {"stable": None, "tick_stable": None, "rate_per_s": None, "tick_rate_per_s": None,
                    "graph": f"{alone.size} car(s) see nobody ahead",
                    "detail": f"cars (rows) {alone[:8].tolist()} see nobody ahead: they drive on IDM's free-road "
                              "term, not the ring's linearisation"}
        m = r["modes"]
        return {"graph": "single file (IDM follows the nearest car ahead)", "edges": int(g.src.shape[0]),
                "stable": m.continuous_stable, "tick_stable": m.tick_stable,
                "rate_per_s": float(m.continuous_rate_per_s.max()), "tick_rate_per_s": float(m.tick_rate_per_s.max()),
                "least_stable_modes": m.least_stable(MODES_KEPT)}

    def _analyze(self, n: int) -> dict | None:
        """What ``laneless analyze`` predicts for the ring at equal spacing: both verdicts and the critical counts."""
        if n < 2:
            return None
        if self.model == "consensus":
            r = ring_report(n, self.length_m, self.car_length_m, self.laws, self.dt_s, self.substeps,
                            self.y_range_m).get("consensus", {})
            if "error" in r:
                return {"law": "consensus", "error": r["error"]}
            ct, pt = r["continuous"], r["per_tick"]
            return {"law": "consensus", "graph": r["graph"], "stable": ct["stable"], "rate_per_s": ct["rate_per_s"],
                    "tick_stable": pt["stable"], "tick_rate_per_s": pt["rate_per_s"],
                    "critical_cars": {"continuous_largest_stable": ct["largest_stable_cars"],
                                      "continuous_exact": _num(ct["critical_cars_exact"]),
                                      "per_tick_largest_stable": pt["largest_stable_cars"],
                                      "per_tick_first_unstable": pt["first_unstable_cars"]},
                    "rule": ct["ren_atkins"]["detail"]}
        if self.model == "idm":
            r = self._idm_modes(n)
            if "error" in r:
                return {"law": "idm", "error": r["error"]}
            m = r["modes"]
            return {"law": "idm", "graph": "single file", "stable": m.continuous_stable,
                    "rate_per_s": float(m.continuous_rate_per_s.max()), "tick_stable": m.tick_stable,
                    "tick_rate_per_s": float(m.tick_rate_per_s.max()), "spacing_m": self.length_m / n,
                    "gap_m": r["gap_m"], "v_e_mps": r["v_e_mps"],
                    "string_condition": r["string_condition"],
                    "critical_cars": {"continuous_first_unstable": idm_first_unstable_cars(
                                          r["f_s"], r["f_dv"], r["f_v"]),
                                      "per_tick_first_unstable": idm_first_unstable_cars(
                                          r["f_s"], r["f_dv"], r["f_v"], self.dt_s, self.substeps),
                                      "scanned_to_cars": 2000},
                    "rule": "IDM linearised at the ring's mean spacing L/N, on its wave numbers 2 pi j/N (R2)"}
        return None

    # -- results ------------------------------------------------------------------------------------------

    def summary(self) -> dict:
        """The ``predicted`` part of the summary's ``ring`` section, and its flat figures (``expect.ring``)."""
        cur = self.current
        if cur is None:
            return {}
        predicted = {"law": self.model, "analyze": self.analyze, "initial": self.initial, "live": cur,
                     "graphs_judged": self.analyses, "cache_hits": self.cache_hits,
                     "verdict_changes": self.verdict_changes,
                     "worst_tick_rate_per_s": _num(self.worst_tick_rate)}
        ref = cur.get("speed_reference")
        return {"predicted": predicted, "switches": self.switches, "sensing_switches": self.sensing_switches,
                "predicted_mean_accel_mps2": None if ref is None else ref["mean_accel_mps2"],
                "predicted_stable": cur.get("stable"), "predicted_tick_stable": cur.get("tick_stable"),
                "predicted_rate_per_s": _num(cur.get("rate_per_s")),
                "predicted_tick_rate_per_s": _num(cur.get("tick_rate_per_s"))}
