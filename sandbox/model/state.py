"""Plain records of the formation's state: what the engine reads and what a recorder is given.

Pure data (numpy arrays and other records), so every layer above the model
can pass them on: the engine fills :class:`WorldState`, the tick builds
:class:`Frame`, and a recorder reads it without knowing the tick.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sandbox.model.graphs import Graph
from sandbox.model.metrics import TheoryErrors
from sandbox.spec.scenario import ObstacleSpec

__all__ = ["XY", "Frame", "WorldState", "id_texts"]


class XY(NamedTuple):
    """A row of 2D points given as its two coordinate arrays: ``np.column_stack((x, y))`` without the copy (a
    recorder writes the two columns into its buffer as they are: :mod:`sandbox.io.columns`)."""

    x: np.ndarray
    y: np.ndarray


class WorldState(NamedTuple):
    """Every car's position and velocity, in car-row order [m, m/s]."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray


class Frame(NamedTuple):
    """Plain values of one recorded instant, read by recorders."""

    tick: int
    t_s: float
    ids: np.ndarray
    state: WorldState
    levels: np.ndarray
    leader_y: float
    leader_vy: float
    node_x: np.ndarray
    node_y: np.ndarray
    """Positions of every node of the layout (cars, leader, boundary cars, ...)."""
    y_graph: Graph
    x_graph: Graph
    graphs_changed: bool
    errors: TheoryErrors
    n_levels: int
    x_f: np.ndarray | None = None
    """Per-car lateral formation vector the errors were computed with (Remark on x_f)."""
    g_y: np.ndarray | float | None = None
    """Longitudinal spacing constant(s) the errors were computed with [m] (with a neighbour-only delay
    ``tau``, the g_y in force plus ``W'_i v0 tau``: the spacing that delay holds)."""
    g_x: np.ndarray | float | None = None
    """Lateral spacing constant(s) the errors were computed with [m]."""
    left_x: np.ndarray | None = None
    """Left wall x at each car (the boundary car's x) the errors were computed with [m]."""
    obstacles: tuple[ObstacleSpec, ...] = ()
    """Obstacles on the road (their spec records: name, x_m, y_m, width_m, length_m, shape)."""
    classes: tuple[str, ...] | None = None
    """An open road's per-car class names (None: the run's fixed fleet, known at its start)."""
    half_sizes: np.ndarray | None = None
    """An open road's per-car half sizes ``(width / 2, length / 2)`` [m] (None: the fleet's at the start)."""


def id_texts(ids) -> list[str]:
    """``[str(int(i)) for i in ids]``, the cars' ids as texts (labels, summary keys): for an integer array, its
    ``tolist``'s Python ints' texts (the very ints ``int(i)`` gives, without a numpy scalar a car)."""
    if isinstance(ids, np.ndarray) and ids.ndim == 1 and ids.dtype.kind in "iu":
        return list(map(str, ids.tolist()))
    return [str(int(i)) for i in ids]
