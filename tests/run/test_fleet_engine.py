"""A fleet that changes, in the engine (issue 22, item 1; docs/fleet-engine.md).

Cars enter (a slot's body placed, sized, added to the space) and leave
(removed from the space) while the world runs; ids are never reused; the
batched read and write follow the bodies by BODY_ID; contacts of cars that
entered are real and named by their ids. A world nobody enters or leaves is
the one of every shipped scenario (tests/test_determinism.py).
"""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from sandbox.engine.arbiters import ArbiterReader
from sandbox.engine.world import World

ROAD_M = 12.0


def make_world(n: int = 3, gap_m: float = 20.0, v_mps: float = 10.0) -> World:
    y = -gap_m * np.arange(n, dtype=float)
    return World(np.full(n, 6.0), y, np.zeros(n), np.full(n, v_mps), car_length_m=4.0, car_width_m=2.0,
                 mass_kg=1000.0, road_width_m=ROAD_M, y_min_m=-2000.0, y_max_m=5000.0)


def coast(world: World, ticks: int, dt_s: float = 0.05) -> list:
    contacts = []
    for _ in range(ticks):
        z = np.zeros(world.n)
        world.step(z, z, dt_s, 2)
        contacts += world.drain_contacts()
    return contacts


def test_an_untouched_world_keeps_ids_rows_and_api():
    w = make_world(4)
    assert w.ids.tolist() == [0, 1, 2, 3] and w.n == 4 and w.capacity == 4
    assert w.mass_kg == 1000.0 and w.car_widths_m is None  # scalars, as before the fleet could change
    s = w.read()
    assert s.y.tolist() == [0.0, -20.0, -40.0, -60.0]
    assert w.counts() == (4, 0, 4)


def test_conservation_and_ids_never_reused_over_random_entries_and_exits():
    rng = np.random.default_rng(7)
    w = make_world(5)
    seen: set[int] = set(w.ids.tolist())
    next_y = 100.0
    max_active = w.n
    for tick in range(400):
        if rng.random() < 0.5:
            next_y += 30.0
            cid = w.enter(float(rng.uniform(2, 10)), next_y, 0.0, 10.0,
                          width_m=float(rng.choice([1.8, 2.0])), length_m=float(rng.choice([4.0, 4.5])),
                          mass_kg=float(rng.choice([900.0, 1500.0])))
            assert cid not in seen and cid > max(seen)
            seen.add(cid)
        if w.n and rng.random() < 0.45:
            w.leave(int(rng.choice(w.ids)))
        if tick % 7 == 0:
            z = np.zeros(w.n)
            w.step(z, z, 0.05, 1)
        c = w.counts()
        assert c.entered == c.left + c.active == len(seen)
        s = w.read()
        assert s.x.shape == (c.active,) == w.ids.shape
        assert np.all(np.diff(w.ids) > 0)  # rows are ascending ids
        cars_in_space = [b for b in w.space.bodies if b.body_type == pymunk.Body.DYNAMIC]  # walls: kinematic
        assert len(cars_in_space) == c.active  # departed cars are out of the space
        max_active = max(max_active, c.active)
    # Slots are reused: the bodies built are bounded by twice the most cars at once, not by the entries.
    assert w.capacity <= 2 * max_active < w.counts().entered


def test_rows_follow_ids_through_exits_and_entries():
    w = make_world(5, v_mps=0.0)
    w.leave(1)
    w.leave(3)
    new = w.enter(3.0, 500.0, 0.0, 2.0, length_m=6.0, mass_kg=3000.0)
    assert w.ids.tolist() == [0, 2, 4, new]
    s = w.read()
    assert s.y.tolist() == [0.0, -40.0, -80.0, 500.0] and s.x[-1] == 3.0 and s.vy[-1] == 2.0
    assert w.rows_of([4, new, 1, 99]).tolist() == [2, 3, -1, -1]
    assert w.mass_kg.tolist() == [1000.0, 1000.0, 1000.0, 3000.0] and w.car_lengths_m[-1] == 6.0
    # A force reaches the car of its row and no other (each its own mass): a = F/m.
    ay = np.array([0.0, 1.0, 0.0, 2.0])
    w.step(np.zeros(4), ay, 1.0, 1)
    s = w.read()
    assert s.vy.tolist() == [0.0, 1.0, 0.0, 4.0]
    with pytest.raises(KeyError):
        w.leave(1)


def test_a_car_inserted_behind_another_at_a_closing_speed_collides_and_is_named():
    w = make_world(2, gap_m=50.0, v_mps=5.0)
    w.leave(0)  # its slot is reused by the car that enters: the id must still be new
    fast = w.enter(6.0, -80.0, 0.0, 25.0)  # behind car 1 (at y = -50), 20 m/s faster, 26 m of gap
    assert fast == 2
    contacts = coast(w, 60)
    cars = [c for c in contacts if c.kind == "car_car"]
    assert len(cars) == 1 and {cars[0].a, cars[0].b} == {1, fast} and cars[0].impulse > 0
    s = w.read()
    assert s.vy[w.rows_of([fast])[0]] < 25.0  # the contact was physical: the fast car was slowed


def test_a_car_that_left_has_no_contacts_and_is_not_seen_by_the_arbiters():
    w = make_world(2, gap_m=50.0, v_mps=0.0)
    w.leave(1)  # car 1 sat at y = -50
    ghost_free = w.enter(6.0, -50.0, 0.0, 0.0)  # exactly where car 1 was: nothing is there any more
    other = w.enter(6.0, -62.0, 0.0, 10.0)  # and a car that runs into the new one
    contacts = coast(w, 40)
    pairs = [{c.a, c.b} for c in contacts if c.kind == "car_car"]
    assert pairs and all(p == {ghost_free, other} for p in pairs)
    w2 = make_world(2, gap_m=3.0, v_mps=0.0)  # two cars overlapping by 1 m
    w2.leave(0)
    w2.enter(6.0, 100.0, 0.0, 0.0)
    coast(w2, 1)
    assert ArbiterReader(w2).deepest().depth_m == 0.0  # the overlap left with car 0


def test_contacts_name_rows_through_the_arbiters_after_a_change():
    w = make_world(3, gap_m=30.0, v_mps=0.0)
    w.leave(0)
    a = w.enter(6.0, 200.0, 0.0, 0.0)
    b = w.enter(6.0, 203.0, 0.0, 0.0)  # overlapping a by 1 m
    coast(w, 1)
    p = ArbiterReader(w).deepest()
    assert p.depth_m > 0 and {p.row_a, p.row_b} == set(w.rows_of([a, b]).tolist())


def test_growth_doubles_the_slots_and_entered_cars_still_collide():
    w = make_world(1, v_mps=0.0)
    caps = []
    for k in range(40):
        w.enter(6.0, 10.0 * (k + 1), 0.0, 0.0)
        caps.append(w.capacity)
    assert sorted(set(caps)) == [2, 4, 8, 16, 32, 64]  # doubling: six constructions for forty entries
    cid = w.enter(6.0, 405.5, 0.0, -15.0)  # into the car at y = 400 from 5.5 m ahead
    contacts = coast(w, 20)
    assert any(c.kind == "car_car" and cid in (c.a, c.b) for c in contacts)


def test_a_world_built_empty_takes_cars():
    w = World(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), car_length_m=4.0, car_width_m=2.0,
              mass_kg=1000.0, road_width_m=ROAD_M, y_min_m=0.0, y_max_m=1000.0)
    assert w.n == 0 and w.read().x.shape == (0,)
    c0 = w.enter(6.0, 0.0, 0.0, 10.0)
    assert c0 == 0 and w.read().vy.tolist() == [10.0]
    w.leave(c0)
    assert w.read().x.shape == (0,) and w.counts() == (1, 1, 0)
    w.step(np.zeros(0), np.zeros(0), 0.1, 1)
    with pytest.raises(ValueError):
        w.enter(6.0, 0.0, 0.0, 0.0, mass_kg=0.0)


@pytest.mark.parametrize("changes", [3, 150])  # a few moved bodies (looked up), or many (the sorted match)
def test_the_batch_rows_follow_many_changes_in_one_tick(changes):
    rng = np.random.default_rng(changes)
    w = make_world(400, gap_m=10.0, v_mps=0.0)
    w.read()
    want = {int(i): (6.0, -10.0 * i) for i in w.ids}
    for cid in rng.choice(400, changes, replace=False):
        w.leave(int(cid))
        del want[int(cid)]
    for k in range(changes):
        x, y = float(rng.uniform(1, 11)), 100.0 + 10.0 * k
        want[w.enter(x, y, 0.0, 0.0)] = (x, y)
    # A step before any read (forces mapped from the space's current bodies), then a read.
    ids = w.ids
    ay = (ids % 7).astype(float)
    w.step(np.zeros(w.n), ay, 1.0, 1)
    s = w.read()
    assert np.array_equal(w.ids, np.array(sorted(want)))
    assert np.array_equal(s.x, [want[i][0] for i in ids]) and np.array_equal(s.y, [want[i][1] for i in ids])
    assert np.array_equal(s.vy, ay)  # each car got its own row's force


def test_the_cars_bodies_are_checked_at_construction_not_on_the_first_step():
    """pymunk checks each body added since its last step on that step (four property reads a body); the world
    checks its cars' masses itself when it is built and takes them off pymunk's list (sandbox/engine/world.py,
    _checked_here), so a car that enters later is still checked by pymunk."""
    w = make_world(5)
    assert not set(w._slot_body) & w.space._bodies_to_check  # (pymunk 7's list)
    coast(w, 1)
    w.enter(6.0, 200.0, 0.0, 10.0)
    assert len(w.space._bodies_to_check) == 1  # the entering car's body, for pymunk's own check
    coast(w, 1)
    assert not w.space._bodies_to_check
    with pytest.raises(ValueError, match="car masses must be finite and > 0"):
        World(np.full(2, 6.0), np.array([0.0, -20.0]), np.zeros(2), np.zeros(2), car_length_m=4.0,
              car_width_m=2.0, mass_kg=np.array([1000.0, np.inf]), road_width_m=ROAD_M, y_min_m=-2000.0,
              y_max_m=5000.0)
