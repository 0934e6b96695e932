"""The physics step inside a run against the same step on its own: how much the other stages cost pymunk's caches.

Usage::

    python benchmarks/step_in_run.py                 # 10,000 cars of bench.py's switching formation
    python benchmarks/step_in_run.py --cars 1000 --ticks 200

Runs the default assembly of ``laneless run`` (every observer, a real recording) on ``bench.py``'s switching
formation for ``--ticks`` ticks, then, three times, 20 more ticks (the ``act`` stage's share of them: pymunk's
step and the batched force write) followed by 20 ``World.step`` calls on the very same world, state and forces
with nothing in between; beside them ``bench.py``'s ``World`` step and bare pymunk step on the lockstep
formation. The step inside a run is slower than the same step repeated on its own because the stages between
two steps evict pymunk's bodies, shapes and hash table from the caches: that ratio is a floor under the
pipeline's cost over the bare step (docs/performance.md, issue 26).
"""

from __future__ import annotations

import argparse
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
from sandbox.run.tick import Pipeline  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=10000)
    ap.add_argument("--ticks", type=int, default=60, help="ticks before the measurements")
    args = ap.parse_args(argv)
    scn = parse_scenario(bench.scenario_text(args.cars, args.ticks + 100, 10, "switching"), "<step in run>")
    with tempfile.TemporaryDirectory() as d:
        rec = recorder_for(scn, Path(d) / "run.rrd", recording_id=str(uuid.uuid4()), command=["step_in_run"])
        try:
            p = Pipeline(scn, rec, observers=observers_for(scn, rec))
            for _ in range(args.ticks):
                p.tick()
            print(f"{args.cars} cars, after {args.ticks} ticks (ms):")
            for _ in range(3):
                a0 = p.stage_s["act"]
                for _ in range(20):
                    p.tick()
                in_run = 1000.0 * (p.stage_s["act"] - a0) / 20
                ax, ay = p.ax.copy(), p.ay.copy()
                t0 = time.perf_counter()
                for _ in range(20):
                    p.world.step(ax, ay, scn.time.dt_s, scn.time.substeps)
                alone = 1000.0 * (time.perf_counter() - t0) / 20
                print(f"  act in the run {in_run:.3f}   the same World.step repeated alone {alone:.3f}   "
                      f"ratio {in_run / alone:.2f}")
        finally:
            rec.close()
    world = 1000.0 * bench.floor(scn, 50) / 50
    bare = 1000.0 * bench.bare_step(scn, 50) / 50
    print(f"  bench.py's World step {world:.3f}, bare pymunk step {bare:.3f} (lockstep formation)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
