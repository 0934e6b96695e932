"""Live theory: an observer that analyses every graph a run visits and every jump of its targets.

Pure numpy (no rerun, no pymunk): it writes through a :class:`~sandbox.run.sink.Sink`
that the run's recorder implements, follows the ``Observer`` protocol
(``on_tick(view)``, ``summary()``) and never changes the simulation.

:class:`TheoryMonitor`, at tick 0, at every graph switch (``view.y_changed`` /
``view.x_changed``, every one at any size) and at every impulse (a change of ``view.g_y``,
``view.g_x`` or, without a switch, ``view.C``):

* analyses the new graphs incrementally (:class:`sandbox.model.analysis.incremental.IncrementalAnalysis`:
  only the targets whose in-edges changed, closed forms in the cone rule's normal case, the full
  :func:`sandbox.model.analysis.analyse_pair` otherwise and at tick 0) and streams
  ``metrics/stability/{y,x}_margin``, ``.../{y,x}_spectral_radius`` (the per-tick map the
  simulator integrates, :mod:`sandbox.model.discrete`, with the run's dt and substeps) and
  ``.../{y,x}_in_weight_spread``;
* logs an event when an assumption starts or stops failing (a discrete instability of the
  per-tick map is one: ``{y,x}.discrete_stability``);
* at an impulse, checks Theorem 6.1 (:func:`sandbox.model.analysis.check_impulse`):
  ``||y~(t+)|| <= ||y~(t)||`` and the corrected ``V_P(z(t+)) <= V_P(z(t))``
  (P: the certificate of the graph in force);
* every recorded frame, draws the predicted equilibrium as ghost boxes
  (``world/ghosts``, via the sink's ``ghosts``) and tracks the error against it, for the measured
  settling time;
* with delays (``laws.reaction_delay_s``, ``sensing.delay_s``), analyses each graph's sampled
  system with those delays (:func:`sandbox.model.delay.delayed_stability`), streams
  ``metrics/stability/{y,x}_delayed_spectral_radius``, logs ``{y,x}.delayed_stability`` when it
  fails, and solves the equilibrium (ghosts, errors) for the spacing a neighbour-only delay holds,
  ``g_y/W + v0 tau`` per level;
* in ``summary()``: margins, the per-tick map of the worst graph seen (spectral radius, slowest
  discrete rate, largest stable control period), assumptions, predicted vs measured equilibrium
  and settling time, the distinct graphs visited and analysed (equal: every switch is analysed),
  and the common Lyapunov certificate extended over every graph seen, or the first it cannot cover;
  ``delays`` (the reaction-delay margins, continuous and sampled, and the neighbour-delay verdict of
  the first graphs, the worst delayed spectral radius seen), ``string_stability`` (gain per level and
  after the formation's levels) and ``saturation`` (the largest initial error and speed step with no
  car at its class limit), the figures ``laneless analyze`` prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from sandbox.model.analysis import (
    SETTLING_FRACTION,
    Certificate,
    Check,
    ImpulseCheck,
    PairAnalysis,
    check_impulse,
    common_lyapunov,
    level_gaps,
    paper_form_check,
    position_errors,
    reduced_laplacian,
)
from sandbox.model.analysis.axis import discrete_dict
from sandbox.model.analysis.incremental import IncrementalAnalysis, graph_key
from sandbox.model.analysis.scenario import delay_string_saturation
from sandbox.model.delay import DelayedStability, delayed_stability
from sandbox.model.discrete import DiscreteStability
from sandbox.model.graphs import Graph
from sandbox.model.metrics import delayed_spacing_targets
from sandbox.model.vehicles import Fleet
from sandbox.run.records import TickView
from sandbox.run.sink import NullSink, Sink
from sandbox.run.view_memo import ExternalAny
from sandbox.spec.scenario import Delays, LawSpec, TimeSpec

__all__ = ["ErrorTrace", "FinalFrame", "TheoryMonitor"]

#: Cars up to which each switch's analysis also runs the dense eigenvalue cross-check.
CROSS_CHECK_CARS = 64
#: Impulse records kept in full for the summary, and impulse times kept for the settling time.
IMPULSES_KEPT, IMPULSE_TIMES_KEPT = 20, 10_000


class ErrorTrace(NamedTuple):
    """Largest position error against the predicted equilibrium, one entry per recorded frame."""

    t_s: list[float]
    y_m: list[float]
    """max_i |y~_i| [m] (NaN: no Y equilibrium then, e.g. an obstacle in the Y graph)."""
    x_m: list[float]
    """max_i |x~_i| [m] (NaN: no X equilibrium then)."""


class FinalFrame(NamedTuple):
    """The last recorded frame's state, for the measured equilibrium."""

    t_s: float
    x: np.ndarray
    y: np.ndarray
    leader_y: float
    levels: np.ndarray


class _Targets(NamedTuple):
    """Byte images of the targets in force: comparing them costs ~0.1 us (an array compare ~1 us)."""

    g_y: bytes
    g_x: bytes
    C: bytes


#: Failure spans kept per assumption in the summary (the count of episodes is always exact).
SPANS_KEPT = 50


@dataclass
class _Failure:
    """One assumption's failures over the run: when, for how long, which cars."""

    first_t_s: float
    detail: str
    episodes: int = 0
    ticks: int = 0
    """Ticks it failed on, over every closed episode."""
    cars: set[int] = field(default_factory=set)
    spans: list[dict] = field(default_factory=list)
    """{from_s, to_s} of each episode (to_s None while it still fails), the first SPANS_KEPT."""
    since_tick: int | None = None

    def start(self, tick: int, t_s: float, detail: str, cars: tuple[int, ...]) -> None:
        self.episodes += 1
        self.detail = detail
        self.cars.update(cars)
        self.since_tick = tick
        if len(self.spans) < SPANS_KEPT:
            self.spans.append({"from_s": t_s, "to_s": None})

    def update(self, cars: tuple[int, ...]) -> None:
        """Still failing at a later analysis: the cars it names join (the detail stays the episode's first)."""
        self.cars.update(cars)

    def stop(self, tick: int, t_s: float) -> None:
        self.ticks += tick - self.since_tick
        self.since_tick = None
        if self.spans and self.spans[-1]["to_s"] is None:
            self.spans[-1]["to_s"] = t_s

    def as_dict(self, last_tick: int) -> dict:
        ongoing = last_tick - self.since_tick + 1 if self.since_tick is not None else 0
        return {"first_t_s": self.first_t_s, "episodes": self.episodes, "ticks": self.ticks + ongoing,
                "cars": sorted(self.cars), "spans": [dict(sp) for sp in self.spans], "detail": self.detail}


@dataclass
class _ImpulseTally:
    """Counts over the jumps of one axis."""

    norm_first: float
    jumps: int = 0
    paper_condition_held: int = 0
    lyapunov_condition_held: int = 0
    lyapunov_condition_failed: int = 0
    paper_held_but_lyapunov_failed: int = 0
    norm_last: float = field(default=math.nan)

    def add(self, c: ImpulseCheck) -> None:
        lyap = c.lyapunov_holds
        self.jumps += 1
        self.paper_condition_held += bool(c.paper_holds)
        self.lyapunov_condition_held += lyap is True
        self.lyapunov_condition_failed += lyap is False
        self.paper_held_but_lyapunov_failed += bool(c.paper_holds) and lyap is False
        self.norm_last = c.norm_after

    def as_dict(self) -> dict:
        return {"jumps": self.jumps, "paper_condition_held": self.paper_condition_held,
                "lyapunov_condition_held": self.lyapunov_condition_held,
                "lyapunov_condition_failed": self.lyapunov_condition_failed,
                "paper_held_but_lyapunov_failed": self.paper_held_but_lyapunov_failed,
                "norm_first": self.norm_first, "norm_last": self.norm_last}


def _snapshot(image: bytes, a: np.ndarray) -> np.ndarray:
    """``a`` as it was when ``image = a.tobytes()`` was taken: a read-only array over those bytes (no copy; the
    incremental analysis keeps it as it is), or ``a`` itself when it is not a flat float array."""
    if not isinstance(a, np.ndarray) or a.ndim != 1 or a.dtype != np.float64 or len(image) != a.nbytes:
        return a
    return np.frombuffer(image, dtype=np.float64)


def _peak(errs: list) -> float | None:
    e = np.asarray(errs, dtype=float)
    return float(np.nanmax(e)) if e.size and np.isfinite(e).any() else None


def _max_abs(e: np.ndarray | None) -> float:
    return float(np.abs(e).max()) if e is not None and e.size else math.nan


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
    """Analyses every graph switch and impulse of a run (see the module docstring).

    ``laws`` gives the gains and W, ``time`` the control period, substeps, the recording
    period and the last tick.
    """

    def __init__(self, laws: LawSpec, time: TimeSpec, sink: Sink | None = None, *, delays: Delays,
                 fleet: Fleet | None = None, external_any: ExternalAny | None = None):
        self.sink = sink or NullSink()
        self._external_any = external_any or ExternalAny()
        """Whether a car is an external input this tick (shared with the other theory observers of the run)."""
        self.laws, self.time, self.fleet = laws, time, fleet
        # The delays in whole ticks (the scenario's, scn.delays): every graph's analysis also gets the
        # delayed per-tick map's stability (sandbox.model.delay), and a neighbour-only delay moves the
        # Y equilibrium by v0 tau per level (_spacing_targets).
        self.reaction_ticks, self.sensing_ticks = delays.reaction_ticks, delays.sensing_ticks
        self.sensing_delay_s = delays.sensing_s
        self.delayed = self.reaction_ticks > 0 or self.sensing_ticks > 0
        self._delayed_now: dict[str, DelayedStability] = {}
        self._delayed_worst: dict[str, DelayedStability] = {}
        self._delayed_cyclic: dict[tuple, DelayedStability] = {}
        """A cyclic graph's delayed stability (a dense eigen-solve) by axis and graph, computed once."""
        self._v0: float | None = None
        self._figures: dict | None = None  # delay margins, string stability, saturation of the first graphs
        self.ky, self.by, self.kx, self.bx, self.W = laws.y.k, laws.y.b, laws.x.k, laws.x.b, laws.W
        self.every = time.record_every
        self.last_tick = time.ticks
        self.dt_s, self.substeps = time.dt_s, time.substeps
        self.inc: IncrementalAnalysis | None = None
        self.pair: PairAnalysis | None = None
        self.initial: PairAnalysis | None = None
        self.errors = ErrorTrace([], [], [])
        self._targets: _Targets | None = None  # the targets the analysis in force was made for
        self._now: _Targets | None = None  # this tick's
        self._visited: dict[str, set] = {"y": set(), "x": set()}
        self._worst_discrete: dict[str, DiscreteStability] = {}
        self._last_graphs: tuple[Graph | None, Graph | None] = (None, None)
        self._failing: dict[str, str] = {}
        self._tick = 0
        self._failures: dict[str, _Failure] = {}
        self._margins: dict[str, list[float]] = {"y": [], "x": []}
        self._certs: dict[tuple, Certificate] = {}
        self._impulses: list[dict] = []
        self._n_impulses = 0
        self._pending = False
        self._xw: np.ndarray | None = None
        """The last tick's X graph weights (compared by their bytes: :meth:`_same_xw`)."""
        self._ext_prev = False
        self._tallies: dict[str, _ImpulseTally] = {}
        self._impulse_t: list[float] = []
        self._analyses = 0
        self._final: FinalFrame | None = None
        self._ids = None
        self._gy: Graph | None = None
        self._n = 0
        self._failing_of: tuple | None = None
        self._streamed: tuple | None = None
        """(pair, values, "not stable" events) of the last stream."""
        """(Y analysis, X analysis, their failing checks) of the last stream."""

    # -- analysis at switches and impulses ---------------------------------------------------

    def _analyse(self, view: TickView) -> PairAnalysis:
        n, lay = view.layout.n_cars, view.layout
        self._analyses += 1
        if self.inc is None:
            self.inc = IncrementalAnalysis(lay, ky=self.ky, by=self.by, kx=self.kx, bx=self.bx, W=self.W,
                                           dt_s=self.dt_s, substeps=self.substeps)
        sensed = view.sensed
        gy, gx = sensed.y, sensed.x
        # (no neighbour-only delay: _spacing_targets gives view.g_y itself)
        g_y = self._spacing_targets(view) if self.sensing_delay_s else view.g_y
        g_x, C = view.g_x, view.C
        now = self._now
        if self.pair is not None and now is not None:  # (the switch's targets as this tick's byte images: no copies)
            g_y = _snapshot(now.g_y, g_y) if g_y is view.g_y else g_y
            g_x, C = _snapshot(now.g_x, g_x), _snapshot(now.C, C)
        # Tick 0 gets the full analysis (the reference, with the dense cross-check for small
        # formations); every later switch the incremental one.
        return self.inc.analyse(gy, gx, view.ids, levels=sensed.levels, g_y=g_y,
                                g_x=g_x,
                                C=C, node_x=view.node_x, v0=view.leader_vy, x_f=view.node_xf[:n],  # (lay.cars)
                                full=self.pair is None, cross_check=n <= CROSS_CHECK_CARS,
                                label=lambda tick=view.tick, t_s=view.t_s: f"tick {tick} (t = {t_s:g} s)",
                                lazy_eq=True)  # (solved when a frame, an impulse or the summary reads it)

    def _re_equilibrate(self, view: TickView, pair: PairAnalysis) -> PairAnalysis:
        eq = self.inc.equilibrium(view.sensed.y, view.sensed.x, g_y=self._spacing_targets(view), g_x=view.g_x,
                                  C=view.C,
                                  node_x=view.node_x, v0=view.leader_vy, levels=pair.eq.levels,
                                  x_f=view.node_xf[view.layout.cars])
        return PairAnalysis(pair.y, pair.x, eq)

    def _spacing_targets(self, view: TickView) -> np.ndarray:
        """The g_y the equilibrium is solved for: the run's, shifted by a neighbour-only delay
        (:func:`sandbox.model.metrics.delayed_spacing_targets`: every level gap ``g_y/W + v0 tau``)."""
        lay = view.layout
        return delayed_spacing_targets(view.g_y, view.sensed.y, lay.n_cars, lay.size - lay.n_obstacles,
                                       view.leader_vy, self.sensing_delay_s)

    def _delayed_check(self, view: TickView, pair: PairAnalysis) -> None:
        """The sampled system with the run's delays on the graphs in force (sandbox.model.delay.delayed_stability)."""
        n = view.layout.n_cars
        for axis, a in (("y", pair.y), ("x", pair.x)):
            k, b = (self.ky, self.by) if axis == "y" else (self.kx, self.bx)
            g = view.sensed.y if axis == "y" else view.sensed.x
            if a.acyclic or not self.sensing_ticks:  # from the modes (roots of (D4)): cheap
                d = delayed_stability(a.laplacian_eigenvalues, a.acyclic, None, b, k, self.dt_s, self.substeps,
                                      self.reaction_ticks, self.sensing_ticks)
            else:
                key = (axis, graph_key(g, view.layout.size))
                d = self._delayed_cyclic.get(key)
                if d is None:
                    d = self._delayed_cyclic[key] = delayed_stability(
                        a.laplacian_eigenvalues, False, reduced_laplacian(g, n), b, k, self.dt_s, self.substeps,
                        self.reaction_ticks, self.sensing_ticks)
            self._delayed_now[axis] = d
            worst = self._delayed_worst.get(axis)
            if d.computed and (worst is None or not worst.computed or d.spectral_radius > worst.spectral_radius):
                self._delayed_worst[axis] = d
            elif worst is None:
                self._delayed_worst[axis] = d

    def _cert(self, axis: str, g: Graph) -> Certificate | None:
        key = (axis, graph_key(g, 3 * self._n + 1))
        if key not in self._certs:
            k, b = (self.ky, self.by) if axis == "y" else (self.kx, self.bx)
            self._certs[key] = common_lyapunov([g], self._n, k=k, b=b)
        return self._certs[key]

    def _visit(self, view: TickView) -> None:
        """Count the distinct graphs the run goes through (every switch, and tick 0)."""
        gy, gx = view.sensed.y, view.sensed.x
        last_y, last_x = self._last_graphs
        size = view.layout.size
        if last_y is None or view.y_changed:
            self._visited["y"].add(graph_key(gy, size))
        if last_x is None or view.x_changed:
            self._visited["x"].add(graph_key(gx, size))
        self._last_graphs = (gy, gx)

    def _stream(self, view: TickView, pair: PairAnalysis) -> None:
        self._margins["y"].append(pair.y.margin)
        self._margins["x"].append(pair.x.margin)
        again = self._streamed
        if again is not None and again[0].y is pair.y and again[0].x is pair.x and not self._delayed_now:
            # The very analyses streamed last (frozen, reused by the analysis while nothing changed; what is
            # streamed depends on them only, not on the equilibrium) and no delayed checks: the same values and
            # failing checks (their failures' cars already counted, the worst per-tick maps already these), and
            # the same "not stable" events again.
            self.sink.scalars(view.tick, view.t_s, dict(again[1]))
            for text in again[2]:
                self.sink.event(view.tick, view.t_s, text, "WARN")
            return
        values = {"stability/y_margin": pair.y.margin, "stability/x_margin": pair.x.margin,
                  "stability/y_in_weight_spread": pair.y.in_weight_spread,
                  "stability/x_in_weight_spread": pair.x.in_weight_spread}
        for axis, a in (("y", pair.y), ("x", pair.x)):
            d = a.discrete
            if d is not None:
                values[f"stability/{axis}_spectral_radius"] = d.spectral_radius
                worst = self._worst_discrete.get(axis)
                if worst is None or d.spectral_radius > worst.spectral_radius:
                    self._worst_discrete[axis] = d
        last = self._failing_of
        if last is not None and last[0] is pair.y and last[1] is pair.x:  # the very analyses (frozen): the same checks
            now = dict(last[2])
        else:
            now = pair.failing()
            self._failing_of = (pair.y, pair.x, dict(now))
        for axis, d in self._delayed_now.items():
            if d.computed:
                values[f"stability/{axis}_delayed_spectral_radius"] = d.spectral_radius
                if not d.stable:
                    now[f"{axis}.delayed_stability"] = Check(False, d.detail)
        self.sink.scalars(view.tick, view.t_s, values)
        for name, check in now.items():
            log = self._failures.get(name)
            if name not in self._failing:
                self.sink.event(view.tick, view.t_s, f"theory: {name} starts failing: {check.detail}", "WARN")
                log = self._failures.setdefault(name, _Failure(view.t_s, check.detail))
                log.start(view.tick, view.t_s, check.detail, check.cars)
            else:
                log.update(check.cars)
        for name in self._failing:
            if name not in now:
                self.sink.event(view.tick, view.t_s, f"theory: {name} holds again", "INFO")
                self._failures[name].stop(view.tick, view.t_s)
        self._failing = {k: v.detail for k, v in now.items()}
        unstable = []
        for axis, a in (("y", pair.y), ("x", pair.x)):
            if not a.stable:
                unstable.append(f"theory: {axis.upper()} graph not stable "
                                f"(margin {a.margin:.4g}; {a.ren_atkins.detail})")
                self.sink.event(view.tick, view.t_s, unstable[-1], "WARN")
        self._streamed = (pair, dict(values), tuple(unstable))

    def on_tick(self, view: TickView) -> None:
        tick, sensed, y_changed, x_changed = view.tick, view.sensed, view.y_changed, view.x_changed
        self._tick = tick
        if self._ids is None:
            self._ids, self._n = view.ids, view.layout.n_cars
        now = self._now = _Targets(view.g_y.tobytes(), view.g_x.tobytes(), view.C.tobytes())
        xw = sensed.x.w  # (its bytes against the last tick's only when asked: _same_xw)
        ext_now = self._external_any(view)
        ext = ext_now or self._ext_prev
        if self._ext_prev and not ext_now:
            self._pending = True  # the lane changer rejoined with its new x_f: analyse afresh
        self._ext_prev = ext_now
        impulse = False
        was = self._targets
        if was is not None:
            # C also moves when the X weights are re-split on unchanged edges
            # (inverse_distance): only a change of x_f (C on unchanged weights) is an impulse.
            # While a car is an external input (a lane change), its x_f follows it and
            # C moves every tick: that is the input moving, not a jump of the targets.
            impulse = (was.g_y != now.g_y or was.g_x != now.g_x
                       or (not x_changed and not ext and self._same_xw(xw) and was.C != now.C))
        if self._last_graphs[0] is None or y_changed or x_changed:
            self._visit(view)
        else:  # no switch: nothing new to count (the common tick costs no call)
            self._last_graphs = (sensed.y, sensed.x)
        self._pending |= self.pair is None or y_changed or x_changed
        frame = tick % self.every == 0 or tick >= self.last_tick
        switched = self._pending  # every switch, at any size
        self._pending = False
        if switched or impulse:
            before = self.pair
            # Stability depends on the graphs only: an impulse alone re-solves the equilibrium.
            pair = self._analyse(view) if switched else self._re_equilibrate(view, before)
            if impulse and before is not None:
                self._impulse(view, before, pair)
            if self.initial is None:  # before the monitor holds the pair: an interrupt here leaves it as it was
                self._figures = self._first_figures(view, pair)
                self.initial = pair
            if self.delayed and switched:
                self._delayed_check(view, pair)
            self.pair = pair
            self._gy = sensed.y
            self._stream(view, pair)
            self._targets = now
            self._v0 = view.leader_vy
        elif self.sensing_ticks and self.pair is not None and view.leader_vy != self._v0:
            # A neighbour-only delay ties the spacing to v0 (_spacing_targets): a speed change moves it.
            self.pair = self._re_equilibrate(view, self.pair)
            self._v0 = view.leader_vy
        was = self._targets
        # (the targets just set are this tick's: their C already is; a NamedTuple's _replace costs ~5 us)
        if was is not None and was is not now and (x_changed or ext or not self._same_xw(xw)):
            self._targets = _Targets(was.g_y, was.g_x, now.C)
        self._xw = xw
        if frame and ext_now and not (switched or impulse) and self.pair is not None:
            # The external car moves the equilibrium of the others: keep the ghosts current.
            self.pair = self._re_equilibrate(view, self.pair)
        if frame:
            self._frame(view)

    def _same_xw(self, w: np.ndarray) -> bool:
        """``w.tobytes() == <the last tick's X weights>.tobytes()``: a graph's arrays are never written, so the very
        array has the same bytes (no copy); another one is compared by its bytes."""
        last = self._xw
        return w is last or (last is not None and last.tobytes() == w.tobytes())

    def _first_figures(self, view: TickView, pair: PairAnalysis) -> dict:
        """Per axis on the first graphs: the reaction-delay margins (continuous and sampled), the
        neighbour-only delay verdict, the string-stability gain per level and after the formation's
        levels, the saturation bound of the classes' limits (sandbox.model.analysis.delay_string_saturation,
        the figures ``laneless analyze`` prints)."""
        first = self.inc.certs["x"].first_levels if self.inc is not None else None
        x_levels = first[1] if first is not None and first[0] is view.sensed.x else None  # (the X graph analysed now)
        return delay_string_saturation(self.laws, self.time, self.fleet, view.sensed, pair, view.layout.n_cars,
                                       x_levels=x_levels)

    def _delay_summary(self) -> dict:
        out: dict = {"reaction_delay_s": self.reaction_ticks * self.dt_s, "reaction_ticks": self.reaction_ticks,
                     "sensing_delay_s": self.sensing_delay_s, "sensing_ticks": self.sensing_ticks}
        for axis in ("y", "x"):
            fig = (self._figures or {}).get(axis, {})
            rd, nd = fig.get("reaction_delay"), fig.get("neighbour_delay")
            ax: dict = {"reaction_margin_s": rd["tau_max_s"] if rd else None,
                        "reaction_margin_sampled_ticks": rd["sampled_max_ticks"] if rd else None,
                        "neighbour_delay": nd}
            worst = self._delayed_worst.get(axis)
            if worst is not None:
                ax["worst"] = {"computed": worst.computed, "stable": worst.stable,
                               "spectral_radius": worst.spectral_radius, "detail": worst.detail}
                ax["stable_throughout"] = bool(worst.computed and worst.stable)
            out[axis] = ax
        return out

    def _impulse(self, view: TickView, before: PairAnalysis, after: PairAnalysis) -> None:
        self._n_impulses += 1
        if len(self._impulse_t) < IMPULSE_TIMES_KEPT:
            self._impulse_t.append(view.t_s)
        graphs = {"y": view.sensed.y, "x": view.sensed.x}
        report = check_impulse(before.eq, after.eq, view.state, view.leader_y, view.leader_vy,
                               lambda axis: self._cert(axis, graphs[axis]))
        rec = {"t_s": view.t_s, "tick": view.tick, "norm_before_m": report.norm_before,
               "norm_after_m": report.norm_after, "holds": report.holds}
        for axis, chk in report.axes().items():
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
            self._tallies.setdefault(axis, _ImpulseTally(chk.norm_before)).add(chk)
        if len(self._impulses) < IMPULSES_KEPT:
            self._impulses.append(rec)

    def _frame(self, view: TickView) -> None:
        pair = self.pair
        err = position_errors(pair.eq, view.state, view.leader_y)
        self.errors.t_s.append(view.t_s)
        self.errors.y_m.append(_max_abs(err.y))
        self.errors.x_m.append(_max_abs(err.x))
        eq = pair.eq
        if eq.y_offset_m is not None and eq.x_m is not None:
            self.sink.ghosts(view.tick, view.t_s, eq.x_m, view.leader_y - eq.y_offset_m, view.sensed.levels)
        else:  # no current prediction: the ghosts go (the recorder logs why)
            self.sink.ghosts(view.tick, view.t_s, None, None)
        self._final = FinalFrame(view.t_s, np.array(view.state.x), np.array(view.state.y), view.leader_y,
                                 np.array(view.sensed.levels))

    # -- summary -----------------------------------------------------------------------------

    def _measured(self) -> dict:
        if self._final is None or self.pair is None:
            return {}
        f = self._final
        gaps = level_gaps(f.leader_y - f.y, f.levels)
        eq = self.pair.eq
        out = {"t_s": f.t_s, "level_gaps_m": gaps,
               "x_m": {str(int(i)): float(v) for i, v in zip(self._ids, f.x)}}
        if eq.level_gaps_m and len(eq.level_gaps_m) == len(gaps):
            out["max_level_gap_error_m"] = float(np.max(np.abs(np.array(gaps) - np.array(eq.level_gaps_m))))
        if eq.x_m is not None:
            out["max_x_error_m"] = float(np.max(np.abs(f.x - eq.x_m))) if f.x.size else 0.0
        return out

    def _settling(self, axis: str) -> dict:
        trace = self.errors.y_m if axis == "y" else self.errors.x_m
        out = {"predicted_s": getattr(self.initial, axis).settling_time_s,
               "predicted_final_graph_s": getattr(self.pair, axis).settling_time_s,
               "measured_s": _settle_time(self.errors.t_s, trace),
               "peak_error_m": _peak(trace)}
        if self._impulse_t:
            # After the last impulse: the time to settle within 2 % of that segment's peak.
            t_last = self._impulse_t[-1]
            ts = np.asarray(self.errors.t_s)
            seg = ts >= t_last
            m = _settle_time(ts[seg].tolist(), np.asarray(trace)[seg].tolist())
            out["last_impulse_t_s"] = t_last
            out["measured_after_last_impulse_s"] = None if m is None else m - t_last
        return out

    def summary(self) -> dict:
        if self.pair is None or not self._margins["y"]:  # nothing analysed yet (or interrupted in the first one)
            return {"analysis": {"detail": "no tick observed"}}
        pair, init = self.pair, self.initial
        margins = {}
        for axis in ("y", "x"):
            ms = self._margins[axis]
            margins[axis] = {"initial": ms[0], "final": ms[-1], "worst": max(ms), "best": min(ms),
                             "analyses": len(ms)}
        lyap = {}
        n = self._n
        for axis in ("y", "x"):
            tracker = self.inc.certs[axis]
            lyap[axis] = tracker.certificate().as_dict()
            lyap[axis]["covers_all"] = tracker.failed is None and lyap[axis]["found"]
            lyap[axis]["first_uncovered"] = tracker.first_uncovered
        discrete = {}
        for axis in ("y", "x"):
            d = self._worst_discrete.get(axis)
            if d is not None:
                discrete[axis] = {**discrete_dict(d), "dt_s": self.dt_s, "substeps": self.substeps}
        if n <= 400:
            lyap["paper_form"] = paper_form_check(reduced_laplacian(self._gy, n).toarray(), self.ky,
                                                  self.by).as_dict()
        imp = {"count": self._n_impulses, **{a: t.as_dict() for a, t in self._tallies.items()},
               "first": self._impulses}
        return {"analysis": {
            "analyses": self._analyses,
            "incremental": {a: {"fast": self.inc.fast[a], "full": self.inc.full[a]} for a in ("y", "x")},
            "graphs_seen": {a: len(self._visited[a]) for a in ("y", "x")},
            "graphs_analysed": {a: len(self.inc.analysed[a]) for a in ("y", "x")},
            "discrete": discrete,
            "stable_throughout": all(m["worst"] < 0 for m in margins.values()),
            "margins": margins,
            "initial": init.as_dict(self._ids),
            "final": pair.as_dict(self._ids),
            "assumptions_failed": {name: f.as_dict(self._tick) for name, f in self._failures.items()},
            "equilibrium": {"predicted": pair.eq.as_dict(self._ids), "measured": self._measured()},
            "settling_time_s": {axis: self._settling(axis) for axis in ("y", "x")},
            "lyapunov": lyap,
            "impulses": imp,
            "delays": self._delay_summary(),
            "string_stability": {a: (self._figures or {}).get(a, {}).get("string_stability") for a in ("y", "x")},
            "saturation": {a: (self._figures or {}).get(a, {}).get("saturation") for a in ("y", "x")},
        }}
