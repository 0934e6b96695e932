"""Issue 26, fifth round: the World's batched read without body ids (the bodies known from the last row map)
gives every car's position and velocity as the bodies hold them, through entries, exits and static shapes
appearing and leaving (space.static_body then joins or leaves the batch output). Sixteenth round: the read and
the force write through Chipmunk's accessors (sandbox.engine._bodies) give the same bits as the batch API."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

import sandbox.engine.world as world_mod
from sandbox.engine.world import World


def _by_body(w: World) -> np.ndarray:
    """``(4, n)`` x, y, vx, vy of the active cars in row order, read body by body (the general way)."""
    return np.array([[b.position.x, b.position.y, b.velocity.x, b.velocity.y] for b in w.bodies]).T.reshape(4, -1)


needs_accessors = pytest.mark.skipif(world_mod._ACCESSORS is None, reason="sandbox.engine._bodies is not built here")


@pytest.mark.parametrize("road_m, fallback, direct", [(250.0, False, False), (4000.0, False, False),
                                                      (250.0, True, False),
                                                      pytest.param(250.0, False, True, marks=needs_accessors),
                                                      pytest.param(4000.0, False, True, marks=needs_accessors)])
def test_read_without_ids_equals_the_bodies(road_m, fallback, direct):
    """Walls on a kinematic body, or static (a long road, few cars); pymunk's own function (fallback); the
    accessors' loop (direct)."""
    rng = np.random.default_rng(23)
    n = 12
    x, y = 3.0 * np.arange(n) % 12.0 + 1.5, 8.0 * (np.arange(n) // 4)
    w = World(x, y, rng.normal(0, 0.2, n), np.full(n, 2.0), car_length_m=3.0, car_width_m=1.5, mass_kg=1000.0,
              road_width_m=14.0, y_min_m=-50.0, y_max_m=road_m - 50.0)
    w.direct = direct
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
    if direct:
        assert w.direct_reads == 40 and w.lean_reads == 0  # (every read through the accessors)
    else:
        assert w.lean_reads > 25  # the lean read served most ticks (and the full one after each change)


def test_force_write_with_its_struct_made_once_equals_pymunks_function():
    """World.step's force write (the C call of pymunk.batch.set_space_bodies with a struct made once) against
    pymunk's own function: the same bodies after every step, through substeps and a fleet change."""
    rng = np.random.default_rng(29)
    n = 10
    args = (3.0 * np.arange(n) % 12.0 + 1.5, 8.0 * (np.arange(n) // 4), np.zeros(n), np.full(n, 2.0))
    kw = dict(car_length_m=3.0, car_width_m=1.5, mass_kg=900.0, road_width_m=14.0, y_min_m=-50.0, y_max_m=300.0)
    fast, plain = World(*args, **kw), World(*args, **kw)
    fast.direct = plain.direct = False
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


@needs_accessors
@pytest.mark.parametrize("per_car", [False, True])
def test_accessors_write_and_read_what_the_batch_api_does(per_car):
    """World.step and World.read through Chipmunk's accessors against the batch API on twin worlds: the same
    bodies after every step (substeps, an entry, an exit, a mass given as an int, per-car masses), and inputs the
    C loop declines (a strided acceleration) take the batch write with the same result."""
    rng = np.random.default_rng(31)
    n = 10
    args = (3.0 * np.arange(n) % 12.0 + 1.5, 8.0 * (np.arange(n) // 4), rng.normal(0, 0.1, n), np.full(n, 2.0))
    mass = np.linspace(800.0, 1400.0, n) if per_car else 900
    kw = dict(car_length_m=3.0, car_width_m=1.5, mass_kg=mass, road_width_m=14.0, y_min_m=-50.0, y_max_m=300.0)
    direct, batch = World(*args, **kw), World(*args, **kw)
    assert direct.direct
    batch.direct = False
    for tick in range(30):
        if tick == 8:
            for w in (direct, batch):
                w.enter(12.0, 60.0, 0.0, 2.0, mass_kg=1100.0)
        if tick == 17:
            for w in (direct, batch):
                w.leave(int(w.ids[2]))
        a, b = direct.read(), batch.read()
        assert np.vstack(tuple(a)).tobytes() == np.vstack(tuple(b)).tobytes() == _by_body(direct).tobytes()
        k = direct.n
        ax, ay = rng.normal(0, 0.5, 2 * k)[::2], rng.normal(0, 0.5, k)  # (ax strided on odd ticks below)
        if tick % 2 == 0:
            ax = np.ascontiguousarray(ax)
        for w in (direct, batch):
            w.step(ax, ay, 0.05, 1 + tick % 3)
        assert _by_body(direct).tobytes() == _by_body(batch).tobytes()
    assert direct.direct_reads == 30 and batch.direct_reads == 0
    assert direct._force_writer is not None  # (the strided ticks took the batch write)
    assert float(np.abs(_by_body(direct)[2]).max()) > 0.0  # the forces moved the cars


@needs_accessors
def test_accessors_decline_what_they_cannot_take():
    """The C loops write nothing and say False for buffers of the wrong kinds or lengths."""
    acc = world_mod._ACCESSORS
    w = World(np.array([1.5, 4.5]), np.zeros(2), np.zeros(2), np.full(2, 1.0), car_length_m=3.0, car_width_m=1.5,
              mass_kg=1000.0, road_width_m=8.0, y_min_m=-20.0, y_max_m=50.0)
    before = _by_body(w).tobytes()
    out = np.full((4, 2), 7.0)
    bodies = w._addrs
    assert acc.module.get_states(acc.get_position, acc.get_velocity, bodies, out) is True
    assert out.tobytes() == before
    for bad in (np.empty((4, 3)), np.empty((4, 2), dtype=np.float32), np.empty((2, 4)).T):
        assert acc.module.get_states(acc.get_position, acc.get_velocity, bodies, bad) is False
    ok = np.ones(2)
    assert acc.module.set_forces(acc.set_force, bodies, ok, ok, 1000.0) is True
    assert [tuple(b.force) for b in w.bodies] == [(1000.0, 1000.0)] * 2
    for args in ((bodies, ok[:1], ok, 1.0), (bodies, ok, ok.astype(np.float32), 1.0), (bodies, ok, ok, np.ones(3)),
                 (bodies.astype(np.int32), ok, ok, 1.0), (bodies, ok, ok, "1")):
        assert acc.module.set_forces(acc.set_force, *args) is False
    assert acc.module.set_forces(0, bodies, ok, ok, 1.0) is False
    with pytest.raises(TypeError):
        acc.module.set_forces(acc.set_force, bodies, ok, ok)


def test_the_environment_turns_the_accessors_off():
    """``LANELESS_KERNELS=0`` (docs/performance.md#compiled-kernels) turns off sandbox.engine._bodies with the
    kernels: a World made then reads and writes through pymunk's batch API."""
    import os
    import subprocess
    import sys

    code = ("import numpy as np\nfrom sandbox.engine import world\n"
            "w = world.World(np.array([1.5]), np.zeros(1), np.zeros(1), np.ones(1), car_length_m=3.0, car_width_m=1.5,"
            " mass_kg=1000.0, road_width_m=8.0, y_min_m=-20.0, y_max_m=50.0)\n"
            "w.step(np.ones(1), np.ones(1), 0.05, 1); w.read()\n"
            "print(world._ACCESSORS is None, w.direct, w.direct_reads, w._force_writer is not None)\n")
    env = dict(os.environ, LANELESS_KERNELS="0")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False", "0", "True"]
