"""The ideal twin's shortcuts (issue 26, eighth round) give the very bits of the general code they skip.

The held-command map of both axes in one state (:class:`sandbox.model.ideal._HeldPair`) is checked against
each axis stepped alone by :meth:`sandbox.model.ideal.AxisTwin.step` (the general code), tick after tick, on
random graphs that exercise it: no edges, sources beyond the cars (leader, boundary cars), a graph kept for
several ticks and then replaced, -0.0 in the state, inf and NaN in the node values and the targets, one
substep (c = 0, so 0 * inf), a scalar g_y, a twin whose state is written from outside (lane changers) or
replaced, and formations on both sides of :data:`sandbox.model.ideal._SCAN_CARS`. The first test runs twice: with
the numpy code alone and with the compiled step (:mod:`sandbox.model.kernels`, which declines where a NaN or an
infinity is on its way, the numpy code then running the tick); the others check the numpy shortcuts' structure
with the compiled step off.
"""

from __future__ import annotations

import numpy as np
import pytest

import sandbox.model.ideal as ideal
from sandbox.model import kernels
from sandbox.model.graphs import Graph
from sandbox.model.ideal import AxisTwin, IdealTwin


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _max_gap_general(x, y, ref_x: AxisTwin, ref_y: AxisTwin, n: int) -> float:
    """:meth:`IdealTwin.max_gap_m` as written before the joint state."""
    dx, dy = x - ref_x.z[:n], y - ref_y.z[:n]
    return float(np.sqrt((dx * dx + dy * dy).max()))


def _graph(rng, n: int, size: int, hi: int) -> Graph:
    m = 0 if rng.random() < 0.1 else int(rng.integers(1, 5 * n + 2))
    src = rng.integers(0, hi, m)
    tgt = rng.integers(0, n, m)
    w = rng.uniform(0.05, 2.0, m) * rng.choice([1.0, 1.0, -1.0], m)
    return Graph(src, tgt, w)


_KERNEL = kernels.held_pair  # (the compiled step of this install, before any test turns it off)
_STRING = kernels.string_levels

def _counted(kernel, stepped: list):
    """``kernel`` (skipping the test where it is not built), its calls counted in ``stepped``: [done, declined]."""
    if kernel is None:
        pytest.skip("sandbox.model._kernels is not built here (no C compiler at install time)")

    def counted(*args):
        out = kernel(*args)
        stepped[out is None] += 1
        return out

    return counted


_NEG_NAN = np.copysign(np.nan, -1.0)  # (the NaN x86 makes of inf - inf; np.nan has the sign bit clear)


def _values(rng, size: int, scale: float, odd: bool) -> np.ndarray:
    v = rng.normal(0.0, scale, size)
    if odd:  # NaN + NaN of both signs too: which one a sum keeps depends on where numpy's loop puts the value
        pick = rng.random(size)
        v[pick < 0.1] = -0.0
        bad = pick > 0.75
        v[bad] = rng.choice([np.inf, -np.inf, np.nan, _NEG_NAN], int(bad.sum()))
    return v


@pytest.fixture(autouse=True)
def numpy_twin(monkeypatch):
    """The numpy code alone (the compiled step off), unless a test turns the compiled step on."""
    monkeypatch.setattr(kernels, "held_pair", None)
    monkeypatch.setattr(kernels, "string_levels", None)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("scan_cars", [0, 1 << 30])  # (the large formations' shortcuts on, or off)
def test_both_axes_in_one_state_step_as_each_axis_alone(scan_cars, compiled, monkeypatch):
    monkeypatch.setattr(ideal, "_SCAN_CARS", scan_cars)
    stepped = [0, 0]  # the compiled step's ticks: done, declined
    if compiled:
        monkeypatch.setattr(kernels, "held_pair", _counted(_KERNEL, stepped))
    rng = np.random.default_rng(2608)
    for trial in range(150):
        n = int(rng.integers(1, 30))
        size = 3 * n + 1 + int(rng.integers(0, 4))
        hi = int(rng.integers(n, size)) + 1  # the sources below hi: some graphs read only the cars and the leader
        odd = trial % 4 == 0
        x, y, vx, vy = (_values(rng, n, 5.0, odd) for _ in range(4))
        gains = dict(ky=float(rng.uniform(0.1, 3)), by=float(rng.uniform(0.1, 3)), kx=float(rng.uniform(0.1, 3)),
                     bx=float(rng.uniform(0.1, 3)))
        dt, sub = 0.05, int(rng.integers(1, 4))
        tw = IdealTwin(x, y, vx, vy, dt_s=dt, substeps=sub, exact_limit=0, **gains)
        ref_y = AxisTwin(y, vy, gains["ky"], gains["by"], dt, sub, 0)
        ref_x = AxisTwin(x, vx, gains["kx"], gains["bx"], dt, sub, 0)
        g_y = np.full(n, 8.0)
        gy, gx = _graph(rng, n, size, hi), _graph(rng, n, size, hi)
        for step in range(6):
            if rng.random() < 0.4:
                gx = _graph(rng, n, size, hi)
            if rng.random() < 0.15:
                gy = _graph(rng, n, size, hi)
            node_y, node_vy, node_x, node_vx = (_values(rng, size, s, odd) for s in (50.0, 3.0, 5.0, 0.5))
            for v in (node_y, node_vy, node_x, node_vx):
                v[hi:] = np.nan  # nodes no graph reads: their values must not matter
            if rng.random() < 0.3:
                g_y[int(rng.integers(0, n))] = rng.choice([8.0, 9.5, -0.0, np.inf])
            scalar = trial % 5 == 1
            gy_in = 8.0 if scalar else g_y
            g_x = float(rng.choice([1.8, 0.0])) if trial % 3 else rng.uniform(1.0, 2.0, n)
            C = _values(rng, n, 1.0, odd)
            hy = np.full(n, -8.0) if scalar else -g_y
            px, py = _values(rng, n, 5.0, odd), _values(rng, n, 5.0, odd)  # the physical cars
            if step % 2:  # (the observer's call: the gap before the step, then the step)
                gap = tw.gap_then_step(px, py, gy, gx, node_y, node_vy, node_x, node_vx, gy_in, g_x, C)
            else:
                gap = tw.max_gap_m(px, py)
                tw.step(gy, gx, node_y, node_vy, node_x, node_vx, gy_in, g_x, C)
            assert _same(np.float64(gap), np.float64(_max_gap_general(px, py, ref_x, ref_y, n))), (trial, step)
            ref_y.step(gy, node_y, node_vy, hy)
            ref_x.step(gx, node_x, node_vx, np.broadcast_to(g_x * C, (n,)))
            assert _same(tw.y.z, ref_y.z) and _same(tw.x.z, ref_x.z), (trial, step)
            if step == 2 and trial % 3 == 0:  # a lane changer's state written into the twin, as the observer does
                e = int(rng.integers(0, n))
                for ax, ref in ((tw.y, ref_y), (tw.x, ref_x)):
                    val = rng.normal(0.0, 3.0, 2)
                    ax.z[e], ax.z[n + e] = val
                    ref.z[e], ref.z[n + e] = val
            if step == 3 and trial % 7 == 0:  # a new state given to an axis: the joint state follows it
                tw.y.z = ref_y.z.copy()
            if step == 4 and trial % 11 == 0:  # a float32 state: each axis alone (the general code, as it is)
                ref_x.z = ref_x.z.astype(np.float32)
                tw.x.z = ref_x.z.copy()
        if not compiled:
            assert (tw._pair is not None) == (n > 1 and trial % 11 != 0)  # (one car, a float32 state: each axis
            # alone)
    if compiled:  # both kinds of tick seen: the compiled step's, and the numpy code's where it declined
        assert stepped[0] > 300 and stepped[1] > 100, stepped


def test_the_joint_state_is_each_axis_row():
    rng = np.random.default_rng(1)
    n, size = 5, 16
    tw = IdealTwin(*(rng.normal(0, 1, n) for _ in range(4)), ky=1.0, by=1.0, kx=1.0, bx=1.0, dt_s=0.1,
                   exact_limit=0)
    g = Graph(np.array([n, 0]), np.array([1, 2]), np.array([1.0, 0.5]))
    nodes = [rng.normal(0, 1, size) for _ in range(4)]
    tw.step(g, g, *nodes, np.full(n, 8.0), 1.8, np.zeros(n))
    pair = tw._pair
    assert np.shares_memory(tw.y.z, pair.Z) and np.shares_memory(tw.x.z, pair.Z)
    assert tw.y.q.shape == tw.x.p.shape == (n,)
    assert tw.max_gap_m(np.zeros(n), np.zeros(n)) == float(np.sqrt((tw.x.q ** 2 + tw.y.q ** 2).max()))


def test_bin_sums_are_bincounts_bit_for_bit():
    from sandbox.model.binsums import BinSums, supported

    assert supported()  # (this build's CSR kernel adds as bincount does: else the users keep bincount)
    rng = np.random.default_rng(3)
    for trial in range(400):
        m = 0 if trial % 25 == 0 else int(rng.integers(1, 80))
        length = int(rng.integers(1, 20))
        bins = rng.integers(0, length, m)
        if trial % 3 == 0:
            bins = np.sort(bins)  # (levels in car order)
        rows = None
        if trial % 2:
            rows = np.flatnonzero(rng.random(length) < 0.6)
        sums = BinSums(bins, length, rows)
        for _ in range(3):
            v = _values(rng, m, 10.0, True)
            if trial % 5 == 0:
                v[:] = rng.choice([1e16, 1.0, -1e16, 0.1, -0.0], m)  # (sums that tell the order of the additions)
            want = np.bincount(bins, weights=v, minlength=length).astype(float)
            if rows is not None:
                want = want[rows]
            got = sums(v)
            assert _same(got, want), trial
        assert _same(sums(v.astype(np.float32)), np.bincount(bins, weights=v.astype(np.float32),
                                                            minlength=length)[rows if rows is not None else ...])
    with pytest.raises(ValueError):
        BinSums(np.array([0, 5]), 5)
    with pytest.raises(ValueError):
        BinSums(np.array([0, -1]), 5)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_kept_graphs_planned_sums_step_as_the_general_map(monkeypatch):
    monkeypatch.setattr(ideal, "_PLAN_TICKS", 4)  # (small graphs, few ticks: the plan all the same)
    monkeypatch.setattr(ideal, "_PLAN_EDGES", 1)
    rng = np.random.default_rng(11)
    planned = 0
    for trial in range(40):
        n = int(rng.integers(2, 40))
        size = 3 * n + 1
        odd = trial % 2 == 0
        x, y, vx, vy = (_values(rng, n, 5.0, odd) for _ in range(4))
        tw = IdealTwin(x, y, vx, vy, ky=1.3, by=0.7, kx=0.4, bx=1.9, dt_s=0.05, substeps=2, exact_limit=0)
        ref_y, ref_x = AxisTwin(y, vy, 1.3, 0.7, 0.05, 2, 0), AxisTwin(x, vx, 0.4, 1.9, 0.05, 2, 0)
        gy, gx = _graph(rng, n, size, n + 1), _graph(rng, n, size, size)
        for step in range(ideal._PLAN_TICKS + 4):
            if step == ideal._PLAN_TICKS + 2:
                gx = _graph(rng, n, size, size)  # a new graph: the general sums again
            nodes = [_values(rng, size, 9.0, odd) for _ in range(4)]
            g_y, C = np.full(n, 8.0), _values(rng, n, 1.0, odd)
            ref_y.step(gy, nodes[0], nodes[1], -g_y)
            ref_x.step(gx, nodes[2], nodes[3], 1.8 * C)
            tw.step(gy, gx, *nodes, g_y, 1.8, C)
            assert _same(tw.y.z, ref_y.z) and _same(tw.x.z, ref_x.z), (trial, step)
        planned += tw._pair.plans[0][2] is not None
    assert planned > 30


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("compiled", [False, True])
def test_string_monitors_level_sums_are_its_bincounts(compiled, monkeypatch):
    from types import SimpleNamespace as NS

    import sandbox.run.string_monitor as sm
    from sandbox.spec.scenario import Delays

    monkeypatch.setattr(sm, "_SUMS_TICKS", 3)
    stepped = [0, 0]  # the compiled ticks: done, declined
    if compiled:
        counted = _counted(_STRING, stepped)

    class Sink:
        def __init__(self):
            self.calls = []

        def scalars(self, tick, t_s, values):
            self.calls.append((tick, t_s, np.array(list(values.values())).tobytes()))

    laws = NS(W=2.0, y=NS(b=1.2, k=0.4))
    time = NS(dt_s=0.05, substeps=2, record_every=3)
    rng = np.random.default_rng(5)
    for trial in range(30):
        n = int(rng.integers(1, 60))
        n_levels = int(rng.integers(1, 8))
        levels = np.sort(rng.integers(1, n_levels + 1, n)) if trial % 2 else rng.integers(0, n_levels + 1, n)
        sinks, obs = [], []
        for fast in (True, False):
            sinks.append(Sink())
            obs.append(sm.StringStabilityObserver(laws, time, sinks[-1], delays=Delays()))
        g_y = np.full(n, 8.0) if trial % 3 else rng.uniform(6.0, 9.0, n)
        sensed = NS(levels=levels, n_levels=n_levels)
        for tick in range(10):
            external = np.zeros(n, dtype=bool)
            if trial % 5 == 0 and tick == 4:
                external[int(rng.integers(0, n))] = True  # a lane changer: the structure rebuilt
            st = NS(y=_values(rng, n, 30.0, trial % 4 == 0), vy=_values(rng, n, 2.0, trial % 4 == 0))
            view = NS(tick=tick, t_s=0.05 * tick, state=st, sensed=sensed, g_y=g_y, leader_y=1.0, leader_vy=10.0,
                      external=external, last=tick == 9)
            kernels.string_levels = counted if compiled else None
            try:
                obs[0].on_tick(view)
            finally:
                kernels.string_levels = None
            real = sm.binsums_supported
            sm.binsums_supported = lambda: False  # (the general code: bincount)
            try:
                obs[1].on_tick(view)
            finally:
                sm.binsums_supported = real
        fast, ref = obs
        assert _same(fast.peak_gap, ref.peak_gap) and _same(fast.peak_speed, ref.peak_speed), trial
        assert sinks[0].calls == sinks[1].calls
        assert repr(fast.summary()) == repr(ref.summary())
        assert compiled or (fast._sums is not None and fast._sums[2] is not None) or trial % 5 == 0 or n_levels < 1
    if compiled:
        assert stepped[0] > 100 and stepped[1] > 30, stepped
