"""Where the theory's cost lands: every stage of the default run against ``--no-theory``, alternating in one process.

Usage::

    python benchmarks/theory_stages.py                       # bench.py's switching formation, 1,000 cars, 10 rounds
    python benchmarks/theory_stages.py --cars 10000 --ticks 100 --rounds 4
    python benchmarks/theory_stages.py --json

Each round runs the default assembly of ``laneless run`` (every observer, a real recording every 10th tick) and the
same with ``--no-theory``, the order swapped every round, and prints per stage (and per observer inside ``observe``)
the median microseconds a tick of each side and their difference. The theory observers' own lines are the cost
they spend; what the other stages gain beside them is the cost they put on the rest of the tick (the caches they
take, docs/performance.md, issue 26). Wall time, so the host's noise is in it: compare the differences, not one
side's figures with another run's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import sandbox.cli

sandbox.cli.one_blas_thread()  # as `laneless run`: before numpy
sandbox.cli.keep_heap()  # as `laneless run`: freed memory kept for the next tick (glibc)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402

SIDES = ("default", "no_theory")


def stage_split(scn, rounds: int, tmp: Path, run=None) -> dict[str, dict[str, list[float]]]:
    """Per side, per stage (``RunOutcome.stage_s``'s keys), the microseconds a tick of each round; the two sides
    alternate, the default run first in even rounds. ``run(scn, path, theory)``: ``bench._run`` unless given."""
    run = run or bench._run
    out: dict[str, dict[str, list[float]]] = {side: defaultdict(list) for side in SIDES}
    for r in range(rounds):
        for side in (SIDES if r % 2 == 0 else SIDES[::-1]):
            res = run(scn, tmp / f"{side}.rrd", side == "default")
            for key, seconds in res.stage_s.items():
                out[side][key].append(1e6 * seconds / res.ticks)
    return out


def medians(split: dict[str, dict[str, list[float]]]) -> list[tuple[str, float, float]]:
    """``(stage, default, no_theory)`` medians, the stages in the order the default run reports them; a stage one
    side lacks (a theory observer) reads 0 there."""
    keys = list(split["default"]) + [k for k in split["no_theory"] if k not in split["default"]]
    return [(k, *(statistics.median(split[s][k]) if split[s].get(k) else 0.0 for s in SIDES)) for k in keys]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=1000)
    ap.add_argument("--ticks", type=int, default=0, help="ticks a run (default: bench.py's for the size)")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    ticks = a.ticks or bench.default_ticks(a.cars, "switching")
    scn = parse_scenario(bench.scenario_text(a.cars, ticks, 10, "switching"), f"<theory stages {a.cars}>")
    with tempfile.TemporaryDirectory() as d:
        bench._run(parse_scenario(bench.scenario_text(a.cars, 3, 10, "switching"), "<warm-up>"),
                   Path(d) / "warm-up.rrd", True)  # (lazy imports, first allocations: neither side pays them)
        rows = medians(stage_split(scn, a.rounds, Path(d)))
    if a.json:
        print(json.dumps({"cars": a.cars, "ticks": ticks, "rounds": a.rounds,
                          "stages_us": {k: {"default": d, "no_theory": n} for k, d, n in rows}}))
        return 0
    print(f"{a.cars} cars, {ticks} ticks a run, {a.rounds} rounds alternating; us a tick, medians")
    print(f"  {'stage':36s} {'default':>9s} {'no-theory':>10s} {'difference':>11s}")
    for k, d, n in rows:
        print(f"  {k:36s} {d:9.1f} {n:10.1f} {d - n:11.1f}")
    theory = sum(d for k, d, n in rows if k.startswith("observe/") and n == 0.0)
    top = [(k, d, n) for k, d, n in rows if "/" not in k]
    beside = sum(d - n for k, d, n in top if k != "observe") + sum(
        d - n for k, d, n in rows if k.startswith("observe/") and n != 0.0)
    print(f"the theory observers' own time {theory:.1f} us a tick; the other stages and observers beside them "
          f"{beside:+.1f} us a tick")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
