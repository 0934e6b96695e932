"""IDM (model/idm.py): the closed-form partial derivatives against finite differences, and the
string-stability verdict (Wilson and Ward 2011) against a measured disturbance run along a convoy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sandbox.model.idm import IDM_DEFAULTS, equilibrium_gap_m, idm_accel, idm_linear_stability, idm_partials


def _f(s, dv, v, p):
    """IDM as f(s, Dv, v) with Dv = v_ahead - v (the closing speed is -Dv)."""
    return float(idm_accel(np.array([s]), np.array([v]), np.array([-dv]), p)[0])


@pytest.mark.parametrize("v, a", [(1.0, 0.73), (10.0, 0.73), (10.0, 3.0), (25.0, 1.5)])
def test_partials_match_central_differences(v, a):
    p = {**IDM_DEFAULTS, "a": a}
    s = equilibrium_gap_m(v, p)
    assert abs(_f(s, 0.0, v, p)) < 1e-12  # the equilibrium: no acceleration
    h = 1e-5
    fd = ((_f(s + h, 0, v, p) - _f(s - h, 0, v, p)) / (2 * h),
          (_f(s, h, v, p) - _f(s, -h, v, p)) / (2 * h),
          (_f(s, 0, v + h, p) - _f(s, 0, v - h, p)) / (2 * h))
    closed = idm_partials(s, v, p)
    np.testing.assert_allclose(closed, fd, rtol=1e-6, atol=1e-10)
    f_s, f_dv, f_v = closed
    assert f_s > 0 and f_dv > 0 and f_v < 0  # rational driving (Wilson and Ward's sign conventions)


def _convoy(n: int, v: float, params: dict, kick_mps: float, duration_s: float) -> str:
    """A single-file convoy of n cars at IDM's equilibrium spacing; the first car starts kick_mps slow."""
    p = {**IDM_DEFAULTS, **params}
    spacing = equilibrium_gap_m(v, p) + 4.5
    cars = "\n".join(f"  - {{id: {i + 2}, x_m: 2.0, y_m: {(n - 1 - i) * spacing:.6f}, vx_mps: 0, "
                     f"vy_mps: {v - (kick_mps if i == 0 else 0.0)}, x_f: 1}}" for i in range(n))
    prm = ", ".join(f"{k}: {val}" for k, val in params.items())
    return f"""
name: convoy
time: {{dt_s: 0.05, duration_s: {duration_s}, record_every: 100}}
road: {{width_m: 4, boundary: left}}
leader: {{speed_mps: {v}, y_m: {(n - 1) * spacing + spacing:.6f}}}
sensing:
  y: {{cone_deg: 60, range_m: {1.5 * spacing:.3f}}}
  x: {{cone_deg: 180, range_m: 3}}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {{b: 1.2, k: 0.36, g_m: {spacing:.6f}, model: idm, params: {{{prm}}}}}
  x: {{b: 1.2, k: 0.36, g_m: 2}}
cars:
{cars}
"""


def _energies(text: str) -> np.ndarray:
    """Per car (front to back), the L2 norm of its speed deviation from the leader's over the run."""
    import sandbox

    run = sandbox.Run(sandbox.load_scenario(text), theory=False)
    acc = np.zeros(run.state.ids.shape[0])
    v0 = run.state.leader_vy_mps
    while run.step():
        acc += (run.state.vy_mps - v0) ** 2
    assert run.summary()["collisions"]["car_car"] == 0
    return np.sqrt(acc)[np.argsort(run.state.ids)]


@pytest.mark.slow
@pytest.mark.parametrize("a, stable", [(0.73, False), (3.0, True)])
def test_string_stability_verdict_agrees_with_a_disturbance_run_along_a_convoy(a, stable):
    """Treiber's a = 0.73 at 10 m/s: the condition f_v^2 - 2 f_dv f_v - 2 f_s < 0 (unstable); a = 3: >= 0.
    Measured: the speed disturbance of the first car, as an L2 norm per car, grows along the convoy
    (unstable) or shrinks (stable); |G(iw)| <= 1 for all w is exactly 'the L2 norm never grows'."""
    s = idm_linear_stability(10.0, {"a": a}, 4.5)
    assert s.string_stable is stable and s.platoon_stable
    e = _energies(_convoy(12, 10.0, {"a": a}, 1.0, 400.0))
    followers = e[1:]  # car 1 carries the initial kick itself; the others are driven by the car ahead
    growth = followers[1:] / followers[:-1]
    if stable:  # damped from car to car, all the way back
        assert np.all(growth <= 1 + 1e-9), followers
    else:  # the fast part is filtered out first; what is left (slower than critical_omega) grows car to car
        assert np.all(growth[-4:] > 1), followers
        assert growth.max() <= s.max_gain * (1 + 1e-3)


def test_idm_runs_the_shipped_convoy_without_contacts():
    import sandbox

    out = sandbox.run_scenario("quick_convoy", law_y="idm", theory=True)
    summ = out.summary()
    assert out.status == "completed" and sum(summ["collisions"].values()) == 0
    assert summ["analysis"]["applies"] is False
    law = summ["law"]
    assert law["y"] == "idm" and math.isclose(law["target_spacing_m"], equilibrium_gap_m(10.0, IDM_DEFAULTS) + 4.5)
    assert law["spacing_error_m"] < 1e-3 and law["speed_error_mps"] < 1e-3
    assert law["idm"]["string_stable"] is False


def test_with_vehicle_classes_the_bumper_gap_uses_both_bodies_lengths():
    """A bus (10.3 m) behind a two-wheeler (1.8 m) behind the leader, IDM at 10 m/s: each settles at
    IDM's equilibrium bumper gap s_e, so the centre distances are s_e + (L_self + L_ahead) / 2 (the
    leader counts as long as its follower): 1.8 m for the two-wheeler, (10.3 + 1.8) / 2 for the bus."""
    import sandbox
    from sandbox.spec.vehicles import SHIPPED_CLASSES

    p = {**IDM_DEFAULTS, "a": 3.0}
    s_e = equilibrium_gap_m(10.0, p)
    text = """
name: idm_classes
time: {dt_s: 0.05, duration_s: 300, record_every: 100}
road: {width_m: 4, boundary: left}
leader: {speed_mps: 10.0, y_m: 80}
sensing:
  y: {cone_deg: 60, range_m: 60}
  x: {cone_deg: 180, range_m: 3}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 30, model: idm, params: {a: 3.0}}
  x: {b: 1.2, k: 0.36, g_m: 2}
cars:
  - {id: 2, x_m: 2.0, y_m: 50, vx_mps: 0, vy_mps: 10, x_f: 1, class: two_wheeler}
  - {id: 3, x_m: 2.0, y_m: 20, vx_mps: 0, vy_mps: 10, x_f: 1, class: bus}
"""
    run = sandbox.Run(sandbox.load_scenario(text))
    while run.step():
        pass
    st = run.state
    y = st.y_m[np.argsort(st.ids)]
    two, bus = (SHIPPED_CLASSES[c].length_m for c in ("two_wheeler", "bus"))
    np.testing.assert_allclose([st.leader_y_m - y[0], y[0] - y[1]],
                               [s_e + two, s_e + (bus + two) / 2], atol=1e-3)
    summary = run.summary()
    assert summary["collisions"]["car_car"] == 0
    # the law monitor's spacing error is against the same per-level targets, not s_e + car.length_m
    assert summary["law"]["spacing_error_m"] < 1e-3
    assert "per level" in summary["law"]["target_spacing_source"]
    np.testing.assert_allclose(summary["law"]["target_spacing_m_per_level"], [s_e + two, s_e + (bus + two) / 2])
    # and analyze gives the range of s_e + (L_i + L_j) / 2 over the classes present
    from sandbox.model.analysis import analyze_scenario
    from sandbox.run.tick import initial_state

    scn = sandbox.load_scenario(text)
    cls = analyze_scenario(scn, initial_state(scn, np.random.default_rng(0)))["law"]["idm"]["spacing_with_classes_m"]
    assert (cls["min"], cls["max"]) == pytest.approx((s_e + two, s_e + bus))


def test_nearest_ahead_matches_a_brute_force_search_single_file_or_not():
    """The nearest in-neighbour ahead, against a loop over each car's in-edges, on graphs with several
    in-neighbours per car and on single-file ones (one in-edge each: the path without a sort)."""
    from sandbox.model.idm import nearest_ahead

    rng = np.random.default_rng(5)
    for trial in range(60):
        n = int(rng.integers(1, 30))
        node_y = rng.normal(0, 10, n + 3)
        if trial % 2:  # single file: car i follows node i + 1 (some pointing backwards: not ahead)
            tgt = np.arange(n)
            src = np.minimum(np.arange(n) + 1, n + 2)
        else:
            m = int(rng.integers(0, 4 * n))
            src, tgt = rng.integers(0, n + 3, m), rng.integers(0, n, m)
        got = nearest_ahead(src, tgt, node_y, n)
        for i in range(n):
            ahead = [(node_y[s] - node_y[i], s) for s, t in zip(src, tgt) if t == i and node_y[s] > node_y[i]]
            assert got[i] == (min(ahead)[1] if ahead else -1)
