"""Stability and equilibrium analysis of one influence graph, and of a set of them.

Pure numpy/scipy. Everything is computed from the paper's linear model of the
laws (Sections III-VI), never from a simulation. One module per seam:

* :mod:`~sandbox.model.analysis.spectrum`: the reduced Laplacian ``L~``,
  ``Gamma`` and its spectrum from the structure of ``L~``, the Ren-Atkins gain
  condition for complex eigenvalues, the settling time;
* :mod:`~sandbox.model.analysis.assumptions`: levels (A4), the spanning trees
  (A3/B4), equal in-weight, one-level influence (A5), the obstacle Corollary;
* :mod:`~sandbox.model.analysis.equilibrium`: the paper's predicted
  equilibrium and the one the linear system has;
* :mod:`~sandbox.model.analysis.switching`: Theorem 5.1, the paper's P form
  and a common Lyapunov certificate;
* :mod:`~sandbox.model.analysis.impulses`: Theorem 6.1 at a jump of the targets;
* :mod:`~sandbox.model.analysis.axis`: one axis and both axes of one instant;
* :mod:`~sandbox.model.analysis.scenario`: a scenario's analysis before it runs.
"""

from sandbox.model.analysis.assumptions import Check, car_depths, check_assumptions, graph_levels
from sandbox.model.analysis.axis import AxisAnalysis, PairAnalysis, analyse_axis, analyse_pair
from sandbox.model.analysis.equilibrium import Equilibrium, equilibrium, level_gaps, node_xf, solve_reduced
from sandbox.model.analysis.impulses import (
    ImpulseCheck,
    ImpulseReport,
    PositionErrors,
    check_impulse,
    impulse_check,
    position_errors,
    rotation_targets,
)
from sandbox.model.analysis.scenario import StartState, analyze_scenario, sensing_params
from sandbox.model.analysis.spectrum import (
    DENSE_LIMIT,
    SETTLING_FRACTION,
    RenAtkins,
    car_edges,
    complex_quadratic_stable,
    gamma_matrix,
    gamma_roots,
    laplacian_spectrum,
    reduced_laplacian,
    ren_atkins,
    settling_time_s,
)
from sandbox.model.analysis.switching import Certificate, common_lyapunov, paper_form_check

__all__ = [
    "DENSE_LIMIT",
    "SETTLING_FRACTION",
    "AxisAnalysis",
    "Certificate",
    "Check",
    "Equilibrium",
    "ImpulseCheck",
    "ImpulseReport",
    "PairAnalysis",
    "PositionErrors",
    "RenAtkins",
    "StartState",
    "analyse_axis",
    "analyse_pair",
    "analyze_scenario",
    "car_depths",
    "car_edges",
    "check_assumptions",
    "check_impulse",
    "common_lyapunov",
    "complex_quadratic_stable",
    "equilibrium",
    "gamma_matrix",
    "gamma_roots",
    "graph_levels",
    "impulse_check",
    "laplacian_spectrum",
    "level_gaps",
    "node_xf",
    "paper_form_check",
    "position_errors",
    "reduced_laplacian",
    "ren_atkins",
    "rotation_targets",
    "sensing_params",
    "settling_time_s",
    "solve_reduced",
]
