"""The ring road's theory (sandbox/model/ring.py) against matrices built here from first principles.

Every reference below is built in this file: the circulant Laplacian, the continuous 2N x 2N block
matrix, the per-tick map written from the integrator's update rule (the command held over the tick,
each pymunk step ``q += h v`` then ``v += h a``: FACTS.md, "Integration order"), and IDM's linearised
ring with partial derivatives by finite differences of the law itself.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from sandbox.model import ring as R
from sandbox.model.discrete import discrete_stability
from sandbox.model.graphs import Graph
from sandbox.model.idm import idm_accel, idm_params

PAPER = (0.4, 0.001)
FAST = (1.2, 0.4)


def laplacian(n: int, W: float) -> np.ndarray:
    """Car i follows car i+1 with weight W; car n-1 follows car 0 across the seam."""
    L = np.zeros((n, n))
    for i in range(n):
        L[i, i] += W
        L[i, (i + 1) % n] -= W
    return L


def relative_basis(n: int) -> np.ndarray:
    """Orthonormal basis of the vectors summing to 0 (the complement of the common motion), 2n x 2(n-1)."""
    q, _ = np.linalg.qr(np.eye(n) - 1.0 / n)
    Q = q[:, : n - 1]
    Z = np.zeros_like(Q)
    return np.block([[Q, Z], [Z, Q]])


def continuous_rate(n: int, b: float, k: float, W: float = 1.0) -> float:
    L = laplacian(n, W)
    G = np.block([[np.zeros((n, n)), np.eye(n)], [-k * L, -b * L]])
    B = relative_basis(n)
    return float(np.linalg.eigvals(B.T @ G @ B).real.max())


def tick(y, v, accel, dt: float, m: int):
    """One control period as the sandbox runs it: the command from the snapshot, m pymunk steps of dt/m."""
    a = accel(y, v)
    h = dt / m
    for _ in range(m):
        y = y + h * v
        v = v + h * a
    return y, v


def tick_matrix(n: int, accel, dt: float, m: int) -> np.ndarray:
    """The per-tick map on (y, v), column by column from :func:`tick` (it is linear)."""
    M = np.zeros((2 * n, 2 * n))
    for c in range(2 * n):
        e = np.zeros(2 * n)
        e[c] = 1.0
        y, v = tick(e[:n], e[n:], accel, dt, m)
        M[:, c] = np.concatenate((y, v))
    return M


def tick_rate(n: int, b: float, k: float, dt: float = 0.1, m: int = 1, W: float = 1.0) -> float:
    L = laplacian(n, W)
    M = tick_matrix(n, lambda y, v: -k * L @ y - b * L @ v, dt, m)
    B = relative_basis(n)
    return math.log(float(np.abs(np.linalg.eigvals(B.T @ M @ B)).max())) / dt


def test_eigenvalues_closed_form():
    for n, W in ((5, 0.7), (12, 1.0), (13, 2.5)):
        direct = np.linalg.eigvals(laplacian(n, W))
        closed = R.ring_eigenvalues(n, W)
        assert closed[0] == 0
        for z in closed:  # every closed-form eigenvalue is one of the matrix's, and vice versa
            assert np.abs(direct - z).min() < 1e-9
        for z in direct:
            assert np.abs(closed - z).min() < 1e-9
        assert np.allclose(R.ring_laplacian(n, W), laplacian(n, W))


def test_ren_atkins_reduces_to_cot():
    """max_j Im(mu)^2 / (Re(mu) |mu|^2) over j != 0 equals cot^2(pi/N) / (2W)."""
    for n, W in ((3, 1.0), (9, 0.5), (57, 1.0)):
        mu = R.ring_eigenvalues(n, W)[1:]
        need = (mu.imag ** 2 / (mu.real * np.abs(mu) ** 2)).max()
        assert need == pytest.approx(1 / math.tan(math.pi / n) ** 2 / (2 * W), rel=1e-9)
        assert R.ren_atkins_bound(n, W) == pytest.approx(need, rel=1e-9)


def test_continuous_boundary_from_the_block_matrix():
    assert continuous_rate(8, *FAST) < 0 < continuous_rate(9, *FAST)
    assert continuous_rate(56, *PAPER) < 0 < continuous_rate(57, *PAPER)
    assert R.critical_cars_continuous(*FAST)[0] == 8
    assert R.critical_cars_continuous(*PAPER)[0] == 56
    for n in (8, 9, 45, 70):
        m = R.ring_consensus_modes(n, *PAPER, 1.0, 0.1, 1)
        assert m.continuous_rate_per_s.max() == pytest.approx(continuous_rate(n, *PAPER), rel=1e-6)


def test_per_tick_boundary_from_the_integrator_update_rule():
    assert tick_rate(8, *FAST) < 0 < tick_rate(9, *FAST)
    assert tick_rate(55, *PAPER) < 0 < tick_rate(56, *PAPER)  # one car fewer than the continuous 56
    assert R.critical_cars_per_tick(*FAST, 1.0, 0.1, 1)["largest_stable"] == 8
    c = R.critical_cars_per_tick(*PAPER, 1.0, 0.1, 1)
    assert (c["largest_stable"], c["first_unstable"]) == (55, 56)
    # The per-mode rates at the paper's gains: the module against the map built here.
    for n, expect in ((45, -1.2395e-3), (70, 9.3846e-4)):
        mine = R.ring_consensus_modes(n, *PAPER, 1.0, 0.1, 1).tick_rate_per_s.max()
        assert mine == pytest.approx(tick_rate(n, *PAPER), rel=1e-6)
        assert mine == pytest.approx(expect, rel=1e-3)
    # Substeps: the same against the map with m = 3.
    assert R.ring_consensus_modes(9, *FAST, 1.0, 0.1, 3).tick_rate_per_s.max() == pytest.approx(
        tick_rate(9, *FAST, 0.1, 3), rel=1e-6)
    # The consensus mode's double eigenvalue 1 is there (a Jordan block: translation and common speed).
    L = laplacian(8, 1.0)
    z = np.linalg.eigvals(tick_matrix(8, lambda y, v: -0.4 * L @ y - 1.2 * L @ v, 0.1, 1))
    assert np.sum(np.abs(z - 1) < 1e-6) == 2


def test_a_stable_ring_is_reported_stable():
    n, (b, k) = 8, FAST
    g = Graph(src=(np.arange(n) + 1) % n, tgt=np.arange(n), w=np.ones(n))
    st = R.ring_graph_stability(g, n, b, k, 0.1, 1)
    assert st.stable and st.tick_stable and st.spectrum.strongly_connected and st.spectrum.root_components == 1
    assert st.modes.mu.size == n - 1
    # Before: the per-tick analysis over every eigenvalue (mu = 0 included) calls the same ring unstable.
    assert not discrete_stability(np.linalg.eigvals(laplacian(n, 1.0)), b, k, 0.1, 1).stable
    # 9 cars: unstable, and said so.
    g9 = Graph(src=(np.arange(9) + 1) % 9, tgt=np.arange(9), w=np.ones(9))
    assert not R.ring_graph_stability(g9, 9, b, k, 0.1, 1).tick_stable
    # Two rings that do not hear each other: a second zero eigenvalue, not stable, and why.
    two = np.block([[laplacian(4, 1.0), np.zeros((4, 4))], [np.zeros((4, 4)), laplacian(4, 1.0)]])
    st2 = R.ring_graph_stability(two, 8, b, k, 0.1, 1)
    assert st2.spectrum.root_components == 2 and not st2.stable and not st2.tick_stable
    assert "not strongly connected" in st2.spectrum.detail


def _partials_fd(s: float, v: float, p: dict) -> tuple[float, float, float]:
    """(f_s, f_Dv, f_v) of IDM by central differences of the law (Dv = v_ahead - v = -closing speed)."""
    h = 1e-5
    f = lambda s_, dv_, v_: float(idm_accel(s_, v_, -dv_, p))  # noqa: E731
    return ((f(s + h, 0, v) - f(s - h, 0, v)) / (2 * h), (f(s, h, v) - f(s, -h, v)) / (2 * h),
            (f(s, 0, v + h) - f(s, 0, v - h)) / (2 * h))


#: Sugiyama's ring (22 cars, 230 m, 4.5 m bodies): IDM with v0 15 m/s, T 1 s, s0 2 m, b 1.67 m/s^2 and two a.
SUGIYAMA = {"unstable": {"v0": 15.0, "T": 1.0, "s0": 2.0, "a": 1.0}, "stable": {"v0": 15.0, "T": 1.0, "s0": 2.0,
                                                                                  "a": 3.0}}


@pytest.mark.parametrize("which", ["stable", "unstable"])
def test_idm_ring_against_the_linearised_ring(which):
    n, length, car = 22, 230.0, 4.5
    p = idm_params(SUGIYAMA[which])
    r = R.idm_ring_modes(n, length, car, p, 0.1, 1)
    s, v = r["gap_m"], r["v_e_mps"]
    assert s == pytest.approx(length / n - car)
    assert abs(float(idm_accel(s, v, 0.0, p))) < 1e-9  # the equilibrium holds the gap
    fs, fdv, fv = _partials_fd(s, v, p)
    assert (r["f_s"], r["f_dv"], r["f_v"]) == pytest.approx((fs, fdv, fv), rel=1e-5)
    # a_n = f_s (e_{n+1} - e_n) + f_Dv (w_{n+1} - w_n) + f_v w_n, on the whole ring.
    D = -laplacian(n, 1.0)  # (D e)_n = e_{n+1} - e_n
    J = np.block([[np.zeros((n, n)), np.eye(n)], [fs * D, fdv * D + fv * np.eye(n)]])
    lam = np.linalg.eigvals(J)
    lam = np.delete(lam, np.argmin(np.abs(lam)))  # the translation: exactly one zero
    assert r["modes"].continuous_rate_per_s.max() == pytest.approx(lam.real.max(), rel=1e-4, abs=1e-7)
    M = tick_matrix(n, lambda e, w: fs * D @ e + fdv * D @ w + fv * w, 0.1, 1)
    z = np.abs(np.linalg.eigvals(M))
    z = np.delete(z, np.argmin(np.abs(z - 1)))  # the translation's eigenvalue 1
    direct = math.log(z.max()) / 0.1
    assert r["modes"].tick_rate_per_s.max() == pytest.approx(direct, rel=1e-4, abs=1e-7)
    assert (direct < 0) == (which == "stable") == r["modes"].tick_stable == r["modes"].continuous_stable


def test_idm_finite_ring_stable_where_the_string_condition_fails():
    """Only the discrete wave numbers 2 pi j / N count: a short ring can be stable although long waves grow."""
    p = {"v0": 8.33, "T": 0.5, "a": 0.73}
    r = R.idm_ring_modes(22, 230.0, 4.5, p)
    assert r["string_condition"] < 0 and r["modes"].continuous_stable
    crit = R.idm_ring_critical_cars(230.0 / 22, 4.5, p)
    assert crit is not None and crit > 22
    assert not R.idm_ring_modes(crit, crit * 230.0 / 22, 4.5, p)["modes"].continuous_stable


def _ring_scenario(n: int, *, model: str = "consensus", b: float = 1.2, k: float = 0.4, params=()):
    from sandbox.io.catalog import locate
    from sandbox.io.scenario import load_scenario

    base = load_scenario(locate("paper_steady"))
    g = base.laws.y.g_m
    road = SimpleNamespace(shape="ring", length_m=n * g / base.laws.W, width_m=base.road.width_m,
                           boundary=base.road.boundary, left=(), right=())
    y = replace(base.laws.y, b=b, k=k, model=model, params=tuple(params))
    return replace(base, road=road, laws=replace(base.laws, y=y),
                   formation=replace(base.formation, levels=n, per_level=1, x_f=((1.0,),) * n))


def test_analyze_reports_a_ring(monkeypatch, capsys):
    import sandbox.io.scenario as io_scenario
    from sandbox.cli import main

    rings = {n: _ring_scenario(n) for n in (8, 9)}
    idm = _ring_scenario(22, model="idm", params=SUGIYAMA["unstable"].items())
    for n, stable in ((8, True), (9, False)):
        monkeypatch.setattr(io_scenario, "load_scenario", lambda *a, n=n, **kw: rings[n])
        assert main(["analyze", "paper_steady", "--json"]) == 0
        c = json.loads(capsys.readouterr().out)["ring"]["consensus"]
        assert c["continuous"]["stable"] is stable and c["per_tick"]["stable"] is stable
        assert (c["continuous"]["largest_stable_cars"], c["per_tick"]["largest_stable_cars"]) == (8, 8)
        assert c["speed_reference"]["holds"]
    assert main(["analyze", "paper_steady"]) == 0
    text = capsys.readouterr().out
    assert "continuous 8 stable / 9 unstable" in text and "per tick 8 stable / 9 unstable" in text
    idm = replace(idm, road=SimpleNamespace(**{**vars(idm.road), "length_m": 230.0}))
    monkeypatch.setattr(io_scenario, "load_scenario", lambda *a, **kw: idm)
    assert main(["analyze", "paper_steady", "--json"]) == 0
    i = json.loads(capsys.readouterr().out)["ring"]["idm"]
    assert i["continuous"]["stable"] is False and i["per_tick"]["stable"] is False
    assert i["gap_m"] == pytest.approx(230 / 22 - 4.5)


def test_the_axis_analysis_takes_out_the_consensus_mode_of_a_ring():
    """analyse_axis (what analyze and the live monitor's fallback call) on a sensed ring graph."""
    from sandbox.model.analysis import analyse_axis
    from sandbox.model.graphs import NodeLayout

    n, (b, k) = 8, FAST
    g = Graph(src=(np.arange(n) + 1) % n, tgt=np.arange(n), w=np.ones(n))
    kw = dict(k=k, b=b, W=1.0, levels=np.ones(n, dtype=np.int64), dt_s=0.1, substeps=1)
    before = analyse_axis("y", g, NodeLayout(n), np.arange(1, n + 1), **kw)
    assert not before.stable and not before.discrete.stable  # mu = 0 counted as a mode
    ring = analyse_axis("y", g, NodeLayout(n), np.arange(1, n + 1), leaderless=True, **kw)
    assert ring.stable and ring.discrete.stable and ring.laplacian_eigenvalues.size == n - 1
    assert ring.discrete.rate_per_s == pytest.approx(R.ring_consensus_modes(n, b, k, 1.0, 0.1, 1).tick_rate_per_s.max())
    g9 = Graph(src=(np.arange(9) + 1) % 9, tgt=np.arange(9), w=np.ones(9))
    kw["levels"] = np.ones(9, dtype=np.int64)
    assert not analyse_axis("y", g9, NodeLayout(9), np.arange(1, 10), leaderless=True, **kw).discrete.stable


def test_a_ring_whose_cars_see_two_ahead():
    """When the Y range reaches two cars ahead, the graph is another circulant: its own boundary (12 / 13 per tick
    at 1.2, 0.4), checked against the per-tick map of the Laplacian built here."""
    b, k = FAST

    def two_ahead(n):
        L = np.eye(n)
        for i in range(n):
            L[i, (i + 1) % n] -= 0.5
            L[i, (i + 2) % n] -= 0.5
        return L

    for n, stable in ((12, True), (13, False)):
        L = two_ahead(n)
        M = tick_matrix(n, lambda y, v, L=L: -k * L @ y - b * L @ v, 0.1, 1)
        B = relative_basis(n)
        assert bool(np.abs(np.linalg.eigvals(B.T @ M @ B)).max() < 1) == stable
        assert np.allclose(R.ring_laplacian(n, 1.0, [0.5, 0.5]), L)
    laws = SimpleNamespace(W=1.0, split="equal", y=SimpleNamespace(model="consensus", b=b, k=k, g_m=50.0, params=()))
    assert R.ring_report(12, 600.0, 4.5, laws, 0.1, 1, y_range_m=90.0)["consensus"]["per_tick"][
        "largest_stable_cars"] == 8  # the range holds one car: the single file
    two = R.ring_report(12, 600.0, 4.5, laws, 0.1, 1, y_range_m=120.0)["consensus"]
    assert two["ahead_weights"] == [0.5, 0.5] and two["per_tick"]["stable"]
    assert (two["per_tick"]["largest_stable_cars"], two["per_tick"]["first_unstable_cars"]) == (12, 13)
    assert R.ahead_weights(120.0, 50.0, 12, 1.0, "inverse_distance") == pytest.approx([2 / 3, 1 / 3])
    assert R.ahead_weights(40.0, 50.0, 12).size == 0
    assert "no car sees the car ahead" in R.ring_report(12, 600.0, 4.5, laws, 0.1, 1, y_range_m=40.0)["consensus"][
        "error"]


def test_ghost_nodes_are_their_cars():
    """A sensed ring graph whose edges across the seam come from ghost nodes (copies of a car one length
    ahead, as the ring road's sensing builds them) is the cars' own ring once the ghosts are mapped."""
    n, (b, k) = 8, FAST
    layout = SimpleNamespace(ghosts=range(20, 20 + 2 * n))  # ghosts ahead 20..27, behind 28..35
    src = np.arange(1, n + 1)
    src[-1] = 20 + 0  # car 7 follows car 0's ghost one length ahead
    g = Graph(src=src, tgt=np.arange(n), w=np.ones(n))
    st = R.ring_graph_stability(g, n, b, k, 0.1, 1, layout=layout)
    assert st.spectrum.strongly_connected and st.stable and st.tick_stable
    with pytest.raises(ValueError, match="rows do not sum to 0"):
        R.leaderless_spectrum(laplacian(n, 1.0) + np.diag([1.0] + [0.0] * (n - 1)))  # in-weight from a leader
