"""Benchmark the whole tick at N = 16, 100, 1,000, 10,000 cars beside the pymunk floor.

Usage::

    python benchmarks/bench.py                 # table
    python benchmarks/bench.py --json          # one JSON object per N
    python benchmarks/bench.py --sizes 1000 --ticks 300

Per N it builds a formation on a wide road with the paper's laws (b = 0.4,
k = 0.001) at a density where each car sees a handful of others, runs a fixed
number of ticks of the whole pipeline (sensing, both graphs with levels and
weights, both laws, forces, physics, contacts, metrics, and a real rerun
recording every 10th tick), and in the same process steps the same bodies
with pymunk alone (the floor). Figures: car-steps/s (cars x ticks / wall s of
the stepping loop), ms per tick by stage, the ratio to the floor, peak RSS.
This machine's speed drifts by up to 2x between runs: the ratios measured in
one run are what counts.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from sandbox.engine.world import World
from sandbox.io.recording import RerunRecorder
from sandbox.io.scenario import parse_scenario
from sandbox.run.initial import initial_state
from sandbox.run.tick import STAGES, simulate

LATERAL_M = 4.0  # g_x: lateral spacing inside a level
GAP_M = 10.0  # g_y / W: level gap


def scenario_text(n: int, ticks: int, record_every: int) -> str:
    per_level = {16: 4, 100: 10, 1000: 25, 10000: 100}.get(n) or max(1, int(round(math.sqrt(n))))
    levels = n // per_level
    assert levels * per_level == n, (n, levels, per_level)
    width = LATERAL_M * (per_level + 1)
    return f"""
name: bench_{n}
seed: 1
time: {{dt_s: 0.1, substeps: 1, duration_s: {ticks * 0.1:.6f}, record_every: {record_every}}}
road: {{width_m: {width}, boundary: left}}
car: {{length_m: 3.0, width_m: 1.5, mass_kg: 1000}}
leader: {{speed_mps: 1.0}}
sensing:
  y: {{cone_deg: 120, range_m: {1.5 * GAP_M}}}
  x: {{cone_deg: 180, range_m: {1.5 * LATERAL_M}}}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {{b: 0.4, k: 0.001, g_m: {GAP_M}}}
  x: {{b: 0.4, k: 0.001, g_m: {LATERAL_M}}}
formation: {{levels: {levels}, per_level: {per_level}, jitter_m: 0.3, jitter_mps: 0.05}}
"""


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def floor(scn, ticks: int) -> float:
    """Seconds for ``ticks`` pymunk steps of the same bodies, nothing else."""
    init = initial_state(scn, np.random.default_rng(scn.seed))
    w = World(init.x, init.y, init.vx, init.vy, car_length_m=scn.car.length_m, car_width_m=scn.car.width_m,
              mass_kg=scn.car.mass_kg, road_width_m=scn.road.width_m, y_min_m=float(init.y.min()) - 200,
              y_max_m=float(init.y.max()) + 400)
    space = w.space
    dt = scn.time.dt_s
    t0 = time.perf_counter()
    for _ in range(ticks):
        space.step(dt)
    return time.perf_counter() - t0


def bench(n: int, ticks: int, record_every: int, tmp: Path) -> dict:
    scn = parse_scenario(scenario_text(n, ticks, record_every), f"<bench {n}>")
    rec = RerunRecorder(tmp / f"bench_{n}.rrd", app_id="laneless-bench", recording_id=str(uuid.uuid4()),
                        road_width_m=scn.road.width_m, y_range_m=(-10.0, 2000.0),
                        car_size_m=(scn.car.width_m, scn.car.length_m))
    try:
        out = simulate(scn, rec)
    finally:
        rec.close()
    floor_s = floor(scn, out.ticks)
    stage = {k: 1000.0 * out.stage_s.get(k, 0.0) / out.ticks for k in STAGES}
    tick_ms = 1000.0 * out.wall_s / out.ticks
    floor_ms = 1000.0 * floor_s / out.ticks
    return {
        "n": n,
        "ticks": out.ticks,
        "car_steps_per_s": out.car_steps_per_s,
        "tick_ms": tick_ms,
        "floor_ms": floor_ms,
        "floor_car_steps_per_s": n * out.ticks / floor_s,
        "ratio_to_floor": tick_ms / floor_ms,
        "stage_ms": stage,
        "peak_rss_mib": peak_rss_mib(),
        "collisions": out.collisions,
        "edges": {"y": out.y_graph.n_edges, "x": out.x_graph.n_edges},
        "recording_bytes": (tmp / f"bench_{n}.rrd").stat().st_size,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 100, 1000, 10000])
    ap.add_argument("--ticks", type=int, default=0, help="ticks per size (default: scaled to N)")
    ap.add_argument("--record-every", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in args.sizes:
            ticks = args.ticks or (5000 if n <= 16 else 2000 if n <= 100 else 500 if n <= 1000 else 100)
            row = bench(n, ticks, args.record_every, Path(d))
            rows.append(row)
            if args.json:
                print(json.dumps(row))
            sys.stdout.flush()
    if not args.json:
        head = f"{'N':>6} {'car-steps/s':>12} {'ms/tick':>8} {'floor ms':>8} {'ratio':>6} " + " ".join(
            f"{s:>8}" for s in STAGES) + f" {'peak MiB':>8}"
        print(head)
        for r in rows:
            print(f"{r['n']:>6} {r['car_steps_per_s']:>12,.0f} {r['tick_ms']:>8.3f} {r['floor_ms']:>8.3f} "
                  f"{r['ratio_to_floor']:>6.2f} " + " ".join(f"{r['stage_ms'][s]:>8.3f}" for s in STAGES)
                  + f" {r['peak_rss_mib']:>8.0f}")
        if len(rows) >= 2:
            per = {r["n"]: r["tick_ms"] / r["n"] for r in rows}
            if 1000 in per and 10000 in per:
                print(f"cost per car-step grows x{per[10000] / per[1000]:.2f} from 1,000 to 10,000 cars")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
