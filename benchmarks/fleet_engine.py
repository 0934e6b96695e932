"""Cost of a car entering and leaving the engine's world, against the number of cars on the road.

Usage::

    python benchmarks/fleet_engine.py                 # N = 1,000, 4,000, 16,000; 2,000 cycles each
    python benchmarks/fleet_engine.py --sizes 1000 10000 --cycles 5000 --json
    python benchmarks/fleet_engine.py --pipeline --sizes 1000 10000   # the change in the run's tick, per car

For each N a platoon of N cars (a lattice 4 cars wide) is built, one batched
read and one step are made, and then ``cycles`` times: one car leaves (a
random one, so pymunk's body array is permuted) and one enters behind the last
row. Timed with the thread's CPU clock (``time.thread_time``):

* ``enter_us`` / ``leave_us``: one :meth:`World.enter` / :meth:`World.leave`;
* ``sync_us``: the first read after a change beyond the plain read that
  follows it (row compaction and the BODY_ID row map: once per tick with a
  change, O(n) vectorised, against the O(n) read every tick makes anyway);
* ``read_us``: that plain batched read; ``slots``: bodies built (doubling);
* ``sensing_change_ms`` / ``sensing_reuse_ms``: one cached ``sense`` on a tick
  with an exit only, with an entry, and with no change.

O(1) per entry and exit: ``enter_us`` and ``leave_us`` should not grow with N
(pymunk's removal scans its body array in C: visible only at large N).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sandbox.engine.world import World
from sandbox.model.graphs import NodeLayout
from sandbox.model.sensing import SensingCache, SensingParams, sense


def _world(n: int) -> World:
    col, row = np.arange(n) % 4, np.arange(n) // 4
    x, y = 2.0 + 3.0 * col, -10.0 * row
    return World(x, y, np.zeros(n), np.full(n, 20.0), car_length_m=4.0, car_width_m=1.8, mass_kg=1000.0,
                 road_width_m=12.0, y_min_m=-10.0 * n, y_max_m=1000.0)


def _sensing(n: int, cycles: int, rng) -> dict:
    col, row = np.arange(n) % 4, np.arange(n) // 4
    x = 2.0 + 3.0 * col + rng.uniform(-0.2, 0.2, n)
    y = -10.0 * row + rng.uniform(-0.2, 0.2, n)
    ids = np.arange(n)
    p = SensingParams(y_cone_deg=120.0, y_range_m=15.0, x_cone_deg=180.0, x_range_m=6.0, level_tol_m=1.0, W=1.0)
    cache = SensingCache()
    left, right = np.zeros(n), np.full(n, 12.0)

    def tick(x, y, ids):
        m = x.shape[0]
        t = time.thread_time()
        sense(x, y, left[:m] if m <= n else np.zeros(m), right[:m] if m <= n else np.full(m, 12.0),
              NodeLayout(m), p, cache, ids=ids)
        return time.thread_time() - t

    tick(x, y, ids)
    reuse = [tick(x, y, ids) for _ in range(5)]
    leave, enter = [], []
    next_id = n
    for _ in range(min(cycles, 50)):
        k = int(rng.integers(ids.size))
        x, y, ids = np.delete(x, k), np.delete(y, k), np.delete(ids, k)
        leave.append(tick(x, y, ids))
        x, y, ids = np.r_[x, 2.0], np.r_[y, y.min() - 10.0], np.r_[ids, next_id]
        next_id += 1
        enter.append(tick(x, y, ids))
    return dict(sensing_reuse_ms=1e3 * float(np.median(reuse)), sensing_exit_ms=1e3 * float(np.median(leave)),
                sensing_entry_ms=1e3 * float(np.median(enter)), sensing_queries=cache.queries,
                sensing_renumbered=cache.verlet.renumbered)


def measure(n: int, cycles: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    w = _world(n)
    w.read()
    w.step(np.zeros(n), np.zeros(n), 0.05, 1)
    enter, leave, sync, reads = [], [], [], []
    y_back = -10.0 * (n // 4 + 1)
    for _ in range(cycles):
        ids = w.ids
        victim = int(ids[rng.integers(ids.size)])
        t0 = time.thread_time()
        w.leave(victim)
        t1 = time.thread_time()
        w.enter(2.0 + 3.0 * int(rng.integers(4)), y_back, 0.0, 20.0)
        t2 = time.thread_time()
        w.read()
        t3 = time.thread_time()
        w.read()
        t4 = time.thread_time()
        leave.append(t1 - t0)
        enter.append(t2 - t1)
        sync.append(t3 - t2)
        reads.append(t4 - t3)
        y_back -= 10.0
    read_us = 1e6 * float(np.median(reads))
    c = w.counts()
    assert c.entered == c.left + c.active and c.active == n
    out = dict(n=n, cycles=cycles, enter_us=1e6 * float(np.median(enter)), leave_us=1e6 * float(np.median(leave)),
               read_us=read_us, sync_us=1e6 * float(np.median(sync)) - read_us, slots=w.capacity,
               entered=c.entered)
    out.update(_sensing(n, cycles, rng))
    return out


def pipeline(n: int, ticks: int) -> dict:
    """The fleet change in the run's tick: CPU time in ``OpenRoad.change`` (the read after the step that finds
    the exits, which is also the next tick's snapshot; the exits; the demand; the entries) and in
    ``Pipeline._follow_fleet`` (every per-car structure following the new fleet), per car that entered or
    left, on the open-road workload of ``benchmarks/bench.py`` (``n`` cars at steady state). The world's
    batched reads are timed apart (``reads_ms_per_tick``, all of them, the snapshot's included) and left out
    of ``change_us_per_car``: a tick reads the bodies anyway."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench import open_scenario_text

    from sandbox.io.scenario import parse_scenario
    from sandbox.run.assembly import observers_for
    from sandbox.run.records import NullRecorder
    from sandbox.run.tick import Pipeline

    scn = parse_scenario(open_scenario_text(n, ticks, 10), f"<open {n}>")
    rec = NullRecorder()
    run = Pipeline(scn, rec, observers=observers_for(scn, rec))
    spent = {"change": 0.0, "follow": 0.0}
    change, follow = run.open.change, run._follow_fleet

    def timed_change(t_s, world):
        t0 = time.thread_time()
        out = change(t_s, world)
        spent["change"] += time.thread_time() - t0
        return out

    def timed_follow():
        t0 = time.thread_time()
        follow()
        spent["follow"] += time.thread_time() - t0

    read = run.world.read

    def timed_read():
        t0 = time.thread_time()
        out = read()
        spent["read"] = spent.get("read", 0.0) + time.thread_time() - t0
        return out

    run.open.change, run._follow_fleet, run.world.read = timed_change, timed_follow, timed_read
    while run.tick():
        pass
    moved = (run.open.entered - run.open.n0) + run.open.left
    reads = spent.get("read", 0.0)  # the world's batched reads (in the change, and any snapshot's)
    return dict(n=n, ticks=run.tick_index, entered=run.open.entered - run.open.n0, left=run.open.left,
                change_ticks=run.open.changes, reads_ms_per_tick=1e3 * reads / run.tick_index,
                change_us_per_car=1e6 * (spent["change"] - min(reads, spent["change"])) / moved,
                follow_us_per_car=1e6 * spent["follow"] / moved,
                follow_ms_per_change_tick=1e3 * spent["follow"] / max(run.open.changes, 1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--pipeline", action="store_true",
                    help="the fleet change in the run's tick on bench.py's open workload, per car in or out")
    ap.add_argument("--ticks", type=int, default=400, help="ticks of the --pipeline run")
    a = ap.parse_args(argv)
    if a.pipeline:
        rows = [pipeline(n, a.ticks) for n in a.sizes]
        if a.json:
            print(json.dumps(rows, indent=1))
            return 0
        cols = ["n", "ticks", "entered", "left", "change_ticks", "change_us_per_car", "follow_us_per_car",
                "follow_ms_per_change_tick", "reads_ms_per_tick"]
        print(" | ".join(cols))
        for r in rows:
            print(" | ".join(f"{r[c]:.2f}" if isinstance(r[c], float) else str(r[c]) for c in cols))
        return 0
    rows = [measure(n, a.cycles) for n in a.sizes]
    if a.json:
        print(json.dumps(rows, indent=1))
        return 0
    cols = ["n", "enter_us", "leave_us", "sync_us", "read_us", "slots", "sensing_reuse_ms", "sensing_exit_ms",
            "sensing_entry_ms", "sensing_queries", "sensing_renumbered"]
    print(" | ".join(cols))
    for r in rows:
        print(" | ".join(f"{r[c]:.1f}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    lo, hi = rows[0], rows[-1]
    print(f"enter x{hi['enter_us'] / lo['enter_us']:.2f}, leave x{hi['leave_us'] / lo['leave_us']:.2f} "
          f"for N x{hi['n'] / lo['n']:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
