"""The paper's distributed control laws, for the whole formation at once.

Pure numpy. The matrix forms are the reference: where the scalar equation (1)
and the matrix form (2) disagree (eq. (1) weights the neighbour's *position*
by ``w_ii`` and subtracts ``g_y`` once per neighbour), eq. (2) is what is
implemented, and it is what the theorems are proved for.

All products with the Laplacian are sparse matrix-vector products over the
graph's edge arrays (:func:`sandbox.model.graphs.laplacian_apply`). Where the
compiled kernels are built, :func:`y_acceleration` and :func:`x_acceleration`
run :data:`sandbox.model.kernels.consensus_law` (the numpy code's very
operations in its order, in one pass; it declines where a node value or a
result is not finite or an input is of another kind, and the numpy code below
it runs): tests/model/test_law_kernel_exact.py compares the two.
"""

from __future__ import annotations

import numpy as np

from sandbox.model import kernels
from sandbox.model.graphs import Graph, laplacian_apply

__all__ = ["formation_offsets", "neighbour_delayed_laplacian_apply", "right_boundary_xf", "x_acceleration",
           "y_acceleration"]


def y_acceleration(g: Graph, y_nodes: np.ndarray, vy_nodes: np.ndarray, n_cars: int,
                   k: float, b: float, g_y) -> np.ndarray:
    """Longitudinal law, eq. (2): ``dv_y/dt = -k L^y y - b L^y v_y - k g_y 1``.

    Stages: (1) ``L^y y`` and (2) ``L^y v_y`` over the Y graph's edges, whose
    sources include the leader (node 0) with its position and speed;
    (3) the spacing term ``-k g_y`` per car (``g_y`` scalar or one per car).
    At equilibrium ``sum_j w_ij (y_j - y_i) = g_y``, so with in-weight W the
    gap to the level ahead is ``g_y / W`` (Theorem 3.1, claim 3).
    """
    law = kernels.consensus_law  # (the same bits in one compiled pass, or False and the numpy code below)
    if law is not None:
        out = np.empty(n_cars)
        if law(out, g.src, g.tgt, g.w, y_nodes, vy_nodes, k, b, g_y, None):
            return out
    # (1) + (2) as one product: k L y + b L v = L (k y + b v).
    return -laplacian_apply(g, k * y_nodes + b * vy_nodes, n_cars) - k * np.asarray(g_y)


def neighbour_delayed_laplacian_apply(g: Graph, own_nodes: np.ndarray, old_nodes: np.ndarray,
                                      n_cars: int) -> np.ndarray:
    """Car rows of ``L v`` with the sources' values old and the car's own value current.

    ``L v = sum_j w_ij (v_i - v_j)`` is written ``W_i v_i(t) - sum_j w_ij v_j(t - tau)``
    (neighbour-only delay; ``sandbox.model.delay``, ``a = -(D sigma(t) - N sigma(t - tau))``):
    stages (1) the in-weights ``W_i`` times ``own_nodes``; (2) minus the weighted ``old_nodes`` of the
    sources. With ``old_nodes is own_nodes`` it equals :func:`sandbox.model.graphs.laplacian_apply`
    up to rounding.
    """
    own = np.bincount(g.tgt, weights=g.w, minlength=n_cars) * own_nodes[:n_cars]
    return own - np.bincount(g.tgt, weights=g.w * old_nodes[g.src], minlength=n_cars)


def formation_offsets(g: Graph, xf_nodes: np.ndarray, n_cars: int) -> np.ndarray:
    """``C = L^x x_f`` (Remark on x_f): the z_i each car computes locally."""
    return laplacian_apply(g, xf_nodes, n_cars)


def x_acceleration(g: Graph, x_nodes: np.ndarray, vx_nodes: np.ndarray, n_cars: int,
                   k: float, b: float, g_x, C: np.ndarray) -> np.ndarray:
    """Lateral law, eq. (4): ``dv_x/dt = -k_x L^x x - b_x L^x v_x + k_x g_x C``.

    Stages: (1) ``L^x x`` and (2) ``L^x v_x`` over the X graph, whose sources
    include the boundary cars of B2 (fixed x on the wall line, zero lateral
    speed); (3) the formation term ``k_x g_x C``. With ``C = L^x x_f`` the
    equilibrium is ``L^x (x - g_x x_f) = 0``: every car sits at
    ``x_boundary + g_x x_f,i`` on any graph with a spanning tree rooted at a
    boundary car (Theorem 4.1). Note eq. (4) prints ``k g_x``; the proof and
    eq. (13) use ``k_x g_x``, which is what is implemented.
    """
    law = kernels.consensus_law  # (as in y_acceleration)
    if law is not None and C is not None:
        out = np.empty(n_cars)
        if law(out, g.src, g.tgt, g.w, x_nodes, vx_nodes, k, b, g_x, C):
            return out
    # (1) + (2) as one product: k L x + b L v = L (k x + b v).
    return -laplacian_apply(g, k * x_nodes + b * vx_nodes, n_cars) + k * np.asarray(g_x) * C


def right_boundary_xf(width_m, g_x_m: float):
    """x_f of a right boundary car: the road width in units of g_x, so that ``L^x (x - g_x x_f) = 0``
    holds at both walls (the left wall is x_f = 0; B2 with eq. (4)). ``width_m`` is the distance between
    the wall lines at the car's y (scalar or array); a zero g_x gives 0."""
    return width_m / g_x_m if g_x_m > 0 else 0.0
