"""Page faults and system time a tick, with glibc's malloc as it comes and with ``sandbox.cli.keep_heap``.

Usage::

    python benchmarks/heap.py                        # 100,000 cars of bench.py's switching formation, 20 ticks
    python benchmarks/heap.py --cars 10000 --ticks 101 --rounds 4

Each side is a process of its own (malloc's thresholds are the process's): ``keep`` calls ``keep_heap`` as
``laneless run`` does; ``defaults`` sets ``GLIBC_TUNABLES`` to nothing, which leaves glibc's malloc as it is and
makes ``keep_heap`` leave it alone. In each process, after bench.py's warm-up, the default run (every observer, a
recording every 10th tick) and ``--no-theory`` alternate ``--rounds`` times (bench.py's order); each run's figures
are its tick loop's (the first tick in), and each printed figure is the median over the rounds. The sides alternate
``--repeat`` times. Only glibc has these thresholds: elsewhere the two sides are the same malloc.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import sandbox.cli

sandbox.cli.one_blas_thread()  # as `laneless run`: before numpy


def _runs(cars: int, ticks: int, rounds: int, keep: bool) -> dict:
    """This process's side: the medians of its theory and no-theory runs."""
    kept = sandbox.cli.keep_heap() if keep else False
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench  # noqa: E402  (after keep_heap: bench calls it too, and the call is the same)

    with tempfile.TemporaryDirectory() as d:  # (100,000 cars' recordings: tens of MB a run)
        return _measured(Path(d), cars, ticks, rounds, kept, bench)


def _measured(tmp: Path, cars: int, ticks: int, rounds: int, kept: bool, bench) -> dict:
    """The runs themselves, their recordings in ``tmp``."""
    from sandbox.io.scenario import parse_scenario
    from sandbox.run.assembly import observers_for, recorder_for
    from sandbox.run.tick import Pipeline, setup_frozen

    scn = parse_scenario(bench.scenario_text(cars, ticks, 10, "switching"))

    def run(theory: bool) -> tuple[float, float, float, float]:
        rec = recorder_for(scn, tmp / "r.rrd", recording_id=str(uuid.uuid4()), command=["heap"])
        try:
            p = Pipeline(scn, rec, observers=observers_for(scn, rec, theory=theory))
            with setup_frozen():
                r0, w0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
                for _ in range(ticks):
                    p.tick()
                r1, w1 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
        finally:
            rec.close()
        return ((r1.ru_minflt - r0.ru_minflt) / ticks, 1e3 * (r1.ru_stime - r0.ru_stime) / ticks,
                1e3 * (r1.ru_utime - r0.ru_utime) / ticks, 1e3 * (w1 - w0) / ticks)

    bench._run(parse_scenario(bench.scenario_text(cars, 3, 10, "switching")), tmp / "warm-up.rrd", True)
    got: dict = {True: [], False: []}
    for r in range(rounds):
        for theory in ((True, False) if r % 2 == 0 else (False, True)):
            got[theory].append(run(theory))
    med = {("theory" if th else "no_theory"): [statistics.median(x[i] for x in v) for i in range(4)]
           for th, v in got.items()}
    return {"keep_heap_set": kept, **med}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=100_000)
    ap.add_argument("--ticks", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=4, help="theory / --no-theory runs alternating in each process")
    ap.add_argument("--repeat", type=int, default=1, help="the two sides alternating, each in a new process")
    ap.add_argument("--side", choices=["keep", "defaults"], help=argparse.SUPPRESS)  # (one side, in its process)
    args = ap.parse_args(argv)
    if args.side:
        print(json.dumps(_runs(args.cars, args.ticks, args.rounds, args.side == "keep")))
        return 0
    print(f"{args.cars} cars, {args.ticks} ticks a run, {args.rounds} runs each way a process "
          f"(medians a tick, the first tick in)")
    print(f"{'malloc':<10} {'run':<11} {'faults':>7} {'sys ms':>8} {'user ms':>8} {'wall ms':>8}")
    for _ in range(args.repeat):
        for side in ("defaults", "keep"):
            env = dict(os.environ)
            if side == "defaults":
                env["GLIBC_TUNABLES"] = ""  # (glibc's malloc as it comes; keep_heap leaves it alone)
            out = subprocess.run([sys.executable, __file__, "--cars", str(args.cars), "--ticks", str(args.ticks),
                                  "--rounds", str(args.rounds), "--side", side], env=env, capture_output=True,
                                 text=True, check=True).stdout
            res = json.loads(out.strip().splitlines()[-1])
            name = "keep_heap" if res["keep_heap_set"] else ("defaults" if side == "defaults" else "keep: unset")
            for run in ("theory", "no_theory"):
                f, s, u, w = res[run]
                print(f"{name:<10} {run:<11} {f:>7.0f} {s:>8.3f} {u:>8.2f} {w:>8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
