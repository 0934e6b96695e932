"""Cars never reverse, in the tick: the longitudinal commands clipped by
:func:`sandbox.model.stopping.never_reverse` over the control period, and the clip's record.

A car's speed along the road never goes below zero: a car that would pass through zero brakes to a
stop instead (issue 22, item 6). Applied in the act stage, after the class limits (``saturate``), so it
only ever lowers a braking command. Counted and reported like saturation: the summary's
``no_reverse`` section and a line of ``laneless run``; an event the first time a car is stopped.
"""

from __future__ import annotations

import numpy as np

from sandbox.model.stopping import never_reverse
from sandbox.run.records import Recorder

__all__ = ["ReverseLog"]

#: Events per run about single cars braking to a stop; later ones are counted only.
MAX_CAR_EVENTS = 50


class ReverseLog:
    """Clips one run's longitudinal commands so that no car reverses, and counts the clips."""

    def __init__(self, recorder: Recorder):
        self.recorder = recorder
        self.car_ticks = 0
        """Car-ticks on which a command was raised."""
        self.ticks = 0
        """Ticks on which any car's command was raised."""
        self.per_car: dict[int, int] = {}
        self.first: dict[int, int] = {}
        """Car id -> the first tick its command was raised."""
        self.events = 0

    def apply(self, tick: int, t_s: float, ids: np.ndarray, ay: np.ndarray, vy: np.ndarray,
              dt_s: float) -> np.ndarray:
        """``ay`` with every command that would take a car below zero speed raised to stop it instead."""
        if ay.shape[0] == 0:
            return ay
        # The common case, no car near zero speed: the extremes decide it (every rounded step is monotonic, so
        # fl(vy_i + fl(ay_i dt)) >= fl(min vy + fl(min ay dt)) for dt > 0), two reductions and no temporaries;
        # else the test of every car (the same answer whenever the extremes' says yes).
        if dt_s > 0 and float(vy.min() + ay.min() * dt_s) > 0.0:
            return ay
        if float((vy + ay * dt_s).min()) > 0.0:
            return ay
        out = never_reverse(ay, vy, dt_s)
        if not out.n_clipped:
            return ay
        self.car_ticks += out.n_clipped
        self.ticks += 1
        for cid in ids[out.clipped].tolist():
            cid = int(cid)
            self.per_car[cid] = self.per_car.get(cid, 0) + 1
            if cid not in self.first:
                self.first[cid] = tick
                if self.events < MAX_CAR_EVENTS:
                    self.events += 1
                    self.recorder.event(tick, t_s, f"car {cid} brakes to a stop (it would reverse)", "INFO")
        return out.ay_mps2

    def summary(self) -> dict:
        """The ``no_reverse`` section of the run summary."""
        first = min(self.first.items(), key=lambda kv: (kv[1], kv[0])) if self.first else None
        return {"cars_stopped": len(self.per_car), "car_ticks": self.car_ticks, "ticks": self.ticks,
                "first": {"car": first[0], "tick": first[1]} if first else None,
                "car_ticks_per_car": {str(k): v for k, v in sorted(self.per_car.items())},
                "note": "commands raised so that no car's speed along the road goes below zero (it brakes to a "
                        "stop); the class limits are applied first"}
