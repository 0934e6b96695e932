"""The compiled kernels (sandbox/model/_kernels.c) give the numpy code's very bits, or decline and write nothing.

Each kernel is checked against the numpy code it stands for, which stays the reference (and the fallback): the
ideal twin's held-command step (:meth:`sandbox.model.ideal.AxisTwin.step`, each axis alone) on graphs of both
index widths, with edges in target order (runs of one target, a target met again after another) and in any
order; and the cases where a kernel must decline (a NaN or an infinity on its way, an index out of range, inputs
of another kind): False, and every state byte as it was. tests/model/test_twin_fast_exact.py runs the twin's
random workloads (NaN, -0.0, lane changers, scalar targets) with the kernel on and off.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_edges

from sandbox.model import kernels
from sandbox.model.graphs import Graph, levels_from_edges
from sandbox.model.ideal import AxisTwin, IdealTwin

needs_kernels = pytest.mark.skipif(not kernels.available(), reason="sandbox.model._kernels is not built here")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _graph(rng, n: int, size: int, dtype, ordered: bool) -> Graph:
    return random_edges(rng, n, size, dtype, ordered)


@needs_kernels
@pytest.mark.parametrize("dtype", [np.int64, np.int32])
@pytest.mark.parametrize("ordered", [False, True])
def test_the_compiled_twin_step_is_each_axis_numpy_step(dtype, ordered):
    rng = np.random.default_rng(26 + ordered)
    for trial in range(40):
        n = int(rng.integers(1, 300)) if trial % 10 else 1200 if trial else 1
        size = n + 1 + int(rng.integers(0, 2 * n))  # leader and boundary cars beyond the cars
        state = [rng.normal(0.0, s, n) for s in (5.0, 40.0, 0.5, 3.0)]  # x, y, vx, vy
        gains = dict(ky=float(rng.uniform(0.1, 3)), by=float(rng.uniform(0.1, 3)), kx=float(rng.uniform(0.1, 3)),
                     bx=float(rng.uniform(0.1, 3)))
        dt, sub = 0.05, int(rng.integers(1, 4))
        tw = IdealTwin(*state, dt_s=dt, substeps=sub, exact_limit=0, **gains)
        ref_y = AxisTwin(state[1], state[3], gains["ky"], gains["by"], dt, sub, 0)
        ref_x = AxisTwin(state[0], state[2], gains["kx"], gains["bx"], dt, sub, 0)
        done = 0
        for step in range(5):
            gy, gx = _graph(rng, n, size, dtype, ordered), _graph(rng, n, size, dtype, ordered)
            nodes = [rng.normal(0.0, s, size) for s in (40.0, 3.0, 5.0, 0.5)]
            g_y = np.full(n, 8.0) if step % 2 else rng.uniform(6.0, 9.0, n)
            g_x, C = (1.8, rng.normal(0.0, 1.0, n)) if step != 3 else (rng.uniform(1.0, 2.0, n), np.ones(n))
            before = (tw.y.z, tw.x.z)
            tw.step(gy, gx, *nodes, g_y, g_x, C)
            done += tw.y.z is before[0] and tw.x.z is before[1]  # (the compiled step writes in place)
            ref_y.step(gy, nodes[0], nodes[1], -g_y)
            ref_x.step(gx, nodes[2], nodes[3], np.broadcast_to(g_x * C, (n,)))
            assert _same(tw.y.z, ref_y.z) and _same(tw.x.z, ref_x.z), (trial, step)
        assert done == 5 and tw._pair is None  # (every tick compiled: the numpy pair never built)


def _kernel_args(rng, n: int, size: int):
    zy, zx = rng.normal(0.0, 3.0, 2 * n), rng.normal(0.0, 3.0, 2 * n)
    g = _graph(rng, n, size, np.int64, False)
    nodes = [rng.normal(0.0, 1.0, size) for _ in range(4)]
    h = rng.normal(0.0, 1.0, n)
    return [zy, nodes[0], nodes[1], g.src, g.tgt, g.w, h, True, 1.0, 2.0,
            zx, nodes[2], nodes[3], g.src, g.tgt, g.w, h.copy(), False, 0.5, 1.5, 0.1, 0.0025, np.empty(2 * size + 2 * n),
            rng.normal(0.0, 3.0, n), rng.normal(0.0, 3.0, n)]


@needs_kernels
def test_a_declining_kernel_writes_nothing():
    rng = np.random.default_rng(7)
    n, size = 50, 80
    base = _kernel_args(rng, n, size)
    args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
    zy, zx, x, y = args[0][:n].copy(), args[10][:n].copy(), args[23], args[24]
    gap = kernels.held_pair(*args)  # the distance of the physical cars from the twin before the step
    assert gap == float(np.sqrt(((x - zx) ** 2 + (y - zy) ** 2).max())) and not _same(args[0][:n], zy)
    cases = {
        "NaN in a node read": (1, lambda a: a.__setitem__(int(a[3][0]), np.nan) if a[3][0] >= n else None),
        "inf in the state": (0, lambda a: a.__setitem__(3, np.inf)),
        "NaN in the targets' term": (16, lambda a: a.__setitem__(7, np.nan)),
        "overflow": (10, lambda a: a.__setitem__(slice(None), 1e308)),
        "a target beyond the cars": (14, lambda a: a.__setitem__(0, n)),
        "a negative source": (3, lambda a: a.__setitem__(0, -1)),
        "a source beyond the nodes": (13, lambda a: a.__setitem__(-1, size)),
        "NaN in the physical cars": (24, lambda a: a.__setitem__(5, np.nan)),
    }
    for name, (i, spoil) in cases.items():
        args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
        if name == "NaN in a node read":
            args[1][:] = np.nan  # (every node's value NaN: the cars' sources read it)
            args[3][:] = n  # (every Y edge from the first node beyond the cars)
        else:
            spoil(args[i])
        zy, zx = args[0].copy(), args[10].copy()
        assert kernels.held_pair(*args) is None, name
        assert _same(args[0], zy) and _same(args[10], zx), name
    kinds = {
        "a float32 state": (0, lambda a: a.astype(np.float32)),
        "a strided node array": (1, lambda a: np.repeat(a, 2)[::2]),
        "unsigned indices": (4, lambda a: a.astype(np.uint64)),
        "src and tgt of two widths": (3, lambda a: a.astype(np.int32)),
        "short weights": (5, lambda a: a[:-1]),
        "a short work buffer": (22, lambda a: a[:-1]),  # (each axis: every node's u and the cars' sums)
        "a list": (6, lambda a: a.tolist()),
        "a read-only state": (10, lambda a: np.frombuffer(a.tobytes())),
        "short physical cars": (23, lambda a: a[:-1]),
    }
    for name, (i, make) in kinds.items():
        args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
        args[i] = make(args[i])
        zy = args[0].copy() if isinstance(args[0], np.ndarray) else None
        assert kernels.held_pair(*args) is None, name
        if zy is not None and zy.dtype == np.float64:
            assert _same(args[0], zy), name
    with pytest.raises(TypeError):
        kernels.held_pair(*base[:-1])


def test_the_environment_turns_the_kernels_off():
    code = "from sandbox.model import kernels; print(kernels.available(), kernels.held_pair)"
    env = dict(os.environ, LANELESS_KERNELS="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["False", "None"], out.stderr


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler here")
def test_an_install_with_a_compiler_has_the_kernels():
    """pip builds sandbox.model._kernels where a compiler is found (setup.py): a build that silently failed
    would leave only the slower numpy code (the results are the same, so nothing else would tell)."""
    if os.environ.get("LANELESS_KERNELS", "1") == "0":
        pytest.skip("LANELESS_KERNELS=0 in this environment")
    assert kernels.available()
    # (every kernel of this source: a module built from an older _kernels.c, its rebuild failed, lacks some)
    missing = [name for name in kernels.__all__ if name != "available" and getattr(kernels, name) is None]
    assert not missing, f"sandbox.model._kernels lacks {missing}: rebuild it (pip install -v -e . shows why not)"


def _string_args(rng, n: int, levels: int):
    lv = np.sort(rng.integers(1, levels + 1, n))
    cnt = np.bincount(lv, minlength=levels + 1)
    idx = np.flatnonzero(cnt[1:]) + 1
    return [lv, rng.normal(0.0, 30.0, n), rng.normal(10.0, 1.0, n), levels + 1, idx, cnt[idx],
            rng.uniform(3.0, 5.0, idx.shape[0]), 50.0, 10.0, rng.uniform(0.0, 1.0, levels),
            rng.uniform(0.0, 0.1, levels), np.empty(2 * (levels + 1))]


@needs_kernels
def test_the_string_kernel_is_the_monitors_numpy_and_declines_without_writing():
    rng = np.random.default_rng(9)
    base = _string_args(rng, 40, 6)
    args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
    lv, y, vy, size, idx, c, target, ly, lvy, pg, ps = args[:11]
    ybar = np.bincount(lv, weights=y, minlength=size)[idx] / c  # the monitor's numpy code (string_monitor.on_tick)
    vbar = np.bincount(lv, weights=vy, minlength=size)[idx] / c
    err = np.abs(np.concatenate(([ly], ybar[:-1])) - ybar - target)
    want_g, want_s = pg.copy(), ps.copy()
    want_g[idx - 1] = np.maximum(want_g[idx - 1], err)
    want_s[idx - 1] = np.maximum(want_s[idx - 1], np.abs(vbar - lvy))
    assert kernels.string_levels(*args) == (float(err[0]), float(err[-1]))
    assert _same(args[9], want_g) and _same(args[10], want_s)
    spoil = {
        "NaN in a car's y": (1, lambda a: a.__setitem__(3, np.nan)),
        "inf in a speed": (2, lambda a: a.__setitem__(0, np.inf)),
        "a NaN peak": (9, lambda a: a.__setitem__(int(base[4][0]) - 1, np.nan)),
        "NaN in the targets": (6, lambda a: a.__setitem__(0, np.nan)),
        "a negative level": (0, lambda a: a.__setitem__(0, -1)),
        "a level index of 0": (4, lambda a: a.__setitem__(0, 0)),
        "level indices not increasing": (4, lambda a: a.__setitem__(slice(None), a[::-1].copy())),
        "a level index beyond the peaks": (4, lambda a: a.__setitem__(-1, 99)),
    }
    for name, (i, make) in spoil.items():
        args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
        make(args[i])
        pg, ps = args[9].copy(), args[10].copy()
        assert kernels.string_levels(*args) is None, name
        assert _same(args[9], pg) and _same(args[10], ps), name
    for name, (i, value) in {"float32 speeds": (2, base[2].astype(np.float32)), "int32 counts": (5, base[5].astype(
            np.int32)), "a short work buffer": (11, np.empty(3)), "no levels": (4, base[4][:0])}.items():
        args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
        args[i] = value
        assert kernels.string_levels(*args) is None, name


@needs_kernels
def test_the_rank_repair_declines_inputs_of_another_kind_without_writing():
    rank = np.array([1, 2, 3, 4], dtype=np.int64)
    union = np.array([0 * 4 + 1, 1 * 4 + 2, 2 * 4 + 3], dtype=np.int64)
    e = np.array([3], dtype=np.int64), np.array([0], dtype=np.int64)
    for args in ((rank.astype(np.int32), union, 4, *e, 64), (rank, union.astype(np.float64), 4, *e, 64),
                 (rank, union, 4, np.array([4]), np.array([0]), 64), (rank, union, 4, *e[:1], np.array([-1]), 64),
                 (rank, union, 3, *e, 64), (np.frombuffer(rank.tobytes(), dtype=np.int64), union, 4, *e, 64)):
        before = rank.copy()
        assert kernels.rank_repair(*args) is None
        assert _same(rank, before)
    assert kernels.rank_repair(rank, union, 4, *e, 64) is False  # 3 -> 0 closes the chain 0 -> 1 -> 2 -> 3: a cycle
    rank = np.array([5, 1, 2, 3], dtype=np.int64)  # the edge 0 -> 1 against the ranks: 1, 2 and 3 rise
    assert kernels.rank_repair(rank, union, 4, np.array([0]), np.array([1]), 64) is True
    assert rank.tolist() == [5, 6, 7, 8]
    rank = np.array([5, 1, 2, 3], dtype=np.int64)
    assert kernels.rank_repair(rank, union, 4, np.array([0]), np.array([1]), 2) is False  # past 2 visits: recount


@needs_kernels
def test_the_union_kernels_are_numpys_steps_and_decline_without_writing():
    rng = np.random.default_rng(4)
    for trial in range(60):
        n = int(rng.integers(2, 50))
        union = np.unique(rng.integers(0, n * n, int(rng.integers(0, 3 * n))))
        ends = np.concatenate((union, [n * n])).astype(np.int64)
        m = int(rng.integers(0, 40))
        s, t = rng.integers(0, n, m), rng.integers(0, n, m)
        if trial % 3 == 0 and union.size:  # (edges already in the union among them)
            pick = union[rng.integers(0, union.size, m)] if m else union[:0]
            s[: m // 2], t[: m // 2] = pick[: m // 2] // n, pick[: m // 2] % n
        rank = rng.integers(1, 3 * n, n).astype(np.int64)
        keys = s * n + t
        fresh = (ends[ends.searchsorted(keys)] != keys).nonzero()[0]  # CertificateTracker.add's numpy steps
        want_ends = np.union1d(ends, keys[fresh]) if fresh.size else None
        against = (rank[s[fresh]] >= rank[t[fresh]]).nonzero()[0]
        out, fs, ft = np.empty(ends.size + m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        length, new, back = kernels.union_add(ends, s, t, n, rank, out, fs, ft)
        assert new == fresh.size and back == against.size
        if fresh.size:
            assert _same(out[:length], want_ends.astype(np.int64))
        assert _same(fs[:back], s[fresh][against]) and _same(ft[:back], t[fresh][against])
        changed = rng.random(n + 3) < 0.3
        src = rng.integers(0, n + 3, m)
        w = rng.normal(0.0, 1.0, m)
        mo = changed.take(t).nonzero()[0]
        mo = mo[src[mo] < n]
        os_, ot, ow = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m)
        k = kernels.edges_into(changed, src, t, w, n, os_, ot, ow)
        assert _same(os_[:k], src[mo]) and _same(ot[:k], t[mo]) and _same(ow[:k], w[mo])
    ends = np.array([1, 5, 9], dtype=np.int64)
    two = np.array([0, 1], dtype=np.int64)
    bufs = (np.empty(5, dtype=np.int64), np.empty(2, dtype=np.int64), np.empty(2, dtype=np.int64))
    for args in ((ends, two, np.array([0, 3]), 3, np.ones(3, dtype=np.int64), *bufs),  # an end not a car
                 (ends, two, two, 3, np.ones(3, dtype=np.int32), *bufs),
                 (ends.astype(np.float64), two, two, 3, np.ones(3, dtype=np.int64), *bufs),
                 (ends, two, two, 3, np.ones(3, dtype=np.int64), bufs[0][:4], *bufs[1:])):
        assert kernels.union_add(*args) is None
    out = np.empty(2, dtype=np.int64)
    for args in ((np.ones(3, dtype=np.uint8), two, two, np.ones(2), 3, out, out.copy(), np.empty(2)),
                 (np.ones(1, dtype=bool), two, two, np.ones(2), 3, out, out.copy(), np.empty(2)),  # a target beyond
                 (np.ones(3, dtype=bool), two, two, np.ones(2), 3, out[:1], out.copy(), np.empty(2))):
        assert kernels.edges_into(*args) is None


@needs_kernels
@pytest.mark.parametrize("dtype", [np.int64, np.int32])
def test_the_switch_kernel_is_the_union_step_then_the_queued_edges(dtype):
    """cert_switch: the new edges' car edges (non-car sources left out) through union_add, the old graph's car edges
    into the changed targets by edges_into from k on, then the new car edges, the very values; None on bad input."""
    rng = np.random.default_rng(11)
    for trial in range(80):
        n = int(rng.integers(2, 40))
        size = 3 * n + 1
        union = np.unique(rng.integers(0, n * n, int(rng.integers(0, 3 * n))))
        ends = np.concatenate((union, [n * n])).astype(np.int64)
        m = int(rng.integers(0, 30))
        s = np.where(rng.random(m) < 0.7, rng.integers(0, n, m), rng.integers(n, size, m)).astype(dtype)
        t = rng.integers(0, n, m).astype(dtype)
        if trial % 3 == 0 and union.size and m:  # (edges already in the union among them)
            pick = union[rng.integers(0, union.size, m // 2)]
            s[: m // 2], t[: m // 2] = pick // n, pick % n
        w = rng.normal(0.0, 1.0, m)
        rank = rng.integers(1, 3 * n, n).astype(np.int64)
        changed = rng.random(size) < 0.3
        mo_n = int(rng.integers(0, 40))
        osrc, otgt = rng.integers(0, size, mo_n).astype(dtype), rng.integers(0, size, mo_n).astype(dtype)
        ow = rng.normal(0.0, 1.0, mo_n)
        car = s < n  # (add's car edges of the new ones, then the two kernels it stood for)
        cs, ct, cw = s[car].astype(np.int64), t[car].astype(np.int64), w[car]
        out0 = np.empty(ends.size + cs.size, dtype=np.int64)
        fs0, ft0 = np.empty(cs.size, dtype=np.int64), np.empty(cs.size, dtype=np.int64)
        length, new0, back0 = kernels.union_add(ends, cs, ct, n, rank, out0, fs0, ft0)
        os_, ot, ow_ = np.empty(mo_n, dtype=np.int64), np.empty(mo_n, dtype=np.int64), np.empty(mo_n)
        m0_want = kernels.edges_into(changed, osrc, otgt, ow, n, os_, ot, ow_)
        k = int(rng.integers(0, 5))
        cap = k + mo_n + m + int(rng.integers(0, 3))
        bs, bt, bw = np.full(cap, -7, dtype=np.int64), np.full(cap, -7, dtype=np.int64), np.full(cap, -7.0)
        fs, ft = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        got = kernels.cert_switch(ends, s, t, w, n, rank, fs, ft, changed, osrc, otgt, ow, bs, bt, bw, k, np.empty,
                                  np.int64)
        out, new, back, m0, m1 = got
        assert (new, back, m0, m1) == (new0, back0, m0_want, cs.size)
        assert (out is None) == (new == 0)
        if new:
            assert _same(out, out0[:length])
        assert _same(fs[:back], fs0[:back0]) and _same(ft[:back], ft0[:back0])
        assert _same(bs[:k], np.full(k, -7, dtype=np.int64))  # (what the queue holds is not written)
        assert _same(bs[k:k + m0 + m1], np.concatenate((os_[:m0], cs)))
        assert _same(bt[k:k + m0 + m1], np.concatenate((ot[:m0], ct)))
        assert _same(bw[k:k + m0 + m1], np.concatenate((ow_[:m0], cw)))
    ends = np.array([1, 5, 9], dtype=np.int64)
    two, rank = np.array([0, 1], dtype=np.int64), np.ones(3, dtype=np.int64)
    fs, ft, w2 = np.empty(2, dtype=np.int64), np.empty(2, dtype=np.int64), np.ones(2)
    changed = np.ones(10, dtype=bool)

    def call(ends=ends, s=two, t=two, rank=rank, changed=changed, otgt=two, cap=8, k=0):
        bufs = (np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), np.empty(cap))
        return kernels.cert_switch(ends, s, t, w2, 3, rank, fs, ft, changed, two, otgt, w2, *bufs, k, np.empty,
                                   np.int64)

    assert call() is not None
    for bad in (dict(t=np.array([0, 3])),  # a target not a car
                dict(s=np.array([-1, 0])),  # a source no node
                dict(rank=np.ones(3, dtype=np.int32)),
                dict(ends=ends.astype(np.float64)),
                dict(changed=np.ones(1, dtype=bool)),  # an old target beyond changed
                dict(otgt=np.array([0, -1])),
                dict(cap=5, k=2)):  # (no room for k + both edge sets)
        assert call(**bad) is None, bad


def _levels_numpy(src, tgt, n, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(kernels, "longest_levels", None)
        return levels_from_edges(src, tgt, np.zeros(0, dtype=np.int64), n)


def _levels_by_definition(src, tgt, n) -> np.ndarray:
    """The levels (A4) from their definition, independently: a car no edge reaches is 1, every other one more than
    the highest of the cars it sees, once those are known; a car never known (on a cycle, or behind one) is 0."""
    level = np.zeros(n, dtype=np.int64)
    preds = [[] for _ in range(n)]
    for a, b in zip(src.tolist(), tgt.tolist()):
        preds[b].append(a)
    changed = True
    while changed:
        changed = False
        for i in range(n):
            if not level[i] and all(level[a] for a in preds[i]):
                level[i] = 1 + max((int(level[a]) for a in preds[i]), default=0)
                changed = True
    return level


@needs_kernels
@pytest.mark.parametrize("dtype", [np.int64, np.int32])
def test_the_levels_kernel_gives_the_numpy_rounds_levels(dtype, monkeypatch):
    rng = np.random.default_rng(41)
    for trial in range(60):
        n = int(rng.integers(1, 120)) if trial % 10 else 3000
        m = int(rng.integers(0, 4 * n + 1))
        a, b = rng.integers(0, n, m), rng.integers(0, n, m)
        if trial % 3:  # a DAG (edges to a higher index), with duplicates; else cycles and self-loops as drawn
            a, b = np.minimum(a, b), np.maximum(a, b)
            keep = a != b
            a, b = a[keep], b[keep]
        src, tgt = a.astype(dtype), b.astype(dtype)
        got = np.full(n, -7, dtype=np.int64)
        assert kernels.longest_levels(src, tgt, n, got) is True
        want = _levels_numpy(src, tgt, n, monkeypatch)
        assert _same(got, want), trial
        assert _same(levels_from_edges(src, tgt, np.zeros(0, dtype=np.int64), n), want)
        if n <= 120:
            assert _same(want, _levels_by_definition(src, tgt, n)), trial


@needs_kernels
def test_the_levels_kernel_declines_without_writing():
    src, tgt = np.array([0, 1, 2]), np.array([1, 2, 3])
    for name, args in (("a target not a car", (src, tgt, 3)), ("a negative source", (np.array([0, -1, 2]), tgt, 5)),
                       ("lengths differ", (src, tgt[:2], 5)), ("float indices", (src.astype(float), tgt, 5))):
        level = np.full(args[2], 9, dtype=np.int64)
        assert kernels.longest_levels(*args, level) is None, name
        assert (level == 9).all(), name
    for name, level in (("a short level array", np.zeros(3, dtype=np.int64)),
                        ("int32 levels", np.zeros(4, dtype=np.int32)), ("read-only", np.zeros(4, dtype=np.int64))):
        level.flags.writeable = name != "read-only"
        before = level.copy()
        assert kernels.longest_levels(src, tgt, 4, level) is None, name
        assert _same(level, before), name


@needs_kernels
@pytest.mark.parametrize("dtype", [np.int64, np.int32])
def test_the_x_residual_sums_are_numpys(dtype):
    """The X closed form's check sums (IncrementalAnalysis._x_sums): bincount's per-target sums of
    (vals[t] - vals[s]) * w and, over the edges from a node beyond the cars, of w * node_x[s]."""
    rng = np.random.default_rng(12)
    for trial in range(40):
        n = int(rng.integers(1, 200)) if trial % 10 else 2000
        size = n + 1 + int(rng.integers(0, 2 * n))
        g = random_edges(rng, n, size, dtype, bool(trial % 2), zeros=True)
        vals, node_x = rng.normal(0.0, 5.0, size), rng.normal(0.0, 5.0, size)
        if trial % 4 == 0:
            vals[rng.integers(0, size, 3)] = -0.0
        lap, src_sum = np.full(n, 7.0), np.full(n, 7.0)
        assert kernels.x_residual_sums(g.tgt, g.src, g.w, vals, node_x, n, lap, src_sum) is True
        d = (vals[g.tgt] - vals[g.src]) * g.w
        assert _same(lap, np.bincount(g.tgt, weights=d, minlength=n)), trial
        m = g.src >= n
        assert _same(src_sum, np.bincount(g.tgt[m], weights=g.w[m] * node_x[g.src[m]], minlength=n)), trial


@needs_kernels
def test_the_x_residual_sums_decline_without_writing():
    rng = np.random.default_rng(3)
    n, size = 30, 70
    g = random_edges(rng, n, size, np.int64, True)
    base = [g.tgt, g.src, g.w, rng.normal(0.0, 1.0, size), rng.normal(0.0, 1.0, size), n]
    spoil = {
        "NaN in a value read": (3, lambda a: a.__setitem__(slice(None), np.nan)),
        "inf in a boundary x": (4, lambda a: a.__setitem__(slice(n, None), np.inf)),
        "overflow": (2, lambda a: a.__setitem__(slice(None), 1e308)),
        "a target beyond the cars": (0, lambda a: a.__setitem__(0, n)),
        "a negative source": (1, lambda a: a.__setitem__(0, -1)),
    }
    for name, (i, make) in spoil.items():
        args = [a.copy() if isinstance(a, np.ndarray) else a for a in base]
        make(args[i])
        lap, src_sum = np.full(n, 7.0), np.full(n, 7.0)
        assert kernels.x_residual_sums(*args, lap, src_sum) is None, name
        assert (lap == 7.0).all() and (src_sum == 7.0).all(), name
    for name, args in (("node_x shorter than vals", base[:4] + [base[4][:-1], n]),
                       ("float32 values", base[:3] + [base[3].astype(np.float32), base[4], n])):
        lap, src_sum = np.full(n, 7.0), np.full(n, 7.0)
        assert kernels.x_residual_sums(*args, lap, src_sum) is None, name
        assert (lap == 7.0).all(), name
