"""sandbox.model.cone_view: one car's K nearest cars per cone, against a per-pair loop with angles."""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.cone_view import cone_view


def _reference(i, x, y, k, y_cone, y_range, x_cone, x_range, tol):
    ys, xs = [], []
    for j in range(x.size):
        if j == i:
            continue
        dx, dy = x[j] - x[i], y[j] - y[i]
        d = math.hypot(dx, dy)
        off = math.degrees(math.atan2(abs(dx), dy))  # angle from straight ahead (+y)
        if dy > 0 and off <= y_cone / 2 + 1e-9 and d <= y_range:
            ys.append((d, j))
        if d <= x_range and ((dy > tol and off <= x_cone / 2 + 1e-9) or (x_cone >= 180 and abs(dy) <= tol and dx)):
            xs.append((d, j))
    return [j for _, j in sorted(ys)[:k]], [j for _, j in sorted(xs)[:k]]


def test_the_nearest_cars_of_each_cone_match_a_loop_over_pairs():
    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(2, 60))
        x, y = rng.uniform(0, 20, n), rng.uniform(0, 60, n)
        vx, vy = rng.normal(0, 1, n), rng.normal(10, 1, n)
        i, k = int(rng.integers(n)), int(rng.integers(1, 8))
        cones = dict(y_cone_deg=120.0, y_range_m=15.0, x_cone_deg=180.0 if trial % 2 else 150.0, x_range_m=8.0,
                     level_tol_m=1.0)
        yv, xv = cone_view(i, x, y, vx, vy, k=k, **cones)
        ry, rx = _reference(i, x, y, k, 120.0, 15.0, cones["x_cone_deg"], 8.0, 1.0)
        for view, ref in ((yv, ry), (xv, rx)):
            assert view.rows[view.mask == 1].tolist() == ref
            assert (view.rows[view.mask == 0] == -1).all() and not view.relative[view.mask == 0].any()
            for row, j in zip(view.relative, ref):
                assert np.allclose(row, [x[j] - x[i], y[j] - y[i], vx[j] - vx[i], vy[j] - vy[i]])


def test_on_a_ring_a_car_sees_the_cars_ahead_across_the_seam():
    L = 100.0
    x = np.array([2.0, 2.0, 2.0])
    y = np.array([97.0, 3.0, 50.0])  # car 1 is 6 m ahead of car 0 across the seam
    v = np.zeros(3)
    cones = dict(k=2, y_cone_deg=120.0, y_range_m=15.0, x_cone_deg=180.0, x_range_m=8.0, level_tol_m=1.0)
    yv, _ = cone_view(0, x, y, v, v, period_m=L, **cones)
    assert yv.rows.tolist() == [1, -1] and yv.relative[0, 1] == 6.0
    straight, _ = cone_view(0, x, y, v, v, **cones)
    assert straight.mask.sum() == 0  # without the period nobody is ahead within range
