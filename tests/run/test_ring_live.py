"""The ring's live theory (issue 23 items 1-3, docs/rings.md): the live verdict of a ring run against the
closed form of the single-file ring's Laplacian, the measured rate beside the predicted one, a graph switch
re-judged, and the loose ends (gaps and near misses across the seam, a stopped car's speed reads 0)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from sandbox.model.idm import idm_params
from sandbox.model.ring import idm_ring_modes, ring_graph_stability
from sandbox.model.state import WorldState
from sandbox.run.api import load_scenario, run_scenario
from sandbox.run.guards import ContactGuard, GapTracker, RingGapTracker
from sandbox.run.ring_observer import RingObserver, describe_ring
from sandbox.run.tick import simulate
from sandbox.run.ttc_monitor import NearMissMonitor

SCN = Path(__file__).resolve().parents[2] / "scenarios"


def _closed_form(N: int, b: float, k: float, W: float, dt: float, m: int) -> tuple[bool, float, bool, float]:
    """The single-file ring from its Laplacian L = W (I - S): mu_j = W (1 - e^{-2 pi i j/N}), j = 1..N-1 (mu_0,
    the common motion, excluded). Continuous: Ren and Atkins, cot(pi/N) < b sqrt(2W/k), and the largest Re of
    s^2 + b mu s + k mu = 0; per tick: the integrator's map (command held, m steps of q += h v, v += h a)."""
    mu = W * (1 - np.exp(-2j * np.pi * np.arange(1, N) / N))
    stable = 1 / math.tan(math.pi / N) < b * math.sqrt(2 * W / k)
    disc = np.sqrt((b * mu) ** 2 - 4 * k * mu)
    rate = float(np.max(np.maximum(((-b * mu + disc) / 2).real, ((-b * mu - disc) / 2).real)))
    c = dt * dt * (m - 1) / (2 * m)
    rho = [max(abs(np.linalg.eigvals(np.array([[1 - u * k * c, dt - u * b * c], [-u * k * dt, 1 - u * b * dt]]))))
           for u in mu]
    tick_rate = float(np.log(max(rho)) / dt)
    return stable, rate, tick_rate < 0, tick_rate


def test_the_live_verdict_on_the_consensus_rings_is_the_closed_form_and_the_measured_rate_has_its_sign():
    for N in (8, 9):
        scn = load_scenario(SCN / f"consensus_ring_{N}.yaml", ["time.duration_s=40"])
        ring = run_scenario(scn).summary()["ring"]
        y = scn.laws.y
        stable, rate, tick_stable, tick_rate = _closed_form(N, y.b, y.k, scn.laws.W, scn.time.dt_s,
                                                            scn.time.substeps)
        assert (stable, tick_stable) == ((True, True) if N == 8 else (False, False))
        assert ring["predicted_stable"] is stable and ring["predicted_tick_stable"] is tick_stable
        assert math.isclose(ring["predicted_rate_per_s"], rate, rel_tol=1e-9)
        assert math.isclose(ring["predicted_tick_rate_per_s"], tick_rate, rel_tol=1e-9)
        an = ring["predicted"]["analyze"]  # what laneless analyze predicts at equal spacing: the same
        assert an["tick_rate_per_s"] == ring["predicted_tick_rate_per_s"]
        crit = an["critical_cars"]
        assert crit["per_tick_largest_stable"] == 8 and crit["per_tick_first_unstable"] == 9
        measured = ring["spacing_rate_per_s"]
        assert np.sign(measured) == np.sign(tick_rate) and abs(measured / tick_rate - 1) < 0.05
        check = ring["theory_check"]
        assert check["same_sign"] is True and check["linear"] is True
        # A car crossing the seam changes which node (car or ghost) its follower sees, not whom it follows.
        assert ring["sensing_switches"] > 0 and ring["switches"] == 0 and ring["predicted"]["graphs_judged"] == 1
        line = describe_ring(ring)
        assert f"predicted per tick {'stable' if tick_stable else 'UNSTABLE'} {tick_rate:.4g} 1/s" in line
        assert "critical N 8/9" in line


class _Sink:
    """Keeps what the live theory records."""

    def __init__(self):
        self.values, self.events = [], []

    def scalars(self, tick, t_s, values):
        self.values.append((tick, dict(values)))

    def event(self, tick, t_s, text, level="INFO"):
        self.events.append((tick, text, level))

    def boxes(self, *args, **kw):
        pass

    def ghosts(self, *args, **kw):
        pass


def test_a_switch_of_the_ring_graph_is_judged_again_recorded_and_the_last_verdict_is_the_last_graph_s():
    # 9 cars, unstable in single file; a Y range just below two spacings: as the wave grows, cars come to see
    # two cars ahead, the graph switches and seeing further makes the relative modes stable.
    scn = load_scenario(SCN / "consensus_ring_9.yaml", ["sensing.y.range_m=19.8"])
    sink = _Sink()
    ob = RingObserver(scn, sink)
    out = simulate(scn, observers=[ob])
    ring = ob.summary()["ring"]
    pred = ring["predicted"]
    assert out.status == "completed" and sum(out.collisions.values()) == 0
    assert ring["switches"] >= 2 and pred["initial"]["tick_stable"] is False and pred["live"]["tick_stable"] is True
    assert pred["graphs_judged"] + pred["cache_hits"] == ring["switches"] + 1
    assert pred["verdict_changes"] >= 1
    # ... but a car that follows two cars ahead pulls on both with g_y: at equal spacing the fleet is driven.
    assert pred["initial"]["speed_reference"]["holds"] is True and pred["live"]["speed_reference"]["holds"] is False
    assert ring["predicted_mean_accel_mps2"] > 0
    y = scn.laws.y
    last = ring_graph_stability(out.y_graph, out.layout.n_cars, y.b, y.k, scn.time.dt_s, scn.time.substeps,
                                layout=out.layout)
    assert pred["live"]["tick_stable"] is last.tick_stable and pred["live"]["stable"] is last.stable
    assert math.isclose(pred["live"]["tick_rate_per_s"], float(last.modes.tick_rate_per_s.max()), rel_tol=1e-9)
    # Recorded: the verdict at tick 0 and at every switch, an event at tick 0 and at every change of verdict.
    judged = [v for _, v in sink.values if "ring/predicted_tick_rate_per_s" in v]
    assert len(judged) == ring["switches"] + 1 and judged[0]["ring/predicted_stable"] == 0.0
    assert judged[-1]["ring/predicted_stable"] == 1.0
    texts = [t for _, t, _ in sink.events if t.startswith("ring theory:")]
    assert len(texts) == pred["verdict_changes"] + 1 and "UNSTABLE per tick" in texts[0]


def test_idm_rings_are_judged_by_their_linearisation_and_check_prints_it(capsys):
    from sandbox.cli import main

    for name, stable in (("sugiyama_ring", False), ("sugiyama_ring_stable", True)):
        scn = load_scenario(SCN / f"{name}.yaml", ["time.duration_s=10"])
        ring = run_scenario(scn).summary()["ring"]
        modes = idm_ring_modes(22, scn.road.ring_length_m, scn.car.length_m, idm_params(dict(scn.laws.y.params)),
                               scn.time.dt_s, scn.time.substeps)["modes"]
        assert ring["predicted_tick_stable"] is stable is modes.tick_stable
        assert ring["predicted_tick_rate_per_s"] == float(modes.tick_rate_per_s.max())
    assert main(["check", "--quick", str(SCN / "sugiyama_ring.yaml")]) == 0
    assert "predicted per tick UNSTABLE 0.02643 1/s" in capsys.readouterr().out
    # expect.ring bounds the predicted rate: a ring predicted to grow fails a bound that wants decay.
    assert main(["check", "--quick", "--set", "expect.quick.ring.predicted_tick_rate_per_s={max: 0}",
                 str(SCN / "sugiyama_ring.yaml")]) == 1
    assert "FAIL ring.predicted_tick_rate_per_s <= 0" in capsys.readouterr().out


def _view(y, vy, L=100.0, tick=0, last=True):
    n = len(y)
    st = WorldState(np.full(n, 1.5), np.asarray(y, float), np.zeros(n), np.asarray(vy, float))
    return SimpleNamespace(tick=tick, t_s=0.1 * tick, ids=np.arange(n), state=st, world=None, last=last,
                           new_contacts=(), contacts_begun={})


def test_gaps_and_near_misses_see_the_pair_across_the_seam():
    L = 100.0
    x, y = np.array([1.5, 1.5]), np.array([L - 3.0, 3.0])  # 6 m apart along the ring: a 1.5 m bumper gap
    assert GapTracker(1.8, 4.5)(x, y)[0] > 80
    assert math.isclose(RingGapTracker(1.8, 4.5, L)(x, y)[0], 1.5)
    scn = load_scenario(SCN / "consensus_ring_8.yaml")
    assert isinstance(ContactGuard.for_scenario(scn)._gaps, RingGapTracker)
    for ring, ttc in ((None, math.inf), (L, 0.3)):
        mon = NearMissMonitor(15.0, 1.8, 4.5, ring_length_m=ring)
        mon.on_tick(_view(y, [5.0, 0.0], L))  # the car behind the seam closes at 5 m/s: 1.5 m / 5 m/s
        out = mon.summary()["near_misses"]
        assert math.isclose(out["min_ttc_s"], ttc) if ring else out["min_ttc_s"] == math.inf
    assert out["min_ttc_at"]["cars"] == [0, 1] and out["min_ttc_at"]["y_m"] == 0.0  # the midpoint, at the seam


def test_a_stopped_car_reads_zero_not_the_never_reverse_rounding():
    scn = load_scenario(SCN / "sugiyama_ring.yaml")
    for vy, lowest in (([-6.9e-18, 3.0], 0.0), ([-0.1, 3.0], -0.1)):
        ob = RingObserver(scn, theory=False)
        ob.on_tick(_view([10.0, 100.0], vy, scn.road.ring_length_m))
        assert ob.summary()["ring"]["min_speed_mps"] == lowest


def test_laneless_run_counts_the_cars_graph_switches_on_a_ring_not_the_seam_crossings(capsys):
    from sandbox.cli import main

    assert main(["run", str(SCN / "consensus_ring_8.yaml"), "--no-record", "--duration", "30"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "graph switches:" in ln)
    crossings = int(line.split("; ")[1].split(" with seam")[0])
    assert line.strip().startswith("graph switches: Y 0 (the cars' graph;") and crossings > 0
