"""Actuation limits in the tick: the commands clipped at each car's class limits,
the ticks each car spends saturated, and an event when a car starts and stops saturating.

The clipping itself is :func:`sandbox.model.vehicles.saturate` (per axis; its docstring says why).
On every recorded tick it streams ``metrics/saturation/cars`` (the cars saturated on that tick),
``metrics/saturation/max_share`` (the largest share of ticks any car has spent saturated so far) and
``metrics/saturation/share/<class>`` (the class's mean share so far).
While any car saturates, the closed loop is no longer the linear system the paper's theorems (and
the theory monitor's predictions) are about: the events say so from the tick that decides the
commands, so they are exact to the tick, and say when the linear theory applies again.
"""

from __future__ import annotations

import numpy as np

from sandbox.model.vehicles import Fleet, saturate
from sandbox.run.records import Recorder
from sandbox.run.sink import as_sink

__all__ = ["SaturationLog"]

#: Events per run about single cars starting or stopping to saturate; later ones are counted only.
MAX_CAR_EVENTS = 200


class SaturationLog:
    """Clips the commands of one run and keeps its saturation record."""

    def __init__(self, fleet: Fleet, ids: np.ndarray, recorder: Recorder, record_every: int = 1):
        self.fleet = fleet
        self.ids = ids
        self.recorder = recorder
        self.sink = as_sink(recorder)
        self.every = max(int(record_every), 1)
        n = ids.shape[0]
        self.ticks_x = np.zeros(n, dtype=np.int64)
        self.ticks_y = np.zeros(n, dtype=np.int64)
        self.ticks_any = np.zeros(n, dtype=np.int64)
        self.ticks = 0
        self._prev = np.zeros(n, dtype=bool)
        self.first_tick: dict[int, int] = {}
        """Car id -> first tick it saturated."""
        self.episodes = 0
        self.events: list[dict] = []
        """The first :data:`MAX_CAR_EVENTS` starts and stops (each also a recorder event)."""
        self.events_dropped = 0
        self.linear_since: int | None = 0
        """Tick since which no car saturates (None: some car saturates now)."""
        self.nonlinear_ticks = 0

    def apply(self, tick: int, t_s: float, ax: np.ndarray, ay: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The commands clipped at the limits; events for the cars whose saturation changed."""
        ax_c, ay_c, sx, sy = saturate(ax, ay, self.fleet)
        now = sx | sy
        self.ticks += 1
        self.ticks_x += sx
        self.ticks_y += sy
        self.ticks_any += now
        changed = now != self._prev
        if changed.any():
            self._changes(tick, t_s, np.flatnonzero(changed), now, ax, ay, sx, sy)
        if now.any():
            self.nonlinear_ticks += 1
        self._prev = now
        if tick % self.every == 0:
            self._stream(tick, t_s, now)
        return ax_c, ay_c

    def _stream(self, tick: int, t_s: float, now: np.ndarray) -> None:
        share = self.ticks_any / self.ticks
        f = self.fleet
        per_class = np.bincount(f.class_index, weights=share, minlength=len(f.names))
        counts = np.bincount(f.class_index, minlength=len(f.names))
        values = {"saturation/cars": float(np.count_nonzero(now)), "saturation/max_share": float(share.max())}
        values.update({f"saturation/share/{name}": float(per_class[k] / counts[k])
                       for k, name in enumerate(f.names) if counts[k]})
        self.sink.scalars(tick, t_s, values)

    def _changes(self, tick, t_s, rows, now, ax, ay, sx, sy) -> None:
        f, rec = self.fleet, self.recorder
        for i in rows:
            cid = int(self.ids[i])
            cls = f.class_of(i)
            if now[i]:
                self.episodes += 1
                self.first_tick.setdefault(cid, tick)
                parts = []
                if sy[i]:
                    lim = f.max_accel_mps2[i] if ay[i] > 0 else -f.max_brake_mps2[i]
                    parts.append(f"a_y = {ay[i]:.3g} commanded, limit {lim:.3g} m/s^2")
                if sx[i]:
                    parts.append(f"a_x = {ax[i]:.3g} commanded, limit +-{f.max_lateral_accel_mps2[i]:.3g} m/s^2")
                text = f"car {cid} ({cls}) saturates ({'; '.join(parts)})"
                kind = "start"
            else:
                text = f"car {cid} ({cls}) is back within its limits"
                kind = "stop"
            if len(self.events) < MAX_CAR_EVENTS:
                rec.event(tick, t_s, text, "WARN" if kind == "start" else "INFO")
                self.events.append({"tick": tick, "t_s": t_s, "car": cid, "class": cls, "what": kind})
            else:
                self.events_dropped += 1
        was_linear = self.linear_since is not None
        if was_linear and now.any():
            self.linear_since = None
            cars = [int(c) for c in self.ids[now][:10]]
            rec.event(tick, t_s, f"the linear theory stops applying: car(s) {cars} saturate", "WARN")
        elif not was_linear and not now.any():
            self.linear_since = tick
            rec.event(tick, t_s, "the linear theory applies again: no car saturates", "INFO")

    def summary(self) -> dict:
        """The ``saturation`` section of the run summary."""
        n = max(self.ticks, 1)
        share = self.ticks_any / n
        per_class = {}
        for k, name in enumerate(self.fleet.names):
            m = self.fleet.class_index == k
            if m.any():
                per_class[name] = {"cars": int(m.sum()), "cars_saturated": int((self.ticks_any[m] > 0).sum()),
                                   "mean_share": float(share[m].mean()), "max_share": float(share[m].max())}
        first = min(self.first_tick.items(), key=lambda kv: (kv[1], kv[0])) if self.first_tick else None
        return {
            "ticks": self.ticks,
            "share_per_car": {str(int(c)): float(s) for c, s in zip(self.ids, share)},
            "share_y_per_car": {str(int(c)): float(s) for c, s in zip(self.ids, self.ticks_y / n)},
            "share_x_per_car": {str(int(c)): float(s) for c, s in zip(self.ids, self.ticks_x / n)},
            "per_class": per_class,
            "first": {"car": first[0], "tick": first[1]} if first else None,
            "first_tick_per_car": {str(k): v for k, v in sorted(self.first_tick.items())},
            "episodes": self.episodes,
            "nonlinear_ticks": self.nonlinear_ticks,
            "linear_at_end": self.linear_since is not None,
            "events": self.events,
            "events_dropped": self.events_dropped,
        }
