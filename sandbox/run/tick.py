"""Orchestration: the tick loop that joins sensing, the laws, pymunk and a recorder.

One tick is one consistent instant (see the house style):

  snapshot every car -> sense (read-only) -> build both influence graphs ->
  decide (pure laws, whole formation at once) -> apply forces and step the
  physics -> drain contact events -> record plain values.

A law never sees another car's command from the same tick. The recorder is
any object with ``frame``, ``event`` and ``close`` (see :class:`NullRecorder`);
this module never imports rerun.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from sandbox.engine.world import World
from sandbox.model.fixed_graphs import FixedGraphs, RotatingImpulse
from sandbox.model.graphs import Graph, NodeLayout, empty_graph
from sandbox.model.laws import x_acceleration, y_acceleration
from sandbox.model.metrics import TheoryErrors, theory_errors
from sandbox.model.sensing import Sensed, SensingCache, SensingParams, sense
from sandbox.model.state import Frame, WorldState
from sandbox.run.traffic import Traffic
from sandbox.spec.scenario import Scenario

__all__ = [
    "Frame",
    "InitialState",
    "NullRecorder",
    "Recorder",
    "Observer",
    "RunOutcome",
    "SimulationFault",
    "TickView",
    "initial_state",
    "simulate",
]

STAGES = ("sense", "graph", "law", "physics", "contacts", "metrics", "record")


class SimulationFault(RuntimeError):
    """The state became non-finite or physically impossible; names tick and cars."""

    def __init__(self, tick: int, message: str):
        self.tick = tick
        super().__init__(f"tick {tick}: {message}")


class InitialState(NamedTuple):
    ids: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    x_f: np.ndarray
    leader_y: float


def initial_state(scn: Scenario, rng: np.random.Generator) -> InitialState:
    """Cars in ascending id order; a formation is placed at its equilibrium slots
    (level gap g_y/W, lateral x = g_x x_f) and then perturbed with ``rng``.

    Formation ids are the paper's node numbers (Section VII): level l's
    boundary node is (l-1)(per_level+1)+1 and its cars the next per_level
    numbers, counting away from the left wall.
    """
    gap = scn.laws.y.g_m / scn.laws.W
    v0 = scn.leader.speed_mps
    if scn.formation is not None:
        f = scn.formation
        ids, xs, ys, xfs = [], [], [], []
        for lvl in range(1, f.levels + 1):
            row = f.x_f[lvl - 1]
            order = np.argsort(row, kind="stable")
            for rank, j in enumerate(order):
                ids.append((lvl - 1) * (f.per_level + 1) + 2 + rank)
                xfs.append(row[j])
                xs.append(scn.laws.x.g_m * row[j])
                ys.append((f.levels - lvl) * gap + scn.car.length_m)
        n = len(ids)
        x = np.array(xs) + rng.uniform(-f.jitter_m, f.jitter_m, n)
        y = np.array(ys) + rng.uniform(-f.jitter_m, f.jitter_m, n)
        vx = rng.uniform(-f.jitter_mps, f.jitter_mps, n)
        vy = v0 + rng.uniform(-f.jitter_mps, f.jitter_mps, n)
        order = np.argsort(ids)
        ids_a = np.array(ids)[order]
        front = (f.levels - 1) * gap + scn.car.length_m
        leader_y = scn.leader.y_m if scn.leader.y_m is not None else front + gap
        return InitialState(ids_a, x[order], y[order], vx[order], vy[order], np.array(xfs)[order], leader_y)
    cars = sorted(scn.cars, key=lambda c: c.id)
    arr = lambda attr: np.array([getattr(c, attr) for c in cars], dtype=float)  # noqa: E731
    y = arr("y_m")
    leader_y = scn.leader.y_m if scn.leader.y_m is not None else float(y.max()) + gap
    return InitialState(np.array([c.id for c in cars]), arr("x_m"), y, arr("vx_mps"), arr("vy_mps"),
                        arr("x_f"), leader_y)


class TickView(NamedTuple):
    """What observers see every tick, after sensing and before the laws act."""

    tick: int
    t_s: float
    ids: np.ndarray
    state: WorldState
    sensed: Sensed
    node_x: np.ndarray
    node_y: np.ndarray
    node_vx: np.ndarray
    node_vy: np.ndarray
    node_xf: np.ndarray
    leader_y: float
    leader_vy: float
    layout: NodeLayout
    y_changed: bool
    x_changed: bool
    g_y: np.ndarray
    """Per-car longitudinal spacing constant in force this tick [m]."""
    g_x: np.ndarray
    """Per-car lateral spacing constant in force this tick [m]."""
    C: np.ndarray
    """The formation term of eq. (4) in force this tick (C = L x_f under 'recompute')."""
    external: np.ndarray
    """Cars driven as external inputs this tick (lane changes), as a bool mask."""
    world: World | None = None
    """The pymunk world, for read-only engine queries by guards (never write to it)."""
    new_contacts: tuple = ()
    """Contacts (world.Contact) that began in the physics step that led to this tick."""


class Observer(Protocol):
    """Watches a run tick by tick (theory monitors, reliability guards, ...).

    ``on_tick`` may log to the recorder it was built with, but must not change
    the simulation; ``summary()`` returns a dict merged into the run summary.
    """

    def on_tick(self, view: TickView) -> None: ...
    def summary(self) -> dict: ...


class Recorder(Protocol):
    def frame(self, frame: Frame) -> None: ...
    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None: ...
    def close(self) -> None: ...


class NullRecorder:
    """Records nothing (tests, benchmarks)."""

    def frame(self, frame: Frame) -> None:
        pass

    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None:
        pass

    def close(self) -> None:
        pass


@dataclass
class RunOutcome:
    scenario: Scenario
    seed: int
    status: str
    """completed, interrupted or fault."""
    message: str
    ticks: int
    sim_time_s: float
    ids: np.ndarray
    state: WorldState
    x_f: np.ndarray
    levels: np.ndarray
    leader_y: float
    leader_vy: float
    y_graph: Graph
    x_graph: Graph
    layout: NodeLayout
    errors: TheoryErrors
    collisions: dict
    contacts: list
    switches: dict
    wall_s: float
    stage_s: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    """Sections that observers add to the summary."""
    switch_log: object = None
    """Every graph switch of the run (:class:`sandbox.model.switches.SwitchLog`)."""

    @property
    def car_steps_per_s(self) -> float:
        return self.ids.shape[0] * self.ticks / self.wall_s if self.wall_s > 0 else 0.0

    def summary(self) -> dict:
        """The run summary (``--summary`` JSON)."""
        st = self.state
        cars = [
            {"id": int(i), "x_m": float(x), "y_m": float(y), "vx_mps": float(vx), "vy_mps": float(vy),
             "level": int(lv), "x_f": float(xf)}
            for i, x, y, vx, vy, lv, xf in zip(self.ids, st.x, st.y, st.vx, st.vy, self.levels, self.x_f)
        ]
        return {
            "scenario": self.scenario.name,
            "source": self.scenario.source,
            "overrides": {k: v for k, v in self.scenario.overrides},
            "seed": self.seed,
            "status": self.status,
            "message": self.message,
            "sim_time_s": self.sim_time_s,
            "ticks": self.ticks,
            "final": {"cars": cars, "leader": {"y_m": self.leader_y, "vy_mps": self.leader_vy}},
            "graphs": {
                "y": self.y_graph.triples(self.layout, self.ids),
                "x": self.x_graph.triples(self.layout, self.ids),
            },
            "collisions": dict(self.collisions),
            "switches": dict(self.switches),
            "theory": self.errors.as_dict(),
            **self.extras,
            "performance": {
                "wall_s": self.wall_s,
                "car_steps_per_s": self.car_steps_per_s,
                "stage_s": dict(self.stage_s),
            },
        }


def sensing_params(scn: Scenario) -> SensingParams:
    s = scn.sensing
    return SensingParams(s.y.cone_deg, s.y.range_m, s.x.cone_deg, s.x.range_m, s.level_tol_m,
                         scn.laws.W, scn.laws.split, scn.road.boundary)


def _check_finite(tick: int, ids: np.ndarray, st: WorldState, max_speed: float) -> None:
    speed2 = st.vx * st.vx + st.vy * st.vy
    total = float(st.x.sum() + st.y.sum() + speed2.sum())
    if math.isfinite(total) and float(speed2.max(initial=0.0)) <= max_speed * max_speed:
        return  # the common case costs four reductions
    bad = ~(np.isfinite(st.x) & np.isfinite(st.y) & np.isfinite(st.vx) & np.isfinite(st.vy))
    if bad.any():
        raise SimulationFault(tick, f"non-finite state of cars {ids[bad][:10].tolist()}")
    fast = np.hypot(st.vx, st.vy) > max_speed
    if fast.any():
        raise SimulationFault(tick, f"cars {ids[fast][:10].tolist()} exceed {max_speed:g} m/s")


class _Nodes:
    """Values of every node in the layout, refilled in place each tick."""

    def __init__(self, layout: NodeLayout, x_f: np.ndarray, road_width: float, g_x: float):
        size = layout.size
        self.layout = layout
        self.x = np.zeros(size)
        self.y = np.zeros(size)
        self.vx = np.zeros(size)
        self.vy = np.zeros(size)
        self.xf = np.zeros(size)
        n = layout.n_cars
        self.xf[:n] = x_f
        # Boundary cars: the left wall is x_f = 0; the right one sits at
        # x_f = width / g_x, so that L(x - g_x x_f) = 0 holds at both walls.
        self.xf[2 * n + 1: 3 * n + 1] = road_width / g_x if g_x > 0 else 0.0
        self.x[2 * n + 1: 3 * n + 1] = road_width

    def fill(self, st: WorldState, sensed: Sensed, leader_y: float, v0: float) -> None:
        lay = self.layout
        n = lay.n_cars
        self.x[:n], self.y[:n], self.vx[:n], self.vy[:n] = st.x, st.y, st.vx, st.vy
        self.y[lay.leader], self.vy[lay.leader] = leader_y, v0
        lv = np.arange(1, sensed.n_levels + 1)
        # B2 (ii): a boundary car has the y and y-speed of its level's left-most car.
        self.y[lay.boundary_left(lv)] = st.y[sensed.leftmost]
        self.vy[lay.boundary_left(lv)] = st.vy[sensed.leftmost]
        self.y[lay.boundary_right(lv)] = st.y[sensed.rightmost]
        self.vy[lay.boundary_right(lv)] = st.vy[sensed.rightmost]


def simulate(
    scn: Scenario,
    recorder: Recorder | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    max_ticks: int | None = None,
    observers: Sequence[Observer] = (),
) -> RunOutcome:
    """Run a scenario to its end (or ``max_ticks``); never raises for faults or
    interrupts: the outcome's ``status`` says how it ended, and the recorder
    has everything up to then."""
    recorder = recorder or NullRecorder()
    rng = np.random.default_rng(scn.seed)
    init = initial_state(scn, rng)
    n = init.ids.shape[0]
    traffic = Traffic(scn, init.ids)  # events, obstacles, road geometry, C policy, switch log
    layout = NodeLayout(n, traffic.n_obstacles)
    dt = scn.time.dt_s
    ticks = scn.time.ticks if max_ticks is None else min(max_ticks, scn.time.ticks)
    v0 = scn.leader.speed_mps
    travel = traffic.max_speed_mps() * scn.time.duration_s
    world = World(init.x, init.y, init.vx, init.vy,
                  car_length_m=scn.car.length_m, car_width_m=scn.car.width_m, mass_kg=scn.car.mass_kg,
                  road_width_m=scn.road.width_m, y_min_m=float(init.y.min()) - 200.0,
                  y_max_m=max(float(init.y.max()), init.leader_y) + travel + 200.0)
    params = sensing_params(scn)
    cache = SensingCache()
    fixed = FixedGraphs(scn, init.ids, layout) if FixedGraphs.needed(scn) else None
    impulse = RotatingImpulse(scn.impulses, dt, layout) if scn.impulses is not None else None
    nodes = _Nodes(layout, init.x_f, scn.road.width_m, scn.laws.x.g_m)
    y_lo, y_hi = float(init.y.min()) - 200.0, max(float(init.y.max()), init.leader_y) + travel + 200.0
    traffic.attach(layout, world, nodes, recorder, y_lo, y_hi)
    left_x, right_x = traffic.left_x, traffic.right_x
    ly, lx = scn.laws.y, scn.laws.x
    max_speed = max(50.0, 20.0 * (traffic.max_speed_mps() + 1.0))
    g_y, g_x, external = traffic.g_y, traffic.g_x, traffic.external
    stage = dict.fromkeys(STAGES, 0.0)
    collisions = {"car_car": 0, "car_wall": 0, "car_obstacle": 0}
    contacts: list[dict] = []
    prev_y, prev_x = empty_graph(), empty_graph()
    new_contacts: tuple = ()
    # Cars that ignore the law (scenario cars[].ignores_law) get no control force.
    ignores_law = np.array([c.ignores_law for c in sorted(scn.cars, key=lambda c: c.id)], dtype=bool) \
        if scn.cars else np.zeros(n, dtype=bool)
    leader_y = init.leader_y
    status, message = "completed", ""
    tick = 0
    st = world.read()
    sensed = None
    errors = theory_errors(st.x, st.y, st.vx, st.vy, np.ones(n, dtype=np.int64), leader_y, v0, init.x_f,
                           left_x, ly.g_m, lx.g_m, scn.laws.W)
    st_tick, recorded_tick = 0, -1
    start = time.perf_counter()
    try:
        for tick in range(ticks + 1):
            t0 = time.perf_counter()
            cur = world.read()
            _check_finite(tick, init.ids, cur, max_speed)
            st, st_tick = cur, tick
            if traffic.due(tick):
                traffic.before_sense(tick, tick * dt, st, leader_y, prev_y)
                v0 = traffic.v0
            sensed = sense(st.x, st.y, left_x, right_x, layout, params, cache)
            if fixed is not None:  # scenario graphs: replace the cone rule on that axis
                sensed = fixed.apply(sensed, st.x)
            if traffic.obstacles_on:
                sensed = traffic.with_obstacles(tick, tick * dt, sensed, st)
            changed_y = not sensed.y.same_edges(prev_y)
            changed_x = not sensed.x.same_edges(prev_x)
            if tick > 0 and changed_y:
                traffic.switched(tick, tick * dt, "y", prev_y, sensed.y)
            if tick > 0 and changed_x:
                traffic.switched(tick, tick * dt, "x", prev_x, sensed.x)
            prev_y, prev_x = sensed.y, sensed.x
            nodes.fill(st, sensed, leader_y, v0)
            if impulse is not None:  # scenario impulses: g_y jumps computed from this state
                impulse.apply(tick, sensed.y, nodes.y, g_y)
            t2 = time.perf_counter()
            stage["sense"] += t2 - t0
            traffic.fill_boundary(sensed)
            C = traffic.formation_term(tick, sensed.x)
            if observers:
                view = TickView(tick, tick * dt, init.ids, st, sensed, nodes.x, nodes.y, nodes.vx, nodes.vy,
                                nodes.xf, leader_y, v0, layout, changed_y, changed_x, g_y, g_x, C, external,
                                world, new_contacts)
                for ob in observers:
                    ob.on_tick(view)
                t2b = time.perf_counter()
                stage["observers"] = stage.get("observers", 0.0) + t2b - t2
                t2 = t2b
            last = tick == ticks
            if tick % scn.time.record_every == 0 or last:
                errors = theory_errors(st.x, st.y, st.vx, st.vy, sensed.levels, leader_y, v0, traffic.x_f,
                                       left_x, g_y, g_x, scn.laws.W)
                traffic.track(tick * dt, sensed, st)
                t3 = time.perf_counter()
                stage["metrics"] += t3 - t2
                recorder.frame(Frame(tick, tick * dt, init.ids, st, sensed.levels, leader_y, v0,
                                     nodes.x, nodes.y, sensed.y, sensed.x, changed_y or changed_x or tick == 0,
                                     errors, sensed.n_levels,
                                     # The same inputs as theory_errors above (laneless inspect recomputes).
                                     x_f=traffic.x_f.copy(), g_y=g_y.copy(), g_x=g_x.copy(), left_x=left_x.copy(),
                                     obstacles=traffic.active_obstacles()))
                recorded_tick = tick
                t2 = time.perf_counter()
                stage["record"] += t2 - t3
            if progress is not None and tick % 500 == 0:
                progress(tick, ticks)
            if last:
                break
            # Decide: both laws for the whole formation from this one snapshot.
            ay = y_acceleration(sensed.y, nodes.y, nodes.vy, n, ly.k, ly.b, g_y)
            ax = x_acceleration(sensed.x, nodes.x, nodes.vx, n, lx.k, lx.b, g_x, C)
            if ignores_law.any():
                ay, ax = np.where(ignores_law, 0.0, ay), np.where(ignores_law, 0.0, ax)
            traffic.drive(tick * dt, st, leader_y, ax, ay)
            t3 = time.perf_counter()
            stage["law"] += t3 - t2
            world.step(ax, ay, dt, scn.time.substeps)
            leader_y += v0 * dt
            t4 = time.perf_counter()
            stage["physics"] += t4 - t3
            new_contacts = tuple(world.drain_contacts())
            for c in new_contacts:
                collisions[c.kind] += 1
                other = "wall" if c.kind == "car_wall" else (
                    f"O{c.b}" if c.kind == "car_obstacle" else int(init.ids[c.b]))
                contacts.append({"tick": tick + 1, "t_s": (tick + 1) * dt, "kind": c.kind,
                                 "a": int(init.ids[c.a]), "b": other, "impulse_Ns": c.impulse})
                recorder.event(tick + 1, (tick + 1) * dt,
                               f"contact {c.kind}: car {int(init.ids[c.a])} and {other} "
                               f"(impulse {c.impulse:.3g} N s)", "WARN")
            stage["contacts"] += time.perf_counter() - t4
    except SimulationFault as exc:
        status, message = "fault", str(exc)
        recorder.event(tick, tick * dt, f"run stopped: {exc}", "ERROR")
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted at tick {tick}"
        recorder.event(tick, tick * dt, f"run interrupted at tick {tick}", "WARN")
    if status != "completed" and sensed is not None and st_tick > recorded_tick:
        # The recording ends on the last good state, not on the last recorded frame before it.
        try:
            errors = theory_errors(st.x, st.y, st.vx, st.vy, sensed.levels, leader_y, v0, traffic.x_f,
                                   left_x, g_y, g_x, scn.laws.W)
            recorder.frame(Frame(st_tick, st_tick * dt, init.ids, st, sensed.levels, leader_y, v0,
                                 nodes.x, nodes.y, sensed.y, sensed.x, True, errors, sensed.n_levels,
                                 x_f=traffic.x_f.copy(), g_y=g_y.copy(), g_x=g_x.copy(), left_x=left_x.copy(),
                                 obstacles=traffic.active_obstacles()))
        except Exception as exc:  # noqa: BLE001 - never mask how the run ended
            recorder.event(st_tick, st_tick * dt, f"could not record the final state: {exc}", "ERROR")
    wall = time.perf_counter() - start
    # Graph building happens inside sense(): report it as its own stage.
    stage["graph"] = cache.graph_s
    stage["sense"] -= cache.graph_s
    levels = sensed.levels if sensed is not None else np.ones(n, dtype=np.int64)
    extras: dict = traffic.summary()
    for ob in observers:
        extras.update(ob.summary())
    return RunOutcome(
        extras=extras,
        scenario=scn, seed=scn.seed, status=status, message=message, ticks=tick, sim_time_s=tick * dt,
        ids=init.ids, state=st, x_f=traffic.x_f.copy(), levels=levels, leader_y=float(leader_y), leader_vy=v0,
        y_graph=prev_y, x_graph=prev_x, layout=layout, errors=errors, collisions=collisions,
        contacts=contacts, switches=traffic.switch_log.summary(), wall_s=wall, stage_s=stage,
        switch_log=traffic.switch_log,
    )

