"""Cost of the live theory per component on an open road (issue 22, item 8), beside the other observers.

Usage::

    python benchmarks/open_theory.py                 # 1,000 and 10,000 cars
    python benchmarks/open_theory.py --cars 1000 --duration 20

The road starts filled: ``cars / 3`` levels of 3 cars ``g_y / W`` = 20 m apart at the free speed, a Poisson
source at 8,000 veh/h (near the road's capacity of 8,100 veh/h) and the exit past the last level, so the
fleet changes every few ticks. Each observer is wrapped in a timer that reads the thread's CPU clock
around ``on_tick``; the whole run's CPU time is printed beside it (the monitor's share is its time over
the run's).
"""

from __future__ import annotations

import argparse
import time

from sandbox.io.scenario import parse_scenario
from sandbox.run.assembly import observers_for
from sandbox.run.tick import Pipeline


def scenario_text(cars: int, duration_s: float) -> str:
    levels = cars // 3
    return f"""name: open_theory_{cars}
seed: 3
time: {{dt_s: 0.05, substeps: 1, duration_s: {duration_s}, record_every: 10}}
road: {{width_m: 16, length_m: {levels * 20 + 40}}}
leader: {{speed_mps: 15.0}}
sensing:
  y: {{cone_deg: 120, range_m: 30}}
  x: {{cone_deg: 180, range_m: 6}}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {{b: 1.2, k: 0.36, g_m: 20}}
  x: {{b: 1.2, k: 0.36, g_m: 4}}
formation: {{levels: {levels}, per_level: 3, x_f: [1, 2, 3], jitter_m: 0, jitter_mps: 0}}
car: {{length_m: 4.5, width_m: 1.8, mass_kg: 1500}}
demand:
  - {{rate_veh_per_h: 8000, headway: poisson, speed_mps: 15, x_m: [4, 8, 12]}}
"""


class Timed:
    def __init__(self, inner):
        self.inner, self.cpu_s = inner, 0.0

    def on_tick(self, view) -> None:
        t = time.thread_time()
        self.inner.on_tick(view)
        self.cpu_s += time.thread_time() - t

    def summary(self) -> dict:
        return self.inner.summary()


def measure(cars: int, duration_s: float) -> dict:
    scn = parse_scenario(scenario_text(cars, duration_s), f"open_theory_{cars}.yaml")
    obs = [Timed(o) for o in observers_for(scn)]
    pipe = Pipeline(scn, observers=obs)
    t0 = time.thread_time()
    out = pipe.tick_to_end()
    total = time.thread_time() - t0
    an = out.extras["analysis"]
    mon = next(o for o in obs if type(o.inner).__name__ == "OpenTheoryMonitor")
    return {"cars": cars, "ticks": out.ticks, "run_cpu_s": total, "monitor_cpu_s": mon.cpu_s,
            "monitor_share": mon.cpu_s / total, "monitor_us_per_car_step": mon.cpu_s / out.ticks / cars * 1e6,
            "run_us_per_car_step": total / out.ticks / cars * 1e6, "fleet_switches": an["fleet_switches"],
            "updates": an["components"]["updates"], "analyses": an["components"]["analyses"],
            "observers_cpu_s": {type(o.inner).__name__: round(o.cpu_s, 4) for o in obs}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, nargs="*", default=[1000, 10000])
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default 20 s, 5 s at 10,000)")
    args = ap.parse_args()
    for n in args.cars:
        r = measure(n, args.duration or (20.0 if n <= 2000 else 5.0))
        print(f"{r['cars']:>6} cars, {r['ticks']} ticks: run {r['run_cpu_s']:.2f} s CPU "
              f"({r['run_us_per_car_step']:.3g} us/car-step); theory monitor {r['monitor_cpu_s']:.3f} s = "
              f"{r['monitor_share']:.1%} ({r['monitor_us_per_car_step']:.3g} us/car-step); {r['fleet_switches']} "
              f"fleet switches, {r['updates']} updates, {r['analyses']} component analyses")
        print(f"        observers (CPU s): {r['observers_cpu_s']}")


if __name__ == "__main__":
    main()
