"""Delay margins (sandbox/model/delay.py) against independent numerics.

Continuous: the closed form is a root of the quasi-polynomial s^2 + mu (b s + k) e^{-s tau};
Newton on that quasi-polynomial from i w_c just inside/outside the margin lands left/right of the
axis; a direct fine-step Euler simulation with a delay buffer decays just inside and grows just
outside. Sampled: the polynomial (D4) against the eigenvalues of an independently built augmented
map, a full scan of d, and a direct iteration of the substepped map with a ring buffer.
Neighbour-only delay: the structural verdict on an acyclic graph against the numeric radius, and
the 4-car cycle of scenarios/cyclic_lateral_graph.yaml against a direct simulation.
"""

from __future__ import annotations

import cmath
import math
from collections import deque

import numpy as np
import pytest

from sandbox.model import delay
from sandbox.model.discrete import spectral_radius

PAPER = dict(b=0.4, k=0.001)
FAST = dict(b=1.2, k=0.4)

#: The X graph of scenarios/cyclic_lateral_graph.yaml (cars 2..5; B1 -> 2 carries 0.1 of car 2's W = 1).
CYCLE = np.array([[1.0, 0.0, 0.0, -0.9],
                  [-1.0, 1.0, 0.0, 0.0],
                  [0.0, -1.0, 1.0, 0.0],
                  [0.0, 0.0, -1.0, 1.0]])
CYCLE_GAINS = dict(b=0.4, k=0.05)  # the stable variant named in the scenario's description


def quasi(s, mu, b, k, tau):
    return s * s + mu * (b * s + k) * cmath.exp(-s * tau)


def newton_root(s, mu, b, k, tau, steps=60):
    for _ in range(steps):
        f = quasi(s, mu, b, k, tau)
        df = 2 * s + mu * cmath.exp(-s * tau) * (b - tau * (b * s + k))
        s = s - f / df
    assert abs(quasi(s, mu, b, k, tau)) < 1e-10
    return s


def simulate_delayed(mu, b, k, tau, t_end, h):
    """Explicit Euler of x'' = -mu (b x'(t - tau) + k x(t - tau)), history = the initial state."""
    lag = int(round(tau / h))
    x, v = 1.0 + 0j, 0.0 + 0j
    buf = deque([(x, v)] * lag, maxlen=lag) if lag else None
    n = int(t_end / h)
    amp = np.empty(n)
    for i in range(n):
        xo, vo = (buf[0] if lag else (x, v))
        a = -mu * (b * vo + k * xo)
        if lag:
            buf.append((x, v))
        x, v = x + h * v, v + h * a
        amp[i] = abs(x)
    return amp


@pytest.mark.parametrize("mu", [1.0, 2.0])
@pytest.mark.parametrize("gains", [PAPER, FAST])
def test_real_closed_form_is_the_crossing_root(mu, gains):
    b, k = gains["b"], gains["k"]
    m = delay.delay_margin([mu], b, k)
    w = m.crossover_rad_s
    assert w ** 4 == pytest.approx(mu * mu * (b * b * w * w + k * k), rel=1e-12)
    assert m.phase_margin_rad == pytest.approx(math.atan(b * w / k), rel=1e-12)
    assert abs(quasi(1j * w, mu, b, k, m.tau_max_s)) < 1e-10 * w * w
    # Newton from i w_c just inside / outside the margin
    inside = newton_root(1j * w, mu, b, k, 0.99 * m.tau_max_s)
    outside = newton_root(1j * w, mu, b, k, 1.01 * m.tau_max_s)
    assert inside.real < 0 < outside.real


@pytest.mark.parametrize("mu", [1 + 0.974j, 1 - 0.974j, 2 + 0.5j])
def test_complex_margin_is_a_root_and_newton_crosses(mu):
    b, k = CYCLE_GAINS["b"], CYCLE_GAINS["k"]
    tau = delay.delay_margin_s(mu, b, k)
    w = delay.crossover_rad_s(mu, b, k)
    s0 = min((1j * w, -1j * w), key=lambda s: abs(quasi(s, mu, b, k, tau)))
    assert abs(quasi(s0, mu, b, k, tau)) < 1e-10
    assert newton_root(s0, mu, b, k, 0.99 * tau).real < 0 < newton_root(s0, mu, b, k, 1.01 * tau).real


def test_margin_over_modes_is_the_smallest():
    mus = [1.0, 1 + 0.974j, 1 - 0.974j, 0.026, 1.974]
    each = [delay.delay_margin_s(z, **CYCLE_GAINS) for z in mus]
    assert delay.delay_margin(mus, **CYCLE_GAINS).tau_max_s == pytest.approx(min(each))
    # an unstable undelayed mode has no margin
    assert delay.delay_margin_s(-1.0, **FAST) == 0.0


@pytest.mark.parametrize("mu,gains,t_end,h", [
    (2.0, FAST, 120.0, 1e-3),
    (1.0, PAPER, 700.0, 5e-3),
    (1 - 0.974j, CYCLE_GAINS, 300.0, 2e-3),
])
def test_direct_simulation_decays_inside_grows_outside(mu, gains, t_end, h):
    tau = delay.delay_margin_s(mu, **gains)
    n = int(10.0 / h) * 3
    for f, grows in ((0.9, False), (1.1, True)):
        amp = simulate_delayed(mu, gains["b"], gains["k"], f * tau, t_end, h)
        late, early = amp[-n:].max(), amp[:n].max()
        assert (late > early) == grows, (f, early, late)


# -- sampled reaction delay ---------------------------------------------------------------


def augmented(mu, b, k, dt, m, d):
    """State (x_t, x_{t-1}, ..., x_{t-d}) with x = (e, e_v), built from the substep recursion."""
    h = dt / m
    # one tick from (x, a): apply m substeps q += h v, v += h a (columns: e, e_v, a)
    step = np.eye(2, 3)
    for _ in range(m):
        step = np.array([[1, h, 0], [0, 1, h]]) @ np.vstack([step, [0, 0, 1]])
    Ax, Ba = step[:, :2], step[:, 2]
    K = -mu * np.array([k, b])
    size = 2 * (d + 1)
    M = np.zeros((size, size), dtype=complex)
    M[:2, :2] = Ax
    M[:2, 2 * d:2 * d + 2] += np.outer(Ba, K)
    for j in range(d):
        M[2 * (j + 1):2 * (j + 2), 2 * j:2 * (j + 1)] = np.eye(2)
    return M


@pytest.mark.parametrize("mu", [2.0, 1 + 0.974j])
@pytest.mark.parametrize("m", [1, 4])
def test_sampled_polynomial_matches_augmented_map(mu, m):
    b, k, dt = 1.2, 0.4, 0.1
    for d in (0, 1, 3, 6):
        want = np.abs(np.linalg.eigvals(augmented(mu, b, k, dt, m, d))).max()
        assert delay.delayed_radius([mu], b, k, dt, m, d) == pytest.approx(want, rel=1e-9)
    assert delay.delayed_radius([mu], b, k, dt, m, 0) == pytest.approx(spectral_radius([mu], b, k, dt, m))


@pytest.mark.parametrize("gains,dt,m", [(PAPER, 0.1, 1), (FAST, 0.1, 1), (FAST, 0.05, 5)])
def test_sampled_margin_full_scan(gains, dt, m):
    got = delay.sampled_delay_margin([1.0, 2.0], **gains, dt_s=dt, substeps=m)
    radii = [delay.delayed_radius([1.0, 2.0], **gains, dt_s=dt, substeps=m, d=d)
             for d in range(got.max_stable_ticks + 6)]
    stable = [r < 1 for r in radii]
    assert all(stable[:got.max_stable_ticks + 1]) and not any(stable[got.max_stable_ticks + 1:])
    assert got.radius_at_max == pytest.approx(radii[got.max_stable_ticks])


def iterate_delayed(mu, b, k, dt, m, d, ticks):
    """The sandbox's tick with a ring buffer of d ticks: command from the snapshot d ticks ago,
    held over m explicit substeps (q += h v, then v += h a)."""
    h = dt / m
    e, ev = 1.0, 0.0
    ring = deque([(e, ev)] * (d + 1), maxlen=d + 1)
    out = np.empty(ticks)
    for t in range(ticks):
        ring.append((e, ev))
        eo, evo = ring[0]
        a = -mu * (k * eo + b * evo)
        for _ in range(m):
            e, ev = e + h * ev, ev + h * a
        out[t] = math.hypot(e, ev)
    return out


@pytest.mark.parametrize("gains,dt,m,ticks", [(FAST, 0.1, 2, 4000), (PAPER, 0.1, 1, 30000)])
def test_sampled_margin_direct_iteration(gains, dt, m, ticks):
    mu = 1.0
    got = delay.sampled_delay_margin([mu], **gains, dt_s=dt, substeps=m)
    d = got.max_stable_ticks
    for dd, grows in ((d, False), (d + 1, True)):
        amp = iterate_delayed(mu, gains["b"], gains["k"], dt, m, dd, ticks)
        w = ticks // 10
        assert (amp[-w:].max() > amp[:w].max()) == grows, dd


def test_sampled_margin_tends_to_continuous():
    b, k, mu = 1.2, 0.4, 2.0
    tau = delay.delay_margin_s(mu, b, k)
    gaps = []
    for dt in (0.02, 0.01, 0.005):
        got = delay.sampled_delay_margin([mu], b, k, dt, 10)
        # the hold adds about dt/2 of lag
        assert tau - 2 * dt <= got.max_stable_s <= tau
        gaps.append(tau - got.max_stable_s)
    assert gaps[-1] < gaps[0]


def test_sampled_margin_unstable_without_delay():
    got = delay.sampled_delay_margin([1.0], b=0.01, k=0.5, dt_s=0.1, substeps=1)
    assert got.max_stable_ticks == -1 and got.radius_past_max >= 1


# -- neighbour-only delay ------------------------------------------------------------------


def iterate_neighbour_delayed(L, b, k, dt, m, d, ticks, seed=3, dr=0):
    """A formation whose cars see the neighbours' (e, e_v) from dr + d ticks ago, their own from dr."""
    D = np.diag(np.diag(L))
    N = D - L
    rng = np.random.default_rng(seed)
    e, ev = rng.normal(size=L.shape[0]), rng.normal(size=L.shape[0])
    ring = deque([(e.copy(), ev.copy())] * (dr + d + 1), maxlen=dr + d + 1)
    h = dt / m
    out = np.empty(ticks)
    for t in range(ticks):
        ring.append((e.copy(), ev.copy()))
        eo, evo = ring[0]
        es, evs = ring[-1 - dr]
        a = -k * (D @ es - N @ eo) - b * (D @ evs - N @ evo)
        for _ in range(m):
            e, ev = e + h * ev, ev + h * a
        out[t] = np.abs(np.concatenate([e, ev])).max()
    return out


def test_acyclic_neighbour_delay_keeps_the_spectrum():
    # 3 levels, a car of level l+1 follows the two of level l (weights 0.5 + 0.5 = W = 1)
    L = np.eye(6)
    for i in range(2, 6):
        lvl = i // 2
        L[i, 2 * (lvl - 1)] = L[i, 2 * (lvl - 1) + 1] = -0.5
    b, k, dt = 1.2, 0.4, 0.1
    v = delay.neighbour_delay_verdict(L, b, k, dt, 1, 12)
    assert v.acyclic and v.stable and "does not change stability" in v.reason
    assert v.spectral_radius == pytest.approx(spectral_radius([1.0], b, k, dt, 1))
    # the numeric radius of the delayed map agrees with the structure, to the scatter of eigvals
    # around the defective eigenvalue (every diagonal entry is W: a Jordan block, FACTS.md)
    for d in (3, 12):
        assert delay.neighbour_delayed_radius(L, b, k, dt, 1, d) == pytest.approx(v.undelayed_radius, abs=1e-4)
    assert delay.neighbour_delay_margin_ticks(L, b, k, dt, 1) == math.inf


def test_neighbour_map_without_delay_is_the_tick_map():
    b, k, dt = CYCLE_GAINS["b"], CYCLE_GAINS["k"], 0.1
    mu = np.linalg.eigvals(CYCLE)
    assert delay.neighbour_delayed_radius(CYCLE, b, k, dt, 2, 0) == pytest.approx(spectral_radius(mu, b, k, dt, 2))


def test_cyclic_neighbour_delay_is_computed_and_matches_simulation():
    b, k, dt, m = CYCLE_GAINS["b"], CYCLE_GAINS["k"], 0.1, 1
    d = delay.neighbour_delay_margin_ticks(CYCLE, b, k, dt, m, max_ticks=80)
    assert 0 <= d < 80
    v = delay.neighbour_delay_verdict(CYCLE, b, k, dt, m, d + 1)
    assert not v.acyclic and not v.stable and "numerically" in v.reason
    # the per-tick growth of the simulated envelope is the computed radius (the dominant mode
    # once the others have decayed), below 1 at d and above 1 at d + 1
    ticks, w = 30000, 600
    for dd in (d, d + 1):
        amp = iterate_neighbour_delayed(CYCLE, b, k, dt, m, dd, ticks)
        rate = (amp[-w:].max() / amp[ticks // 2 - w:ticks // 2].max()) ** (1 / (ticks - ticks // 2))
        assert rate == pytest.approx(delay.neighbour_delayed_radius(CYCLE, b, k, dt, m, dd), abs=2e-5), dd
        assert (rate > 1) == (dd == d + 1)


def test_both_delays_on_a_cyclic_graph_are_computed_and_match_simulation():
    """A reaction delay and a neighbour-only delay together on the cyclic lateral graph: the radius
    of the delayed map (dimension n (d_r + d_s + 2)) is the simulated envelope's growth per tick, and
    one car with a reaction delay alone gives (D4)'s roots."""
    b, k, dt, m = CYCLE_GAINS["b"], CYCLE_GAINS["k"], 0.1, 1
    mu = np.linalg.eigvals(CYCLE)
    assert np.abs(np.linalg.eigvals(delay.delayed_map([[2.0]], b, k, dt, 3, 7, 0))).max() == pytest.approx(
        delay.delayed_radius([2.0], b, k, dt, 3, 7), rel=1e-9)
    # at the neighbour-only margin d_s, one tick of reaction delay on top (far inside the reaction
    # delay's own margin) tips the formation over: the sources are then d_s + 1 ticks old
    ds = delay.neighbour_delay_margin_ticks(CYCLE, b, k, dt, m, max_ticks=80)
    assert delay.sampled_delay_margin(mu, b, k, dt, m).max_stable_ticks >= 1
    ticks, w = 20000, 600
    for dr, stable in ((0, True), (1, False)):
        got = delay.delayed_stability(mu, False, CYCLE, b, k, dt, m, dr, ds)
        assert got.computed and got.stable is stable, got.detail
        amp = iterate_neighbour_delayed(CYCLE, b, k, dt, m, ds, ticks, dr=dr)
        rate = (amp[-w:].max() / amp[ticks // 2 - w:ticks // 2].max()) ** (1 / (ticks - ticks // 2))
        assert rate == pytest.approx(got.spectral_radius, abs=2e-5), dr
        assert bool(rate < 1) is stable

    # a delayed map too large for a dense eigen-solve at every switch is not computed, and says why
    big = delay.delayed_stability(mu, False, CYCLE, b, k, dt, m, 100, 100)
    assert not big.computed and big.stable is None and "808 > 600 dimensions" in big.detail


def test_a_tick_map_at_the_unit_circle_keeps_no_delay_and_does_not_raise():
    """k = 1e-300 (scripts/fuzz.py --seed 12, case 4667: `laneless analyze` raised ValueError): the undelayed
    tick map's roots are 1 - 1e-15 inside the circle while the crossing count finds d = 0 already unstable;
    the margin is then -1 (no delay kept), as when the roots are outside, not a radius at d = -1."""
    import numpy as np

    from sandbox.model.delay import sampled_delay_margin

    for mus in ([1.0], [0.5, 1.0]):
        m = sampled_delay_margin(mus, 0.4, 1e-300, 0.1, 1)
        # (the undelayed map's double root at z = 1, computed independently: z^2 - 2z + 1 + O(k))
        r0 = max(abs(np.roots([1.0, -2.0 + mu * 0.4 * 0.1, 1.0 - mu * 0.4 * 0.1])).max() for mu in mus)
        assert r0 == pytest.approx(1.0, abs=1e-12)
        assert m.max_stable_ticks == -1 and np.isnan(m.max_stable_s) and m.radius_past_max == pytest.approx(r0)
