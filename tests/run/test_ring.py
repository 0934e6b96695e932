"""The ring road (issue 23, docs/rings.md): contacts and sensing across the seam, arc lengths in the outputs,
the consensus law's stability boundary on a ring (8 cars decay, 9 grow at b 1.2, k 0.4, W 1) and
Sugiyama's jam (forms with Flow's IDM parameters, not with the stable variant)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymunk

from sandbox.engine.ring import RingWorld
from sandbox.io.scenario import load_scenario
from sandbox.model.discrete import tick_map
from sandbox.model.graphs import laplacian_dense
from sandbox.model.idm import idm_y
from sandbox.model.ring_sensing import fill_ghosts, ring_layout, sense_ring
from sandbox.model.sensing import SensingParams
from sandbox.run.records import NullRecorder
from sandbox.run.ring_observer import RingObserver
from sandbox.run.tick import Pipeline, simulate

ROOT = Path(__file__).resolve().parents[2]
SCN = ROOT / "scenarios"
L = 100.0


def _world(y, vy, **kw):
    n = len(y)
    return RingWorld([1.5] * n, y, [0.0] * n, vy, ring_length_m=L, car_length_m=4.5, car_width_m=1.8,
                     mass_kg=1000.0, road_width_m=3.0, **kw)


def test_two_cars_touching_across_the_seam_make_one_real_contact():
    # Car 0 just before the seam drives into car 1 just past it: 6 m apart along the ring, 1.5 m bumper gap.
    w = _world([L - 3.0, 3.0], [5.0, 0.0])
    counted = []  # the world's collision handlers' log
    for _ in range(20):
        w.read()
        w.step(np.zeros(2), np.zeros(2), 0.1, 4)
        counted += w.drain_contacts()
    st = w.read()
    car_car = [c for c in counted if c.kind == "car_car"]
    assert len(car_car) == 1 and {car_car[0].a, car_car[0].b} == {0, 1}
    assert car_car[0].impulse > 0
    # A real contact: momentum went from car 0 into car 1 (equal masses, inelastic: both at 2.5 m/s).
    assert np.allclose(st.vy, [2.5, 2.5], atol=1e-6)
    assert np.all((st.y >= 0) & (st.y < L))


def test_a_contact_riding_over_the_seam_is_one_contact_and_never_double_counted_with_walls():
    # Two cars in contact (bumper to bumper) cross the seam together, both pressed on the right wall.
    w = _world([L - 7.0, L - 2.5], [5.0, 5.0])
    begun = []
    for _ in range(40):
        w.read()
        w.step(np.array([0.5, 0.5]), np.array([0.2, -0.2]), 0.1, 4)
        begun += w.drain_contacts()
    st = w.read()
    assert np.all(st.y < 30.0)  # both crossed the seam
    kinds = [(c.kind, c.a, c.b) for c in begun]
    assert kinds.count(("car_car", 1, 0)) + kinds.count(("car_car", 0, 1)) == 1, kinds
    assert kinds.count(("car_wall", 0, -1)) == 1 and kinds.count(("car_wall", 1, -1)) == 1, kinds


def test_a_collision_handler_sees_the_contact_across_the_seam():
    w = _world([L - 2.0, 2.3], [0.0, 0.0])
    seen = []
    w.space.on_collision(1, 1, begin=lambda arb, space, data: seen.append(
        {w._car_of[s] for s in arb.shapes}))
    w.step(np.zeros(2), np.zeros(2), 0.1, 1)
    assert seen == [{0, 1}]
    assert isinstance(w.space, pymunk.Space)


def _params(**kw):
    base = dict(y_cone_deg=60.0, y_range_m=15.0, x_cone_deg=180.0, x_range_m=4.0, level_tol_m=0.5, W=1.0)
    return SensingParams(**{**base, **kw})


def test_a_car_sees_the_car_ahead_across_the_seam_and_follows_it_at_the_arc_distance():
    # Three cars round a 100 m ring: 96 (just before the seam), 6 (past it), 50.
    x = np.array([1.5, 1.5, 1.5])
    y = np.array([96.0, 6.0, 50.0])
    vy = np.array([10.0, 8.0, 10.0])
    lay = ring_layout(3)
    s = sense_ring(x, y, np.zeros(3), np.full(3, 3.0), lay, _params(), L)
    edges = set(zip(s.y.src.tolist(), s.y.tgt.tolist()))
    # Car 0 follows car 1's ghost one length ahead (node ghost(1)), nobody else sees anyone (gaps > 15 m).
    assert edges == {(lay.ghost(1), 0)}
    assert lay.label(lay.ghost(1), np.array([7, 8, 9])) == 8
    node_x, node_y, node_vx, node_vy = (np.zeros(lay.size) for _ in range(4))
    node_y[:3], node_vy[:3] = y, vy
    fill_ghosts(node_x, node_y, node_vx, node_vy, lay, x, y, np.zeros(3), vy, L)
    assert node_y[s.y.src[0]] - y[0] == 10.0  # the arc distance, 96 -> 106 (= 6 + L)
    assert np.array_equal(s.levels, np.ones(3)) and s.n_levels == 1


def test_the_pipeline_follows_across_the_seam_idm_gap_is_the_arc_gap():
    scn = load_scenario(SCN / "sugiyama_ring.yaml", ["time.duration_s=1"])
    p = Pipeline(scn, NullRecorder())
    p.snapshot()
    p.sense()
    p.graphs()
    st = p.state
    # Every car has exactly one car ahead inside its cone (single file, 10.45 m apart, 50 m range: several
    # are in range; IDM takes the nearest), the car nearest the seam through a ghost.
    assert np.array_equal(np.bincount(p.sensed.y.tgt, minlength=22) > 0, np.ones(22, dtype=bool))
    top = int(np.argmax(st.y))
    ghosts = p.layout.ghosts
    assert np.any((p.sensed.y.tgt == top) & (p.sensed.y.src >= ghosts.start))
    iy, _ = p._law_inputs(p.sensed.y, p.sensed.x, p.C, (st.x, st.y, st.vx, st.vy), p.leader_y,
                          (p.nodes.x, p.nodes.y, p.nodes.vx, p.nodes.vy))
    a = idm_y(iy, p.law_y.params)
    assert np.all(np.isfinite(a)) and np.all(np.abs(a) < 1.0)  # near equilibrium everywhere, seam included


class _Frames(NullRecorder):
    def __init__(self):
        self.y = []

    def frame(self, f):
        self.y.append(f.state.y.copy())


def _ring_rate(N: int, b: float, k: float, dt: float) -> float:
    """Per-tick growth rate of the ring's slowest mode, from the eigenvalues of the ring's Laplacian."""
    from sandbox.model.graphs import make_graph

    src = np.arange(1, N + 1) % N  # car i follows car i + 1 (the one ahead)
    g = make_graph(src, np.arange(N), np.ones(N), N)
    mu = np.linalg.eigvals(laplacian_dense(g, N))
    mu = mu[np.abs(mu) > 1e-9]  # mu_0 = 0: the common motion, not a mode of the spacing
    assert np.allclose(sorted(mu, key=lambda z: (round(z.real, 9), z.imag)),
                       sorted(1 - np.exp(-2j * np.pi * np.arange(1, N) / N), key=lambda z: (round(z.real, 9), z.imag)))
    return max(math.log(max(abs(np.linalg.eigvals(tick_map(m, b, k, dt, 1))))) / dt for m in mu)


def test_consensus_ring_decays_at_8_cars_and_grows_at_9_as_its_laplacian_predicts():
    b, k, W = 1.2, 0.4, 1.0
    for N, stable in ((8, True), (9, False)):
        assert (1 / math.tan(math.pi / N) < b * math.sqrt(2 * W / k)) is stable  # Ren and Atkins on a ring
        predicted = _ring_rate(N, b, k, 0.05)
        assert (predicted < 0) is stable
        scn = load_scenario(SCN / f"consensus_ring_{N}.yaml", ["time.duration_s=40"])
        ob = RingObserver(scn)
        rec = _Frames()
        out = simulate(scn, rec, observers=[ob])
        ring = ob.summary()["ring"]
        assert out.status == "completed" and sum(out.collisions.values()) == 0
        measured = ring["spacing_rate_per_s"]
        assert np.sign(measured) == np.sign(predicted)
        assert abs(measured / predicted - 1) < 0.05, (N, measured, predicted)
        # y is the arc length in every output: every recorded frame and the final state.
        ys = np.concatenate(rec.y + [out.state.y])
        assert ys.min() >= 0 and ys.max() < scn.road.ring_length_m
        assert len(rec.y) > 50


def test_sugiyama_jam_forms_and_the_stable_variant_stays_in_free_flow():
    # A larger seeded speed perturbation than the shipped one (0.5 m/s, not 0.1) so the jam forms within 145 s.
    scn = load_scenario(SCN / "sugiyama_ring.yaml", ["formation.jitter_mps=0.5", "time.duration_s=145"])
    ob = RingObserver(scn)
    out = simulate(scn, observers=[ob])
    ring = ob.summary()["ring"]
    assert out.status == "completed" and out.collisions["car_car"] == 0
    v0 = ring["initial_speed_mps"]
    assert ring["jam_time_s"] is not None and 60 < ring["jam_time_s"] < 145
    assert ring["min_speed_mps"] < v0 / 3
    stable = load_scenario(SCN / "sugiyama_ring_stable.yaml", ["formation.jitter_mps=0.5", "time.duration_s=60"])
    ob = RingObserver(stable)
    simulate(stable, observers=[ob])
    ring = ob.summary()["ring"]
    assert ring["jam_time_s"] is None and ring["min_speed_mps"] > ring["initial_speed_mps"] / 3
    assert ring["spacing_rate_per_s"] < 0 and ring["wave_speed_kmh"] is None


def test_a_consensus_ring_whose_spacing_does_not_fit_is_refused_with_the_condition(tmp_path):
    from conftest import run_cli

    text = (SCN / "consensus_ring_8.yaml").read_text().replace("g_m: 10}", "g_m: 12}")
    bad = tmp_path / "bad_ring.yaml"
    bad.write_text(text)
    proc = run_cli("validate", str(bad))
    assert proc.returncode == 2
    assert "laws.y.g_m" in proc.stderr and "road.length_m / cars = 80 / 8 = 10" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_cars_level_with_each_other_across_the_seam_see_each_other_once_in_x():
    # Side by side on a 6 m wide ring, one just before the seam and one just past it (0.2 m apart along it).
    x = np.array([1.5, 4.5])
    y = np.array([L - 0.1, 0.1])
    lay = ring_layout(2)
    s = sense_ring(x, y, np.zeros(2), np.full(2, 6.0), lay, _params(), L)
    car_edges = [(int(a), int(b)) for a, b in zip(s.x.src, s.x.tgt) if a < 2 or a >= lay.ghosts.start]
    # The left car (0) influences the right one (1), through car 0's ghost one length behind (node ghost(n + 0),
    # at y = -0.1); not the other way, and only once.
    assert car_edges == [(lay.ghost(2 + 0), 1)]
    assert s.y.src.size == 0  # level with each other: neither is ahead of the other


def test_a_ring_refuses_what_it_does_not_support_in_one_line(tmp_path):
    from conftest import run_cli

    text = (SCN / "consensus_ring_8.yaml").read_text().replace(
        "expect:", "obstacles:\n  - {x_m: 1.5, y_m: 40}\nexpect:", 1)
    bad = tmp_path / "ring_obstacle.yaml"
    bad.write_text(text)
    proc = run_cli("validate", str(bad))
    assert proc.returncode == 2 and "road.shape: a ring does not support obstacles yet" in proc.stderr
