"""A sweep's per-variant overhead: K variants of a one-second quick_convoy run, one worker, against one such run.

Usage::

    python benchmarks/sweep_overhead.py              # K = 8
    python benchmarks/sweep_overhead.py --variants 16 --json
    python benchmarks/sweep_overhead.py --record     # each variant writing its recording, against a recorded run

Each variant of ``laneless sweep`` runs in a process of its own, forked from a server that has imported numpy,
scipy, pymunk and the package once (:mod:`sandbox.sweep.forked`; before 2026-12-24 a fresh interpreter each,
``python -m sandbox.sweep.worker``, which every variant with ``--trust-code`` still is), so a variant pays its
validation, building the world and the first analysis, and the fork, but not the imports. The sweep here has K variants (``seed: 1..K``) of
``quick_convoy`` cut to 1 s (20 ticks) without recordings, run with ``--workers 1``; the figure is the wall
time per variant, beside ``laneless run quick_convoy --duration 1 --no-record`` as a process of its own
(median of three) and the run's own loop time from its summary, so what a variant costs beyond its ticks is
read off directly. ``--record``: the variants write their recordings (``record: true``) and the single run its own
(``--out`` for ``--no-record``), so what a recorded variant costs beyond its ticks is read off the same way.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from startup import laneless, run_env

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=8)
    ap.add_argument("--record", action="store_true", help="the variants and the single run write recordings")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    k = max(1, args.variants)
    env, _ = run_env()  # (without PYTHONDONTWRITEBYTECODE: the package's bytecode cached, as in a user's runs)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        shutil.copy(ROOT / "scenarios" / "quick_convoy.yaml", tmp / "quick_convoy.yaml")
        seeds = ", ".join(str(s) for s in range(1, k + 1))
        (tmp / "overhead.sweep.yaml").write_text(
            "name: overhead\nscenario: quick_convoy.yaml\nset:\n  time.duration_s: 1\n"
            f"grid:\n  seed: [{seeds}]\nmeasure:\n  - sim_time_s\nresults:\n  dir: out\n  format: csv\n"
            f"  record: {'true' if args.record else 'false'}\n")
        singles, loops = [], []
        for i in range(3):
            summ = tmp / f"s{i}.json"
            t0 = time.perf_counter()
            out = ["--out", str(tmp / f"s{i}.rrd")] if args.record else ["--no-record"]
            subprocess.run([*laneless(), "run", str(tmp / "quick_convoy.yaml"), "--duration", "1", *out,
                            "--summary", str(summ)], check=True, capture_output=True, cwd=tmp, env=env)
            singles.append(time.perf_counter() - t0)
            loops.append(json.loads(summ.read_text())["performance"]["wall_s"])
        t0 = time.perf_counter()
        proc = subprocess.run([*laneless(), "sweep", str(tmp / "overhead.sweep.yaml"), "--workers", "1"],
                              capture_output=True, text=True, cwd=tmp, env=env)
        sweep_s = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"laneless sweep failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    single, loop = statistics.median(singles), statistics.median(loops)
    res = {"variants": k, "record": args.record, "sweep_s": sweep_s, "per_variant_s": sweep_s / k, "single_run_process_s": single,
           "single_run_loop_s": loop, "per_variant_overhead_s": sweep_s / k - loop}
    if args.json:
        print(json.dumps(res))
        return 0
    what = "recorded " if args.record else ""
    print(f"sweep of {k} one-second {what}quick_convoy variants, --workers 1: {sweep_s:.2f} s, "
          f"{sweep_s / k:.3f} s a variant")
    print(f"one laneless run of the same as its own process: {single:.3f} s (its loop {loop * 1000:.1f} ms)")
    print(f"per-variant overhead beyond the ticks: {sweep_s / k - loop:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
