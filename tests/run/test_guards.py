"""Reliability guards: measured contacts and gaps, numerical faults, load-time refusal of unstable gains."""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_main

from sandbox.engine.world import World
from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.run.guards import ContactGuard, box_gaps, min_box_gap
from sandbox.run.tick import simulate
from sandbox.spec.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
COLLIDE = ROOT / "scenarios" / "must_collide_ignores_law.yaml"
TUNNEL = ROOT / "scenarios" / "fault_tunnelling.yaml"


def _brute_min_gap(x, y, w, length):
    """All pairs, scalar geometry: the distance between two axis-aligned boxes, or minus the overlap depth."""
    best = (math.inf, -1, -1)
    for i, j in itertools.combinations(range(len(x)), 2):
        gx = abs(x[i] - x[j]) - w
        gy = abs(y[i] - y[j]) - length
        g = math.hypot(max(gx, 0), max(gy, 0)) if (gx > 0 or gy > 0) else max(gx, gy)
        if g < best[0]:
            best = (g, i, j)
    return best


@pytest.mark.parametrize("seed", range(30))
def test_min_box_gap_matches_all_pairs(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    spread = float(rng.choice([3.0, 10.0, 100.0]))
    x = rng.uniform(0, spread, n)
    y = rng.uniform(0, spread * rng.choice([0.3, 1.0, 5.0]), n)
    gap, a, b = min_box_gap(x, y, 1.8, 4.5)
    ref, _, _ = _brute_min_gap(x, y, 1.8, 4.5)
    assert gap == pytest.approx(ref, abs=1e-12)
    assert box_gaps(np.array([x[a] - x[b]]), np.array([y[a] - y[b]]), 1.8, 4.5)[0] == pytest.approx(ref, abs=1e-12)


def test_min_box_gap_edge_cases():
    assert min_box_gap(np.array([1.0]), np.array([2.0]), 1.8, 4.5) == (math.inf, -1, -1)
    g, a, b = min_box_gap(np.array([1.0, 1.0, 9.0]), np.array([2.0, 2.0, 2.0]), 1.8, 4.5)
    assert (g, {a, b}) == (-1.8, {0, 1})  # identical centres overlap by the full width
    # Side by side, 3 m apart centre to centre: gap 1.2 m; nose to tail 10 m apart: gap 5.5 m.
    assert box_gaps(np.array([3.0, 0.0]), np.array([0.0, 10.0]), 1.8, 4.5).tolist() == pytest.approx([1.2, 5.5])


def test_collide_scenario_contacts_measured_two_ways():
    """The geometric gap (from the k-d tree) and pymunk's contact distance agree on the overlap."""
    scn = load_scenario(COLLIDE)
    guard = ContactGuard.for_scenario(scn)
    out = simulate(scn, observers=[guard])
    c = out.summary()["contacts"]
    assert out.status == "completed"
    assert c["begun"] == {"car_car": 1, "car_wall": 1, "car_obstacle": 0, "total": 2}
    assert 0.0 < c["max_penetration_m"] <= 0.15
    assert c["min_gap_m"] == pytest.approx(-c["max_penetration_m"], abs=1e-6)
    assert sorted(c["min_gap_at"]["cars"]) == [1, 3]
    assert c["min_wall_gap_at"]["car"] == 4 and -0.15 < c["min_wall_gap_m"] < 0
    # Momentum: car 3 (3 m/s) meets car 1 (1 m/s), equal masses, no restitution -> 2 m/s each, impulse m * 1 m/s.
    assert c["max_impulse_Ns"] == pytest.approx(scn.car.mass_kg * 1.0, rel=0.02)
    assert c["cars_off_road"] == []


def test_no_contacts_in_a_spread_formation(paper_steady_scenario):
    guard = ContactGuard.for_scenario(paper_steady_scenario)
    simulate(paper_steady_scenario, max_ticks=200, observers=[guard])
    c = guard.summary()["contacts"]
    assert c["begun"]["total"] == 0 and c["max_penetration_m"] == 0.0 and c["max_impulse_Ns"] == 0.0
    assert c["min_gap_m"] > 20 and c["min_wall_gap_m"] > 20


# -- numerical faults -------------------------------------------------------------------------


def test_tunnelling_stops_the_run_naming_tick_and_car():
    scn = load_scenario(TUNNEL)
    guard = ContactGuard.for_scenario(scn)
    out = simulate(scn, observers=[guard])
    assert out.status == "fault"
    # Car 2 starts at x = 4955 m and moves 10 m per tick: x = 5 m at tick 495, -5 m at 496.
    assert out.ticks == 496
    assert out.message.startswith("tick 496: tunnelling: cars [2] at x = [-5.0] m are past the left wall")
    assert guard.summary()["contacts"]["cars_off_road"] == [2]


def test_tunnelling_cli_exit_1_and_recording_up_to_the_fault(tmp_path):
    from rerun.chunk import RrdReader

    rrd, summ = tmp_path / "t.rrd", tmp_path / "t.json"
    proc = run_main("run", str(TUNNEL), "--out", str(rrd), "--summary", str(summ))
    assert proc.returncode == 1, proc.stderr
    assert "laneless: error: tick 496: tunnelling: cars [2]" in proc.stderr
    assert "Traceback" not in proc.stderr
    store = RrdReader(str(rrd)).stream().collect()
    cars = store.reader(index="tick", contents="/world/cars").to_pandas()
    ticks = sorted(int(t) for t in cars["tick"])
    # Every recorded frame up to the fault (record_every = 5), then the state of the fault tick itself.
    assert ticks == list(range(0, 496, 5)) + [496]
    final = cars[cars["tick"] == 496]["/world/cars:Boxes2D:centers"].iloc[0]
    assert min(float(c[0]) for c in final) < 0.0  # the tunnelled car is shown past the left wall
    events = store.reader(index="tick", contents="/events").to_pandas()
    last = events.sort_values("tick").iloc[-1]
    assert int(last["tick"]) == 496 and "run stopped: tick 496: tunnelling" in last["/events:TextLog:text"][0]
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(rrd)],
                            capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr


def _inject(monkeypatch, at_call: int, car: int, value: float):
    """Make World.step write ``value`` into one car's velocity on its ``at_call``-th call."""
    real = World.step
    calls = {"n": 0}

    def step(self, ax, ay, dt_s, substeps):
        real(self, ax, ay, dt_s, substeps)
        calls["n"] += 1
        if calls["n"] == at_call:
            self.bodies[car].velocity = (value, 0.0)

    monkeypatch.setattr(World, "step", step)


@pytest.mark.parametrize("value, text", [(math.nan, "non-finite state of cars [3]"),
                                         (math.inf, "non-finite state of cars [3]"),
                                         (-1e4, "cars [3] exceed 50 m/s")])
def test_injected_faults_stop_the_run(monkeypatch, paper_steady_scenario, value, text):
    _inject(monkeypatch, at_call=20, car=1, value=value)  # car index 1 is id 3
    out = simulate(paper_steady_scenario, max_ticks=100, observers=[ContactGuard.for_scenario(paper_steady_scenario)])
    assert out.status == "fault"
    assert out.message == f"tick 20: {text}"
    assert out.ticks == 20
    assert np.isfinite(out.state.x).all()  # the summary keeps the last good state


# -- unstable gains refused at load time -------------------------------------------------------


BASE = TUNNEL.read_text().split("expect:")[0]


def _tick_map_radius(b: float, k: float, dt: float) -> float:
    """Spectral radius of one tick for one mode (mu = W = 1, one substep), written out here: the command
    a = -k e - b v is held while pymunk moves the body with its old velocity (e += dt v), then v += dt a."""
    return float(max(abs(np.linalg.eigvals(np.array([[1.0, dt], [-k * dt, 1.0 - b * dt]])))))


def _largest_stable_dt(b: float, k: float) -> float:
    lo, hi = 1e-6, 10.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _tick_map_radius(b, k, mid) < 1.0 else (lo, mid)
    return lo


def _with_gains(axis: str, b: float, k: float) -> str:
    return BASE.replace(f"  {axis}: {{b: 0.8, k: 0.05, g_m:", f"  {axis}: {{b: {b}, k: {k}, g_m:")


@pytest.mark.parametrize("axis, b, k", [("y", 25.0, 0.05), ("x", 0.8, 450.0)])
def test_unstable_gains_refused_with_the_limit(axis, b, k):
    """Gains whose per-tick map diverges are refused at load time, at time.dt_s, with the radius and the limit."""
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_with_gains(axis, b, k), "x.yaml")
    (msg,) = err.value.problems
    assert msg.startswith("x.yaml:12: time.dt_s: the per-tick map is unstable for ") and f"(laws.{axis};" in msg
    m = re.search(r"spectral radius ([0-9.]+)\); largest stable dt is ([0-9.e-]+) s", msg)
    assert m, msg
    assert float(m.group(1)) == pytest.approx(_tick_map_radius(b, k, 0.1), rel=1e-3)
    assert float(m.group(2)) == pytest.approx(_largest_stable_dt(b, k), rel=1e-3)


def test_stability_limit_is_the_real_one():
    """Just inside the per-tick limit the run is accepted and stable; past it the guard stops a diverging run."""
    b_max = 2.0 / 0.1 + 0.05 * 0.1 / 2  # where the real eigenvalue reaches -1: 4 - 2 b dt + k dt^2 = 0
    assert _tick_map_radius(0.99 * b_max, 0.05, 0.1) < 1.0 < _tick_map_radius(1.01 * b_max, 0.05, 0.1)
    ok = parse_scenario(_with_gains("y", round(0.99 * b_max, 3), 0.05), "x.yaml")
    with pytest.raises(ScenarioError):
        parse_scenario(_with_gains("y", round(1.01 * b_max, 3), 0.05), "x.yaml")
    from dataclasses import replace

    from sandbox.spec.scenario import AxisLaw

    # Bypass validation to show what the refusal prevents: b = 1.25 b_max diverges. Shown across the road:
    # along it a car no longer reverses (it brakes to a stop, issue 22), which caps the oscillation's
    # swing below v0, so the same gains on laws.y now end in a bounded limit cycle instead.
    car = replace(ok.cars[0], x_m=ok.cars[0].x_m + 0.5)
    bad = replace(ok, laws=replace(ok.laws, x=AxisLaw(b=1.25 * b_max, k=0.05, g_m=ok.laws.x.g_m)), cars=(car,))
    out = simulate(bad, observers=[ContactGuard.for_scenario(bad)])
    assert out.status == "fault" and ("exceed" in out.message or "non-finite" in out.message)


def test_contact_figures_are_in_the_recording(tmp_path):
    from rerun.chunk import RrdReader

    rrd = tmp_path / "c.rrd"
    proc = run_main("run", str(COLLIDE), "--out", str(rrd))
    assert proc.returncode == 0, proc.stderr
    store = RrdReader(str(rrd)).stream().collect()

    def series(name):
        df = store.reader(index="tick", contents=f"/metrics/{name}").to_pandas()
        col = f"/metrics/{name}:Scalars:scalars"
        rows = sorted((int(t), float(v[0])) for t, v in zip(df["tick"], df[col]) if v is not None and len(v))
        return rows

    contacts = series("contacts")
    assert contacts[0] == (0, 0.0) and contacts[-1][1] == 2.0
    # The count steps up exactly at the ticks of the contact events (recorded even between frames).
    ev = store.reader(index="tick", contents="/events").to_pandas()
    began = sorted(int(t) for t, text in zip(ev["tick"], ev["/events:TextLog:text"])
                   if text is not None and str(text[0]).startswith("contact "))
    assert len(began) == 2
    steps = [t for (t, v), (_, u) in zip(contacts[1:], contacts[:-1]) if v > u]
    assert steps == began, (steps, began)
    gaps = series("min_gap_m")
    assert min(v for _, v in gaps) == pytest.approx(-0.1, abs=0.02)
    assert max(v for _, v in series("max_penetration_m")) == pytest.approx(0.1, abs=0.02)
    assert min(v for _, v in series("min_wall_gap_m")) < 0


@pytest.mark.parametrize("seed", range(5))
def test_gap_tracker_is_exact_while_cars_move(seed):
    """The Verlet-list tracker gives the all-pairs minimum on every tick of a random motion."""
    from sandbox.run.guards import GapTracker

    rng = np.random.default_rng(seed)
    n = 40
    x = rng.uniform(0, 30, n)
    y = rng.uniform(0, 60, n)
    vx = rng.normal(0, 0.3, n)
    vy = 10.0 + rng.normal(0, 0.3, n)  # a common drift changes no distance: the list survives it
    track = GapTracker(1.8, 4.5)
    for _ in range(200):
        x, y = x + 0.1 * vx, y + 0.1 * vy
        gap, a, b = track(x, y)
        ref, _, _ = _brute_min_gap(x, y, 1.8, 4.5)
        assert gap == pytest.approx(ref, abs=1e-12)
    assert track.rebuilds < 200


def test_rogue_driver_hits_its_neighbour_after_the_event():
    path = ROOT / "scenarios" / "must_collide_rogue_driver.yaml"
    scn = load_scenario(path)
    guard = ContactGuard.for_scenario(scn)
    out = simulate(scn, observers=[guard])
    c = guard.summary()["contacts"]
    assert out.status == "completed"
    assert c["begun"] == {"car_car": 1, "car_wall": 0, "car_obstacle": 0, "total": 1}
    [contact] = out.contacts
    assert {contact["a"], contact["b"]} == {1, 2}  # car 3, one level behind, is never touched
    assert contact["t_s"] > 5.0  # only after car 2 takes car 1's x_f at t = 5 s
    # Before the event the pair is 10 m apart laterally: the run up to 5 s has no contact.
    early = simulate(scn, max_ticks=50, observers=[ContactGuard.for_scenario(scn)])
    assert early.collisions["car_car"] == 0


def test_gap_tracker_stays_exact_and_cheap_for_cars_far_apart(monkeypatch):
    """A platoon 17.9 m apart (no pair within the diagonal + skin): the list reaches the last exact minimum, so
    the all-pairs fallback runs on a few ticks only, and every tick's gap is still the all-pairs minimum."""
    import sandbox.run.guards as guards

    calls = []
    real = guards.min_box_gap
    monkeypatch.setattr(guards, "min_box_gap", lambda *a: calls.append(1) or real(*a))
    rng = np.random.default_rng(3)
    n = 60
    x = np.full(n, 2.0) + rng.normal(0, 0.05, n)
    y = -17.9 * np.arange(n, dtype=float)
    vy = 10.0 + rng.normal(0, 0.02, n)
    track = guards.GapTracker(1.8, 4.5)
    for _ in range(300):
        y = y + 0.1 * vy
        gap, a, b = track(x, y)
        ref, _, _ = _brute_min_gap(x, y, 1.8, 4.5)
        assert gap == pytest.approx(ref, abs=1e-12)
    assert len(calls) <= 3, len(calls)
