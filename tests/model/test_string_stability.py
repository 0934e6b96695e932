"""String stability, noise and saturation (sandbox/model/string_stability.py) against numerics.

The closed-form peak (S2) against a dense frequency sweep and the figures quoted for the paper's and a faster gain set; the
sampled transfer (S3) against a dense sweep and a direct simulation of one level driven by a
sinusoid; the Lyapunov noise spread against a long seeded Monte Carlo of the substepped map; the
saturation scale against a dense evaluation of the continuous solution and a direct iteration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from sandbox.model import string_stability as ss

PAPER = dict(b=0.4, k=0.001, W=1.0)
FAST = dict(b=1.2, k=0.4, W=2.0)


@pytest.mark.parametrize("gains,quoted", [(PAPER, 1.0056), (FAST, 1.094)])
def test_peak_matches_issue_and_dense_sweep(gains, quoted):
    g = ss.string_gain(**gains, levels=20)
    assert g.peak == pytest.approx(quoted, abs=5e-4)
    w = np.logspace(-6, 3, 400_000)
    sweep = np.abs(ss.transfer(w, **gains))
    assert g.peak == pytest.approx(sweep.max(), rel=1e-9)
    assert g.peak >= sweep.max()
    assert g.peak_rad_s == pytest.approx(w[np.argmax(sweep)], rel=1e-3)
    # ||T^n||_inf from the sweep of T^n itself
    assert g.amplification == pytest.approx((np.abs(ss.transfer(w, **gains) ** 20)).max(), rel=1e-8)


def test_lateral_law_uses_its_gains():
    # scenarios/paper_obstacle.yaml's lateral k_x = 0.004 with b_x = 0.4: less damped, larger peak
    assert ss.string_gain(0.4, 0.004, 1.0).peak > ss.string_gain(0.4, 0.001, 1.0).peak


@pytest.mark.parametrize("gains,dt,m", [(PAPER, 0.1, 1), (FAST, 0.1, 1), (FAST, 0.05, 4)])
def test_sampled_peak_against_sweep(gains, dt, m):
    g = ss.sampled_peak_gain(**gains, dt_s=dt, substeps=m)
    th = np.concatenate([np.pi * np.logspace(-8, 0, 300_000)])
    assert g.peak == pytest.approx(np.abs(ss.sampled_transfer(th, **gains, dt_s=dt, substeps=m)).max(), rel=1e-9)


def test_sampled_peak_tends_to_continuous():
    cont = ss.string_gain(**FAST).peak
    assert ss.sampled_peak_gain(**FAST, dt_s=1e-3, substeps=20).peak == pytest.approx(cont, rel=1e-3)


def test_sampled_transfer_by_direct_simulation():
    """Two levels behind a leader that moves sinusoidally at the peak frequency, under the
    sandbox's substepped integration: level 2's steady amplitude over level 1's is |T(e^{i w dt})|
    (both are double integrators under the same hold, the premise of (S3))."""
    b, k, W, dt, m = 1.2, 0.4, 2.0, 0.1, 2
    g = ss.sampled_peak_gain(b, k, W, dt, m)
    w, h, ticks = g.peak_rad_s, dt / m, 6000
    y, v = np.zeros(2), np.zeros(2)
    out = np.empty((ticks, 2))
    for t in range(ticks):
        y0, v0 = math.sin(w * t * dt), w * math.cos(w * t * dt)
        ahead_y, ahead_v = np.array([y0, y[0]]), np.array([v0, v[0]])
        a = -W * (k * (y - ahead_y) + b * (v - ahead_v))
        for _ in range(m):
            y, v = y + h * v, v + h * a
        out[t] = y
    ratio = np.abs(out[-2000:, 1]).max() / np.abs(out[-2000:, 0]).max()
    assert ratio == pytest.approx(g.peak, rel=2e-3)
    assert g.peak > ss.string_gain(b, k, W).peak  # the hold adds lag: a larger peak than (S1)


# -- noise ----------------------------------------------------------------------------


@pytest.mark.parametrize("m", [1, 3])
def test_noise_spread_against_monte_carlo(m):
    b, k, W, dt = 1.2, 0.4, 2.0, 0.1
    sp_m, sv_mps = 0.3, 0.1
    want = ss.noise_spread(b, k, W, dt, m, sp_m, sv_mps, weights=[1.0, 1.0])
    rng = np.random.default_rng(20261215)
    chains, ticks, burn = 400, 2500, 300
    h = dt / m
    e, ev = np.zeros(chains), np.zeros(chains)
    samples_e, samples_v = [], []
    for t in range(ticks):
        n_p = rng.normal(0, sp_m, (2, chains))  # one draw per neighbour and chain
        n_v = rng.normal(0, sv_mps, (2, chains))
        a = -(1.0 * (k * (e - n_p[0]) + b * (ev - n_v[0])) + 1.0 * (k * (e - n_p[1]) + b * (ev - n_v[1])))
        for _ in range(m):
            e, ev = e + h * ev, ev + h * a
        if t >= burn and t % 5 == 0:
            samples_e.append(e.copy())
            samples_v.append(ev.copy())
    assert np.std(samples_e) == pytest.approx(want.position_std_m, rel=0.03)
    assert np.std(samples_v) == pytest.approx(want.speed_std_mps, rel=0.03)


def test_formation_noise_single_car_and_chain():
    b, k, W, dt, m = 1.2, 0.4, 2.0, 0.1, 1
    one = ss.formation_noise_covariance(np.array([[W]]), b, k, dt, m, 0.2, 0.05)
    assert one == pytest.approx(ss.noise_spread(b, k, W, dt, m, 0.2, 0.05).covariance, rel=1e-10)
    # two levels: car 1 follows the leader, car 2 follows car 1; Monte Carlo of the pair
    L = np.array([[W, 0.0], [-W, W]])
    P = ss.formation_noise_covariance(L, b, k, dt, m, 0.2, 0.05)
    rng = np.random.default_rng(5)
    chains, ticks = 400, 2500
    x = np.zeros((2, chains))
    xv = np.zeros((2, chains))
    acc = []
    for t in range(ticks):
        npos = rng.normal(0, 0.2, (2, chains))
        nv = rng.normal(0, 0.05, (2, chains))
        sig = k * x + b * xv
        meas = np.vstack([np.zeros(chains), sig[0]]) + k * npos + b * nv  # what each car measures ahead
        a = -W * (sig - meas)
        x, xv = x + dt * xv, xv + dt * a
        if t > 300 and t % 5 == 0:
            acc.append(x.copy())
    acc = np.array(acc)
    assert acc[:, 0].std() == pytest.approx(math.sqrt(P[0, 0]), rel=0.03)
    assert acc[:, 1].std() == pytest.approx(math.sqrt(P[1, 1]), rel=0.03)
    assert P[1, 1] > P[0, 0]  # the spread grows down the string


# -- saturation --------------------------------------------------------------------------


def dense_command(G, C, x0, t_end, n):
    """|a(t)| = |C expm(G t) x0| on n + 1 points of [0, t_end], by exact steps expm(G dt) applied
    in blocks (no eigen-decomposition: valid for a repeated root too)."""
    E = sla.expm(G * (t_end / n))
    block = 1000
    pw = [np.eye(2)]
    for _ in range(block - 1):
        pw.append(E @ pw[-1])
    pw = np.array(pw)
    Eb = E @ pw[-1]
    x, out = np.asarray(x0, dtype=float), []
    for _ in range(n // block + 1):
        out.append(np.abs((pw @ x) @ C))
        x = Eb @ x
    return np.concatenate(out)


@pytest.mark.parametrize("gains", [PAPER, FAST, dict(b=0.5, k=0.0625, W=1.0),  # repeated root
                                   dict(b=0.2, k=0.5, W=1.0), dict(b=0.6, k=0.5, W=2.0)])  # underdamped
@pytest.mark.parametrize("x0", [(1.0, 0.0), (0.0, -1.0), (1.0, -0.5)])
def test_saturation_closed_form_against_dense_solution(gains, x0):
    b, k, W = gains["b"], gains["k"], gains["W"]
    G = np.array([[0.0, 1.0], [-W * k, -W * b]])
    C = -W * np.array([k, b])
    slowest = min(abs(np.linalg.eigvals(G).real))
    # a(0) = 0 as well: the peak is then at the first stationary point, not at t = 0
    for e0, ev0 in (x0, (b, -k)):
        peak = dense_command(G, C, (e0, ev0), 30.0 / slowest, 200_000).max()
        got = ss.saturation_scale(b, k, W, 2.0, e0, ev0)
        assert 2.0 / got == pytest.approx(peak, rel=1e-5)
        assert 2.0 / got >= peak * (1 - 1e-12)


def brute_peak(b, k, W, dt, m, e0, ev0, levels, ticks):
    h = dt / m
    x = np.full(levels, e0, dtype=float)
    v = np.full(levels, ev0, dtype=float)
    peak = 0.0
    for _ in range(ticks):
        ahead_x = np.concatenate([[0.0], x[:-1]])
        ahead_v = np.concatenate([[0.0], v[:-1]])
        a = -W * (k * (x - ahead_x) + b * (v - ahead_v))
        peak = max(peak, np.abs(a).max())
        for _ in range(m):
            x, v = x + h * v, v + h * a
    return peak


@pytest.mark.parametrize("levels", [1, 4])
@pytest.mark.parametrize("x0", [(1.0, 0.0), (0.3, -1.0), (1.2, -0.4)])
def test_saturation_sampled_against_direct_iteration(levels, x0):
    b, k, W, dt, m = 1.2, 0.4, 2.0, 0.1, 2
    got = ss.saturation_scale_sampled(b, k, W, dt, m, 3.0, *x0, levels=levels)
    assert 3.0 / got == pytest.approx(brute_peak(b, k, W, dt, m, *x0, levels, 3000), rel=1e-12)
    # at dt -> 0 the single level matches the continuous closed form
    if levels == 1:
        fine = ss.saturation_scale_sampled(b, k, W, 1e-3, 10, 3.0, *x0)
        assert fine == pytest.approx(ss.saturation_scale(b, k, W, 3.0, *x0), rel=2e-3)


def test_saturation_paper_gains_bounds():
    # a(0) = -W k e0 for a gap error, W b dv for a leader's speed step: 3 m/s^2 allows 3 km / 7.5 m/s
    assert ss.saturation_scale(**PAPER, a_max_mps2=3.0) == pytest.approx(3000.0)
    assert ss.saturation_scale(**PAPER, a_max_mps2=3.0, e0_m=0.0, ev0_mps=-1.0) == pytest.approx(7.5)
    assert ss.saturation_scale_sampled(**PAPER, dt_s=0.1, substeps=1, a_max_mps2=3.0,
                                       e0_m=0.0, ev0_mps=-1.0, levels=3) == pytest.approx(7.5)


def test_bounded_minimiser_is_scipys_to_the_last_bit():
    """The string gain's own bounded Brent search (no scipy.optimize at start-up) gives exactly what
    scipy.optimize.minimize_scalar(method="bounded") gives, on the sampled transfer and on a wavy function."""
    import scipy.optimize as so

    from sandbox.model.string_stability import _minimize_bounded, sampled_transfer

    rng = np.random.default_rng(0)
    for _ in range(40):
        b, k, W = rng.uniform(0.2, 2.0), rng.uniform(0.01, 0.5), rng.uniform(0.5, 2.0)
        lo, hi = sorted(rng.uniform(1e-6, 1.0, 2))
        for f, tol in ((lambda t: -abs(sampled_transfer(t, b, k, W, 0.05, 1)), 1e-14 * hi),
                       (lambda t: (t - 0.3) ** 2 + np.sin(5 * t), 1e-5)):
            ref = so.minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": tol})
            assert _minimize_bounded(f, lo, hi, xatol=tol) == (ref.x, ref.fun)
