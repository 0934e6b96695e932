"""The live-theory observers every run gets: :class:`TheoryMonitor` and :class:`IdealTwinObserver`.

Each component receives only its part of the scenario; :func:`monitors`
builds both from a scenario for :mod:`sandbox.run.assembly`.
"""

from __future__ import annotations

from sandbox.model.vehicles import fleet_for
from sandbox.run.ideal_twin import IdealTwinObserver
from sandbox.run.law_monitor import LawMonitor, uses_consensus
from sandbox.run.noise_monitor import noise_observers
from sandbox.run.sink import NullSink, Sink, as_sink
from sandbox.run.string_monitor import StringStabilityObserver
from sandbox.run.theory import TheoryMonitor
from sandbox.run.view_memo import ExternalAny
from sandbox.spec.scenario import Scenario

__all__ = ["IdealTwinObserver", "LawMonitor", "NullSink", "Sink", "TheoryMonitor", "as_sink", "monitors"]


def monitors(scn: Scenario, recorder=None) -> list:
    """The theory observers of a run of ``scn``: the monitor and the ideal twin, writing to ``recorder``;
    with a law other than the paper's on either axis, the :class:`LawMonitor` instead (the theorems do not apply)."""
    sink = as_sink(recorder)
    if not uses_consensus(scn.laws):
        fleet = fleet_for(scn)
        return [LawMonitor(scn.laws, scn.car, scn.leader.speed_mps, sink, time=scn.time,
                           lengths_m=None if fleet is None else fleet.length_m)]
    delays = scn.delays
    ext = ExternalAny()  # (one per run: asked once a tick for the three)
    return [TheoryMonitor(scn.laws, scn.time, sink, delays=delays, fleet=fleet_for(scn), external_any=ext),
            *noise_observers(scn.sensing, scn.laws, scn.time, sink, delays=delays),
            StringStabilityObserver(scn.laws, scn.time, sink, delays=delays, external_any=ext),
            IdealTwinObserver(scn.laws, scn.time, scn.car, sink, delays=delays, external_any=ext)]
