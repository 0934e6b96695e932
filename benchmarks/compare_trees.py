"""Issue 26's table for two checkouts side by side: the same benchmarks, the two trees alternating, on one machine.

Usage::

    python benchmarks/compare_trees.py BEFORE AFTER               # two checkouts, each with its own .venv
    python benchmarks/compare_trees.py BEFORE AFTER --rounds 1 --no-100k --startups 4
    python benchmarks/compare_trees.py BEFORE AFTER --out results/ # keep every benchmark's own output

Each tree is a checkout of this project with a virtual environment at ``TREE/.venv`` in which it is installed
(``pip install -e 'TREE[sumo]'`` for the platoon against SUMO; without SUMO that row says so). Each round runs,
first in BEFORE and then in AFTER, ``bench.py --workload switching --sizes 1000 10000 --repeat 3`` and
``sumo_platoon.py --repeat 3``; then, once per tree, ``bench.py --sizes 100000 --ticks 20`` (unless
``--no-100k``) and ``sweep_overhead.py --variants 8``; then ``laneless run quick_convoy --duration 1 --no-record``
``--startups`` times per tree, alternating, timed from outside (the start-up), after one untimed start per tree
and without ``PYTHONDONTWRITEBYTECODE`` (benchmarks/startup.py says why); and, in a tree that has it,
``theory_opcodes.py --json`` once: the Python opcodes the theory executes a tick at 1,000 cars, a count the
machine's load does not move. Every benchmark runs in the tree's own interpreter from the tree's own folder, so
each side measures its own code.

The table prints one figure per round (the benchmark's own medians of its interleaved repeats) for each
target of issue 26 (docs/performance.md): ratios measured in the same minutes on the same machine, which is
what a shared, noisy machine allows. The load average at each benchmark's start is printed beside the table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _python(tree: Path) -> Path:
    py = tree / ".venv" / "bin" / "python"
    if not py.is_file():
        raise SystemExit(f"compare_trees: {tree}: no .venv/bin/python (make one: python3 -m venv {tree}/.venv && "
                         f"{tree}/.venv/bin/pip install -e '{tree}[sumo]')")
    return py


def _json_rows(text: str) -> list[dict]:
    """The JSON objects a benchmark printed, one a line (its other lines left out)."""
    rows = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("{"):
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return rows


class Trees:
    """The two trees, their interpreters and where each benchmark's output is kept."""

    def __init__(self, before: Path, after: Path, out: Path | None):
        self.trees = {"before": before.resolve(), "after": after.resolve()}
        self.py = {k: _python(v) for k, v in self.trees.items()}
        self.out = out
        self.loads: list[tuple[str, str, float]] = []
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)

    def run(self, side: str, label: str, args: list[str]) -> str:
        """One benchmark (``args`` after the interpreter) in one tree; its standard output."""
        self.loads.append((side, label, os.getloadavg()[0]))
        proc = subprocess.run([str(self.py[side]), *args], cwd=self.trees[side], capture_output=True, text=True)
        if self.out is not None:
            (self.out / f"{label}_{side}.txt").write_text(proc.stdout + proc.stderr)
        if proc.returncode != 0:
            print(f"compare_trees: {side}: {' '.join(args)} exited with {proc.returncode}: "
                  f"{(proc.stderr.strip().splitlines() or [''])[-1]}", file=sys.stderr)
        return proc.stdout

    def startup(self, side: str) -> float:
        """Wall seconds of one ``laneless run quick_convoy --duration 1 --no-record`` in the tree (without
        PYTHONDONTWRITEBYTECODE, as benchmarks/startup.py: the tree's bytecode cached, as in a user's runs; the
        caller makes one untimed start per tree first)."""
        exe = self.py[side].parent / "laneless"
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        t0 = time.perf_counter()
        subprocess.run([str(exe), "run", "quick_convoy", "--duration", "1", "--no-record"], cwd=self.trees[side],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        return time.perf_counter() - t0


def _fmt(values: list, spec: str = ".2f") -> str:
    return ", ".join("-" if v is None else format(v, spec) for v in values) or "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="the checkout measured first in each round")
    ap.add_argument("after", type=Path, help="the checkout measured second")
    ap.add_argument("--rounds", type=int, default=2, help="rounds of the 1,000/10,000-car and platoon benchmarks")
    ap.add_argument("--startups", type=int, default=10, help="start-ups timed per tree")
    ap.add_argument("--no-100k", action="store_true", help="leave out the 100,000-car run (about a minute a tree)")
    ap.add_argument("--out", type=Path, default=None, help="a folder for every benchmark's own output")
    args = ap.parse_args(argv)
    t = Trees(args.before, args.after, args.out)
    sides = ("before", "after")
    sw: dict = {s: {1000: [], 10000: [], 100000: []} for s in sides}
    platoon: dict = {s: [] for s in sides}
    sweep: dict = {s: [] for s in sides}
    opcodes: dict = {s: [] for s in sides}
    for r in range(1, max(1, args.rounds) + 1):
        for s in sides:
            for row in _json_rows(t.run(s, f"switching_{r}", ["benchmarks/bench.py", "--workload", "switching",
                                                               "--sizes", "1000", "10000", "--repeat", "3", "--json"])):
                sw[s].setdefault(row["n"], []).append(row)
            res = _json_rows(t.run(s, f"platoon_{r}", ["benchmarks/sumo_platoon.py", "--repeat", "3", "--json"]))
            platoon[s].append(res[-1].get("default_over_sumo_loop") if res else None)
    for s in sides:
        if not args.no_100k:
            for row in _json_rows(t.run(s, "switching_100k", ["benchmarks/bench.py", "--workload", "switching",
                                                               "--sizes", "100000", "--ticks", "20", "--json"])):
                sw[s].setdefault(row["n"], []).append(row)
        res = _json_rows(t.run(s, "sweep", ["benchmarks/sweep_overhead.py", "--variants", "8", "--json"]))
        sweep[s].append(res[-1]["per_variant_overhead_s"] if res else None)
        if (t.trees[s] / "benchmarks" / "theory_opcodes.py").is_file():  # (a tree from before it: no figure)
            res = _json_rows(t.run(s, "theory_opcodes", ["benchmarks/theory_opcodes.py", "--json"]))
            opcodes[s].append(res[-1]["opcodes_per_tick"] if res else None)
    starts: dict = {s: [] for s in sides}
    if args.startups > 0:
        for s in sides:  # (untimed: each tree's bytecode cache written, as by a user's first run)
            t.startup(s)
    for _ in range(max(0, args.startups)):
        for s in sides:
            starts[s].append(t.startup(s))

    def col(s, n, key):
        return [row.get(key) for row in sw[s].get(n, [])]

    table = [("platoon: default laneless run / SUMO (loop car-steps/s)", {s: platoon[s] for s in sides}, ">= 1")]
    for n, target in ((1000, "<= 10"), (10000, "<= 5"), (100000, "<= 5")):
        table.append((f"switching {n:,}: default / bare step", {s: col(s, n, "ratio_to_bare") for s in sides}, target))
    for n in (1000, 10000, 100000):
        table.append((f"theory / --no-theory at {n:,}", {s: col(s, n, "ratio_to_no_theory") for s in sides}, "<= 1.3"))
    for n in (1000, 10000):
        table.append((f"World step / bare at {n:,}", {s: col(s, n, "world_ratio_to_bare") for s in sides}, "<= 1.3"))
    table.append(("peak memory at 100,000 cars [MiB]", {s: col(s, 100000, "peak_rss_mib") for s in sides}, "<= 2048"))
    table.append(("a sweep's overhead a variant [s]", sweep, "reported"))
    table.append(("the theory's Python opcodes a tick at 1,000 cars", opcodes, "reported"))
    med = {s: [statistics.median(starts[s])] if starts[s] else [] for s in sides}
    table.append((f"start-up, median of {args.startups} [s]", med, "<= 0.6"))
    print(f"before: {t.trees['before']}\nafter:  {t.trees['after']}")
    print(f"{'figure':<58} {'before':>24} {'after':>24}  target")
    for name, vals, target in table:
        spec = ".0f" if "MiB" in name or "opcodes" in name else (".3f" if "[s]" in name else ".2f")
        print(f"{name:<58} {_fmt(vals['before'], spec):>24} {_fmt(vals['after'], spec):>24}  {target}")
    loads = [v for _, _, v in t.loads]
    if loads:
        print(f"load average at the benchmarks' starts: {min(loads):.2f}-{max(loads):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
