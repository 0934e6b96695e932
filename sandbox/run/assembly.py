"""The one assembly of a run: its recorder and its observers, built the same way for every entry point.

``laneless run``, ``laneless check``, a sweep variant and the benchmarks all
call :func:`recorder_for` and :func:`observers_for`, so a swept recording
draws the same walls, cones and name as a run's, and every entry point
measures the same figures (contacts once, by the contact guard; the theory
monitor and the ideal twin unless ``theory=False``, and the ``law.*`` figures
of :class:`~sandbox.run.law_monitor.LawMonitor` whichever law runs).
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from pathlib import Path

from sandbox.run.guards import ContactGuard, InterruptGuard
from sandbox.run.law_monitor import LawMonitor, uses_consensus
from sandbox.run.monitor import monitors
from sandbox.run.open_observers import DetectorObserver, OpenRoadNotice, OpenTheoryMonitor
from sandbox.run.records import NullRecorder, Observer, Recorder
from sandbox.run.ring_observer import RingObserver
from sandbox.run.sink import as_sink
from sandbox.run.ttc_monitor import NearMissMonitor
from sandbox.spec.scenario import Scenario

__all__ = ["observers_for", "recorder_for"]


def recorder_for(scn: Scenario, out: str | Path | None, *, recording_id: str | None = None,
                 command: Sequence[str] | None = None, cone_car_id: int | None = None,
                 properties: dict | None = None, live_url: str | None = None) -> Recorder:
    """The recorder of a run of ``scn`` writing to ``out`` (``None``: a recorder that keeps nothing),
    and streaming to the viewer at ``live_url`` as well when one is given (``laneless run --spawn/--connect``).

    A fresh recording id is drawn unless one is given: runs with other seeds
    or overrides never merge in the viewer.
    """
    if out is None:
        return NullRecorder()
    from sandbox.io.recording import RerunRecorder

    return RerunRecorder.for_scenario(out, scn, recording_id=recording_id or str(uuid.uuid4()),
                                      command=list(command or ()),
                                      cone_car_id=cone_car_id, properties=properties, live_url=live_url)


def observers_for(scn: Scenario, recorder: Recorder | None = None, *, theory: bool = True,
                  stop: InterruptGuard | None = None, near_misses: bool = True) -> list[Observer]:
    """The observers of a run: the stop request (if any), the contact guard, the near-miss monitor
    (unless ``near_misses=False``: the benchmarks' comparison) and the live theory.

    The order is fixed: the interrupt guard first (a stop ends the tick before
    anything is measured), the contact guard next (it may stop a run that
    tunnels), the near-miss monitor (TTC, DRAC) after it, the theory monitor and the ideal twin last
    (with a law other than the paper's, the law monitor instead); a consensus run's ``law.*`` figures
    after them, so every law reports the same spacing and speed errors against its own equilibrium.
    """
    out: list[Observer] = [stop] if stop is not None else []
    out.append(ContactGuard.for_scenario(scn, recorder))
    if near_misses:
        out.append(NearMissMonitor.for_scenario(scn, recorder))
    if scn.detectors:
        out.append(DetectorObserver(scn, recorder))
    if scn.road.is_ring:  # a ring: no leader, no levels; its own figures (docs/rings.md)
        out.append(RingObserver(scn, recorder, theory=theory))
    elif scn.road.length_m is not None:  # an open road: Theorem 3.1 per component; the other monitors are off
        live = theory and uses_consensus(scn.laws)
        if live:
            out.append(OpenTheoryMonitor(scn.laws, scn.time, as_sink(recorder)))
        out.append(OpenRoadNotice(theory=live))
    elif theory:
        out.extend(monitors(scn, recorder))
        if uses_consensus(scn.laws):
            out.append(LawMonitor.for_consensus(scn.laws, scn.car, scn.leader.speed_mps, scn.time,
                                                delays=scn.delays))
    return out
