"""A scenario's analysis before it runs (what ``laneless analyze`` prints): nothing is simulated.

Pure numpy/scipy. The initial graphs are what the cones (or the scenario's
``graphs:``) give on the initial state; the equilibrium graphs are what they
give with every car at the equilibrium the initial graphs predict. For both:
margins, Laplacian spectra, the Ren-Atkins gain condition, every assumption
with the cars and edges that break it, the predicted spacing, the settling
time of the slowest mode, and the switching certificate over the two.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from sandbox.model.analysis.axis import PairAnalysis, analyse_pair
from sandbox.model.analysis.equilibrium import node_xf
from sandbox.model.analysis.spectrum import reduced_laplacian
from sandbox.model.analysis.switching import common_lyapunov, paper_form_check
from sandbox.model.graphs import NodeLayout
from sandbox.model.idm import law_analysis
from sandbox.model.laws import formation_offsets
from sandbox.model.sensing import Sensed, SensingParams, sense
from sandbox.spec.scenario import Scenario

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


def sensing_params(scn: Scenario) -> SensingParams:
    """The cone rule's parameters of a scenario: its sensing (level rule included), W and split of the
    laws, the road's boundary."""
    s = scn.sensing
    return SensingParams(s.y.cone_deg, s.y.range_m, s.x.cone_deg, s.x.range_m, s.level_tol_m,
                         scn.laws.W, scn.laws.split, scn.road.boundary, s.level_rule)


def analyze_scenario(scn: Scenario, init: StartState) -> dict:
    """The whole analysis of ``scn`` from the initial state ``init``, as a plain dict (``analyze --json``)."""
    # Imported here: fixed_graphs imports this package (levels, rotation targets).
    from sandbox.model.fixed_graphs import FixedGraphs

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
    out["law"] = law_analysis(lw, scn.leader.speed_mps, scn.car.length_m)
    return out
