"""Candidate pairs of cars from one k-d tree, kept as a Verlet list between queries.

Used by sensing (the cone tests) and by the contact guard (the smallest gap):
both need every pair of cars closer than some radius, every tick, and both
are exact whatever the list holds, as long as it holds every such pair.

The list is the pairs within ``radius + skin`` at the last query. It stays
valid while no car has moved more than ``skin / 2`` relative to the
formation's common motion (a common translation changes no distance): then
every pair now within ``radius`` was within ``radius + skin`` at the query.
Cars moving in lockstep (what the paper's laws produce) rarely force a query.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["VerletPairs", "candidate_pairs", "deviation2"]


def candidate_pairs(x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Unordered pairs (a, b), a < b, of cars closer than ``radius``.

    One k-d tree over all cars, one pair query: O(N log N + pairs).
    """
    if x.shape[0] < 2:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    tree = cKDTree(np.column_stack((x, y)), balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    if pairs.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    return pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)


def deviation2(ddx: np.ndarray, ddy: np.ndarray) -> np.ndarray:
    """Squared displacements less the common mean motion (translation-free)."""
    n = ddx.shape[0]
    cx = ddx.sum() / n if n else 0.0
    cy = ddy.sum() / n if n else 0.0
    ex = ddx - cx
    ey = ddy - cy
    return ex * ex + ey * ey


class VerletPairs:
    """The pairs closer than ``radius``, re-queried only when the list may have gone stale.

    ``skin_m`` None: a skin of ``max(0.5, 0.1 radius)``.
    """

    __slots__ = ("skin_m", "a", "b", "x0", "y0", "radius", "queries")

    def __init__(self, skin_m: float | None = None) -> None:
        self.skin_m = skin_m
        self.a = self.b = self.x0 = self.y0 = None
        self.radius = -1.0
        self.queries = 0
        """How many k-d tree queries were made (for benchmarks)."""

    def skin(self, radius: float) -> float:
        return self.skin_m if self.skin_m is not None else max(0.5, 0.1 * radius)

    def moved2(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Each car's squared displacement since the last query, net of the common motion."""
        return deviation2(x - self.x0, y - self.y0)

    def valid(self, x: np.ndarray, y: np.ndarray, radius: float) -> bool:
        """The list still holds every pair closer than ``radius``."""
        if self.a is None or self.radius != radius or self.x0.shape != x.shape:
            return False
        return float(np.max(self.moved2(x, y), initial=0.0)) <= (0.5 * self.skin(radius)) ** 2

    def query(self, x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """A fresh list (pairs within ``radius + skin``)."""
        self.a, self.b = candidate_pairs(x, y, radius + self.skin(radius))
        self.x0, self.y0 = x.copy(), y.copy()
        self.radius = radius
        self.queries += 1
        return self.a, self.b

    def pairs(self, x: np.ndarray, y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Every pair closer than ``radius`` is among these (a superset, a < b)."""
        if self.valid(x, y, radius):
            return self.a, self.b
        return self.query(x, y, radius)
