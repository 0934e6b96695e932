"""Issue 22 in the run: cars never reverse; open roads (keys, validation, a changing fleet, detectors)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sandbox.cli import main
from sandbox.io.scenario import load_scenario
from sandbox.run.records import NullRecorder
from sandbox.run.tick import simulate

ROOT = Path(__file__).resolve().parents[2]
HARD_BRAKE = ROOT / "scenarios" / "hard_brake.yaml"


class _Speeds(NullRecorder):
    def __init__(self):
        self.min_vy = np.inf

    def frame(self, f):
        self.min_vy = min(self.min_vy, float(f.state.vy.min(initial=np.inf)))


def test_hard_brake_cars_brake_to_a_stop_and_never_reverse():
    """Before the clip, hard_brake's cars reversed at up to 7.6 m/s after the stop; now every speed is >= 0."""
    rec = _Speeds()
    out = simulate(load_scenario(HARD_BRAKE), rec)
    nr = out.extras["no_reverse"]
    assert rec.min_vy >= 0.0
    assert nr["cars_stopped"] == 9 and nr["car_ticks"] > 0 and nr["first"]["tick"] > 100  # after the braking
    assert len(out.contacts) == 3  # the buses still run into the cars ahead (the scenario's point)


def test_a_run_without_a_stop_clips_nothing():
    out = simulate(load_scenario(ROOT / "scenarios" / "quick_convoy.yaml", ["time.duration_s=5"]), NullRecorder())
    assert out.extras["no_reverse"]["cars_stopped"] == 0 and out.extras["no_reverse"]["first"] is None


def test_laneless_run_prints_the_clip(capsys, tmp_path):
    assert main(["run", str(HARD_BRAKE), "--no-record", "--no-theory", "--summary", str(tmp_path / "s.json")]) == 0
    assert "never reverse: 9 car(s) braked to a stop instead of reversing" in capsys.readouterr().out


# -- keys and validation ---------------------------------------------------------------------------

#: An open road that starts empty (the shipped scenarios/open_road.yaml is this road with a description).
OPEN_ROAD_TEXT = """\
name: open_road_test
seed: 3
time: {dt_s: 0.05, substeps: 1, duration_s: 300, record_every: 10}
road: {width_m: 16, length_m: 600}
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
  - {rate_veh_per_h: 2700, headway: poisson, speed_mps: 15, x_m: [4, 8, 12]}
detectors:
  - {name: loop_400, kind: loop, y_m: 400, interval_s: 60}
  - {name: mid, kind: section, from_y_m: 200, to_y_m: 500, interval_s: 60}
"""


def _open_road(tmp_path, old: str = "", new: str = "") -> Path:
    assert old in OPEN_ROAD_TEXT
    p = tmp_path / "open.yaml"
    p.write_text(OPEN_ROAD_TEXT.replace(old, new) if old else OPEN_ROAD_TEXT)
    return p


def _validate(tmp_path, capsys, old: str, new: str) -> tuple[int, str]:
    text = OPEN_ROAD_TEXT
    assert old in text
    p = tmp_path / "bad.yaml"
    p.write_text(text.replace(old, new))
    code = main(["validate", str(p)])
    cap = capsys.readouterr()
    return code, cap.out + cap.err


def test_open_road_keys_reach_the_spec(tmp_path):
    scn = load_scenario(_open_road(tmp_path))
    assert scn.road.length_m == 600 and scn.formation is None and scn.cars == ()
    (src,) = scn.demand
    assert (src.rate_veh_per_h, src.headway, src.speed_mps, src.x_m) == (2700, "poisson", 15, (4.0, 8.0, 12.0))
    assert [(d.name, d.kind) for d in scn.detectors] == [("loop_400", "loop"), ("mid", "section")]


def test_bad_open_road_input_is_one_located_line_each(tmp_path, capsys):
    cases = [
        ("rate_veh_per_h: 2700", "rate_veh_per_h: -5", "demand[0].rate_veh_per_h: must be >= 0"),
        ("rate_veh_per_h: 2700", "rate_veh_per_h: .nan", "demand[0].rate_veh_per_h: must be a finite rate"),
        ("y_m: 400", "y_m: 700", "detectors[0].y_m: is off the road"),
        ("to_y_m: 500", "to_y_m: 200", "detectors[1].to_y_m: a section needs to_y_m > from_y_m"),
        ("x_m: [4, 8, 12]", "x_m: [4, 5, 12]", "demand[0].x_m: slots 4 and 5 m are closer than the cars' width"),
        (", length_m: 600", "", "demand: an open road needs its exit: give road.length_m"),
    ]
    for old, new, msg in cases:
        code, out = _validate(tmp_path, capsys, old, new)
        lines = [ln for ln in out.splitlines() if "bad.yaml:" in ln]
        assert code == 2 and len(lines) == 1 and msg in lines[0] and "Traceback" not in out, (new, out)


# -- the run with a changing fleet -----------------------------------------------------------------

def _ticked(scn, every=None):
    """Run ``scn`` tick by tick; ``every(run)`` after each tick."""
    from sandbox.run.assembly import observers_for
    from sandbox.run.tick import Pipeline as Run

    rec = NullRecorder()
    run = Run(scn, rec, observers=observers_for(scn, rec))
    while run.tick():
        if every is not None:
            every(run)
    return run, run.outcome("completed", "", 0.0)


def test_conservation_at_every_tick_and_ids_never_reused(tmp_path):
    """entered = left + on the road (per class: one class here) at every tick; a car that left never returns."""
    scn = load_scenario(_open_road(tmp_path), ["time.duration_s=120"])
    seen, gone = set(), set()
    prev = [np.zeros(0, dtype=np.int64)]

    def check(run):
        c = run.open.counts()
        assert c["entered"] == c["left"] + run.n == c["left"] + run.world.counts().active
        ids = run.ids
        assert np.all(np.diff(ids) > 0)  # ascending, unique
        left_now = set(prev[0].tolist()) - set(ids.tolist())
        gone.update(left_now)
        assert not (gone & set(ids.tolist()))
        seen.update(ids.tolist())
        prev[0] = ids

    run, out = _ticked(scn, check)
    fl = out.extras["fleet"]
    assert fl["entered"] == fl["left"] + fl["on_road_at_end"] == len(seen) and fl["left"] == len(gone) > 20
    assert fl["per_class"]["car"]["entered"] == fl["entered"]
    # 600 m at 15 m/s: the travel time is 40 s within the entry's and the heads' settling
    assert abs(fl["per_class"]["car"]["travel_time_s"]["mean"] - 40.0) < 1.5
    assert out.collisions == {"car_car": 0, "car_wall": 0, "car_obstacle": 0}


def test_below_capacity_a_downstream_loop_carries_the_demand(tmp_path):
    """2,700 veh/h, a third of the paper's law's 8,100 veh/h on this road: past the warm-up the loop at 400 m
    counts the Poisson arrivals, within two sigma of the count the rate implies (sqrt of its mean)."""
    scn = load_scenario(_open_road(tmp_path))
    run, out = _ticked(scn)
    d = out.extras["demand"][0]
    assert d["waiting"] <= 2 and d["inserted"] >= d["demanded"] - 2 and out.extras["backlog"]["grows"] is False
    loop = out.extras["detectors"]["loop_400"]
    later = [iv for iv in loop["intervals"] if iv["start_s"] >= 60.0]
    counted = sum(iv["count"] for iv in later)
    span_s = sum(iv["end_s"] - iv["start_s"] for iv in later)
    mean = 2700 * span_s / 3600
    band = 2 * np.sqrt(mean)
    assert abs(counted - mean) <= band, (counted, mean, band)
    assert loop["mean_speed_mps"] == __import__("pytest").approx(15.0, abs=0.1)
    section = out.extras["detectors"]["mid"]
    assert section["density_veh_per_km"] > 0 and section["flow_veh_per_h"] > 1500


def test_above_capacity_the_backlog_grows(tmp_path):
    """Fixed headways at 12,000 veh/h, above the entry's capacity: the queue at the end exceeds the queue at half
    time by more than two Poisson sigmas of the second half's arrivals, and the run still completes."""
    scn = load_scenario(_open_road(tmp_path, "rate_veh_per_h: 2700, headway: poisson",
                                   "rate_veh_per_h: 12000, headway: fixed"), ["time.duration_s=120"])
    half = []

    def at_half(run):
        if run.tick_index == run.ticks // 2:
            half.append(run.open.demand.counts(run.tick_index * run.dt)[0].waiting)

    run, out = _ticked(scn, at_half)
    d = out.extras["demand"][0]
    margin = 2 * np.sqrt(12000 * 60 / 3600)
    assert d["waiting"] > half[0] + margin, (half, d)
    assert d["max_wait_s"] > 30 and out.collisions["car_car"] == 0
    bl = out.extras["backlog"]
    assert bl["grows"] is True and bl["waiting_at_half_time"] == half[0] and bl["waiting_at_end"] == d["waiting"]


def test_a_lone_head_car_follows_its_virtual_leader_to_the_free_speed(tmp_path):
    """One car entering at 10 m/s: nobody ahead, so it is a head and eq. (2) gives it b W (v_free - v): it
    reaches 15 m/s with no spacing pull (no overshoot), whatever the scenario's single leader does."""
    scn = load_scenario(_open_road(tmp_path, "rate_veh_per_h: 2700, headway: poisson, speed_mps: 15",
                                   "rate_veh_per_h: 1000, headway: fixed, until_s: 4, speed_mps: 10"),
                        ["time.duration_s=30", "road.length_m=2000"])
    speeds = []

    def watch(run):
        if run.state.vy.size:  # the tick's snapshot (the car enters in the tick's act stage)
            speeds.append(float(run.state.vy[0]))

    run, out = _ticked(scn, watch)
    assert out.extras["fleet"]["entered"] == 1
    v = np.array(speeds)
    assert v.max() <= 15.0 + 1e-9 and abs(v[-1] - 15.0) < 1e-3 and np.all(np.diff(v) >= -1e-12)


def test_the_recording_follows_the_fleet_and_inspect_reports_it(tmp_path, capsys):
    """Cars appear in the recording when they enter and are absent (NaN on read-back) after they leave."""
    from sandbox.io.readback import read_recording

    rrd, summ = tmp_path / "o.rrd", tmp_path / "s.json"
    assert main(["run", str(_open_road(tmp_path)), "--set", "time.duration_s=60", "--set", "time.record_every=20",
                 "--out", str(rrd), "--summary", str(summ), "--no-theory"]) == 0
    out = capsys.readouterr().out
    assert "fleet: " in out and "not computed: the fleet changes (open road)" in out
    import json
    fleet = json.loads(summ.read_text())["fleet"]
    rec = read_recording(rrd)
    y = rec.y_m
    assert rec.ids.size == fleet["entered"] and y.shape == (rec.tick.size, fleet["entered"])
    alive = np.isfinite(y)
    assert alive[0].sum() == 0 and alive[-1].sum() == fleet["on_road_at_end"]
    # a car that left is cleared: finite over one run of frames, then NaN to the end
    first_gone = int(np.flatnonzero(~alive[-1] & alive.any(axis=0))[0])
    life = np.flatnonzero(alive[:, first_gone])
    assert np.all(np.diff(life) == 1) and life[-1] < y.shape[0] - 1 and np.nanmax(y[:, first_gone]) <= 600 + 15
    # the loop's closed intervals, as a time series under its own entity (60 s intervals, records every 20 ticks)
    from sandbox.io import layout as L
    from sandbox.io.rrd import RrdStore, arrow_column

    entity = L.metric("detectors/loop_400/flow_veh_per_h")
    tb = RrdStore(rrd).table(L.TICK, entity.query)
    col = arrow_column(tb, entity.column("scalars", "Scalars"))
    values = [v[0] for v in col.to_pylist() if v]
    assert values and values[0] == json.loads(summ.read_text())["detectors"]["loop_400"]["intervals"][0][
        "flow_veh_per_h"]
    assert main(["inspect", str(rrd)]) == 0
    text = capsys.readouterr().out
    assert f"fleet: {fleet['entered']} entered, {fleet['left']} left" in text
    assert "final theory errors: not computed: the fleet changes (open road)" in text


def test_an_open_road_with_a_platoon_at_the_start_numbers_entries_above_its_ids(tmp_path):
    """A formation on the road at t = 0 plus uniform-headway demand in a window: the entered cars get ids above
    the formation's, every car leaves past the exit, and the window's arrivals are all that enter."""
    text = OPEN_ROAD_TEXT.replace("  - {rate_veh_per_h: 2700, headway: poisson, speed_mps: 15, x_m: [4, 8, 12]}",
                        "  - {rate_veh_per_h: 1800, headway: uniform, from_s: 5, until_s: 25}")
    text = text.replace("demand:", "formation: {levels: 2, per_level: 3}\ndemand:")
    p = tmp_path / "platoon.yaml"
    p.write_text(text)
    scn = load_scenario(p, ["time.duration_s=90"])
    first, every = set(), set()

    def watch(run):
        if not first:  # after the first tick: the formation (demand starts at 5 s)
            first.update(int(i) for i in run.ids)
        every.update(int(i) for i in run.ids)

    run, out = _ticked(scn, watch)
    fl, d = out.extras["fleet"], out.extras["demand"][0]
    assert len(first) == 6 and min(every - first) > max(first) and len(every) == fl["entered"]
    assert fl["entered"] == 6 + d["inserted"] and d["waiting"] == 0 and 5 <= d["demanded"] <= 15
    assert fl["left"] == fl["entered"] and fl["on_road_at_end"] == 0 and run.n == 0
    assert out.collisions["car_car"] == 0


def test_a_list_item_is_overridden_by_its_index(tmp_path):
    """``--set demand.0.rate_veh_per_h=...`` (and a sweep's grid key) reaches the list item; a missing item is bad
    input naming the --set."""
    import pytest

    from sandbox.spec.scenario import ScenarioError

    p = _open_road(tmp_path)
    scn = load_scenario(p, ["demand.0.rate_veh_per_h=900", "detectors.1.to_y_m=550"])
    assert scn.demand[0].rate_veh_per_h == 900 and scn.detectors[1].to_y_m == 550
    with pytest.raises(ScenarioError) as err:
        load_scenario(p, ["demand.2.rate_veh_per_h=1"])
    assert "--set demand.2.rate_veh_per_h=1: no list item 2" in str(err.value)
    with pytest.raises(ScenarioError) as err:
        load_scenario(p, ["demand.0.rate_veh_per_h=-3"])
    assert "--set demand[0].rate_veh_per_h=-3: demand[0].rate_veh_per_h: must be >= 0" in str(err.value)


def test_sweep_plot_draws_a_demand_sweep_as_each_laws_fundamental_diagram(tmp_path, capsys):
    """A results table of a demand sweep (two laws): the figure, and each law's capacity as the largest demand
    whose queue does not grow (below the first that does)."""
    head = ("variant,laws.y.model,demand.0.rate_veh_per_h,status,message,detectors.mid.flow_veh_per_h,"
            "detectors.mid.density_veh_per_km,detectors.mid.mean_speed_mps,backlog.grows,check,recording,wall_s")
    rows = [(0, "consensus", 1000, 990, 18.3, 15.0, "false"), (1, "consensus", 4000, 3950, 73.1, 15.0, "false"),
            (2, "consensus", 9000, 7900, 146.0, 15.0, "true"), (3, "idm", 1000, 995, 11.0, 25.1, "false"),
            (4, "idm", 4000, 3900, 60.0, 18.0, "true"), (5, "idm", 9000, 5100, 57.0, 25.0, "true")]
    (tmp_path / "results.csv").write_text(head + "\n" + "\n".join(
        f"{v},{law},{d},completed,,{q},{k},{u},{g},,,1.0" for v, law, d, q, k, u, g in rows) + "\n")
    assert main(["sweep-plot", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "consensus: capacity 4,000 veh/h" in out and "idm: capacity 1,000 veh/h" in out
    assert (tmp_path / "fundamental_diagram.png").stat().st_size > 10_000


def test_analyze_of_an_open_road_analyses_its_initial_fleet(capsys):
    assert main(["analyze", str(ROOT / "scenarios" / "open_road.yaml")]) == 0
    assert "the initial fleet: 0 cars in 0 component(s)" in capsys.readouterr().out
