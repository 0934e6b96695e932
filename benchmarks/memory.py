"""Memory under load: peak RSS at 10,000 cars, and no growth over a long run.

Usage::

    python benchmarks/memory.py                  # both cases, full size (a few minutes)
    python benchmarks/memory.py --case cars      # 10,000 cars only
    python benchmarks/memory.py --case long      # 1e5 ticks of paper_steady only
    python benchmarks/memory.py --quick          # small versions (a test runs these)
    python benchmarks/memory.py --json           # one JSON object per case

Each case runs in a fresh subprocess, so its peak RSS (``ru_maxrss``) is its
own. Both run the real pipeline: the reliability guards, and a rerun
recording written to a temporary file (``--no-record`` to leave it out).

* ``cars``: a formation of 10,000 cars (400 levels of 25, the dense_road
  settings) for ``--ticks`` ticks. Reported: RSS after imports, after the
  world is built (first tick), and the peak.
* ``long``: ``scenarios/paper_steady.yaml`` for 1e5 ticks (10,000 s). The
  RSS is sampled every 1,000 ticks; reported: the samples, and the growth
  over the second half of the run (least-squares slope, MB per 10^4 ticks),
  after the first half has let allocator pools and rerun's buffers settle.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = os.sysconf("SC_PAGE_SIZE")

DENSE = """
name: memory_{n}
description: memory benchmark, {levels} levels of 25 cars (dense_road settings)
seed: 3
time: {{dt_s: 0.05, substeps: 1, duration_s: {duration}, record_every: 20}}
road: {{width_m: 104, boundary: left}}
car: {{length_m: 3.0, width_m: 1.5, mass_kg: 1000}}
leader: {{speed_mps: 10.0}}
sensing:
  y: {{cone_deg: 120, range_m: 15}}
  x: {{cone_deg: 180, range_m: 6}}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {{b: 1.2, k: 0.36, g_m: 10}}
  x: {{b: 1.2, k: 0.36, g_m: 4}}
formation: {{levels: {levels}, per_level: 25, jitter_m: 0.3, jitter_mps: 0.05}}
"""


def rss_mb() -> float:
    """Current resident set size [MB] (from /proc/self/statm)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def peak_mb() -> float:
    """Peak resident set size of this process so far [MB] (ru_maxrss counts KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6


class Sampler:
    """Observer: RSS every ``every`` ticks."""

    def __init__(self, every: int):
        self.every = every
        self.samples: list[tuple[int, float]] = []

    def on_tick(self, view) -> None:
        if view.tick % self.every == 0:
            self.samples.append((view.tick, rss_mb()))

    def summary(self) -> dict:
        return {}


def _recorder(scn, record: bool, tmp: Path):
    from sandbox.cli.run import open_recorder
    from sandbox.run.records import NullRecorder

    return open_recorder(scn, tmp / f"{scn.name}.rrd") if record else NullRecorder()


def case_cars(n_cars: int, ticks: int, record: bool) -> dict:
    base = rss_mb()
    from sandbox.io.scenario import parse_scenario
    from sandbox.run.guards import ContactGuard
    from sandbox.run.tick import simulate

    levels = n_cars // 25
    scn = parse_scenario(DENSE.format(n=n_cars, levels=levels, duration=ticks * 0.05 + 0.05), "memory.yaml")
    imported = rss_mb()
    sampler = Sampler(max(1, ticks // 20))
    with tempfile.TemporaryDirectory() as tmp:
        rec = _recorder(scn, record, Path(tmp))
        t0 = time.perf_counter()
        try:
            out = simulate(scn, rec, max_ticks=ticks, observers=[sampler, ContactGuard.for_scenario(scn, rec)])
        finally:
            rec.close()
        wall = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in Path(tmp).glob("*.rrd"))
    return {"case": "cars", "cars": levels * 25, "ticks": out.ticks, "status": out.status, "record": record,
            "wall_s": round(wall, 2), "rss_start_mb": round(base, 1), "rss_imported_mb": round(imported, 1),
            "rss_first_tick_mb": round(sampler.samples[0][1], 1), "rss_end_mb": round(rss_mb(), 1),
            "peak_rss_mb": round(peak_mb(), 1), "recording_mb": round(size / 1e6, 1),
            "contacts": out.summary()["contacts"]["begun"]["total"]}


def case_long(ticks: int, record: bool, every: int) -> dict:
    import numpy as np

    from sandbox.io.scenario import load_scenario
    from sandbox.run.guards import ContactGuard
    from sandbox.run.tick import simulate

    scn = load_scenario(ROOT / "scenarios" / "paper_steady.yaml",
                        [f"time.duration_s={ticks * 0.1!r}", "expect={collisions: 0}"])
    sampler = Sampler(every)
    with tempfile.TemporaryDirectory() as tmp:
        rec = _recorder(scn, record, Path(tmp))
        t0 = time.perf_counter()
        try:
            out = simulate(scn, rec, observers=[sampler, ContactGuard.for_scenario(scn, rec)])
        finally:
            rec.close()
        wall = time.perf_counter() - t0
    t = np.array([s[0] for s in sampler.samples], dtype=float)
    m = np.array([s[1] for s in sampler.samples])
    half = t >= t[-1] / 2
    slope = float(np.polyfit(t[half], m[half], 1)[0]) * 1e4 if half.sum() >= 2 else float("nan")
    return {"case": "long", "scenario": scn.name, "ticks": out.ticks, "status": out.status, "record": record,
            "wall_s": round(wall, 2), "rss_samples_mb": [[int(a), round(b, 1)] for a, b in sampler.samples],
            "rss_first_mb": round(float(m[0]), 1), "rss_mid_mb": round(float(m[half][0]), 1),
            "rss_end_mb": round(float(m[-1]), 1), "growth_second_half_mb_per_1e4_ticks": round(slope, 3),
            "peak_rss_mb": round(peak_mb(), 1)}


def _child(args) -> None:
    if args.case == "cars":
        res = case_cars(args.cars, args.ticks, not args.no_record)
    else:
        res = case_long(args.long_ticks, not args.no_record, args.every)
    print(json.dumps(res))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--case", choices=["cars", "long", "both"], default="both")
    p.add_argument("--cars", type=int, default=10_000)
    p.add_argument("--ticks", type=int, default=200, help="ticks of the many-cars case")
    p.add_argument("--long-ticks", type=int, default=100_000, help="ticks of the long case")
    p.add_argument("--every", type=int, default=1000, help="RSS sampling period of the long case [ticks]")
    p.add_argument("--quick", action="store_true", help="1,000 cars x 40 ticks and 5,000 long ticks")
    p.add_argument("--no-record", action="store_true", help="run without a recording")
    p.add_argument("--json", action="store_true")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.quick:
        args.cars, args.ticks, args.long_ticks, args.every = 1000, 40, 5000, 250
    if args.child:
        _child(args)
        return 0
    results = []
    for case in (["cars", "long"] if args.case == "both" else [args.case]):
        cmd = [sys.executable, __file__, "--child", "--case", case, "--cars", str(args.cars), "--ticks",
               str(args.ticks), "--long-ticks", str(args.long_ticks), "--every", str(args.every)]
        if args.no_record:
            cmd.append("--no-record")
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return 1
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        results.append(res)
        if args.json:
            print(json.dumps(res))
        elif case == "cars":
            print(f"{res['cars']} cars x {res['ticks']} ticks ({res['status']}, recording {res['record']}, "
                  f"{res['wall_s']} s): RSS {res['rss_start_mb']} MB at start, {res['rss_imported_mb']} MB "
                  f"after imports, {res['rss_first_tick_mb']} MB at the first tick, {res['rss_end_mb']} MB at "
                  f"the end; peak {res['peak_rss_mb']} MB; recording {res['recording_mb']} MB")
        else:
            print(f"{res['scenario']} x {res['ticks']} ticks ({res['status']}, recording {res['record']}, "
                  f"{res['wall_s']} s): RSS {res['rss_first_mb']} MB at tick 0, {res['rss_mid_mb']} MB at half "
                  f"way, {res['rss_end_mb']} MB at the end; growth over the second half "
                  f"{res['growth_second_half_mb_per_1e4_ticks']} MB per 10^4 ticks; peak {res['peak_rss_mb']} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
