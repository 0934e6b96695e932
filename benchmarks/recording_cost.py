"""Recording size and logging cost: ``python benchmarks/recording_cost.py [--quick]``.

Runs ``scenarios/paper_steady.yaml`` (12 cars, 1,001 frames) and ``scenarios/dense_road_1000.yaml``
(1,000 cars, 61 frames) through ``simulate`` with the real recorder, times every ``frame`` call
(and ``close``), and prints the file size and the cost per recorded frame, with the default
buffering (``send_columns`` every 256 frames, about 16 MiB or 1 s) and without it (``buffer_frames=1``).
Not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(scenario: Path, overrides: list[str], buffer_frames: int, out_dir: Path) -> dict:
    from sandbox.io.recording import RerunRecorder
    from sandbox.io.scenario import load_scenario
    from sandbox.run.tick import simulate

    scn = load_scenario(scenario, overrides)
    path = out_dir / f"{scn.name}_b{buffer_frames}.rrd"
    rec = RerunRecorder.for_scenario(path, scn, recording_id=str(uuid.uuid4()), command=["benchmark"],
                                     buffer_frames=buffer_frames)
    spent = [0.0, 0]
    frame = rec.frame

    def timed(f):
        t0 = time.perf_counter()
        frame(f)
        spent[0] += time.perf_counter() - t0
        spent[1] += 1

    rec.frame = timed
    out = simulate(scn, rec)
    t0 = time.perf_counter()
    rec.close()
    close_s = time.perf_counter() - t0
    size = path.stat().st_size
    return {"scenario": scn.name, "cars": int(out.ids.shape[0]), "frames": spent[1], "buffer_frames": buffer_frames,
            "bytes": size, "bytes_per_frame": size / max(spent[1], 1),
            "ms_per_frame": 1000 * (spent[0] + close_s) / max(spent[1], 1), "sim_wall_s": out.wall_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="paper_steady for 1000 s only")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for scenario, over in ((ROOT / "scenarios/paper_steady.yaml", ["time.duration_s=1000"] if args.quick else []),
                               (ROOT / "scenarios/dense_road_1000.yaml", [])):
            for b in (64, 1):
                rows.append(measure(scenario, over, b, Path(tmp)))
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(f"{r['scenario']:<16} {r['cars']:>5} cars {r['frames']:>5} frames  buffer {r['buffer_frames']:>3}: "
                  f"{r['bytes'] / 1e6:7.2f} MB ({r['bytes_per_frame'] / 1e3:6.1f} kB/frame), "
                  f"{r['ms_per_frame']:6.3f} ms/frame")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
