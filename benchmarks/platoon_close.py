"""The SUMO platoon's loop, and its loop plus the recording's close, in car-steps/s (in-process, medians).

Usage::

    python benchmarks/platoon_close.py            # 5 runs
    python benchmarks/platoon_close.py --runs 9

``sumo_platoon.py`` compares each simulator's own loop, as issue 26 asks. A ``laneless run`` that records
also does work after its loop: the recorder's close sends what is still buffered (all of a 100 s platoon's
101 frames: a send holds up to 256), waits for rerun's writer to flush and ends the file. This runs the same
platoon through ``laneless run``'s assembly (every observer, a real recording every 10th tick) and prints both
figures, so the close is counted where a comparison wants it (SUMO's run in that benchmark writes nothing).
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
import sumo_platoon  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.run.assembly import observers_for, recorder_for  # noqa: E402
from sandbox.run.tick import simulate  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    scn = parse_scenario(sumo_platoon.scenario_text(), "<platoon>")
    loop, with_close, close_ms = [], [], []
    with tempfile.TemporaryDirectory() as d:
        for i in range(max(1, args.runs)):
            rec = recorder_for(scn, Path(d) / f"platoon{i}.rrd", recording_id=str(uuid.uuid4()), command=["bench"])
            out = simulate(scn, rec, observers=observers_for(scn, rec))
            t0 = time.perf_counter()
            rec.close()
            close_s = time.perf_counter() - t0
            steps = out.ticks * sumo_platoon.N_FOLLOWERS
            loop.append(steps / out.wall_s)
            with_close.append(steps / (out.wall_s + close_s))
            close_ms.append(1000.0 * close_s)
    print(f"platoon, {sumo_platoon.N_FOLLOWERS} followers, {len(loop)} runs (medians): loop "
          f"{statistics.median(loop):,.0f} car-steps/s; loop + close {statistics.median(with_close):,.0f} "
          f"(the close {statistics.median(close_ms):.1f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
