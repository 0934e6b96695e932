"""Orchestration: the tick pipeline of one run, :class:`Pipeline`, a sequence of named stages.

One tick is one consistent instant (see the house style)::

  snapshot every car -> sense (events due, cone queries) -> graphs (fixed
  graphs, obstacles, switches, node values, C) -> observe -> record ->
  decide (pure laws, whole formation at once) -> act (forces, physics step,
  contacts)

A law never sees another car's command from the same tick. Each stage is a
method, timed by the same wrapper into ``stage_s``. The recorder is any
object with ``frame``, ``event`` and ``close`` (:class:`NullRecorder`);
this module never imports rerun.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from sandbox.engine.ring import RingWorld
from sandbox.engine.world import World
from sandbox.model.analysis import sensing_params
from sandbox.model.extremes import extremes, remember
from sandbox.model.fixed_graphs import FixedGraphs, RotatingImpulse
from sandbox.model.graphs import Graph, NodeLayout, empty_graph
from sandbox.model.law_interface import (
    LawInput,
    consensus_x_neighbour_delayed,
    consensus_y_neighbour_delayed,
    law_input_pair,
)
from sandbox.model.metrics import delayed_spacing_targets, theory_errors
from sandbox.model.ring_sensing import fill_ghosts, ring_layout, sense_ring
from sandbox.model.ring_wave import ring_errors
from sandbox.model.sensing import Sensed, SensingCache, sense
from sandbox.model.state import Frame, WorldState
from sandbox.model.vehicles import Fleet, class_errors, fleet_for
from sandbox.model.verlet import tick_memo
from sandbox.run.collector import setup_frozen
from sandbox.run.guards import InterruptGuard
from sandbox.run.initial import InitialState, initial_state
from sandbox.run.lane_drop import LaneDrop
from sandbox.run.law_call import call_law, compiled_commands
from sandbox.run.laws import ResolvedLaw, as_law
from sandbox.run.no_reverse import ReverseLog
from sandbox.run.nodes import NodeHistory, NodeValues
from sandbox.run.open_road import OpenRoad, fill_virtual_leaders, open_layout, with_virtual_leaders
from sandbox.run.records import NullRecorder, Observer, Recorder, RunOutcome, SimulationFault, TickView
from sandbox.run.saturation import SaturationLog
from sandbox.run.sensor_noise import Measurement
from sandbox.run.summary import LevelCount, run_extras, stage_seconds, vehicles_section
from sandbox.run.traffic import Traffic
from sandbox.spec.scenario import Scenario

__all__ = ["STAGES", "Pipeline", "simulate"]

#: The stages of a tick, in order; ``RunOutcome.stage_s`` has one entry each (graph building inside
#: the cone queries is reported under ``graphs``).
STAGES = ("snapshot", "sense", "graphs", "observe", "record", "decide", "act")

_MIN = np.minimum.reduce  # (a.min() of a 1-D array, without its wrapper)

#: Margin of road built behind the last car and ahead of the leader's whole travel [m].
ROAD_MARGIN_M = 200.0


def _check_finite(tick: int, ids: np.ndarray, st: WorldState, max_speed: float, block=None) -> None:
    # The common case from the extremes (remembered for the observers: sandbox.model.extremes): all finite, and
    # no speed above the bound max|vx|^2 + max|vy|^2 of every vx^2 + vy^2 (rounding is monotonic); a NaN
    # makes its extremes NaN and the test false. Otherwise the per-car tests below.
    # (block: the batch read's (4, n) array of st's rows, reduced in two calls: World.block_of)
    (x0, x1), (y0, y1), (u0, u1), (w0, w1) = remember(st.x, st.y, st.vx, st.vy, block=block)
    u, w = max(-u0, u1), max(-w0, w1)
    if math.isfinite(x0 + x1 + y0 + y1) and u * u + w * w <= max_speed * max_speed:
        return
    speed2 = st.vx * st.vx + st.vy * st.vy
    total = float(st.x.sum() + st.y.sum())
    if math.isfinite(total) and float(speed2.max(initial=0.0)) <= max_speed * max_speed:
        return
    bad = ~(np.isfinite(st.x) & np.isfinite(st.y) & np.isfinite(st.vx) & np.isfinite(st.vy))
    if bad.any():
        raise SimulationFault(tick, f"non-finite state of cars {ids[bad][:10].tolist()}")
    fast = np.hypot(st.vx, st.vy) > max_speed
    if fast.any():
        raise SimulationFault(tick, f"cars {ids[fast][:10].tolist()} exceed {max_speed:g} m/s")


def _world(scn: Scenario, init: InitialState, fleet: Fleet | None, top_speed_mps: float) -> tuple[World, float, float]:
    """The engine's world of a run, and the stretch of road ``(y_lo, y_hi)`` built for it: from behind the
    last car to ahead of the leader's whole travel at the top speed, with :data:`ROAD_MARGIN_M` each side."""
    empty = init.y.size == 0  # an open road may start empty; its road runs to its exit at least
    y_lo = (0.0 if empty else float(init.y.min())) - ROAD_MARGIN_M
    y_hi = (max(0.0 if empty else float(init.y.max()), init.leader_y, scn.road.length_m or 0.0)
            + top_speed_mps * scn.time.duration_s + ROAD_MARGIN_M)
    sizes = ((scn.car.length_m, scn.car.width_m, scn.car.mass_kg) if fleet is None
             else (fleet.length_m, fleet.width_m, fleet.mass_kg))
    if scn.road.is_ring:  # a periodic road: y in [0, L), contacts across the seam (docs/rings.md)
        world = RingWorld(init.x, init.y, init.vx, init.vy, ring_length_m=scn.road.ring_length_m,
                          car_length_m=sizes[0], car_width_m=sizes[1], mass_kg=sizes[2], road_width_m=scn.road.width_m)
        return world, 0.0, scn.road.ring_length_m
    world = World(init.x, init.y, init.vx, init.vy, car_length_m=sizes[0], car_width_m=sizes[1], mass_kg=sizes[2],
                  road_width_m=scn.road.width_m, y_min_m=y_lo, y_max_m=y_hi)
    return world, y_lo, y_hi


class Pipeline:
    """The tick pipeline of one run of a scenario, assembled once and stepped tick by tick.

    ``Pipeline(scn, recorder, observers=...)`` builds the world, the traffic
    (events, obstacles, road, switch log) and the node arrays; :meth:`tick`
    runs one tick as its stages and says whether the run goes on;
    :meth:`tick_to_end` ticks to the end and returns the :class:`RunOutcome`, never
    raising for faults or interrupts (the outcome's ``status`` says how it
    ended, and the recorder has everything up to then).
    """

    def __init__(self, scn: Scenario, recorder: Recorder | None = None, *, observers: Sequence[Observer] = (),
                 max_ticks: int | None = None, progress: Callable[[int, int], None] | None = None,
                 law_y: ResolvedLaw | Callable | str | None = None, law_x: ResolvedLaw | Callable | str | None = None,
                 trust_code: bool = False):
        self.scn = scn
        # The law of each axis (sandbox.run.laws): the scenario's laws.<axis>.model unless given here (a law
        # the scenario names by import path is imported only with trust_code).
        self.law_y = as_law(law_y, scn.laws.y, "y", trust_code=trust_code)
        self.law_x = as_law(law_x, scn.laws.x, "x", trust_code=trust_code)
        self.recorder = recorder or NullRecorder()
        self.observers = list(observers)
        # A stop request interrupts a user's law at once (InterruptGuard.immediate): it may never return.
        self.interrupt = next((ob for ob in self.observers if isinstance(ob, InterruptGuard)), None)
        self.progress = progress
        self.init = init = initial_state(scn, np.random.default_rng(scn.seed))
        self.ids = init.ids
        n = self.n = init.ids.shape[0]
        self.dt = scn.time.dt_s
        self.ticks = scn.time.ticks if max_ticks is None else min(max_ticks, scn.time.ticks)
        top_speed = Traffic.top_speed_mps(scn.leader, scn.events)
        self.max_speed = max(50.0, 20.0 * (top_speed + 1.0))
        # Vehicle classes (None: every body car:'s size and mass, no limits, exactly as before classes).
        self.fleet = fleet = fleet_for(scn)
        self.world, y_lo, y_hi = _world(scn, init, fleet, top_speed)
        self.y_lo, self.y_hi = y_lo, y_hi  # (an open road rebuilds its traffic arrays on this stretch)
        # The laws see each car's body length (LawInput.lengths_m) with classes, car.length_m without.
        self.lengths_m = None if fleet is None else np.asarray(fleet.length_m, dtype=float)
        self.no_reverse = ReverseLog(self.recorder)
        # An open road (road.length_m): demand, the exit, head cars with virtual leaders (sandbox.run.open_road).
        self.open = (OpenRoad(scn, init.ids, init.x_f, self.recorder, fleet, self.world)
                     if scn.road.length_m is not None else None)
        self._open_sensed: tuple | None = None  # (cone sensing, layout, with virtual leaders): reused while it is
        # (an open road clips at the class limits itself, per row of its changing fleet: OpenRoad.saturate)
        self.saturation = (SaturationLog(fleet, init.ids, self.recorder, scn.time.record_every)
                           if fleet is not None and fleet.limited and self.open is None else None)
        self.lane_drop = LaneDrop(scn) if LaneDrop.needed(scn) else None  # a narrowing ends a slot
        n_obst = Traffic.obstacle_count(scn.obstacles, scn.events)
        self.layout = layout = NodeLayout(n, n_obst) if self.open is None else open_layout(n, n_obst)
        self.ring_m = scn.road.ring_length_m  # a ring's length (None: a straight road)
        if self.ring_m is not None:
            self.layout = layout = ring_layout(n, n_obst)
        self.nodes = NodeValues(layout, init.x_f, scn.road.width_m, scn.laws.x.g_m)
        self.traffic = Traffic(scn, init.ids, layout, self.world, self.nodes, self.recorder, y_lo, y_hi)
        self.params = sensing_params(scn)
        self.cache = SensingCache()
        self.fixed = FixedGraphs(scn.graphs, scn.laws.W, init.ids, layout) if FixedGraphs.needed(scn.graphs) else None
        self.impulse = RotatingImpulse(scn.impulses, self.dt, layout) if scn.impulses is not None else None
        # Cars that ignore the law (scenario cars[].ignores_law) get no control force.
        self.ignores_law = (np.array([c.ignores_law for c in sorted(scn.cars, key=lambda c: c.id)], dtype=bool)
                            if scn.cars else np.zeros(n, dtype=bool))
        self.v0 = scn.leader.speed_mps
        self.leader_y = init.leader_y
        self.tick_index = 0
        self.state = self.world.read()
        self.state_tick = 0
        self.sensed: Sensed | None = None
        self.prev_y, self.prev_x = empty_graph(), empty_graph()
        self.changed_y = self.changed_x = False
        self.C = np.zeros(n)
        self.ay = self.ax = np.zeros(n)
        self.new_contacts: tuple = ()
        self.contacts: list[dict] = []
        self.contacts_begun = {"car_car": 0, "car_wall": 0, "car_obstacle": 0}
        self.errors = theory_errors(init.x, init.y, init.vx, init.vy, np.ones(n, dtype=np.int64), self.leader_y,
                                    self.v0, init.x_f, self.traffic.left_x, scn.laws.y.g_m, scn.laws.x.g_m,
                                    scn.laws.W)
        self.recorded_tick = -1
        self.fleet_changed = False
        self.stage_s = dict.fromkeys(STAGES, 0.0)
        self.observer_s = [0.0] * len(self.observers)
        """Seconds inside each observer's ``on_tick`` (part of ``observe``), reported as ``observe/<class>``."""
        self.levels = LevelCount(start=0, end=0, changes=0, fewest=0, most=0)
        # Delays: reaction (own state included) and neighbour-only, in ticks (scn.delays), and their ring buffer.
        self.delays = scn.delays
        self.history = NodeHistory.for_delays(self.delays, layout.size,
                                              self.law_y.is_consensus and self.law_x.is_consensus)
        # Sensor noise and dropouts (sandbox.run.sensor_noise): None, the decide stage is exactly as without.
        self.measurement = Measurement.for_run(scn, self.law_y, self.law_x, n)

    @property
    def t_s(self) -> float:
        """Simulated time of the tick being stepped [s]."""
        return self.tick_index * self.dt

    # -- the tick -----------------------------------------------------------

    def _timed(self, name: str, stage: Callable[[], None]) -> None:
        t0 = time.perf_counter()
        stage()
        self.stage_s[name] += time.perf_counter() - t0

    def tick(self) -> bool:
        """One tick as its stages; False once the last tick was recorded (the run is over)."""
        if not self.perceive():
            return False
        self._timed("decide", self.decide)
        self.advance()
        return True

    def perceive(self) -> bool:
        """The first half of a tick, up to what the laws see: snapshot, sense, graphs, observe, record;
        False on the last tick (it is recorded and nothing is decided)."""
        timed = self._timed
        timed("snapshot", self.snapshot)
        timed("sense", self.sense)
        timed("graphs", self.graphs)
        if self.observers:
            timed("observe", self.observe)
        last = self.tick_index >= self.ticks
        if self.tick_index % self.scn.time.record_every == 0 or last:
            timed("record", self.record)
        if self.progress is not None and self.tick_index % 500 == 0:
            self.progress(self.tick_index, self.ticks)
        return not last

    def advance(self) -> None:
        """The second half of a tick once its commands are decided: act, and the next tick."""
        self._timed("act", self.act)
        self.tick_index += 1

    def snapshot(self) -> None:
        """Read every body in one batched call; a non-finite or impossible state is a fault."""
        # (an open road's fleet change has just read the bodies, and nothing moved since: OpenRoad.state_after)
        cur = self.world.read() if self.open is None or self.open.state_after is None else self.open.state_after
        _check_finite(self.tick_index, self.ids, cur, self.max_speed, self.world.block_of(cur))
        self.state, self.state_tick = cur, self.tick_index
        tick_memo.begin(cur.x, cur.y)  # (sensing and the observers share their displacement tests: nothing writes cur)

    def sense(self) -> None:
        """Fire the events due (before anyone senses), then the cone queries of every car."""
        tick, st, traffic = self.tick_index, self.state, self.traffic
        if traffic.due(tick):
            traffic.before_sense(tick, self.t_s, st, self.leader_y, self.prev_y)
            self.v0 = traffic.v0
        if self.ring_m is not None:
            self.sensed = sense_ring(st.x, st.y, traffic.left_x, traffic.right_x, self.layout, self.params,
                                     self.ring_m)
        elif self.open is None:
            self.sensed = sense(st.x, st.y, traffic.left_x, traffic.right_x, self.layout, self.params, self.cache)
        else:
            self._sense_open()

    def _sense_open(self) -> None:
        """Sensing on an open road: the cache follows the ids; each head follows its own virtual leader."""
        st, traffic = self.state, self.traffic
        ramps = self.open.ramps
        sensed = sense(st.x, st.y, traffic.left_x, traffic.right_x, self.layout, self.params, self.cache,
                       ids=self.ids, occluders=None if ramps is None else ramps.occluders)
        last = self._open_sensed
        if last is not None and last[0] is sensed and last[1] == self.layout:  # reused sensing: same leaders
            self.sensed = last[2]
        else:
            self.sensed = with_virtual_leaders(sensed, self.layout, self.law_y.is_consensus)
            self._open_sensed = (sensed, self.layout, self.sensed)
        if self.lane_drop is not None:
            self.sensed = self.lane_drop.graph(self.sensed, self.layout, self.ids, st, self.nodes.xf, traffic.left_x,
                                               traffic.g_y, self.open)

    def graphs(self) -> None:
        """Fixed graphs and obstacles replace or join the cone rule; switches are logged; node values and C."""
        tick, t_s, st, traffic = self.tick_index, self.t_s, self.state, self.traffic
        sensed = self.sensed
        if self.fixed is not None:  # scenario graphs: replace the cone rule on that axis
            sensed = self.fixed.apply(sensed, st.x)
        if traffic.obstacles_on:
            sensed = traffic.with_obstacles(tick, t_s, sensed, st)
        self.changed_y = not sensed.y.same_edges(self.prev_y)
        self.changed_x = not sensed.x.same_edges(self.prev_x)
        logged = tick > 0 and not self.fleet_changed  # after an entry or exit the node indices differ
        if logged and self.changed_y:
            traffic.switched(tick, t_s, "y", self.prev_y, sensed.y)
        if logged and self.changed_x:
            traffic.switched(tick, t_s, "x", self.prev_x, sensed.x, self.cache.x_switch)
        self.fleet_changed = False
        self.prev_y, self.prev_x = sensed.y, sensed.x
        self.sensed = sensed
        if sensed.n_levels != self.levels.end:
            self._levels_changed(tick, t_s, sensed.n_levels)
        self.nodes.fill(st, sensed, self.leader_y, self.v0)
        if self.ring_m is not None:
            nodes = self.nodes
            fill_ghosts(nodes.x, nodes.y, nodes.vx, nodes.vy, self.layout, st.x, st.y, st.vx, st.vy, self.ring_m)
        if self.open is not None:
            fill_virtual_leaders(self.nodes.x, self.nodes.y, self.nodes.vy, self.layout, st.x, st.y, traffic.g_y,
                                 self.scn.laws.W, self.v0)
            if self.lane_drop is not None:
                self.lane_drop.fill(self.nodes, self.layout)
        if self.impulse is not None:  # scenario impulses: g_y jumps computed from this state
            self.impulse.apply(tick, sensed.y, self.nodes.y, traffic.g_y)
        traffic.fill_boundary(sensed)
        self.C = traffic.formation_term(tick, sensed.x, self.cache.x_switch)

    def _levels_changed(self, tick: int, t_s: float, n_levels: int) -> None:
        """The number of levels (A4) changed: an event, and the run's level record follows."""
        lv = self.levels
        if lv.end == 0:
            self.levels = LevelCount(start=n_levels, end=n_levels, changes=0, fewest=n_levels, most=n_levels)
            return
        self.recorder.event(tick, t_s, f"levels: {lv.end} -> {n_levels} ({self.params.level_rule} rule)", "INFO")
        self.levels = lv._replace(end=n_levels, changes=lv.changes + 1, fewest=min(lv.fewest, n_levels),
                                  most=max(lv.most, n_levels))

    def view(self) -> TickView:
        nodes, traffic = self.nodes, self.traffic
        return TickView(tick=self.tick_index, t_s=self.t_s, ids=self.ids, state=self.state, sensed=self.sensed,
                        node_x=nodes.x, node_y=nodes.y, node_vx=nodes.vx, node_vy=nodes.vy, node_xf=nodes.xf,
                        leader_y=self.leader_y, leader_vy=self.v0, layout=self.layout, y_changed=self.changed_y,
                        x_changed=self.changed_x, g_y=traffic.g_y, g_x=traffic.g_x, C=self.C,
                        external=traffic.external, world=self.world, new_contacts=self.new_contacts,
                        contacts_begun=self.contacts_begun, last=self.tick_index >= self.ticks,
                        **self._open_classes())

    def _open_classes(self) -> dict:
        """An open road's per-car classes for the observers (its detectors count per class)."""
        op = self.open
        if op is None:
            return {}
        return {"vehicle_class": op.row_class, "class_names": op.names, "class_lengths_m": op._col["length_m"]}

    def observe(self) -> None:
        """Observers (guards, theory) see the tick; they never change it."""
        view = self.view()
        spent = self.observer_s
        clock = time.perf_counter
        for i, ob in enumerate(self.observers):
            t0 = clock()
            ob.on_tick(view)
            spent[i] += clock() - t0

    def _spacing_g_y(self) -> np.ndarray:
        """The g_y the spacing errors are measured against: the one in force, plus ``W'_i v0 tau`` with a
        neighbour-only delay (every level gap ``g_y/W + v0 tau``, :func:`sandbox.model.metrics.delayed_spacing_targets`)."""
        lay = self.layout
        return delayed_spacing_targets(self.traffic.g_y, self.sensed.y, lay.n_cars, lay.size - lay.n_obstacles,
                                       self.v0, self.delays.sensing_s)

    def _frame(self, changed: bool) -> Frame:
        st, sensed, traffic = self.state, self.sensed, self.traffic
        laws = self.scn.laws
        g_y = self._spacing_g_y()
        self.errors = theory_errors(st.x, st.y, st.vx, st.vy, sensed.levels, self.leader_y, self.v0, traffic.x_f,
                                    traffic.left_x, g_y, traffic.g_x, laws.W)
        if self.open is not None:  # one leader's level gaps mean nothing on an open road (heads per component)
            self.errors = self.errors._replace(max_level_gap_error_m=math.nan, max_same_level_spread_m=math.nan)
        if self.ring_m is not None:  # no leader, no levels: gaps against L/N, speeds against the mean
            self.errors = ring_errors(st.x, st.y, st.vx, st.vy, traffic.x_f, traffic.left_x, traffic.g_x,
                                      self.ring_m)
        return Frame(tick=self.state_tick, t_s=self.state_tick * self.dt, ids=self.ids, state=st, levels=sensed.levels,
                     leader_y=self.leader_y, leader_vy=self.v0, node_x=self.nodes.x, node_y=self.nodes.y,
                     y_graph=sensed.y, x_graph=sensed.x, graphs_changed=changed, errors=self.errors,
                     n_levels=sensed.n_levels,
                     # The same inputs as theory_errors above (laneless inspect recomputes).
                     x_f=traffic.x_f.copy(), g_y=np.array(g_y, dtype=float), g_x=traffic.g_x.copy(),
                     left_x=traffic.left_x.copy(), obstacles=traffic.active_obstacles(), **self._open_bodies())

    def _open_bodies(self) -> dict:
        """An open road's per-car class names and half sizes for the recorder (several classes only)."""
        op = self.open
        if op is None or len(op.names) < 2:
            return {}
        k = op.row_class
        return {"classes": tuple(op.names[i] for i in k.tolist()),
                "half_sizes": np.column_stack((op._col["width_m"][k], op._col["length_m"][k])) / 2}

    def record(self) -> None:
        """Errors against the targets in force, per-event tracking, and the recorder's frame."""
        tick = self.tick_index
        frame = self._frame(self.changed_y or self.changed_x or tick == 0)
        self.traffic.track(self.t_s, self.sensed, self.state)
        self.recorder.frame(frame)
        self.recorded_tick = tick

    def decide(self) -> None:
        """Both laws for the whole formation from this one snapshot (by default eq. (2) and eq. (4)), then
        the class limits (:meth:`propose`, :meth:`commit`)."""
        self.commit(*self.propose())

    def propose(self) -> tuple[np.ndarray, np.ndarray]:
        """What the laws command this tick, ``(ay, ax)`` per car, before the class limits (cars that ignore the
        law and lane changers' scripted commands included)."""
        nodes, st, sensed = self.nodes, self.state, self.sensed
        ly, lx = self.law_y, self.law_x
        meas = self.measurement
        # What the cars measure: the nominal graphs, or with dropouts this tick's kept edges (and C with them).
        gy, gx, C = sensed.y, sensed.x, self.C
        if meas is not None:
            gy, gx, C = meas.graphs(gy, gx, C, nodes.xf)
        if self.history is not None:
            ay, ax = self._delayed_commands(gy, gx, C)
        else:
            # (the built-in laws the kernels cover, straight from them: the general path's very arrays; the others,
            # or where a kernel declines, through their LawInputs)
            ay, ax = compiled_commands(ly, lx, gy, gx, C, (nodes.x, nodes.y, nodes.vx, nodes.vy), (st.y, st.vy),
                                       self.traffic.g_y, self.traffic.g_x, self.ids.shape[0], self.scn.car.length_m,
                                       self.lengths_m)
            if ay is None or ax is None:
                iy, ix = self._law_inputs(gy, gx, C, (st.x, st.y, st.vx, st.vy), self.leader_y,
                                          (nodes.x, nodes.y, nodes.vx, nodes.vy))
                ay = self._call_law(ly, iy) if ay is None else ay
                ax = self._call_law(lx, ix) if ax is None else ax
        if meas is not None:  # noisy measurements of every in-neighbour, whatever their age
            ay, ax = meas.noisy(ay, ax, gy, gx)
        if self.ignores_law.any():
            ay, ax = np.where(self.ignores_law, 0.0, ay), np.where(self.ignores_law, 0.0, ax)
        self.traffic.drive(self.t_s, self.state, self.leader_y, ax, ay)
        if self.open is not None and self.open.ramps is not None:  # a merging car with no gap yields
            ay = self.open.ramps.yield_to(self.ids, ay, self.state)
        return ay, ax

    def commit(self, ay: np.ndarray, ax: np.ndarray) -> None:
        """The commands of this tick, clipped at the class limits (:mod:`sandbox.run.saturation`): the same
        clip for a law's command and for one given from outside (:mod:`sandbox.gym`'s agent)."""
        if self.saturation is not None:
            ax, ay = self.saturation.apply(self.tick_index, self.t_s, ax, ay)
        elif self.open is not None and self.open.limited:
            ax, ay = self.open.saturate(ax, ay)
        self.ay, self.ax = ay, ax

    def _law_inputs(self, gy: Graph, gx: Graph, C: np.ndarray, cars: tuple, leader_y: float,
                    nodes: tuple) -> tuple[LawInput, LawInput]:
        """What the Y and X laws see this tick: the graphs and C the cars measure, the cars' ``(x, y, vx, vy)``,
        the leader's y and the node arrays ``(x, y, vx, vy)`` (now, or as long ago as the reaction delay)."""
        traffic, car = self.traffic, self.scn.car
        x, y, vx, vy = cars
        node_x, node_y, node_vx, node_vy = nodes
        seen = dict(t_s=self.t_s, dt_s=self.dt, ids=self.ids, x_m=x, y_m=y, vx_mps=vx, vy_mps=vy, leader_y_m=leader_y,
                    leader_vy_mps=self.v0, layout=self.layout, node_x_m=node_x, node_y_m=node_y,
                    node_vx_mps=node_vx, node_vy_mps=node_vy, levels=self.sensed.levels, x_f=traffic.x_f,
                    g_y_m=traffic.g_y, g_x_m=traffic.g_x, C=C, W=self.scn.laws.W, car_length_m=car.length_m,
                    car_width_m=car.width_m, lengths_m=self.lengths_m)
        return law_input_pair(gy, gx, seen)  # (the same two LawInputs, without the dataclass __init__)

    def _delayed_commands(self, gy: Graph | None = None, gx: Graph | None = None,
                          C: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Both laws on the node arrays from the ring buffer, on the graphs ``gy``, ``gx`` and the ``C``
        the cars measure this tick (default: the sensed ones and the tick's C).

        Stages: (1) push this tick's node values; (2) the laws see the nodes of ``delays.reaction_ticks``
        ago, the own car's included (the graph, targets and C are this tick's); (3) with a
        neighbour-only delay, the consensus laws' Laplacian terms take the sources' values from
        ``delays.sensing_ticks`` further back (``-(W_i s_i - sum_j w_ij s_j(t - tau))``). Sensor noise
        (:class:`Measurement`) is added by the caller, on whatever age of value was measured.
        """
        hist, lay, sensed, delays = self.history, self.layout, self.sensed, self.delays
        gy = sensed.y if gy is None else gy
        gx = sensed.x if gx is None else gx
        C = self.C if C is None else C
        hist.push(self.nodes)
        own = hist.ago(delays.reaction_ticks)
        cars = lay.cars
        iy, ix = self._law_inputs(gy, gx, C, (own[0, cars], own[1, cars], own[2, cars], own[3, cars]),
                                  float(own[1, lay.leader]), (own[0], own[1], own[2], own[3]))
        ly, lx = self.law_y, self.law_x
        if not delays.sensing_ticks:
            return self._call_law(ly, iy), self._call_law(lx, ix)
        old = hist.ago(delays.depth)
        return (consensus_y_neighbour_delayed(iy, ly.params, old[1], old[3]),
                consensus_x_neighbour_delayed(ix, lx.params, old[0], old[2]))

    def _call_law(self, law: ResolvedLaw, inp: LawInput) -> np.ndarray:
        """One axis's command from its law, at this tick (:func:`sandbox.run.law_call.call_law`: a user's law's
        exceptions and bad outputs are a :class:`~sandbox.run.records.LawFault`)."""
        return call_law(law, inp, self.tick_index, self.t_s, self.interrupt)

    def act(self) -> None:
        """The only writer: forces over the substeps of the physics step, the leader moves, contacts drain."""
        self._never_reverse()
        self.world.step(self.ax, self.ay, self.dt, self.scn.time.substeps)
        self.leader_y += self.v0 * self.dt
        self.new_contacts = tuple(self.world.drain_contacts())
        nxt = self.tick_index + 1
        for c in self.new_contacts:
            self.contacts_begun[c.kind] += 1
            other = "wall" if c.kind == "car_wall" else (f"O{c.b}" if c.kind == "car_obstacle" else self._car_of(c.b))
            self.contacts.append({"tick": nxt, "t_s": nxt * self.dt, "kind": c.kind, "a": self._car_of(c.a),
                                  "b": other, "impulse_Ns": c.impulse})
            self.recorder.event(nxt, nxt * self.dt, f"contact {c.kind}: car {self._car_of(c.a)} and {other} "
                                f"(impulse {c.impulse:.3g} N s)", "WARN")
        if self.open is not None:
            self._open_road_change(nxt)

    def _car_of(self, world_id: int) -> int:
        """The car id of a world id (a contact names world ids: the rows while the fleet has not changed)."""
        if self.open is None:
            return int(self.ids[world_id])
        return int(self.open.car_ids(np.array([world_id]))[0])

    def _open_road_change(self, tick: int) -> None:
        """Exits and entries after the step (:meth:`sandbox.run.open_road.OpenRoad.change`); the per-car
        structures follow the new fleet when it changed."""
        if self.open.change(tick * self.dt, self.world):
            self._follow_fleet()
        if self.open.ramps is not None and self.open.ramps.retargeted:  # ramps' lateral targets (set_x_f-like)
            cids, xf = zip(*self.open.ramps.retargeted)
            rows = np.searchsorted(self.ids, np.asarray(cids, dtype=np.int64))
            self.traffic.x_f[rows] = xf
            self.traffic.runner.c_dirty[rows] = True

    def _follow_fleet(self) -> None:
        """Every per-car structure follows the new fleet in place (nothing is rebuilt): the ids (the kept rows,
        then the entered cars, whose ids are the highest), the layout (a tuple of four numbers), the node
        values and the traffic's per-car arrays (views of buffers with room to spare), the classes; C and
        the commands are this tick's, recomputed before they are used."""
        op = self.open
        ids = np.concatenate((self.ids[op.kept_rows], op.new_ids))
        n = self.n = ids.shape[0]
        self.ids = ids
        old, self.layout = self.layout, (layout := open_layout(n, self.layout.n_obstacles))
        k = op.kept_rows.shape[0]  # each staying car keeps its x_f (an event or a merge may have set it)
        self.nodes.follow(layout, np.concatenate((self.nodes.xf[: old.n_cars][op.kept_rows], op.row_xf[k:])))
        if self.history is not None:  # the delays' ring buffer: every age at the new node indices
            self.history.follow(old, layout, op.kept_rows)
        if self.measurement is not None:  # noise and dropouts: per edge, drawn each tick; only n follows
            self.measurement.n = n
        t_s = self.tick_index * self.dt  # (called in act: the fleet of the next tick)
        for text, level in self.traffic.follow(ids, layout, self.nodes):  # events, obstacles and walls stay
            self.recorder.event(self.tick_index + 1, t_s + self.dt, text, level)
        if self.fleet is not None or len(op.classes) > 1 or op.limited:
            self.fleet = op.fleet_rows()
            self.lengths_m = self.fleet.length_m
        self.C = np.zeros(n)
        self.ay = self.ax = np.zeros(n)
        self.ignores_law = np.zeros(n, dtype=bool)
        self.fleet_changed = True

    def _never_reverse(self) -> None:
        """No car's speed along the road goes below zero over the control period (:mod:`sandbox.run.no_reverse`)."""
        ay, dt = self.ay, self.dt
        # ReverseLog.apply's first test (no car near zero speed: it returns ay as it is), with the snapshot's
        # smallest vy remembered (sandbox.model.extremes): the same float sum, one reduction fewer, no call.
        if dt > 0 and ay.shape[0] and extremes(self.state.vy)[0] + float(_MIN(ay)) * dt > 0.0:
            return
        self.ay = self.no_reverse.apply(self.tick_index, self.t_s, self.ids, ay, self.state.vy, dt)

    # -- the whole run --------------------------------------------------------

    def tick_to_end(self) -> RunOutcome:
        """Tick to the end; a fault or an interrupt ends the run with that status, never an exception."""
        status, message = "completed", ""
        start = time.perf_counter()
        try:
            with setup_frozen():
                while self.tick():
                    pass
        except SimulationFault as exc:
            status, message = "fault", str(exc)
            self.recorder.event(self.tick_index, self.t_s, f"run stopped: {exc}", "ERROR")
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at tick {self.tick_index}"
            self.recorder.event(self.tick_index, self.t_s, f"run interrupted at tick {self.tick_index}", "WARN")
        if status != "completed":
            self.record_last_state()
        return self.outcome(status, message, time.perf_counter() - start)

    def record_last_state(self) -> None:
        """The recording ends on the last good state, not on the last recorded frame before it."""
        if self.sensed is None or self.state_tick <= self.recorded_tick:
            return
        try:
            self.recorder.frame(self._frame(True))
        except Exception as exc:  # noqa: BLE001 - never mask how the run ended
            self.recorder.event(self.state_tick, self.state_tick * self.dt,
                                f"could not record the final state: {exc}", "ERROR")

    def _vehicles(self) -> dict:
        """The summary's ``vehicles`` section (:func:`sandbox.run.summary.vehicles_section`)."""
        per_class = None
        if self.sensed is not None:
            st, traffic = self.state, self.traffic
            per_class = class_errors(self.fleet, st.x, st.y, st.vx, st.vy, self.sensed.levels, self.leader_y, self.v0,
                                     traffic.x_f, traffic.left_x, self._spacing_g_y(), traffic.g_x, self.scn.laws.W)
        return vehicles_section(self.fleet, self.ids, self.scn.vehicle_classes, per_class,
                                self.saturation.summary() if self.saturation is not None else None)

    def outcome(self, status: str, message: str, wall_s: float) -> RunOutcome:
        """How the run ended (or stands: ``status`` "running"), with the summary's sections
        (:mod:`sandbox.run.summary`)."""
        tick = self.tick_index
        levels = self.sensed.levels if self.sensed is not None else np.ones(self.n, dtype=np.int64)
        extras = run_extras(self.scn, self.levels, self.params.level_rule, self.traffic.summary(), self.observers,
                            self._vehicles() if self.fleet is not None and self.open is None else None,
                            self.measurement.summary() if self.measurement is not None else None)
        extras["no_reverse"] = self.no_reverse.summary()
        if self.open is not None:
            extras.update(self.open.summary(tick * self.dt, self.n))
            if self.lane_drop is not None:
                extras["lane_drop"] = self.lane_drop.summary()
        return RunOutcome(
            extras=extras, scenario=self.scn, seed=self.scn.seed, status=status, message=message, ticks=tick,
            sim_time_s=tick * self.dt, ids=self.ids, state=self.state, x_f=self.traffic.x_f.copy(), levels=levels,
            leader_y=float(self.leader_y), leader_vy=self.v0, y_graph=self.prev_y, x_graph=self.prev_x,
            layout=self.layout, errors=self.errors, collisions=dict(self.contacts_begun), contacts=self.contacts,
            switches=self.traffic.switch_log.summary(), wall_s=wall_s,
            stage_s=stage_seconds(self.stage_s, self.cache.graph_s, self.observers, self.observer_s),
            switch_log=self.traffic.switch_log,
        )


def simulate(scn: Scenario, recorder: Recorder | None = None, *, progress: Callable[[int, int], None] | None = None,
             max_ticks: int | None = None, observers: Sequence[Observer] = (), trust_code: bool = False) -> RunOutcome:
    """Run a scenario to its end (or ``max_ticks``): ``Pipeline(...).tick_to_end()``, no law override
    (``trust_code``: import the laws the scenario names by ``package.module:function``);
    :func:`sandbox.run.api.run_scenario` is the same with the API's scenario loading and laws."""
    return Pipeline(scn, recorder, observers=observers, max_ticks=max_ticks, progress=progress,
                    trust_code=trust_code).tick_to_end()
