"""Issue 22, items 1 (O(1) fleet changes), 2 (vehicle classes on open roads) and 4 (per-class exits) in the run."""

from __future__ import annotations

import math

import numpy as np

from sandbox.io.scenario import parse_scenario
from sandbox.run.assembly import observers_for
from sandbox.run.nodes import NodeValues
from sandbox.run.records import NullRecorder
from sandbox.run.tick import Pipeline
from sandbox.run.traffic import Traffic

#: A 3-slot open road with two sources: a seeded two-wheeler/car mix and buses in the middle slot.
MIXED = """\
name: open_fleet_test
seed: 5
time: {dt_s: 0.05, substeps: 1, duration_s: 75, record_every: 10}
road: {width_m: 16, length_m: 400}
leader: {speed_mps: 15.0}
sensing:
  y: {cone_deg: 120, range_m: 30}
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 20}
  x: {b: 1.2, k: 0.36, g_m: 4}
demand:
  - {rate_veh_per_h: 5400, headway: poisson, speed_mps: 15, x_m: [4, 8, 12], mix: {two_wheeler: 0.3, car: 0.7}}
  - {rate_veh_per_h: 240, headway: fixed, speed_mps: 15, x_m: [8], class: bus}
"""

SHIPPED = {"two_wheeler": (1.8, 0.6, 180.0), "car": (4.0, 1.6, 1100.0), "bus": (10.3, 2.5, 12000.0)}


def _ticked(scn, every):
    rec = NullRecorder()
    run = Pipeline(scn, rec, observers=observers_for(scn, rec))
    nodes, traffic = run.nodes, run.traffic
    while run.tick():
        every(run)
    return run, run.outcome("completed", "", 0.0), (nodes, traffic)


def test_classes_enter_with_their_bodies_and_are_conserved_per_class_at_every_tick():
    scn = parse_scenario(MIXED, "<mixed>")
    sizes_checked = [0]

    def check(run):
        op = run.open
        c = op.counts()
        assert c["entered"] == c["left"] + run.n == c["left"] + run.world.counts().active
        for name, pc in c["per_class"].items():  # conservation per class
            assert pc["entered"] == pc["left"] + pc["on_road"], (run.tick_index, name, pc)
        assert np.array_equal(run.ids, op.car_ids(run.world.ids))  # the followed rows are the world's
        if run.tick_index % 100 == 0 and run.n:  # every body's box and mass are its class's (pymunk's own shape)
            for r, body in enumerate(run.world.bodies):
                (shape,) = body.shapes
                bb = shape.bb
                want_l, want_w, want_m = SHIPPED[op.names[op.row_class[r]]]
                assert math.isclose(bb.right - bb.left, want_w) and math.isclose(bb.top - bb.bottom, want_l)
                assert body.mass == want_m
                sizes_checked[0] += 1

    run, out, _ = _ticked(scn, check)
    fl = out.extras["fleet"]
    per = fl["per_class"]
    assert sizes_checked[0] > 100 and {"two_wheeler", "car", "bus"} <= set(per)
    assert sum(p["entered"] for p in per.values()) == fl["entered"] and per["bus"]["entered"] >= 4
    for name in ("two_wheeler", "car", "bus"):
        p, tt = per[name], per[name]["travel_time_s"]
        assert p["entered"] == p["left"] + p["on_road_at_end"] and p["left"] > 0
        # 400 m at about 15 m/s, entered at 15 m/s
        assert 24 < tt["min"] <= tt["p5"] <= tt["p50"] <= tt["p95"] <= tt["max"] < 32, (name, tt)
    # The mix's shares among the first source's cars are binomial: two-wheelers within two sigma of 0.3 N.
    n_mix = per["two_wheeler"]["entered"] + per["car"]["entered"]
    band = 2 * math.sqrt(n_mix * 0.3 * 0.7)
    assert n_mix > 80 and abs(per["two_wheeler"]["entered"] - 0.3 * n_mix) <= band, (per, band)
    assert out.collisions["car_car"] == 0


def test_a_fleet_change_follows_in_place_and_matches_fresh_arrays():
    """No per-change rebuild: the node values and the traffic are the objects built at the start, each followed in
    place once per tick with a change; after every change they hold what fresh ones built for the new fleet hold
    (the cars' x_f, the walls' nodes, zero x speed of every node that is no car, the per-car parameters)."""
    scn = parse_scenario(MIXED.replace("duration_s: 75", "duration_s: 40"), "<mixed>")
    compared = [0]

    def check(run):
        if not run.fleet_changed:
            return
        lay, nodes, tr = run.layout, run.nodes, run.traffic
        fresh = NodeValues(lay, run.open.row_xf, scn.road.width_m, scn.laws.x.g_m)
        n = lay.n_cars
        assert nodes.x.shape == fresh.x.shape and np.array_equal(nodes.xf, fresh.xf)
        assert np.array_equal(nodes.x[n:], fresh.x[n:]) and not nodes.vx[n:].any()
        ft = Traffic(scn, run.ids, lay, run.world, fresh, NullRecorder(), run.y_lo, run.y_hi)
        for a, b in ((tr.x_f, ft.x_f), (tr.g_y, ft.g_y), (tr.g_x, ft.g_x), (tr.left_x, ft.left_x),
                     (tr.right_x, ft.right_x), (tr.external, ft.external)):
            assert np.array_equal(a, b)
        compared[0] += 1

    run, out, (nodes0, traffic0) = _ticked(scn, check)
    changes = run.open.changes
    assert compared[0] == changes > 30
    assert run.nodes is nodes0 and run.traffic is traffic0  # never rebuilt
    assert run.nodes.follows == run.traffic.follows == changes


def test_the_delays_ring_buffer_follows_a_fleet_change():
    """NodeHistory.follow: every stored age moves with its node (kept cars, the leader, boundary cars by level,
    each kept car's virtual leader); an entered car and its virtual leader take their first values at every age."""
    from types import SimpleNamespace

    from sandbox.run.nodes import NodeHistory
    from sandbox.run.open_road import open_layout

    old, new = open_layout(3, 0), open_layout(3, 0)  # car 1 (row 1) leaves, a car enters as row 2
    hist = NodeHistory(old.size, depth=2)
    pushes = []
    for t in range(3):
        v = 100.0 * t + np.arange(old.size, dtype=float)
        pushes.append(v)
        hist.push(SimpleNamespace(x=v, y=v + 0.5, vx=-v, vy=2 * v))
    kept = np.array([0, 2])
    hist.follow(old, new, kept)
    now = 1000.0 + np.arange(new.size, dtype=float)
    hist.push(SimpleNamespace(x=now, y=now + 0.5, vx=-now, vy=2 * now))
    src = {0: 0, 1: 2, new.leader: old.leader, new.boundary_left(1): old.boundary_left(1),
           new.boundary_right(3): old.boundary_right(3), new.virtual_leader(1): old.virtual_leader(2)}
    for d in (1, 2):  # one and two ticks ago: the values pushed then, at the node's old index
        past = hist.ago(d)
        for j, i in src.items():
            assert past[0, j] == pushes[3 - d][i] and past[3, j] == 2 * pushes[3 - d][i]
        for j in (2, new.virtual_leader(2)):  # no past: this tick's values
            assert past[1, j] == now[j] + 0.5
    assert np.array_equal(hist.ago(0)[0], now)


def test_open_roads_take_classes_reaction_delays_noise_and_dropouts_but_refuse_a_sensing_delay(tmp_path, capsys):
    from sandbox.cli import main

    ok = MIXED.replace("duration_s: 75", "duration_s: 8").replace(
        "laws:\n", "laws:\n  reaction_delay_s: 0.1\n").replace(
        "  level_tol_m: 3.0\n", "  level_tol_m: 3.0\n  noise: {position_m: 0.05, speed_mps: 0.02}\n  dropout: 0.05\n")
    p = tmp_path / "ok.yaml"
    p.write_text(ok)
    assert main(["run", str(p), "--no-record", "--summary", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert all(f"    {c}: " in out for c in ("two_wheeler", "car", "bus")), out  # one line per class
    bad = tmp_path / "bad.yaml"
    bad.write_text(ok.replace("  level_tol_m: 3.0\n", "  level_tol_m: 3.0\n  delay_s: 0.05\n"))
    assert main(["validate", str(bad)]) == 2
    cap = capsys.readouterr()
    lines = [ln for ln in (cap.out + cap.err).splitlines() if "bad.yaml:" in ln]
    assert len(lines) == 1 and "road.length_m: an open road does not support sensing.delay_s yet" in lines[0]


def test_the_contact_guards_gap_tracker_follows_entries_and_exits_exactly():
    """GapTracker.follow keeps its pair list across a change (renumbered, extended with the entered cars' pairs):
    the smallest gap it reports equals the exact all-pairs minimum on every tick, and no change re-queries."""
    from sandbox.run.guards import GapTracker, min_box_gap

    rng = np.random.default_rng(4)
    col, row = np.arange(60) % 4, np.arange(60) // 4
    x, y, ids = 2.0 + 3.0 * col + rng.uniform(-0.3, 0.3, 60), -9.0 * row, np.arange(60)
    g = GapTracker(1.8, 4.5)
    g.follow(ids, 1.8, 4.5)
    next_id = 60
    for tick in range(120):
        x, y = x + rng.normal(0, 0.01, x.size), y + 1.0 + rng.normal(0, 0.01, x.size)
        if tick % 3 == 1:  # the front car leaves, one or two enter behind the last row
            keep = y < y.max()
            x, y, ids = x[keep], y[keep], ids[keep]
            for _ in range(1 + tick % 2):
                x, y = np.r_[x, 2.0 + 3.0 * rng.integers(4)], np.r_[y, y.min() - 6.0 - rng.uniform(0, 3)]
                ids, next_id = np.r_[ids, next_id], next_id + 1
            g.follow(ids, 1.8, 4.5)
        got, want = g(x, y), min_box_gap(x, y, 1.8, 4.5)
        assert got[0] == want[0], (tick, got, want)
    assert g.rebuilds <= 3 and g._pairs.extended >= 30


def test_a_loop_counts_each_class_and_the_recording_draws_each_car_its_class_size(tmp_path):
    """Item 5 per class: a loop's per-class counts equal the cars of that class whose centre crossed it
    (counted here from the states, tick by tick), and an open road's recording has each car's class and
    box (issue 22, the long read)."""
    from sandbox.io.readback import read_car_frames
    from sandbox.run.assembly import recorder_for

    text = MIXED.replace("duration_s: 75", "duration_s: 40") + (
        "detectors:\n  - {name: loop_200, kind: loop, y_m: 200, interval_s: 20}\n")
    scn = parse_scenario(text, "<mixed>")
    out_path = tmp_path / "mixed.rrd"
    rec = recorder_for(scn, out_path)
    run = Pipeline(scn, rec, observers=observers_for(scn, rec))
    crossed: dict[str, set] = {}
    prev: dict[int, float] = {}
    while run.perceive():
        op = run.open
        for cid, y, k in zip(run.ids.tolist(), run.state.y.tolist(), op.row_class.tolist()):
            if cid in prev and prev[cid] < 200.0 <= y:
                crossed.setdefault(op.names[k], set()).add(cid)
            prev[cid] = y
        run.decide()
        run.advance()
    outcome = run.outcome("completed", "", 0.0)
    rec.run_summary(outcome.summary())
    rec.close()
    loop = outcome.extras["detectors"]["loop_200"]
    per = loop["per_class"]
    assert {name: p["count"] for name, p in per.items() if p["count"]} == {k: len(v) for k, v in crossed.items()}
    assert sum(p["count"] for p in per.values()) == loop["count"] and len(crossed) == 3
    cars = read_car_frames(out_path)
    assert cars.vehicle_class is not None
    for name, (length, width, _) in SHIPPED.items():
        rows = cars.vehicle_class == name
        assert rows.any() and np.allclose(cars.length_m[rows], length) and np.allclose(cars.width_m[rows], width)
