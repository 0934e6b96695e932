"""Memory and time of reading back a long open-road recording: the long format against the wide one.

Usage::

    python benchmarks/open_memory.py                         # run the hour (a few minutes), then measure
    python benchmarks/open_memory.py --recording R.rrd       # measure an existing recording (made if absent)
    python benchmarks/open_memory.py --duration 600 --json   # a shorter road test, one JSON object

The run: an open road 300 m long and 24 m wide, five lateral slots 4 m apart, the paper's law with
g_y/W = 20 m and a free speed of 30 m/s (capacity m W v / g_y = 7.5 veh/s), Poisson demand of
5.6 veh/s (20,160 veh/h) for an hour, dt 0.05 s, a frame every 10th tick (the default), no theory
monitors (an open road has none). About 20,000 cars pass through; each spends about 10 s on the road.

Measured, each read in a fresh child process (so that one read's memory does not hide in the other's):

* the recording's size on disk;
* opening the file alone (rerun's own store of the recording, which any read needs): wall time, peak RSS;
* ``read_car_frames`` (the long format: one row per recorded car-frame): wall time, peak RSS of the
  child and the long table's bytes; in another child, the peak of the Python/numpy allocations
  (tracemalloc, which slows the read, so that child is not timed; arrow's and rerun's memory is not in it);
* ``read_recording`` (what ``inspect``, ``export`` and ``figures`` read; on an open road it holds the long
  table, and builds the wide matrices only when asked): wall time and peak RSS;
* the wide read's size, computed, not run: frames x ids x 8 bytes x 9 float columns (x, y, vx, vy, level
  and the four theory targets), which is what ``Recording.x_m`` and its siblings would hold.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """\
name: open_memory
description: One hour of Poisson traffic at 5.6 veh/s through a short, fast open road (benchmarks/open_memory.py).
seed: 11
time: {{dt_s: 0.05, substeps: 1, duration_s: {duration}, record_every: 10}}
road: {{width_m: 24, length_m: 300}}
leader: {{speed_mps: 30.0}}
sensing:
  y: {{cone_deg: 120, range_m: 30}}
  x: {{cone_deg: 180, range_m: 6}}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {{b: 1.2, k: 0.36, g_m: 20}}
  x: {{b: 1.2, k: 0.36, g_m: 4}}
demand:
  - {{rate_veh_per_h: 20160, headway: poisson, speed_mps: 30, x_m: [4, 8, 12, 16, 20]}}
detectors:
  - {{name: loop_250, kind: loop, y_m: 250, interval_s: 300}}
"""

#: Float columns of the wide read: x, y, vx, vy, level (int64, the same 8 bytes) and the four targets.
WIDE_COLUMNS = 9

_CHILD = r"""
import json, resource, sys, time, tracemalloc
def rss_mb():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
from pathlib import Path
import numpy as np
from sandbox.io import readback
from sandbox.io.rrd import RrdStore
what, path = sys.argv[1], Path(sys.argv[2])
base = rss_mb()
t0 = time.perf_counter()
if what == "open":
    RrdStore(path)
    out = {}
elif what in ("long", "long_traced"):
    if what == "long_traced":  # the Python/numpy allocations' peak (tracemalloc slows the read: not timed)
        tracemalloc.start()
    cf = readback.read_car_frames(path)
    out = {"rows": len(cf), "ids": int(cf.ids.size), "frames": int(cf.frame_tick.size), "nbytes": cf.nbytes}
    if what == "long_traced":
        out["numpy_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
else:
    rec = readback.read_recording(path)
    out = {"rows": len(rec.car_frames), "ids": rec.n_cars, "frames": rec.n_frames}
out["wall_s"] = time.perf_counter() - t0
out["rss_base_mb"] = base
out["rss_end_mb"] = rss_mb()
out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def make_recording(path: Path, duration_s: float) -> dict:
    """Run the hour into ``path``; returns the run summary."""
    from sandbox.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        scn = Path(tmp) / "open_memory.yaml"
        scn.write_text(SCENARIO.format(duration=duration_s))
        summ = Path(tmp) / "summary.json"
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(["run", str(scn), "--out", str(path), "--summary", str(summ), "--no-theory"])
        if code != 0:
            raise SystemExit(f"the run failed (exit {code})")
        summary = json.loads(summ.read_text())
        summary["_wall_s"] = time.perf_counter() - t0
        return summary


def child(what: str, path: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", _CHILD, what, str(path)], capture_output=True, text=True,
                          cwd=ROOT, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"the {what} read failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--recording", type=Path, default=ROOT / "recordings" / "open_memory.rrd",
                    help="the recording to measure (made by the run when absent)")
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated seconds of the run (default 3600)")
    ap.add_argument("--rerun", action="store_true", help="run again even when the recording exists")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    args = ap.parse_args(argv)
    run = None
    if args.rerun or not args.recording.exists():
        args.recording.parent.mkdir(parents=True, exist_ok=True)
        run = make_recording(args.recording, args.duration)
    opened, long_, traced, full = (child(w, args.recording) for w in ("open", "long", "long_traced", "recording"))
    long_["numpy_peak_mb"] = traced["numpy_peak_mb"]
    frames, ids = long_["frames"], long_["ids"]
    wide_bytes = frames * ids * 8 * WIDE_COLUMNS
    out = {"recording": str(args.recording), "file_mb": args.recording.stat().st_size / 2**20,
           "frames": frames, "ids": ids, "car_frames": long_["rows"],
           "long": long_, "read_recording": full, "open_only": opened,
           "wide_computed_mb": wide_bytes / 2**20, "long_table_mb": long_["nbytes"] / 2**20}
    if run is not None:
        out["run"] = {"wall_s": run["_wall_s"], "fleet": {k: run["fleet"][k] for k in ("entered", "left",
                                                                                       "on_road_at_end")},
                      "demand": run.get("demand")}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    if run is not None:
        print(f"run: {run['_wall_s']:.0f} s wall; fleet {out['run']['fleet']}")
    print(f"recording {args.recording}: {out['file_mb']:.1f} MB on disk, {frames:,} frames, {ids:,} car ids, "
          f"{long_['rows']:,} car-frames ({long_['rows'] / max(frames * ids, 1):.2%} of frames x ids)")
    print(f"opening the file alone (rerun's store): peak RSS {opened['peak_rss_mb']:.0f} MB "
          f"(imports {opened['rss_base_mb']:.0f} MB), {opened['wall_s']:.2f} s")
    print(f"long read (read_car_frames): {long_['wall_s']:.2f} s, peak RSS {long_['peak_rss_mb']:.0f} MB, "
          f"table {out['long_table_mb']:.1f} MB, numpy peak (tracemalloc) {long_['numpy_peak_mb']:.1f} MB")
    print(f"read_recording (inspect/export/figures): {full['wall_s']:.2f} s, peak RSS {full['peak_rss_mb']:.0f} MB")
    print(f"wide read (frames x ids x 8 B x {WIDE_COLUMNS} columns, computed): {out['wide_computed_mb']:,.0f} MB "
          f"= {out['wide_computed_mb'] / max(out['long_table_mb'], 1e-9):,.0f} x the long table")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
