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
* ``min_speed_mps``: the lowest speed any car had (a speed within :data:`ROUNDING_MPS` below zero, the
  rounding of the never-reverse clip that stops a car, reads 0);
* ``min_arc_gap_m``: the smallest bumper-to-bumper gap along the ring over the run, the seam included
  (single file: the arc distance to the next car ahead less the car length; on a ring the contact
  guard's ``contacts.min_gap_m`` measures box gaps across the seam too);
* ``spacing_rate_per_s``: the least-squares slope of ``log`` of the RMS arc-gap error (against ``L/N``)
  over the run's second half: the perturbation's decay (< 0) or growth (> 0) rate;
* ``pre_jam_rate_per_s``: the same slope from half the jam time to the jam (None without a jam): the
  perturbation's growth while it is still small.

With the live theory on (``theory=True``, every run's default) it holds a
:class:`sandbox.run.ring_monitor.RingTheoryMonitor` and adds its verdicts (``predicted``, ``switches``,
``predicted_rate_per_s``, ``predicted_tick_rate_per_s``, ...) and ``theory_check``: the measured
``spacing_rate_per_s`` beside the predicted per-tick rate of the slowest mode, their ratio and whether the
signs agree. The recording gets ``metrics/ring/spacing_error_rms_m`` at every sample.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.ring_wave import arc_gaps, wave_speed_mps
from sandbox.run.ring_monitor import RingTheoryMonitor
from sandbox.run.sink import as_sink
from sandbox.spec.scenario import RING_FIGURES, Scenario

__all__ = ["RING_FIGURES", "ROUNDING_MPS", "RingObserver", "describe_ring"]

#: A speed this little below zero is the rounding of the never-reverse clip (``v + (-v/dt) dt``): reported 0.
ROUNDING_MPS = 1e-9


def _num(v) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


class RingObserver:
    """Samples a ring's cars and fits the jam's wave (see the module docstring)."""

    def __init__(self, scn: Scenario, recorder=None, *, theory: bool = True, sample_s: float = 0.5):
        self.sink = as_sink(recorder)
        self.theory = RingTheoryMonitor(scn, self.sink) if theory else None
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
        if self.theory is not None:
            self.theory.on_tick(view)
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
        self.sink.scalars(view.tick, view.t_s, {"ring/spacing_error_rms_m": self.gap_rms[-1]})

    def summary(self) -> dict:
        t = np.array(self.t)
        out: dict = {"length_m": self.length_m, "initial_speed_mps": self.v_init,
                     "jam_threshold_mps": None if self.v_init is None else self.v_init / 3.0,
                     "jam_time_s": self.jam_time_s,
                     "min_speed_mps": _num(0.0 if -ROUNDING_MPS < self.min_speed < 0.0 else self.min_speed),
                     "min_arc_gap_m": _num(self.min_gap)}
        if self.theory is not None:
            out.update(self.theory.summary())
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
        rate = _log_slope(t[half], rms)
        pre_jam = math.nan
        if self.jam_time_s is not None:  # the growth before the jam: the linear phase
            early = (t >= 0.5 * self.jam_time_s) & (t <= self.jam_time_s)
            pre_jam = _log_slope(t[early], np.array(self.gap_rms)[early])
        out.update({"fit_window_s": [start, end], "samples": int(win.sum()),
                    "wave_speed_mps": _num(wave), "wave_speed_kmh": _num(wave * 3.6),
                    "mean_speed_mps": _num(float(v.mean())) if v.size else None,
                    "speed_spread_mps": _num(float(v.std())) if v.size else None,
                    "spacing_error_rms_m": _num(self.gap_rms[-1]), "spacing_rate_per_s": _num(rate),
                    "pre_jam_rate_per_s": _num(pre_jam)})
        if self.theory is not None:
            out["theory_check"] = _theory_check(out, self.jam_time_s)
        return {"ring": out}


def _log_slope(t: np.ndarray, rms: np.ndarray) -> float:
    """Least-squares slope of ``log rms`` over ``t`` [1/s] (NaN with fewer than two samples or a zero)."""
    if rms.shape[0] < 2 or not np.all(rms > 0):
        return math.nan
    return float(np.polyfit(t - t.mean(), np.log(rms), 1)[0])


def _theory_check(out: dict, jam_time_s: float | None) -> dict:
    """The measured spacing rate beside the predicted per-tick rate of the slowest relative mode: without a jam
    ``spacing_rate_per_s`` (the run's second half), with one ``pre_jam_rate_per_s`` (from half the jam time to
    the jam: the growth while it is still linear)."""
    linear = jam_time_s is None
    measured = out.get("spacing_rate_per_s") if linear else out.get("pre_jam_rate_per_s")
    predicted = out.get("predicted_tick_rate_per_s")
    check: dict = {"measured_rate_per_s": measured,
                   "measured_over": "the run's second half" if linear else "from half the jam time to the jam",
                   "predicted_tick_rate_per_s": predicted,
                   "predicted_rate_per_s": out.get("predicted_rate_per_s"), "ratio": None, "same_sign": None,
                   "linear": linear,
                   "note": "the linear theory predicts a small perturbation's rate, that of the slowest mode once the "
                           "others have died out; after a jam (a car below a third of the initial speed) the waves "
                           "are nonlinear, so a jammed run is measured before its jam"}
    if measured is not None and predicted is not None:
        check["same_sign"] = (measured > 0) == (predicted > 0)
        check["ratio"] = _num(measured / predicted) if predicted != 0 else None
    return check


def _predicted(section: dict) -> str:
    """The live verdict, as the ring line gives it (empty without the live theory)."""
    pred = section.get("predicted")
    if not pred:
        return ""
    live = pred["live"]
    if live.get("stable") is None:
        return f"; predicted: {live['detail']}"
    words = {True: "stable", False: "UNSTABLE", None: "n/a"}
    an = pred.get("analyze") or {}
    crit = an.get("critical_cars") or {}
    if "per_tick_largest_stable" in crit:
        crit_text = (f", critical N {crit['continuous_largest_stable']}/{crit['continuous_largest_stable'] + 1} "
                     f"continuous, {crit['per_tick_largest_stable']}/{crit['per_tick_first_unstable']} per tick")
    elif "per_tick_first_unstable" in crit:
        first = crit["per_tick_first_unstable"]
        crit_text = f", unstable from {first} cars per tick" if first else ", stable up to 2000 cars per tick"
    else:
        crit_text = ""
    chk = section.get("theory_check") or {}
    measured = chk.get("measured_rate_per_s")
    holds = ("" if measured is None or chk.get("same_sign") is None else
             f"; measured {measured:.4g} 1/s{'' if chk['linear'] else ' before the jam'}, "
             f"{'same sign' if chk['same_sign'] else 'OTHER SIGN'}")
    ref = live.get("speed_reference")
    drive = "" if ref is None or ref["holds"] else f", fleet driven at {ref['mean_accel_mps2']:.3g} m/s^2"
    return (f"; predicted per tick {words[live['tick_stable']]} {live['tick_rate_per_s']:.4g} 1/s (continuous "
            f"{words[live['stable']]} {live['rate_per_s']:.4g}){crit_text}{drive}, "
            f"{section.get('switches', 0)} switch(es)" + holds)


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
              f"spacing error rate {f('spacing_rate_per_s', '.3g', '1/s')}" + _predicted(section))
