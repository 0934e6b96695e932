"""On- and off-ramps in the run (issue 23, docs/ramps.md): where each source's cars enter, which cars are
given an exit, the lateral targets that make cars merge and diverge, the cars that leave by an off-ramp,
and the bodies turned to their heading.

Used by :class:`sandbox.run.open_road.OpenRoad` (only when ``road.ramps`` is given) at its fleet change,
after the physics step:

1. **Exits by an off-ramp.** A car given an exit whose body lies wholly beyond the road's wall line on the
   ramp's side, along the ramp's opening or its lane, leaves (``left`` at that ramp).
2. **Entries.** Each source inserts against the cars near its own entry on its own side of the walls (a
   ramp source at its lane's centre line at ``from_y_m``, its rear 1 m past the start), at the law's own
   spacing (:mod:`sandbox.model.demand`). An inserted car of a source with ``exit`` is given that exit with
   probability ``exit_share``, drawn from the source's own generator
   ``default_rng([seed, RAMP_STREAM, source])`` (one draw per inserted car, so the demand's own streams are
   unchanged).
3. **Lateral targets**, written as ``x_f = x / g_x`` the way a ``set_x_f`` event writes them (the X law,
   the consensus law, does the steering): a ramp car keeps its lane's centre until it passes the end of
   the separating wall (``merge_y_m``), then gets the ramp's ``target_x_m`` in the road; a car given an
   exit gets ``target_x_m`` from ``announce_m`` before the diverge, the ramp lane's centre once it is
   level with the opening, and ``target_x_m`` again if it passes the opening's end still on the road
   (it missed the exit and leaves at the road's end, counted as ``missed``).
4. **Turning.** Every body is turned to its heading (:func:`sandbox.engine.ramps.turn_bodies`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sandbox.engine.ramps import build_ramps, turn_bodies
from sandbox.model.demand import DemandSource, NearCars
from sandbox.model.ramps import RampGeometry, geometry

__all__ = ["RAMP_STREAM", "Ramps"]

#: Second entropy word of each source's exit draws (ASCII "rmp").
RAMP_STREAM = 0x726D70
#: The braking of a merging car that yields (no gap beside it past the merge point) [m/s^2].
YIELD_MPS2 = 1.5
#: A merged car steering in through the taper brakes once stopping before the taper's face needs more [m/s^2].
SQUEEZE_MPS2 = 2.0
#: Thickness (radius) of the ramps' outer walls [m], as the road's.
WALL_RADIUS_M = 2.0


class Ramps:
    """The ramps of one open-road run and the cars they concern."""

    def __init__(self, scn, demand, world, g_x: float, reach_m: float):
        self.width_m = float(scn.road.width_m)
        self.g_x = g_x
        self.reach_m = reach_m
        self.geoms: dict[str, RampGeometry] = {r.name: geometry(r, self.width_m, WALL_RADIUS_M)
                                               for r in scn.road.ramps}
        build_ramps(world, tuple(self.geoms.values()), self.width_m)
        walls = [(p.x1, p.y1, p.x2, p.y2) for g in self.geoms.values() for p in g.separators]
        #: The separating walls sensing cannot see through, (k, 4) rows x1, y1, x2, y2.
        self.occluders = np.array(walls, dtype=float).reshape(-1, 4)
        self.entry_of: list[RampGeometry | None] = []
        self.exit_of: list[tuple[RampGeometry, float, np.random.Generator] | None] = []
        length = float(scn.car.length_m)
        self.car_length_m, self.car_width_m = length, float(scn.car.width_m)
        for i, d in enumerate(scn.demand):
            g = self.geoms[d.entry] if d.entry is not None else None
            self.entry_of.append(g)
            if g is not None:  # the ramp's source: its lane's centre line at the ramp's start
                src = demand.sources[i]
                spec = dataclasses.replace(src.spec, x_m=(g.centre_x_m,))
                lo, hi = sorted((g.lane_in_m, g.lane_out_m))
                demand.sources[i] = DemandSource(spec, i, scn.seed, dict(zip(src._names, src._sizes)), lo, hi,
                                                 g.start_y_m + 0.5 * length + 1.0)
            self.exit_of.append((self.geoms[d.exit], float(d.exit_share),
                                 np.random.default_rng([scn.seed, RAMP_STREAM, i])) if d.exit is not None else None)
        self.role: dict[int, tuple[str, RampGeometry]] = {}
        """Car id -> ("merge", ramp) until it merges; ("exit", ramp), ("diverge", ramp) for a car given an exit."""
        self.entered = dict.fromkeys(self.geoms, 0)
        self.assigned = dict.fromkeys(self.geoms, 0)
        self.offered = dict.fromkeys(self.geoms, 0)
        self.left = dict.fromkeys(self.geoms, 0)
        self.missed = dict.fromkeys(self.geoms, 0)
        self.merged = dict.fromkeys(self.geoms, 0)
        self.travel: dict[str, list[float]] = {n: [] for n in self.geoms}
        self.retargeted: list[tuple[int, float]] = []
        """(car id, new x_f) set at the last change (the run writes them into its node values)."""
        self.yielding: dict[int, float] = {}
        """Ramp cars past the merge point with no gap beside them yet -> where their front must stop (the
        taper would squeeze them beyond it): they brake (:meth:`yield_to`)."""
        self.yield_ticks = 0
        """Car-ticks of yielding (summary)."""
        self.squeezed: dict[int, float] = {}
        """Merged cars still steering in through the taper -> where the taper's face meets their outer edge
        now: they brake when stopping before it needs more than :data:`SQUEEZE_MPS2` (:meth:`yield_to`)."""
        self.squeeze_ticks = 0

    # -- 1. exits by an off-ramp ------------------------------------------------

    def exits(self, st, cids: np.ndarray) -> dict[int, str]:
        """Rows of the cars that leave by an off-ramp now (given its exit, level with or past its opening,
        centre past the road's wall line) -> the ramp's name."""
        out: dict[int, str] = {}
        if not self.role:
            return out
        rows = np.flatnonzero(np.isin(cids, np.fromiter(self.role, dtype=np.int64, count=len(self.role))))
        for r in rows.tolist():
            kind, g = self.role[int(cids[r])]
            if kind in ("exit", "diverge") and g.wall_end_y_m <= st.y[r] and g.outside(st.x[r], 0.0):
                out[r] = g.name
        return out

    def gone(self, cid: int, name: str | None, travel_s: float) -> None:
        """Car ``cid`` left: by the off-ramp ``name``, or (None) at the road's end."""
        self.role.pop(cid, None)
        self.yielding.pop(cid, None)
        self.squeezed.pop(cid, None)
        if name is not None:
            self.left[name] += 1
            self.travel[name].append(travel_s)

    # -- 2. entries -------------------------------------------------------------

    def insert(self, t_s: float, demand, st, keep: np.ndarray, lengths: np.ndarray, widths: np.ndarray,
               spacing) -> list:
        """Every source's arrivals up to ``t_s`` and its insertions against the cars near its own entry, on
        its own side of the walls (sources in their listed order; one source's car blocks a later one of the
        same entry)."""
        on_road = (st.x >= 0.0) & (st.x <= self.width_m)
        near_of: dict[str | None, NearCars] = {}
        out = []
        for i, src in enumerate(demand.sources):
            g = self.entry_of[i]
            key = None if g is None else g.name
            if key not in near_of:
                if g is None:
                    rows = np.flatnonzero(keep & on_road & (st.y < src.entry_y_m + self.reach_m))
                else:
                    lo, hi = sorted((g.lane_in_m, g.lane_out_m))
                    rows = np.flatnonzero(keep & (st.x > lo) & (st.x < hi)
                                          & (np.abs(st.y - src.entry_y_m) < self.reach_m))
                near_of[key] = NearCars(st.x[rows], st.y[rows], lengths[rows], widths[rows])
            src.arrive(t_s)
            placed, near_of[key] = src.insert(t_s, near_of[key], spacing)
            out += placed
        return out

    def admitted(self, cid: int, source: int) -> None:
        """Car ``cid`` of source ``source`` entered: its ramp role, and whether it is given an exit."""
        g = self.entry_of[source]
        if g is not None:
            self.role[cid] = ("merge", g)
            self.entered[g.name] += 1
            return
        ex = self.exit_of[source]
        if ex is not None:
            g, share, rng = ex
            self.offered[g.name] += 1
            if float(rng.random()) < share:
                self.role[cid] = ("exit", g)
                self.assigned[g.name] += 1

    # -- 3. lateral targets -----------------------------------------------------

    def retarget(self, st, cids: np.ndarray, xf: dict[int, float]) -> None:
        """Advance each ramp car's role from its position; new targets go into ``xf`` and :attr:`retargeted`."""
        self.retargeted = []
        if not self.role or not cids.shape[0]:
            return
        rows = np.flatnonzero(np.isin(cids, np.fromiter(self.role, dtype=np.int64, count=len(self.role))))
        g_x = self.g_x if self.g_x > 0 else 1.0
        for r in rows.tolist():
            cid = int(cids[r])
            kind, g = self.role[cid]
            y = float(st.y[r])
            target = None
            if kind == "merge" and y >= g.wall_end_y_m:
                if self._free_beside(st, r, g.target_x_m):
                    self.yielding.pop(cid, None)
                    target = g.target_x_m
                    self.role[cid] = ("merging", g)
                    self.merged[g.name] += 1
                else:  # no gap beside it yet: it yields (brakes, :meth:`yield_to`) and edges in beside the car
                    # there, a body width plus 0.3 m off the target, never nearer the taper than 0.3 m
                    self.yielding[cid] = self._stop_y(g)
                    edge = g.target_x_m + g.sign * (self.car_width_m + 0.3)
                    face = g.taper_x(y + self.car_length_m) - g.sign * (0.5 * self.car_width_m + 0.3)
                    target = min(g.centre_x_m, edge, face) if g.sign > 0 else max(g.centre_x_m, edge, face)
                    target = round(target / 0.25) * 0.25  # (in steps of 0.25 m: not a new x_f every tick)
            elif kind == "merging":  # steering in: it must not outrun its lateral move through the taper
                outer = float(st.x[r]) + g.sign * (0.5 * self.car_width_m + 0.3)
                if y > g.taper_end_y_m or g.sign * (float(st.x[r]) - g.target_x_m) < 0.5:
                    del self.role[cid]
                    self.squeezed.pop(cid, None)
                else:
                    frac = min(max((g.lane_out_m - outer) / (g.lane_out_m - g.wall_x_m), 0.0), 1.0)
                    self.squeezed[cid] = g.wall_end_y_m + frac * (g.taper_end_y_m - g.wall_end_y_m)
            elif kind == "exit" and y >= g.start_y_m:
                x_now = xf.get(cid, st.x[r] / g_x) * g_x
                ready = abs(x_now - g.target_x_m) < 1e-9 and abs(st.x[r] - g.target_x_m) < 0.5
                if y >= g.wall_end_y_m and ready:  # level with the opening, at its side: out through it
                    target, self.role[cid] = g.centre_x_m, ("diverge", g)
                elif y < g.taper_end_y_m - self.car_length_m:
                    target = self._step_towards(st, r, x_now, g.target_x_m)
                else:  # never reached the exit's side in time: stays on the road to its end
                    del self.role[cid]
                    self.missed[g.name] += 1
            elif kind == "diverge" and y > g.taper_end_y_m:
                target = g.target_x_m
                del self.role[cid]
                self.missed[g.name] += 1
            if target is not None:
                v = target / g_x
                if xf.get(cid) != v:
                    xf[cid] = v
                    self.retargeted.append((cid, v))

    def _step_towards(self, st, r: int, x_now: float, x_target: float) -> float | None:
        """The next lateral place of a car changing place towards ``x_target``: one ``g_x`` at a time, once
        it has reached its current place (within 0.5 m) and the next place is free beside it (no body across
        it within a car length plus 2 m along the road); None: stay."""
        if abs(x_now - x_target) < 1e-9 or abs(st.x[r] - x_now) > 0.5:
            return None
        step = self.g_x if self.g_x > 0 else abs(x_target - x_now)
        nxt = x_now + math.copysign(min(step, abs(x_target - x_now)), x_target - x_now)
        return nxt if self._free_beside(st, r, nxt) else None

    def _free_beside(self, st, r: int, x_m: float) -> bool:
        """Whether no other body is across lateral place ``x_m`` (within a car width plus 0.5 m) within a car
        length plus 2 m along the road of car ``r``: the gap a car changing place (or merging) waits for."""
        near = (np.abs(st.y - st.y[r]) < self.car_length_m + 2.0) & (np.abs(st.x - x_m) < self.car_width_m + 0.5)
        near[r] = False
        return not bool(near.any())

    def _stop_y(self, g: RampGeometry) -> float:
        """Where a yielding car's front must stop: where the taper's face comes within 0.3 m of the body of a
        car waiting beside the target place (a body width plus 0.3 m off it, :meth:`retarget`)."""
        outer = g.target_x_m + g.sign * (1.5 * self.car_width_m + 0.6)
        frac = min(max((g.lane_out_m - outer) / (g.lane_out_m - g.wall_x_m), 0.0), 1.0)
        return g.wall_end_y_m + frac * (g.taper_end_y_m - g.wall_end_y_m)

    def yield_to(self, ids: np.ndarray, ay: np.ndarray, st) -> np.ndarray:
        """The Y commands with every yielding ramp car braking at least :data:`YIELD_MPS2`, harder when needed to
        stop its front before its stop point (a car level with another is no predecessor of it, so no law
        makes the gap: the merging car falls behind, or waits at the taper's end, as at a real ramp); and a
        merged car still in the taper braking once stopping before the taper's face would need more than
        :data:`SQUEEZE_MPS2` (it drives faster than it steers in)."""
        if not self.yielding and not self.squeezed:
            return ay
        ay = np.array(ay, dtype=float, copy=True)
        for table, floor in ((self.yielding, YIELD_MPS2), (self.squeezed, None)):
            if not table:
                continue
            cids = np.fromiter(table, dtype=np.int64, count=len(table))
            rows = np.searchsorted(ids, cids)
            ok = rows < ids.shape[0]
            ok[ok] = ids[rows[ok]] == cids[ok]
            rows, cids = rows[ok], cids[ok]
            if not rows.shape[0]:
                continue
            stop = np.array([table[int(c)] for c in cids])
            room = np.maximum(stop - (st.y[rows] + 0.5 * self.car_length_m), 0.1)
            need = np.maximum(st.vy[rows], 0.0) ** 2 / (2.0 * room)
            if floor is not None:
                need = np.maximum(need, floor)
                self.yield_ticks += int(rows.shape[0])
            else:
                keep = need > SQUEEZE_MPS2
                rows, need = rows[keep], need[keep]
                self.squeeze_ticks += int(rows.shape[0])
            ay[rows] = np.minimum(ay[rows], -need)
        return ay

    # -- 4. turning ---------------------------------------------------------------

    @staticmethod
    def turn(world) -> None:
        st = world.read()
        turn_bodies(world, st.vx, st.vy)

    # -- summary -----------------------------------------------------------------

    def summary(self) -> dict:
        """The summary's ``ramps.<name>``: per on-ramp the cars entered and merged, per off-ramp the cars
        offered an exit, given it, left by it and missed it, with the travel times."""
        out = {}
        for n, g in self.geoms.items():
            tt = np.asarray(self.travel[n])
            if g.kind == "on":
                out[n] = {"kind": "on", "entered": self.entered[n], "merged": self.merged[n],
                          "yield_car_ticks": self.yield_ticks, "squeeze_car_ticks": self.squeeze_ticks,
                          "merge_y_m": g.wall_end_y_m, "target_x_m": g.target_x_m}
            else:
                out[n] = {"kind": "off", "offered": self.offered[n], "assigned": self.assigned[n],
                          "left": self.left[n], "missed": self.missed[n], "diverge_y_m": g.wall_end_y_m,
                          "target_x_m": g.target_x_m,
                          "travel_time_s": ({"mean": float(tt.mean()), "min": float(tt.min()),
                                             "max": float(tt.max())} if tt.size else None)}
        return out
