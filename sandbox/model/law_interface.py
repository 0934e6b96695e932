"""The law interface: one pure, vectorised function of one snapshot per axis.

A longitudinal (``y``) or lateral (``x``) law is any callable::

    def accel(inp: LawInput, params: Mapping[str, float]) -> np.ndarray: ...

returning one commanded acceleration per car [m/s^2], in the order of
``inp.ids`` (ascending car id). It sees one consistent instant (the tick's
snapshot, after sensing and before anyone acts) and never another car's
command from the same tick. ``params`` are the numbers of ``laws.<axis>``:
``b`` and ``k`` for the paper's consensus law, ``laws.y.params`` for IDM and
for a user's law.

The paper's laws, eq. (2) and eq. (4), are re-expressed here as
:func:`consensus_y` and :func:`consensus_x`: the same calls with the same
arrays as before the interface, so their trajectories are byte-identical.
The built-ins by name are :mod:`sandbox.model.law_registry` (which imports the
laws; this module imports none of them); resolving ``package.module:function``
and the ``laneless.laws`` entry points is :mod:`sandbox.run.laws`.

Pure numpy: no engine, no I/O.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields

import numpy as np

from sandbox.model.graphs import Graph, NodeLayout
from sandbox.model.laws import neighbour_delayed_laplacian_apply, x_acceleration, y_acceleration

__all__ = [
    "AXES", "Law", "LawInput", "consensus_x", "consensus_x_neighbour_delayed", "consensus_y",
    "consensus_y_neighbour_delayed",
]

AXES = ("y", "x")


@dataclass(frozen=True, slots=True, kw_only=True)
class LawInput:
    """One snapshot of the whole formation, as a law of axis ``axis`` sees it (built by keyword: 24 fields,
    many of one type, that no position should be able to swap).

    Per-car arrays are in ascending id order (``ids``); node arrays are over
    the run's node space (:class:`~sandbox.model.graphs.NodeLayout`: cars,
    leader, boundary cars, obstacles). The arrays are the run's own buffers:
    a law reads them and never writes them.
    """

    axis: str
    """``"y"`` (longitudinal, along the road) or ``"x"`` (lateral)."""
    t_s: float
    """Simulated time of the snapshot [s]."""
    dt_s: float
    """Control period: the command is held for this long [s]."""
    ids: np.ndarray
    """Car ids, ascending (the row order of every per-car array)."""
    x_m: np.ndarray
    """Lateral position of each car's centre, world frame [m]."""
    y_m: np.ndarray
    """Longitudinal position of each car's centre, world frame [m]."""
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    leader_y_m: float
    """The fictitious leader's position (node ``layout.leader``) [m]."""
    leader_vy_mps: float
    """The fictitious leader's speed, v0 [m/s]."""
    graph: Graph
    """The sensed influence graph of this axis: edges ``sources -> targets`` with ``weights``."""
    layout: NodeLayout
    node_x_m: np.ndarray
    """x of every node (boundary cars on their wall line) [m]."""
    node_y_m: np.ndarray
    """y of every node (B2: a boundary car has its level's end car's y) [m]."""
    node_vx_mps: np.ndarray
    node_vy_mps: np.ndarray
    levels: np.ndarray
    """Each car's level (hops from the leader, 1-based, A4)."""
    x_f: np.ndarray
    """Each car's lateral formation vector entry (Remark on x_f)."""
    g_y_m: np.ndarray
    """Per-car longitudinal spacing constant in force [m]."""
    g_x_m: np.ndarray
    """Per-car lateral spacing constant in force [m]."""
    C: np.ndarray
    """The formation term of eq. (4) in force (``C = L^x x_f`` under ``recompute``)."""
    W: float
    """Total in-weight of every car (Theorems 3.1 and 5.1)."""
    car_length_m: float
    """``car.length_m``: the body length of every car without vehicle classes [m]."""
    car_width_m: float
    lengths_m: np.ndarray | None = None
    """Each car's body length along the road (its vehicle class's) [m]; None without classes (every
    car ``car_length_m``). :meth:`length_of` reads either."""

    def length_of(self, cars: np.ndarray) -> np.ndarray | float:
        """Body length of the cars ``cars`` (row indices) [m]: their classes', or ``car_length_m``."""
        return self.car_length_m if self.lengths_m is None else self.lengths_m[cars]

    @property
    def n_cars(self) -> int:
        return int(self.ids.shape[0])

    @property
    def sources(self) -> np.ndarray:
        """Source node of each edge (the influencing node j of ``w_ij``)."""
        return self.graph.src

    @property
    def targets(self) -> np.ndarray:
        """Target car of each edge (the influenced car i)."""
        return self.graph.tgt

    @property
    def weights(self) -> np.ndarray:
        return self.graph.w

    @property
    def boundary_nodes(self) -> np.ndarray:
        """Node indices of the fictitious boundary cars (left of levels 1..n, then right)."""
        s = self.layout.boundaries
        return np.arange(s.start, s.stop)

    @property
    def obstacle_nodes(self) -> np.ndarray:
        s = self.layout.obstacles
        return np.arange(s.start, s.stop)


_SEEN = tuple(f.name for f in fields(LawInput) if f.name not in ("axis", "graph"))
_SET = {f.name: LawInput.__dict__[f.name].__set__ for f in fields(LawInput)}  # the slots' own setters
_SEEN_SET = tuple(_SET[name] for name in _SEEN)


def law_input_pair(graph_y: Graph, graph_x: Graph, seen: Mapping[str, object]) -> tuple[LawInput, LawInput]:
    """``(LawInput(axis="y", graph=graph_y, **seen), LawInput(axis="x", graph=graph_x, **seen))``, every field
    of both set to the very same objects, without the generated ``__init__``'s keyword parsing and its
    per-field ``object.__setattr__`` (about 2.5 us an instance, two a tick). ``seen`` names every field but
    ``axis`` and ``graph`` (a missing one is a KeyError, as a missing keyword is a TypeError)."""
    values = [seen[name] for name in _SEEN]
    out = []
    for axis, graph in (("y", graph_y), ("x", graph_x)):
        inp = object.__new__(LawInput)
        _SET["axis"](inp, axis)
        _SET["graph"](inp, graph)
        for put, value in zip(_SEEN_SET, values):
            put(inp, value)
        out.append(inp)
    return out[0], out[1]


#: A law: ``accel(inp, params) -> one acceleration per car [m/s^2]``.
Law = Callable[[LawInput, Mapping[str, float]], np.ndarray]


def consensus_y(inp: LawInput, params: Mapping[str, float]) -> np.ndarray:
    """The paper's longitudinal law, eq. (2): ``dv_y/dt = -k L^y y - b L^y v_y - k g_y 1``.

    Stages: (1) read ``k`` and ``b``; (2) :func:`sandbox.model.laws.y_acceleration`
    over the sensed Y graph and the node values (the leader among the sources).
    """
    return y_acceleration(inp.graph, inp.node_y_m, inp.node_vy_mps, inp.n_cars, params["k"], params["b"],
                          inp.g_y_m)


def consensus_x(inp: LawInput, params: Mapping[str, float]) -> np.ndarray:
    """The paper's lateral law, eq. (4): ``dv_x/dt = -k_x L^x x - b_x L^x v_x + k_x g_x C``.

    Stages: (1) read ``k`` and ``b``; (2) :func:`sandbox.model.laws.x_acceleration`
    over the sensed X graph, the node values (boundary cars among the sources) and C.
    """
    return x_acceleration(inp.graph, inp.node_x_m, inp.node_vx_mps, inp.n_cars, params["k"], params["b"],
                          inp.g_x_m, inp.C)


def consensus_y_neighbour_delayed(inp: LawInput, params: Mapping[str, float], old_y_m: np.ndarray,
                                  old_vy_mps: np.ndarray) -> np.ndarray:
    """Eq. (2) with the neighbours' values old (``sensing.delay_s``):
    ``dv_y/dt = -(W_i s_i(t) - sum_j w_ij s_j(t - tau)) - k g_y``, ``s = k y + b v_y``.

    Stages: (1) read ``k`` and ``b``; (2) :func:`sandbox.model.laws.neighbour_delayed_laplacian_apply`
    with the car's own current node values and the sources' node values ``old_*`` (the leader among
    them); (3) the spacing term. Used only when the delay is > 0 (otherwise :func:`consensus_y`).
    """
    k, b = params["k"], params["b"]
    return (-neighbour_delayed_laplacian_apply(inp.graph, k * inp.node_y_m + b * inp.node_vy_mps,
                                               k * old_y_m + b * old_vy_mps, inp.n_cars)
            - k * np.asarray(inp.g_y_m))


def consensus_x_neighbour_delayed(inp: LawInput, params: Mapping[str, float], old_x_m: np.ndarray,
                                  old_vx_mps: np.ndarray) -> np.ndarray:
    """Eq. (4) with the neighbours' values old (``sensing.delay_s``):
    ``dv_x/dt = -(W_i s_i(t) - sum_j w_ij s_j(t - tau)) + k_x g_x C``, ``s = k_x x + b_x v_x``.

    Stages: as :func:`consensus_y_neighbour_delayed`, with the formation term ``k_x g_x C`` (current).
    """
    k, b = params["k"], params["b"]
    return (-neighbour_delayed_laplacian_apply(inp.graph, k * inp.node_x_m + b * inp.node_vx_mps,
                                               k * old_x_m + b * old_vx_mps, inp.n_cars)
            + k * np.asarray(inp.g_x_m) * inp.C)
