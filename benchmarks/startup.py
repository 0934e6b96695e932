"""Start-up: ``laneless run quick_convoy --duration 1 --no-record`` as a process of its own, the median of K runs.

Usage::

    python benchmarks/startup.py                 # K = 10
    python benchmarks/startup.py --runs 20 --json
    python benchmarks/startup.py --keep-env      # with PYTHONDONTWRITEBYTECODE, if it is set, left in
    python benchmarks/startup.py --laneless ../before/.venv/bin/laneless --against .venv/bin/laneless --runs 20
    python benchmarks/startup.py --record        # the main job's start: the same run writing its recording

Issue 26's fourth target: at most 0.6 s of wall time, the median of repeated runs. Each run is timed from
outside: the process's whole wall time (the interpreter, the imports, validation, building the world, the first
analysis, 20 ticks, the summary), with its CPU time (user and system, from the children's resource usage). One
untimed run comes first, so Python's bytecode cache of the package (``__pycache__``) is there, as a user's
first run writes it.

``PYTHONDONTWRITEBYTECODE`` in the environment keeps Python from writing that cache. Then every start compiles
the package's modules (about 120) from source again, which took 0.3 s of each start on this machine (the
sessions that measured 1.3 s here had it set). The runs here leave it out of their environment and say so, to
time what every run after a user's first costs; ``--keep-env`` keeps it. This machine is shared: the CPU
time beside the wall time tells a slow host (both grow) from waiting (only the wall time grows).

``--against CMD`` times a second command in pairs with the first: one start of each in turn (the order swapped
every pair, after one untimed start of each), so both see the same minutes of a host whose speed drifts; it
prints both medians, the median of the pairs' differences and in how many pairs the second was faster.

``--record`` times the same run writing its rerun recording (into a temporary folder), the main job's start: it
adds rerun's import and the recording's start, which the target's ``--no-record`` run does not have.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: What Python reads to leave the bytecode cache unwritten (a non-empty value).
NO_BYTECODE = "PYTHONDONTWRITEBYTECODE"


def laneless() -> list[str]:
    """The ``laneless`` command of this interpreter's environment (``python -m sandbox`` without one)."""
    exe = Path(sys.executable).with_name("laneless")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "sandbox"]


def run_env(keep: bool = False) -> tuple[dict[str, str], bool]:
    """The environment the timed runs get: this one, without ``PYTHONDONTWRITEBYTECODE`` unless ``keep``; and
    whether it was left out."""
    env = dict(os.environ)
    dropped = not keep and env.pop(NO_BYTECODE, None) is not None
    return env, dropped


def bytecode_cached() -> bool | None:
    """Whether the package's command-line module has its bytecode cached (None: the package is not found)."""
    spec = importlib.util.find_spec("sandbox.cli.run")
    if spec is None or not spec.origin:
        return None
    return Path(importlib.util.cache_from_source(spec.origin)).is_file()


def run_args(out: Path | None = None) -> list[str]:
    """The timed command's arguments: the run without a recording, or writing one to ``out``."""
    return ["run", "quick_convoy", "--duration", "1", *(["--out", str(out)] if out is not None else ["--no-record"])]


#: The timed command's arguments (:func:`run_args`; ``--record`` sets a recording's).
RUN_ARGS = run_args()


def time_one(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall s, CPU s) of one start-up of ``cmd``; a failing run ends the benchmark, naming it."""
    argv = [*cmd, *RUN_ARGS]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"startup: {' '.join(argv)} exited with {proc.returncode}: "
                         f"{(proc.stderr.strip().splitlines() or [''])[-1]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def time_runs(cmd: list[str], runs: int, env: dict[str, str]) -> list[tuple[float, float]]:
    """(wall s, CPU s) of each of ``runs`` runs of ``cmd``, after one untimed run."""
    time_one(cmd, env)
    return [time_one(cmd, env) for _ in range(runs)]


def time_pairs(first: list[str], second: list[str], runs: int,
               env: dict[str, str]) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """``runs`` pairs of start-ups of the two commands, the order swapped every pair, after one untimed start of
    each: their (wall s, CPU s), pair by pair."""
    time_one(first, env)
    time_one(second, env)
    a, b = [], []
    for i in range(runs):
        if i % 2 == 0:
            a.append(time_one(first, env))
            b.append(time_one(second, env))
        else:
            b.append(time_one(second, env))
            a.append(time_one(first, env))
    return a, b


def _figures(times: list[tuple[float, float]]) -> dict:
    walls, cpus = [w for w, _ in times], [c for _, c in times]
    return {"runs": len(times), "median_s": statistics.median(walls), "min_s": min(walls), "max_s": max(walls),
            "median_cpu_s": statistics.median(cpus)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="timed runs (after one untimed run)")
    ap.add_argument("--laneless", default=None, help="the command to time (default: this environment's laneless)")
    ap.add_argument("--against", default=None, metavar="CMD",
                    help="a second command, timed in alternating pairs with the first")
    ap.add_argument("--keep-env", action="store_true", help=f"leave {NO_BYTECODE} in the runs' environment")
    ap.add_argument("--record", action="store_true", help="time the run writing its recording (not --no-record)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    global RUN_ARGS
    with tempfile.TemporaryDirectory() as tmp:
        RUN_ARGS = run_args(Path(tmp) / "startup.rrd" if args.record else None)
        try:
            return _main(args)
        finally:
            RUN_ARGS = run_args()


def _main(args) -> int:
    env, dropped = run_env(args.keep_env)
    cmd = [args.laneless] if args.laneless else laneless()
    runs = max(1, args.runs)
    if args.against:
        a, b = time_pairs(cmd, [args.against], runs, env)
        times = a
        diffs = [y[0] - x[0] for x, y in zip(a, b)]
        vs = {"command": args.against, **_figures(b), "median_difference_s": statistics.median(diffs),
              "faster_pairs": sum(d < 0 for d in diffs)}
    else:
        times, vs = time_runs(cmd, runs, env), None
    res = {**_figures(times), "command": " ".join(["laneless", *RUN_ARGS]), "target_s": None if args.record else 0.6,
           "dropped_no_bytecode": dropped,
           "bytecode_cached": bytecode_cached(), "load_average": os.getloadavg()[0]}
    if vs is not None:
        res["against"] = vs
    if args.json:
        print(json.dumps(res))
        return 0
    if dropped:
        print(f"({NO_BYTECODE} was set: left out of the runs' environment, so the package's bytecode is cached "
              f"as in a user's every run after the first; --keep-env keeps it)")
    elif os.environ.get(NO_BYTECODE):
        print(f"({NO_BYTECODE} is set and kept: every run compiles the package from source)")
    shown = " ".join(["laneless", *RUN_ARGS[:4], "--out <tmp>/startup.rrd" if args.record else "--no-record"])
    target = "" if args.record else " (target: at most 0.6 s)"
    print(f"start-up, {shown}, {len(times)} runs: median "
          f"{res['median_s']:.3f} s ({res['min_s']:.3f}-{res['max_s']:.3f}), CPU {res['median_cpu_s']:.3f} s"
          f"{target}; bytecode cached: {res['bytecode_cached']}; load average {res['load_average']:.2f}")
    if vs is not None:
        print(f"against {vs['command']}, in {len(diffs)} alternating pairs: median {vs['median_s']:.3f} s "
              f"({vs['min_s']:.3f}-{vs['max_s']:.3f}), CPU {vs['median_cpu_s']:.3f} s; the pairs' difference "
              f"{vs['median_difference_s']:+.3f} s (median), faster in {vs['faster_pairs']} of {len(diffs)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
