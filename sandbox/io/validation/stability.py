"""The load-time stability check: the exact per-tick map the sandbox integrates, on each axis.

The sandbox holds each tick's command over ``time.substeps`` explicit pymunk steps, so a law that
is stable in continuous time can diverge in the run (issue: b = 0.01, k = 0.5, dt = 0.1).
:func:`sandbox.model.discrete.discrete_stability` judges that map per Laplacian eigenvalue mu;
this module picks the eigenvalues known before anything runs:

* an axis the cone rule builds: every car puts its whole in-weight W on a one-level graph, so
  the reduced Laplacian is triangular with W on its diagonal and every mu = W;
* an axis with a fixed graph (``graphs.y`` / ``graphs.x``): the eigenvalues of that graph's reduced
  Laplacian as the run builds it (:func:`sandbox.model.fixed_graphs.resolve`, unnormalised
  weights included), from its structure (:func:`sandbox.model.analysis.spectrum.laplacian_spectrum`).

Graphs the cone rule builds with other mu (obstacles with unequal shares, multi-level influence)
are judged by the live monitor when they appear.

A fixed graph whose *continuous* law is already unstable for the gains (a mode with no stable
root, such as ``cyclic_lateral_graph``'s complex pair under Ren and Atkins' bound) is a question
for the theory, which ``laneless analyze`` answers (NOT STABLE); it is not refused here, so
that such graphs stay runnable demonstrations (and the sweep over their gains keeps every
variant). What is refused is the integration itself: a law the continuous analysis calls stable
whose per-tick map is not.
The problem points at ``time.dt_s``, the real limit (more substeps relax the condition at most
from ``b > k dt`` to ``b > k dt / 2``).
"""

from __future__ import annotations

import numpy as np

from sandbox.io.checker import Checker
from sandbox.model.discrete import continuous_rate_per_s, describe_instability
from sandbox.spec.scenario import FixedGraphSpec, Scenario

__all__ = ["axis_modes", "check_stability", "fixed_graph_modes"]


def fixed_graph_modes(spec: FixedGraphSpec, scn: Scenario) -> np.ndarray:
    """Eigenvalues of the reduced Laplacian of a fixed graph as the run builds it (complex)."""
    from sandbox.model.analysis.spectrum import laplacian_spectrum, reduced_laplacian
    from sandbox.model.fixed_graphs import resolve
    from sandbox.model.graphs import NodeLayout
    from sandbox.spec.scenario import formation_car_ids

    if scn.formation is not None:
        ids = sorted(i for row in formation_car_ids(scn.formation.levels, scn.formation.per_level) for i in row)
    else:
        ids = sorted(c.id for c in scn.cars)
    ids_a = np.array(ids, dtype=np.int64)
    n_obst = len(scn.obstacles) + sum(1 for e in scn.events if e.action == "add_obstacle")
    layout = NodeLayout(len(ids), n_obst)
    with np.errstate(over="ignore", invalid="ignore"):
        graph = resolve(spec, ids_a, layout, scn.laws.W)
        mu, _ = laplacian_spectrum(reduced_laplacian(graph, layout.n_cars))
    return mu


def axis_modes(scn: Scenario, axis: str) -> tuple[np.ndarray, str]:
    """The eigenvalues mu judged on ``axis`` ('y' or 'x') and where they come from."""
    fixed = getattr(scn.graphs, axis, None) if scn.graphs is not None else None
    if fixed is None:
        return np.array([scn.laws.W]), "every mu = W"
    mu = np.unique(fixed_graph_modes(fixed, scn))
    if np.all(mu.imag == 0):
        mu = np.unique(mu.real)
    return mu, f"the fixed graph graphs.{axis}"


def check_stability(scn: Scenario, chk: Checker) -> None:
    """Refuse an axis whose continuous law is stable and whose per-tick map is not (the paper's consensus
    law only: another law's gains b and k are not its parameters)."""
    dt, m = scn.time.dt_s, scn.time.substeps
    for axis in ("y", "x"):
        law = getattr(scn.laws, axis)
        if law.model != "consensus":
            continue
        mu, source = axis_modes(scn, axis)
        where = f"laws.{axis}" + ("" if source.startswith("every") else f", {source}")
        if not np.all(np.isfinite(mu)):
            chk.fail("time.dt_s", f"the per-tick map of laws.{axis} cannot be judged: {source} has "
                     f"non-finite Laplacian eigenvalues (weights too large to add up) ({where})")
            continue
        if not continuous_rate_per_s(mu, law.b, law.k) < 0:
            continue  # not stable in continuous time either: analyze says so
        text = describe_instability(mu, law.b, law.k, dt, m)
        if text is not None:
            chk.fail("time.dt_s", f"{text} ({where}; time.substeps = {m})")
