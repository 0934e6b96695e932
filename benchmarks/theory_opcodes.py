"""The live theory's interpreter work per tick, counted: Python opcodes executed inside the theory observers.

Usage::

    python benchmarks/theory_opcodes.py                          # bench.py's switching formation, 1,000 cars
    python benchmarks/theory_opcodes.py --cars 10000 --ticks 40 --top 30
    python benchmarks/theory_opcodes.py --all                    # every observer, not only the theory's
    python benchmarks/theory_opcodes.py --json                   # one JSON line (benchmarks/compare_trees.py)

What the theory costs at 1,000 cars is mostly interpreter glue around compiled kernels (docs/performance.md,
issue 26), and on a shared machine a wall-time median cannot tell a change of a few per cent from the host's
noise. The count of opcodes the interpreter executes is exact and the same from one process to the next (same
scenario, same seed, any hash seed; a second run in the same process may differ by a few, what the first filled
once a process), so a change to the glue can be judged by it: each observer's ``on_tick`` after ``--skip`` ticks runs
under ``sys.settrace`` with opcode events, and every opcode is charged to the function executing it (the time
spent in C, numpy's and the kernels', is not counted: it is measured by ``bench.py`` and
``theory_overhead.py``). Prints the opcodes per tick in all and per observer, then the ``--top`` functions.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.run.assembly import observers_for, recorder_for  # noqa: E402
from sandbox.run.law_monitor import LawMonitor  # noqa: E402
from sandbox.run.monitor import monitors  # noqa: E402
from sandbox.run.tick import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _where(code) -> str:
    name = code.co_filename
    for cut in ("/site-packages/", str(ROOT) + "/"):
        if cut in name:
            name = name.split(cut, 1)[1]
    return f"{name}:{code.co_name}"


class Counted:
    """An observer whose ``on_tick`` (after ``skip`` ticks) runs with every opcode counted, by function."""

    def __init__(self, inner, skip: int, by_function: collections.Counter):
        self.inner, self.skip, self.by_function = inner, skip, by_function
        self.opcodes = 0
        self.ticks = 0

    def _tracer(self, frame, event, arg):
        frame.f_trace_opcodes = True
        key = _where(frame.f_code)
        counts = self.by_function

        def local(frame, event, arg):
            if event == "opcode":
                counts[key] += 1
                self.opcodes += 1
            return local

        return local

    def on_tick(self, view) -> None:
        if view.tick < self.skip:
            self.inner.on_tick(view)
            return
        self.ticks += 1
        sys.settrace(self._tracer)
        try:
            self.inner.on_tick(view)
        finally:
            sys.settrace(None)

    def summary(self) -> dict:
        return self.inner.summary()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=1000)
    ap.add_argument("--ticks", type=int, default=150, help="ticks of the run")
    ap.add_argument("--skip", type=int, default=50, help="ticks before the count starts (the first analyses)")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--all", action="store_true", help="count every observer (the guards too)")
    ap.add_argument("--json", action="store_true", help="one JSON line: the opcodes a tick in all, per observer and "
                                                         "per function (the --top ones)")
    a = ap.parse_args(argv)
    scn = parse_scenario(bench.scenario_text(a.cars, a.ticks, 10, "switching"), f"<opcodes {a.cars}>")
    by_function: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as d:
        rec = recorder_for(scn, Path(d) / "run.rrd", recording_id=str(uuid.uuid4()), command=["theory_opcodes"])
        try:
            obs = observers_for(scn, rec)
            theory = {type(o) for o in monitors(scn)} | {LawMonitor}  # (what theory=False leaves out)
            counted = [Counted(o, a.skip, by_function) if a.all or type(o) in theory else o for o in obs]
            simulate(scn, rec, observers=counted)
        finally:
            rec.close()
    per = [c for c in counted if isinstance(c, Counted)]
    ticks = max(1, per[0].ticks) if per else 1
    total = sum(c.opcodes for c in per)
    if a.json:
        print(json.dumps({"cars": a.cars, "ticks": ticks, "opcodes_per_tick": total / ticks,
                          "by_observer": {type(c.inner).__name__: c.opcodes / ticks for c in per},
                          "by_function": {k: v / ticks for k, v in by_function.most_common(a.top)}}))
        return 0
    print(f"{a.cars} cars, switching formation: {total / ticks:,.0f} Python opcodes a tick in "
          f"{'every observer' if a.all else 'the theory observers'} (ticks {a.skip}..{a.ticks})")
    for c in per:
        print(f"  {type(c.inner).__name__:28s} {c.opcodes / ticks:9,.0f}")
    print(f"the {a.top} functions that execute the most:")
    for key, v in by_function.most_common(a.top):
        print(f"  {v / ticks:9,.1f}  {key}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
