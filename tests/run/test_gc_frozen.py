"""The tick loop keeps the objects made before it out of Python's cyclic collector, and hands them back after
(:func:`sandbox.run.tick.setup_frozen`): a full collection no longer walks the whole process inside a run."""

from __future__ import annotations

import gc

from conftest import SCENARIOS

from sandbox.io.scenario import parse_scenario
from sandbox.run.tick import simulate

QUICK = (SCENARIOS / "quick_convoy.yaml").read_text()


class _Counts:
    """Counts, every tick, the objects the collector leaves alone (frozen)."""

    def __init__(self):
        self.frozen: list[int] = []

    def on_tick(self, view) -> None:
        self.frozen.append(gc.get_freeze_count())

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
