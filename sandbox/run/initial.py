"""The initial state of a run: cars placed at their equilibrium slots, then perturbed with the run's generator."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sandbox.spec.scenario import Scenario, formation_car_ids

__all__ = ["InitialState", "initial_state"]


class InitialState(NamedTuple):
    ids: np.ndarray
    """Car ids in ascending order (the car rows of every array)."""
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    x_f: np.ndarray
    """Lateral formation value per car (Remark on x_f)."""
    leader_y: float
    """The fictitious leader's position [m] (A2)."""


def initial_state(scn: Scenario, rng: np.random.Generator) -> InitialState:
    """Cars in ascending id order; a formation is placed at its equilibrium slots
    (level gap g_y/W, lateral x = g_x x_f) and then perturbed with ``rng``.

    Formation ids are the paper's node numbers (Section VII,
    :func:`sandbox.spec.scenario.formation_car_ids`): level l's boundary node
    is (l-1)(per_level+1)+1 and its cars the next per_level numbers, counting
    away from the left wall.
    """
    gap = scn.laws.y.g_m / scn.laws.W
    ring = scn.road.ring_length_m
    if ring is not None and scn.formation is not None:  # a ring's levels are spread evenly round it (docs/rings.md)
        gap = ring / scn.formation.levels
    v0 = scn.leader.speed_mps
    if scn.formation is not None:
        f = scn.formation
        level_ids = formation_car_ids(f.levels, f.per_level)
        ids, xs, ys, xfs = [], [], [], []
        for lvl in range(1, f.levels + 1):
            row = f.x_f[lvl - 1]
            order = np.argsort(row, kind="stable")
            for rank, j in enumerate(order):
                ids.append(level_ids[lvl - 1][rank])
                xfs.append(row[j])
                xs.append(scn.laws.x.g_m * row[j])
                ys.append((f.levels - lvl) * gap + scn.car.length_m)
        n = len(ids)
        x = np.array(xs) + rng.uniform(-f.jitter_m, f.jitter_m, n)
        y = np.array(ys) + rng.uniform(-f.jitter_m, f.jitter_m, n)
        if ring is not None:
            y = np.mod(y, ring)
        vx = rng.uniform(-f.jitter_mps, f.jitter_mps, n)
        vy = v0 + rng.uniform(-f.jitter_mps, f.jitter_mps, n)
        order = np.argsort(ids)
        ids_a = np.array(ids)[order]
        front = (f.levels - 1) * gap + scn.car.length_m
        leader_y = scn.leader.y_m if scn.leader.y_m is not None else front + gap
        return InitialState(ids_a, x[order], y[order], vx[order], vy[order], np.array(xfs)[order], leader_y)
    cars = sorted(scn.cars, key=lambda c: c.id)

    def column(attr: str) -> np.ndarray:
        return np.array([getattr(c, attr) for c in cars], dtype=float)

    y = column("y_m")
    # An open road may start empty (demand: only): the leader then stands g_y/W ahead of the entry.
    leader_y = scn.leader.y_m if scn.leader.y_m is not None else (float(y.max()) if cars else 0.0) + gap
    if not cars:
        return InitialState(np.zeros(0, dtype=np.int64), y, y.copy(), y.copy(), y.copy(), y.copy(), leader_y)
    return InitialState(np.array([c.id for c in cars]), column("x_m"), y, column("vx_mps"), column("vy_mps"),
                        column("x_f"), leader_y)
