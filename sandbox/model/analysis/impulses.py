"""Impulses (Theorem 6.1): a jump of the targets, checked once for every caller.

Pure numpy/scipy. At an impulse the targets (g_y, g_x, x_f) jump, so the
equilibrium jumps while the state does not. Theorem 6.1 asks for
``||z~(t+)|| <= ||z~(t)||`` of the error ``z~ = z - z*``; the sufficient
condition that does follow from Theorem 5.1 is ``V_P(z(t+)) <= V_P(z(t))``
with P the common Lyapunov certificate of the graph in force.
:func:`check_impulse` computes both from the equilibria before and after the
jump; :func:`rotation_targets` builds the jumps of the counterexample, which
keep the norm and still make the error grow.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sandbox.model.analysis.equilibrium import Equilibrium, solve_reduced
from sandbox.model.analysis.spectrum import reduced_laplacian
from sandbox.model.analysis.switching import Certificate
from sandbox.model.graphs import Graph, laplacian_apply
from sandbox.model.state import WorldState

__all__ = ["ImpulseCheck", "ImpulseReport", "PositionErrors", "check_impulse", "impulse_check",
           "position_errors", "rotation_targets"]

#: Relative and absolute slack of the "does not grow" comparisons (round-off of equal norms).
_REL_SLACK, _ABS_SLACK = 1e-9, 1e-12


def _not_above(after: float, before: float) -> bool:
    return after <= before * (1 + _REL_SLACK) + _ABS_SLACK


@dataclass(frozen=True)
class ImpulseCheck:
    """One axis at one jump of the targets: Theorem 6.1's condition and the corrected one."""

    norm_before: float
    """||q~(t)|| of the position errors just before the jump [m]."""
    norm_after: float
    """||q~(t+)|| just after it [m]."""
    V_before: float | None
    V_after: float | None

    @property
    def paper_holds(self) -> bool:
        """||y~(t+)|| <= ||y~(t)|| (Theorem 6.1's condition)."""
        return _not_above(self.norm_after, self.norm_before)

    @property
    def lyapunov_holds(self) -> bool | None:
        """V_P(z(t+)) <= V_P(z(t)) with the certificate's P (None without one)."""
        if self.V_before is None or self.V_after is None:
            return None
        return _not_above(self.V_after, self.V_before)

    def as_dict(self) -> dict:
        return {"norm_before": self.norm_before, "norm_after": self.norm_after, "paper_holds": self.paper_holds,
                "V_before": self.V_before, "V_after": self.V_after, "lyapunov_holds": self.lyapunov_holds}


def impulse_check(q_before: np.ndarray, q_after: np.ndarray, p: np.ndarray,
                  cert: Certificate | None) -> ImpulseCheck:
    """Compare the position errors (and V_P) just before and after a jump; velocities are continuous."""
    V0 = V1 = None
    if cert is not None and cert.found:
        V0, V1 = cert.value(q_before, p), cert.value(q_after, p)
    return ImpulseCheck(float(np.linalg.norm(q_before)), float(np.linalg.norm(q_after)), V0, V1)


class PositionErrors(NamedTuple):
    """Position errors against an equilibrium, in the analysis' sign convention ``q - q*`` [m]."""

    y: np.ndarray | None
    """``y - y*`` with ``y* = y_leader - d`` (None: the equilibrium has no Y part)."""
    x: np.ndarray | None
    """``x - x*`` (None: no X equilibrium)."""


def position_errors(eq: Equilibrium, state: WorldState, leader_y: float) -> PositionErrors:
    """Every car's distance from the equilibrium ``eq`` on both axes [m]."""
    ey = None if eq.y_offset_m is None else -((leader_y - state.y) - eq.y_offset_m)
    ex = None if eq.x_m is None else state.x - eq.x_m
    return PositionErrors(ey, ex)


@dataclass(frozen=True)
class ImpulseReport:
    """Theorem 6.1 at one instant: the errors against the equilibria before and after a jump of the targets."""

    y: ImpulseCheck | None
    """The Y axis (None: no Y equilibrium before or after, or the jump left the Y error unchanged)."""
    x: ImpulseCheck | None
    """The X axis (None likewise)."""
    norm_before: float
    """||(y~, x~)(t)|| over the axes with an equilibrium before and after the jump [m]."""
    norm_after: float
    """||(y~, x~)(t+)|| over the same axes [m]."""

    @property
    def holds(self) -> bool:
        """Theorem 6.1's condition on the whole error: ||z~(t+)|| <= ||z~(t)||."""
        return _not_above(self.norm_after, self.norm_before)

    def axes(self) -> dict[str, ImpulseCheck]:
        """The axes the jump moved, by name ('y', 'x')."""
        return {a: c for a, c in (("y", self.y), ("x", self.x)) if c is not None}


def check_impulse(before: Equilibrium, after: Equilibrium, state: WorldState, leader_y: float,
                  leader_vy: float, certificate: Callable[[str], Certificate | None] | None = None) -> ImpulseReport:
    """Theorem 6.1 for a jump of the targets that moved the equilibrium from ``before`` to ``after``.

    The state is the same on both sides of the jump (velocities are
    continuous). Per axis, the position errors against each equilibrium
    (:func:`position_errors`) and, when ``certificate(axis)`` gives a found
    certificate, ``V_P`` of the errors with the velocity errors
    ``(vy - v_leader, vx)``; an axis whose error the jump left unchanged is
    not checked (and ``certificate`` not called for it).
    """
    e0, e1 = position_errors(before, state, leader_y), position_errors(after, state, leader_y)
    checks: dict[str, ImpulseCheck | None] = {"y": None, "x": None}
    sq_before = sq_after = 0.0
    for axis, q0, q1 in (("y", e0.y, e1.y), ("x", e0.x, e1.x)):
        if q0 is None or q1 is None:
            continue
        n0, n1 = float(np.linalg.norm(q0)), float(np.linalg.norm(q1))
        sq_before += n0 * n0
        sq_after += n1 * n1
        if np.array_equal(q0, q1):
            continue
        p = state.vy - leader_vy if axis == "y" else state.vx
        checks[axis] = impulse_check(q0, q1, p, certificate(axis) if certificate is not None else None)
    return ImpulseReport(checks["y"], checks["x"], math.sqrt(sq_before), math.sqrt(sq_after))



def rotation_targets(gy: Graph, n_cars: int, leader: int, y_nodes: np.ndarray, g_y: np.ndarray,
                     angle_rad: float) -> np.ndarray:
    """New per-car g_y that rotate the Y position error by ``angle_rad`` in each pair of cars (0,1), (2,3), ...

    The error is ``e = y - y*`` with ``y* = y0 - L~^-1 g``; the jump keeps the
    velocities, so ``||e||`` is unchanged (Theorem 6.1's condition holds with
    equality) while the state is rotated. The new targets are
    ``g' = -(L y*')`` over the car rows with ``y*' = y - R e`` and the leader at y0.
    """
    n = n_cars
    L = reduced_laplacian(gy, n)
    d = solve_reduced(L, np.asarray(g_y, dtype=float).copy())
    y0 = y_nodes[leader]
    e = y_nodes[:n] - (y0 - d)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    re = e.copy()
    m = n - n % 2
    a, bb = e[0:m:2], e[1:m:2]
    re[0:m:2] = c * a - s * bb
    re[1:m:2] = s * a + c * bb
    target = y_nodes.copy()
    target[:n] = y_nodes[:n] - re
    return -laplacian_apply(gy, target, n)
