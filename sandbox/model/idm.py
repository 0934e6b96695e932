"""The Intelligent Driver Model (Treiber, Hennecke and Helbing 2000) as a law, and its linear stability.

The law (:func:`idm_y`) follows the nearest node ahead among a car's in-neighbours
in the sensed Y graph: the cars of the level ahead inside the Y cone, the
fictitious leader for level 1 (or an obstacle when the scenario adds one). With
``s`` the gap to it, ``v`` the car's speed and ``dv_closing = v - v_ahead``::

    dv/dt = a [1 - (v/v0)^delta - (s*/s)^2],   s* = s0 + max(0, v T + v dv_closing / (2 sqrt(a b)))

A car with no in-neighbour ahead drives on the free-road term alone. The gap is
bumper to bumper: the centre distance minus half of each body's length,
``(L_i + L_j) / 2`` (``car.length_m`` for every car without vehicle classes, each
car's class length with them; the fictitious leader and obstacles count as a
body as long as the follower).

The analysis (:func:`idm_linear_stability`) is Wilson and Ward (2011),
"Car-following models: fifty years of linear stability analysis": write the
model as ``dv/dt = f(s, Dv, v)`` with ``Dv = v_ahead - v`` (so ``f_Dv > 0``),
linearise at the equilibrium ``(s_e, 0, v_e)``. A car's position perturbation
follows its predecessor's through ``G(l) = (f_s + f_Dv l) / (l^2 + (f_Dv - f_v) l + f_s)``;
``|G(i w)| <= 1`` for every ``w`` is ``w^2 + f_v^2 - 2 f_Dv f_v - 2 f_s >= 0``, so the
platoon is string stable (a disturbance does not grow along the convoy, in the
L2 norm) if and only if ``f_v^2 - 2 f_Dv f_v - 2 f_s >= 0``. One car behind a
steady leader is stable when ``f_s > 0`` and ``f_Dv - f_v > 0``.

Pure numpy, with a compiled kernel for the law where it is built (:func:`idm_compiled`: the numpy code's very bits,
or it declines and the numpy code runs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from sandbox.model import kernels
from sandbox.model.law_interface import LawInput

__all__ = ["IDM_DEFAULTS", "IDMStability", "equilibrium_gap_m", "idm_accel", "idm_compiled", "idm_linear_stability",
           "law_analysis", "idm_params", "idm_partials", "idm_y", "nearest_ahead"]

#: Treiber, Hennecke and Helbing (2000), Table 1: desired speed v0 [m/s] (120 km/h), time headway T [s],
#: jam distance s0 [m], maximum acceleration a [m/s^2], comfortable deceleration b [m/s^2], exponent delta.
IDM_DEFAULTS: dict[str, float] = {"v0": 33.3, "T": 1.6, "s0": 2.0, "a": 0.73, "b": 1.67, "delta": 4.0}

#: Smallest gap the law divides by [m] (bodies in contact or overlapping brake at the limit).
MIN_GAP_M = 1e-3


def idm_params(params: Mapping[str, float]) -> dict[str, float]:
    """The defaults with ``params`` over them (validation has checked the names and bounds)."""
    return {**IDM_DEFAULTS, **params}


def idm_accel(s_m, v_mps, dv_closing_mps, p: Mapping[str, float]):
    """IDM acceleration [m/s^2] for gap ``s_m``, speed ``v_mps`` and closing speed ``v - v_ahead``."""
    v = np.maximum(v_mps, 0.0)
    a, b = p["a"], p["b"]
    s_star = p["s0"] + np.maximum(0.0, v * p["T"] + v * dv_closing_mps / (2.0 * math.sqrt(a * b)))
    return a * (1.0 - (v / p["v0"]) ** p["delta"] - (s_star / np.maximum(s_m, MIN_GAP_M)) ** 2)


def nearest_ahead(src: np.ndarray, tgt: np.ndarray, node_y: np.ndarray, n_cars: int) -> np.ndarray:
    """Per car, the in-neighbour node with the smallest positive ``node_y[src] - node_y[car]``; -1 when none."""
    return _nearest_ahead(src, tgt, node_y, n_cars)[0]


#: The last single-file answer of :func:`_nearest_ahead` with ``memo``: ``(src, tgt, n_cars, out)``. With every
#: in-neighbour ahead, the answer depends on the edge arrays alone, and a run's graph keeps its arrays (never
#: written) from tick to tick while its edges do not change.
_SINGLE_FILE: list = [None, None, -1, None]


def _nearest_ahead(src: np.ndarray, tgt: np.ndarray, node_y: np.ndarray, n_cars: int,
                   memo: bool = False) -> tuple[np.ndarray, bool]:
    """:func:`nearest_ahead` and whether it is known to name a node for every car (True only from the
    single-file case, where every entry is a source node; False says nothing). ``memo``: the caller never
    writes ``src``, ``tgt`` or the answer (read-only), so the single-file answer of the same arrays is
    the last one's."""
    dy = node_y[src] - node_y[tgt]
    ahead = dy > 0
    if not ahead.all():  # (every in-neighbour ahead, the usual case: the arrays as they are)
        src, tgt, dy = src[ahead], tgt[ahead], dy[ahead]
    elif memo:
        last = _SINGLE_FILE
        if last[0] is src and last[1] is tgt and last[2] == n_cars:
            return last[3], True
        out, every = _nearest_ahead(src, tgt, node_y, n_cars)
        if every:
            out.flags.writeable = False
            _SINGLE_FILE[:] = [src, tgt, n_cars, out]
        return out, every
    counts = np.bincount(tgt, minlength=n_cars) if src.size else None
    single = counts is not None and counts.max() <= 1
    if single and src.size == n_cars == counts.shape[0]:  # one in-neighbour ahead of every car: tgt covers each once
        out = np.empty(n_cars, dtype=np.int64)
        out[tgt] = src
        return out, True
    out = np.full(n_cars, -1, dtype=np.int64)
    if single:
        out[tgt] = src  # one in-neighbour ahead per car (single file): it is the nearest, no sort needed
    elif src.size:
        order = np.lexsort((dy, tgt))
        t_sorted = tgt[order]
        first = np.ones(t_sorted.shape[0], dtype=bool)
        first[1:] = t_sorted[1:] != t_sorted[:-1]
        out[t_sorted[first]] = src[order][first]
    return out, False


def bumper_offset_m(inp: LawInput, cars: np.ndarray, ahead: np.ndarray) -> np.ndarray | float:
    """Centre distance minus bumper gap from each car of ``cars`` to its node ``ahead``: ``(L_i + L_j) / 2``,
    ``L_j = L_i`` when the node ahead is not a car (the leader, an obstacle) [m]."""
    if inp.lengths_m is None:
        return inp.car_length_m
    own = inp.length_of(cars)
    other = np.where(ahead < inp.n_cars, inp.length_of(np.minimum(ahead, inp.n_cars - 1)), own)
    return 0.5 * (own + other)


def idm_y(inp: LawInput, params: Mapping[str, float]) -> np.ndarray:
    """IDM on the nearest node ahead in the sensed Y graph (see the module docstring).

    Stages: (1) the nearest in-neighbour ahead of each car; (2) its gap and
    closing speed; (3) the IDM acceleration, the free-road term where there is
    nobody ahead.
    """
    out = idm_compiled(inp.graph, inp.node_y_m, inp.node_vy_mps, inp.y_m, inp.vy_mps, params, inp.car_length_m,
                       inp.lengths_m)  # (the kernel, where it is built and takes the inputs)
    if out is not None:
        return out
    p = idm_params(params)
    n = inp.n_cars
    g = inp.graph
    lead, every = _nearest_ahead(g.src, g.tgt, inp.node_y_m, n, memo=True)  # (lead is only read)
    has = None if every else lead >= 0  # (single file: every entry a source node, no test needed)
    v = inp.vy_mps
    if every or has.all():  # a node ahead of every car (a platoon): no free-road term to fill in, no masked copies
        cars = None if inp.lengths_m is None else np.arange(n)  # (only vehicle classes' lengths need them)
        s = inp.node_y_m[lead] - inp.y_m - bumper_offset_m(inp, cars, lead)
        return idm_accel(s, v, v - inp.node_vy_mps[lead], p)
    out = p["a"] * (1.0 - (np.maximum(v, 0.0) / p["v0"]) ** p["delta"])
    if has.any():
        j = lead[has]
        s = inp.node_y_m[j] - inp.y_m[has] - bumper_offset_m(inp, np.flatnonzero(has), j)
        out[has] = idm_accel(s, v[has], v[has] - inp.node_vy_mps[j], p)
    return out


def idm_compiled(graph, node_y: np.ndarray, node_vy: np.ndarray, y: np.ndarray, vy: np.ndarray,
                 params: Mapping[str, float], body_length_m: float, lengths_m=None) -> np.ndarray | None:
    """:func:`idm_y` of these inputs (every body ``body_length_m`` long, or each car's ``lengths_m``: vehicle classes,
    :func:`bumper_offset_m`) by :data:`sandbox.model.kernels.idm_law`: the numpy code's very bits, its power term
    ``(max(v, 0) / v0) ** delta`` made by numpy as there. None where there is no kernel or it declines (an input of
    another kind, an index out of range, a result not finite): the numpy code then runs."""
    law = kernels.idm_law
    if law is None:
        return None
    p = idm_params(params)
    a, b = p["a"], p["b"]
    pw = (np.maximum(vy, 0.0) / p["v0"]) ** p["delta"]  # (idm_accel's and the free-road term's very expression)
    out = np.empty(vy.shape[0] if isinstance(vy, np.ndarray) else 0)
    if law(out, graph.src, graph.tgt, node_y, node_vy, y, vy, pw, body_length_m, p["s0"], p["T"],
           2.0 * math.sqrt(a * b), a, MIN_GAP_M, lengths_m):
        return out
    return None


def equilibrium_gap_m(v_mps: float, p: Mapping[str, float]) -> float:
    """The bumper-to-bumper gap at which IDM holds speed ``v_mps`` behind a car at the same speed [m]."""
    free = 1.0 - (v_mps / p["v0"]) ** p["delta"]
    if free <= 0:
        return math.inf
    return (p["s0"] + v_mps * p["T"]) / math.sqrt(free)


def idm_partials(s_m: float, v_mps: float, p: Mapping[str, float]) -> tuple[float, float, float]:
    """Closed-form ``(f_s, f_Dv, f_v)`` at gap ``s_m``, speed ``v_mps`` and ``Dv = v_ahead - v = 0``."""
    a, b, d = p["a"], p["b"], p["delta"]
    s_star = p["s0"] + v_mps * p["T"]
    f_s = 2.0 * a * s_star ** 2 / s_m ** 3
    f_dv = a * s_star * v_mps / (s_m ** 2 * math.sqrt(a * b))
    f_v = -a * d * v_mps ** (d - 1.0) / p["v0"] ** d - 2.0 * a * p["T"] * s_star / s_m ** 2
    return f_s, f_dv, f_v


class IDMStability(NamedTuple):
    """IDM linearised at its equilibrium behind a leader at ``v_e_mps`` (Wilson and Ward 2011)."""

    v_e_mps: float
    s_e_m: float
    """Equilibrium gap, bumper to bumper [m]."""
    spacing_m: float
    """Equilibrium centre spacing: ``s_e + car length`` [m]."""
    f_s: float
    """df/ds [1/s^2]."""
    f_dv: float
    """df/dDv with Dv = v_ahead - v [1/s]."""
    f_v: float
    """df/dv [1/s]."""
    string_condition: float
    """``f_v^2 - 2 f_Dv f_v - 2 f_s`` [1/s^2]: >= 0 is string stable."""
    string_stable: bool
    platoon_stable: bool
    """One car behind a steady leader: ``f_s > 0`` and ``f_Dv - f_v > 0``."""
    critical_omega_rps: float
    """Disturbances slower than this angular frequency grow along the convoy (0 when string stable) [rad/s]."""
    max_gain: float
    """Largest ``|G(i w)|`` over w: the per-car amplification of the worst disturbance."""

    def as_dict(self) -> dict:
        return {k: (bool(v) if isinstance(v, (bool, np.bool_)) else float(v)) for k, v in self._asdict().items()}

    def verdict(self) -> str:
        if not self.platoon_stable:
            return "platoon unstable: a car does not settle behind a steady leader"
        if self.string_stable:
            return "string stable: disturbances are damped along the convoy"
        return (f"string unstable: disturbances slower than {self.critical_omega_rps:.3g} rad/s grow along the "
                f"convoy (up to x{self.max_gain:.4g} per car)")


def idm_linear_stability(v_e_mps: float, params: Mapping[str, float], car_length_m: float = 0.0) -> IDMStability:
    """IDM's linear and string stability at the equilibrium of speed ``v_e_mps`` (module docstring)."""
    p = idm_params(params)
    s_e = equilibrium_gap_m(v_e_mps, p)
    if not math.isfinite(s_e):
        raise ValueError(f"IDM has no equilibrium at v = {v_e_mps:g} m/s: the desired speed v0 = {p['v0']:g} m/s "
                         "is not above it")
    f_s, f_dv, f_v = idm_partials(s_e, v_e_mps, p)
    cond = f_v * f_v - 2.0 * f_dv * f_v - 2.0 * f_s
    omega_c = math.sqrt(-cond) if cond < 0 else 0.0
    # |G|^2 = (f_s^2 + f_dv^2 w^2) / ((f_s - w^2)^2 + (f_dv - f_v)^2 w^2): its largest value over w >= 0.
    w = np.concatenate(([0.0], np.geomspace(1e-6, 1e3, 4000)))
    gain = np.sqrt((f_s ** 2 + (f_dv * w) ** 2) / ((f_s - w * w) ** 2 + ((f_dv - f_v) * w) ** 2))
    return IDMStability(v_e_mps, s_e, s_e + car_length_m, f_s, f_dv, f_v, cond, cond >= 0,
                        f_s > 0 and f_dv - f_v > 0, omega_c, float(gain.max()))


def law_analysis(laws, leader_speed_mps: float, car_length_m: float, lengths_m=None) -> dict:
    """What ``analyze`` says about the laws of a scenario (``laws``: its :class:`~sandbox.spec.scenario.LawSpec`):
    which model each axis runs, whether the paper's theorems apply, and for IDM its linear and string
    stability at the equilibrium behind the leader (Wilson and Ward 2011). The stability is that of
    the bumper gap, whatever the bodies' lengths; with vehicle classes (``lengths_m``, one per car)
    the centre spacing of a pair is ``s_e + (L_i + L_j) / 2``, given as its range over the classes."""
    models = {"y": laws.y.model, "x": laws.x.model}
    out: dict = {"models": models, "theorems_apply": models == {"y": "consensus", "x": "consensus"}}
    if laws.y.model == "idm":
        try:
            s = idm_linear_stability(leader_speed_mps, dict(laws.y.params), car_length_m)
            out["idm"] = {**s.as_dict(), "params": idm_params(dict(laws.y.params)), "verdict": s.verdict()}
            if lengths_m is not None and len(lengths_m):
                lo, hi = float(np.min(lengths_m)), float(np.max(lengths_m))
                out["idm"]["spacing_with_classes_m"] = {"rule": "s_e + (L_i + L_j) / 2", "min": s.s_e_m + lo,
                                                        "max": s.s_e_m + hi}
        except ValueError as exc:
            out["idm"] = {"error": str(exc)}
    return out
