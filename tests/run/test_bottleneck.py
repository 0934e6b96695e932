"""Issue 22: a narrowing on an open road is a lane drop (scenarios/bottleneck.yaml), and what an open road still
refuses at load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sandbox.cli import main
from sandbox.io.scenario import load_scenario
from sandbox.model.lane_drop import merge_clear, slot_ends
from sandbox.model.road import road_geometry
from sandbox.run.records import NullRecorder
from sandbox.run.tick import simulate

ROOT = Path(__file__).resolve().parents[2]
BOTTLENECK = ROOT / "scenarios" / "bottleneck.yaml"


def test_slot_ends_where_the_taper_leaves_no_room():
    """Right wall 16 -> 10 m over y = 500..560: slot 3 (x = 12 m, 1.8 m wide, 0.5 m margin) needs the wall at
    x >= 13.4 m, which the taper reaches at y = 500 + 60 * 2.6 / 6 = 526 m; slots 1 and 2 fit to the exit."""
    road = road_geometry(16.0, (), ((500, 16), (560, 10)))
    t = slot_ends(road, 4.0, 1.8, 900.0, 3, margin_m=0.5, step_m=0.5)
    assert t.ends[3, 0] == pytest.approx(526.5, abs=0.5) and np.isinf(t.ends[1, 0]) and np.isinf(t.ends[2, 0])
    assert t.end_ahead(np.array([3, 3, 2]), np.array([0.0, 520.0, 0.0])).tolist()[:2] == [t.ends[3, 0]] * 2
    assert bool(t.fits(np.array([3]), np.array([100.0]))[0]) and not bool(t.fits(np.array([3]), np.array([530.0]))[0])
    # a car beside the target slot within the gap blocks the merge; one beyond it does not
    x, y, w = np.array([12.0, 8.0]), np.array([500.0, 505.0]), np.full(2, 1.8)
    assert not merge_clear(x, y, w, 0, 8.0, 10.0) and merge_clear(x, y, w, 0, 8.0, 4.0)


@pytest.mark.slow
def test_the_bottleneck_queues_upstream_and_lets_less_through():
    """7,000 veh/h against the lane drop: past the first minute the downstream loop carries well below the demand,
    the section upstream of the drop is denser and slower than the free-flowing one downstream, cars merge, and
    the entry's queue grows."""
    from sandbox.run.assembly import observers_for

    scn, rec = load_scenario(BOTTLENECK, ["time.duration_s=150"]), NullRecorder()
    out = simulate(scn, rec, observers=observers_for(scn, rec))
    assert out.status == "completed"
    det = out.extras["detectors"]

    def later(name, key):
        ivs = [iv for iv in det[name]["intervals"] if iv["start_s"] >= 60.0]
        return np.array([iv[key] for iv in ivs], dtype=float)

    down_q = later("down_loop", "flow_veh_per_h")
    assert down_q.size >= 2 and down_q.mean() < 0.5 * 7000
    k_up, k_down = later("upstream", "density_veh_per_km"), later("downstream", "density_veh_per_km")
    u_up, u_down = later("upstream", "mean_speed_mps"), later("downstream", "mean_speed_mps")
    assert k_up.mean() > 2 * k_down.mean() and u_up.mean() < 0.5 * u_down.mean() and u_down.mean() > 13.0
    assert out.extras["lane_drop"]["merges"] > 5 and out.extras["backlog"]["grows"] is True
    assert out.collisions["car_wall"] <= 5


OPEN = """\
name: open_refusals
time: {dt_s: 0.05, duration_s: 10}
road: {width_m: 16, length_m: 600}
leader: {speed_mps: 15.0}
laws: {y: {b: 1.2, k: 0.36, g_m: 20}, x: {b: 1.2, k: 0.36, g_m: 4}}
demand:
  - {rate_veh_per_h: 2700, speed_mps: 15, x_m: [4, 8, 12]}
"""


@pytest.mark.parametrize("old, new, names", [
    ("laws: {y:", "laws: {reaction_delay_s: 0.5, y:", "laws.reaction_delay_s"),
    ("demand:", "sensing: {noise: {position_m: 0.1}}\ndemand:", "sensing.noise"),
    ("demand:", "sensing: {dropout: 0.1}\ndemand:", "sensing.dropout"),
])
def test_what_an_open_road_still_refuses_is_one_line(tmp_path, capsys, old, new, names):
    assert old in OPEN
    p = tmp_path / "bad.yaml"
    p.write_text(OPEN.replace(old, new, 1))
    code = main(["validate", str(p)])
    cap = capsys.readouterr()
    lines = [ln for ln in (cap.out + cap.err).splitlines() if "bad.yaml" in ln]
    assert code == 2 and len(lines) == 1, cap
    assert f"road.length_m: an open road does not support {names} yet" in lines[0] and "Traceback" not in cap.err


EVENTS = """events:
  - {at_s: 5, action: set_leader_speed, speed_mps: 12}
  - {at_s: 8, action: set_g_y, g_m: 25}
  - {at_s: 10, action: set_x_f, cars: [9000], x_f: [2]}
  - {at_s: 12, action: add_obstacle, name: cone, x_m: 12, y_m: 450, radius_m: 1}
  - {at_s: 30, action: remove_obstacle, name: cone}
"""


def test_events_and_obstacles_follow_a_changing_fleet(tmp_path):
    """Before, an open road refused events and obstacles, and the run rebuilt its traffic at every entry or exit
    (an event would have fired again, an obstacle's body been added again). Now each event fires once, with the
    fleet changing under it; a car that entered after the set_g_y keeps the new g_y; an event naming a car that is
    not on the road is skipped with a warning in the log; the obstacle has one body while it is on the road."""
    from sandbox.run.assembly import observers_for
    from sandbox.run.tick import Pipeline

    p = tmp_path / "ev.yaml"
    p.write_text(OPEN.replace("duration_s: 10", "duration_s: 40") + EVENTS)
    scn = load_scenario(p)

    class Log(NullRecorder):
        def __init__(self):
            self.lines = []

        def event(self, tick, t_s, text, level="INFO"):
            self.lines.append((level, text))

    rec = Log()
    run = Pipeline(scn, rec, observers=observers_for(scn, rec))
    shapes = []
    while run.tick():
        if run.tick_index in (int(20 / 0.05), int(35 / 0.05)):
            shapes.append(len(run.world.space.shapes) - run.world.counts().active)
    out = run.outcome("completed", "", 0.0)
    assert out.extras["fleet"]["entered"] > 10 and run.open.changes > 10
    fired = out.extras["events"]
    assert [e["action"] for e in fired] == ["set_leader_speed", "set_g_y", "set_x_f", "add_obstacle",
                                           "remove_obstacle"]
    assert "not on the road" in fired[2]["skipped"]
    assert any(lv == "WARN" and "car(s) [9000] not on the road" in t for lv, t in rec.lines)
    assert np.all(run.traffic.g_y == 25.0) and run.v0 == 12.0
    assert shapes[0] == shapes[1] + 1  # one obstacle body while it is on the road, none after
    assert out.extras["obstacles"][0]["on_road_at_end"] is False


def test_a_narrowing_on_an_open_road_is_accepted(tmp_path, capsys):
    p = tmp_path / "ok.yaml"
    p.write_text(OPEN.replace("road: {width_m: 16, length_m: 600}", "road: {width_m: 16, length_m: 600, "
                              "right: [[300, 16], [360, 10]]}"))
    assert main(["validate", str(p)]) == 0


@pytest.mark.slow
def test_above_capacity_the_flow_levels_off_at_the_roads_capacity():
    """open_road at 12,000 veh/h (fixed headways), above the paper's law's capacity m W v_free / g_y = 3 * 1 * 15 m/s
    / 20 m = 8,100 veh/h: the queue at the entry grows by more than two Poisson sigmas of the second half's
    arrivals, and once the road has filled every 30 s interval of the loop reads the capacity within 10 %
    (measured 7,560-7,920 veh/h), steady from interval to interval (within 5 cars)."""
    from sandbox.run.assembly import observers_for

    scn = load_scenario(ROOT / "scenarios" / "open_road.yaml",
                        ["demand.0.rate_veh_per_h=12000", "demand.0.headway=fixed", "time.duration_s=150",
                         "detectors.0.interval_s=30"])
    rec = NullRecorder()
    out = simulate(scn, rec, observers=observers_for(scn, rec))
    capacity = 3 * 1.0 * 15.0 * 3600 / 20.0
    ivs = [iv for iv in out.extras["detectors"]["loop_400"]["intervals"] if iv["start_s"] >= 30.0]
    flows = np.array([iv["flow_veh_per_h"] for iv in ivs])
    counts = np.array([iv["count"] for iv in ivs])
    assert flows.size >= 3 and np.all(np.abs(flows - capacity) <= 0.1 * capacity), flows
    assert counts.max() - counts.min() <= 5
    bl = out.extras["backlog"]
    assert bl["waiting_at_end"] > bl["waiting_at_half_time"] + 2 * np.sqrt(12000 * 75 / 3600) and bl["grows"]
    assert out.collisions["car_car"] == 0


def test_sweep_plot_draws_the_congested_branch_from_bottleneck_summaries(tmp_path, capsys):
    """``--congested SUMMARY`` adds a bottleneck run's upstream-section intervals (from 60 s on) as the law's
    congested branch, printed point by point; a file that is not such a summary is one located line, exit 2."""
    import json

    head = ("variant,laws.y.model,demand.0.rate_veh_per_h,status,message,detectors.mid.flow_veh_per_h,"
            "detectors.mid.density_veh_per_km,detectors.mid.mean_speed_mps,backlog.grows,check,recording,wall_s")
    rows = [(0, "consensus", 1000, 990, 18.3, 15.0, "false"), (1, "consensus", 9000, 7900, 146.0, 15.0, "true"),
            (2, "idm", 1000, 995, 11.0, 25.1, "false"), (3, "idm", 9000, 5100, 57.0, 25.0, "true")]
    (tmp_path / "results.csv").write_text(head + "\n" + "\n".join(
        f"{v},{law},{d},completed,,{q},{k},{u},{g},,,1.0" for v, law, d, q, k, u, g in rows) + "\n")
    ivs = [{"start_s": 30.0 * i, "end_s": 30.0 * (i + 1), "flow_veh_per_h": 1000.0 + i,
            "density_veh_per_km": 200.0 + i, "mean_speed_mps": 1.5} for i in range(5)]
    summ = tmp_path / "bn.json"
    summ.write_text(json.dumps({"lane_drop": {"law": "idm"}, "detectors": {
        "up": {"kind": "loop", "intervals": []}, "upstream": {"kind": "section", "intervals": ivs}}}))
    assert main(["sweep-plot", str(tmp_path), "--congested", str(summ)]) == 0
    out = capsys.readouterr().out
    assert "idm: congested branch, 3 interval(s): (202 veh/km, 1,002 veh/h, 1.5 m/s)" in out
    bad = tmp_path / "other.json"
    bad.write_text("{}")
    assert main(["sweep-plot", str(tmp_path), "--congested", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"--congested {bad}: expected a bottleneck run's summary.json" in err and "Traceback" not in err
