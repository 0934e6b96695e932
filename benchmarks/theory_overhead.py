"""Cost of the live theory per tick, observer by observer (the monitor, string stability, the ideal twin), on a real scenario.

Usage::

    python benchmarks/theory_overhead.py                                  # paper_steady, 50,000 ticks
    python benchmarks/theory_overhead.py scenarios/dense_road_1000.yaml
    python benchmarks/theory_overhead.py --duration 1000 --repeat 3 --json

Each observer is wrapped in a timer that reads the thread's CPU clock
(``time.thread_time``) around ``on_tick``, so the figures do not inflate when
other jobs share the machine; ``summary()`` (the end-of-run certificate over
every graph seen) is timed the same way. The whole run's CPU time with and
without the observers is printed beside them (its difference is noisier: the
machine's speed drifts by up to 2x between runs).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from sandbox.io.scenario import load_scenario
from sandbox.run.monitor import monitors
from sandbox.run.tick import simulate

ROOT = Path(__file__).resolve().parents[1]


class Timed:
    def __init__(self, inner):
        self.inner = inner
        self.cpu_s = 0.0
        self.summary_s = 0.0
        self.calls = 0

    def on_tick(self, view) -> None:
        t = time.thread_time()
        self.inner.on_tick(view)
        self.cpu_s += time.thread_time() - t
        self.calls += 1

    def summary(self) -> dict:
        t = time.thread_time()
        out = self.inner.summary()
        self.summary_s += time.thread_time() - t
        return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "paper_steady.yaml"))
    p.add_argument("--duration", type=float, help="override time.duration_s")
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    over = [f"time.duration_s={a.duration!r}"] if a.duration else []
    scn = load_scenario(a.scenario, over)
    rows = []
    for _ in range(a.repeat):
        t0 = time.process_time()
        simulate(scn)
        cpu_base = time.process_time() - t0
        observers = [Timed(o) for o in monitors(scn)]  # the theory observers every run attaches
        t0 = time.process_time()
        out = simulate(scn, observers=observers)
        cpu_with = time.process_time() - t0
        ticks = out.ticks + 1
        per = {type(o.inner).__name__: o for o in observers}
        rows.append({
            "scenario": scn.name, "cars": int(out.ids.shape[0]), "ticks": ticks,
            "run_cpu_s_without": cpu_base, "run_cpu_s_with": cpu_with,
            "us_per_tick": {name: 1e6 * o.cpu_s / ticks for name, o in per.items()},
            "summary_cpu_s": sum(o.summary_s for o in observers),
            "analyses": out.extras["analysis"].get("analyses"),
            "overhead_fraction": sum(o.cpu_s for o in observers) / max(cpu_base, 1e-9),
        })
    for r in rows:
        if a.json:
            print(json.dumps(r))
        else:
            each = ", ".join(f"{name} {us:.1f}" for name, us in r["us_per_tick"].items())
            print(f"{r['scenario']}: {r['cars']} cars, {r['ticks']} ticks; run CPU {r['run_cpu_s_without']:.2f} s "
                  f"without / {r['run_cpu_s_with']:.2f} s with the theory; us/tick: {each} "
                  f"({r['analyses']} analyses); end-of-run summary {r['summary_cpu_s']:.2f} s; "
                  f"observers = {100 * r['overhead_fraction']:.1f} % of the bare run")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
