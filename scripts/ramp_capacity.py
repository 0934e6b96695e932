"""The on-ramp above and below its merge's capacity: scenarios/on_ramp.yaml at several ramp demands
(docs/ramps.md). Prints per ramp demand the loops' flows, the contacts, the queues and whether they grow.

    .venv/bin/python scripts/ramp_capacity.py [duration_s] [override ...]

``duration_s``: each run's simulated time (300 s); every further argument is a ``key=value`` override of the
scenario (as ``laneless run --set``), applied before the ramp's demand and the duration.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sandbox.io.scenario import load_scenario
from sandbox.run.api import run_scenario

RATES = (400, 800, 1200, 1500, 2000, 3000)
ROOT = Path(__file__).resolve().parents[1]


def main(duration_s: float = 300.0, extra: tuple[str, ...] = ()) -> None:
    print("ramp veh/h | upstream | merge | downstream | contacts | ramp waiting (half, end) | main waiting | grows | "
          "yield car-s")
    for rate in RATES:
        scn = load_scenario(ROOT / "scenarios" / "on_ramp.yaml", list(extra) +
                            [f"demand.1.rate_veh_per_h={rate}", f"time.duration_s={duration_s}"])
        out = run_scenario(scn)
        ex = out.extras
        det = {k: v["flow_veh_per_h"] for k, v in ex["detectors"].items()}
        dem = ex["demand"]
        ramp = ex["ramps"]["ramp_in"]
        print(f"{rate:>10,} | {det['upstream']:>8,.0f} | {det['merge']:>5,.0f} | {det['downstream']:>10,.0f} | "
              f"{sum(out.collisions.values()):>8} | {dem[1]['waiting_at_half_time']}, {dem[1]['waiting']} "
              f"(max wait {dem[1]['max_wait_s']:.0f} s) | {dem[0]['waiting']} | {ex['backlog']['grows']} | "
              f"{ramp['yield_car_ticks'] * scn.time.dt_s:.0f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("duration_s", nargs="?", type=float, default=300.0, help="simulated seconds a run (300)")
    ap.add_argument("overrides", nargs="*", help="key=value overrides of scenarios/on_ramp.yaml")
    a = ap.parse_args()
    main(a.duration_s, tuple(a.overrides))
