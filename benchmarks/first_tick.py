"""The first tick against the rest: the default run and ``--no-theory`` ticked by hand, tick by tick.

Usage::

    python benchmarks/first_tick.py                      # 100,000 cars of bench.py's switching formation, 20 ticks
    python benchmarks/first_tick.py --cars 10000 --ticks 60 --repeat 3

``bench.py --sizes 100000 --ticks 20`` divides each run's whole loop by its 20 ticks, so the first tick (the
first full analysis, the k-d tree, the first frame's recording, pymunk's first step) weighs a twentieth of
every figure. This prints the first tick of each run on its own, the mean of the others, and the theory's
ratio over ``--no-theory`` both ways (the default assembly of ``laneless run``: every observer, a real
recording every 10th tick). As ``bench.py`` does, a 3-tick run of the same workload warms the process up first
(lazy imports), and the runs alternate (``--repeat K``: K rounds, the order swapped each round, medians), so the
side that runs first is not charged the process's cold start.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

import sandbox.cli

sandbox.cli.one_blas_thread()  # as `laneless run`: before numpy
sandbox.cli.keep_heap()  # as `laneless run`: freed memory kept for the next tick (glibc)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.run.assembly import observers_for, recorder_for  # noqa: E402
from sandbox.run.tick import Pipeline, setup_frozen  # noqa: E402


def ticks_ms(scn, theory: bool, ticks: int, tmp: Path) -> list[float]:
    """Wall ms of each tick of one run (the loop's collector setting as ``Pipeline.tick_to_end`` has it)."""
    rec = recorder_for(scn, tmp / f"run_{theory}.rrd", recording_id=str(uuid.uuid4()), command=["first_tick"])
    out = []
    try:
        p = Pipeline(scn, rec, observers=observers_for(scn, rec, theory=theory))
        with setup_frozen():
            for _ in range(ticks):
                t0 = time.perf_counter()
                p.tick()
                out.append(1000.0 * (time.perf_counter() - t0))
    finally:
        rec.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=100_000)
    ap.add_argument("--ticks", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=1, help="rounds, the order of the two runs swapped each round")
    args = ap.parse_args(argv)
    scn = parse_scenario(bench.scenario_text(args.cars, args.ticks + 10, 10, "switching"), "<first tick>")
    runs: dict[bool, list[list[float]]] = {True: [], False: []}
    with tempfile.TemporaryDirectory() as d:
        ticks_ms(parse_scenario(bench.scenario_text(args.cars, 13, 10, "switching"), "<warm-up>"), True, 3, Path(d))
        for r in range(max(1, args.repeat)):
            for th in ((True, False) if r % 2 == 0 else (False, True)):
                runs[th].append(ticks_ms(scn, th, args.ticks, Path(d)))
    first = {th: statistics.median(r[0] for r in rs) for th, rs in runs.items()}
    rest = {th: statistics.median(sum(r[1:]) / max(1, len(r) - 1) for r in rs) for th, rs in runs.items()}
    whole = {th: statistics.median(sum(r) / len(r) for r in rs) for th, rs in runs.items()}
    print(f"{args.cars} cars, {args.ticks} ticks, ms ({len(runs[True])} round(s), medians): default  --no-theory  ratio")
    print(f"  first tick                         {first[True]:9.1f}  {first[False]:11.1f}  {first[True] / first[False]:5.2f}")
    print(f"  mean of ticks 1..{args.ticks - 1:<18d}{rest[True]:9.1f}  {rest[False]:11.1f}  {rest[True] / rest[False]:5.2f}")
    print(f"  mean of all (bench.py's figure)    {whole[True]:9.1f}  {whole[False]:11.1f}  {whole[True] / whole[False]:5.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
