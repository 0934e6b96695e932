"""The observer a run gets instead of the theory monitor when a law is not the paper's.

The paper's theorems (3.1, 4.1, 5.1 and 6.1) are proved for the consensus laws eq. (2) and eq. (4);
with any other law on either axis :class:`LawMonitor` says once that they do not apply (an event,
and ``analysis.applies = false`` in the summary) and keeps the metrics that do not depend on the
law: the level spacing against the law's own equilibrium spacing (IDM's ``s_e + car length`` at the
leader's speed, with vehicle classes ``s_e + (L_l + L_{l-1}) / 2`` per level from the levels' mean
body lengths, the leader as long as level 1; ``g_y/W`` for a law it knows nothing about) and the
speed error against the leader.
Contacts and the closest gap stay with the contact guard, which every run has.

A run of the paper's laws gets the same ``law.*`` figures from :meth:`LawMonitor.for_consensus`
beside the theory monitor, so one figure means "spacing error against the law's own equilibrium"
whichever law runs: for consensus that equilibrium is Theorem 3.1's gap ``g_y/W`` (the ``g_y`` in
force each tick), and ``law.spacing_error_m`` at the end equals ``theory.max_level_gap_error_m``.
It says nothing about the theorems (the theory monitor does) and logs nothing to the recording.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.idm import idm_linear_stability
from sandbox.model.metrics import delayed_spacing_targets, spacing_speed_errors, theory_errors
from sandbox.run.records import TickView
from sandbox.run.sink import NullSink, Sink
from sandbox.spec.scenario import CarSpec, Delays, LawSpec, TimeSpec

__all__ = ["LawMonitor", "uses_consensus"]


def uses_consensus(laws: LawSpec) -> bool:
    """True when both axes run the paper's consensus laws (the theorems apply)."""
    return laws.y.model == "consensus" and laws.x.model == "consensus"


class LawMonitor:
    """Metrics of a run whose laws are not both the paper's (module docstring)."""

    def __init__(self, laws: LawSpec, car: CarSpec, leader_speed_mps: float, sink: Sink | None = None,
                 time: TimeSpec | None = None, lengths_m: np.ndarray | None = None):
        self.laws, self.sink = laws, sink or NullSink()
        self.lengths_m = None if lengths_m is None else np.asarray(lengths_m, dtype=float)
        """Each car's body length (vehicle classes; rows as the state's), None without classes."""
        # Measured on the recorded frames and the last tick (peaks are over those, like the recording's).
        self.every = time.record_every if time is not None else 1
        self.models = {"y": laws.y.model, "x": laws.x.model}
        self.consensus = False
        """Only the ``law.*`` figures of a consensus run (:meth:`for_consensus`)."""
        self.idm = None
        self.spacing_m = laws.y.g_m / laws.W
        self.spacing_source = "g_y/W"
        if laws.y.model == "idm":
            try:
                self.idm = idm_linear_stability(leader_speed_mps, dict(laws.y.params), car.length_m)
                self.spacing_m, self.spacing_source = self.idm.spacing_m, "idm equilibrium s_e + car length"
                if self.lengths_m is not None:
                    self.spacing_source = ("idm equilibrium s_e + (L_l + L_(l-1)) / 2 per level (the levels' "
                                           "mean class lengths)")
            except ValueError as exc:
                self.idm_error = str(exc)
        self._announced = False
        self.peak_spacing = 0.0
        self.peak_speed = 0.0
        self.final: tuple[float, float, float] | None = None
        self.sensing_delay_s = 0.0

    @classmethod
    def for_consensus(cls, laws: LawSpec, car: CarSpec, leader_speed_mps: float,
                      time: TimeSpec | None = None, *, delays: Delays) -> LawMonitor:
        """The ``law.*`` figures of a run of the paper's laws (module docstring): no event, no
        ``analysis`` section, no scalars; the spacing against the ``g_y/W`` in force each tick (plus
        ``v0 tau`` with a neighbour-only delay, :func:`sandbox.model.metrics.delayed_spacing_targets`)."""
        mon = cls(laws, car, leader_speed_mps, time=time)
        mon.consensus, mon._announced = True, True
        mon.sensing_delay_s = delays.sensing_s
        mon.spacing_source = ("g_y/W (Theorem 3.1's equilibrium gap, the g_y in force)" if not delays.sensing_ticks
                              else "g_y/W + v0 tau (Theorem 3.1's gap with the neighbour-only delay tau)")
        return mon

    def detail(self) -> str:
        other = ", ".join(f"laws.{a}.model = {m}" for a, m in self.models.items() if m != "consensus")
        return (f"the paper's theorems (3.1, 4.1, 5.1, 6.1) do not apply: {other}; contact, spacing and speed "
                "metrics are kept")

    def on_tick(self, view: TickView) -> None:
        if not self._announced:
            self._announced = True
            self.sink.event(view.tick, view.t_s, f"theory: {self.detail()}", "WARN")
        if view.tick % self.every and not view.last:
            return
        st = view.state
        # The spacing error against this law's equilibrium spacing (theory_errors' gap is mean(g_y) / W).
        if self.consensus:
            lay = view.layout
            g_y = delayed_spacing_targets(view.g_y, view.sensed.y, lay.n_cars, lay.size - lay.n_obstacles,
                                          view.leader_vy, self.sensing_delay_s)
            # Only the spacing and speed errors (theory_errors' same expressions, no lateral errors or spreads).
            gap, spacing, speed = spacing_speed_errors(st.y, st.vx, st.vy, view.sensed.levels, view.leader_y,
                                                       view.leader_vy, g_y, self.laws.W)
            self.peak_spacing = max(self.peak_spacing, spacing)
            self.peak_speed = max(self.peak_speed, speed)
            self.final = (view.t_s, spacing, speed)
            self.spacing_m = gap
            return  # the recording has the theory's errors already
        g_y = np.full(1, self.spacing_m * self.laws.W)
        e = theory_errors(st.x, st.y, st.vx, st.vy, view.sensed.levels, view.leader_y, view.leader_vy,
                          np.zeros_like(st.x), st.x, g_y, 0.0, self.laws.W)
        if self.idm is not None and self.lengths_m is not None:
            e = e._replace(max_level_gap_error_m=self._class_gap_error(st.y, view.sensed.levels, view.leader_y))
        self.peak_spacing = max(self.peak_spacing, e.max_level_gap_error_m)
        self.peak_speed = max(self.peak_speed, e.max_speed_error_mps)
        self.final = (view.t_s, e.max_level_gap_error_m, e.max_speed_error_mps)
        self.sink.scalars(view.tick, view.t_s, {"law/spacing_error_m": e.max_level_gap_error_m,
                                                "law/speed_error_mps": e.max_speed_error_mps})

    def _class_gap_error(self, y: np.ndarray, levels: np.ndarray, leader_y: float) -> float:
        """Largest |level gap - (s_e + (L_l + L_{l-1}) / 2)| over the levels, L_l a level's mean body length."""
        levels = np.asarray(levels, dtype=np.int64)
        if y.size == 0:
            return 0.0
        n_lv = int(levels.max())
        count = np.bincount(levels, minlength=n_lv + 1)[1:]
        present = count > 0
        safe = np.maximum(count, 1)
        mean_y = np.bincount(levels, weights=y, minlength=n_lv + 1)[1:] / safe
        mean_len = np.bincount(levels, weights=self.lengths_m, minlength=n_lv + 1)[1:] / safe
        fronts = np.concatenate(([leader_y], mean_y[:-1]))
        ahead_len = np.concatenate((mean_len[:1], mean_len[:-1]))
        target = self.idm.s_e_m + 0.5 * (mean_len + ahead_len)
        self.level_targets_m = [float(v) for v in target[present]]
        err = np.abs(fronts - mean_y - target)[present]
        return float(err.max()) if err.size else 0.0

    def summary(self) -> dict:
        law: dict = {"y": self.models["y"], "x": self.models["x"], "target_spacing_m": self.spacing_m,
                     "target_spacing_source": self.spacing_source, "peak_spacing_error_m": self.peak_spacing,
                     "peak_speed_error_mps": self.peak_speed}
        if self.final is not None:
            law.update(final_t_s=self.final[0], spacing_error_m=self.final[1], speed_error_mps=self.final[2])
        if getattr(self, "level_targets_m", None) is not None:  # vehicle classes: one target per level
            law.update(target_spacing_m=None, target_spacing_m_per_level=self.level_targets_m)
        if self.idm is not None:
            law["idm"] = {**self.idm.as_dict(), "verdict": self.idm.verdict()}
        elif getattr(self, "idm_error", None):
            law["idm"] = {"error": self.idm_error}
        finite = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in law.items()}
        if self.consensus:
            return {"law": finite}
        return {"analysis": {"applies": False, "detail": self.detail(), "laws": dict(self.models)}, "law": finite}
