"""Two builds of the compiled kernels side by side in one process: the same calls, interleaved, bit for bit.

Usage::

    git worktree add ../other REV && (cd ../other && python setup.py build_ext --inplace)
    python benchmarks/kernel_ab.py ../other/sandbox/model/_kernels.*.so             # 1,000 cars, every kernel
    python benchmarks/kernel_ab.py OTHER.so --cars 10000 --ticks 20 --kernels held_pair consensus_law

A change to a kernel (``sandbox/model/_kernels.c``) gains a few microseconds a call at most, and on a shared machine
two runs a minute apart differ by more than that (docs/performance.md: a 24 -> 13.5 us "gain" of the ideal twin's
kernel was two moments of the host; side by side it was 24.8 against 24.9 us). So: a short run of ``bench.py``'s
switching formation with this tree's kernels captures the last call of each kernel (its arguments copied); then both
builds (this tree's, labelled ``this``, and ``OTHER``) run each captured call in turn, ``--rounds`` rounds of
``--calls`` calls each, interleaved (the build that goes first swapped every round). Every call gets fresh copies of
the array arguments (some kernels write into theirs), made before its clock starts; what the copies cost is printed
beside. Prints per kernel the median microseconds a call of each build, their ratio, and whether both builds returned
and wrote the same bits.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import sandbox.cli

sandbox.cli.one_blas_thread()  # as `laneless run`: before numpy's first use
sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.model import kernels  # noqa: E402


def load(path: Path, package: str):
    """The extension module at ``path`` as ``<package>._kernels`` (its init function is ``PyInit__kernels``: any
    package name loads it, so two builds live in one process)."""
    spec = importlib.util.spec_from_file_location(f"{package}._kernels", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"kernel_ab: {path}: not an extension module")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _copied(args: tuple) -> list:
    return [a.copy() if isinstance(a, np.ndarray) else a for a in args]


def capture(names: list[str], cars: int, ticks: int) -> dict[str, tuple]:
    """The last call of each kernel in ``names`` during a run of the switching formation (arguments copied)."""
    calls: dict[str, tuple] = {}
    saved = {}
    for name in names:
        fn = getattr(kernels, name)
        saved[name] = fn

        def spy(*args, _fn=fn, _name=name):
            calls[_name] = tuple(_copied(args))
            return _fn(*args)

        setattr(kernels, name, spy)
    try:
        scn = parse_scenario(bench.scenario_text(cars, ticks, 10, "switching"), f"<kernel_ab {cars}>")
        with tempfile.TemporaryDirectory() as d:
            bench._run(scn, Path(d) / "capture.rrd", theory=True)
    finally:
        for name, fn in saved.items():
            setattr(kernels, name, fn)
    return calls


def _bits(v) -> object:
    if isinstance(v, np.ndarray):
        return (v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, (tuple, list)):
        return tuple(_bits(x) for x in v)
    if isinstance(v, float):
        return ("float", np.float64(v).tobytes())
    return v


def outcome(fn, args: tuple) -> tuple:
    """What a call gives: its result and its array arguments after it, as bytes."""
    fresh = _copied(args)
    result = fn(*fresh)
    return _bits(result), tuple(_bits(a) for a in fresh if isinstance(a, np.ndarray))


def timed(fn, args: tuple, calls: int) -> float:
    """Microseconds a call (on fresh argument copies, made before the clock starts)."""
    total = 0.0
    for _ in range(calls):
        fresh = _copied(args)
        t0 = time.perf_counter()
        fn(*fresh)
        total += time.perf_counter() - t0
    return 1e6 * total / calls


def copy_cost(args: tuple, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        _copied(args)
    return 1e6 * (time.perf_counter() - t0) / calls


def compare(this, other, calls_of: dict[str, tuple], rounds: int, calls: int) -> list[dict]:
    rows = []
    for name, args in calls_of.items():
        a, b = getattr(this, name, None), getattr(other, name, None)
        if a is None or b is None:
            rows.append({"kernel": name, "missing": "this" if a is None else "other"})
            continue
        t = {"this": [], "other": []}
        for r in range(rounds):
            for side in (("this", "other") if r % 2 == 0 else ("other", "this")):
                t[side].append(timed(a if side == "this" else b, args, calls))
        this_us, other_us = statistics.median(t["this"]), statistics.median(t["other"])
        rows.append({"kernel": name, "this_us": this_us, "other_us": other_us, "ratio": this_us / other_us,
                     "copies_us": copy_cost(args, calls), "same_bits": outcome(a, args) == outcome(b, args)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the other build's _kernels extension module (.so)")
    ap.add_argument("--cars", type=int, default=1000)
    ap.add_argument("--ticks", type=int, default=100, help="ticks of the run the calls are captured from")
    ap.add_argument("--kernels", nargs="+", help="the kernels to compare (default: every one the run calls)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=100, help="calls a round")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if getattr(kernels, "_kernels", None) is None:
        raise SystemExit("kernel_ab: this tree's kernels are not built (python setup.py build_ext --inplace) "
                         "or are off (LANELESS_KERNELS)")
    if not args.other.is_file():
        raise SystemExit(f"kernel_ab: {args.other}: no such file")
    names = args.kernels or [n for n in kernels.__all__ if n not in ("ENABLED", "available")
                             and getattr(kernels, n, None) is not None]
    unknown = [n for n in names if n not in kernels.__all__ or n in ("ENABLED", "available")]
    if unknown:
        raise SystemExit(f"kernel_ab: no such kernel: {', '.join(unknown)}")
    calls_of = capture(names, args.cars, args.ticks)
    rows = compare(kernels._kernels, load(args.other, "_kernel_ab_other"), calls_of, args.rounds, args.calls)
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f"{args.cars} cars, the last call of each kernel in {args.ticks} ticks; {args.rounds} rounds of "
          f"{args.calls} calls, medians (us a call; the argument copies before each call not counted, their cost beside)")
    print(f"{'kernel':>16} {'this':>9} {'other':>9} {'ratio':>6} {'copies':>7}  same bits")
    for r in rows:
        if "missing" in r:
            print(f"{r['kernel']:>16}  not in the {r['missing']} build")
            continue
        print(f"{r['kernel']:>16} {r['this_us']:>9.1f} {r['other_us']:>9.1f} {r['ratio']:>6.2f} "
              f"{r['copies_us']:>7.1f}  {'yes' if r['same_bits'] else 'NO'}")
    for name in names:
        if name not in calls_of:
            print(f"{name:>16}  not called in this run")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
