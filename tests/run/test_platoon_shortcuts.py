"""The platoon's shortcuts of issue 26 (second part) give the very answers of the general code.

The single-file nearest in-neighbour ahead is remembered for the same edge arrays; the near-miss monitor
decides that its empty pair list stands from the velocity extremes instead of every car's deviation.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.idm import _nearest_ahead
from sandbox.run.ttc_monitor import largest_deviation_bound


def test_the_remembered_single_file_answer_is_the_fresh_one():
    rng = np.random.default_rng(26)
    n = 30
    tgt = rng.permutation(n)
    src = np.where(tgt == 0, n, tgt - 1)  # a platoon: each car follows the one ahead, car 0 the leader
    remembered = 0
    for trial in range(60):
        node_y = np.concatenate((np.arange(n)[::-1] * 17.9 + rng.normal(0, 1e-9, n), [n * 17.9 + 5]))
        if trial % 5 == 4:  # a car behind its in-neighbour's node: not every in-neighbour ahead
            node_y[tgt[3]] = node_y[src[3]] + 1.0
        if trial % 7 == 6:  # other arrays with the same edges
            src, tgt = src.copy(), tgt.copy()
        got, every = _nearest_ahead(src, tgt, node_y, n, memo=True)
        want, want_every = _nearest_ahead(src, tgt, node_y, n)
        assert np.array_equal(got, want) and every == want_every
        remembered += bool(every) and not got.flags.writeable
    assert remembered > 30


def test_the_extremes_bound_the_largest_velocity_deviation():
    """The near-miss monitor's fast test never passes where the deviations' own test failed: the extremes' bound
    is never below the largest deviation as numpy computes it (the pass it replaces)."""
    rng = np.random.default_rng(3)
    for trial in range(3000):
        n = int(rng.integers(2, 400))
        base = rng.choice([0.0, 10.0, 1e-300, 33.3, 1e8])
        spread = rng.choice([0.0, 1e-15, 1e-9, 1e-3, 1.0])
        vx = base * rng.choice([0.0, 1.0]) + spread * rng.normal(size=n)
        vy = base + spread * rng.normal(size=n) * (rng.random(n) < rng.random())
        if trial % 4 == 0:  # identical values: the rounded mean may fall just outside them
            vy = np.full(n, rng.uniform(0, 40))
        mx, my = vx.sum() / n, vy.sum() / n
        ex, ey = vx - mx, vy - my
        largest = math.sqrt(float((ex * ex + ey * ey).max()))
        assert largest_deviation_bound(vx, vy, mx, my) >= largest, trial


def test_boundary_node_values_of_a_reused_sensing_are_the_gathered_ones():
    """NodeValues.fill reads a reused sensing's left-most cars as a slice and its right-most as the same ones
    when they are (one car a level): every node value is the gather's, tick after tick."""
    from sandbox.model.graphs import NodeLayout, empty_graph
    from sandbox.model.sensing import Sensed
    from sandbox.model.state import WorldState
    from sandbox.run.nodes import NodeValues

    rng = np.random.default_rng(5)
    n = 12
    lay = NodeLayout(n, 0)
    g = empty_graph()
    cases = [(np.arange(n), np.arange(n)), (np.arange(n), np.arange(n)[::-1].copy()),
             (np.array([0, 2, 4]), np.array([1, 3, 5])), (np.array([3, 4, 5]), np.array([3, 4, 5]))]
    for leftmost, rightmost in cases:
        sensed = Sensed(g, g, np.ones(n, dtype=np.int64), leftmost.shape[0], leftmost, rightmost)
        nodes, fresh = NodeValues(lay, np.zeros(n), 4.0, 2.0), NodeValues(lay, np.zeros(n), 4.0, 2.0)
        for tick in range(4):  # the first sighting, the second (worked out), later ones (remembered)
            st = WorldState(*(rng.normal(size=n) for _ in range(4)))
            nodes.fill(st, sensed, 5.0, 10.0)
            fresh._extremes_of = None  # never remembered: the gathers
            fresh.fill(st, sensed, 5.0, 10.0)
            for a in ("x", "y", "vx", "vy"):
                assert np.array_equal(getattr(nodes, a), getattr(fresh, a)), (leftmost, rightmost, tick, a)
        assert nodes._extremes_of[2] is not None


def test_the_no_reverse_extremes_test_never_passes_where_the_full_one_fails():
    """ReverseLog.apply's first test (the extremes) implies its second (every car): min(vy + ay dt) > 0."""
    rng = np.random.default_rng(11)
    passed = 0
    for trial in range(4000):
        n = int(rng.integers(1, 300))
        vy = rng.choice([0.0, 1e-12, 5.0, 10.0]) + rng.choice([0.0, 1e-9, 0.5]) * rng.normal(size=n)
        ay = rng.choice([0.0, 1e-13, 1.0, 50.0]) * rng.normal(size=n)
        dt = float(rng.choice([0.1, 1 / 60, 1e-3]))
        if float(vy.min() + ay.min() * dt) > 0.0:
            passed += 1
            assert float((vy + ay * dt).min()) > 0.0, trial
    assert passed > 500


def test_single_file_gaps_without_the_lateral_pass_are_the_box_gaps():
    """GapTracker(..., same_x=True) (every car on one line: the contact guard knows it from its extremes) gives
    the very gaps, pairs and later state as the general tracker, overlapping bodies and far-apart cars included."""
    from sandbox.run.guards import GapTracker, RingGapTracker

    rng = np.random.default_rng(8)
    for trial in range(150):
        n = int(rng.integers(2, 40))
        spacing = float(rng.choice([3.0, 4.5, 6.0, 17.9, 40.0]))
        y = np.arange(n)[::-1] * spacing + rng.normal(0, float(rng.choice([0.0, 1e-9, 0.5])), n)
        x = np.full(n, float(rng.uniform(0.5, 3.5)))
        ring = trial % 5 == 0
        fast = RingGapTracker(1.8, 4.5, n * spacing + 3.0) if ring else GapTracker(1.8, 4.5)
        slow = RingGapTracker(1.8, 4.5, n * spacing + 3.0) if ring else GapTracker(1.8, 4.5)
        for tick in range(6):
            y = y + 1.0 + rng.normal(0, float(rng.choice([0.0, 1e-12, 0.3])), n) * (tick % 2)
            if ring:
                y = np.mod(y, n * spacing + 3.0)
            assert fast(x, y, same_x=True) == slow(x, y), (trial, tick)
            assert fast._extra == slow._extra and fast.rebuilds == slow.rebuilds


def _check_finite_general(tick, ids, st, max_speed):
    """The snapshot's fault test as it was: the sums, then every car's speed."""
    from sandbox.run.records import SimulationFault

    speed2 = st.vx * st.vx + st.vy * st.vy
    if math.isfinite(float(st.x.sum() + st.y.sum())) and float(speed2.max(initial=0.0)) <= max_speed * max_speed:
        return
    bad = ~(np.isfinite(st.x) & np.isfinite(st.y) & np.isfinite(st.vx) & np.isfinite(st.vy))
    if bad.any():
        raise SimulationFault(tick, f"non-finite state of cars {ids[bad][:10].tolist()}")
    fast = np.hypot(st.vx, st.vy) > max_speed
    if fast.any():
        raise SimulationFault(tick, f"cars {ids[fast][:10].tolist()} exceed {max_speed:g} m/s")


def test_the_snapshot_test_from_the_extremes_faults_exactly_when_the_general_one_does():
    """sandbox.run.tick._check_finite from the remembered extremes: the same faults (and messages) as the
    sums-and-speeds test, on states with NaN, inf, fast cars and speeds at the bound; the extremes it
    remembers are the arrays' own."""
    from sandbox.model.extremes import extremes
    from sandbox.model.state import WorldState
    from sandbox.run.records import SimulationFault
    from sandbox.run.tick import _check_finite

    rng = np.random.default_rng(12)
    faults = 0
    for trial in range(2000):
        n = int(rng.integers(0, 30))
        st = WorldState(*(rng.normal(0, float(rng.choice([1.0, 30.0, 1e3])), n) for _ in range(4)))
        if n and trial % 5 == 0:
            getattr(st, ("x", "y", "vx", "vy")[trial % 4])[int(rng.integers(0, n))] = rng.choice(
                [np.nan, np.inf, -np.inf])
        if n and trial % 7 == 0:  # a speed exactly at the bound
            st.vx[0], st.vy[0] = 30.0, 40.0
        ids = np.arange(n) + 1
        outcomes = []
        for check in (_check_finite, _check_finite_general):
            try:
                check(trial, ids, st, 50.0)
                outcomes.append(None)
            except SimulationFault as exc:
                outcomes.append(str(exc))
        assert outcomes[0] == outcomes[1], (trial, outcomes)
        faults += outcomes[0] is not None
        for a in st:
            if a.size:  # the very values, signed zeros included
                got, want = np.array(extremes(a)), np.array([a.min(), a.max()])
                assert np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got), np.signbit(want))
    # signed zeros: the remembered extremes and the recorder's |vx| largest, abs(max(-min, max)), bit for bit
    from sandbox.model.extremes import remember
    for trial in range(500):
        a = rng.choice([0.0, -0.0, 1.0, -1.0], int(rng.integers(1, 50)))
        (lo, hi), = remember(a)
        for got, want in ((lo, a.min()), (hi, a.max()), (abs(max(-lo, hi)), np.abs(a).max())):
            assert got == want and np.signbit(got) == np.signbit(want), (trial, a)
    assert faults > 100
