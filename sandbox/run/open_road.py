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
from sandbox.model.state import WorldState
from sandbox.model.vehicles import DEFAULT_CLASS, Fleet, saturate
from sandbox.spec.scenario import Scenario
from sandbox.spec.vehicles import VehicleClass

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
    """The demand, the exit and the fleet's record of one open-road run.

    Per-car values are arrays over the current car rows (ascending ids: the cars still on the road in their
    order, then the cars that entered this tick, whose ids are the highest): each car's class, x_f and entry
    time. A change compacts them once per tick with a change (a vectorised gather), nothing per car in
    Python but the exits' and entries' own records; :attr:`kept_rows` and :attr:`new_ids` say how the rows
    moved (:meth:`sandbox.run.tick.Pipeline._follow_fleet`).
    """

    CLASS = "car"
    """The class name of an open road's cars when no car and no source names a class (``car:``'s body)."""

    def __init__(self, scn: Scenario, first_ids: np.ndarray, first_xf: np.ndarray, recorder,
                 fleet: Fleet | None = None, world=None):
        self.length_m = float(scn.road.length_m)
        self.v_free = scn.leader.speed_mps
        self.recorder = recorder
        self.spacing = _spacing(scn)
        self.car_length_m, self.car_width_m = scn.car.length_m, scn.car.width_m
        # Vehicle classes: the initial fleet's (sandbox.model.vehicles.fleet_for), then each source's class or
        # mix; a source that names none takes car.class, else car:'s own body.
        table = {c.name: c for c in scn.vehicle_classes}
        named = any(d.vehicle_class or d.mix for d in scn.demand) or fleet is not None or scn.car.vehicle_class
        plain = VehicleClass(name=DEFAULT_CLASS if named else self.CLASS, length_m=scn.car.length_m,
                             width_m=scn.car.width_m, mass_kg=scn.car.mass_kg)
        if scn.car.vehicle_class:
            plain = table[scn.car.vehicle_class]
        self.classes: list[VehicleClass] = []
        self._index: dict[str, int] = {}

        def use(c: VehicleClass) -> int:
            if c.name not in self._index:
                self._index[c.name] = len(self.classes)
                self.classes.append(c)
            return self._index[c.name]

        if fleet is not None:
            for name in fleet.names:
                use(table.get(name, plain) if name != DEFAULT_CLASS else plain)
            first_class = np.array([self._index[fleet.names[k]] for k in fleet.class_index], dtype=np.int64)
        else:
            first_class = (np.full(first_ids.shape[0], use(plain), dtype=np.int64) if first_ids.shape[0]
                           else np.zeros(0, dtype=np.int64))
        specs = []
        for d in scn.demand:
            if d.mix:
                for name, _ in d.mix:
                    use(table[name])
                one = None
            else:
                one = use(table[d.vehicle_class] if d.vehicle_class else plain)
            specs.append(DemandSpec(rate_veh_per_h=d.rate_veh_per_h,
                                    speed_mps=self.v_free if d.speed_mps is None else d.speed_mps,
                                    headway=d.headway, from_s=d.from_s,
                                    until_s=math.inf if d.until_s is None else d.until_s, x_m=d.x_m,
                                    vehicle_class=None if one is None else self.classes[one].name, mix=d.mix))
        cl = self.classes
        self.names = tuple(c.name for c in cl)
        self._col = {key: np.array([getattr(c, key) for c in cl], dtype=float)
                     for key in ("length_m", "width_m", "mass_kg", "max_accel_mps2", "max_brake_mps2",
                                 "max_lateral_accel_mps2")}
        self.limited = bool(fleet is not None and fleet.limited) or not all(
            math.isinf(getattr(c, k)) for c in cl for k in ("max_accel_mps2", "max_brake_mps2",
                                                            "max_lateral_accel_mps2"))
        self.demand = Demand(specs, scn.seed, {c.name: (c.length_m, c.width_m) for c in cl}, 0.0, scn.road.width_m)
        self.n0 = int(first_ids.shape[0])
        self.first_ids = np.asarray(first_ids, dtype=np.int64)
        # Entered cars are numbered above every id of the scenario (ids start at 1, as the paper's).
        self.offset = max(int(self.first_ids.max(initial=0)) + 1, 1)
        top = max((d.speed_mps for d in specs), default=0.0)
        longest = float(self._col["length_m"].max())
        self.reach_m = float(np.max(self.spacing.required_m(top, longest, np.array([longest])))) + longest
        k = len(cl)
        self.entered_k = np.bincount(first_class, minlength=k).astype(np.int64)
        self.left_k = np.zeros(k, dtype=np.int64)
        self.travel_k: list[list[np.ndarray]] = [[] for _ in range(k)]
        # Per row (the cars on the road now, in row order): class, x_f, entry time.
        self.row_class = first_class
        self.row_xf = np.asarray(first_xf, dtype=float).copy()
        """Each car's x_f: an entering car's is where it entered (x / g_x), so it keeps its place across."""
        self.row_t_in = np.zeros(self.n0)
        self.xf: dict[int, float] = {}
        """x_f set by others by car id (a lane drop's merges); the node values hold every car's x_f and a
        change keeps the staying cars' from them (:meth:`sandbox.run.tick.Pipeline._follow_fleet`)."""
        self.g_x = scn.laws.x.g_m
        self.half_s = scn.time.duration_s / 2
        self.at_half: list | None = None
        """Each source's counts at half the run's duration (the backlog test of a capacity)."""
        self.changes = 0
        """Ticks on which the fleet changed (each a graph switch of the whole layout)."""
        self.first_of_source: dict[int, int] = {}
        """Each demand source's first car (its id): the car a Gymnasium agent may drive (``sandbox.gym``)."""
        self.kept_rows = np.arange(self.n0)
        """Rows (before the last change) of the cars still on the road after it, in order."""
        self.new_ids = np.zeros(0, dtype=np.int64)
        """Car ids of the cars the last change let in (rows after the kept ones)."""
        self.state_after: WorldState | None = None
        """The cars' state after the last change (what the next snapshot reads: nothing moves in between)."""
        self.saturated_car_ticks = np.zeros(k, dtype=np.int64)
        self.ramps = None
        """On- and off-ramps (``road.ramps``, :mod:`sandbox.run.ramps`); None without."""
        if scn.road.ramps and world is not None:
            from sandbox.run.ramps import Ramps

            self.ramps = Ramps(scn, self.demand, world, self.g_x, self.reach_m)

    @property
    def entered(self) -> int:
        return int(self.entered_k.sum())

    @property
    def left(self) -> int:
        return int(self.left_k.sum())

    @property
    def travel_s(self) -> list[float]:
        """Travel times of the cars that left past the road's end, every class (an off-ramp keeps its own)."""
        parts = [a for k in self.travel_k for a in k]
        return np.concatenate(parts).tolist() if parts else []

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
            world.leave(int(wids[r]))
        if gone.size:
            k_gone = self.row_class[gone]
            tt = t_s - self.row_t_in[gone]
            self.left_k += np.bincount(k_gone, minlength=len(self.classes))
            at_end = np.ones(gone.size, dtype=bool)  # (the road's end; an off-ramp keeps its own travel times)
            if ramps is not None:
                for i, r in enumerate(gone.tolist()):
                    ramps.gone(int(self.car_ids(wids[r: r + 1])[0]), by_ramp.get(r), float(tt[i]))
                    at_end[i] = r not in by_ramp
            for k in np.unique(k_gone[at_end]):
                self.travel_k[k].append(tt[at_end & (k_gone == k)])
        keep = np.ones(st.y.shape[0], dtype=bool)
        keep[gone] = False
        if ramps is None:
            placed = []
            if self.demand.waiting(t_s):  # (no car waiting: nothing to fit, no gather of the cars near the entry)
                near_rows = np.flatnonzero(keep & (st.y < self.reach_m))
                kc = self.row_class[near_rows]
                near = NearCars(st.x[near_rows], st.y[near_rows], self._col["length_m"][kc],
                                self._col["width_m"][kc])
                placed = self.demand.step(t_s, near, self.spacing)
        else:  # each source against the cars near its own entry
            placed = ramps.insert(t_s, self.demand, st, keep, all_l, all_w, self.spacing)
        if self.at_half is None and t_s >= self.half_s:
            self.at_half = self.demand.counts(t_s)
        if not (gone.size or placed):
            if ramps is not None:
                ramps.retarget(st, self.car_ids(wids), self.xf)
                ramps.turn(world)  # (bodies turned to their heading: positions and velocities as read)
            self.state_after = st
            return False
        m = len(placed)
        new_class = np.array([self._index[ins.class_name] for ins in placed], dtype=np.int64)
        wnew = np.array([world.enter(ins.x_m, ins.y_m, 0.0, ins.speed_mps, width_m=ins.width_m,
                                     length_m=ins.length_m, mass_kg=float(self._col["mass_kg"][k]))
                         for ins, k in zip(placed, new_class)], dtype=np.int64)
        self.entered_k += np.bincount(new_class, minlength=len(self.classes))
        kept = np.flatnonzero(keep) if gone.size else np.arange(st.y.shape[0])
        self.kept_rows, self.new_ids = kept, self.car_ids(wnew)
        for ins, cid in zip(placed, self.new_ids.tolist()):
            self.first_of_source.setdefault(ins.source, cid)
        if ramps is not None:
            for ins, cid in zip(placed, self.new_ids.tolist()):
                ramps.admitted(cid, ins.source)
            ramps.retarget(st, np.where(keep, self.car_ids(wids), -1), self.xf)
            ramps.turn(world)
        nx = np.array([ins.x_m for ins in placed], dtype=float)
        ny = np.array([ins.y_m for ins in placed], dtype=float)
        nv = np.array([ins.speed_mps for ins in placed], dtype=float)
        self.row_class = np.concatenate((self.row_class[kept], new_class))
        self.row_xf = np.concatenate((self.row_xf[kept], nx / self.g_x if self.g_x > 0 else np.zeros(m)))
        self.row_t_in = np.concatenate((self.row_t_in[kept], np.full(m, t_s)))
        # The bodies hold exactly the doubles they were given: the next snapshot would read just this.
        self.state_after = WorldState(np.concatenate((st.x[kept], nx)), np.concatenate((st.y[kept], ny)),
                                      np.concatenate((st.vx[kept], np.zeros(m))), np.concatenate((st.vy[kept], nv)))
        world.sync()  # the world's per-row sizes and masses are the new rows' (the contact guard reads them)
        self.changes += 1
        return True

    def fleet_rows(self) -> Fleet:
        """The current cars' classes as a :class:`~sandbox.model.vehicles.Fleet` (row order): sizes, masses, limits."""
        k, c = self.row_class, self._col
        return Fleet(self.names, k, c["length_m"][k], c["width_m"][k], c["mass_kg"][k], c["max_accel_mps2"][k],
                     c["max_brake_mps2"][k], c["max_lateral_accel_mps2"][k])

    def saturate(self, ax: np.ndarray, ay: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The commands clipped at each car's class limits (:func:`sandbox.model.vehicles.saturate`), counted
        per class as saturated car-ticks."""
        ax_c, ay_c, sx, sy = saturate(ax, ay, self.fleet_rows())
        hit = sx | sy
        if hit.any():
            self.saturated_car_ticks += np.bincount(self.row_class[hit], minlength=len(self.classes))
        return ax_c, ay_c

    def counts(self) -> dict:
        """``entered``, ``left`` and ``on_road`` now (entered = left + on road), and the same per class."""
        on = np.bincount(self.row_class, minlength=len(self.classes))
        return {"entered": self.entered, "left": self.left, "on_road": self.entered - self.left,
                "per_class": {name: {"entered": int(self.entered_k[k]), "left": int(self.left_k[k]),
                                     "on_road": int(on[k])} for k, name in enumerate(self.names)}}

    def summary(self, t_s: float, on_road: int) -> dict:
        """The summary's ``fleet`` and ``demand`` sections."""
        on = np.bincount(self.row_class, minlength=len(self.classes))
        per_class = {}
        for k, c in enumerate(self.classes):
            tt = np.concatenate(self.travel_k[k]) if self.travel_k[k] else np.zeros(0)
            per_class[c.name] = {
                "entered": int(self.entered_k[k]), "left": int(self.left_k[k]), "on_road_at_end": int(on[k]),
                "length_m": c.length_m, "width_m": c.width_m, "mass_kg": c.mass_kg,
                "travel_time_s": ({"mean": float(tt.mean()), "min": float(tt.min()), "max": float(tt.max()),
                                   **{f"p{q}": float(v) for q, v in zip((5, 50, 95),
                                                                         np.percentile(tt, (5, 50, 95)))}}
                                  if tt.size else None)}
            if self.limited:
                per_class[c.name]["saturated_car_ticks"] = int(self.saturated_car_ticks[k])
        fleet = {"entered": self.entered, "left": self.left, "on_road_at_end": on_road, "per_class": per_class,
                 "exit_y_m": self.length_m, "fleet_change_ticks": self.changes,
                 "note": "entered includes the cars on the road at the start; ids are never reused; travel times "
                         "of the cars that left, from entry (0 for the cars on the road at the start) to the exit"}
        counts = self.demand.counts(t_s)
        demand = [{"source": i, **c._asdict(), "waiting_at_half_time": None if self.at_half is None
                   else self.at_half[i].waiting} for i, c in enumerate(counts)]
        out = {"fleet": fleet, "demand": demand, "backlog": self._backlog(counts, t_s)}
        if self.ramps is not None:
            out["ramps"] = self.ramps.summary()
            at_end = sum(a.size for k in self.travel_k for a in k)
            fleet["left_by_exit"] = {"road_end": at_end, **{n: r.get("left", 0) for n, r in out["ramps"].items()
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
