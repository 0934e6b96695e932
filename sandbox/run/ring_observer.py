"""The ring's observer (docs/rings.md): Sugiyama's figures and the growth of a perturbation, in ``summary.ring``.

Stands in, on a ring, for the observers that need a leader and levels (the theory monitor, the ideal
twin, the string-stability and noise monitors, the law monitor): a ring has neither. It samples the fleet
every ``sample_s`` of simulated time and reports:

* ``jam_time_s``: the first time any car's speed falls below a third of the initial cruising speed (the
  fleet's mean speed at t = 0); None when no car ever does (free flow);
* ``wave_speed_kmh``: the jam's speed against the ground (:func:`sandbox.model.ring_wave.wave_speed_mps`,
  negative: backwards), fitted over the *fit window*: the second half of the time from the jam's onset
  to the end of the run (the wave has formed); None without a jam;
* ``mean_speed_mps`` and ``speed_spread_mps``: the mean and the standard deviation of every car's speed
  over the fit window (without a jam: the run's second half);
* ``min_speed_mps``: the lowest speed any car had;
* ``min_arc_gap_m``: the smallest bumper-to-bumper gap along the ring over the run, the seam included
  (single file: the arc distance to the next car ahead less the car length; the contact guard's
  ``contacts.min_gap_m`` does not see pairs across the seam, pymunk's contacts do);
* ``spacing_rate_per_s``: the least-squares slope of ``log`` of the RMS arc-gap error (against ``L/N``)
  over the run's second half: the perturbation's decay (< 0) or growth (> 0) rate.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.ring_wave import arc_gaps, wave_speed_mps
from sandbox.spec.scenario import RING_FIGURES, Scenario

__all__ = ["RING_FIGURES", "RingObserver", "describe_ring"]


def _num(v) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


class RingObserver:
    """Samples a ring's cars and fits the jam's wave (see the module docstring)."""

    def __init__(self, scn: Scenario, sample_s: float = 0.5):
        self.length_m = float(scn.road.ring_length_m)
        self.car_length_m = float(scn.car.length_m)
        self.min_gap = math.inf
        self.every = max(1, round(sample_s / scn.time.dt_s))
        self.t: list[float] = []
        self.y_slow: list[float] = []
        self.speeds: list[np.ndarray] = []
        self.gap_rms: list[float] = []
        self.v_init: float | None = None
        self.jam_time_s: float | None = None
        self.min_speed = math.inf

    def on_tick(self, view) -> None:
        vy = view.state.vy
        if vy.shape[0] == 0:
            return
        if self.v_init is None:
            self.v_init = float(vy.mean())
        slow = int(np.argmin(vy))
        self.min_speed = min(self.min_speed, float(vy[slow]))
        if self.jam_time_s is None and vy[slow] < self.v_init / 3.0:
            self.jam_time_s = view.t_s
        y = view.state.y
        gaps = arc_gaps(y, self.length_m)
        self.min_gap = min(self.min_gap, float(gaps.min()) - self.car_length_m)
        if view.tick % self.every and not view.last:
            return
        self.t.append(view.t_s)
        self.y_slow.append(float(y[slow]))
        self.speeds.append(vy.copy())
        err = gaps - self.length_m / y.shape[0]
        self.gap_rms.append(float(np.sqrt(np.mean(err * err))))

    def summary(self) -> dict:
        t = np.array(self.t)
        out: dict = {"length_m": self.length_m, "initial_speed_mps": self.v_init,
                     "jam_threshold_mps": None if self.v_init is None else self.v_init / 3.0,
                     "jam_time_s": self.jam_time_s, "min_speed_mps": _num(self.min_speed),
                     "min_arc_gap_m": _num(self.min_gap)}
        if t.shape[0] == 0:
            return {"ring": out}
        end = float(t[-1])
        start = self.jam_time_s + 0.5 * (end - self.jam_time_s) if self.jam_time_s is not None else 0.5 * end
        win = t >= start
        wave = wave_speed_mps(t[win], np.array(self.y_slow)[win], self.length_m) if self.jam_time_s is not None \
            else math.nan
        v = np.concatenate([self.speeds[i] for i in np.flatnonzero(win)]) if win.any() else np.zeros(0)
        half = t >= 0.5 * end
        rms = np.array(self.gap_rms)[half]
        rate = math.nan
        if rms.shape[0] >= 2 and np.all(rms > 0):
            rate = float(np.polyfit(t[half] - t[half].mean(), np.log(rms), 1)[0])
        out.update({"fit_window_s": [start, end], "samples": int(win.sum()),
                    "wave_speed_mps": _num(wave), "wave_speed_kmh": _num(wave * 3.6),
                    "mean_speed_mps": _num(float(v.mean())) if v.size else None,
                    "speed_spread_mps": _num(float(v.std())) if v.size else None,
                    "spacing_error_rms_m": _num(self.gap_rms[-1]), "spacing_rate_per_s": _num(rate)})
        return {"ring": out}


def describe_ring(section: dict) -> str:
    """One line of a ring's figures, as ``laneless run`` and ``laneless check`` print them."""
    def f(key: str, fmt: str, unit: str) -> str:
        v = section.get(key)
        return "none" if v is None else f"{v:{fmt}} {unit}"

    jam = section.get("jam_time_s")
    return (f"ring ({section['length_m']:g} m): "
            + (f"jam at {jam:g} s (a car below {section['jam_threshold_mps']:.3g} m/s), wave "
               f"{f('wave_speed_kmh', '.3g', 'km/h')}" if jam is not None else "no jam (free flow)")
            + f"; mean speed {f('mean_speed_mps', '.3g', 'm/s')}, spread {f('speed_spread_mps', '.3g', 'm/s')}, "
              f"lowest {f('min_speed_mps', '.3g', 'm/s')}; closest {f('min_arc_gap_m', '.3g', 'm')}; "
              f"spacing error rate {f('spacing_rate_per_s', '.3g', '1/s')}")
