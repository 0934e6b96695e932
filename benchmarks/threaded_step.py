"""Whether the physics step pays for a second thread beside the pipeline's Python: measured, not assumed.

Usage::

    python benchmarks/threaded_step.py                      # 1,000 and 10,000 cars of bench.py's switching formation
    python benchmarks/threaded_step.py --cars 16 100 256 1000 10000 --rounds 6

A run's tick is Python (sensing, graphs, observers, the recorder) around one C call, pymunk's step, which
releases the GIL. Overlapping the two on a 2-core machine hides the shorter of them. This measures both ways of
putting the step on a second thread, on the ``World`` of ``bench.py``'s switching formation (the lockstep
bodies, no forces), beside a pure-Python loop standing for the pipeline's work (``--python``: its length as a
fraction of the step's):

* **the World's physics thread** (``World.step_start``, ``World.step_finish``: :mod:`sandbox.engine._bodies` calls
  ``cpSpaceStep`` on a thread of its own, woken by a condition variable; the caller waits for it in C, the GIL
  released), what a run uses (:meth:`sandbox.run.tick.Pipeline.tick`);
* **a Python thread** calling ``World.step``: pymunk's ``Space.step`` runs Python before and after
  ``cpSpaceStep`` (its checks, its add and remove queues), so the thread waits for the GIL the main thread holds,
  and the two run one after the other.

Each row: the step on the main thread (``World.step``), the step handed to the thread (the hand-off and back, no
Python beside it), the Python alone, the two in sequence, and the two overlapped. The overlap pays where
``overlapped`` is below ``sequence`` (docs/performance.md, issue 26). Below ``STEP_THREAD_MIN_CARS`` the World
keeps the step on the calling thread (the hand-off costs about what the step does); the benchmark steps those
sizes on the thread anyway, through the module, to show it.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402
import numpy as np  # noqa: E402

import sandbox.engine.world as world_mod  # noqa: E402
from sandbox.io.scenario import parse_scenario  # noqa: E402


def python_work(k: int) -> None:
    s = 0.0
    for _ in range(k):
        s = s * 0.5 + 1.0


def calibrate(seconds: float) -> int:
    """Iterations of :func:`python_work` taking about ``seconds``."""
    k = 10_000
    t0 = time.perf_counter()
    python_work(k)
    per = (time.perf_counter() - t0) / k
    return max(1, int(seconds / per))


class PythonThread:
    """``World.step`` on a Python thread, handed over by two queues' locks."""

    def __init__(self, world, zero, dt):
        self._go, self._done = threading.Lock(), threading.Lock()
        self._go.acquire()
        self._done.acquire()
        self._step = lambda: world.step(zero, zero, dt, 1)
        threading.Thread(target=self._loop, daemon=True).start()

    def _loop(self):
        while True:
            self._go.acquire()
            self._step()
            self._done.release()

    def start(self):
        self._go.release()

    def finish(self):
        self._done.acquire()


def timed(f, reps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(reps):
        f()
    return 1e6 * (time.perf_counter() - t0) / reps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--reps", type=int, default=50, help="steps per figure")
    ap.add_argument("--python", type=float, default=0.6, help="the Python work's length, a fraction of the step's")
    a = ap.parse_args(argv)
    acc = world_mod._ACCESSORS
    if acc is None or not hasattr(acc.module, "step_start"):
        print("sandbox.engine._bodies is not built (or LANELESS_KERNELS=0): no physics thread to measure")
        return 0
    print(f"{os.cpu_count()} CPUs; figures in us per step (median of {a.rounds} rounds of {a.reps} steps); "
          f"the World's thread {'on' if world_mod.STEP_THREAD else 'off'} by default here")
    for n in a.cars:
        scn = parse_scenario(bench.scenario_text(n, 10, 10, "switching"), f"<threaded step {n}>")
        _, world = bench._world_for(scn)
        zero, dt = np.zeros(n), scn.time.dt_s
        world.step(zero, zero, dt, 1)  # (pymunk's checks of the new bodies: the first step is its own)

        def step(world=world, zero=zero, dt=dt):
            world.step(zero, zero, dt, 1)

        def go(world=world, zero=zero, dt=dt):  # (through the module: the World declines fewer than its minimum)
            world.space._locked = True
            assert acc.module.step_start(acc.step, world._space_addr, acc.set_force, world._addrs, zero, zero,
                                         float(world.mass_kg), dt, 1)

        def wait(world=world):
            acc.module.step_finish()
            world.space._locked = False

        direct = timed(step, a.reps)
        k = calibrate(a.python * direct * 1e-6)
        pyth = PythonThread(world, zero, dt)
        for name, (start, finish) in {"World's thread": (go, wait), "Python thread": (pyth.start, pyth.finish)}.items():
            rows = []
            for _ in range(a.rounds):
                alone = timed(step, a.reps)
                handed = timed(lambda: (start(), finish()), a.reps)
                work = timed(lambda: python_work(k), a.reps)
                overlapped = timed(lambda: (start(), python_work(k), finish()), a.reps)
                rows.append((alone, handed, work, alone + work, overlapped))
            m = np.median(np.array(rows), axis=0)
            print(f"{n:>6} cars, {name:14s}: step {m[0]:7.0f}  on the thread {m[1]:7.0f}  Python {m[2]:7.0f}  "
                  f"sequence {m[3]:7.0f}  overlapped {m[4]:7.0f}  (overlapped / sequence {m[4] / m[3]:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
