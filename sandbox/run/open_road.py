"""Open roads in the tick (issue 22): demand inserts cars where they fit, cars leave past the exit,
head cars follow virtual leaders, and the fleet's and the demand's counts.

Called by :class:`sandbox.run.tick.Run` at two points, and only for a scenario with ``road.length_m``
(a scenario without it runs exactly as before):

1. after the physics step (:meth:`OpenRoad.change`): cars whose centre is past ``road.length_m``
   leave (:meth:`World.leave`), then each source's arrivals up to the new time are queued and the
   queue heads inserted where they fit against the cars near the entry, at the law's own spacing
   (:mod:`sandbox.model.demand`), through :meth:`World.enter`. Ids are never reused: a car's id is its
   world id plus an offset above the scenario's own ids.
2. after sensing (:func:`with_virtual_leaders`): every car that senses no car ahead (a root of the
   sensed Y graph: a head) follows its own virtual leader, node ``layout.virtual_leader(row)``, placed
   ``g_y / W`` ahead of it at the free speed (``leader.speed_mps``), so that eq. (2) gives it
   ``b W (v_free - v)`` and no spacing pull (:mod:`sandbox.model.heads`). Levels are those sensing
   counts with the heads as its roots (the run's ``sensing.level_rule``).
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.demand import Demand, DemandSpec, NearCars, Spacing
from sandbox.model.graphs import NodeLayout, make_graph
from sandbox.model.idm import IDM_DEFAULTS
from sandbox.model.sensing import Sensed
from sandbox.spec.scenario import Scenario

__all__ = ["NOT_COMPUTED", "OpenRoad", "fill_virtual_leaders", "open_layout", "with_virtual_leaders"]

#: Why an observer that cannot follow a changing fleet is off (summary and ``laneless run``).
NOT_COMPUTED = "not computed: the fleet changes (open road)"


def _spacing(scn: Scenario) -> Spacing:
    """The law's own spacing at the entry (consensus: g_y/W centre to centre; IDM: s0 + v T between bumpers)."""
    law = scn.laws.y
    if law.model == "idm":  # it follows the nearest node ahead in its cone: spaced from every car it would sense
        p = {**IDM_DEFAULTS, **dict(law.params)}
        tan = Spacing.consensus(1.0, 1.0, scn.sensing.y.cone_deg).cone_tan
        return Spacing.idm(float(p["s0"]), float(p["T"]))._replace(
            cone_tan=tan, level_tol_m=scn.sensing.level_tol_m)
    return Spacing.consensus(law.g_m, scn.laws.W, scn.sensing.y.cone_deg, scn.sensing.level_tol_m)


class OpenRoad:
    """The demand, the exit and the fleet's record of one open-road run."""

    CLASS = "car"
    """The one class name of an open road's cars (vehicle classes on open roads: not yet)."""

    def __init__(self, scn: Scenario, first_ids: np.ndarray, first_xf: np.ndarray, recorder, world=None):
        self.length_m = float(scn.road.length_m)
        self.v_free = scn.leader.speed_mps
        self.recorder = recorder
        self.spacing = _spacing(scn)
        self.car_length_m, self.car_width_m = scn.car.length_m, scn.car.width_m
        specs = [DemandSpec(rate_veh_per_h=d.rate_veh_per_h, speed_mps=self.v_free if d.speed_mps is None else d.speed_mps,
                            headway=d.headway, from_s=d.from_s, until_s=math.inf if d.until_s is None else d.until_s,
                            x_m=d.x_m, vehicle_class=self.CLASS) for d in scn.demand]
        self.demand = Demand(specs, scn.seed, {self.CLASS: (self.car_length_m, self.car_width_m)}, 0.0,
                             scn.road.width_m)
        self.n0 = int(first_ids.shape[0])
        self.first_ids = np.asarray(first_ids, dtype=np.int64)
        # Entered cars are numbered above every id of the scenario (ids start at 1, as the paper's).
        self.offset = max(int(self.first_ids.max(initial=0)) + 1, 1)
        self.reach_m = float(np.max(self.spacing.required_m(max((d.speed_mps for d in specs), default=0.0),
                                                            self.car_length_m, np.array([self.car_length_m])))
                             + self.car_length_m)
        self.entered = self.n0
        self.left = 0
        self.entered_at: dict[int, float] = {int(i): 0.0 for i in self.first_ids}
        self.travel_s: list[float] = []
        self.g_x = scn.laws.x.g_m
        self.xf: dict[int, float] = {int(i): float(v) for i, v in zip(self.first_ids, first_xf)}
        """Each car's x_f: an entering car's is where it entered (x / g_x), so it keeps its place across."""
        self.half_s = scn.time.duration_s / 2
        self.at_half: list | None = None
        """Each source's counts at half the run's duration (the backlog test of a capacity)."""
        self.changes = 0
        """Ticks on which the fleet changed (each a graph switch of the whole layout)."""
        self.ramps = None
        """On- and off-ramps (``road.ramps``, :mod:`sandbox.run.ramps`); None without."""
        if scn.road.ramps and world is not None:
            from sandbox.run.ramps import Ramps

            self.ramps = Ramps(scn, self.demand, world, self.g_x, self.reach_m)

    def car_ids(self, world_ids: np.ndarray) -> np.ndarray:
        """The run's car ids of world ids (ascending stays ascending)."""
        w = np.asarray(world_ids, dtype=np.int64)
        if self.n0 == 0:
            return w + self.offset
        return np.where(w < self.n0, self.first_ids[np.minimum(w, self.n0 - 1)], w - self.n0 + self.offset)

    def change(self, t_s: float, world) -> bool:
        """Exits past the road's end, then the demand's insertions at time ``t_s``; whether the fleet changed."""
        st = world.read()
        wids = world.ids
        gone = np.flatnonzero(st.y > self.length_m)
        ramps, by_ramp = self.ramps, {}
        if ramps is not None:  # cars given an exit that are out through its opening (sandbox.run.ramps)
            all_l = (np.full(st.y.shape[0], self.car_length_m) if world.car_lengths_m is None
                     else np.asarray(world.car_lengths_m, dtype=float))
            all_w = (np.full(st.y.shape[0], self.car_width_m) if world.car_widths_m is None
                     else np.asarray(world.car_widths_m, dtype=float))
            by_ramp = ramps.exits(st, self.car_ids(wids))
            gone = np.union1d(gone, np.fromiter(by_ramp, dtype=np.int64, count=len(by_ramp))).astype(np.int64)
        for r in gone:
            cid = int(self.car_ids(wids[r: r + 1])[0])
            world.leave(int(wids[r]))
            travel = t_s - self.entered_at.pop(cid, 0.0)
            if ramps is not None:
                ramps.gone(cid, by_ramp.get(int(r)), travel)
            if int(r) not in by_ramp:
                self.travel_s.append(travel)
            self.xf.pop(cid, None)
        self.left += int(gone.size)
        keep = np.ones(st.y.shape[0], dtype=bool)
        keep[gone] = False
        if ramps is None:
            near_rows = np.flatnonzero(keep & (st.y < self.reach_m))
            lengths = (np.full(near_rows.shape[0], self.car_length_m) if world.car_lengths_m is None
                       else np.asarray(world.car_lengths_m)[near_rows])
            widths = (np.full(near_rows.shape[0], self.car_width_m) if world.car_widths_m is None
                      else np.asarray(world.car_widths_m)[near_rows])
            near = NearCars(st.x[near_rows], st.y[near_rows], lengths, widths)
            placed = self.demand.step(t_s, near, self.spacing)
        else:  # each source against the cars near its own entry
            placed = ramps.insert(t_s, self.demand, st, keep, all_l, all_w, self.spacing)
        if self.at_half is None and t_s >= self.half_s:
            self.at_half = self.demand.counts(t_s)
        for ins in placed:
            wid = world.enter(ins.x_m, ins.y_m, 0.0, ins.speed_mps, width_m=ins.width_m, length_m=ins.length_m)
            cid = int(self.car_ids(np.array([wid]))[0])
            self.entered_at[cid] = t_s
            self.xf[cid] = ins.x_m / self.g_x if self.g_x > 0 else 0.0
            if ramps is not None:
                ramps.admitted(cid, ins.source)
        if ramps is not None:
            ramps.retarget(st, np.where(keep, self.car_ids(wids), -1), self.xf)
            ramps.turn(world)
        self.entered += len(placed)
        changed = bool(gone.size or placed)
        self.changes += changed
        return changed

    def x_f(self, ids: np.ndarray) -> np.ndarray:
        return np.array([self.xf[int(i)] for i in ids], dtype=float)

    def counts(self) -> dict:
        """``entered``, ``left`` and ``on_road`` now (entered = left + on road)."""
        return {"entered": self.entered, "left": self.left, "on_road": self.entered - self.left}

    def summary(self, t_s: float, on_road: int) -> dict:
        """The summary's ``fleet`` and ``demand`` sections."""
        tt = np.asarray(self.travel_s)
        per_class = {self.CLASS: {"entered": self.entered, "left": self.left, "on_road_at_end": on_road,
                                  "travel_time_s": ({"mean": float(tt.mean()), "min": float(tt.min()),
                                                     "max": float(tt.max())} if tt.size else None)}}
        fleet = {"entered": self.entered, "left": self.left, "on_road_at_end": on_road, "per_class": per_class,
                 "exit_y_m": self.length_m, "fleet_change_ticks": self.changes,
                 "note": "entered includes the cars on the road at the start; ids are never reused"}
        counts = self.demand.counts(t_s)
        demand = [{"source": i, **c._asdict(), "waiting_at_half_time": None if self.at_half is None
                   else self.at_half[i].waiting} for i, c in enumerate(counts)]
        out = {"fleet": fleet, "demand": demand, "backlog": self._backlog(counts, t_s)}
        if self.ramps is not None:
            out["ramps"] = self.ramps.summary()
            fleet["left_by_exit"] = {"road_end": len(self.travel_s), **{n: r.get("left", 0)
                                                                      for n, r in out["ramps"].items()
                                                                      if r["kind"] == "off"}}
        return out

    def _backlog(self, counts, t_s: float) -> dict:
        """Whether the queues grow: waiting at the end against waiting at half time, with a margin of two
        standard deviations of a Poisson count of the second half's arrivals, ``2 sqrt(r T / 2)``."""
        end = sum(c.waiting for c in counts)
        out = {"waiting_at_end": end, "waiting_at_half_time": None, "margin": None, "grows": None}
        if self.at_half is not None:
            half = sum(c.waiting for c in self.at_half)
            rate = sum(s.spec.rate_veh_per_h for s in self.demand.sources)
            margin = 2.0 * math.sqrt(rate * max(t_s - self.half_s, 0.0) / 3600.0)
            out.update(waiting_at_half_time=half, margin=margin, grows=bool(end > half + margin))
        out["rule"] = "grows: waiting at the end > waiting at half time + 2 sqrt(r T/2) (Poisson two sigma)"
        return out


def open_layout(n_cars: int, n_obstacles: int) -> NodeLayout:
    """An open road's node layout: one virtual leader per car row (used while that car is a head)."""
    return NodeLayout(n_cars, n_obstacles, n_cars)


def with_virtual_leaders(sensed: Sensed, layout: NodeLayout, virtual: bool = True) -> Sensed:
    """``sensed`` with each edge from the scenario's one leader to a head replaced by an edge from that
    head's own virtual leader (same weight: the head's only in-edge carries W). ``virtual=False`` (a law
    other than consensus, e.g. IDM, whose car with no node ahead drives on its free-road term): the
    leader's edges are dropped and a head has no in-edge."""
    g = sensed.y
    lead = g.src == layout.leader
    if not lead.any():
        return sensed
    if virtual:
        src, tgt, w = g.src.copy(), g.tgt, g.w
        src[lead] = layout.virtual_leader(0) + g.tgt[lead]
    else:
        keep = ~lead
        src, tgt, w = g.src[keep], g.tgt[keep], g.w[keep]
    y = make_graph(src, tgt, w, layout.size, canonical=False, equal_split=g.equal_split)
    return sensed._replace(y=y)


def fill_virtual_leaders(nodes_x: np.ndarray, nodes_y: np.ndarray, nodes_vy: np.ndarray, layout: NodeLayout,
                         x_cars: np.ndarray, y_cars: np.ndarray, g_y: np.ndarray, W: float, v_free: float) -> None:
    """Every car row's virtual leader node ``g_y / W`` ahead of it at the free speed (used by heads only),
    straight ahead of its car (x is drawn, never used by the laws: a virtual leader is in no X graph)."""
    v = layout.virtual_leaders
    nodes_x[v] = x_cars
    nodes_y[v] = y_cars + np.asarray(g_y, dtype=float) / W
    nodes_vy[v] = v_free
