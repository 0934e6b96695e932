"""Issue 26's ratios from four runs ticked in turn in one process, so the host's drift falls on all four alike.

Usage::

    python benchmarks/lockstep.py                                  # 1,000 cars of bench.py's switching formation
    python benchmarks/lockstep.py --rounds 12
    python benchmarks/lockstep.py --cars 10000 --rounds 5
    python benchmarks/lockstep.py --chunk 25                       # each run's data evicted every 25 ticks
    python benchmarks/lockstep.py --chunk 501 --json               # one chunk a run: the four one after another

``bench.py`` times its four runs one after another (the default run, ``--no-theory``, the ``World`` step and the
bare pymunk step), so each of its ratios divides two moments of the host, whose speed drifts by up to 2x from
one minute to the next (docs/performance.md). Here the four are built at once and ticked in turn, ``--chunk``
ticks at a time (default: a quarter of the ticks): a *cycle* is one chunk of each, in an order rotated every
cycle so that no run always follows the same other, until every run has done its ticks. Every ratio then
compares the same stretch of the host's time.

The chunk is a trade: a chunk's first ticks find the caches full of another run's data. That costs the run with
more data (the default run, with the theory's) more, so small chunks raise the theory's ratio; and the bare and
``World`` steps' chunks start cold too, which makes them slower than repeated alone and lowers every ratio over
them. Large chunks cancel less of the host's drift. One chunk a run (``--chunk`` past the ticks) is ``bench.py``'s
protocol: the four one after another (docs/performance.md, the nineteenth round, has the figures of both).

Each run is what ``bench.py`` times: the default assembly of ``laneless run`` (every observer, a real recording
every 10th tick) and ``--no-theory``, ticked by ``Pipeline.tick`` from the first tick to the last with Python's
collector as the run's loop has it (``setup_frozen``); ``World.step`` and the bare step after their untimed
first step. A round's figures are each run's whole time divided by its ticks (as ``bench.py`` divides its
loop's), their ratios, and the median of the cycles' own ratios; with ``--rounds K``, the medians of the
rounds' figures and how many rounds were over each target.
"""

from __future__ import annotations

import argparse
import json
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
import numpy as np  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.run.assembly import observers_for, recorder_for  # noqa: E402
from sandbox.run.tick import Pipeline, setup_frozen  # noqa: E402

#: The four runs, in the order of the first cycle.
RUNS = ("default", "no_theory", "world", "bare")
#: The ratios reported: name -> (numerator, denominator).
RATIOS = {"theory": ("default", "no_theory"), "default_bare": ("default", "bare"),
          "no_theory_bare": ("no_theory", "bare"), "world_bare": ("world", "bare")}


class PipelineRun:
    """A run of ``laneless run``'s pipeline, ticked a chunk at a time."""

    def __init__(self, scn, path: Path, theory: bool):
        self.rec = recorder_for(scn, path, recording_id=str(uuid.uuid4()), command=["lockstep"])
        self.pipeline = Pipeline(scn, self.rec, observers=observers_for(scn, self.rec, theory=theory))
        self.done = False

    def run(self, k: int) -> None:
        """Up to ``k`` ticks; the run's last tick (recorded, nothing decided) ends it."""
        tick = self.pipeline.tick
        for _ in range(k):
            if not tick():
                self.done = True
                return

    def close(self) -> None:
        self.rec.close()


class _Steps:
    """A step repeated ``ticks`` times, a chunk at a time."""

    def __init__(self, ticks: int):
        self.left = ticks
        self.done = ticks <= 0

    def run(self, k: int) -> None:
        k = min(k, self.left)
        self._steps(k)
        self.left -= k
        self.done = self.left <= 0

    def close(self) -> None:
        pass


class WorldRun(_Steps):
    """``bench.py``'s ``World`` step (its ``floor``): the project's step on the same bodies, no forces."""

    def __init__(self, scn, ticks: int):
        super().__init__(ticks)
        init, self.world = bench._world_for(scn)
        self.zero = np.zeros(init.x.shape[0])
        self.dt, self.substeps = scn.time.dt_s, scn.time.substeps
        self.world.step(self.zero, self.zero, self.dt, self.substeps)  # (the row map is built on the first step)

    def _steps(self, k: int) -> None:
        step, zero, dt, sub = self.world.step, self.zero, self.dt, self.substeps
        for _ in range(k):
            step(zero, zero, dt, sub)


class BareRun(_Steps):
    """``bench.py``'s bare pymunk step of the same boxes (:func:`bench.bare_space`)."""

    def __init__(self, scn, ticks: int):
        super().__init__(ticks)
        self.space = bench.bare_space(scn)
        self.dt, self.substeps = scn.time.dt_s / scn.time.substeps, scn.time.substeps

    def _steps(self, k: int) -> None:
        step, dt = self.space.step, self.dt
        for _ in range(k * self.substeps):
            step(dt)


def lockstep(runs: dict, chunk: int, clock=time.perf_counter) -> dict[str, list[float | None]]:
    """Tick ``runs`` (name -> a runner with ``run(k)`` and ``done``) in turn, ``chunk`` ticks at a time, the
    order rotated by one every cycle, until all are done. Per run, the seconds of each cycle's chunk (None for
    the cycles after it was done)."""
    names = list(runs)
    out: dict[str, list[float | None]] = {name: [] for name in names}
    cycle = 0
    while not all(r.done for r in runs.values()):
        at = cycle % len(names)
        for name in names[at:] + names[:at]:
            r = runs[name]
            if r.done:
                out[name].append(None)
                continue
            t0 = clock()
            r.run(chunk)
            out[name].append(clock() - t0)
        cycle += 1
    return out


def figures(chunks: dict[str, list[float | None]], ticks: int) -> dict:
    """A round's figures from its chunks' seconds: each run's ms a tick (its whole time / ``ticks``), the
    :data:`RATIOS` of those, and (``cycles``) the median, over the cycles in which both runs of a ratio ticked,
    of that cycle's own ratio."""
    ms = {name: 1000.0 * sum(t for t in ts if t is not None) / ticks for name, ts in chunks.items()}
    out = {"ms_per_tick": ms, "cycles": {}}
    for key, (a, b) in RATIOS.items():
        out[key] = ms[a] / ms[b]
        own = [x / y for x, y in zip(chunks[a], chunks[b]) if x is not None and y is not None and y > 0]
        out["cycles"][key] = statistics.median(own) if own else float("nan")
    return out


def one_round(scn, ticks: int, chunk: int, tmp: Path) -> dict:
    """The four runs built afresh and ticked in lockstep; their figures (:func:`figures`) and ticks."""
    runs = {"default": PipelineRun(scn, tmp / "default.rrd", theory=True),
            "no_theory": PipelineRun(scn, tmp / "no_theory.rrd", theory=False),
            "world": WorldRun(scn, ticks), "bare": BareRun(scn, ticks)}
    try:
        with setup_frozen():
            chunks = lockstep(runs, chunk)
    finally:
        for r in runs.values():
            r.close()
    out = figures(chunks, ticks)
    out["ticks"] = {"default": runs["default"].pipeline.tick_index, "no_theory": runs["no_theory"].pipeline.tick_index,
                    "world": ticks - runs["world"].left, "bare": ticks - runs["bare"].left}
    out["cycles_run"] = len(chunks["default"])
    return out


def bare_target(n: int) -> float | None:
    """Issue 26's bound on the default run over the bare step: 10 at 1,000 cars, 5 from 10,000."""
    return 5.0 if n >= 10000 else 10.0 if n == 1000 else None


def summary(rounds: list[dict], n: int) -> dict:
    """The medians of the rounds' figures, and how many rounds were over each of issue 26's targets."""
    med = {key: statistics.median(r[key] for r in rounds) for key in RATIOS}
    cyc = {key: statistics.median(r["cycles"][key] for r in rounds) for key in RATIOS}
    ms = {name: statistics.median(r["ms_per_tick"][name] for r in rounds) for name in RUNS}
    targets = {"theory": 1.3, "default_bare": bare_target(n), "world_bare": 1.3}
    over = {key: sum(r[key] > t for r in rounds) for key, t in targets.items() if t is not None}
    return {"cars": n, "rounds": len(rounds), "ms_per_tick": ms, **med, "cycles": cyc, "targets": targets,
            "rounds_over": over}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=1000)
    ap.add_argument("--ticks", type=int, default=0, help="ticks a run (default: bench.py's for the size)")
    ap.add_argument("--chunk", type=int, default=0,
                    help="ticks a run does in its turn (default: a quarter of the ticks, at least 1)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--record-every", type=int, default=10)
    ap.add_argument("--json", action="store_true", help="one JSON line a round, then the summary's")
    args = ap.parse_args(argv)
    ticks = args.ticks or bench.default_ticks(args.cars, "switching")
    chunk = args.chunk or max(1, ticks // 4)
    if ticks < 1 or chunk < 1 or args.rounds < 1:
        ap.error("--ticks, --chunk and --rounds must be at least 1")
    scn = parse_scenario(bench.scenario_text(args.cars, ticks, args.record_every, "switching"), "<lockstep>")
    rounds = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        # (lazy imports and the process's one-time costs first, as bench.py does: charged to no run)
        bench._run(parse_scenario(bench.scenario_text(args.cars, 3, args.record_every, "switching"), "<warm-up>"),
                   tmp / "warm-up.rrd", theory=True)
        for i in range(args.rounds):
            r = one_round(scn, ticks, chunk, tmp)
            rounds.append(r)
            if args.json:
                print(json.dumps({"round": i, "cars": args.cars, "chunk": chunk, **r}), flush=True)
            else:
                ms = r["ms_per_tick"]
                print(f"round {i + 1}: ms a tick default {ms['default']:.3f}, --no-theory {ms['no_theory']:.3f}, "
                      f"World {ms['world']:.3f}, bare {ms['bare']:.3f}; theory x{r['theory']:.3f} "
                      f"(cycles x{r['cycles']['theory']:.3f}), default/bare x{r['default_bare']:.2f} "
                      f"(cycles x{r['cycles']['default_bare']:.2f}), World/bare x{r['world_bare']:.3f}", flush=True)
    s = summary(rounds, args.cars)
    if args.json:
        print(json.dumps({"summary": True, "chunk": chunk, "ticks": ticks, **s}))
        return 0
    print(f"{args.cars} cars, {ticks} ticks a run in chunks of {chunk}, {len(rounds)} round(s), medians "
          "(the cycles' own ratios in brackets; rounds over the target):")
    for key, label in (("theory", "theory / --no-theory"), ("default_bare", "default / bare step"),
                       ("no_theory_bare", "--no-theory / bare step"), ("world_bare", "World step / bare")):
        t = s["targets"].get(key)
        tail = f"   target <= {t:g}, {s['rounds_over'][key]} of {len(rounds)} over" if t is not None else ""
        print(f"  {label:<24} {s[key]:7.3f}  ({s['cycles'][key]:.3f}){tail}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
