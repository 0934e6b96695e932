"""A scenario's analysis before it runs (what ``laneless analyze`` prints): nothing is simulated.

Pure numpy/scipy. The initial graphs are what the cones (or the scenario's
``graphs:``) give on the initial state; the equilibrium graphs are what they
give with every car at the equilibrium the initial graphs predict. For both:
margins, Laplacian spectra, the Ren-Atkins gain condition, every assumption
with the cars and edges that break it, the predicted spacing, the settling
time of the slowest mode, and the switching certificate over the two.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Protocol

import numpy as np

from sandbox.model.analysis.axis import PairAnalysis, analyse_pair
from sandbox.model.analysis.equilibrium import node_xf
from sandbox.model.analysis.spectrum import acyclic_by_chain, diagonal_laplacian, reduced_laplacian
from sandbox.model.analysis.switching import common_lyapunov, paper_form_check
from sandbox.model.graphs import NodeLayout
from sandbox.model.idm import law_analysis
from sandbox.model.laws import formation_offsets
from sandbox.model.sensing import Sensed, SensingParams, sense
from sandbox.spec.scenario import LawSpec, Scenario, SensingSpec, TimeSpec

__all__ = ["StartState", "analyze_scenario", "sensing_params"]

#: Rounds of "place the cars at the predicted equilibrium and sense again" before giving up on a fixed point.
EQUILIBRIUM_ROUNDS = 4


class StartState(Protocol):
    """The initial state the analysis starts from (``sandbox.run.tick.InitialState`` is one)."""

    ids: np.ndarray
    x: np.ndarray
    y: np.ndarray
    x_f: np.ndarray
    leader_y: float


#: The fields of a scenario's sensing record (its keys).
_SENSING_FIELDS = frozenset(f.name for f in fields(SensingSpec))


def sensing_params(scn: Scenario) -> SensingParams:
    """The cone rule's parameters of a scenario: its sensing (level rule included), W and split of the
    laws, the road's boundary."""
    s = scn.sensing
    # A sensing key the model reads under its own name passes through by that name (level_tol_m,
    # level_rule, ...): a new one needs its field in SensingParams and no line here.
    same = {name: getattr(s, name) for name in SensingParams._fields if name in _SENSING_FIELDS}
    return SensingParams(y_cone_deg=s.y.cone_deg, y_range_m=s.y.range_m, x_cone_deg=s.x.cone_deg,
                         x_range_m=s.x.range_m, W=scn.laws.W, split=scn.laws.split, boundary=scn.road.boundary,
                         **same)



def analyze_scenario(scn: Scenario, init: StartState) -> dict:
    """The whole analysis of ``scn`` from the initial state ``init``, as a plain dict (``analyze --json``)."""
    # Imported here: fixed_graphs imports this package (levels, rotation targets).
    from sandbox.model.fixed_graphs import FixedGraphs
    from sandbox.model.vehicles import fleet_for

    n = init.ids.shape[0]
    layout = NodeLayout(n)
    params = sensing_params(scn)
    fixed = FixedGraphs(scn.graphs, scn.laws.W, init.ids, layout) if FixedGraphs.needed(scn.graphs) else None
    lw = scn.laws
    xf_nodes = node_xf(layout, init.x_f, scn.road.width_m, lw.x.g_m)
    node_x = np.zeros(layout.size)
    node_x[layout.rights] = scn.road.width_m
    for i, ob in enumerate(scn.obstacles):
        if layout.obstacle(i) < layout.size:
            node_x[layout.obstacle(i)] = ob.x_m

    def graphs_at(x: np.ndarray, y: np.ndarray) -> Sensed:
        sensed = sense(x, y, np.zeros(n), np.full(n, scn.road.width_m), layout, params)
        return fixed.apply(sensed, x) if fixed is not None else sensed

    def analyse(sensed: Sensed) -> PairAnalysis:
        C = formation_offsets(sensed.x, xf_nodes, n)
        return analyse_pair(sensed.y, sensed.x, layout, init.ids, ky=lw.y.k, by=lw.y.b, kx=lw.x.k, bx=lw.x.b,
                            W=lw.W, g_y=lw.y.g_m, g_x=lw.x.g_m, C=C, node_x=node_x, v0=scn.leader.speed_mps,
                            x_f=init.x_f, levels=sensed.levels, dt_s=scn.time.dt_s, substeps=scn.time.substeps)

    s0 = graphs_at(init.x, init.y)
    a0 = analyse(s0)
    # Equilibrium graphs: place every car where a0 says it settles, sense again (a few rounds to a fixed point).
    sensed, a = s0, a0
    consistent = False
    for _ in range(EQUILIBRIUM_ROUNDS):
        eq = a.eq
        off = eq.y_offset_m if eq.y_offset_m is not None else eq.paper_offset_m
        ex = eq.x_m if eq.x_m is not None else eq.paper_x_m
        s1 = graphs_at(ex, init.leader_y - off)
        same = s1.y.same_edges(sensed.y) and s1.x.same_edges(sensed.x)
        sensed, a = s1, analyse(s1)
        if same:
            consistent = True
            break
    graphs_y = [s0.y] + ([sensed.y] if not sensed.y.same_edges(s0.y) else [])
    graphs_x = [s0.x] + ([sensed.x] if not sensed.x.same_edges(s0.x) else [])
    cert_y = common_lyapunov(graphs_y, n, k=lw.y.k, b=lw.y.b)
    cert_x = common_lyapunov(graphs_x, n, k=lw.x.k, b=lw.x.b)
    out = {"scenario": scn.name, "source": scn.source, "cars": n, **a0.as_dict(init.ids)}
    out["failing_assumptions"] = {k: v.detail for k, v in a0.failing().items()}
    out["graphs"] = {"y": s0.y.triples(layout, init.ids), "x": s0.x.triples(layout, init.ids)}
    eqd = a.as_dict(init.ids)
    eqd["failing_assumptions"] = {k: v.detail for k, v in a.failing().items()}
    eqd["self_consistent"] = consistent
    eqd["graphs"] = {"y": sensed.y.triples(layout, init.ids), "x": sensed.x.triples(layout, init.ids)}
    out["equilibrium_graphs"] = eqd
    out["lyapunov"] = {
        "paper_form": paper_form_check(reduced_laplacian(s0.y, n).toarray(), lw.y.k, lw.y.b).as_dict()
        if n <= 400 else {"holds": False, "detail": "top-left block of Gamma^T P + P Gamma is zero for every R"},
        "y": cert_y.as_dict(), "x": cert_x.as_dict()}
    # Which law each axis runs; for IDM its linear and string stability (model/idm.py).
    fleet = fleet_for(scn)
    out["law"] = law_analysis(lw, scn.leader.speed_mps, scn.car.length_m, None if fleet is None else fleet.length_m)
    # Beyond the ideal cars: reaction and neighbour delay margins, string stability, saturation, per axis.
    for part, sn, an in ((out, s0, a0), (eqd, sensed, a)):
        for axis, extra in delay_string_saturation(scn.laws, scn.time, fleet, sn, an, n).items():
            part[axis].update(extra)
    return out


#: Above this many cars the neighbour-only delay margin of a cyclic graph with unequal in-weights is not
#: computed (dense eigenvalues of a map of dimension n (d + 2) for every d scanned; with equal in-weights
#: the margin comes from each mode's unit-circle crossings at any size).
NEIGHBOUR_DELAY_MAX_CARS = 50


def _unique_modes(mu: np.ndarray) -> np.ndarray:
    """The distinct modes of ``mu`` (equal to 1e-9): the delay margins loop over them."""
    mu = np.asarray(mu)
    if mu.size == 0:
        return mu
    real_key = np.round(mu.real, 9) if mu.ndim == 1 and mu.dtype == np.complex128 and not mu.imag.any() else None
    if real_key is not None and np.isfinite(real_key).all():
        # Every imaginary part zero (an acyclic car graph's modes): the complex key below orders and groups by its
        # real part alone (its imaginary parts are all zero; its real part is this key plus a zero), and unique's
        # return_index sorts stably (the first of each group), so the real key keeps the same positions; no NaN
        # for the two to group differently.
        _, idx = np.unique(real_key, return_index=True)
    else:
        key = np.round(mu.real, 9) + 1j * np.round(np.imag(mu), 9)
        _, idx = np.unique(key, return_index=True)
    return mu[np.sort(idx)]


def _class_limit(fleet, axis: str) -> dict | None:
    """The smallest finite limit of the classes present on one axis: ``{class, limit, a_max_mps2}``
    (along the road the smaller of max_accel and max_brake, across it max_lateral); None if none."""
    if fleet is None or not fleet.limited:
        return None
    keys = ("max_accel_mps2", "max_brake_mps2") if axis == "y" else ("max_lateral_accel_mps2",)
    best = None
    for c, name in enumerate(fleet.names):
        m = fleet.class_index == c
        if not m.any():
            continue
        for key in keys:
            v = float(getattr(fleet, key)[m].min())
            if math.isfinite(v) and (best is None or v < best["a_max_mps2"]):
                best = {"class": name, "limit": key, "a_max_mps2": v}
    return best


def delay_string_saturation(laws: LawSpec, time: TimeSpec, fleet, sensed: Sensed, pair: PairAnalysis,
                            n: int, x_levels: np.ndarray | None = None) -> dict:
    """Per axis, on the modes ``pair`` analysed (mu of L~; W for the cone rule's normal case, every
    car's in-weight W): the reaction-delay margin (continuous and sampled), the neighbour-only
    delay verdict, the string-stability gain per level and after the formation's levels, and (when
    vehicle classes set limits) the largest initial error and speed step with no car saturating.

    ``x_levels``: :func:`sandbox.model.graphs.levels_from_edges` of the X graph's car-to-car edges when the
    caller has it (the live monitor's certificate made it): what :func:`car_depths` computes from them."""
    from sandbox.model.analysis.assumptions import car_depths
    from sandbox.model.delay import (
        DELAYED_MAP_DENSE_DIM,
        delay_margin,
        equal_in_weights,
        neighbour_delay_margin,
        neighbour_delay_verdict,
        sampled_delay_margin,
    )
    from sandbox.model.string_stability import sampled_peak_gain, saturation_scale, string_gain

    dt_s, m, W = time.dt_s, time.substeps, laws.W
    out: dict = {}
    margins: dict = {}
    """(the modes' dtype, shape and bytes, b and k with their types) -> the two reaction-delay margins: pure
    functions of those, so an axis on the other's modes and gains (the same laws on both) gets the same ones."""
    for axis in ("y", "x"):
        an = getattr(pair, axis)
        law = getattr(laws, axis)
        b, k = law.b, law.k
        g = getattr(sensed, axis)
        d: dict = {}
        modes = _unique_modes(an.laplacian_eigenvalues)
        # (1) reaction delay
        if modes.size and b > 0 and k > 0:
            key = (modes.dtype.str, modes.shape, modes.tobytes(), type(b), b, type(k), k)  # (b, k > 0: no signed 0)
            if key not in margins:
                margins[key] = (delay_margin(modes, b, k), sampled_delay_margin(modes, b, k, dt_s, m))
            cm, sm = margins[key]
            d["reaction_delay"] = {
                "tau_max_s": cm.tau_max_s, "crossover_rad_s": cm.crossover_rad_s,
                "phase_margin_rad": cm.phase_margin_rad,
                "worst_mu": cm.worst_mu.real if cm.worst_mu.imag == 0 else [cm.worst_mu.real, cm.worst_mu.imag],
                "sampled_max_ticks": sm.max_stable_ticks, "sampled_max_s": sm.max_stable_s,
                "sampled_radius_at_max": sm.radius_at_max, "sampled_radius_past_max": sm.radius_past_max,
                "dt_s": dt_s, "substeps": m}
        else:
            d["reaction_delay"] = None
        # (2) neighbour-only delay
        if n and b > 0 and k > 0:
            chain = sensed.levels if axis == "y" else x_levels
            if an.acyclic and acyclic_by_chain(g, n, chain):
                # (acyclic, no self-loop: all the verdict reads of L~ is its acyclicity and its diagonal)
                L = diagonal_laplacian(g, n)
            else:
                L = reduced_laplacian(g, n)
            ticks = max(int(d["reaction_delay"]["sampled_max_ticks"]) if d["reaction_delay"] else 1, 1)
            if an.acyclic:
                v = neighbour_delay_verdict(L, b, k, dt_s, m, ticks)
                reason = v.reason.replace(f"a neighbour-only delay of {ticks} tick(s)", "a neighbour-only delay of any length")
                d["neighbour_delay"] = {"acyclic": True, "stable": bool(v.stable), "margin_ticks": math.inf,
                                        "margin_s": math.inf, "computed": True, "reason": reason}
            elif n > NEIGHBOUR_DELAY_MAX_CARS and not equal_in_weights(L.diagonal()):
                d["neighbour_delay"] = {
                    "acyclic": False, "stable": None, "margin_ticks": None, "margin_s": None, "computed": False,
                    "reason": f"cyclic car graph with unequal in-weights: stability changes with a neighbour-only "
                              f"delay, but the margin is not computed: {n} cars, larger than "
                              f"{NEIGHBOUR_DELAY_MAX_CARS} (dense eigenvalues of dimension n (d + 2) per delay d)"}
            else:
                nm = neighbour_delay_margin(L, b, k, dt_s, m)
                mt = nm.ticks
                how = ("the unit-circle crossings of each mode of (D5) (equal in-weights)" if nm.method == "crossings"
                       else "the eigenvalues of the delayed per-tick map d = 0, 1, ... (unequal in-weights)")
                if mt < 0:
                    verdict = "unstable without delay"
                elif mt == math.inf:
                    verdict = "stable for every delay (no mode's crossing is reached)"
                elif nm.capped:
                    verdict = (f"not computed past {int(mt)} tick(s): stable for every delay up to {int(mt)} tick(s), "
                               f"the margin is larger than {int(mt)} tick(s) (the scan's cap"
                               + (f", a map of dimension n (d + 2) <= {DELAYED_MAP_DENSE_DIM} and a stated budget"
                                  if nm.method == "dense" else "") + ")")
                else:
                    verdict = f"stable for every delay up to {int(mt)} tick(s), unstable at {int(mt) + 1}"
                reason = (f"cyclic car graph, but a neighbour-only delay of any length does not change stability here: "
                          f"{how} shows no mode's roots reaching the unit circle" if mt == math.inf else
                          f"cyclic car graph: stability does change with a neighbour-only delay; from {how}: {verdict}")
                d["neighbour_delay"] = {"acyclic": False, "stable": mt >= 0,
                                        "margin_ticks": mt if mt == math.inf else int(mt),
                                        "margin_s": (mt * dt_s if mt == math.inf else int(mt) * dt_s) if mt >= 0
                                        else math.nan, "computed": True, "capped": bool(nm.capped),
                                        "cap_ticks": nm.cap, "method": nm.method, "reason": reason}
        else:
            d["neighbour_delay"] = None
        # (3) string stability over the formation's levels (Y: levels from the leader; X: the longest
        # car-to-car chain outwards from the wall)
        if axis == "y":
            levels = int(np.max(sensed.levels, initial=0)) if n else 0
        else:
            if x_levels is not None:  # (car_depths' own result from the same levels: level - 1, None on a cycle)
                depth = x_levels - 1 if x_levels.all() else None
            else:
                depth, _ = car_depths([g], n)
            levels = int(depth.max(initial=-1)) + 1 if depth is not None and n else 0
        if b > 0 and k > 0 and W > 0:
            sg = string_gain(b, k, W, max(levels, 1))
            st = {"W": W, "levels": levels, "peak_gain": sg.peak, "peak_rad_s": sg.peak_rad_s,
                  "amplification": sg.peak ** levels}
            try:
                ss = sampled_peak_gain(b, k, W, dt_s, m, max(levels, 1))
                st.update(sampled_peak_gain=ss.peak, sampled_peak_rad_s=ss.peak_rad_s,
                          sampled_amplification=ss.peak ** levels)
            except ValueError as e:
                st.update(sampled_peak_gain=None, sampled_peak_rad_s=None, sampled_amplification=None,
                          sampled_detail=str(e))
            if axis == "x" and levels == 0 and n:
                st["detail"] = "cyclic car graph: no chain of levels outwards from the wall"
            d["string_stability"] = st
        else:
            d["string_stability"] = None
        # (4) saturation, from the smallest limit of the classes present
        lim = _class_limit(fleet, axis)
        if lim is not None and b > 0 and k > 0 and W > 0:
            a_max = lim["a_max_mps2"]
            d["saturation"] = {**lim, "W": W,
                               "max_initial_error_m": saturation_scale(b, k, W, a_max, 1.0, 0.0),
                               "max_speed_step_mps": saturation_scale(b, k, W, a_max, 0.0, -1.0)}
        else:
            d["saturation"] = None
        out[axis] = d
    return out
