"""Scripted traffic events (Sections V and VI): the schedule and the run parameters it changes. Pure numpy.

A scenario's ``events:`` list (parsed by :mod:`sandbox.io.scenario` into
``EventSpec`` objects) is turned here into a schedule by tick. Events fire
*between* ticks: at the start of the first tick at or after ``at_s``, before
sensing, in time order (file order breaks ties), so every law of that tick
sees the new parameters. On a tick where nothing fires and nothing is in
progress the cost is one integer comparison (:attr:`EventRunner.next_tick`).

What each action changes (all in the arrays the tick loop reads):

* ``set_x_f`` -- new lateral formation values for some cars (Remark on
  x_f): an impulse effect of Section VI. With the ``recompute`` C policy
  ``C = L x_f`` follows at once; with ``hold`` the named cars recompute their
  own ``z_i`` (see :attr:`EventRunner.c_dirty`).
* ``set_g_y`` / ``set_g_x`` -- new spacing constants, for the whole
  formation or given cars (a "rogue driver" is one car changing its own).
* ``set_leader_speed`` -- v0 of the fictitious leader (A2), as a step or a
  linear ramp over ``ramp_s``.
* ``lane_change`` -- Section V, Lane Change: the car leaves the law and
  becomes an external input following a smooth finite-time trajectory
  (minimum-jerk, zero relative speed and acceleration at both ends) to the
  target x and, with ``level``, the y of that level (``g_y / W`` per level
  behind the leader, in the leader's moving frame). It is tracked by a
  feed-forward PD force, so it is still a pymunk body and still a node that
  the others sense. While it is external its formation coordinate is where
  it is (``x_f,i = (x_i - x_wall) / g_x``), so its neighbours' ``C = L x_f``
  does not drag them along. After ``duration_s`` it rejoins the laws with
  its new x_f.
* ``add_obstacle`` / ``remove_obstacle`` -- an obstacle node appears or goes.

Each action's effect is one method of :class:`EventRunner`, found through :data:`EFFECTS` by the
event's class (which also says whether it is an impulse); a new action adds its class (in
:mod:`sandbox.spec.scenario`), its effect here and its check (:mod:`sandbox.io.validation.events`).

The runner also measures each event's effect for the summary: the peak and
final errors and the settling time until the next event
(:meth:`EventRunner.track`). Theorem 6.1's condition at an impulse is the
theory monitor's (one check, :func:`sandbox.model.analysis.check_impulse`);
the run summary copies its verdict into the event's record.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sandbox.model.graphs import Graph, laplacian_apply
from sandbox.spec.scenario import (
    AddObstacle,
    Event,
    EventSpec,
    LaneChange,
    ObstacleSpec,
    RemoveObstacle,
    SetGX,
    SetGY,
    SetLeaderSpeed,
    SetXF,
)

__all__ = ["EFFECTS", "IMPULSE_ACTIONS", "Effect", "EventRunner", "TargetErrors", "min_jerk", "target_errors"]

#: A tick that never comes.
NEVER = 2**62


def min_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk profile ``s(tau)`` on [0, 1] and its first two derivatives in tau."""
    t = min(max(tau, 0.0), 1.0)
    s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
    ds = 30.0 * t * t * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return s, ds, dds


class TargetErrors(NamedTuple):
    """Distance of the state from the equilibrium of the targets in force."""

    level_gap_m: float
    """max_i |sum_j w_ij (y_j - y_i) - g_y,i| / W: each car's gap to the weighted
    mean of its Y in-neighbours against g_y,i / W (Theorem 3.1 claim 3, per car) [m]."""
    lateral_m: float
    """max_i |x_i - x_wall,i - g_x,i x_f,i| (Theorem 4.1 with C = L x_f) [m]."""
    speed_mps: float
    """max_i max(|v_y,i - v0|, |v_x,i|) [m/s]."""


def target_errors(y_graph: Graph, node_y: np.ndarray, x: np.ndarray, vx: np.ndarray, vy: np.ndarray,
                  x_f: np.ndarray, g_y: np.ndarray, g_x: np.ndarray, left_x: np.ndarray, v0: float, W: float,
                  include: np.ndarray | None = None) -> tuple[TargetErrors, np.ndarray, np.ndarray]:
    """Errors against the targets (per-car ``g_y``, ``g_x``, ``x_f``); cars outside
    ``include`` (lane-changers) are left out. Also returns the per-car gap and
    lateral error vectors (for the Theorem 6.1 norms)."""
    n = x.shape[0]
    gap = -(laplacian_apply(y_graph, node_y, n) + g_y) / W
    lat = x - left_x - g_x * x_f
    speed = np.maximum(np.abs(vy - v0), np.abs(vx))
    if include is not None:
        gap, lat, speed = gap[include], lat[include], speed[include]
    if gap.size == 0:
        return TargetErrors(0.0, 0.0, 0.0), gap, lat
    return (TargetErrors(float(np.abs(gap).max()), float(np.abs(lat).max()), float(speed.max())), gap, lat)


class _Lane(NamedTuple):
    car: int
    """Car index."""
    tick0: int
    t0_s: float
    T_s: float
    x0: float
    r0: float
    """y - leader_y at the start [m]."""
    x1: float
    r1: float
    x_f: float | None
    end_tick: int


class _Instant(NamedTuple):
    """The instant an event fires at: the tick, its time and the state the effect may read."""

    tick: int
    t_s: float
    x: np.ndarray
    y: np.ndarray
    leader_y: float


@dataclass
class FiredEvent:
    """One event that fired: what it did."""

    at_s: float
    tick: int
    action: str
    details: dict
    """The action's own fields as the summary shows them (cars, x_f, g_m, speed_mps, ...)."""

    def as_dict(self) -> dict:
        return {"at_s": self.at_s, "tick": self.tick, "action": self.action, **self.details}


@dataclass
class _Window:
    """Errors measured from an event until the next one (or the end)."""

    at_s: float
    peak_level_gap_error_m: float = 0.0
    peak_lateral_error_m: float = 0.0
    peak_speed_error_mps: float = 0.0
    last_out_s: float = 0.0
    """Last time the errors were outside 1 % of g_y/W and g_x [s]."""
    final: TargetErrors | None = None
    final_t_s: float = 0.0
    closed: bool = False


class EventRunner:
    """Applies a scenario's events to the run's parameter arrays, tick by tick.

    The arrays are owned here and read by the tick loop (and the observers'
    ``TickView``): ``g_y``, ``g_x``, ``external`` per car, ``xf`` the node
    formation values (cars first, shared with the loop), ``v0``, and the
    obstacle set ``obstacle_active``.
    """

    def __init__(self, events: Sequence[EventSpec], obstacles: Sequence[ObstacleSpec], ids: np.ndarray,
                 xf_nodes: np.ndarray, *, W: float, g_y_m: float, g_x_m: float, v0_mps: float, dt_s: float):
        n = ids.shape[0]
        self.ids = ids
        self.n = n
        self.dt = dt_s
        self.W = W
        self.g_y = np.full(n, g_y_m)
        self.g_x = np.full(n, g_x_m)
        self.external = np.zeros(n, dtype=bool)
        self.xf = xf_nodes
        self.v0 = float(v0_mps)
        self.c_dirty = np.ones(n, dtype=bool)
        """Cars that must (re)compute their z_i this tick under the ``hold`` policy."""
        self.g_new = (float(g_y_m), float(g_x_m))
        """The g_y, g_x a car that enters gets (an open road): the scenario's, or the last set for all cars."""
        self.events = list(events)
        specs = list(obstacles) + [e.obstacle for e in self.events if isinstance(e, AddObstacle)]
        self.obstacle_specs = specs
        self.obstacle_index = {o.name: i for i, o in enumerate(specs)}
        self.obstacle_x = np.array([o.x_m for o in specs], dtype=float)
        self.obstacle_y = np.array([o.y_m for o in specs], dtype=float)
        self.obstacle_active = np.zeros(len(specs), dtype=bool)
        self.obstacle_active[: len(obstacles)] = True
        self._obstacles_changed = bool(len(obstacles))
        self._targets_changed = False
        """Set when g_x changed (the right boundary car's x_f depends on it)."""
        self._ticks = [self.tick_of(e.at_s) for e in self.events]
        self._next = 0
        self.next_tick = self._ticks[0] if self._ticks else NEVER
        self._ramp: tuple[float, float, float, float] | None = None
        self._lanes: list[_Lane] = []
        omega = min(1.0, 0.2 / dt_s)
        self.kp, self.kd = omega * omega, 2.0 * omega
        """Lane-change tracking gains [1/s^2, 1/s] (critically damped, stable at dt_s)."""
        self.fired: list[FiredEvent] = []
        self._win: list[_Window] = []

    # -- schedule ------------------------------------------------------------

    def tick_of(self, at_s: float) -> int:
        """First tick at or after ``at_s``."""
        return int(math.ceil(at_s / self.dt - 1e-9))

    @property
    def busy(self) -> bool:
        """A ramp or a lane change is in progress (work every tick)."""
        return self._ramp is not None or bool(self._lanes)

    @property
    def lane_changing(self) -> bool:
        """A lane change is in progress (its car is driven by :meth:`drive`)."""
        return bool(self._lanes)

    def take_obstacle_change(self) -> bool:
        """Whether the obstacle set changed since the last call (the bodies must follow)."""
        changed, self._obstacles_changed = self._obstacles_changed, False
        return changed

    def take_target_change(self) -> bool:
        """Whether g_x changed since the last call (the right boundary cars' x_f must follow)."""
        changed, self._targets_changed = self._targets_changed, False
        return changed

    def car_index(self, car_id: int) -> int:
        i = int(np.searchsorted(self.ids, car_id))
        assert i < self.n and self.ids[i] == car_id, car_id
        return i

    def _cars(self, ev) -> np.ndarray:
        if not ev.cars:
            return np.arange(self.n)
        return np.searchsorted(self.ids, np.asarray(ev.cars))

    def absent(self, ev) -> list[int]:
        """The cars an event names that are not on the road now (an open road: not entered yet, or left)."""
        named = list(getattr(ev, "cars", ()) or ()) + ([ev.car] if isinstance(ev, LaneChange) else [])
        if not named:
            return []
        i = np.minimum(np.searchsorted(self.ids, named), max(self.n - 1, 0))
        here = (self.ids[i] == np.asarray(named)) if self.n else np.zeros(len(named), dtype=bool)
        return [int(c) for c, h in zip(named, here) if not h]

    def follow(self, ids: np.ndarray, xf_nodes: np.ndarray) -> list[tuple[str, str]]:
        """The fleet changed (an open road): the per-car arrays follow the cars by id (a car that entered gets
        :attr:`g_new`); a lane change whose car left ends. Returns event-log messages."""
        old, n = self.ids, ids.shape[0]
        pos = np.minimum(np.searchsorted(old, ids), max(old.shape[0] - 1, 0))
        same = (old[pos] == ids) if old.shape[0] else np.zeros(n, dtype=bool)
        g_y, g_x = np.full(n, self.g_new[0]), np.full(n, self.g_new[1])
        g_y[same], g_x[same] = self.g_y[pos[same]], self.g_x[pos[same]]
        ext = np.zeros(n, dtype=bool)
        ext[same] = self.external[pos[same]]
        dirty = np.ones(n, dtype=bool)
        dirty[same] = self.c_dirty[pos[same]]
        msgs, lanes = [], []
        for ln in self._lanes:
            cid = int(old[ln.car])
            k = int(np.searchsorted(ids, cid))
            if k < n and ids[k] == cid:
                lanes.append(ln._replace(car=k))
            else:
                msgs.append((f"lane_change: car {cid} left the road before its lane change ended", "WARN"))
        self.ids, self.n, self.xf = ids, n, xf_nodes
        self.g_y, self.g_x, self.external, self.c_dirty, self._lanes = g_y, g_x, ext, dirty, lanes
        return msgs

    # -- per tick ------------------------------------------------------------

    def advance(self, tick: int, t_s: float, x: np.ndarray, y: np.ndarray, leader_y: float,
                left_x: np.ndarray) -> list[tuple[str, str]]:
        """Run ramps and lane changes and fire the events due at ``tick``; returns
        ``(text, level)`` messages for the recording's event log.

        Theorem 6.1 at an impulse is checked once, by the theory monitor
        (:func:`sandbox.model.analysis.check_impulse`), which sees the graphs
        and targets of the whole instant.
        """
        msgs: list[tuple[str, str]] = []
        self.c_dirty[:] = False
        if self._ramp is not None:
            t0, t1, va, vb = self._ramp
            frac = min(1.0, (t_s - t0) / (t1 - t0))
            self.v0 = va + (vb - va) * frac
            if frac >= 1.0:
                self._ramp = None
                msgs.append((f"leader speed ramp done: v0 = {vb:g} m/s", "INFO"))
        if self._lanes:
            keep = []
            for ln in self._lanes:
                if tick >= ln.end_tick:
                    msgs.append(self._rejoin(ln, x, left_x))
                else:
                    keep.append(ln)
            self._lanes = keep
            ext = np.array([ln.car for ln in keep], dtype=np.int64)
            if ext.size:
                # An external car's formation coordinate is where it is (module docstring).
                self.xf[ext] = (x[ext] - left_x[ext]) / np.where(self.g_x[ext] > 0, self.g_x[ext], 1.0)
        while tick >= self.next_tick:
            ev = self.events[self._next]
            self._next += 1
            self.next_tick = self._ticks[self._next] if self._next < len(self._ticks) else NEVER
            msgs.append(self._fire(ev, tick, t_s, x, y, leader_y))
        return msgs

    def _fire(self, ev, tick, t_s, x, y, leader_y) -> tuple[str, str]:
        """Apply one event through its class's effect (:data:`EFFECTS`) and keep its record."""
        gone = self.absent(ev)
        if gone:  # an open road: the car has not entered yet or has left
            text = (f"{ev.action} at {ev.at_s:g} s: car(s) {gone} not on the road (not entered yet, or left): "
                    "the event is skipped")
            self.fired.append(FiredEvent(ev.at_s, tick, ev.action, {"skipped": text}))
            return text, "WARN"
        text, details = EFFECTS[type(ev)].apply(self, ev, _Instant(tick, t_s, x, y, leader_y))
        self.fired.append(FiredEvent(ev.at_s, tick, ev.action, details))
        return text, "INFO"

    # -- the effects, one per event class (EFFECTS) --------------------------------
    # Each returns the event log's line and the fields the summary shows.

    def _set_x_f(self, ev: SetXF, now: _Instant) -> tuple[str, dict]:
        idx = self._cars(ev)
        self.xf[idx] = np.asarray(ev.values)
        self.c_dirty[idx] = True
        return f"set_x_f: cars {list(ev.cars)} -> x_f {list(ev.values)}", dict(cars=list(ev.cars), x_f=list(ev.values))

    def _set_g(self, ev: SetGY | SetGX, now: _Instant) -> tuple[str, dict]:
        idx = self._cars(ev)
        (self.g_y if isinstance(ev, SetGY) else self.g_x)[idx] = ev.g_m
        if not ev.cars:  # every car: those that enter later too
            self.g_new = (ev.g_m, self.g_new[1]) if isinstance(ev, SetGY) else (self.g_new[0], ev.g_m)
        self._targets_changed = self._targets_changed or isinstance(ev, SetGX)
        who = "all cars" if not ev.cars else f"cars {list(ev.cars)}"
        return f"{ev.action}: {who} -> {ev.g_m:g} m", dict(cars=list(ev.cars) or "all", g_m=ev.g_m)

    def _set_leader_speed(self, ev: SetLeaderSpeed, now: _Instant) -> tuple[str, dict]:
        if ev.ramp_s > 0:
            self._ramp = (now.t_s, now.t_s + ev.ramp_s, self.v0, ev.speed_mps)
            text = f"set_leader_speed: v0 {self.v0:g} -> {ev.speed_mps:g} m/s over {ev.ramp_s:g} s"
        else:
            text = f"set_leader_speed: v0 {self.v0:g} -> {ev.speed_mps:g} m/s"
            self.v0 = ev.speed_mps
        return text, dict(speed_mps=ev.speed_mps, ramp_s=ev.ramp_s)

    def _lane_change(self, ev: LaneChange, now: _Instant) -> tuple[str, dict]:
        i = self.car_index(ev.car)
        gap = float(np.mean(self.g_y)) / self.W
        r0 = float(now.y[i] - now.leader_y)
        r1 = -ev.to_level * gap if ev.to_level is not None else r0
        ln = _Lane(i, now.tick, now.t_s, ev.duration_s, float(now.x[i]), r0, ev.to_x_m, r1, ev.to_x_f,
                   now.tick + max(1, int(round(ev.duration_s / self.dt))))
        self._lanes.append(ln)
        self.external[i] = True
        lvl = f", level {ev.to_level}" if ev.to_level is not None else ""
        text = (f"lane_change: car {ev.car} leaves the law at x = {now.x[i]:.1f} m for x = {ev.to_x_m:g} m{lvl} "
                f"over {ev.duration_s:g} s (external input)")
        return text, dict(car=ev.car, to_x_m=ev.to_x_m, to_level=ev.to_level, duration_s=ev.duration_s)

    def _add_obstacle(self, ev: AddObstacle, now: _Instant) -> tuple[str, dict]:
        k = self.obstacle_index[ev.obstacle.name]
        self.obstacle_active[k] = True
        self._obstacles_changed = True
        o = ev.obstacle
        text = f"add_obstacle {o.name} (node O{k}) at x = {o.x_m:g} m, y = {o.y_m:g} m"
        return text, dict(name=o.name, x_m=o.x_m, y_m=o.y_m, node=f"O{k}")

    def _remove_obstacle(self, ev: RemoveObstacle, now: _Instant) -> tuple[str, dict]:
        k = self.obstacle_index[ev.name]
        self.obstacle_active[k] = False
        self._obstacles_changed = True
        return f"remove_obstacle {ev.name} (node O{k})", dict(name=ev.name, node=f"O{k}")

    def _rejoin(self, ln: _Lane, x: np.ndarray, left_x: np.ndarray) -> tuple[str, str]:
        i = ln.car
        gx = self.g_x[i] if self.g_x[i] > 0 else 1.0
        xf = ln.x_f if ln.x_f is not None else (ln.x1 - float(left_x[i])) / gx
        self.xf[i] = xf
        self.external[i] = False
        self.c_dirty[i] = True
        return (f"lane_change done: car {int(self.ids[i])} rejoins the laws at x = {x[i]:.1f} m with x_f = {xf:g}",
                "INFO")

    def drive(self, t_s: float, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, leader_y: float,
              ax: np.ndarray, ay: np.ndarray) -> None:
        """Overwrite the accelerations of lane-changing cars with their tracking law
        ``a = a_ref + kp (p_ref - p) + kd (v_ref - v)`` (in place)."""
        for ln in self._lanes:
            tau = (t_s - ln.t0_s) / ln.T_s
            s, ds, dds = min_jerk(tau)
            T = ln.T_s
            xr = ln.x0 + (ln.x1 - ln.x0) * s
            yr = leader_y + ln.r0 + (ln.r1 - ln.r0) * s
            vxr = (ln.x1 - ln.x0) * ds / T
            vyr = self.v0 + (ln.r1 - ln.r0) * ds / T
            i = ln.car
            ax[i] = (ln.x1 - ln.x0) * dds / (T * T) + self.kp * (xr - x[i]) + self.kd * (vxr - vx[i])
            ay[i] = (ln.r1 - ln.r0) * dds / (T * T) + self.kp * (yr - y[i]) + self.kd * (vyr - vy[i])

    # -- measurement ---------------------------------------------------------

    def track(self, t_s: float, err: TargetErrors) -> None:
        """Fold one measurement into the window of the latest fired events (peak,
        final, last time outside 1 % of g_y/W and g_x)."""
        if not self.fired:
            return
        if len(self._win) < len(self.fired):
            # A newer event closes the windows of the older ones (same-time events share one).
            new_at = self.fired[-1].at_s
            for rec, w in zip(self.fired, self._win):
                if rec.at_s < new_at:
                    w.closed = True
            for rec in self.fired[len(self._win):]:
                self._win.append(_Window(rec.at_s, last_out_s=rec.at_s))
        tol_gap = 0.01 * float(np.mean(self.g_y)) / self.W
        tol_lat = 0.01 * float(np.min(self.g_x)) if self.g_x.size else 0.0
        out = err.level_gap_m > tol_gap or err.lateral_m > tol_lat
        for w in self._win:
            if w.closed:
                continue
            w.peak_level_gap_error_m = max(w.peak_level_gap_error_m, err.level_gap_m)
            w.peak_lateral_error_m = max(w.peak_lateral_error_m, err.lateral_m)
            w.peak_speed_error_mps = max(w.peak_speed_error_mps, err.speed_mps)
            w.final = err
            w.final_t_s = t_s
            if out:
                w.last_out_s = t_s

    def summary(self) -> list[dict]:
        """One record per fired event: what it did, its peak and final errors, and
        ``settle_s`` (time from the event until the errors stayed within 1 % of
        g_y/W and g_x up to the next event or the end; None when they did not)."""
        out = []
        for k, rec in enumerate(self.fired):
            r = rec.as_dict()
            w = self._win[k] if k < len(self._win) else None
            if w is not None and w.final is not None:
                f = w.final
                r.update(peak_level_gap_error_m=w.peak_level_gap_error_m, peak_lateral_error_m=w.peak_lateral_error_m,
                         peak_speed_error_mps=w.peak_speed_error_mps)
                r.update(final_level_gap_error_m=f.level_gap_m, final_lateral_error_m=f.lateral_m,
                         final_speed_error_mps=f.speed_mps, window_end_s=w.final_t_s)
                settled = w.last_out_s < w.final_t_s
                r["settle_s"] = (w.last_out_s - rec.at_s) if settled else None
            out.append(r)
        return out


class Effect(NamedTuple):
    """What an event class does to the run (the event runner's entry for it)."""

    apply: Callable[[EventRunner, Event, _Instant], tuple[str, dict]]
    """Change the runner's arrays; return the event log's line and the summary's fields."""
    impulse: bool = False
    """It jumps the targets: an impulse effect of Section VI, whose condition (Theorem 6.1) the theory
    monitor checks at that tick."""


#: Each event class's effect: the one place the runner tells the actions apart.
EFFECTS: dict[type[Event], Effect] = {
    SetXF: Effect(EventRunner._set_x_f, impulse=True),
    SetGY: Effect(EventRunner._set_g, impulse=True),
    SetGX: Effect(EventRunner._set_g, impulse=True),
    SetLeaderSpeed: Effect(EventRunner._set_leader_speed),
    LaneChange: Effect(EventRunner._lane_change),
    AddObstacle: Effect(EventRunner._add_obstacle),
    RemoveObstacle: Effect(EventRunner._remove_obstacle),
}
#: The actions that jump the targets (impulse effects, Section VI).
IMPULSE_ACTIONS = tuple(cls.action for cls, effect in EFFECTS.items() if effect.impulse)
