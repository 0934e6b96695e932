"""Python's cyclic collector around a run (:mod:`sandbox.run.collector`): the tick loop keeps the objects made before
it out of the collector and hands them back after (a full collection no longer walks the whole process inside a
run); the command keeps the collector off through its start-up, which the loop ends, and freezes what is left for
its exit."""

from __future__ import annotations

import gc
import json
import subprocess
import sys

from conftest import SCENARIOS

from sandbox.cli import main
from sandbox.io.scenario import parse_scenario
from sandbox.run import collector
from sandbox.run.tick import simulate

QUICK = (SCENARIOS / "quick_convoy.yaml").read_text()


class _Counts:
    """Counts, every tick, the objects the collector leaves alone (frozen)."""

    def __init__(self):
        self.frozen: list[int] = []
        self.enabled: list[bool] = []

    def on_tick(self, view) -> None:
        self.frozen.append(gc.get_freeze_count())
        self.enabled.append(gc.isenabled())

    def summary(self) -> dict:
        return {}


def _run(observer) -> None:
    simulate(parse_scenario(QUICK, overrides=["time.duration_s=1"]), observers=[observer])


def test_the_loop_freezes_what_exists_and_unfreezes_it_after():
    assert gc.get_freeze_count() == 0
    c = _Counts()
    _run(c)
    assert c.frozen and min(c.frozen) > 1000  # the world, the analyses, the modules: frozen while it ticks
    assert gc.get_freeze_count() == 0  # all handed back: cyclic garbage among them is collected later


def test_a_caller_that_froze_objects_itself_keeps_them_frozen():
    gc.freeze()
    try:
        before = gc.get_freeze_count()
        c = _Counts()
        _run(c)
        # not frozen again (the set-up's objects would add thousands), not unfrozen (refcounting may free a few)
        assert max(c.frozen) <= before and 0 < gc.get_freeze_count() <= before
    finally:
        gc.unfreeze()


def test_a_collector_switched_off_stays_off_and_nothing_is_frozen():
    gc.disable()
    try:
        c = _Counts()
        _run(c)
        assert set(c.frozen) == {0} and not gc.isenabled()
    finally:
        gc.enable()


def test_a_fault_or_an_interrupt_still_unfreezes():
    class Boom(_Counts):
        def on_tick(self, view):
            super().on_tick(view)
            raise KeyboardInterrupt

    b = Boom()
    _run(b)
    assert b.frozen[0] > 0 and gc.get_freeze_count() == 0


def test_a_collector_paused_for_the_start_up_is_back_on_in_the_loop_and_the_set_up_frozen():
    collector.pause_until_loop()
    try:
        assert not gc.isenabled()
        c = _Counts()
        _run(c)
        assert all(c.enabled) and min(c.frozen) > 1000
        assert gc.isenabled() and gc.get_freeze_count() == 0
        collector.resume()  # (nothing left to resume: a second loop would not switch it on either)
        assert gc.isenabled()
    finally:
        collector.resume()
        gc.enable()


def test_a_pause_leaves_a_collector_switched_off_by_its_caller_off():
    gc.disable()
    try:
        collector.pause_until_loop()
        c = _Counts()
        _run(c)
        collector.resume()
        assert not any(c.enabled) and set(c.frozen) == {0} and not gc.isenabled()
    finally:
        gc.enable()


def test_a_command_called_from_a_program_leaves_the_collector_alone(capsys):
    assert main(["list"]) == 0
    assert gc.isenabled() and gc.get_freeze_count() == 0


# The command itself (argv from the command line), in a fresh interpreter: how many collections ran between its
# start and its tick loop, whether the collector is on after it, and whether it froze what was left for the exit.
_COMMAND = """
import gc, json, sys
from sandbox.cli import main
from sandbox.run import tick

started = []
gc.callbacks.append(lambda phase, info: started.append(info["generation"]) if phase == "start" else None)
at_loop = []
loop = tick.Pipeline.tick_to_end
def tick_to_end(self):
    at_loop.append(len(started))
    return loop(self)
tick.Pipeline.tick_to_end = tick_to_end
sys.argv = ["laneless", *sys.argv[1:]]
gc.collect()  # (the next collection is hundreds of allocations away: none is due before main's first line)
before = len(started)
code = main()
print(json.dumps({"code": code, "before_loop": [n - before for n in at_loop], "after": len(started) - before,
                  "enabled": gc.isenabled(), "frozen": gc.get_freeze_count()}))
"""


def _command(*args: str) -> dict:
    p = subprocess.run([sys.executable, "-c", _COMMAND, *args], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_the_run_command_collects_nothing_before_its_loop_and_freezes_what_is_left_for_the_exit():
    r = _command("run", "quick_convoy", "--duration", "1", "--no-record")
    assert r["code"] == 0 and r["before_loop"] == [0]  # (without the pause: dozens, a full collection among them)
    assert r["enabled"] and r["frozen"] > 1000


def test_a_command_without_a_loop_gets_the_collector_back_at_once():
    r = _command("validate", str(SCENARIOS / "quick_convoy.yaml"))
    assert r["code"] == 0 and r["before_loop"] == [] and r["after"] > 0  # (it collected while it validated)
    assert r["enabled"] and r["frozen"] > 1000
