"""Issue 23 item 4-5: on- and off-ramps (walls, sensing past them, merging, exits by share) and turned bodies."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymunk
import pytest

from sandbox.cli import main
from sandbox.engine.ramps import build_ramps
from sandbox.engine.world import World
from sandbox.io.scenario import load_scenario
from sandbox.model.graphs import NodeLayout
from sandbox.model.ramps import SEPARATOR_RADIUS_M, geometry, headings
from sandbox.model.sensing import SensingParams, sense
from sandbox.run.assembly import observers_for
from sandbox.run.records import NullRecorder
from sandbox.run.tick import Pipeline
from sandbox.spec.scenario import RampSpec

ROOT = Path(__file__).resolve().parents[2]
ON_RAMP = ROOT / "scenarios" / "on_ramp.yaml"
OFF_RAMP = ROOT / "scenarios" / "off_ramp.yaml"
ON = RampSpec(name="in", kind="on", side="right", width_m=4.0, taper_m=100.0, from_y_m=100.0, merge_y_m=300.0)


def _world_with_ramp(x: float, y: float) -> tuple[World, object]:
    world = World(np.array([x]), np.array([y]), np.zeros(1), np.array([15.0]), car_length_m=4.5, car_width_m=1.8,
                  mass_kg=1500.0, road_width_m=12.0, y_min_m=-200.0, y_max_m=900.0)
    g = geometry(ON, 12.0, 2.0)
    build_ramps(world, (g,), 12.0)
    return world, g


def _push_left(world: World, seconds: float) -> None:
    for _ in range(int(seconds / 0.05)):
        world.step(np.array([-3.0]), np.zeros(1), 0.05, 1)


def test_a_ramp_car_cannot_cross_the_separating_wall_before_the_merge_and_can_after():
    world, g = _world_with_ramp(g_centre := 14.2, 150.0)
    assert math.isclose(g.centre_x_m, g_centre)
    # the wall is there: a query along the car's way into the road hits a static segment (the separator)
    hit = world.space.segment_query_first((14.2, 170.0), (6.0, 170.0), 0.0, pymunk.ShapeFilter())
    assert hit is not None and isinstance(hit.shape, pymunk.Segment) and 12.0 <= hit.point.x <= 12.0 + 2 * SEPARATOR_RADIUS_M
    _push_left(world, 4.0)  # 3 m/s^2 towards the road for 4 s: 24 m of lateral travel if nothing stopped it
    st = world.read()
    assert st.y[0] < g.wall_end_y_m and st.x[0] > 12.0 + 0.9  # still wholly in the ramp lane
    assert any(c.kind == "car_wall" for c in world.drain_contacts())
    # past the wall's end (in the taper) the same push takes it into the road
    world2, _ = _world_with_ramp(14.2, 310.0)
    _push_left(world2, 2.0)
    assert world2.read().x[0] < 12.0 - 0.9


def test_sensing_does_not_see_through_the_separating_wall_but_does_past_its_end():
    g = geometry(ON, 12.0, 2.0)
    occ = np.array([(p.x1, p.y1, p.x2, p.y2) for p in g.separators])
    p = SensingParams(y_cone_deg=120.0, y_range_m=30.0, x_cone_deg=180.0, x_range_m=6.0, level_tol_m=3.0, W=1.0,
                      boundary="both")
    lay = NodeLayout(2, 0, 2)
    for y_ramp, seen in ((200.0, False), (305.0, True)):
        # a ramp car and a road car 15 m ahead of it at x = 10
        x, y = np.array([14.2, 10.0]), np.array([y_ramp, y_ramp + 15.0])
        edges = sense(x, y, np.zeros(2), np.full(2, 12.0), lay, p, occluders=occ).y
        ramp_follows_road = bool(np.any((edges.src == 1) & (edges.tgt == 0)))
        assert ramp_follows_road == seen
        assert bool(np.any(sense(x, y, np.zeros(2), np.full(2, 12.0), lay, p).y.src == 1))  # without walls: seen


def _run(path: Path, every=None, overrides=()):
    scn = load_scenario(path, overrides)
    rec = NullRecorder()
    run = Pipeline(scn, rec, observers=observers_for(scn, rec))
    while run.tick():
        if every is not None:
            every(run)
    return run, run.outcome("completed", "", 0.0)


def test_on_ramp_cars_merge_conservation_holds_and_bodies_turn_to_their_heading():
    seen_in_road: set[int] = set()
    ramp_cars: set[int] = set()
    turned = []

    def every(run):
        op, st = run.open, run.world.read()
        r = op.ramps
        assert op.entered == len(op.travel_s) + sum(r.left.values()) + run.world.n  # entered = left + on road
        ids = op.car_ids(run.world.ids)
        ramp_cars.update(int(c) for c, (k, _) in r.role.items() if k == "merge")
        seen_in_road.update(int(c) for c, x, y in zip(ids, st.x, st.y) if c in ramp_cars and x < 12.0 - 0.9
                            and y > 300.0)
        if run.tick_index % 200 == 0:
            for body, vx, vy in zip(run.world.bodies, st.vx, st.vy):
                shape = next(iter(body.shapes))
                a, b = (body.local_to_world(v) for v in shape.get_vertices()[:2])
                turned.append((body.angle, float(headings(np.array([vx]), np.array([vy]))[0])))

    _, out = _run(ON_RAMP, every)
    ramp = out.extras["ramps"]["ramp_in"]
    assert ramp["entered"] >= 8 and ramp["merged"] >= 6 and len(seen_in_road) >= 6
    assert out.collisions == {"car_car": 0, "car_wall": 0, "car_obstacle": 0}
    assert turned and all(math.isclose(a, h, abs_tol=1e-9) for a, h in turned)
    assert any(abs(h) > 1e-3 for _, h in turned)  # some car was turned (merging)


def test_a_turned_box_lies_along_its_heading():
    world, _ = _world_with_ramp(14.2, 310.0)
    world.step(np.array([-3.0]), np.zeros(1), 0.2, 1)
    from sandbox.engine.ramps import turn_bodies

    st = world.read()
    (ang,) = turn_bodies(world, st.vx, st.vy)
    body = world.bodies[0]
    verts = [body.local_to_world(v) for v in next(iter(body.shapes)).get_vertices()]
    # the box's long sides (4.5 m) point along the velocity
    long = max(((b - a) for a, b in zip(verts, verts[1:] + verts[:1])), key=lambda d: d.length)
    cross = long.x * st.vy[0] - long.y * st.vx[0]
    assert abs(ang) > 0.01 and abs(cross) < 1e-6 * long.length * math.hypot(st.vx[0], st.vy[0])


def test_off_ramp_share_within_a_binomial_band_and_exits_through_the_opening():
    last: dict[int, tuple[float, float]] = {}

    def every(run):
        op, st = run.open, run.world.read()
        assert op.entered == len(op.travel_s) + sum(op.ramps.left.values()) + run.world.n
        for c, x, y in zip(op.car_ids(run.world.ids), st.x, st.y):
            last[int(c)] = (float(x), float(y))

    run, out = _run(OFF_RAMP, every, ("time.duration_s=120",))
    r = out.extras["ramps"]["ramp_out"]
    n, k, p = r["offered"], r["assigned"], 0.3
    band = 3 * math.sqrt(n * p * (1 - p))
    assert n >= 40 and abs(k - n * p) <= band, (n, k, band)
    on_road = set(int(c) for c in run.open.car_ids(run.world.ids))
    by_ramp = [c for c, (x, y) in last.items() if c not in on_road and y < 700.0 - 5]
    assert len(by_ramp) == r["left"] >= 5
    for c in by_ramp:  # their last positions: in the opening, at the road's right edge
        x, y = last[c]
        assert 400.0 <= y <= 520.0 and x > 12.0 - 1.0, (c, x, y)
    assert out.collisions["car_car"] == 0
    assert out.extras["fleet"]["left_by_exit"]["ramp_out"] == r["left"]


def test_bad_ramps_are_one_located_line_each(tmp_path, capsys):
    text = OFF_RAMP.read_text()
    on = ON_RAMP.read_text()
    cases = [
        (OFF_RAMP.read_text(), "diverge_y_m: 400", "diverge_y_m: 650", "road.ramps[0].diverge_y_m: the ramp is off the road"),
        (on, "merge_y_m: 300", "merge_y_m: 50", "road.ramps[0].merge_y_m: the merge must come after"),
        (text, "exit_share: 0.3", "exit_share: 1.5", "demand[0].exit_share"),
        (on, "entry: ramp_in", "entry: nowhere", "demand[1].entry: names no on-ramp"),
    ]
    for base, old, new, msg in cases:
        assert old in base
        p = tmp_path / "bad.yaml"
        p.write_text(base.replace(old, new))
        code = main(["validate", str(p)])
        cap = capsys.readouterr()
        lines = [ln for ln in (cap.out + cap.err).splitlines() if "bad.yaml:" in ln]
        assert code == 2 and len(lines) == 1 and msg in lines[0] and "Traceback" not in cap.err, (new, cap)


def test_above_the_merges_capacity_the_ramp_queue_grows_and_the_road_keeps_its_flow():
    # 3,000 veh/h on the ramp: the merge gives way to the road (ramp cars yield), so the ramp's queue grows past
    # its two-sigma margin while the road's own source inserts every car and its upstream loop keeps its flow
    _, low = _run(ON_RAMP)
    _, high = _run(ON_RAMP, overrides=("demand.1.rate_veh_per_h=3000",))
    main, ramp = high.extras["demand"]
    assert main["waiting"] == 0 and ramp["waiting"] > ramp["waiting_at_half_time"] + high.extras["backlog"]["margin"]
    assert high.extras["backlog"]["grows"] and not low.extras["backlog"]["grows"]
    up = [r.extras["detectors"]["upstream"]["flow_veh_per_h"] for r in (low, high)]
    assert up[0] == up[1]  # the road's traffic upstream of the ramp is untouched
    assert high.extras["detectors"]["downstream"]["flow_veh_per_h"] < 3000 < 1200 + 3000  # levels off (~2,800)
    assert sum(high.collisions.values()) == 0


def test_a_ramp_named_by_a_number_is_reported_not_a_traceback():
    """Found by scripts/fuzz.py --seed 3 (cases 681, 2519): a ramp whose name is a number made the message
    listing the ramps join a float."""
    from sandbox.spec.scenario import ScenarioError

    for name in ("7", "{a: 1}", "[1, 2]"):  # (fuzz --seed 6, case 810: a mapping as a name was unhashable)
        with pytest.raises(ScenarioError) as err:
            load_scenario(Path("scenarios/on_ramp.yaml"), [f"road.ramps.0.name={name}"])
        assert any("road.ramps[0].name" in p for p in err.value.problems), err.value.problems
