"""The compiled switch of an axis tracker (``kernels.axis_update``, ``AxisTracker._update_compiled``) leaves the very
state the numpy code of :meth:`AxisTracker.update` leaves, or declines and the numpy code runs.

Random trackers of both axes go through random graph sequences (equal split and not, targets whose in-edges change
and ones that keep them, in-weights that move, edges that break the normal case appearing and going away, the levels
changing or given again as a new array, int64 and int32 indices, edge orders by target and not, a NaN or an
infinity among the weights, graphs without hash sums), once with the kernel and once with
``kernels.axis_update = None``. After every switch every attribute of the two trackers must agree: the arrays in
dtype, shape, strides (of a non-empty one), writability, bytes and the size of the memory they own, and in
identity (which input array, earlier attribute or tracker constant each one is or may share memory with: the
in-weights the same object while no in-weight moved, fresh arrays of exact length for the masks and the edges).
"""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.model import kernels
from sandbox.model.analysis.incremental import AxisTracker
from sandbox.model.graphs import Graph, NodeLayout, make_graph

needs_kernel = pytest.mark.skipif(kernels.axis_update is None, reason="sandbox.model._kernels.axis_update not built")

W = 2.0


def _levels(rng, n: int) -> np.ndarray:
    top = int(rng.integers(1, max(2, n // 2) + 1))
    lv = np.sort(rng.integers(1, top + 1, n)).astype(np.int64)
    if rng.random() < 0.3:  # (a few cars of level 0: no level an edge counts from, Y)
        lv[rng.random(n) < 0.1] = 0
    return lv


def _sources(rng, axis: str, lay: NodeLayout, lv: np.ndarray, t: int, bad: float) -> list[int]:
    """Up to three in-edges' sources of car ``t``: the normal case's (Y: the level above, the leader for level 1;
    X: the own level or the one above, the level's boundary nodes), or any node (an obstacle too) at rate ``bad``."""
    n, out = lay.n_cars, []
    for _ in range(int(rng.integers(0, 4))):
        level = int(lv[t])
        if rng.random() < bad:  # any node, or a car of a level one off the allowed (two above, the own, below)
            near = np.flatnonzero(lv == level + int(rng.choice([-2, 0, 1])))
            out.append(int(rng.choice(near)) if near.size and rng.random() < 0.6 else int(rng.integers(0, lay.size)))
            continue
        pick = np.flatnonzero(lv == level - 1) if axis == "y" else np.flatnonzero((lv == level) | (lv == level - 1))
        pick = pick[pick != t]
        nodes = list(pick)
        if axis == "y" and level == 1:
            nodes.append(lay.leader)
        if axis == "x" and 1 <= level <= n:
            nodes += [lay.boundary_left(level), lay.boundary_right(level)]
        out.append(int(rng.choice(nodes)) if nodes else int(rng.integers(0, lay.size)))
    return out


def _graph(rng, edges: dict, lay: NodeLayout, equal: bool, scale: float) -> Graph:
    src = np.array([s for t in sorted(edges) for s in sorted(set(edges[t]))], dtype=np.int64)
    tgt = np.array([t for t in sorted(edges) for _ in sorted(set(edges[t]))], dtype=np.int64)
    order = rng.permutation(src.shape[0]) if rng.random() < 0.3 else np.arange(src.shape[0])
    src, tgt = src[order], tgt[order]
    if equal:
        deg = np.bincount(tgt, minlength=lay.n_cars)
        w = (W * scale) / deg[tgt] if src.size else np.zeros(0)
    else:
        w = rng.uniform(0.1, 2.0, src.shape[0])
    if src.size and rng.random() < 0.04:
        w[int(rng.integers(0, src.size))] = rng.choice([np.nan, np.inf, -np.inf])
    g = make_graph(src, tgt, w, lay.size, canonical=rng.random() < 0.5, equal_split=equal)
    u = rng.random()
    if u < 0.12:
        g = g._replace(src=g.src.astype(np.int32), tgt=g.tgt.astype(np.int32))
    elif u < 0.16:
        g = g._replace(src=g.src.astype(np.int32))
    elif u < 0.19:
        g = g._replace(tsum=None)
    return g


def _sequence(seed: int, steps: int, n: int | None = None):
    """(axis, layout, [(graph, levels), ...]): a tracker's switches, each graph the last one with a few targets'
    in-edges drawn again (or none, or every one)."""
    rng = np.random.default_rng(seed)
    axis = "y" if seed % 2 else "x"
    n = n or int(rng.integers(1, 40))
    lay = NodeLayout(n, int(rng.integers(0, 3)))
    lv = _levels(rng, n)
    bad = float(rng.choice([0.0, 0.0, 0.05, 0.3]))
    edges = {t: _sources(rng, axis, lay, lv, t, bad) for t in range(n)}
    equal, scale = rng.random() < 0.85, 1.0
    out, g = [], None
    for _ in range(steps):
        u = rng.random()
        if u < 0.05:
            lv = _levels(rng, n)  # (the levels change: every target recomputed)
        elif u < 0.1:
            lv = lv.copy()  # (the same levels, another array)
        elif u < 0.12:
            lv = lv.astype(np.int32)
        elif u < 0.14:
            lv = lv.astype(np.int64)
        v = rng.random()
        if g is not None and v < 0.08:
            out.append((g, lv))  # (the very graph again: no target changed)
            continue
        if v < 0.16:
            pass  # (the same edges in a new graph)
        elif v < 0.2:
            edges = {t: _sources(rng, axis, lay, lv, t, bad) for t in range(n)}
        else:
            for t in rng.choice(n, size=int(rng.integers(1, min(n, 6) + 1)), replace=False).tolist():
                edges[t] = _sources(rng, axis, lay, lv, t, float(rng.choice([bad, 0.0, 0.5])))
        if rng.random() < 0.06:
            equal = not equal
        if rng.random() < 0.1:
            scale = float(rng.choice([1.0, 1.0, 1.5, 1.0 + 2.0 ** -40]))  # (in-weights that move)
        g = _graph(rng, edges, lay, equal, scale)
        out.append((g, lv))
    return axis, lay, out


def _owned(a: np.ndarray) -> int | None:
    """The bytes of the array that owns ``a``'s memory (an exact-length result: ``a.nbytes``)."""
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a.nbytes if a.base is None else None


def _describe(v, known: list):
    """What must agree between the two trackers: values to the bit, and which known object ``v`` is (or which
    known array it may share memory with)."""
    if isinstance(v, Graph):
        return ("graph", tuple(name for name, o in known if o is v))
    if isinstance(v, tuple):
        return tuple(_describe(x, known) for x in v)
    if isinstance(v, np.ndarray):
        # (the strides of an empty array are never read: numpy's nonzero gives (8,), numpy.empty (0,))
        return ("array", v.dtype.str, v.shape, v.strides if v.size else None, v.flags.writeable,
                v.flags.c_contiguous, v.tobytes(), _owned(v), tuple(name for name, o in known if o is v),
                tuple(name for name, o in known if isinstance(o, np.ndarray) and np.may_share_memory(o, v)))
    return (type(v).__name__, repr(v))


def _known(tr: AxisTracker, g: Graph, levels, step: int) -> list:
    """The objects an attribute may be after the switch: the inputs, the tracker's constants and its attributes
    before it (by name, so that two trackers compare)."""
    out = [("g", g), ("levels", levels), ("none", tr._none), ("no_edges", tr._no_edges), ("node_w", tr._node_w)]
    out += [(f"g.{f}", getattr(g, f)) for f in ("src", "tgt", "w", "tsum")]
    for name, v in vars(tr).items():
        if isinstance(v, (np.ndarray, Graph)):
            out.append((f"before.{name}", v))
        elif isinstance(v, tuple):
            out += [(f"before.{name}[{i}]", x) for i, x in enumerate(v) if isinstance(x, np.ndarray)]
    return out


def _run(axis: str, lay: NodeLayout, seq, monkeypatch, kernel) -> tuple[list, int]:
    monkeypatch.setattr(kernels, "axis_update", kernel)
    tr = AxisTracker(axis, lay, W)
    states = []
    for step, (g, levels) in enumerate(seq):
        known = _known(tr, g, levels, step)
        tr.update(g, levels)
        states.append({k: _describe(v, known) for k, v in vars(tr).items()})
    return states, tr.updates


def _counting(kernel, seen: dict):
    def call(*args):
        r = kernel(*args)
        key = "declined" if r is None else ("none changed" if r[1] is None else f"flags {r[5]}")
        seen[key] = seen.get(key, 0) + 1
        return r
    return call


def _check(seeds, monkeypatch, kernel, steps=30, n=None) -> dict:
    seen: dict = {}
    for seed in seeds:
        axis, lay, seq = _sequence(seed, steps, n)
        ref, ref_updates = _run(axis, lay, seq, monkeypatch, None)
        got, updates = _run(axis, lay, seq, monkeypatch, _counting(kernel, seen))
        assert updates == ref_updates == len(seq)
        for step, (a, b) in enumerate(zip(ref, got)):
            assert a.keys() == b.keys()
            for k in a:
                assert a[k] == b[k], f"seed {seed} step {step}: {k}"
    return seen


@needs_kernel
def test_the_compiled_switch_leaves_the_numpy_state(monkeypatch):
    kernel = kernels.axis_update
    seen = _check(range(120), monkeypatch, kernel)
    seen_big = _check([1000, 1001], monkeypatch, kernel, steps=25, n=1500)
    for k, v in seen_big.items():
        seen[k] = seen.get(k, 0) + v
    # every path taken: declined, no target changed, and the sub-cases (bit 0: an in-weight moved, bit 1: a violation)
    assert seen.get("declined", 0) > 20 and seen.get("none changed", 0) > 20, seen
    assert all(seen.get(f"flags {f}", 0) > 10 for f in range(4)), seen


@needs_kernel
@pytest.mark.parametrize("wrong", ["flags", "weight", "changed", "T"])
def test_a_wrong_kernel_is_caught(monkeypatch, wrong):
    kernel = kernels.axis_update

    def bad(*args):
        r = kernel(*args)
        if r is None or r[1] is None or r[1].size == 0:
            return r
        T, at, s, t, w, flags = r
        if wrong == "flags":
            flags &= ~1
        elif wrong == "weight":
            w[-1] = np.nextafter(w[-1], np.inf)
        elif wrong == "changed":
            args[2][-1] = not args[2][-1]
        else:
            T = T[:-1].copy()
        return T, at, s, t, w, flags

    with pytest.raises(AssertionError):
        _check(range(40), monkeypatch, bad)


@needs_kernel
def test_the_kernel_declines_inputs_of_another_kind():
    rng = np.random.default_rng(5)
    axis, lay, seq = _sequence(7, 3, 30)
    g0, g1 = seq[0][0], seq[1][0]
    n, size = lay.n_cars, lay.size
    lv = np.ones(n, dtype=np.int64)
    tab = np.zeros(size, dtype=np.int64)
    wi = np.full(n, W)

    def call(**kw):
        a = dict(tsum0=g0.tsum, tsum1=g1.tsum + 1.0, changed=np.empty(size, dtype=bool), src=g1.src, tgt=g1.tgt,
                 w=g1.w, levels=lv, table=tab, wi=wi)
        a.update(kw)
        return kernels.axis_update(*a.values(), axis == "y", np.empty, np.intp, a["src"].dtype, a["tgt"].dtype,
                                   a["w"].dtype)

    assert call() is not None
    bad_tgt = g1.tgt.copy()
    bad_tgt[0] = size
    for kw in (dict(tsum1=g1.tsum.astype(np.int64)), dict(levels=lv.astype(np.int32)), dict(levels=lv[:-1]),
               dict(wi=wi.astype(np.float32)), dict(changed=np.empty(size, dtype=np.uint8)),
               dict(changed=np.empty(size - 1, dtype=bool)), dict(w=np.where(rng.random(g1.w.size) < 2, np.nan, 0.0)),
               dict(wi=np.full(n, np.inf)), dict(tgt=bad_tgt), dict(src=g1.src[::-1][::-1].astype(np.uint64)),
               dict(tsum1=np.tile(g1.tsum, (2, 1)))):
        assert call(**kw) is None, kw


@needs_kernel
@pytest.mark.parametrize("axis", ["y", "x"])
def test_an_edge_into_another_node_changes_no_car(monkeypatch, axis):
    """Hash sums of nodes that are not cars differ (an edge into the leader or a boundary node comes and goes, alone):
    the mask says so, and no car changed (T empty, the edges not read)."""
    n = 6
    lay = NodeLayout(n)
    lv = np.array([1, 1, 2, 2, 3, 3], dtype=np.int64)
    src = np.array([lay.leader, lay.leader, 0, 1, 2, 3])
    tgt = np.arange(n)
    seq = []
    for extra in ([], [(0, lay.leader)], [(1, lay.boundary_left(1)), (0, lay.leader)], [], [(2, 3 * n)]):
        s = np.concatenate((src, [e[0] for e in extra])).astype(np.int64)
        t = np.concatenate((tgt, [e[1] for e in extra])).astype(np.int64)
        deg = np.bincount(t, minlength=lay.size)
        seq.append((make_graph(s, t, W / deg[t], lay.size, canonical=False, equal_split=True), lv))
    seen: dict = {}
    kernel = kernels.axis_update
    ref, _ = _run(axis, lay, seq, monkeypatch, None)
    got, _ = _run(axis, lay, seq, monkeypatch, _counting(kernel, seen))
    assert ref == got
    assert seen == {"none changed": len(seq) - 1}, seen
