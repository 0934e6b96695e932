"""The compiled consensus law (sandbox/model/_kernels.c ``consensus_law``) gives the numpy law's very bits, or declines.

:func:`sandbox.model.laws.y_acceleration` and :func:`~sandbox.model.laws.x_acceleration` run the kernel when it is
built and fall back to their numpy code where it declines; here each is compared with the same call with the kernel
off (``kernels.consensus_law`` None: the numpy code, the reference) on random graphs of both index widths, targets
in order (a target met again after another) and in any order, sources beyond the cars (leader, boundary cars),
spacings and formation terms as floats, 0-d arrays, one-value arrays and per-car arrays, integer gains. Where the
kernel must decline (a NaN or an infinity in a node value or a result, an index out of range, inputs of another
kind) it returns False, and the law's result (or its error) is the numpy law's, bit for bit.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import random_edges

from sandbox.model import kernels
from sandbox.model.graphs import Graph
from sandbox.model.laws import x_acceleration, y_acceleration

needs_kernels = pytest.mark.skipif(kernels.consensus_law is None, reason="sandbox.model._kernels is not built here")


def _bits(a) -> tuple:
    a = np.asarray(a)
    return a.dtype.str, a.shape, a.tobytes()


def _graph(rng, n: int, size: int, dtype, ordered: bool) -> Graph:
    return random_edges(rng, n, size, dtype, ordered, zeros=True)


def _spacing(rng, n: int, which: int):
    """g (or C) in each form the laws accept: a float, a 0-d array, a one-value array, per car, zero per car."""
    return [float(rng.uniform(1.0, 9.0)), np.asarray(rng.uniform(1.0, 9.0)), rng.uniform(1.0, 9.0, 1),
            rng.uniform(1.0, 9.0, n), np.zeros(n), -0.0][which % 6]


def _numpy(monkeypatch, law, *args):
    """The law's numpy code on ``args`` (the kernel off), or the error it raises."""
    with monkeypatch.context() as m:
        m.setattr(kernels, "consensus_law", None)
        try:
            return law(*args)
        except Exception as exc:  # noqa: BLE001 - the numpy code's own error is the reference
            return type(exc)


def _kernel_args(g: Graph, q, p, k, b, g_s, C, n: int):
    return np.empty(n), g.src, g.tgt, g.w, q, p, k, b, g_s, C


@needs_kernels
@pytest.mark.parametrize("dtype", [np.int64, np.int32])
@pytest.mark.parametrize("ordered", [False, True])
def test_the_compiled_laws_are_the_numpy_laws(monkeypatch, dtype, ordered):
    rng = np.random.default_rng(260 + 2 * ordered + (dtype is np.int32))
    for trial in range(60):
        n = int(rng.integers(1, 200)) if trial % 15 else 3000
        size = n + 1 + int(rng.integers(0, 2 * n + 1))  # leader and boundary cars beyond the cars
        g = _graph(rng, n, size, dtype, ordered)
        q, p = rng.normal(0.0, 40.0, size), rng.normal(0.0, 3.0, size)
        k, b = (float(rng.uniform(0.01, 3.0)), float(rng.uniform(0.01, 3.0))) if trial % 7 else (1, 2)
        g_s, C = _spacing(rng, n, trial), _spacing(rng, n, trial // 6) if trial % 5 else rng.normal(0.0, 1.0, n)
        assert kernels.consensus_law(*_kernel_args(g, q, p, k, b, g_s, None, n)) is True  # (the kernel ran)
        assert kernels.consensus_law(*_kernel_args(g, q, p, k, b, g_s, C, n)) is True
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # (where the kernel runs, numpy would have warned of nothing)
            want_y = _numpy(monkeypatch, y_acceleration, g, q, p, n, k, b, g_s)
            want_x = _numpy(monkeypatch, x_acceleration, g, q, p, n, k, b, g_s, C)
        assert _bits(y_acceleration(g, q, p, n, k, b, g_s)) == _bits(want_y), trial
        assert _bits(x_acceleration(g, q, p, n, k, b, g_s, C)) == _bits(want_x), trial


@needs_kernels
def test_where_the_kernel_declines_the_law_is_the_numpy_law(monkeypatch):
    rng = np.random.default_rng(26)
    n, size = 40, 121
    g = _graph(rng, n, size, np.int64, False)
    src_cars = Graph(rng.integers(0, n, 200), rng.integers(0, n, 200), rng.uniform(0.1, 1.0, 200))
    q, p = rng.normal(0.0, 40.0, size), rng.normal(0.0, 3.0, size)
    g_s, C = rng.uniform(1.0, 9.0, n), rng.normal(0.0, 1.0, n)

    def spoiled(i, value):
        a = q.copy()
        a[i] = value
        return a

    cases = {  # name: (graph, q, p, k, b, g, C)
        "NaN in a car": (g, spoiled(3, np.nan), p, 0.4, 1.2, g_s, C),
        "inf in a car": (g, spoiled(5, np.inf), p, 0.4, 1.2, g_s, C),
        "-inf in a node no edge reads": (src_cars, spoiled(size - 1, -np.inf), p, 0.4, 1.2, g_s, C),
        "NaN in a node no edge reads": (src_cars, spoiled(size - 1, np.nan), p, 0.4, 1.2, g_s, C),
        "a node value's overflow": (g, spoiled(0, 1e308), p, 3.0, 1.2, g_s, C),
        "a difference's overflow": (g, np.where(np.arange(size) % 2, 1.7e308, -1.7e308), p, 1.0, 0.0, g_s, C),
        "NaN in the spacing": (g, q, p, 0.4, 1.2, np.where(np.arange(n) == 7, np.nan, g_s), C),
        "inf in the formation term": (g, q, p, 0.4, 1.2, g_s, np.where(np.arange(n) == 9, np.inf, C)),
        "a NaN spacing": (g, q, p, 0.4, 1.2, float("nan"), C),
        "an infinite gain": (g, q, p, float("inf"), 1.2, g_s, C),
        "a target beyond the cars": (g._replace(tgt=np.where(np.arange(g.n_edges) == 4, n, g.tgt)),
                                     q, p, 0.4, 1.2, 2.0, 1.0),
        "a negative source": (g._replace(src=np.where(np.arange(g.n_edges) == 0, -1, g.src)), q, p, 0.4, 1.2, g_s, C),
        "a source beyond the nodes": (g._replace(src=np.where(np.arange(g.n_edges) == 2, size, g.src)),
                                      q, p, 0.4, 1.2, g_s, C),
        "indices of two widths": (g._replace(src=g.src.astype(np.int32)), q, p, 0.4, 1.2, g_s, C),
        "unsigned indices": (g._replace(src=g.src.astype(np.uint64), tgt=g.tgt.astype(np.uint64)),
                             q, p, 0.4, 1.2, g_s, C),
        "float32 nodes": (g, q.astype(np.float32), p, 0.4, 1.2, g_s, C),
        "strided nodes": (g, np.repeat(q, 2)[::2], p, 0.4, 1.2, g_s, C),
        "strided weights": (g._replace(w=np.repeat(g.w, 2)[::2]), q, p, 0.4, 1.2, g_s, C),
        "short weights": (g._replace(w=g.w[:-1]), q, p, 0.4, 1.2, g_s, C),
        "nodes of two lengths": (g, q, p[:-1], 0.4, 1.2, g_s, C),
        "a list of nodes": (g, q.tolist(), p, 0.4, 1.2, g_s, C),
        "float32 spacings": (g, q, p, 0.4, 1.2, g_s.astype(np.float32), C),
        "integer spacings": (g, q, p, 0.4, 1.2, np.arange(n), C),
        "an integer spacing": (g, q, p, 0.4, 1.2, 8, C),
        "spacings of another length": (g, q, p, 0.4, 1.2, g_s[:-1], C),
        "a float32 gain": (g, q, p, np.float32(0.4), 1.2, g_s, C),
        "a boolean gain": (g, q, p, True, 1.2, g_s, C),
        "a huge integer gain": (g, q, p, 2**60 + 1, 1.2, g_s, C),
    }
    for name, (graph, qq, pp, k, b, gg, cc) in cases.items():
        got = [kernels.consensus_law(np.empty(n), graph.src, graph.tgt, graph.w, qq, pp, k, b, gg, c)
               for c in (None, cc)]
        assert got == ([True, False] if name == "inf in the formation term" else [False, False]), name  # (Y reads no C)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for law, extra in ((y_acceleration, ()), (x_acceleration, (cc,))):
                want = _numpy(monkeypatch, law, graph, qq, pp, n, k, b, gg, *extra)
                try:
                    have = law(graph, qq, pp, n, k, b, gg, *extra)
                except Exception as exc:  # noqa: BLE001 - the same error as the numpy code's
                    have = type(exc)
                if isinstance(want, type):
                    assert have is want, name
                else:
                    assert _bits(have) == _bits(want), name
    out = np.zeros(n)
    assert kernels.consensus_law(np.frombuffer(out.tobytes()), g.src, g.tgt, g.w, q, p, 0.4, 1.2, g_s, None) is False
    assert kernels.consensus_law(np.empty(0), g.src[:0], g.tgt[:0], g.w[:0], q, p, 0.4, 1.2, 1.0, None) is False
    with pytest.raises(TypeError):
        kernels.consensus_law(out, g.src, g.tgt, g.w, q, p, 0.4, 1.2, g_s)
