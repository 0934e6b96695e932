"""laneless-sandbox: a pymunk-backed sandbox for laneless traffic with local control laws.

Implements Chavan, Chakraborty and Manjunath, "Stability and Equilibrium
Analysis of Laneless Traffic with Local Control Laws". Layers:

* pure math: :mod:`sandbox.graphs`, :mod:`sandbox.laws`, :mod:`sandbox.metrics`,
  :mod:`sandbox.sensing` (numpy/scipy only);
* engine glue: :mod:`sandbox.world` (pymunk);
* orchestration: :mod:`sandbox.sim`;
* I/O at the edge: :mod:`sandbox.scenario` (YAML), :mod:`sandbox.recording`
  (rerun), :mod:`sandbox.cli`.
"""

__version__ = "0.1.0"

from .scenario import Scenario, ScenarioError, load_scenario, parse_scenario  # noqa: E402
from .sim import RunOutcome, SimulationFault, simulate  # noqa: E402

__all__ = [
    "RunOutcome",
    "Scenario",
    "ScenarioError",
    "SimulationFault",
    "__version__",
    "load_scenario",
    "parse_scenario",
    "simulate",
]
