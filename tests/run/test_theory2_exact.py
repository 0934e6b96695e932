"""The theory monitors' shortcuts (issue 26, second theory pass) give the very values of the general code.

Each shortcut is checked bit for bit against the general code it replaces, written out here, on random
inputs that take the shortcut and the general path: the ideal twin's per-tick map (its sigma written
slice by slice, its Laplacian product in place) with and without delays, the twin's largest gap, the
``law.*`` figures of a consensus run (:func:`sandbox.model.metrics.spacing_speed_errors` against
:func:`sandbox.model.metrics.theory_errors`).
"""

from __future__ import annotations

import numpy as np

from sandbox.model.graphs import Graph
from sandbox.model.ideal import AxisTwin, IdealTwin
from sandbox.model.laws import neighbour_delayed_laplacian_apply
from sandbox.model.metrics import spacing_speed_errors, theory_errors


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
