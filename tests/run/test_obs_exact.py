"""The observers' shortcuts of issue 26 (fifth round) give the very answers of the general code.

The near-miss monitor leaves out the pairs that cannot touch within the horizon (``within_horizon``) and finds
the two largest velocity deviations without a partition; the monitor as it was (a copy below) and the monitor
now see the same random states and must log, record and summarise the same values, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sandbox.model.extremes import remember
from sandbox.model.state import WorldState
from sandbox.model.ttc import box_ttc, pair_ttc, per_car_max, per_car_min, within_horizon
from sandbox.model.verlet import tick_memo
from sandbox.run.records import TickView
from sandbox.run.ttc_monitor import _NO_PAIRS, NearMissMonitor, top_two_deviations

H = 10.0


# -- within_horizon against pair_ttc --------------------------------------------------------------------------


def _edge_pairs(rng, m: int, sx: float, sy: float):
    """Pair offsets and relative velocities that hit the edge cases: u = 0 on an axis (either sign of zero),
    touching boxes, a TTC of exactly the horizon (and one ulp either side), subnormal and huge speeds."""
    dx = rng.normal(0, 6, m)
    dy = rng.normal(0, 12, m)
    ux = rng.normal(0, 1, m) * (rng.random(m) < 0.8)
    uy = rng.normal(0, 2, m) * (rng.random(m) < 0.8)
    pick = rng.integers(0, 12, m)
    for i in range(m):
        c = pick[i]
        if c == 0:  # touching on x, still on x
            dx[i], ux[i] = rng.choice([sx, -sx]), rng.choice([0.0, -0.0])
        elif c == 1:  # touching on y
            dy[i] = rng.choice([sy, -sy])
        elif c == 2:  # closing on y, entering at exactly H (gap 5 m at 0.5 m/s)
            dx[i], ux[i] = 0.0, 0.0
            dy[i], uy[i] = sy + 5.0, -0.5
        elif c == 3:  # the same an ulp nearer / farther
            dx[i], ux[i] = 0.1, 0.0
            dy[i], uy[i] = np.nextafter(sy + 5.0, rng.choice([0.0, 100.0])), -0.5
        elif c == 4:  # closing on x at exactly H, overlapping on y
            dy[i], uy[i] = 0.3, 0.0
            dx[i], ux[i] = -(sx + 2.5), 0.25
        elif c == 5:  # subnormal relative speed
            ux[i] = rng.choice([5e-324, -1e-310, 2.2e-308])
        elif c == 6:  # huge relative speed (its product by K overflows)
            uy[i] = rng.choice([1e308, -1.7e308])
        elif c == 7:  # overlapping now
            dx[i], dy[i] = rng.uniform(-sx, sx), rng.uniform(-sy, sy)
        elif c == 8:  # opening, far
            dy[i], uy[i] = sy + 30.0, 3.0
        elif c == 9:  # the gap an ulp above the horizon's reach (D and K |u| side by side)
            u = float(rng.uniform(0.01, 2.0))
            dx[i], ux[i] = 0.0, 0.0
            dy[i], uy[i] = sy + H * u * (1 + rng.choice([-1e-16, 0.0, 1e-16, 2e-16])), -u
    return dx, dy, ux, uy


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("seed", range(4))
def test_the_pairs_left_out_have_no_ttc_within_the_horizon(seed):
    rng = np.random.default_rng(seed)
    m = 4000
    sizes = [(1.5, 3.0), (1.8, 4.5), (np.array(rng.uniform(0.5, 2.5, m)), np.array(rng.uniform(2, 12, m)))]
    for sx, sy in sizes:
        sxs = sx if np.ndim(sx) == 0 else 1.5
        dx, dy, ux, uy = _edge_pairs(rng, m, sxs, 3.0 if np.ndim(sy) else sy)
        # As pairs of cars: car 2i at the origin at rest, car 2i + 1 at (dx, dy) moving at (ux, uy).
        n = 2 * m
        x, y, vx, vy = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        x[1::2], y[1::2], vx[1::2], vy[1::2] = dx, dy, ux, uy
        a, b = np.arange(0, n, 2), np.arange(1, n, 2)
        if np.ndim(sx):  # per-car sizes whose pair means are sx, sy
            w, ln = np.repeat(sx, 2), np.repeat(sy, 2)
        else:
            w, ln = sx, sy
        full = pair_ttc(x, y, vx, vy, w, ln, a, b).ttc_s
        for given in (True, False):
            keep = within_horizon(x, y, vx, vy, w, ln, a, b, H, x[b] - x[a] if given else None)
            assert np.all(np.diff(keep) > 0)
            out = np.ones(m, dtype=bool)
            out[keep] = False
            assert not np.any(full[out] <= H), (seed, np.flatnonzero(out & (full <= H))[:5])
        assert (full <= H).sum() > 100 and out.sum() > 100  # both kinds are there


def test_exactly_at_the_horizon_stays_and_beyond_the_margin_is_left_out():
    sy = 3.0
    x, vx = np.zeros(6), np.zeros(6)
    y = np.array([0.0, sy + 5.0, 0.0, np.nextafter(sy + 5.0, 100.0), 0.0, sy + 5.0 + 1e-6])
    vy = np.array([0.5, 0.0, 0.5, 0.0, 0.5, 0.0])
    a, b = np.array([0, 2, 4]), np.array([1, 3, 5])
    t = pair_ttc(x, y, vx, vy, 1.5, sy, a, b).ttc_s
    assert t[0] == H and H < t[1] < H * (1 + 2.0 ** -30) < t[2]
    # An ulp beyond the horizon is within the test's margin (kept: the horizon cut then drops it), 1e-6 s is not.
    assert within_horizon(x, y, vx, vy, 1.5, sy, a, b, H).tolist() == [0, 1]


def test_nan_pairs_are_left_out_and_box_ttc_gives_them_inf():
    d = np.array([np.nan, 1.0, 1.0, 0.0])
    u = np.array([1.0, np.nan, -1.0, 0.0])
    t = box_ttc(d, np.zeros(4), u, np.zeros(4), 1.5, 3.0)
    assert np.isinf(t[0]) and np.isinf(t[1]) and t[2] == 0.0 and t[3] == 0.0
    x = np.concatenate((np.zeros(4), d))
    vx = np.concatenate((np.zeros(4), u))
    keep = within_horizon(x, np.zeros(8), vx, np.zeros(8), 1.5, 3.0, np.arange(4), np.arange(4, 8), H)
    assert keep.tolist() == [2, 3]


def test_the_two_largest_deviations_are_the_partitions():
    rng = np.random.default_rng(7)
    for trial in range(2000):
        n = int(rng.integers(2, 300))
        scale = rng.choice([0.0, 1e-300, 1e-8, 1.0, 1e150])
        vx = rng.normal(size=n) * scale * (rng.random(n) < rng.random())
        vy = 10.0 + rng.normal(size=n) * scale
        if trial % 5 == 0:  # ties
            vx = np.round(vx, 1)
            vy = np.full(n, 3.3)
        mx, my = vx.sum() / n, vy.sum() / n
        ex, ey = vx - mx, vy - my
        dev = np.sqrt(ex * ex + ey * ey)
        want = float(np.partition(dev, n - 2)[n - 2:].sum())
        got = top_two_deviations(vx, vy, mx, my)
        assert got == want or (math.isnan(got) and math.isnan(want)), trial
    assert top_two_deviations(np.zeros(1), np.zeros(1), 0.0, 0.0) == 0.0


# -- the monitor as it was against the monitor now ------------------------------------------------------------


class _Before(NearMissMonitor):
    """The monitor at main 268440d (its _candidates and on_tick, copied)."""

    def _candidates(self, x, y, vx, vy):
        from sandbox.run.ttc_monitor import largest_deviation_bound

        n = x.shape[0]
        mx, my = vx.sum() / n, vy.sum() / n
        v = self._pairs
        if v.a is not None and v.a.size == 0 and self.ring_length_m is None:
            bound = min(self.radius_m, self.diagonal_m + 2.0 * largest_deviation_bound(vx, vy, mx, my) * self.horizon_s)
            if bound <= v.radius and v.valid(x, y, v.radius):
                return v.a, v.b, bound
        ex, ey = vx - mx, vy - my
        dev2 = ex * ex + ey * ey
        dev = np.sqrt(dev2)
        top2 = float(np.partition(dev, n - 2)[n - 2:].sum()) if n >= 2 else 0.0
        need = min(self.radius_m, self.diagonal_m + top2 * self.horizon_s)
        if v.a is None or need > v.radius or not v.valid(x, y, v.radius):
            v.query(x, y, min(self.radius_m, 1.25 * need + 1.0))
        return v.a, v.b, need

    def on_tick(self, view):
        if self._ids is None:
            self._attach(view)
        elif view.ids is not self._ids and not np.array_equal(view.ids, self._ids):
            self._follow(view)
        st = view.state
        x, y, vx, vy = st.x, st.y, st.vx, st.vy
        n = x.shape[0]
        if n >= 2:
            a, b, need = self._candidates(x, y, vx, vy)
            if a.size:
                dx, dy = x[b] - x[a], y[b] - y[a]
                near = np.flatnonzero(dx * dx + dy * dy <= need * need)
                a, b = a[near], b[near]
        else:
            a = b = np.zeros(0, dtype=np.int64)
        rows = None
        if self.ring_length_m is not None and n >= 2:
            x, y, vx, vy, a, b, rows = self._seam(x, y, vx, vy, a, b, need)
        res = pair_ttc(x, y, vx, vy, self.width_m, self.length_m, a, b) if a.size else _NO_PAIRS
        if rows is not None:
            a, b = rows[a], rows[b]
        if a.size:
            late = res.ttc_s > self.horizon_s
            if late.any():
                res.ttc_s[late] = np.inf
                res.drac_mps2[late] = 0.0
        tick, t_s = view.tick, view.t_s
        finite = np.zeros(0)
        if a.size:
            k = int(np.argmin(res.ttc_s))
            if res.ttc_s[k] < self.min_ttc.value:
                self.min_ttc = self._worst(res.ttc_s[k], tick, t_s, st, a[k], b[k])
            finite = np.where(np.isfinite(res.drac_mps2), res.drac_mps2, 0.0)
            j = int(np.argmax(finite))
            if finite[j] > self.max_drac.value:
                self.max_drac = self._worst(finite[j], tick, t_s, st, a[j], b[j])
        if tick % self.every == 0 or view.last:
            if self._log is not None:
                self._log(tick, t_s, per_car_min(n, a, b, res.ttc_s), per_car_max(n, a, b, res.drac_mps2))
            if self._scalars is not None:
                values = {"ttc/max_drac_mps2": float(finite.max(initial=0.0))}
                lowest = float(res.ttc_s.min(initial=np.inf))
                if math.isfinite(lowest):
                    values["ttc/min_s"] = lowest
                self._scalars(tick, t_s, values)


class _Log:
    def __init__(self):
        self.rows = []

    def near_misses(self, tick, t_s, ttc, drac):
        self.rows.append((tick, t_s, ttc.tobytes(), drac.tobytes()))

    def scalars(self, tick, t_s, values):
        self.rows.append((tick, t_s, sorted(values.items())))


def _view(tick, ids, st, last=False):
    return TickView(tick, 0.05 * tick, ids, st, *([None] * 15), last=last)


def _drive(monitors, states, ids):
    for tick, st in enumerate(states):
        remember(st.x, st.y, st.vx, st.vy)  # (as the snapshot does)
        tick_memo.begin(st.x, st.y)
        for m in monitors:
            m.on_tick(_view(tick, ids, st, last=tick == len(states) - 1))


def _states(rng, n, ticks, kind):
    """A run of random states: a jittered grid closing and drifting (conflicts of every kind), or a formation
    abreast in lockstep with jitter (no conflict within the horizon), or cars strewn at random (overlaps)."""
    side = int(math.ceil(math.sqrt(n)))
    gx, gy = np.meshgrid(np.arange(side) * 4.0, np.arange(side) * 9.0)
    x0, y0 = gx.ravel()[:n] + rng.normal(0, 0.2, n), gy.ravel()[:n] + rng.normal(0, 0.5, n)
    if kind == "strewn":
        x0, y0 = rng.uniform(0, 3 * side, n), rng.uniform(0, 6 * side, n)
    spread = {"grid": 1.5, "lockstep": 0.05, "strewn": 2.0}[kind]
    vx = rng.normal(0, spread * 0.3, n)
    vy = 10.0 + rng.normal(0, spread, n)
    out = []
    x, y = x0, y0
    for t in range(ticks):
        vx = vx + rng.normal(0, 0.05 * spread, n)
        vy = vy + rng.normal(0, 0.1 * spread, n)
        if t % 7 == 3:
            vx[rng.integers(0, n)] = 0.0  # u = 0 on x for some pairs
        x, y = x + 0.1 * vx, y + 0.1 * vy
        out.append(WorldState(x.copy(), y.copy(), vx.copy(), vy.copy()))
    return out


@pytest.mark.parametrize("kind, ring, sized", [("grid", False, False), ("lockstep", False, False),
                                                ("strewn", False, False), ("grid", True, False),
                                                ("strewn", False, True), ("lockstep", True, False),
                                                ("grid", False, True)])  # (a ring has one car size: issue 23)
def test_the_monitor_logs_and_summarises_as_it_did(kind, ring, sized):
    rng = np.random.default_rng(hash((kind, ring, sized)) % 2**32)
    n = 150
    states = _states(rng, n, 80, kind)
    if ring:
        L = 1200.0
        states = [WorldState(s.x, np.mod(s.y, L), s.vx, s.vy) for s in states]
    w, ln = (rng.uniform(0.8, 2.5, n), rng.uniform(2.0, 10.0, n)) if sized else (1.5, 3.0)
    logs = [_Log(), _Log()]
    mons = [cls(14.0, w, ln, 3, log, ring_length_m=L if ring else None) for cls, log in zip((_Before, NearMissMonitor),
                                                                                          logs)]
    _drive(mons, states, np.arange(n) + 100)
    assert logs[0].rows == logs[1].rows
    assert repr(mons[0].summary()) == repr(mons[1].summary())
    if kind != "lockstep":
        assert math.isfinite(mons[0].min_ttc.value) and mons[0].max_drac.value > 0  # conflicts were measured
