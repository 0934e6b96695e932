"""The compiled IDM law (sandbox/model/_kernels.c ``idm_law``) gives the numpy law's very bits, or declines.

:func:`sandbox.model.idm.idm_y` runs the kernel when it is built (one body length for every car) and falls back to its
numpy code where it declines; here each call is compared with the same call with the kernel off
(``kernels.idm_law`` None: the numpy code, the reference) on random graphs of both index widths: single file (one
node ahead of every car, numpy's every-car path), cars with no node ahead (its free-road path, the others on their
subsets), several nodes ahead of a car, ties among them (the first edge wins, as numpy's stable sort has it), sources
behind and level with their target, stopped and reversing cars, zeros of both signs, gaps under the smallest one the
law divides by, integer parameters, one body length for every car and each car its own (vehicle classes). Where the kernel must decline (a NaN or an infinity reaching a command, an index
out of range, inputs of another kind) it returns False, and the law's result (or its error) is the numpy law's; a NaN
position is no node ahead in both (a comparison, not a sum), and an infinity that leaves every command finite (a
node ahead pulling away infinitely fast) is IEEE's in both: there the kernel runs.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import random_edges

from sandbox.model import kernels
from sandbox.model.graphs import Graph, NodeLayout
from sandbox.model.idm import idm_params, idm_y
from sandbox.model.law_interface import LawInput

needs_kernels = pytest.mark.skipif(kernels.idm_law is None, reason="sandbox.model._kernels is not built here")

PARAMS = [{}, {"v0": 15, "T": 1, "s0": 2, "a": 1, "b": 1.5, "delta": 4},
          {"v0": 20.0, "T": 1.2, "s0": 0.0, "a": 0.8, "b": 2.0, "delta": 3.5}]


def _bits(a) -> tuple:
    a = np.asarray(a)
    return a.dtype.str, a.shape, a.tobytes()


def _input(g: Graph, node_y, node_vy, y, vy, length=4.5, lengths=None) -> LawInput:
    n, size = y.shape[0], node_y.shape[0]
    zeros = np.zeros(n)
    return LawInput(axis="y", t_s=0.0, dt_s=0.1, ids=np.arange(n), x_m=zeros, y_m=y, vx_mps=zeros, vy_mps=vy,
                    leader_y_m=float(node_y[n]) if size > n else 0.0, leader_vy_mps=10.0, graph=g,
                    layout=NodeLayout(n),
                    node_x_m=np.zeros(size), node_y_m=node_y, node_vy_mps=node_vy, node_vx_mps=np.zeros(size),
                    levels=np.ones(n, dtype=np.int64), x_f=zeros, g_y_m=zeros, g_x_m=zeros, C=zeros, W=1.0,
                    car_length_m=length, car_width_m=1.8, lengths_m=lengths)


def _numpy(monkeypatch, inp: LawInput, params):
    """The law's numpy code on ``inp`` (the kernel off), or the error it raises."""
    with monkeypatch.context() as m:
        m.setattr(kernels, "idm_law", None)
        try:
            return idm_y(inp, params)
        except Exception as exc:  # noqa: BLE001 - the numpy code's own error is the reference
            return type(exc)


def _ran(inp: LawInput, params) -> bool:
    """Whether the kernel itself gives a command for ``inp`` (it ran and did not decline)."""
    p = idm_params(params)
    pw = (np.maximum(inp.vy_mps, 0.0) / p["v0"]) ** p["delta"]
    g = inp.graph
    return kernels.idm_law(np.empty(inp.y_m.shape[0]), g.src, g.tgt, inp.node_y_m, inp.node_vy_mps, inp.y_m,
                           inp.vy_mps, pw, inp.car_length_m, p["s0"], p["T"], 2.0 * np.sqrt(p["a"] * p["b"]), p["a"],
                           1e-3, inp.lengths_m)


def _single_file(rng, n: int, dtype) -> tuple:
    """A platoon: car i follows node i - 1 (car 0 the leader, node n), spread around the equilibrium gap."""
    size = n + 1
    y = np.cumsum(-rng.uniform(5.0, 30.0, n))
    node_y = np.concatenate((y, [rng.uniform(1.0, 30.0)]))
    src = np.concatenate(([n], np.arange(n - 1))).astype(dtype)
    g = Graph(src, np.arange(n).astype(dtype), np.ones(n))
    node_vy = rng.uniform(0.0, 15.0, size)
    return g, node_y, node_vy, y.copy(), node_vy[:n].copy()


@needs_kernels
@pytest.mark.parametrize("dtype", [np.int64, np.int32])
@pytest.mark.parametrize("ordered", [False, True])
def test_the_compiled_law_is_the_numpy_law(monkeypatch, dtype, ordered):
    rng = np.random.default_rng(2600 + 2 * ordered + (dtype is np.int32))
    kinds = {"single file": 0, "several ahead": 0, "someone without": 0}
    for trial in range(80):
        params = PARAMS[trial % len(PARAMS)]
        if trial % 4 == 0:
            g, node_y, node_vy, y, vy = _single_file(rng, int(rng.integers(1, 300)) if trial % 20 else 2000, dtype)
        else:
            n = int(rng.integers(1, 120))
            size = n + 1 + int(rng.integers(0, 2 * n + 1))
            g = random_edges(rng, n, size, dtype, ordered)
            # (positions on a coarse grid: ties among the nodes ahead, and sources level with their target)
            node_y = np.round(rng.uniform(-200.0, 200.0, size), 0 if trial % 3 else 1)
            node_vy = rng.normal(8.0, 6.0, size)
            y, vy = node_y[:n].copy(), node_vy[:n].copy()
            vy[rng.random(n) < 0.1] = -0.0
            vy[rng.random(n) < 0.1] = 0.0
        n = y.shape[0]
        lengths = (None, rng.choice([2.0, 4.5, 12.0], n), rng.uniform(0.0, 15.0, n))[trial % 3]
        inp = _input(g, node_y, node_vy, y, vy, length=[4.5, 4, 0.0][trial % 3], lengths=lengths)
        assert _ran(inp, params) is True, trial  # (the kernel ran)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # (where the kernel runs, numpy would have warned of nothing)
            want = _numpy(monkeypatch, inp, params)
        assert _bits(idm_y(inp, params)) == _bits(want), trial
        dy = node_y[g.src] - node_y[g.tgt]
        ahead = np.bincount(g.tgt[dy > 0].astype(np.int64), minlength=y.shape[0])
        kinds["single file"] += bool(trial % 4 == 0)
        kinds["several ahead"] += bool((ahead > 1).any())
        kinds["someone without"] += bool((ahead == 0).any())
    assert min(kinds.values()) >= 5, kinds  # (every path of the numpy law was compared)


@needs_kernels
def test_where_the_kernel_declines_the_law_is_the_numpy_law(monkeypatch):
    rng = np.random.default_rng(26)
    g, node_y, node_vy, y, vy = _single_file(rng, 40, np.int64)
    n, size = 40, 41

    def spoiled(a, i, value):
        a = a.copy()
        a[i] = value
        return a

    # Where an infinity leaves every command finite, IEEE's arithmetic is the same in both and the kernel runs: a NaN
    # position is no node ahead (a comparison: the two cars it touches drive on the free-road term), a node ahead
    # pulling away infinitely fast leaves max(0, -inf) = 0 of the closing term, an infinite body a gap below the
    # smallest one the law divides by.
    runs = ("NaN in a node's position", "inf in a node ahead's speed", "an infinite body")
    cases = {  # name: (graph, node_y, node_vy, y, vy, body length, lengths)
        "NaN in a car's speed": (g, node_y, node_vy, y, spoiled(vy, 3, np.nan), 4.5, None),
        "inf in a car's speed": (g, node_y, node_vy, y, spoiled(vy, 4, np.inf), 4.5, None),
        "NaN in a node's position": (g, spoiled(node_y, 5, np.nan), node_vy, y, vy, 4.5, None),
        "inf in a node ahead's speed": (g, node_y, spoiled(node_vy, 6, np.inf), y, vy, 4.5, None),
        "-inf in a node ahead's speed": (g, node_y, spoiled(node_vy, 6, -np.inf), y, vy, 4.5, None),
        "NaN in a car's position": (g, node_y, node_vy, spoiled(y, 8, np.nan), vy, 4.5, None),
        "a closing speed's overflow": (g, node_y, spoiled(node_vy, 9, -1.7e308), y, spoiled(vy, 10, 1.7e308), 4.5,
                                       None),
        "an infinite body": (g, node_y, node_vy, y, vy, float("inf"), None),
        "a NaN body": (g, node_y, node_vy, y, vy, float("nan"), None),
        "a target beyond the cars": (g._replace(tgt=np.where(np.arange(n) == 4, n, g.tgt)), node_y, node_vy, y, vy,
                                     4.5, None),
        "a negative source": (g._replace(src=np.where(np.arange(n) == 0, -1, g.src)), node_y, node_vy, y, vy, 4.5,
                              None),
        "a source beyond the nodes": (g._replace(src=np.where(np.arange(n) == 2, size, g.src)), node_y, node_vy, y,
                                      vy, 4.5, None),
        "indices of two widths": (g._replace(src=g.src.astype(np.int32)), node_y, node_vy, y, vy, 4.5, None),
        "unsigned indices": (g._replace(src=g.src.astype(np.uint64), tgt=g.tgt.astype(np.uint64)), node_y, node_vy,
                             y, vy, 4.5, None),
        "float32 nodes": (g, node_y.astype(np.float32), node_vy, y, vy, 4.5, None),
        "strided nodes": (g, np.repeat(node_y, 2)[::2], node_vy, y, vy, 4.5, None),
        "nodes of two lengths": (g, node_y, node_vy[:-1], y, vy, 4.5, None),
        "short positions": (g, node_y, node_vy, y[:-1], vy, 4.5, None),
        "a list of speeds": (g, node_y, node_vy, y, vy.tolist(), 4.5, None),
        "a body length as text": (g, node_y, node_vy, y, vy, "4.5", None),
        "a NaN class length": (g, node_y, node_vy, y, vy, 4.5, spoiled(np.full(n, 4.5), 7, np.nan)),
        "class lengths of another length": (g, node_y, node_vy, y, vy, 4.5, np.full(n - 1, 4.5)),
        "integer class lengths": (g, node_y, node_vy, y, vy, 4.5, np.full(n, 4)),
    }
    for name, (graph, ny, nvy, yy, vv, length, lengths) in cases.items():
        inp = _input(graph, ny, nvy, yy, vv, length, lengths)
        if not isinstance(vv, list):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # (numpy's power overflows on the way to an infinite speed's)
                assert _ran(inp, {}) is (name in runs), name
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (numpy's own warnings on the way to its NaN)
            want = _numpy(monkeypatch, inp, {})
            got = idm_y(inp, {}) if not isinstance(want, type) else None
        if isinstance(want, type):
            with pytest.raises(want), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                idm_y(inp, {})
        else:
            assert _bits(got) == _bits(want), name
