"""The ideal twin: the paper's linear system, integrated beside the physical run.

Pure numpy/scipy. The twin has point-mass cars (no contacts, no walls, no
size) that obey eq. (2) and eq. (4) exactly, on the graphs, targets (g_y, g_x,
C) and exogenous nodes (leader, boundary cars, obstacles) the physical run
has at each tick. Between two ticks the graphs and targets are constant and
every source moves at constant speed, so one tick of

    q' = p,   p' = -k (L~ q - S q_src(s)) - b (L~ p - S p_src) + k h,   q_src(s) = q_src + p_src s

(``S`` the weights of the edges from non-car sources, ``h = -g_y`` for Y and
``g_x C`` for X) is solved exactly: with ``f0 = k S q_src + b S p_src + k h``
and ``f1 = k S p_src``, ``z(dt) = Phi z + Psi1 f0 + Psi2 f1`` where Phi, Psi1,
Psi2 are blocks of ``expm([[Gamma, E, 0], [0, 0, I], [0, 0, 0]] dt)`` (Van
Loan), recomputed only when the graph (edges or weights) changes and folded
with the source weights into one matrix, so a tick is one matrix-vector product.

Above ``exact_limit`` cars the twin is instead **the per-tick map the simulator
integrates** (:mod:`sandbox.model.discrete`): the command ``a = -k L~ q - b L~ p +
(sources) + k h`` is computed once from the tick's state and held over the
``m = substeps`` physics steps, each moving with the old velocity and then updating
it, which sums to ``q += dt p + c a``, ``v += dt a`` with ``c = dt^2 (m-1)/(2m)``. It
matches the simulator's integration exactly (without contacts and walls) and costs
two sparse products a tick; it is *not* the continuous system (see
:attr:`IdealTwin.method`).

With delays (``laws.reaction_delay_s``, ``sensing.delay_s``, in whole ticks ``d_r`` and
``d_s``) the twin is always that per-tick map, with the delays the run applies
(:mod:`sandbox.model.delay`): the command of tick ``t`` is computed from the values
``sigma = k q + b p`` of ``d_r`` ticks ago for the car itself and of ``d_r + d_s`` ticks ago for
its sources, ``a_t = -(W_i sigma_i(t - d_r) - sum_j w_ij sigma_j(t - d_r - d_s)) + k h_t`` (graph and
targets of tick ``t``; the values before the first tick are the initial ones). A continuous
delayed system has no matrix-exponential step, and the sampled one is what the sandbox integrates.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import scipy.linalg as sla

from sandbox.model import kernels
from sandbox.model.analysis import gamma_matrix, reduced_laplacian
from sandbox.model.binsums import BinSums
from sandbox.model.binsums import supported as binsums_supported
from sandbox.model.graphs import Graph
from sandbox.model.laws import neighbour_delayed_laplacian_apply

__all__ = ["AxisTwin", "IdealTwin"]


def _laplacian(g: Graph, values: np.ndarray, n_cars: int) -> np.ndarray:
    """:func:`sandbox.model.graphs.laplacian_apply` with ``take`` for the gathers (the same values, ~1 us less each),
    the difference and the product in place (the same operations, no temporaries); from :data:`_SCAN_CARS` cars the
    per-target sums by :func:`_edge_sums` (bincount's very sums)."""
    d = values.take(g.tgt)
    d -= values.take(g.src)
    d *= g.w  # (w * d: * commutes)
    if n_cars >= _SCAN_CARS:
        return _edge_sums(g.tgt, d, n_cars)
    return np.bincount(g.tgt, weights=d, minlength=n_cars)


_PLAN_TICKS = 32
"""Ticks in a row on one graph object after which the twin sums its edges per target by a
:class:`sandbox.model.binsums.BinSums` (bincount's very sums without its scans), for graphs of
:data:`_PLAN_EDGES` edges or more, below :data:`_SCAN_CARS` cars. Measured at 1,000 cars: the sums of 4,700
edges 3.3 us against bincount's 7.0, the plan's stable sort ~50 us, paid back after ~14 ticks; on the steady
workload, whose graphs last ~6 ticks, a plan after 4 ticks made the twin 13 % slower, after 32 it costs at most
about 1.5 us a tick of a graph that lives just that long. At 10,000 cars no gain (the sort of 48,000 targets not
paid back in the benchmark's 100 ticks; np.add.at stands there already)."""

_PLAN_EDGES = 2048
"""Edges from which the kernel's fixed cost (~1.5 us a call) is below what it saves on bincount (1,000 edges:
2.1 us against 1.9)."""


def _planned_laplacian(plan: list, g: Graph, values: np.ndarray, n_cars: int) -> np.ndarray:
    """:func:`_laplacian` with the per-target sums by the graph's :class:`BinSums` once it has one (``plan``:
    [graph, ticks seen, BinSums or None], kept by the caller): the same products, the same sums."""
    if plan[0] is not g:
        plan[0], plan[1], plan[2] = g, 0, None
    plan[1] += 1
    sums = plan[2]
    if sums is None:
        if (plan[1] != _PLAN_TICKS or n_cars >= _SCAN_CARS or g.tgt.shape[0] < _PLAN_EDGES
                or not binsums_supported()):
            return _laplacian(g, values, n_cars)
        try:
            sums = plan[2] = BinSums(g.tgt, n_cars)
        except ValueError:  # (targets beyond the cars: the general code, as it is)
            plan[1] = _PLAN_TICKS + 1
            return _laplacian(g, values, n_cars)
    d = values.take(g.tgt)
    d -= values.take(g.src)
    d *= g.w
    return sums.of_float64(d)  # (d: float64, one value an edge, as the in-place products keep it)


def _edge_sums(tgt: np.ndarray, d: np.ndarray, n_cars: int) -> np.ndarray:
    """``np.bincount(tgt, weights=d, minlength=n_cars)`` for targets in ``[0, n_cars)``: ``np.add.at`` into zeros adds
    each edge's term to its target in edge order from +0.0, as bincount does (the same sums, bit for bit; ~25 %
    less time alone on a few thousand edges and more; inside the default run, with the node range below, the twin
    -9 % at 10,000 cars, against -1 % with the node range alone; nothing measurable at 1,000)."""
    out = np.zeros(n_cars)
    with np.errstate(invalid="ignore", over="ignore"):  # (bincount's sums warn of nothing: inf + -inf is NaN there too)
        np.add.at(out, tgt, d)
    return out


_SCAN_CARS = 4096
"""Cars from which the twin computes the node values only up to the graph's highest source (:func:`_source_end`, one
scan of each new graph), sums per target by ``np.add.at`` (:func:`_edge_sums`) and keeps -g_y and k (-g_y)
(:meth:`IdealTwin._neg_g_y`); below, as before (measured inside the default run, thread CPU time of the twin's
observer: 10,000 cars -9 %, 1,000 cars within the noise or up to +3 %)."""


def _source_end(g: Graph, n_cars: int) -> int:
    """One past the highest node ``g`` reads (its sources; its targets are cars): at least ``n_cars``."""
    return max(int(g.src.max()) + 1, n_cars) if g.src.shape[0] else n_cars


def _sigma_into(out: np.ndarray, q: np.ndarray, p: np.ndarray, k: float, b: float) -> None:
    """``out[:] = k * q + b * p`` (the same two products and one sum, into ``out``)."""
    np.multiply(q, k, out=out)
    out += np.multiply(p, b)


class AxisTwin:
    """One axis of the twin: positions ``q`` and velocities ``p`` of the cars."""

    def __init__(self, q: np.ndarray, p: np.ndarray, k: float, b: float, dt_s: float, substeps: int,
                 exact_limit: int, reaction_ticks: int = 0, sensing_ticks: int = 0):
        self.n = int(np.asarray(q).shape[0])
        self.z = np.concatenate((np.asarray(q, dtype=float), np.asarray(p, dtype=float)))
        self.k, self.b, self.dt, self.substeps = k, b, dt_s, substeps
        self.reaction_ticks, self.sensing_ticks = int(reaction_ticks), int(sensing_ticks)
        delayed = self.reaction_ticks > 0 or self.sensing_ticks > 0
        self.exact = self.n <= exact_limit and not delayed
        # The values sigma = k q + b p over the nodes, newest last (module docstring: delays).
        self._sigma: deque | None = (deque(maxlen=self.reaction_ticks + self.sensing_ticks + 1)
                                     if delayed else None)
        self._key: tuple | None = None
        self._graph: Graph | None = None
        self._T: np.ndarray | None = None
        self._ext: np.ndarray | None = None
        self._ends: tuple | None = None
        """(graph, :func:`_source_end` of it) of the last graph stepped on without delays."""

    @property
    def q(self) -> np.ndarray:
        return self.z[:self.n]

    @property
    def p(self) -> np.ndarray:
        return self.z[self.n:]

    def _transition(self, g: Graph) -> None:
        """One matrix T with ``z(dt) = T [z, q_ext, p_ext, h]`` for this graph (ext: the non-car sources)."""
        n, k, b = self.n, self.k, self.b
        G = gamma_matrix(reduced_laplacian(g, n).toarray(), k, b)
        M = np.zeros((4 * n, 4 * n))
        M[:2 * n, :2 * n] = G
        M[n:2 * n, 2 * n:3 * n] = np.eye(n)
        M[2 * n:3 * n, 3 * n:] = np.eye(n)
        E = sla.expm(M * self.dt)
        Phi, Psi1, Psi2 = E[:2 * n, :2 * n], E[:2 * n, 2 * n:3 * n], E[:2 * n, 3 * n:]
        ext_edges = g.src >= n
        ext = np.unique(g.src[ext_edges])
        m = ext.shape[0]
        S = np.zeros((n, m))
        np.add.at(S, (g.tgt[ext_edges], np.searchsorted(ext, g.src[ext_edges])), g.w[ext_edges])
        # f0 = k S q_ext + b S p_ext + k h,  f1 = k S p_ext.
        self._T = np.hstack((Phi, k * Psi1 @ S, (b * Psi1 + k * Psi2) @ S, k * Psi1))
        self._ext = ext

    def prepare(self, g: Graph) -> bool:
        """Make the transition matrix current for ``g``; True when it had to be rebuilt."""
        if g is self._graph:
            return False
        key = (g.src.tobytes(), g.tgt.tobytes(), g.w.tobytes())
        self._graph = g
        if key == self._key:
            return False
        self._transition(g)
        self._key = key
        return True

    def _source_end(self, g: Graph) -> int:
        """:func:`_source_end` of ``g``, kept while the graph is the same object (its arrays are never written)."""
        c = self._ends
        if c is None or c[0] is not g:
            c = self._ends = (g, _source_end(g, self.n))
        return c[1]

    def inputs(self, q_nodes: np.ndarray, p_nodes: np.ndarray, h: np.ndarray) -> tuple:
        ext = self._ext
        return self.z, q_nodes[ext], p_nodes[ext], h

    def step(self, g: Graph, q_nodes: np.ndarray, p_nodes: np.ndarray, h: np.ndarray,
             kh: np.ndarray | None = None) -> None:
        """Advance one tick on graph ``g``; ``q_nodes``/``p_nodes`` hold the non-car sources' values (``kh``:
        ``np.multiply(h, k)`` when the caller keeps it, read-only)."""
        n, k, b = self.n, self.k, self.b
        if self.exact:
            self.prepare(g)
            self.z = self._T @ np.concatenate(self.inputs(q_nodes, p_nodes, h))
            return
        # The held-command map (module docstring): one command per tick, m explicit substeps summed.
        dt, m = self.dt, self.substeps
        c = dt * dt * (m - 1) / (2 * m)
        q, p = self.z[:n], self.z[n:]
        hist = self._sigma
        # sigma = k q + b p over the nodes: the sources' from q_nodes/p_nodes, the cars' from the twin
        # (written into one array slice by slice: the same products and sums, no node-long temporaries).
        u = np.empty(np.shape(q_nodes)[0])
        # Without delays only the nodes the graph reads (cars and sources, all below its source end) are needed:
        # the others' values are never read (each node's value is its own two products and sum, so the ones
        # read are the same). With delays, older ticks' values are read on later graphs: every node.
        hi = self._source_end(g) if hist is None and n >= _SCAN_CARS else u.shape[0]
        _sigma_into(u[n:hi], np.asarray(q_nodes, dtype=float)[n:hi], np.asarray(p_nodes, dtype=float)[n:hi], k, b)
        _sigma_into(u[:n], q, p, k, b)
        if hist is None:
            if kh is None:
                a = np.multiply(h, k)  # (= -L u + k h: IEEE's x - y is x + (-y), and + commutes)
                a -= _laplacian(g, u, n)
            else:  # (the same k h, kept by the caller; a new array: bincount of no edges is an integer zero)
                a = np.subtract(kh, _laplacian(g, u, n))
        else:
            if not hist:  # the initial values stand for every t < tau
                hist.extend([u] * hist.maxlen)
            else:
                hist.append(u)
            own = hist[-1 - self.reaction_ticks]
            a = -neighbour_delayed_laplacian_apply(g, own, hist[0], n) + k * h
        # z = (q + dt p + c a, p + dt a), each in that order, written into one new array (no concatenate).
        z = np.empty(2 * n)
        zq, zp = z[:n], z[n:]
        np.multiply(p, dt, out=zq)
        np.add(q, zq, out=zq)
        zq += c * a
        np.multiply(a, dt, out=zp)
        np.add(p, zp, out=zp)
        self.z = z


_PAIR_CARS = _SCAN_CARS
"""Cars from which each axis steps alone again (:meth:`AxisTwin.step`): measured inside the default switching run at
10,000 cars, the joint state gained nothing (thread CPU time of the twin's observer, base7's and this one side by
side 0.98, run by run 0.99) and its kept arrays (1.4 MB at 10,000 cars, where the per-axis step reuses the
allocator's hot blocks) may cost more than that in another process (the stage split, separate processes: +5-10 %);
at 1,000 cars it gains 5-10 %."""


class _HeldPair:
    """Both axes of the held-command map without delays in one ``(2, 2n)`` state (row 0 the Y axis' ``z``, row 1 the
    X axis'; :attr:`AxisTwin.z` of each axis is its row, updated in place): the cars' sigma, the targets' term and
    the ``z`` update as one operation over both rows instead of one per axis, into arrays kept from tick to tick.
    Each value is the same operations on the same operands as :meth:`AxisTwin.step` (an array of the gains per row
    multiplies as the scalar gain does), so the same bits; the Laplacians stay one per axis (:func:`_laplacian`)."""

    def __init__(self, y: AxisTwin, x: AxisTwin):
        n = y.n
        self.Z = np.stack((y.z, x.z))
        y.z, x.z = self.Z[0], self.Z[1]
        self.rows = (y.z, x.z)
        """The rows handed to the axes: an axis whose ``z`` is no longer its row was given a new state."""
        self.Q, self.P = self.Z[:, :n], self.Z[:, n:]
        self.K = np.array([[y.k], [x.k]], dtype=float)
        self.B = np.array([[y.b], [x.b]], dtype=float)
        # (Rows of longer rows, so that no operation runs as one loop over 2n values: numpy's SIMD blocks and tail would
        # fall elsewhere than in each axis' loop over n, and which NaN a NaN + NaN keeps depends on that place.)
        self.A, self.T, self.G = (np.empty((2, n + 1))[:, :n] for _ in range(3))
        # (Rows as views once: an operation on two (2, n) arrays goes through numpy's general iterator and costs
        # more than one per row; by a scalar or a column it costs less than two.)
        self.q, self.p, self.a, self.t, self.g = (tuple(v) for v in (self.Q, self.P, self.A, self.T, self.G))
        self.U: np.ndarray | None = None
        self.Uc: np.ndarray | None = None
        self.uc: tuple = ()
        self.n, self.ky, self.by, self.kx, self.bx = n, y.k, y.b, x.k, x.b
        self._nodes: tuple | None = None
        """:meth:`_node_views` of the last node arrays."""
        dt, m = y.dt, y.substeps
        self.dt, self.c = dt, dt * dt * (m - 1) / (2 * m)
        self.plans = ([None, 0, None], [None, 0, None])
        """Per axis [graph, ticks in a row, BinSums or None] (:func:`_planned_laplacian`)."""

    def _node_views(self, node_y, node_vy, node_x, node_vx, hi_y: int, hi_x: int) -> tuple:
        """(the node arrays, the source ends, per axis (sigma's slice, q's, p's, a scratch row, k, b), or None when a
        node array is no float64 one): the views stay valid while the run refills the same arrays in place."""
        n, U = self.n, self.U
        views = None
        if all(isinstance(v, np.ndarray) and v.dtype == np.float64 for v in (node_y, node_vy, node_x, node_vx)):
            views = tuple((U[r, n:hi], q[n:hi], p[n:hi], np.empty(U[r, n:hi].shape[0]), k, b)
                          for r, q, p, hi, k, b in ((0, node_y, node_vy, hi_y, self.ky, self.by),
                                                    (1, node_x, node_vx, hi_x, self.kx, self.bx)))
        return node_y, node_vy, node_x, node_vx, hi_y, hi_x, views

    @staticmethod
    def fits(y: AxisTwin, x: AxisTwin) -> bool:
        """Both states float64 arrays of ``2n`` values, one ``dt`` and one substep count (as the twin builds them;
        anything else steps each axis alone)."""
        z, w = y.z, x.z
        return (isinstance(z, np.ndarray) and isinstance(w, np.ndarray) and z.dtype == w.dtype == np.float64
                and z.shape == w.shape == (2 * y.n,) and y.n == x.n and y.dt == x.dt and y.substeps == x.substeps)

    def current(self, y: AxisTwin, x: AxisTwin) -> bool:
        r = self.rows
        return y.z is r[0] and x.z is r[1]

    def step(self, y: AxisTwin, x: AxisTwin, gy: Graph, gx: Graph, node_y, node_vy, node_x, node_vx,
             hy: np.ndarray, khy: np.ndarray | None, hx: np.ndarray) -> None:
        """:meth:`AxisTwin.step` of both axes (held-command map, no delays; ``node_y``, ``node_x`` as long)."""
        n = y.n
        size = node_y.shape[0]
        U = self.U
        if U is None or U.shape[1] != size:
            U = self.U = np.empty((2, size + 1))[:, :size]
            self.Uc = U[:, :n]
            self.uc = tuple(self.Uc)
            self._nodes = None
        A, T = self.A, self.T
        t0, t1 = self.t
        # sigma = k q + b p of the cars, both rows (AxisTwin.step: q k, then + p b), then the other nodes read.
        np.multiply(self.Q, self.K, out=self.Uc)
        np.multiply(self.P, self.B, out=T)
        u0, u1 = self.uc
        np.add(u0, t0, out=u0)
        np.add(u1, t1, out=u1)
        uy, ux = U[0], U[1]
        scan = n >= _SCAN_CARS  # (below, every node as AxisTwin.step: a loop over fewer values can end in NaNs
        # of another sign where two meet, numpy's SIMD tail falling elsewhere)
        hy_, hx_ = (y._source_end(gy), x._source_end(gx)) if scan else (size, size)
        c = self._nodes
        if (c is None or c[0] is not node_y or c[1] is not node_vy or c[2] is not node_x or c[3] is not node_vx
                or c[4] != hy_ or c[5] != hx_):
            c = self._nodes = self._node_views(node_y, node_vy, node_x, node_vx, hy_, hx_)
        if c[6] is None:  # (nodes not float64: AxisTwin.step's conversions, every tick)
            _sigma_into(uy[n:hy_], np.asarray(node_y, dtype=float)[n:hy_], np.asarray(node_vy, dtype=float)[n:hy_],
                        y.k, y.b)
            _sigma_into(ux[n:hx_], np.asarray(node_x, dtype=float)[n:hx_], np.asarray(node_vx, dtype=float)[n:hx_],
                        x.k, x.b)
        else:  # (_sigma_into's two products and sum, into kept views)
            for out, q, p, tmp, k, b in c[6]:
                np.multiply(q, k, out=out)
                np.multiply(p, b, out=tmp)
                np.add(out, tmp, out=out)
        # a = k h - L sigma per row (AxisTwin.step's two forms of it).
        ay, ax = self.a
        plans = self.plans
        if khy is None:
            np.multiply(hy, y.k, out=ay)
            ay -= _planned_laplacian(plans[0], gy, uy, n)
        else:
            np.subtract(khy, _planned_laplacian(plans[0], gy, uy, n), out=ay)
        np.multiply(hx, x.k, out=ax)
        ax -= _planned_laplacian(plans[1], gx, ux, n)
        # z = (q + dt p + c a, p + dt a), in place, in that order (p read before it is updated).
        dt = self.dt
        (q0, q1), (p0, p1) = self.q, self.p
        np.multiply(self.P, dt, out=T)
        np.add(q0, t0, out=q0)
        np.add(q1, t1, out=q1)
        np.multiply(A, self.c, out=T)
        np.add(q0, t0, out=q0)
        np.add(q1, t1, out=q1)
        np.multiply(A, dt, out=T)
        np.add(p0, t0, out=p0)
        np.add(p1, t1, out=p1)


class IdealTwin:
    """Both axes of the twin, started from the physical cars' initial state."""

    def __init__(self, x, y, vx, vy, *, ky: float, by: float, kx: float, bx: float, dt_s: float,
                 substeps: int = 1, exact_limit: int = 100, reaction_ticks: int = 0, sensing_ticks: int = 0):
        delays = (reaction_ticks, sensing_ticks)
        self.y = AxisTwin(y, vy, ky, by, dt_s, substeps, exact_limit, *delays)
        self.x = AxisTwin(x, vx, kx, bx, dt_s, substeps, exact_limit, *delays)
        self._T: np.ndarray | None = None
        self._pair: _HeldPair | None = None
        self._hy: tuple | None = None
        """((dtype, bytes) of g_y, -g_y, k_y (-g_y)), both read-only, of :meth:`_neg_g_y`."""
        self._work: np.ndarray | None = None
        """The compiled step's scratch (:meth:`_compiled_step`)."""
        m = substeps
        self._c = dt_s * dt_s * (m - 1) / (2 * m)  # (AxisTwin.step's c, the same expression)

    def _neg_g_y(self, g_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``-g_y`` (one g_y per car) and ``np.multiply(-g_y, k_y)``, the same read-only arrays while g_y's bytes are
        the same (the run refills g_y in place: the same bytes are the same values, so the same products)."""
        key = (g_y.dtype, g_y.tobytes())
        c = self._hy
        if c is None or c[0] != key:
            hy = -g_y
            khy = np.multiply(hy, self.y.k)
            hy.flags.writeable = khy.flags.writeable = False
            c = self._hy = (key, hy, khy)
        return c[1], c[2]

    @property
    def method(self) -> str:
        if self.y.exact:
            return "exact (expm per graph)"
        if self.y._sigma is not None:
            return (f"the simulator's per-tick map with the delays (reaction {self.y.reaction_ticks} tick(s), "
                    f"sensing {self.y.sensing_ticks} tick(s))")
        return "the simulator's per-tick map (command held over the substeps)"

    def step(self, gy: Graph, gx: Graph, node_y, node_vy, node_x, node_vx, g_y, g_x, C) -> None:
        """One tick: eq. (2) with ``h = -g_y`` and eq. (4) with ``h = g_x C`` (both held over the tick)."""
        if self._compiled_step(gy, gx, node_y, node_vy, node_x, node_vx, g_y, g_x, C, None, None) is None:
            self._numpy_step(gy, gx, node_y, node_vy, node_x, node_vx, g_y, g_x, C)

    def gap_then_step(self, x: np.ndarray, y: np.ndarray, gy: Graph, gx: Graph, node_y, node_vy, node_x, node_vx,
                      g_y, g_x, C) -> float:
        """:meth:`max_gap_m` of the physical cars ``x``, ``y`` [m], then :meth:`step` (one compiled call where it
        can: the same distance, the same step)."""
        g = self._compiled_step(gy, gx, node_y, node_vy, node_x, node_vx, g_y, g_x, C, x, y)
        if g is None:
            g = self.max_gap_m(x, y)
            self._numpy_step(gy, gx, node_y, node_vy, node_x, node_vx, g_y, g_x, C)
        return g

    def _numpy_step(self, gy: Graph, gx: Graph, node_y, node_vy, node_x, node_vx, g_y, g_x, C) -> None:
        """:meth:`step` in numpy (the reference; the exact method, the delays, and where the kernel declines)."""
        n = self.y.n
        # (np.broadcast_to costs ~4 us: only used when a target is given as a scalar.)
        if not isinstance(g_y, np.ndarray) or g_y.shape != (n,):
            hy, khy = np.full(n, -float(np.mean(g_y))), None
        else:
            hy, khy = self._neg_g_y(g_y) if n >= _SCAN_CARS else (-g_y, None)
        hx = g_x * C
        if hx.shape != (n,):
            hx = np.broadcast_to(hx, (n,))
        if not self.y.exact:
            y, x = self.y, self.x
            if (y._sigma is None and 1 < n < _PAIR_CARS and isinstance(node_y, np.ndarray)
                    and isinstance(node_x, np.ndarray) and node_y.shape == node_x.shape):  # (both axes in one state:
                # _HeldPair; one car: a (2, 1) array is one loop over 2 values, the NaN a NaN + NaN gives can differ
                # from the 1-value loop's)
                pair = self._pair
                if pair is None or not pair.current(y, x):
                    pair = self._pair = _HeldPair(y, x) if _HeldPair.fits(y, x) else None
                if pair is not None:
                    pair.step(y, x, gy, gx, node_y, node_vy, node_x, node_vx, hy, khy, hx)
                    return
            y.step(gy, node_y, node_vy, hy, khy)
            x.step(gx, node_x, node_vx, hx)
            return
        # Both axes in one matrix-vector product with the block-diagonal transition.
        if self.y.prepare(gy) | self.x.prepare(gx) or self._T is None:
            Ty, Tx = self.y._T, self.x._T
            self._T = sla.block_diag(Ty, Tx)
        u = np.concatenate((*self.y.inputs(node_y, node_vy, hy), *self.x.inputs(node_x, node_vx, hx)))
        z = self._T @ u
        self.y.z, self.x.z = z[:2 * n], z[2 * n:]

    def _compiled_step(self, gy: Graph, gx: Graph, node_y, node_vy, node_x, node_vx, g_y, g_x, C, x, y) -> float | None:
        """The held-command map without delays on both axes by :func:`sandbox.model.kernels.held_pair`: the same
        operations in the same order as :meth:`AxisTwin.step` and :class:`_HeldPair` (``h = -g_y`` negated inside:
        a negation is exact), both ``z`` updated in place; returns :meth:`max_gap_m` of ``x``, ``y`` before the step
        (of the twin's own positions when None: 0). None (nothing written) where there is no kernel or it declines
        (a non-finite value, inputs of another kind), and the numpy code runs the tick."""
        ty, tx = self.y, self.x
        if kernels.held_pair is None or ty.exact or ty._sigma is not None:
            return None
        n = ty.n
        if isinstance(g_y, np.ndarray) and g_y.shape == (n,):
            hy, neg = g_y, True
        else:
            hy, neg = np.full(n, -float(np.mean(g_y))), False
        hx = g_x * C
        if hx.shape != (n,):
            hx = np.ascontiguousarray(np.broadcast_to(hx, (n,)))
        work = self._work
        need = node_y.shape[0] + node_x.shape[0] + 2 * n  # (each axis: every node's u, the cars' sums)
        if work is None or work.shape[0] < need:
            work = self._work = np.empty(need)
        if x is None:
            x, y = tx.z[:n], ty.z[:n]
        return kernels.held_pair(ty.z, node_y, node_vy, gy.src, gy.tgt, gy.w, hy, neg, ty.k, ty.b,
                                 tx.z, node_x, node_vx, gx.src, gx.tgt, gx.w, hx, False, tx.k, tx.b, ty.dt, self._c,
                                 work, x, y)

    def gap_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance of every physical car from its twin [m]."""
        return np.hypot(x - self.x.q, y - self.y.q)

    def max_gap_m(self, x: np.ndarray, y: np.ndarray) -> float:
        """Largest distance of a physical car from its twin [m]."""
        n = self.y.n
        if n == 0:
            return 0.0
        pair = self._pair
        if pair is not None and pair.current(self.y, self.x):  # (the same operations, into the pair's rows)
            dy, dx = pair.g
            np.subtract(y, pair.q[0], out=dy)
            np.subtract(x, pair.q[1], out=dx)
            dx *= dx
            dy *= dy
            dx += dy
            return math.sqrt(np.maximum.reduce(dx))  # (dx.max() without its wrapper; np.sqrt's very root: both
            # IEEE's correctly rounded one)
        zx, zy = self.x.z, self.y.z
        dx = x - zx[:n]
        dy = y - zy[:n]
        dx *= dx  # (dx * dx + dy * dy, the squares and the sum in place: the same operations)
        dy *= dy
        dx += dy
        return float(np.sqrt(dx.max()))
