"""Live theory on real runs: the monitors, the ideal twin, `laneless analyze`, the graphs:/impulses: keys.

Expected numbers are computed here from the graphs the scenarios draw (hand-solved
equilibria, the quadratic formula), never from the simulator's output.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import SCENARIOS, run_cli

from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.model.analysis import analyze_scenario
from sandbox.run.ideal_twin import IdealTwinObserver
from sandbox.run.initial import initial_state
from sandbox.run.theory import TheoryMonitor
from sandbox.run.tick import simulate
from sandbox.spec.scenario import ScenarioError


class Capture:
    """A sink that keeps what the monitors write."""

    def __init__(self):
        self.scalars_log: list = []
        self.events: list[str] = []
        self.boxes_paths: set = set()
        self.ghost_frames = 0

    def scalars(self, tick, t_s, values):
        self.scalars_log.append((tick, dict(values)))

    def event(self, tick, t_s, text, level="INFO"):
        self.events.append(text)

    def boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None):
        self.boxes_paths.add(path)

    def ghosts(self, tick, t_s, x_m, y_m, levels=None):
        self.ghost_frames += 1


def run_with_monitors(path_or_scn, *overrides):
    scn = load_scenario(path_or_scn, list(overrides)) if not hasattr(path_or_scn, "laws") else path_or_scn
    sink = Capture()
    mon = TheoryMonitor(scn.laws, scn.time, sink, delays=scn.delays)
    twin = IdealTwinObserver(scn.laws, scn.time, scn.car, sink, delays=scn.delays)
    out = simulate(scn, None, observers=[mon, twin])
    summ = out.summary()
    return out, summ, sink, mon


# --------------------------------------------------------------------------- paper_steady and its twin


def test_paper_steady_stays_within_one_percent_of_its_ideal_twin(paper_steady_run, paper_steady_scenario):
    s = paper_steady_run.summary
    gap = paper_steady_scenario.laws.y.g_m / paper_steady_scenario.laws.W
    assert s["ideal_gap_m"] < 0.01 * gap, s["ideal"]
    assert s["ideal"]["method"].startswith("exact")


def test_paper_steady_analysis_in_the_summary(paper_steady_run):
    a = paper_steady_run.summary["analysis"]
    k, b = 0.001, 0.4
    exact = (-b + math.sqrt(b * b - 4 * k)) / 2
    for axis in ("y", "x"):
        assert a["margins"][axis]["worst"] == pytest.approx(exact, rel=1e-9)
        st = a["settling_time_s"][axis]
        assert st["predicted_s"] == pytest.approx(math.log(50) / -exact, rel=1e-9)
        # the measured 2 % settling follows the slowest mode to within 10 %
        assert st["measured_s"] == pytest.approx(st["predicted_s"], rel=0.10)
    assert a["stable_throughout"] and a["assumptions_failed"] == {}
    assert a["lyapunov"]["y"]["found"] and a["lyapunov"]["x"]["found"]
    assert a["lyapunov"]["paper_form"]["holds"] is False
    meas = a["equilibrium"]["measured"]
    np.testing.assert_allclose(meas["level_gaps_m"], [50, 50, 50, 50], atol=0.01)


def test_paper_steady_recording_has_margins_ghosts_and_twin(paper_steady_run):
    """The monitors write through the recorder: read the .rrd back."""
    rr_chunk = pytest.importorskip("rerun.chunk")
    store = rr_chunk.RrdReader(str(paper_steady_run.rrd_path)).stream().collect()
    entities = set()
    for path in ("/metrics/stability/y_margin", "/world/ghosts", "/world/ideal/cars", "/metrics/ideal/gap_m"):
        try:
            df = store.reader(index="tick", contents=path).to_pandas()
        except Exception:  # noqa: BLE001 - an absent entity raises
            continue
        if len(df):
            entities.add(path)
    assert entities == {"/metrics/stability/y_margin", "/world/ghosts", "/world/ideal/cars", "/metrics/ideal/gap_m"}


# --------------------------------------------------------------------------- the Ren-Atkins counterexample


def analyze(scn):
    return analyze_scenario(scn, initial_state(scn, np.random.default_rng(scn.seed)))


def test_analyze_flags_the_cyclic_lateral_graph_and_the_run_confirms():
    scn = load_scenario(SCENARIOS / "cyclic_lateral_graph.yaml", ["time.duration_s=200"])
    rep = analyze(scn)
    assert rep["x"]["stable"] is False and rep["x"]["margin"] > 0
    assert rep["x"]["assumptions"]["ren_atkins"]["holds"] is False
    # the bound, by hand: mu = 1 - 0.9^(1/4) i, b^2/k must exceed Im^2 / (Re |mu|^2)
    r = 0.9 ** 0.25
    assert rep["x"]["ren_atkins"]["bound"] == pytest.approx(r * r / (1 + r * r), rel=1e-9)
    assert rep["y"]["stable"] is True
    _, summ, sink, mon = run_with_monitors(scn)
    assert "x.ren_atkins" in summ["analysis"]["assumptions_failed"]
    err = np.array(mon.errors.x_m)
    assert err[-1] > 20 * err[0]  # the lateral error grows
    assert summ["collisions"]["car_car"] + summ["collisions"]["car_wall"] > 0 or err.max() > 30
    # the same graph with b_x = 0.4 (b^2/k = 3.2 > 0.487): stable, and the run settles
    scn2 = load_scenario(SCENARIOS / "cyclic_lateral_graph.yaml", ["time.duration_s=200", "laws.x.b=0.4"])
    assert analyze(scn2)["x"]["stable"] is True
    _, summ2, _, mon2 = run_with_monitors(scn2)
    assert mon2.errors.x_m[-1] < 0.2 * mon2.errors.x_m[0]
    assert "x.ren_atkins" not in summ2["analysis"]["assumptions_failed"]


# --------------------------------------------------------------------------- assumptions broken, monitors catch them


def test_unequal_weights_settle_at_the_solved_gaps():
    out, summ, sink, _ = run_with_monitors(SCENARIOS / "unequal_weights.yaml", "time.duration_s=400")
    a = summ["analysis"]
    assert "y.equal_in_weight" in a["assumptions_failed"]
    assert any("equal_in_weight starts failing" in e for e in sink.events)
    # hand-solved: level 1 in-weight 1 -> g_y; levels 2, 3 in-weight 2 -> g_y / 2
    np.testing.assert_allclose(a["equilibrium"]["predicted"]["level_gaps_m"], [50, 25, 25], rtol=1e-9)
    np.testing.assert_allclose(a["equilibrium"]["measured"]["level_gaps_m"], [50, 25, 25], rtol=0.01)


def test_multi_level_influence_spacing_differs_from_g_over_W():
    out, summ, sink, _ = run_with_monitors(SCENARIOS / "multi_level_influence.yaml", "time.duration_s=500")
    a = summ["analysis"]
    assert "y.one_level" in a["assumptions_failed"]
    # hand-solved offsets: 50; (2(d-50) + d)/3 = 50 -> 83.3; (2(d-83.3) + 2(d-50))/4 = 50 -> 116.7; -> 150
    np.testing.assert_allclose(a["equilibrium"]["predicted"]["level_gaps_m"], [50, 100 / 3, 100 / 3, 100 / 3],
                               rtol=1e-9)
    np.testing.assert_allclose(a["equilibrium"]["measured"]["level_gaps_m"], [50, 100 / 3, 100 / 3, 100 / 3],
                               rtol=0.01)


NO_PATH = """
name: no_boundary_path
time: {dt_s: 0.1, duration_s: 30}
road: {width_m: 150, boundary: left}
laws:
  y: {b: 0.4, k: 0.01, g_m: 50}
  x: {b: 0.4, k: 0.01, g_m: 30}
formation: {levels: 1, per_level: 4, x_f: [1, 2, 3, 4]}
graphs:
  x:
    edges: [[B1, 2], [2, 3], [5, 4], [4, 5]]
"""


def test_missing_spanning_tree_is_caught_by_the_monitor():
    scn = parse_scenario(NO_PATH, "no_boundary_path.yaml")
    _, summ, sink, _ = run_with_monitors(scn)
    a = summ["analysis"]
    assert "x.spanning_tree" in a["assumptions_failed"]
    assert "4, 5" in a["assumptions_failed"]["x.spanning_tree"]["detail"]
    assert a["margins"]["x"]["worst"] == 0.0 and not a["stable_throughout"]


# --------------------------------------------------------------------------- the impulse counterexample


@pytest.mark.slow
def test_rotating_impulse_run_keeps_the_paper_condition_yet_grows():
    out, summ, sink, mon = run_with_monitors(SCENARIOS / "impulse_counterexample.yaml", "time.duration_s=1500")
    imp = summ["analysis"]["impulses"]
    y = imp["y"]
    assert y["jumps"] == 1500
    assert y["paper_condition_held"] == y["jumps"]  # ||y~(t+)|| <= ||y~(t)|| at every jump
    assert y["lyapunov_condition_failed"] > 100  # the corrected condition flags it
    assert y["norm_last"] > 2.5 * y["norm_first"]  # ... and the error grows
    assert any("corrected condition fails" in e for e in sink.events)


# --------------------------------------------------------------------------- graphs: validation


@pytest.mark.parametrize("edges, message", [
    ("[[0, 2], [0, 3], [7, 3]]", "source 7 is not a node of the Y graph"),
    ("[[0, 2], [3, 3]]", "self-loop on car 3"),
    ("[[0, 2]]", "cars 3 have no in-neighbour"),
    ("[[0, 2], [0, 3, -1]]", "weight must be a number > 0"),
    ("[[0, 2], [B1, 3]]", "source 'B1' is not a node of the Y graph"),
    ("[[0, 2], [0, 2], [0, 3]]", "duplicate edge 0 -> 2"),
    ("[[0, 2], [0, 9]]", "target 9 is not a car id"),
])
def test_graphs_key_is_validated(edges, message):
    text = f"""
name: bad_graph
time: {{dt_s: 0.1, duration_s: 10}}
road: {{width_m: 100}}
laws:
  y: {{b: 0.4, k: 0.01, g_m: 50}}
  x: {{b: 0.4, k: 0.01, g_m: 30}}
formation: {{levels: 1, per_level: 2}}
graphs:
  y:
    edges: {edges}
"""
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(text, "bad.yaml")
    assert any(message in p and p.startswith("bad.yaml:") and "graphs.y.edges" in p for p in exc.value.problems), \
        exc.value.problems


def test_right_boundary_only_with_walls_on_both_sides():
    text = NO_PATH.replace("[[B1, 2], [2, 3], [5, 4], [4, 5]]", "[[BR1, 2], [2, 3], [3, 4], [4, 5]]")
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(text, "x.yaml")
    assert "BR<l>" not in exc.value.problems[0] and "'BR1' is not a node of the X graph" in exc.value.problems[0]
    parse_scenario(text.replace("boundary: left", "boundary: both"), "x.yaml")


# --------------------------------------------------------------------------- laneless analyze


def scenario_files():
    return sorted(p for p in SCENARIOS.glob("*.yaml") if ".sweep." not in p.name)


@pytest.mark.parametrize("path", scenario_files(), ids=lambda p: p.stem)
def test_analyze_answers_for_every_scenario(path):
    proc = run_cli("analyze", str(path), "--json", timeout_s=120)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    if rep.get("open_road"):  # an open road: its initial fleet, per component (issue 22)
        assert rep["fleet"] == "initial" and rep["cars"] == len(rep["components"]) == 0  # open_road starts empty
        assert rep["predicted_level_spacing_m"] == 20.0 and rep["stable"] is True
        return
    if "ring" in rep:  # a ring: no leader, no levels; the ring's own verdict (docs/theory.md#the-ring)
        ring = rep["ring"]
        law = ring.get("consensus") or ring["idm"]
        assert {"stable", "rate_per_s"} <= set(law["continuous"]) and {"stable", "rate_per_s"} <= set(law["per_tick"])
        if "consensus" in ring and law["ahead_weights"] == [law["W"]]:  # single file: cot(pi/N) < b sqrt(2W/k)
            n, b, k, W = law["cars"], law["b"], law["k"], law["W"]
            assert law["continuous"]["stable"] == (1 / math.tan(math.pi / n) < b * math.sqrt(2 * W / k))
        return
    for axis in ("y", "x"):
        d = rep[axis]
        assert set(d) >= {"stable", "margin", "laplacian_eigenvalues", "assumptions"}
        assert all(set(v) == {"holds", "detail"} for v in d["assumptions"].values())
        assert set(d["assumptions"]) >= {"spanning_tree", "equal_in_weight", "one_level", "obstacle_corollary",
                                         "ren_atkins"}
    assert "level_gaps_m" in rep["equilibrium"] and "x_m" in rep["equilibrium"]
    assert "settling_time_s" in rep


def test_analyze_text_names_the_failing_assumption():
    proc = run_cli("analyze", str(SCENARIOS / "unequal_weights.yaml"))
    assert proc.returncode == 0, proc.stderr
    assert "FAILS equal_in_weight" in proc.stdout and "cars 5 (2), 6 (2), 8 (2), 9 (2)" in proc.stdout
    assert "level gaps [50, 25, 25]" in proc.stdout
