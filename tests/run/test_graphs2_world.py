"""Issue 26, fifth round: the World's batched read without body ids (the bodies known from the last row map)
gives every car's position and velocity as the bodies hold them, through entries, exits and static shapes
appearing and leaving (space.static_body then joins or leaves the batch output)."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

import sandbox.engine.world as world_mod
from sandbox.engine.world import World


def _by_body(w: World) -> np.ndarray:
    """``(4, n)`` x, y, vx, vy of the active cars in row order, read body by body (the general way)."""
    return np.array([[b.position.x, b.position.y, b.velocity.x, b.velocity.y] for b in w.bodies]).T.reshape(4, -1)


@pytest.mark.parametrize("road_m, fallback", [(250.0, False), (4000.0, False), (250.0, True)])
def test_read_without_ids_equals_the_bodies(road_m, fallback):
    """Walls on a kinematic body, or static (a long road, few cars); pymunk's own function (fallback)."""
    rng = np.random.default_rng(23)
    n = 12
    x, y = 3.0 * np.arange(n) % 12.0 + 1.5, 8.0 * (np.arange(n) // 4)
    w = World(x, y, rng.normal(0, 0.2, n), np.full(n, 2.0), car_length_m=3.0, car_width_m=1.5, mass_kg=1000.0,
              road_width_m=14.0, y_min_m=-50.0, y_max_m=road_m - 50.0)
    if fallback:
        w._lean_read = world_mod._BatchCall(w.space, w._buf, w._fields_pv, False)
        w._lean_read._call = None
    static = []
    for tick in range(40):
        st = w.read()
        got = np.vstack((st.x, st.y, st.vx, st.vy))
        assert got.tobytes() == _by_body(w).tobytes()
        if tick == 5:  # an obstacle on the static body: it joins the batch output
            shape = pymunk.Circle(w.space.static_body, 1.0, offset=(7.0, 150.0))
            w.space.add(shape)
            static.append(shape)
        if tick == 12:
            w.enter(12.0, 40.0, 0.0, 2.0)
        if tick == 18:
            w.leave(int(w.ids[3]))
        if tick == 25:
            w.space.remove(static.pop())
        k = w.n
        w.step(rng.normal(0, 0.3, k), rng.normal(0, 0.3, k), 0.05, 1)
    assert w.lean_reads > 25  # the lean read served most ticks (and the full one after each change)


def test_force_write_with_its_struct_made_once_equals_pymunks_function():
    """World.step's force write (the C call of pymunk.batch.set_space_bodies with a struct made once) against
    pymunk's own function: the same bodies after every step, through substeps and a fleet change."""
    rng = np.random.default_rng(29)
    n = 10
    args = (3.0 * np.arange(n) % 12.0 + 1.5, 8.0 * (np.arange(n) // 4), np.zeros(n), np.full(n, 2.0))
    kw = dict(car_length_m=3.0, car_width_m=1.5, mass_kg=900.0, road_width_m=14.0, y_min_m=-50.0, y_max_m=300.0)
    fast, plain = World(*args, **kw), World(*args, **kw)
    # (plain writes through pymunk's own function, whatever buffer its row map makes)
    plain._writer = lambda: lambda: world_mod.pb.set_space_bodies(plain.space, world_mod.pb.BodyFields.FORCE,
                                                                   plain._force_buf)
    for tick in range(30):
        if tick == 10:
            for w in (fast, plain):
                w.enter(12.0, 60.0, 0.0, 2.0)
        k = fast.n
        ax, ay = rng.normal(0, 0.5, k), rng.normal(0, 0.5, k)
        fast.step(ax, ay, 0.05, 1 + tick % 2)
        plain.step(ax, ay, 0.05, 1 + tick % 2)
        assert fast._force_writer._call is not None and fast._lean_read is None  # (no read: none made)
        assert _by_body(fast).tobytes() == _by_body(plain).tobytes()
    assert float(np.abs(_by_body(fast)[2]).max()) > 0.0  # the forces moved the cars
