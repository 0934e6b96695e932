"""Benchmark the default ``laneless run`` (16 ... 100,000 cars) beside ``--no-theory``, the World and the bare step.

Usage::

    python benchmarks/bench.py                          # both workloads, table
    python benchmarks/bench.py --json                   # one JSON object per row
    python benchmarks/bench.py --workload switching --sizes 1000 10000 --ticks 300
    python benchmarks/bench.py --sizes 100000 --ticks 50 --workload steady
    python benchmarks/bench.py --features --workload switching --sizes 10000 --ticks 100
    python benchmarks/bench.py --ttc --workload steady --sizes 10000 --ticks 100
    python benchmarks/bench.py --workload open          # open road at steady state vs closed vs floor, 10,000 cars

Each row runs the pipeline users run: the one assembly of ``laneless run``
(:mod:`sandbox.run.assembly`: contact guard, theory monitor, ideal twin, a
real rerun recording every 10th tick), then the same run with ``--no-theory``,
then the project's ``World`` step alone on the same bodies (walls, contact handlers,
the batched force write: ``World``), then the bare pymunk step on the same boxes (a
space with a spatial hash, the boxes, no walls, no collision handlers: ``bare``),
all in one process; ``--repeat K`` interleaves K rounds of the four (the default
run and ``--no-theory`` swapping places every other round) and prints the
medians, and the median of each round's own ratios (``*_paired`` in ``--json``:
the runs of one round share the host's moment).
Two workloads:

* ``steady``: the paper's laws (b = 0.4, k = 0.001, W = 1) on a formation
  10 m x 4 m apart, each car seeing a handful of others;
* ``switching``: 40 cars a level, 20 m x 4 m apart, dt 0.05 s, W 2, b 1.2,
  k 0.4, Y range 14 m, X range 10 m, jitter 0.2 m / 0.1 m/s: the X graph
  switches on most ticks (the case measured on main before the incremental monitor).

``--features`` runs, for each size, the default run with the features beyond the paper's
ideal cars switched on one at a time (:data:`FEATURES`: vehicle classes with their limits, a
reaction and a neighbour-only delay of one tick each, sensor noise, dropouts, then all of them), between two
runs without any, and prints each one's ms per tick and its cost over the plain run.

``--ttc`` runs, for each size, the default run with and without the near-miss monitor
(:mod:`sandbox.run.ttc_monitor`: 2D time-to-collision of every nearby pair, every tick) in the
order without, with, without, with, beside the pymunk floor, and prints ms per tick of each, the
monitor's own time (``observe/NearMissMonitor``) and its share of the default tick.

Figures: car-steps/s, ms per tick by stage (the observers are the ``observe``
stage), the default run's cost over ``--no-theory`` and over the floor, the
share of ticks on which a graph switched, peak RSS. This machine's speed
drifts by up to 2x between runs: the ratios measured in one run are what count.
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

import sandbox.cli

sandbox.cli.one_blas_thread()  # as `laneless run` (numpy's BLAS on one thread unless the user chose): before numpy
sandbox.cli.keep_heap()  # as `laneless run`: freed memory kept for the next tick (glibc)

import numpy as np  # noqa: E402

from sandbox.engine.world import World  # noqa: E402
from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.run.assembly import observers_for, recorder_for  # noqa: E402
from sandbox.run.initial import initial_state  # noqa: E402
from sandbox.run.tick import STAGES, Pipeline, simulate  # noqa: E402

LATERAL_M = 4.0  # g_x: lateral spacing inside a level
GAP_M = 10.0  # g_y / W: level gap
WORKLOADS = ("steady", "switching")
#: Open-road workload: the formation's speed [m/s] (heads follow virtual leaders at it) and its levels per size.
OPEN_SPEED_MPS = 5.0


def _paper_text(name: str, dt_s: float, ticks: int, record_every: int, road: str, speed_mps: float, levels: int,
                per_level: int, extra: str = "") -> str:
    """The steady workload's scenario (the paper's laws, levels GAP_M and cars LATERAL_M apart, each car seeing
    about five others) on ``road`` at ``speed_mps``; ``extra``: more top-level YAML (an open road's demand)."""
    return f"""
name: {name}
seed: 1
time: {{dt_s: {dt_s}, substeps: 1, duration_s: {ticks * dt_s:.6f}, record_every: {record_every}}}
road: {road}
car: {{length_m: 3.0, width_m: 1.5, mass_kg: 1000}}
leader: {{speed_mps: {speed_mps}}}
sensing:
  y: {{cone_deg: 120, range_m: {1.5 * GAP_M}}}
  x: {{cone_deg: 180, range_m: {1.5 * LATERAL_M}}}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {{b: 0.4, k: 0.001, g_m: {GAP_M}}}
  x: {{b: 0.4, k: 0.001, g_m: {LATERAL_M}}}
formation: {{levels: {levels}, per_level: {per_level}, jitter_m: 0.3, jitter_mps: 0.05}}
{extra}"""


def _open_levels(n: int) -> tuple[int, int]:
    """``(levels, per_level)`` of the open workload's formation of ``n`` cars."""
    per = {1000: 25, 10000: 100}.get(n) or max(1, int(round(math.sqrt(n))))
    assert n % per == 0, (n, per)
    return n // per, per


def open_scenario_text(n: int, ticks: int, record_every: int, *, closed: bool = False, dt_s: float = 0.1) -> str:
    """The open-road workload: the steady workload's laws and spacing (10 m x 4 m) on a road that starts
    filled with ``n`` cars (a formation from y = 3 m to the exit) and takes in, at y = 0, what leaves past
    the exit: demand at the formation's own flow (``per_level`` cars per level gap at the formation's speed,
    fixed headways, one lateral slot per formation column), so inflow = outflow from the first tick and
    about ``n`` cars stay on the road; a loop at mid-road and a section over its middle half (every observer of
    an open road on). ``closed``: the same formation without exit, demand and detectors (the closed platoon of
    the same size)."""
    levels, per = _open_levels(n)
    v = OPEN_SPEED_MPS
    width = LATERAL_M * (per + 1)
    length = levels * GAP_M + 3.0  # the formation's last level is at y = 3 m (car length), its first at the exit
    rate = per * v / GAP_M * 3600.0
    slots = ", ".join(f"{LATERAL_M * (k + 1):g}" for k in range(per))
    road = (f"{{width_m: {width}, boundary: left}}" if closed
            else f"{{width_m: {width}, boundary: left, length_m: {length:g}}}")
    demand = ("" if closed else
              f"demand:\n  - {{rate_veh_per_h: {rate:g}, headway: fixed, speed_mps: {v}, x_m: [{slots}]}}\n"
              f"detectors:\n  - {{name: loop, kind: loop, y_m: {length / 2:g}, interval_s: 10}}\n"
              f"  - {{name: section, kind: section, from_y_m: {length / 4:g}, to_y_m: {3 * length / 4:g}, "
              f"interval_s: 10}}\n")
    return _paper_text(f"bench_{'closed' if closed else 'open'}_{n}", dt_s, ticks, record_every, road, v, levels, per,
                       demand)


def _per_level(n: int, workload: str) -> int:
    """Cars a level: the workload's rule (40 from 1,000 switching cars, about sqrt(n) below; the steady sizes' own),
    or, where it does not divide ``n``, the divisor of ``n`` nearest to it (the smaller of two as near), so that
    every car count makes a whole formation: ``levels * per_level == n``."""
    if workload == "switching":
        want = 40 if n >= 1000 else max(1, int(round(math.sqrt(n))))
    else:
        want = {16: 4, 100: 10, 1000: 25, 10000: 100}.get(n) or max(1, int(round(math.sqrt(n))))
    if n < 1 or n % want == 0:
        return want
    return min((d for d in range(1, n + 1) if n % d == 0), key=lambda d: (abs(d - want), d))


def scenario_text(n: int, ticks: int, record_every: int, workload: str = "steady") -> str:
    per_level = _per_level(n, workload)
    levels = n // per_level
    assert levels * per_level == n, (n, levels, per_level)
    width = LATERAL_M * (per_level + 1)
    if workload == "switching":
        dt = 0.05
        return f"""
name: bench_switching_{n}
seed: 1
time: {{dt_s: {dt}, substeps: 1, duration_s: {ticks * dt:.6f}, record_every: {record_every}}}
road: {{width_m: {width}, boundary: left}}
car: {{length_m: 3.0, width_m: 1.5, mass_kg: 1000}}
leader: {{speed_mps: 1.0}}
sensing:
  y: {{cone_deg: 120, range_m: 14}}
  x: {{cone_deg: 180, range_m: 10}}
  level_tol_m: 1.0
laws:
  W: 2.0
  y: {{b: 1.2, k: 0.4, g_m: 20}}
  x: {{b: 1.2, k: 0.4, g_m: {LATERAL_M}}}
formation: {{levels: {levels}, per_level: {per_level}, jitter_m: 0.2, jitter_mps: 0.1}}
"""
    return _paper_text(f"bench_{n}", 0.1, ticks, record_every, f"{{width_m: {width}, boundary: left}}", 1.0, levels,
                       per_level)


#: The features beyond the paper's ideal cars, as YAML lines added to the benchmark scenario
#: (section -> lines). ``all`` is every one of them at once.
FEATURES: dict[str, dict[str, str]] = {
    "classes": {"formation": "  mix: {two_wheeler: 0.4, car: 0.5, auto_rickshaw: 0.1}\n"},
    "delays": {"laws": "  reaction_delay_s: DT\n", "sensing": "  delay_s: DT\n"},
    "noise": {"sensing": "  noise: {position_m: 0.05, speed_mps: 0.02}\n"},
    "dropout": {"sensing": "  dropout: 0.05\n"},
}


def with_features(text: str, names) -> str:
    """The benchmark scenario ``text`` with the features ``names`` on (:data:`FEATURES`)."""
    dt = text.split("dt_s: ", 1)[1].split(",", 1)[0]
    # The formation as a block, so a mix can be added under it.
    head, form = text.split("formation: {", 1)
    body = form.split("}", 1)[0]
    text = head + "formation:\n" + "".join(f"  {kv.strip().replace(': ', ': ', 1)}\n" for kv in body.split(","))
    for name in names:
        for section, lines in FEATURES[name].items():
            anchor = {"formation": "formation:\n", "laws": "laws:\n", "sensing": "sensing:\n"}[section]
            text = text.replace(anchor, anchor + lines.replace("DT", dt), 1)
    return text


def features(n: int, ticks: int, record_every: int, tmp: Path, workload: str) -> list[dict]:
    """The default run with each feature on, between two runs with none (this machine drifts)."""
    plain = scenario_text(n, ticks, record_every, workload)
    _run(parse_scenario(with_features(scenario_text(n, 3, record_every, workload), list(FEATURES)), "<warm-up>"),
         tmp / "warm-up.rrd", theory=True)
    order = [("none", []), *((f, [f]) for f in FEATURES), ("all", list(FEATURES)), ("none", [])]
    rows = []
    for label, names in order:
        scn = parse_scenario(with_features(plain, names), f"<bench {workload} {n} {label}>")
        out = _run(scn, tmp / f"features_{label}.rrd", theory=True)
        rows.append({"workload": workload, "n": n, "feature": label, "ticks": out.ticks,
                     "tick_ms": 1000.0 * out.wall_s / out.ticks, "status": out.status,
                     "collisions": out.collisions,
                     "stage_ms": {k: 1000.0 * out.stage_s.get(k, 0.0) / out.ticks for k in STAGES}})
    base = (rows[0]["tick_ms"] + rows[-1]["tick_ms"]) / 2
    for r in rows:
        r["ratio_to_plain"] = r["tick_ms"] / base
        r["extra_ms_per_tick"] = r["tick_ms"] - base
    return rows


def ttc_cost(n: int, ticks: int, record_every: int, tmp: Path, workload: str) -> dict:
    """The default run with and without the near-miss monitor (alternating, twice each), and the floor."""
    scn = parse_scenario(scenario_text(n, ticks, record_every, workload), f"<bench {workload} {n}>")
    _run(parse_scenario(scenario_text(n, 3, record_every, workload), "<warm-up>"), tmp / "warm-up.rrd", theory=True)
    with_ms, without_ms, own_ms = [], [], []
    for k, on in enumerate((False, True, False, True)):
        out = _run(scn, tmp / f"ttc_{k}.rrd", theory=True, near_misses=on)
        (with_ms if on else without_ms).append(1000.0 * out.wall_s / out.ticks)
        if on:
            own_ms.append(1000.0 * out.stage_s.get("observe/NearMissMonitor", 0.0) / out.ticks)
            near = out.extras.get("near_misses", {})
    floor_ms = 1000.0 * floor(scn, ticks) / ticks
    tick_ms, bare_ms, own = float(np.mean(with_ms)), float(np.mean(without_ms)), float(np.mean(own_ms))
    return {"workload": workload, "n": n, "ticks": ticks, "with_ttc_ms": tick_ms, "without_ttc_ms": bare_ms,
            "floor_ms": floor_ms, "ttc_own_ms": own, "ttc_share_of_tick": own / tick_ms,
            "extra_ratio": tick_ms / bare_ms - 1.0, "runs_ms": {"with": with_ms, "without": without_ms},
            "min_ttc_s": near.get("min_ttc_s"), "range_m": near.get("range_m")}


def main_ttc(args) -> int:
    wl = "steady" if args.workload == "both" else args.workload
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in args.sizes or [10000]:
            rows.append(ttc_cost(n, args.ticks or default_ticks(n, wl), args.record_every, Path(d), wl))
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f"{'workload':>9} {'N':>6} {'with ms':>8} {'without':>8} {'floor ms':>8} {'TTC own':>8} {'share':>6} "
          f"{'extra':>6}")
    for r in rows:
        print(f"{r['workload']:>9} {r['n']:>6} {r['with_ttc_ms']:>8.3f} {r['without_ttc_ms']:>8.3f} "
              f"{r['floor_ms']:>8.3f} {r['ttc_own_ms']:>8.3f} {100 * r['ttc_share_of_tick']:>5.1f}% "
              f"{100 * r['extra_ratio']:>5.1f}%")
    return 0


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _lockstep(scn):
    """The run's initial bodies, every one at the leader's velocity: the step measurements move them in
    lockstep, as the laws keep them (the runs have no contact), where the jittered start, left without forces,
    would drift into contacts within the measurement and time pymunk's contact solver instead."""
    init = initial_state(scn, np.random.default_rng(scn.seed))
    return init._replace(vx=np.zeros_like(init.vx), vy=np.full_like(init.vy, scn.leader.speed_mps))


def _world_for(scn):
    init = _lockstep(scn)
    w = World(init.x, init.y, init.vx, init.vy, car_length_m=scn.car.length_m, car_width_m=scn.car.width_m,
              mass_kg=scn.car.mass_kg, road_width_m=scn.road.width_m, y_min_m=float(init.y.min()) - 200,
              y_max_m=float(init.y.max()) + 400)
    return init, w


def floor(scn, ticks: int) -> float:
    """Seconds for ``ticks`` of the project's ``World`` step on the same bodies (walls, contact handlers, the
    batched force write and ``space.step``), nothing else: the ``World step`` column."""
    init, w = _world_for(scn)
    zero = np.zeros(init.x.shape[0])
    dt, sub = scn.time.dt_s, scn.time.substeps
    w.step(zero, zero, dt, sub)  # the row map is built on the first step
    t0 = time.perf_counter()
    for _ in range(ticks):
        w.step(zero, zero, dt, sub)
    return time.perf_counter() - t0


def bare_space(scn):
    """The bare pymunk space of the same boxes (the ``bare`` column's): a space with a spatial hash (the cell and
    count the ``World`` uses), the boxes on bodies of infinite moment, no walls, no collision handlers, no force
    writes; stepped once (pymunk's first step, not timed)."""
    import pymunk

    init = _lockstep(scn)
    space = pymunk.Space()
    space.gravity = (0.0, 0.0)
    space.damping = 1.0
    space.solver_mode = pymunk.space.SolverMode.BASELINE
    space.threads = 1
    n = init.x.shape[0]
    space.use_spatial_hash(max(scn.car.length_m, scn.car.width_m) * 2.0, max(1000, 10 * n))
    for i in range(n):
        body = pymunk.Body(scn.car.mass_kg, math.inf)
        body.position = (float(init.x[i]), float(init.y[i]))
        body.velocity = (float(init.vx[i]), float(init.vy[i]))
        space.add(body, pymunk.Poly.create_box(body, (scn.car.width_m, scn.car.length_m)))
    space.step(scn.time.dt_s / scn.time.substeps)
    return space


def bare_step(scn, ticks: int) -> float:
    """Seconds for ``ticks`` bare pymunk steps of the same boxes (:func:`bare_space`): the floor every pipeline is
    measured against, the ``bare`` column."""
    space = bare_space(scn)
    dt = scn.time.dt_s / scn.time.substeps
    steps = ticks * scn.time.substeps
    t0 = time.perf_counter()
    for _ in range(steps):
        space.step(dt)
    return time.perf_counter() - t0


def _run(scn, path: Path | None, theory: bool, near_misses: bool = True):
    recorder = recorder_for(scn, path, recording_id=str(uuid.uuid4()), command=["bench"])
    try:
        return simulate(scn, recorder, observers=observers_for(scn, recorder, theory=theory,
                                                               near_misses=near_misses))
    finally:
        recorder.close()


def bench(n: int, ticks: int, record_every: int, tmp: Path, workload: str = "steady", repeat: int = 1) -> dict:
    """One row: the default run, ``--no-theory``, the ``World`` step and the bare pymunk step, ``repeat`` times
    interleaved (default, no-theory, World, bare, default, ...); each figure is the median of its repeats."""
    scn = parse_scenario(scenario_text(n, ticks, record_every, workload), f"<bench {workload} {n}>")
    path = tmp / f"bench_{workload}_{n}.rrd"
    # Warm-up: a few ticks of the same workload, so the process's one-time costs (lazy imports of the
    # analysis and the recorder) are not charged to whichever run comes first. Each run's first tick
    # (pymunk's first step, the first full sensing, analysis and frame) stays in its figures; building the
    # world and the pipeline does not (``wall_s`` is the tick loop's).
    _run(parse_scenario(scenario_text(n, 3, record_every, workload), "<warm-up>"), tmp / "warm-up.rrd", theory=True)
    runs: dict[str, list[float]] = {"default": [], "no_theory": [], "world": [], "bare": []}
    stage_runs: list[dict] = []
    for i in range(max(1, repeat)):
        # (the default run and --no-theory swap places every other round: neither is always the one after the
        # other, whose caches and heap it inherits)
        for theory in ((True, False) if i % 2 == 0 else (False, True)):
            if theory:
                out = _run(scn, path, theory=True)
                runs["default"].append(1000.0 * out.wall_s / out.ticks)
                stage_runs.append({k: 1000.0 * out.stage_s.get(k, 0.0) / out.ticks for k in STAGES})
            else:
                bare = _run(scn, tmp / f"bench_{workload}_{n}_bare.rrd", theory=False)
                runs["no_theory"].append(1000.0 * bare.wall_s / bare.ticks)
        runs["world"].append(1000.0 * floor(scn, out.ticks) / out.ticks)
        runs["bare"].append(1000.0 * bare_step(scn, out.ticks) / out.ticks)
    med = {k: float(np.median(v)) for k, v in runs.items()}
    # Each round's own ratios, their median: on a host whose speed drifts between rounds (docs/performance.md), the
    # runs of one round share its moment, so these move less than the ratios of the medians above.
    paired = {"theory": float(np.median(np.divide(runs["default"], runs["no_theory"]))),
              "bare": float(np.median(np.divide(runs["default"], runs["bare"])))}
    stage = {k: float(np.median([r[k] for r in stage_runs])) for k in STAGES}
    tick_ms, no_theory_ms, world_ms, bare_ms = med["default"], med["no_theory"], med["world"], med["bare"]
    sw = out.switches
    analysis = out.extras.get("analysis", {})
    return {
        "workload": workload,
        "n": n,
        "ticks": out.ticks,
        "repeat": max(1, repeat),
        "car_steps_per_s": 1000.0 * n / tick_ms,
        "tick_ms": tick_ms,
        "no_theory_ms": no_theory_ms,
        "world_ms": world_ms,
        "bare_ms": bare_ms,
        "floor_ms": world_ms,  # (the name before the bare step was measured: the World step)
        "runs_ms": runs,
        "ratio_to_no_theory": tick_ms / no_theory_ms,
        "ratio_to_no_theory_paired": paired["theory"],
        "ratio_to_bare_paired": paired["bare"],
        "ratio_to_bare": tick_ms / bare_ms,
        "no_theory_ratio_to_bare": no_theory_ms / bare_ms,
        "world_ratio_to_bare": world_ms / bare_ms,
        "ratio_to_floor": tick_ms / world_ms,
        "stage_ms": stage,
        "switched_ticks": {"y": sw.get("y", 0), "x": sw.get("x", 0)},
        "graphs_analysed": analysis.get("graphs_seen"),
        "peak_rss_mib": peak_rss_mib(),
        "collisions": out.collisions,
        "edges": {"y": out.y_graph.n_edges, "x": out.x_graph.n_edges},
        "recording_bytes": path.stat().st_size,
    }


def bench_open(n: int, ticks: int, record_every: int, tmp: Path) -> dict:
    """The open-road workload (:func:`open_scenario_text`) beside the closed platoon of the same formation and
    the pymunk floor, each with the default ``laneless run`` observers and a real recording: cost per car-step
    (the open road's car count averaged over its ticks). Both also run without the live theory
    (``theory=False``: contact guard, near-miss monitor and, on the open road, the detectors): the fleet
    machinery's own cost beside the closed platoon's."""
    scn_open = parse_scenario(open_scenario_text(n, ticks, record_every), f"<bench open {n}>")
    scn_closed = parse_scenario(open_scenario_text(n, ticks, record_every, closed=True), f"<bench closed {n}>")
    _run(parse_scenario(open_scenario_text(n, 3, record_every), "<warm-up>"), tmp / "warm-up.rrd", theory=True)
    cars = []

    class _Count:  # an observer that only counts the cars on the road each tick
        def on_tick(self, view):
            cars.append(view.ids.shape[0])

        def summary(self):
            return {}

    cpu = {}

    def ticked(key, scn, path, theory, extra=()):
        """The run's tick loop timed in process CPU time (rerun's writer thread included; set-up excluded, as
        ``wall_s``): steadier than wall time on a machine shared with other jobs."""
        rec = recorder_for(scn, path, recording_id=str(uuid.uuid4()), command=["bench"])
        try:
            run = Pipeline(scn, rec, observers=observers_for(scn, rec, theory=theory) + list(extra))
            t0 = time.process_time()
            out = run.tick_to_end()
            cpu[key] = time.process_time() - t0
            return out
        finally:
            rec.close()

    opened = ticked("open", scn_open, tmp / "open.rrd", True, [_Count()])
    n_cars = list(cars)
    # The open road without the live theory (contact guard, near-miss monitor, detectors): the fleet machinery.
    bare_open = ticked("open_alike", scn_open, tmp / "open_alike.rrd", False)
    cars[:] = n_cars
    closed = ticked("closed", scn_closed, tmp / "closed.rrd", True)
    # The closed platoon with an open road's observers (no live theory: main's open roads run without it).
    alike = ticked("alike", scn_closed, tmp / "closed_alike.rrd", False)
    t0 = time.process_time()
    bare_step(scn_closed, ticks)  # the physical floor: a space with a spatial hash and the boxes only
    cpu["floor"] = time.process_time() - t0
    mean_n = float(np.mean(cars))
    fl = opened.extras["fleet"]
    open_us = 1e6 * cpu["open"] / opened.ticks / mean_n
    closed_us = 1e6 * cpu["closed"] / closed.ticks / n
    alike_us = 1e6 * cpu["alike"] / alike.ticks / n
    return {"workload": "open", "n": n, "ticks": ticks, "mean_cars_on_road": mean_n,
            "min_cars": int(min(cars)), "max_cars": int(max(cars)),
            "entered": fl["entered"] - n, "left": fl["left"], "fleet_change_ticks": fl["fleet_change_ticks"],
            "open_us_per_car_step": open_us, "closed_us_per_car_step": closed_us,
            "floor_us_per_car_step": 1e6 * cpu["floor"] / ticks / n, "open_over_closed": open_us / closed_us,
            "closed_no_theory_us_per_car_step": alike_us,
            "open_no_theory_us_per_car_step": 1e6 * cpu["open_alike"] / bare_open.ticks / mean_n,
            "no_theory_open_over_closed": 1e6 * cpu["open_alike"] / bare_open.ticks / mean_n / alike_us,
            "clock": "process CPU time of the tick loop, per tick and car on the road",
            "open_stage_ms": {k: 1000.0 * v / opened.ticks for k, v in opened.stage_s.items()},
            "closed_stage_ms": {k: 1000.0 * v / closed.ticks for k, v in closed.stage_s.items()},
            "collisions": opened.collisions, "waiting_at_end": opened.extras["backlog"]["waiting_at_end"],
            "peak_rss_mib": peak_rss_mib()}


def main_open(args) -> int:
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in args.sizes or [10000]:
            rows.append(bench_open(n, args.ticks or (600 if n >= 10000 else 2000), args.record_every, Path(d)))
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f"{'N':>6} {'ticks':>5} {'cars':>13} {'in':>5} {'out':>5} {'chg':>4} {'open':>6} {'closed':>6} "
          f"{'floor':>6} {'open/closed':>11} | no theory: {'open':>6} {'closed':>6} {'ratio':>6}   (us per car-step)")
    for r in rows:
        print(f"{r['n']:>6} {r['ticks']:>5} {r['min_cars']:>6}-{r['max_cars']:<6} {r['entered']:>5} {r['left']:>5} "
              f"{r['fleet_change_ticks']:>4} {r['open_us_per_car_step']:>6.3f} {r['closed_us_per_car_step']:>6.3f} "
              f"{r['floor_us_per_car_step']:>6.3f} {r['open_over_closed']:>11.2f} |            "
              f"{r['open_no_theory_us_per_car_step']:>6.3f} {r['closed_no_theory_us_per_car_step']:>6.3f} "
              f"{r['no_theory_open_over_closed']:>6.2f}")
        for which in ("open", "closed"):
            st = r[f"{which}_stage_ms"]
            print(f"  {which:>6} ms/tick: " + " ".join(f"{k}={st.get(k, 0.0):.2f}" for k in STAGES)
                  + " | " + " ".join(f"{k.split('/')[1]}={v:.2f}" for k, v in st.items() if k.startswith("observe/")))
    return 0


def default_ticks(n: int, workload: str) -> int:
    if workload == "switching":
        return 500 if n <= 1000 else 100 if n <= 10000 else 20
    return 5000 if n <= 16 else 2000 if n <= 100 else 500 if n <= 1000 else 100 if n <= 10000 else 20


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=None,
                    help="car counts (default: 16 100 1000 10000 steady, 1000 10000 switching)")
    ap.add_argument("--workload", choices=(*WORKLOADS, "both", "open"), default="both",
                    help="open: an open road at steady state (inflow = outflow) beside the closed platoon of the "
                         "same formation and the pymunk floor, cost per car-step (default 10,000 cars, 600 ticks)")
    ap.add_argument("--ticks", type=int, default=0, help="ticks per size (default: scaled to N)")
    ap.add_argument("--record-every", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="interleaved repeats of each row's four runs; the figures are their medians")
    ap.add_argument("--features", action="store_true",
                    help="the cost of each feature beyond the ideal cars (classes, delays, noise) per tick")
    ap.add_argument("--ttc", action="store_true",
                    help="the cost of the near-miss monitor (2D time-to-collision) per tick, beside the floor")
    args = ap.parse_args(argv)
    if args.ttc:
        return main_ttc(args)
    if args.features:
        return main_features(args)
    if args.workload == "open":
        return main_open(args)
    plan = []
    for wl in (WORKLOADS if args.workload == "both" else (args.workload,)):
        sizes = args.sizes or ([16, 100, 1000, 10000] if wl == "steady" else [1000, 10000])
        plan += [(wl, n) for n in sizes]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for wl, n in plan:
            row = bench(n, args.ticks or default_ticks(n, wl), args.record_every, Path(d), wl, args.repeat)
            rows.append(row)
            if args.json:
                print(json.dumps(row))
            sys.stdout.flush()
    if not args.json:
        head = (f"{'workload':>9} {'N':>6} {'car-steps/s':>12} {'ms/tick':>8} {'no-thy':>8} {'World':>8} "
                f"{'bare':>8} {'/nothy':>6} {'/bare':>6} {'W/bare':>6} "
                + " ".join(f"{s:>8}" for s in STAGES) + f" {'X sw':>5} {'peak MiB':>8}")
        print(head)
        for r in rows:
            print(f"{r['workload']:>9} {r['n']:>6} {r['car_steps_per_s']:>12,.0f} {r['tick_ms']:>8.3f} "
                  f"{r['no_theory_ms']:>8.3f} {r['world_ms']:>8.3f} {r['bare_ms']:>8.3f} "
                  f"{r['ratio_to_no_theory']:>6.2f} {r['ratio_to_bare']:>6.1f} {r['world_ratio_to_bare']:>6.2f} "
                  + " ".join(f"{r['stage_ms'][s]:>8.3f}" for s in STAGES)
                  + f" {r['switched_ticks']['x']:>5} {r['peak_rss_mib']:>8.0f}")
        for r in rows:
            if r["repeat"] > 1:
                print(f"{r['workload']} {r['n']}: the median of the {r['repeat']} rounds' own ratios: "
                      f"theory x{r['ratio_to_no_theory_paired']:.2f} of --no-theory, "
                      f"default x{r['ratio_to_bare_paired']:.1f} of the bare step")
        for wl in WORKLOADS:
            per = {r["n"]: r["tick_ms"] / r["n"] for r in rows if r["workload"] == wl}
            if 1000 in per and 10000 in per:
                print(f"{wl}: cost per car-step grows x{per[10000] / per[1000]:.2f} from 1,000 to 10,000 cars")
            if 10000 in per and 100000 in per:
                print(f"{wl}: cost per car-step grows x{per[100000] / per[10000]:.2f} from 10,000 to 100,000 cars")
    return 0


def main_features(args) -> int:
    wl = "switching" if args.workload == "both" else args.workload
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in args.sizes or [10000]:
            rows += features(n, args.ticks or default_ticks(n, wl), args.record_every, Path(d), wl)
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f"{'workload':>9} {'N':>6} {'feature':>8} {'ms/tick':>8} {'extra ms':>8} {'/plain':>6} "
          + " ".join(f"{s:>8}" for s in STAGES) + "  contacts")
    for r in rows:
        print(f"{r['workload']:>9} {r['n']:>6} {r['feature']:>8} {r['tick_ms']:>8.3f} {r['extra_ms_per_tick']:>8.3f} "
              f"{r['ratio_to_plain']:>6.3f} " + " ".join(f"{r['stage_ms'][s]:>8.3f}" for s in STAGES)
              + f"  {sum(r['collisions'].values())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
