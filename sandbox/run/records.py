"""The records of a run that cross module boundaries: what observers see, what recorders get, how it ended.

:class:`TickView` is the read-only view observers get every tick;
:class:`Recorder` and :class:`Observer` are the two interfaces the tick
calls; :class:`RunOutcome` is how a run ended and its summary.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np

from sandbox.model.graphs import Graph, NodeLayout
from sandbox.model.metrics import TheoryErrors
from sandbox.model.sensing import Sensed
from sandbox.model.state import Frame, WorldState
from sandbox.spec.scenario import Scenario

__all__ = ["LawFault", "NullRecorder", "Observer", "Recorder", "RunOutcome", "SimulationFault", "TickView"]


class SimulationFault(RuntimeError):
    """The state became non-finite or physically impossible; names tick and cars (and the time, when given)."""

    def __init__(self, tick: int, message: str, t_s: float | None = None):
        self.tick = tick
        self.t_s = t_s
        super().__init__(f"tick {tick}{'' if t_s is None else f' (t = {t_s:g} s)'}: {message}")


class LawFault(SimulationFault):
    """A user's law raised (anything but an interrupt) or returned something other than one finite real
    acceleration per car: ``tick N (t = T s): laws.y.model mylaws:accel raised RuntimeError: boom``."""

    def __init__(self, tick: int, t_s: float, axis: str, law: str, message: str):
        self.axis, self.law = axis, law
        super().__init__(tick, f"laws.{axis}.model {law} {message}", t_s)


class TickView(NamedTuple):
    """What observers see every tick, after sensing and before the laws act."""

    tick: int
    t_s: float
    ids: np.ndarray
    state: WorldState
    sensed: Sensed
    node_x: np.ndarray
    node_y: np.ndarray
    node_vx: np.ndarray
    node_vy: np.ndarray
    node_xf: np.ndarray
    leader_y: float
    leader_vy: float
    layout: NodeLayout
    y_changed: bool
    x_changed: bool
    g_y: np.ndarray
    """Per-car longitudinal spacing constant in force this tick [m]."""
    g_x: np.ndarray
    """Per-car lateral spacing constant in force this tick [m]."""
    C: np.ndarray
    """The formation term of eq. (4) in force this tick (C = L x_f under 'recompute')."""
    external: np.ndarray
    """Cars driven as external inputs this tick (lane changes), as a bool mask."""
    world: Any = None
    """The engine's world (:class:`sandbox.engine.world.World`), for read-only queries by guards."""
    new_contacts: tuple = ()
    """Contacts (world.Contact) that began in the physics step that led to this tick."""
    contacts_begun: Mapping[str, int] = {}
    """Contacts begun so far, per kind (the run's one count)."""
    last: bool = False
    """This is the run's last tick (its duration or ``max_ticks``): observers take their final measures."""
    vehicle_class: np.ndarray | None = None
    """An open road's per-car class index into ``class_names`` (None: one class, ``car:``'s body)."""
    class_names: tuple = ()
    class_lengths_m: np.ndarray | None = None
    """Each class's body length [m] (by class index)."""


class Observer(Protocol):
    """Watches a run tick by tick (theory monitors, reliability guards, ...).

    ``on_tick`` may log to the recorder it was built with, but must not change
    the simulation; ``summary()`` returns a dict merged into the run summary.
    """

    def on_tick(self, view: TickView) -> None: ...
    def summary(self) -> dict: ...


class Recorder(Protocol):
    def frame(self, frame: Frame) -> None: ...
    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None: ...
    def close(self) -> None: ...


class NullRecorder:
    """Records nothing (tests, benchmarks)."""

    def frame(self, frame: Frame) -> None:
        pass

    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None:
        pass

    def close(self) -> None:
        pass


@dataclass
class RunOutcome:
    scenario: Scenario
    seed: int
    status: str
    """completed, interrupted or fault."""
    message: str
    ticks: int
    sim_time_s: float
    ids: np.ndarray
    state: WorldState
    x_f: np.ndarray
    levels: np.ndarray
    leader_y: float
    leader_vy: float
    y_graph: Graph
    x_graph: Graph
    layout: NodeLayout
    errors: TheoryErrors
    collisions: dict
    contacts: list
    switches: dict
    wall_s: float
    stage_s: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    """Sections that observers add to the summary."""
    switch_log: object = None
    """Every graph switch of the run (:class:`sandbox.model.switches.SwitchLog`)."""

    @property
    def car_steps_per_s(self) -> float:
        return self.ids.shape[0] * self.ticks / self.wall_s if self.wall_s > 0 else 0.0

    def summary(self) -> dict:
        """The run summary (``--summary`` JSON)."""
        st = self.state
        cars = [
            {"id": int(i), "x_m": float(x), "y_m": float(y), "vx_mps": float(vx), "vy_mps": float(vy),
             "level": int(lv), "x_f": float(xf)}
            for i, x, y, vx, vy, lv, xf in zip(self.ids, st.x, st.y, st.vx, st.vy, self.levels, self.x_f)
        ]
        return {
            "scenario": self.scenario.name,
            "source": self.scenario.source,
            "overrides": {k: v for k, v in self.scenario.overrides},
            "seed": self.seed,
            "status": self.status,
            "message": self.message,
            "sim_time_s": self.sim_time_s,
            "ticks": self.ticks,
            "final": {"cars": cars, "leader": {"y_m": self.leader_y, "vy_mps": self.leader_vy}},
            "graphs": {
                "y": self.y_graph.triples(self.layout, self.ids),
                "x": self.x_graph.triples(self.layout, self.ids),
            },
            "collisions": dict(self.collisions),
            "switches": dict(self.switches),
            "theory": self.errors.as_dict(),
            **self.extras,
            "performance": {
                "wall_s": self.wall_s,
                "car_steps_per_s": self.car_steps_per_s,
                "stage_s": dict(self.stage_s),
            },
        }
