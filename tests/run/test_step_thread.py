"""Issue 26, seventeenth round: the physics step on a thread of its own (sandbox.engine._bodies.step_start), beside
the run's observers and recorder (sandbox.run.tick.Pipeline._overlapped_tick).

The step on the thread makes the very calls World.step makes, so twin worlds and twin runs (one with the thread,
one without) agree to the bit; what cannot go on the thread (cars in contact, a small formation, a stage that
raises while the step runs, a forked process) is checked to fall back or to end cleanly."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import switching_text

import sandbox.engine.world as world_mod
from sandbox.engine.world import World
from sandbox.io.scenario import parse_scenario
from sandbox.run.assembly import observers_for
from sandbox.run.records import NullRecorder, SimulationFault
from sandbox.run.tick import Pipeline, simulate

needs_thread = pytest.mark.skipif(not world_mod.STEP_THREAD, reason="no physics thread here (module or second core)")
#: A hang guard for the child processes (never a deadline).
HANG_GUARD_S = 300


def _state(w: World) -> bytes:
    st = w.read()
    return np.vstack((st.x, st.y, st.vx, st.vy)).tobytes()


def _twins(n: int = 240, mass=1000.0):
    """Two worlds of ``n`` cars on a lattice, at rest relative to each other: no contacts unless driven into one."""
    x = 2.5 + 3.5 * (np.arange(n) % 12)
    y = 9.0 * (np.arange(n) // 12)
    kw = dict(car_length_m=4.5, car_width_m=1.8, mass_kg=mass, road_width_m=45.0, y_min_m=-60.0, y_max_m=400.0)
    return World(x, y, np.zeros(n), np.full(n, 3.0), **kw), World(x, y, np.zeros(n), np.full(n, 3.0), **kw)


@needs_thread
@pytest.mark.parametrize("per_car", [False, True])
def test_the_thread_steps_the_bits_world_step_does(per_car):
    """Twin worlds, one stepped by World.step, one by step_start and step_finish: the same bodies after every
    step (one to three substeps, per-car masses), and the thread did step them."""
    rng = np.random.default_rng(5)
    n = 240
    serial, thread = _twins(n, np.linspace(900.0, 1300.0, n) if per_car else 1000.0)
    serial.threaded = False
    for tick in range(40):
        ax, ay = rng.normal(0, 0.05, n), rng.normal(0, 0.05, n)
        sub = 1 + tick % 3
        serial.step(ax, ay, 0.1, sub)
        if thread.step_start(ax, ay, 0.1, sub):
            assert thread.in_flight
            thread.step_finish()
        else:
            thread.step(ax, ay, 0.1, sub)
        assert not thread.in_flight
        assert _state(serial) == _state(thread), f"tick {tick}"
    assert thread.threaded_steps >= 38 and serial.threaded_steps == 0  # (the first step: pymunk's checks, serial)
    assert not thread.contact_step and float(np.abs(thread.read().vx).max()) > 0.0


@needs_thread
def test_a_read_or_a_step_waits_for_the_step_in_flight():
    """Anything that reads or steps the world while the thread steps it waits for it first (step_start's contract,
    kept for any caller); a second start in flight is refused by the module."""
    serial, thread = _twins()
    serial.threaded = False
    a = np.full(240, 0.01)
    for w in (serial, thread):
        w.step(a, a, 0.1, 1)
    serial.step(a, a, 0.1, 1)
    assert thread.step_start(a, a, 0.1, 1)
    with pytest.raises(RuntimeError, match="in flight"):
        world_mod._ACCESSORS.module.step_start(world_mod._ACCESSORS.step, thread._space_addr,
                                               world_mod._ACCESSORS.set_force, thread._addrs, a, a, 1.0, 0.1, 1)
    assert thread.step_start(a, a, 0.1, 1) is False  # (the World declines a second one itself)
    assert _state(thread) == _state(serial) and not thread.in_flight  # read() finished it
    serial.step(a, a, 0.1, 1)
    assert thread.step_start(a, a, 0.1, 1)
    thread.step(a, a, 0.1, 1)  # finishes the one in flight, then steps
    serial.step(a, a, 0.1, 1)
    assert _state(thread) == _state(serial)


@needs_thread
def test_what_stays_on_the_calling_thread():
    """Fewer cars than STEP_THREAD_MIN_CARS, a world whose last step met a contact, inputs of another kind, or the
    thread turned off: step_start declines (nothing started) and World.step runs as always."""
    a = np.zeros(240)
    small = World(np.array([1.5, 4.5]), np.zeros(2), np.zeros(2), np.ones(2), car_length_m=3.0, car_width_m=1.5,
                  mass_kg=1000.0, road_width_m=8.0, y_min_m=-20.0, y_max_m=50.0)
    small.step(np.zeros(2), np.zeros(2), 0.1, 1)
    assert not small.steps_beside and small.step_start(np.zeros(2), np.zeros(2), 0.1, 1) is False
    w, _ = _twins()
    w.step(a, a, 0.1, 1)
    assert w.steps_beside
    assert w.step_start(a.astype(np.float32), a, 0.1, 1) is False and not w.in_flight
    assert w.step_start(np.zeros(2 * 240)[::2], a, 0.1, 1) is False
    w.threaded = False
    assert not w.steps_beside and w.step_start(a, a, 0.1, 1) is False
    w.threaded = True
    # Two cars driven into each other: once their boxes touch, the handlers run and the next steps stay here.
    push = np.zeros(240)
    push[0], push[1] = 40.0, -40.0
    for _ in range(60):
        if w.step_start(push, a, 0.1, 1):
            w.step_finish()
        else:
            w.step(push, a, 0.1, 1)
        if w.contact_step:
            break
    assert w.contact_step and w.handler_calls > 0
    assert not w.steps_beside and w.step_start(push, a, 0.1, 1) is False


class _Frames(NullRecorder):
    def __init__(self):
        self.rows = []

    def frame(self, f):
        st = f.state
        self.rows.append((f.tick, np.stack((st.x, st.y, st.vx, st.vy)).copy()))


def _switching(duration_s: float = 3.0):
    return parse_scenario(switching_text("step_thread", duration_s=duration_s, road_width_m=52, levels=20,
                                         per_level=12), "<step thread>")


def _run(monkeypatch, threaded: bool):
    monkeypatch.setattr(world_mod, "STEP_THREAD", threaded)
    scn = _switching()
    rec = _Frames()
    out = simulate(scn, rec, observers=observers_for(scn, rec))
    return rec.rows, out


@needs_thread
def test_a_run_with_the_thread_is_the_run_without(monkeypatch):
    """The default observers (guards, theory, twin) on 240 cars whose X graph switches: every recorded state, the
    final state and every figure of the summary are the same bits with the physics thread as without it, and the
    thread did step it."""
    a, out_a = _run(monkeypatch, False)
    steps = []
    real = World.step_finish

    def counted(self):
        steps.append(self.in_flight)
        real(self)

    monkeypatch.setattr(World, "step_finish", counted)
    b, out_b = _run(monkeypatch, True)
    assert len(a) == len(b) > 5
    for (ta, sa), (tb, sb) in zip(a, b):
        assert ta == tb and sa.tobytes() == sb.tobytes(), f"diverged at tick {ta}"
    assert np.vstack(tuple(out_a.state)).tobytes() == np.vstack(tuple(out_b.state)).tobytes()
    assert sum(steps) >= out_b.ticks - 2  # (every step but the first on the thread)
    sa, sb = out_a.summary(), out_b.summary()
    assert sa.keys() == sb.keys() and {"analysis", "theory", "ideal", "string_stability", "final"} <= sa.keys()
    for key in sa.keys() - {"performance"}:  # (every figure but the timings)
        assert sa[key] == sb[key], key
    assert out_a.status == out_b.status == "completed"


class _Raises:
    """An observer that runs beside the step and raises at one tick."""

    during_step = True

    def __init__(self, at: int, exc: BaseException):
        self.at, self.exc, self.world = at, exc, None

    def on_tick(self, view):
        self.world = view.world
        if view.tick == self.at:
            assert view.world.in_flight  # (the step of this tick is under way beside it)
            raise self.exc

    def summary(self):
        return {}


@needs_thread
@pytest.mark.parametrize("exc, status", [(SimulationFault(7, "raised beside the step"), "fault"),
                                         (KeyboardInterrupt("stop"), "interrupted")])
def test_a_stage_that_raises_beside_the_step_ends_the_run_cleanly(exc, status):
    """The step in flight is waited for (the world quiet), the run ends at that tick with its status, and the
    last state recorded is that tick's snapshot."""
    scn = _switching(duration_s=2.0)
    rec = _Frames()
    ob = _Raises(7, exc)
    out = simulate(scn, rec, observers=[*observers_for(scn, rec), ob])
    assert out.status == status and out.ticks == 7
    assert not ob.world.in_flight
    assert rec.rows[-1][0] == 7
    p = Pipeline(scn, _Frames(), observers=observers_for(scn, None))
    for _ in range(7):
        p.tick()
    assert rec.rows[-1][1].tobytes() == _state(p.world)  # tick 7's state: seven steps, not eight


@needs_thread
def test_a_forked_child_makes_its_own_physics_thread():
    """A sweep's variants are forked from a warm process (sandbox.sweep): a child of a process whose physics thread
    has stepped gets one of its own (no thread survives a fork) and steps the same bits."""
    code = (
        "import os, numpy as np\nfrom sandbox.engine.world import World\n"
        "def world():\n"
        "    n = 240\n"
        "    x, y = 2.5 + 3.5 * (np.arange(n) % 12), 9.0 * (np.arange(n) // 12)\n"
        "    return World(x, y, np.zeros(n), np.full(n, 3.0), car_length_m=4.5, car_width_m=1.8, mass_kg=1000.0,"
        " road_width_m=45.0, y_min_m=-60.0, y_max_m=400.0)\n"
        "def run():\n"
        "    w, a = world(), np.full(240, 0.02)\n"
        "    for _ in range(20):\n"
        "        if w.step_start(a, a, 0.1, 1):\n"
        "            w.step_finish()\n"
        "        else:\n"
        "            w.step(a, a, 0.1, 1)\n"
        "    st = w.read()\n"
        "    return np.vstack((st.x, st.y, st.vx, st.vy)).tobytes(), w.threaded_steps\n"
        "parent = run()\n"
        "r, wr = os.pipe()\n"
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    child = run()\n"
        "    os.write(wr, b'1' if child[0] == parent[0] and child[1] == parent[1] > 10 else b'0')\n"
        "    os._exit(0)\n"
        "os.waitpid(pid, 0)\n"
        "print(os.read(r, 1).decode(), parent[1])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_GUARD_S)
    assert out.returncode == 0, out.stderr
    same, steps = out.stdout.split()
    assert same == "1" and int(steps) > 10


def test_the_environment_turns_the_thread_off():
    """``LANELESS_STEP_THREAD=0`` turns the physics thread off (``LANELESS_KERNELS=0`` turns off the module and
    the thread with it): a World made then steps on the calling thread."""
    code = ("import numpy as np\nfrom sandbox.engine import world\n"
            "w = world.World(np.zeros(240), np.arange(240) * 9.0, np.zeros(240), np.ones(240), car_length_m=4.5,"
            " car_width_m=1.8, mass_kg=1000.0, road_width_m=8.0, y_min_m=-20.0, y_max_m=2200.0)\n"
            "print(world.STEP_THREAD, w.threaded, w.steps_beside)\n")
    for var in ("LANELESS_STEP_THREAD", "LANELESS_KERNELS"):
        env = dict(os.environ, **{var: "0"})
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_GUARD_S,
                             env=env)
        assert out.returncode == 0, out.stderr
        assert out.stdout.split() == ["False", "False", "False"], var


class _Ticks:
    """Every tick seen, beside the step."""

    during_step = True

    def __init__(self):
        self.ticks = []

    def on_tick(self, view):
        self.ticks.append(view.tick)

    def summary(self):
        return {}


@needs_thread
def test_a_law_that_raises_leaves_its_tick_observed_and_recorded_as_without_the_thread(monkeypatch):
    """A user's law that raises at tick 6: with the thread as without it, the run is a law fault at tick 6, every
    observer saw tick 6 and the recording ends on tick 6's state (the laws decide before the observers beside
    the step run, so the overlapped tick observes and records the tick before it lets the fault go)."""
    from sandbox.model.law_interface import LawInput

    def boom(inp: LawInput, params):
        if inp.t_s >= 6 * inp.dt_s - 1e-9:
            raise RuntimeError("boom")
        return np.zeros(inp.ids.shape[0])

    got = {}
    for threaded in (False, True):
        monkeypatch.setattr(world_mod, "STEP_THREAD", threaded)
        scn = _switching(duration_s=2.0)
        rec, seen = _Frames(), _Ticks()
        p = Pipeline(scn, rec, observers=[*observers_for(scn, rec), seen], law_x=boom)
        out = p.tick_to_end()
        got[threaded] = (out.status, out.message, out.ticks, seen.ticks, [(t, s.tobytes()) for t, s in rec.rows],
                         p.world.threaded_steps)
    assert got[False][:5] == got[True][:5]
    status, message, ticks, seen_ticks, rows, _ = got[True]
    assert status == "fault" and "boom" in message and ticks == 6 and seen_ticks[-1] == 6 and rows[-1][0] == 6
    assert got[True][5] >= 4 and got[False][5] == 0  # (the ticks before the fault stepped on the thread)
