"""Python's cyclic garbage collector around a run: off through the ``run`` command's start-up, and the objects made
before the tick loop kept out of it while the loop runs.

Reference counting frees almost everything a run makes; the cyclic collector only finds garbage in reference
cycles, and it pays for that by walking the objects it tracks. Both helpers here keep it from walking objects that
the run still holds: the modules, the scenario, the world and the analyses.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["pause_until_loop", "resume", "setup_frozen", "spare_the_exit"]

#: Whether :func:`pause_until_loop` switched the collector off (and the next loop switches it back on).
_paused = False


def pause_until_loop() -> None:
    """Switch the collector off until a tick loop starts, where :func:`setup_frozen` switches it back on.

    A ``laneless run`` of ``quick_convoy`` (one second) makes objects by the hundred thousand before its first tick
    (the imports, the validation, the world, the analyses). The collector ran about 125 times in that, with one full
    collection, for 85-94 ms of a 0.5-0.7 s run (docs/performance.md, the fifteenth round). Called by the command (not by
    the library), which resumes it at once unless the command runs a loop (``run``, ``check``). Does nothing where
    the collector is already off (then it stays off)."""
    global _paused
    if gc.isenabled():
        gc.disable()
        _paused = True


def resume() -> None:
    """Switch the collector back on if :func:`pause_until_loop` switched it off (a command that runs no loop)."""
    global _paused
    if _paused:
        _paused = False
        gc.enable()


@contextlib.contextmanager
def setup_frozen() -> Iterator[None]:
    """The objects that exist before the tick loop (the world, the analyses, every imported module) kept out of
    Python's cyclic garbage collector while it runs, and handed back to it after (``gc.freeze``/``gc.unfreeze``):
    a full collection walks them all, 60-90 ms at 1,000 cars, once every run or two, landing inside the run's
    ticks. Reference counting still frees them; only cyclic garbage among them waits for the end of the loop.
    A collector paused by :func:`pause_until_loop` is switched back on here, after the freeze. Left alone when the
    caller has frozen objects itself (its unfreeze is its own) or switched the collector off."""
    global _paused
    paused, _paused = _paused, False
    if gc.get_freeze_count() or not (paused or gc.isenabled()):
        if paused:
            gc.enable()
        yield
        return
    gc.freeze()
    if paused:  # (after the freeze: a collection due since the pause walks only what the loop makes)
        gc.enable()
    try:
        yield
    finally:
        gc.unfreeze()


def spare_the_exit() -> None:
    """Freeze every object alive now (``gc.freeze``), so that the full collections of the interpreter's exit skip
    them: called by the command when it is done and its outputs are written and closed, the process about to end.

    Python's exit runs a full collection before it clears the modules and another after, each walking every object
    the process still holds. At the end of ``laneless run quick_convoy --duration 1 --no-record`` that was 125-180 ms
    of a 0.65-0.8 s process, 25-35 ms frozen (docs/performance.md, the fifteenth round). Reference counting still frees
    what the exit releases; only objects in reference cycles are left for the system to reclaim with the rest of the
    process. Nothing of the command's is among them: a recording, a summary and every file it writes are closed
    explicitly before this, and standard output and error are flushed by the exit itself."""
    gc.freeze()
