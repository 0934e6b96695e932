"""Traffic events in the tick loop: the glue between :mod:`sandbox.run.tick` and the
event, road, obstacle and switch modules (Sections V-VII).

:class:`Traffic` owns the traffic events of a run and is called by the tick
stages at fixed points; each call is skipped (or returns at once) on ticks
where it has nothing to do, so a scenario without events, obstacles or a
curved road runs as before:

1. before sensing -- fire due events, run ramps and lane changes, follow the
   road's wall lines (``left_x``/``right_x`` at every car's y);
2. after sensing -- add the obstacle nodes to both graphs (Section V) and
   log cars that sense nothing but an obstacle (the Corollary's premise);
3. every switch of a graph -- the switch log (:mod:`sandbox.model.switches`);
4. after the node values are filled -- boundary cars on the wall line at
   their level's y (B2 on a road that narrows or widens);
5. the formation term ``C`` of eq. (4) under the run's C policy:
   ``recompute`` (``C = L x_f`` on the graph in force: ``x = g_x x_f`` on any
   graph with a spanning tree, Theorem 4.1 and the Remark on x_f) or
   ``hold`` (each car keeps the ``z_i`` it computed, and recomputes it only
   when its own x_f changes by an event or a lane change ends; at a graph
   switch the held ``z_i`` no longer match ``L x_f`` and the formation
   drifts, as the paper's Lane change narrative implies);
6. after the laws -- lane-changing cars follow their trajectories;
7. at recorded ticks -- errors against the targets in force, per event.
"""

from __future__ import annotations

import numpy as np

from sandbox.engine.obstacles import ObstacleBodies, replace_walls
from sandbox.engine.world import World
from sandbox.model.graphs import Graph, NodeLayout
from sandbox.model.laws import formation_offsets, right_boundary_xf
from sandbox.model.obstacle_sense import ObstacleNodes, add_obstacle_edges, obstacle_offsets
from sandbox.model.road import road_geometry
from sandbox.model.switches import SwitchLog
from sandbox.run.events import EventRunner, target_errors
from sandbox.spec.scenario import LeaderSpec, ObstacleSpec, Scenario

__all__ = ["Traffic", "patched_offsets"]


def patched_offsets(C_last: np.ndarray, g: Graph, xf: np.ndarray, n: int, appeared: np.ndarray,
                    disappeared: np.ndarray) -> np.ndarray:
    """``formation_offsets(g, xf, n)`` (float64 ``xf``) from ``C_last``, the same of the last equal-split graph, when
    ``g`` is that graph with the edges ``appeared`` put in and ``disappeared`` taken out (``(k, 2)`` rows) and every
    other edge in the same relative order (sensing's carried X graphs: tests/model/test_graphs3_exact.py). A car
    whose in-edges did not change kept its edges, weights (W / in-degree) and their order, hence its sum (a
    bincount adds each target's terms in edge order); the cars that are a target of a changed edge are summed
    again over their edges in ``g``'s order, by the very operations of :func:`sandbox.model.graphs.laplacian_apply`."""
    hit = np.concatenate((appeared[:, 1], disappeared[:, 1]))
    mask = np.zeros(n, dtype=bool)
    mask[hit] = True
    at = mask.take(g.tgt).nonzero()[0]
    tgt = g.tgt.take(at)
    d = xf.take(tgt)
    d -= xf.take(g.src.take(at))
    d *= g.w.take(at)
    C = C_last.copy()
    C[hit] = np.bincount(tgt, weights=d, minlength=n).take(hit)
    return C


class Traffic:
    """Events, obstacles, road geometry, C policy and the switch log of one run.

    Built once, with the run's world, node layout and node arrays: it owns
    the event runner (the parameter arrays ``g_y``, ``g_x``, ``external``,
    ``v0``), the obstacle bodies and the wall lines.
    """

    def __init__(self, scn: Scenario, ids: np.ndarray, layout: NodeLayout, world: World, nodes, recorder,
                 y_min_m: float, y_max_m: float):
        self.laws, self.sensing = scn.laws, scn.sensing
        self.ids = ids
        self.n = n = ids.shape[0]
        self.road = road_geometry(scn.road.width_m, scn.road.left, scn.road.right)
        self.curved = not self.road.straight
        self.n_obstacles = layout.n_obstacles
        self.hold = scn.laws.c_policy == "hold"
        self.left_x = np.zeros(n) + float(self.road.left_x_m[0]) if not self.curved else np.zeros(n)
        self.right_x = np.full(n, float(self.road.right_x_m[0]))
        self._c_hold = np.zeros(n)
        self._c_last: tuple | None = None  # (x graph, n, x_f, C): the last C = L^x x_f and what it came from
        self._only = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        self.only_obstacle_events = 0
        self.layout = layout
        self.nodes = nodes
        self.recorder = recorder
        self.runner = EventRunner(scn.events, scn.obstacles, ids, nodes.xf, W=scn.laws.W, g_y_m=scn.laws.y.g_m,
                                  g_x_m=scn.laws.x.g_m, v0_mps=scn.leader.speed_mps, dt_s=scn.time.dt_s)
        assert len(self.runner.obstacle_specs) == self.n_obstacles
        self.switch_log = SwitchLog(layout, ids)
        self.bodies = ObstacleBodies(world, self.runner.obstacle_specs)
        if self.n_obstacles:
            k = layout.obstacles
            nodes.x[k] = self.runner.obstacle_x
            nodes.y[k] = self.runner.obstacle_y
            nodes.vx[k] = 0.0
            nodes.vy[k] = 0.0
        self.runner.take_obstacle_change()
        self._sync_obstacles()
        if self.curved:
            replace_walls(world, *self.road.wall_lines(y_min_m, y_max_m))
        elif self.road.left_x_m[0] != 0.0 or self.road.right_x_m[0] != scn.road.width_m:
            replace_walls(world, *self.road.wall_lines(y_min_m, y_max_m))
            nodes.x[layout.lefts] = self.road.left_x_m[0]
            nodes.x[layout.rights] = self.road.right_x_m[0]
        self._boundary_xf()
        self._per_car: tuple[np.ndarray, ...] | None = None
        """Capacity buffers of the per-car arrays once an open road's fleet has changed (:meth:`follow`)."""
        self.follows = 0
        """Fleet changes followed in place."""

    def follow(self, ids: np.ndarray, layout: NodeLayout, nodes) -> list[tuple[str, str]]:
        """The fleet changed (an open road, :meth:`sandbox.run.tick.Pipeline._follow_fleet`), in place: ``nodes``
        has followed already (each staying car keeps its x_f: an event or a merge may have set it); the per-car
        arrays follow the cars, the obstacle nodes and boundary cars are placed in the node arrays; the events'
        schedule, the obstacle bodies and the walls stay as they are. Returns event-log messages (a lane change
        whose car left).

        Plain traffic (no events, obstacles, curved walls or held C: every per-car value is the same for every
        car) makes the per-car arrays views of buffers filled with their one value, doubled when outgrown
        (O(1) amortised per entry). Otherwise the event runner's arrays follow the cars by id (O(n log n)
        vectorised, :meth:`sandbox.run.events.EventRunner.follow`)."""
        r = self.runner
        n = ids.shape[0]
        self.ids, self.n, self.layout, self.nodes = ids, n, layout, nodes
        self._c_last = None  # node indices mean other nodes now
        msgs: list[tuple[str, str]] = []
        if not (r.events or self.n_obstacles or self.curved or self.hold):
            if self._per_car is None or self._per_car[0].shape[0] < n:
                cap = max(n, 2 * (self._per_car[0].shape[0] if self._per_car is not None else n))
                self._per_car = (np.full(cap, float(self.road.left_x_m[0])),
                                 np.full(cap, float(self.road.right_x_m[0])), np.zeros(cap),
                                 np.full(cap, self.laws.y.g_m), np.full(cap, self.laws.x.g_m),
                                 np.zeros(cap, dtype=bool), np.ones(cap, dtype=bool))
            left, right, hold, g_y, g_x, external, dirty = self._per_car
            self.left_x, self.right_x, self._c_hold = left[:n], right[:n], hold[:n]
            r.ids, r.n, r.xf = ids, n, nodes.xf
            r.g_y, r.g_x, r.external, r.c_dirty = g_y[:n], g_x[:n], external[:n], dirty[:n]
        else:
            self.left_x = np.zeros(n) + float(self.road.left_x_m[0]) if not self.curved else np.zeros(n)
            self.right_x = np.full(n, float(self.road.right_x_m[0]))
            self._c_hold = np.zeros(n)
            self._only = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
            msgs = r.follow(ids, nodes.xf)
        self.switch_log.layout, self.switch_log.car_ids = layout, ids
        if self.n_obstacles:
            k = layout.obstacles
            nodes.x[k] = r.obstacle_x
            nodes.y[k] = r.obstacle_y
            nodes.vx[k] = 0.0
            nodes.vy[k] = 0.0
        if not self.curved and (self.road.left_x_m[0] != 0.0 or self.road.right_x_m[0] != self.road.width_m):
            nodes.x[layout.lefts] = self.road.left_x_m[0]
            nodes.x[layout.rights] = self.road.right_x_m[0]
        self._boundary_xf()
        self.follows += 1
        return msgs

    @staticmethod
    def top_speed_mps(leader: LeaderSpec, events) -> float:
        """The fastest leader speed a run asks for (its v0 and every set_leader_speed) [m/s]."""
        return max([leader.speed_mps] + [e.speed_mps for e in events if e.action == "set_leader_speed"])

    @staticmethod
    def obstacle_count(obstacles, events) -> int:
        """Obstacle nodes of a run: those on the road at the start and every add_obstacle."""
        return len(obstacles) + sum(e.action == "add_obstacle" for e in events)

    @property
    def g_y(self) -> np.ndarray:
        return self.runner.g_y

    @property
    def g_x(self) -> np.ndarray:
        return self.runner.g_x

    @property
    def external(self) -> np.ndarray:
        return self.runner.external

    @property
    def v0(self) -> float:
        return self.runner.v0

    @property
    def x_f(self) -> np.ndarray:
        """Current x_f of every car (a view)."""
        return self.nodes.xf[: self.n]

    @property
    def obstacles_on(self) -> bool:
        return bool(self.n_obstacles) and bool(self.runner.obstacle_active.any())

    def obstacle_nodes(self) -> ObstacleNodes:
        r = self.runner
        return ObstacleNodes(r.obstacle_x, r.obstacle_y, r.obstacle_active)

    def active_obstacles(self) -> tuple[ObstacleSpec, ...]:
        """The obstacles on the road now (their spec records: name, position, size, shape), for recorders."""
        r = self.runner
        return tuple(o for o, on in zip(r.obstacle_specs, r.obstacle_active) if on)

    # -- 1. before sensing -----------------------------------------------------

    def due(self, tick: int) -> bool:
        r = self.runner
        return self.curved or tick >= r.next_tick or r.busy

    def before_sense(self, tick: int, t_s: float, st, leader_y: float, prev_y: Graph) -> None:
        if self.curved:
            self.left_x[:] = self.road.left_x(st.y)
            self.right_x[:] = self.road.right_x(st.y)
        r = self.runner
        if not (tick >= r.next_tick or r.busy):
            return
        for text, level in r.advance(tick, t_s, st.x, st.y, leader_y, self.left_x):
            self.recorder.event(tick, t_s, text, level)
        if r.take_obstacle_change():
            self._sync_obstacles()
        if r.take_target_change():
            self._boundary_xf()

    def _sync_obstacles(self) -> None:
        r = self.runner
        for i, on in enumerate(r.obstacle_active):
            (self.bodies.add if on else self.bodies.remove)(i)

    def _boundary_xf(self) -> None:
        """Right boundary cars sit at x_f = (right - left wall) / g_x, so L(x - g_x x_f) = 0 at both walls."""
        lay = self.layout
        width = self.nodes.x[lay.rights] - self.nodes.x[lay.lefts]
        g_x = float(np.mean(self.g_x)) if self.g_x.size else self.laws.x.g_m  # an open road may be empty
        self.nodes.xf[lay.rights] = right_boundary_xf(width, g_x)

    # -- 2./3. after sensing ---------------------------------------------------

    def with_obstacles(self, tick: int, t_s: float, sensed, st):
        """``sensed`` with the obstacle nodes in both graphs; logs who senses only an obstacle."""
        p = self.sensing
        gy, gx, only_y, only_x = add_obstacle_edges(
            sensed.y, sensed.x, st.x, st.y, self.obstacle_nodes(), self.layout,
            y_cone_deg=p.y.cone_deg, y_range_m=p.y.range_m, x_cone_deg=p.x.cone_deg, x_range_m=p.x.range_m,
            level_tol_m=p.level_tol_m, W=self.laws.W, share=p.obstacle_weight)
        for axis, now, before in (("Y", only_y, self._only[0]), ("X", only_x, self._only[1])):
            if now.size or before.size:
                start = np.setdiff1d(now, before)
                stop = np.setdiff1d(before, now)
                if start.size:
                    self.only_obstacle_events += int(start.size)
                    self.recorder.event(tick, t_s, f"cars {self.ids[start].tolist()} sense only an obstacle in "
                                        f"{axis}: the Corollary of Section V does not cover them", "WARN")
                if stop.size:
                    self.recorder.event(tick, t_s, f"cars {self.ids[stop].tolist()} sense a car again in {axis}",
                                        "INFO")
        self._only = (only_y, only_x)
        return sensed._replace(y=gy, x=gx)

    def switched(self, tick: int, t_s: float, axis: str, before: Graph, after: Graph,
                 known: tuple | None = None) -> None:
        sw = self.switch_log.record(tick, t_s, axis, before, after, known)
        self.recorder.event(tick, t_s, sw.text(self.layout, self.ids), "INFO")

    # -- 4. node values --------------------------------------------------------

    def fill_boundary(self, sensed) -> None:
        """Boundary cars on the wall line at the y of their level (B2 on a curved road)."""
        if not self.curved:
            return
        lv = np.arange(1, sensed.n_levels + 1)
        nodes, lay = self.nodes, self.layout
        bl, br = lay.boundary_left(lv), lay.boundary_right(lv)
        nodes.x[bl] = self.road.left_x(nodes.y[bl])
        nodes.x[br] = self.road.right_x(nodes.y[br])
        g = float(np.mean(self.g_x)) if self.g_x.size else self.laws.x.g_m  # an open road may be empty
        if g > 0:  # (g = 0 keeps the last x_f: no formation to scale)
            nodes.xf[br] = right_boundary_xf(nodes.x[br] - nodes.x[bl], g)

    # -- 5. C ------------------------------------------------------------------

    def _offsets(self, x_graph: Graph, known: tuple | None = None) -> np.ndarray:
        """``formation_offsets(x_graph, x_f, n)``; while the graph is the very object and x_f the values the last
        one came from (a platoon whose X graph is reused tick after tick), that one again, as a copy. ``known``:
        the switch from the last one's graph to ``x_graph`` (:attr:`sandbox.model.sensing.SensingCache.x_switch`):
        then only the targets of the edges that came or went are summed again (:func:`patched_offsets`)."""
        xf, n = self.nodes.xf, self.n
        last = self._c_last
        if last is not None and last[1] == n and last[2].shape == xf.shape and bool((last[2] == xf).all()):
            if last[0] is x_graph:
                return last[3].copy()
            if known is not None and known[0] is last[0] and known[1] is x_graph and xf.dtype == np.float64:
                C = patched_offsets(last[3], x_graph, xf, n, known[2], known[3])
                self._c_last = (x_graph, n, last[2], C.copy())
                return C
        C = formation_offsets(x_graph, xf, n)
        self._c_last = (x_graph, n, xf.copy(), C.copy())
        return C

    def formation_term(self, tick: int, x_graph: Graph, known: tuple | None = None) -> np.ndarray:
        """``C`` of eq. (4) under the run's C policy, with the obstacle edges' term (``known``: :meth:`_offsets`)."""
        nodes, n = self.nodes, self.n
        C = self._offsets(x_graph, known)
        side = None
        if self.n_obstacles and x_graph.n_edges and x_graph.src.max() >= self.layout.obstacle(0):
            slot = self.left_x + self.g_x * nodes.xf[:n]
            side = obstacle_offsets(x_graph, nodes.x, nodes.xf, slot, self.layout)
        if not self.hold:
            return C if side is None else C + side
        side_only = None
        if side is not None:
            # Held z_i are the car-to-car part; the obstacle edges' own term is always current.
            rm = obstacle_offsets(x_graph, nodes.x, nodes.xf, slot, self.layout, sides=False)
            base, side_only = C + rm, side - rm
        else:
            base = C
        dirty = self.runner.c_dirty
        if tick == 0:
            self._c_hold[:] = base
        elif dirty.any():
            self._c_hold[dirty] = base[dirty]
            dirty[:] = False  # once: a car recomputes its z_i when its x_f changes, not after
        return self._c_hold if side_only is None else self._c_hold + side_only

    # -- 6. after the laws -----------------------------------------------------

    def drive(self, t_s: float, st, leader_y: float, ax: np.ndarray, ay: np.ndarray) -> None:
        if self.runner.lane_changing:
            self.runner.drive(t_s, st.x, st.y, st.vx, st.vy, leader_y, ax, ay)

    # -- 7. measurement --------------------------------------------------------

    def track(self, t_s: float, sensed, st) -> None:
        r = self.runner
        if not r.fired:
            return
        err, _, _ = target_errors(sensed.y, self.nodes.y, st.x, st.vx, st.vy, self.x_f, r.g_y, r.g_x, self.left_x,
                                  r.v0, self.laws.W, ~r.external)
        r.track(t_s, err)

    def summary(self) -> dict:
        """``events`` (one record per fired event) and ``obstacles`` sections of the run summary."""
        out = {"events": self.runner.summary() if self.runner else []}
        if self.n_obstacles:
            r = self.runner
            out["obstacles"] = [{"name": o.name, "node": f"O{i}", "x_m": o.x_m, "y_m": o.y_m, "shape": o.shape,
                                 "on_road_at_end": bool(r.obstacle_active[i])}
                                for i, o in enumerate(r.obstacle_specs)]
            out["obstacles_only_sensed"] = self.only_obstacle_events
        return out
