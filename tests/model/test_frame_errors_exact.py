"""The compiled ``frame_errors`` gives the very bits of ``theory_errors`` and ``spacing_speed_errors``' numpy code, or
declines and the numpy code runs (a NaN or an infinity, a y of 0 where a spread is taken, a negative level, inputs of
another kind): every case below is computed both ways, the kernel's turned off for the reference."""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.model import kernels, metrics

pytestmark = pytest.mark.skipif(kernels.frame_errors is None, reason="the compiled kernels are not built")


def _bits(values) -> list:
    return [np.float64(v).tobytes() for v in values]


def _both(fn, *args):
    """``fn(*args)`` with the kernel and with the numpy code alone: (kernel's, numpy's), or the exceptions' types."""
    out = []
    for on in (True, False):
        saved = kernels.frame_errors
        try:
            if not on:
                kernels.frame_errors = None
            out.append(fn(*args))
        except Exception as exc:  # noqa: BLE001 - the same exception both ways is part of the contract
            out.append(type(exc))
        finally:
            kernels.frame_errors = saved
    return out


def _case(rng, n, n_levels, per_level_one=False, level0=0.0):
    if per_level_one:
        levels = rng.permutation(np.arange(1, n + 1))
    else:
        levels = rng.integers(1, n_levels + 1, n)
    levels = np.where(rng.random(n) < level0, 0, levels).astype(np.int64)
    y = -10.0 * levels + rng.normal(0, 0.3, n)
    x = rng.uniform(0.5, 20.0, n)
    vx, vy = rng.normal(0, 0.1, n), 1.0 + rng.normal(0, 0.1, n)
    left, xf = rng.uniform(-0.1, 0.1, n), rng.integers(1, 5, n).astype(float)
    return levels, y, x, vx, vy, left, xf


CASES = [(1, 1, False, 0.0), (2, 1, False, 0.0), (7, 3, False, 0.0), (40, 10, False, 0.2), (1000, 25, False, 0.0),
         (1000, 400, False, 0.05), (300, 0, True, 0.0), (5000, 125, False, 0.0)]


@pytest.mark.parametrize("n, n_levels, single, level0", CASES)
def test_the_kernel_gives_the_numpy_codes_bits(n, n_levels, single, level0):
    rng = np.random.default_rng(n + n_levels)
    levels, y, x, vx, vy, left, xf = _case(rng, n, n_levels, single, level0)
    if not (levels > 0).any():
        levels[0] = 1
    for g_x in (4.0, np.full(n, 4.0), rng.uniform(3, 5, n)):
        g_y = np.full(n, 20.0)
        args = (x, y, vx, vy, levels, -5.0, 1.0, xf, left, g_y, g_x, 2.0)
        got, ref = _both(metrics.theory_errors, *args)
        assert _bits(got) == _bits(ref)
        assert kernels.frame_errors(levels, y, vx, vy, -5.0, 1.0, 10.0, x, left, xf, np.asarray(g_x)) is not None
    got, ref = _both(metrics.spacing_speed_errors, y, vx, vy, levels, -5.0, 1.0, np.full(n, 20.0), 2.0)
    assert _bits(got) == _bits(ref)


def test_where_it_declines_the_numpy_code_runs_and_gives_the_same():
    rng = np.random.default_rng(7)
    n = 60
    levels, y, x, vx, vy, left, xf = _case(rng, n, 6)
    g_y = np.full(n, 20.0)

    def errs(**over):
        a = dict(x=x, y=y, vx=vx, vy=vy, levels=levels, leader_y=-5.0, v0=1.0, x_f=xf, left_x=left, g_y=g_y,
                 g_x=4.0, W=2.0)
        a.update(over)
        return _both(lambda: metrics.theory_errors(**a))

    cases = {
        "a NaN y": dict(y=np.where(np.arange(n) == 3, np.nan, y)),
        "an infinite x": dict(x=np.where(np.arange(n) == 5, np.inf, x)),
        "a NaN vx": dict(vx=np.where(np.arange(n) == 9, np.nan, vx)),
        "a y of 0 (spreads taken)": dict(y=np.where(np.arange(n) == 2, 0.0, y)),
        "a y of -0.0": dict(y=np.where(np.arange(n) == 2, -0.0, y)),
        "integer left walls": dict(left_x=np.zeros(n, dtype=np.int64)),
        "a negative level": dict(levels=np.where(np.arange(n) == 4, -1, levels)),
        "every car at level 0": dict(levels=np.zeros(n, dtype=np.int64)),
        "an infinite leader": dict(leader_y=np.inf),
    }
    for name, over in cases.items():
        got, ref = errs(**over)
        if isinstance(ref, type):
            assert got is ref, name
        else:
            assert _bits(got) == _bits(ref), name
    # the kernel itself declines each of these (None: nothing of it is used)
    z = np.where(np.arange(n) == 2, 0.0, y)
    assert kernels.frame_errors(levels, z, vx, vy, -5.0, 1.0, 10.0, x, left, xf, np.asarray(4.0)) is None
    assert kernels.frame_errors(levels, z, vx, vy, -5.0, 1.0, 10.0, None, None, None, None) is not None  # (no spread)
    nan_y = np.where(np.arange(n) == 3, np.nan, y)
    assert kernels.frame_errors(levels, nan_y, vx, vy, -5.0, 1.0, 10.0, None, None, None, None) is None
    # one car a level: y - y, so a zero y is no matter
    single = np.arange(1, n + 1)
    assert kernels.frame_errors(single, z, vx, vy, -5.0, 1.0, 10.0, x, left, xf, np.asarray(4.0)) is not None
    got, ref = _both(metrics.theory_errors, x, z, vx, vy, single, -5.0, 1.0, xf, left, g_y, 4.0, 2.0)
    assert _bits(got) == _bits(ref)


def test_empty_levels_in_between_are_the_next_levels_front():
    """A level with no car has mean 0 (its sum over max(count, 1)): the level after it is measured from 0, as numpy's
    ``fronts`` has it; the kernel keeps that."""
    levels = np.array([1, 1, 3, 3], dtype=np.int64)
    y = np.array([-10.0, -10.5, -30.0, -29.0])
    z = np.zeros(4)
    got, ref = _both(metrics.theory_errors, z + 1, y, z, z + 1, levels, 0.0, 1.0, z + 1, z, np.full(4, 20.0), 1.0, 2.0)
    assert _bits(got) == _bits(ref)
    assert got.max_level_gap_error_m == pytest.approx(abs((0.0 - (-29.5)) - 10.0))
