"""The per-tick shortcuts of the theory observers (issue 26, i26-tick) give the very values of the general code.

Each is checked against the code it replaces, written out here (the twin's node values computed only up to the
graph's highest source, its kept -g_y, the certificate's insert of a few keys, the string monitor's uniform-g_y
test, the shared external-input answer, the switch's targets kept as byte images).
"""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.model.graphs import Graph
from sandbox.model.ideal import AxisTwin, _edge_sums


def _same(a, b) -> bool:
    """The same float64 values to the bit (NaN payloads and the sign of zero too)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _specials(rng, m):
    d = rng.normal(0.0, 1.0, m) * 10.0 ** rng.integers(-300, 300, m)
    pick = rng.random(m)
    d[pick < 0.05] = -0.0
    d[(pick >= 0.05) & (pick < 0.1)] = 0.0
    d[(pick >= 0.1) & (pick < 0.12)] = np.inf
    d[(pick >= 0.12) & (pick < 0.14)] = -np.inf
    d[(pick >= 0.14) & (pick < 0.15)] = np.nan
    return d


def test_edge_sums_are_bincounts_sums():
    rng = np.random.default_rng(0)
    for trial in range(300):
        n = int(rng.integers(1, 30))
        m = int(rng.integers(0, 5 * n))
        tgt = rng.integers(0, n, m)
        d = _specials(rng, m) if trial % 2 else rng.normal(0.0, 1.0, m)
        assert _same(_edge_sums(tgt, d, n), np.bincount(tgt, weights=d, minlength=n))


def _held_step_general(z, g, q_nodes, p_nodes, h, k, b, dt, m, n):
    """AxisTwin.step's held-command map as it was (every node's value k q + b p, bincount's sums)."""
    c = dt * dt * (m - 1) / (2 * m)
    q, p = z[:n], z[n:]
    u = k * np.asarray(q_nodes, dtype=float) + b * np.asarray(p_nodes, dtype=float)
    u[:n] = k * q + b * p
    d = u[g.tgt] - u[g.src]
    a = k * h - np.bincount(g.tgt, weights=g.w * d, minlength=n)
    return np.concatenate((q + dt * p + c * a, p + dt * a))


@pytest.mark.parametrize("scan_cars", [0, 1 << 30])  # (the shortcuts on, or the small formations' plain step)
def test_twin_step_reads_only_the_graphs_nodes(scan_cars, monkeypatch):
    import sandbox.model.ideal as ideal

    monkeypatch.setattr(ideal, "_SCAN_CARS", scan_cars)
    rng = np.random.default_rng(1)
    for trial in range(200):
        n = int(rng.integers(1, 12))
        size = 3 * n + 1 + int(rng.integers(0, 3))
        m = int(rng.integers(0, 4 * n))
        hi = int(rng.integers(0, size)) + 1  # the graph's sources below hi (some graphs only cars and the leader)
        src, tgt = rng.integers(0, hi, m), rng.integers(0, n, m)
        g = Graph(src, tgt, rng.uniform(0.1, 1.0, m))
        q, p = rng.normal(0.0, 5.0, n), rng.normal(0.0, 1.0, n)
        if trial % 3 == 0:
            q[rng.random(n) < 0.3] = -0.0
        k, b, dt, sub = 1.0 + rng.random(), 1.0 + rng.random(), 0.1, int(rng.integers(1, 4))
        tw = AxisTwin(q, p, k, b, dt, sub, exact_limit=0)
        z = tw.z.copy()
        for step in range(3):  # the same graph again (its source end kept), then a new one
            qn, pn, h = rng.normal(0.0, 5.0, size), rng.normal(0.0, 1.0, size), rng.normal(0.0, 1.0, n)
            qn[hi:] = np.nan  # nodes the graph never reads: their values must not matter
            want = _held_step_general(z, g, qn, pn, h, k, b, dt, sub, n)
            tw.step(g, qn, pn, h)
            assert _same(tw.z, want), (trial, step)
            z = want
            if step == 1:
                g = Graph(g.src.copy(), g.tgt.copy(), g.w.copy())


def test_sorted_insert_few_is_the_masked_insert():
    from sandbox.model.analysis.incremental import _sorted_insert, _sorted_insert_few

    rng = np.random.default_rng(2)
    for trial in range(400):
        size = int(rng.integers(0, 40_000 if trial % 20 == 0 else 60))
        u = np.unique(rng.integers(0, 10**6, size))
        add = np.setdiff1d(np.unique(rng.integers(0, 10**6, int(rng.integers(1, 40)))), u)
        if trial % 7 == 0:
            add = add[:1]
        assert np.array_equal(_sorted_insert_few(u, add), _sorted_insert(u, add))
        with_end = np.concatenate((u, [10**6]))  # (the tracker's ends: one key above every edge's)
        assert np.array_equal(_sorted_insert_few(with_end, add)[:-1], _sorted_insert(u, add))


def test_string_monitors_uniform_check_follows_g_y():
    from sandbox.run.string_monitor import StringStabilityObserver

    ob = StringStabilityObserver.__new__(StringStabilityObserver)
    ob._uniform_of = None
    g = np.full(5, 8.0)
    rng = np.random.default_rng(3)
    for trial in range(200):  # one array refilled in place, as the run does
        pick = rng.random()
        if pick < 0.3:
            g[int(rng.integers(0, 5))] = rng.choice([8.0, 9.0, -0.0, 0.0, np.nan])
        elif pick < 0.4:
            g[:] = rng.choice([8.0, 0.0, -0.0])
        assert ob._uniform(g) == bool(g.size and (g == g[0]).all()), trial
    assert ob._uniform(np.zeros(0)) is False


def test_external_any_is_any():
    from types import SimpleNamespace

    from sandbox.run.view_memo import ExternalAny

    memo = ExternalAny()
    rng = np.random.default_rng(4)
    for tick in range(100):
        mask = rng.random(int(rng.integers(0, 6))) < 0.2
        assert memo(SimpleNamespace(tick=tick, external=mask)) is bool(mask.any())


@pytest.mark.parametrize("scan_cars", [0, 1 << 30])
def test_twin_step_with_kept_targets_is_the_general_step(scan_cars, monkeypatch):
    import sandbox.model.ideal as ideal
    from sandbox.model.ideal import IdealTwin

    monkeypatch.setattr(ideal, "_SCAN_CARS", scan_cars)
    rng = np.random.default_rng(5)
    n, size = 6, 19
    g_y = np.full(n, 8.0)
    g_x = np.full(n, 1.8)
    for trial in range(40):
        m = int(rng.integers(1, 4 * n))
        gy = Graph(rng.integers(0, n + 1, m), rng.integers(0, n, m), rng.uniform(0.1, 1.0, m))
        gx = Graph(rng.integers(0, size, m), rng.integers(0, n, m), rng.uniform(0.1, 1.0, m))
        x, y, vx, vy = (rng.normal(0.0, 3.0, n) for _ in range(4))
        tw = IdealTwin(x, y, vx, vy, ky=1.2, by=1.7, kx=0.9, bx=1.4, dt_s=0.1, substeps=int(rng.integers(1, 3)),
                       exact_limit=0)
        zy, zx = tw.y.z.copy(), tw.x.z.copy()
        for step in range(4):
            if rng.random() < 0.4:  # the run refills g_y (and C) in place
                g_y[int(rng.integers(0, n))] = rng.choice([8.0, 9.5, -0.0])
            C = rng.normal(0.0, 1.0, n)
            qn, pn = rng.normal(0.0, 5.0, size), rng.normal(0.0, 1.0, size)
            want_y = _held_step_general(zy, gy, qn, pn, -g_y, 1.2, 1.7, 0.1, tw.y.substeps, n)
            want_x = _held_step_general(zx, gx, qn, pn, g_x * C, 0.9, 1.4, 0.1, tw.x.substeps, n)
            tw.step(gy, gx, qn, pn, qn, pn, g_y, g_x, C)
            assert _same(tw.y.z, want_y) and _same(tw.x.z, want_x), (trial, step)
            zy, zx = want_y, want_x


def test_the_switchs_targets_kept_as_byte_images_are_the_copies():
    from sandbox.model.analysis.incremental import _kept
    from sandbox.run.theory import _snapshot

    rng = np.random.default_rng(6)
    for trial in range(50):
        a = _specials(rng, int(rng.integers(0, 9)))
        image = a.tobytes()
        snap, copy = _kept(_snapshot(image, a)), _kept(a)
        assert _same(snap, copy) and snap.dtype == copy.dtype and snap.shape == copy.shape
        assert _kept(snap) is snap and not snap.flags.writeable  # (kept as it is: its bytes never change)
        a[:] = 1.0  # the run refills the array in place: the kept values stay the switch's
        assert _same(snap, copy)
    grid = np.zeros((2, 3))
    assert _snapshot(grid.tobytes(), grid) is grid  # (not a flat float array: copied by _kept as before)
