"""``road: {shape: ring}`` (issue 23, docs/rings.md): a ring's length, and what a ring does not support yet.

A ring is a periodic straight road: ``y_m`` is the arc length in ``[0, length_m)``. On a ring there is no
leader, so the consensus law (eq. (2)) has no speed reference: its spring term ``-k L^y y - k g_y``
sums to ``k (W L / N - g_y)`` over the fleet, which vanishes only when ``g_y / W`` equals the ring's
length over its car count. Such a ring is refused unless that holds (relative tolerance
:data:`RING_GAP_TOL`): the law then runs exactly as the paper writes it, and the fleet keeps the mean of
its initial speeds (the Laplacian's zero mode).
"""

from __future__ import annotations

from sandbox.io.checker import Checker, fmt_number
from sandbox.spec.scenario import Scenario

__all__ = ["RING_GAP_TOL", "check_ring", "ring_road"]

#: Relative tolerance on ``g_y / W == length_m / N`` for the consensus law on a ring.
RING_GAP_TOL = 1e-6


def ring_road(road: dict, chk: Checker) -> dict:
    """The ``RoadSpec`` fields of ``road:``: on a ring its ``length_m`` becomes ``ring_length_m`` (and
    ``length_m``, the open road's exit, None)."""
    if road.get("shape") != "ring":
        return road
    if road.get("length_m") is None:
        chk.fail("road.length_m", "a ring needs its length: give road.length_m (the arc length of the loop) [m]")
        return road
    return {**road, "ring_length_m": road["length_m"], "length_m": None}


def _car_count(scn: Scenario) -> int:
    if scn.formation is not None:
        return scn.formation.levels * scn.formation.per_level
    return len(scn.cars)


def check_ring(scn: Scenario, chk: Checker) -> None:
    """What a ring refuses: keys it does not support yet, sensing that would reach round the loop, cars off
    the ring's arc, and (consensus law) a spacing constant that does not fit the ring."""
    if not scn.road.is_ring:
        return
    length = scn.road.ring_length_m
    parts = [("demand", bool(scn.demand)), ("detectors", bool(scn.detectors)), ("events", bool(scn.events)),
             ("obstacles", bool(scn.obstacles)), ("graphs", scn.graphs is not None),
             ("impulses", scn.impulses is not None), ("road.left/right", bool(scn.road.left or scn.road.right)),
             ("vehicle classes", bool(scn.vehicle_classes)), ("leader.y_m", scn.leader.y_m is not None)]
    bad = [k for k, on in parts if on]
    if bad:
        chk.fail("road.shape", f"a ring does not support {', '.join(bad)} yet (issue 23); remove them or "
                 "use shape: straight")
    reach = max(scn.sensing.y.range_m, scn.sensing.x.range_m)
    if not reach < length / 2:
        chk.fail("sensing.y.range_m", f"on a ring every sensing range must be < road.length_m / 2 = "
                 f"{fmt_number(length / 2)} m, so no car sees round the loop (got {fmt_number(reach)})")
    for i, c in enumerate(sorted(scn.cars, key=lambda c: c.id)):
        if not 0 <= c.y_m < length:
            chk.fail(f"cars[{i}].y_m", f"on a ring y_m is the arc length: must be in [0, road.length_m="
                     f"{fmt_number(length)}) (got {fmt_number(c.y_m)})")
            break
    n = _car_count(scn)
    if scn.laws.y.model == "consensus" and n:
        want, got = length / n, scn.laws.y.g_m / scn.laws.W
        if abs(got - want) > RING_GAP_TOL * want:
            chk.fail("laws.y.g_m", f"on a ring the consensus law has no leader: laws.y.g_m / laws.W must equal "
                     f"road.length_m / cars = {fmt_number(length)} / {n} = {want:.10g} m, or the fleet "
                     f"accelerates for ever (got {got:.10g}; set laws.y.g_m = {want * scn.laws.W:.10g})")
    if scn.formation is not None and scn.formation.levels < 2:
        chk.fail("formation.levels", "a ring needs at least two levels (rows of cars round the loop)")
