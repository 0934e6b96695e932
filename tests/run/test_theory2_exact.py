"""The theory monitors' shortcuts (issue 26, second theory pass) give the very values of the general code.

Each shortcut is checked bit for bit against the general code it replaces, written out here, on random
inputs that take the shortcut and the general path: the ideal twin's per-tick map (its sigma written
slice by slice, its Laplacian product in place) with and without delays, the twin's largest gap, the
``law.*`` figures of a consensus run (:func:`sandbox.model.metrics.spacing_speed_errors` against
:func:`sandbox.model.metrics.theory_errors`), and the string monitor's level means and uniform-g_y test.
"""

from __future__ import annotations

from collections import deque
from types import SimpleNamespace

import numpy as np

from sandbox.model.graphs import Graph
from sandbox.model.ideal import AxisTwin, IdealTwin
from sandbox.model.laws import neighbour_delayed_laplacian_apply
from sandbox.model.metrics import spacing_speed_errors, theory_errors
from sandbox.run.string_monitor import StringStabilityObserver


def _step_general(ax: AxisTwin, g: Graph, q_nodes, p_nodes, h) -> np.ndarray:
    """The held-command map as written before the shortcut (node-long sigma, then the cars' overwritten)."""
    n, k, b = ax.n, ax.k, ax.b
    dt, m = ax.dt, ax.substeps
    c = dt * dt * (m - 1) / (2 * m)
    q, p = ax.z[:n], ax.z[n:]
    u = k * np.asarray(q_nodes, dtype=float) + b * np.asarray(p_nodes, dtype=float)
    u[:n] = k * q + b * p
    hist = ax._sigma
    if hist is None:
        lap = np.bincount(g.tgt, weights=g.w * (u.take(g.tgt) - u.take(g.src)), minlength=n)
        a = k * h - lap
    else:
        if not hist:
            hist.extend([u] * hist.maxlen)
        else:
            hist.append(u)
        own = hist[-1 - ax.reaction_ticks]
        a = -neighbour_delayed_laplacian_apply(g, own, hist[0], n) + k * h
    z = np.empty(2 * n)
    zq, zp = z[:n], z[n:]
    np.multiply(p, dt, out=zq)
    np.add(q, zq, out=zq)
    zq += c * a
    np.multiply(a, dt, out=zp)
    np.add(p, zp, out=zp)
    return z


def _random_graph(rng, n: int, n_nodes: int) -> Graph:
    m = int(rng.integers(0, 4 * n + 1))
    tgt = rng.integers(0, n, m)
    src = rng.integers(0, n_nodes, m)
    w = rng.uniform(0.05, 2.0, m) * rng.choice([1.0, 1.0, -1.0], m)
    return Graph(src.astype(np.int64), tgt.astype(np.int64), w)


def test_twin_step_equals_the_general_map_bit_for_bit():
    rng = np.random.default_rng(26)
    for trial in range(300):
        n = int(rng.integers(1, 60))
        n_nodes = n + int(rng.integers(0, 3 * n + 2))
        delays = (0, 0) if trial % 3 else (int(rng.integers(0, 3)), int(rng.integers(0, 3)))
        q0, p0 = rng.normal(0, 50, n), rng.normal(0, 3, n)
        args = (float(rng.uniform(0.1, 3)), float(rng.uniform(0.1, 3)), 0.1, int(rng.integers(1, 12)), 0, *delays)
        fast, ref = AxisTwin(q0, p0, *args), AxisTwin(q0, p0, *args)
        assert not fast.exact
        for _ in range(4):
            g = _random_graph(rng, n, n_nodes)
            qn, pn = rng.normal(0, 50, n_nodes), rng.normal(0, 3, n_nodes)
            if trial % 7 == 0:
                qn[rng.integers(0, n_nodes)] = np.nan
            h = rng.normal(0, 5, n)
            expected = _step_general(ref, g, qn, pn, h)
            ref.z = expected
            fast.step(g, qn, pn, h)
            assert fast.z.tobytes() == expected.tobytes()


def test_twin_largest_gap_equals_the_general_formula():
    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(0, 50))
        x, y = rng.normal(0, 20, n), rng.normal(0, 200, n)
        tw = IdealTwin(x + rng.normal(0, 1, n), y + rng.normal(0, 1, n), np.zeros(n), np.zeros(n),
                       ky=1.0, by=1.0, kx=1.0, bx=1.0, dt_s=0.1, exact_limit=0)
        if n and trial % 5 == 0:
            x[rng.integers(0, n)] = np.nan
        if n == 0:
            assert tw.max_gap_m(x, y) == 0.0
            continue
        dx, dy = x - tw.x.z[:n], y - tw.y.z[:n]
        expected = float(np.sqrt((dx * dx + dy * dy).max()))
        got = tw.max_gap_m(x, y)
        assert (np.isnan(got) and np.isnan(expected)) or got == expected


def test_spacing_speed_errors_equal_theory_errors():
    rng = np.random.default_rng(3)
    for trial in range(400):
        n = int(rng.integers(0, 40))
        levels = np.sort(rng.integers(1, max(2, n // 2 + 2), n)) if trial % 2 else rng.integers(1, 6, n)
        y, vx, vy = rng.normal(-50, 30, n), rng.normal(0, 0.5, n), rng.normal(10, 1, n)
        if n and trial % 9 == 0:
            y[rng.integers(0, n)] = np.nan
        g_y = rng.uniform(5, 12, n) if trial % 3 == 0 else np.full(1, 8.0)
        if trial % 11 == 0:
            g_y = np.zeros(0)
        ly, v0, W = float(rng.normal(0, 5)), float(rng.normal(10, 1)), float(rng.uniform(0.5, 2))
        e = theory_errors(rng.normal(0, 3, n), y, vx, vy, levels, ly, v0, np.zeros(n), rng.normal(0, 3, n),
                          g_y, 0.0, W)
        got = spacing_speed_errors(y, vx, vy, levels, ly, v0, g_y, W)
        want = (e.level_gap_m, e.max_level_gap_error_m, e.max_speed_error_mps)
        assert np.array(got).tobytes() == np.array(want).tobytes()


def _string_general(mon: StringStabilityObserver, view) -> tuple:
    """The level means and the gap target as written before the shortcuts ([idx], (g == g[0]).all())."""
    lv, size, idx, c, span, at, run = mon._level_structure(view, int(view.sensed.n_levels))
    ybar = np.bincount(lv, weights=view.state.y, minlength=size)[idx] / c
    vbar = np.bincount(lv, weights=view.state.vy, minlength=size)[idx] / c
    g = view.g_y
    gbar = float(g[0]) if g.size and (g == g[0]).all() else np.bincount(lv, weights=g, minlength=size)[idx] / c
    ahead = np.concatenate(([view.leader_y], ybar[:-1]))
    return np.abs(ahead - ybar - span * gbar / mon.W), np.abs(vbar - view.leader_vy)


def test_string_monitor_peaks_equal_the_general_code():
    rng = np.random.default_rng(11)
    laws = SimpleNamespace(W=1.0, y=SimpleNamespace(b=1.5, k=1.0))
    time = SimpleNamespace(dt_s=0.1, substeps=10, record_every=10)
    delays = SimpleNamespace(reaction_s=0.0, sensing_s=0.0)
    for trial in range(60):
        mon = StringStabilityObserver(laws, time, delays=delays)
        n_lv = int(rng.integers(2, 8))
        n = int(rng.integers(n_lv, 30))
        levels = np.sort(rng.integers(1, n_lv + 1, n)) if trial % 2 else np.sort(
            np.concatenate((np.arange(1, n_lv + 1), rng.integers(1, n_lv + 1, n - n_lv))))
        sensed = SimpleNamespace(levels=levels, n_levels=n_lv)
        peak_gap = np.zeros(n_lv)
        peak_speed = np.zeros(n_lv)
        g_uniform = np.full(n, 8.0)
        for tick in range(6):
            g = g_uniform if tick % 3 else rng.uniform(6, 9, n)
            if tick == 4:
                g = g_uniform.copy()
                g[0] = np.nan
            state = SimpleNamespace(y=rng.normal(-40, 20, n), vy=rng.normal(10, 1, n))
            view = SimpleNamespace(sensed=sensed, external=np.zeros(n, dtype=bool), state=state, g_y=g,
                                   leader_y=float(rng.normal(0, 2)), leader_vy=10.0, tick=tick, t_s=tick * 0.1,
                                   last=False)
            err, verr = _string_general(mon, view)
            at = mon._level_structure(view, n_lv)[5]
            mon.on_tick(view)
            peak_gap[at] = np.maximum(peak_gap[at], err)
            peak_speed[at] = np.maximum(peak_speed[at], verr)
            assert mon.peak_gap[:n_lv].tobytes() == peak_gap.tobytes()
            assert mon.peak_speed[:n_lv].tobytes() == peak_speed.tobytes()
        assert mon._uniform_g(np.zeros(0)) is False
