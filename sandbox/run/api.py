"""The Python API: load a scenario, run it tick by tick or whole, with the scenario's laws or your own.

The same code path as ``laneless run``: the scenario goes through the strict loader and validation,
the recorder and observers come from the one assembly (:mod:`sandbox.run.assembly`), and the tick is
:class:`sandbox.run.tick.Pipeline`. Example::

    import numpy as np
    import sandbox

    def gentle(inp, params):                     # a law: one snapshot -> one acceleration per car
        ahead = inp.leader_y_m - inp.y_m         # (the LawInput fields are in sandbox.model.law_interface)
        return params["k"] * (ahead - params["gap_m"] * inp.levels) - params["b"] * (inp.vy_mps - inp.leader_vy_mps)

    scn = sandbox.load_scenario("quick_convoy", ["time.duration_s=20"])     # a path, a shipped name or YAML text
    run = sandbox.Run(scn, law_y=(gentle, {"k": 0.3, "b": 1.2, "gap_m": 20}))
    while run.step():                                                        # one tick per call
        if run.state.tick % 100 == 0:
            print(run.state.t_s, run.state.vy_mps.mean())
    print(run.summary()["collisions"])

    out = sandbox.run_scenario(scn, law_y="idm", out="recordings/idm.rrd")  # the whole run, with a recording

A law given here is ``law_y=`` / ``law_x=``: a model name (``"consensus"``, ``"idm"``,
``"package.module:function"``, an entry point of ``laneless.laws``), a callable (it receives
``laws.<axis>.params``) or ``(callable, params)``. The scenario the run reports is the given one with
``laws.<axis>.model`` set to what runs (a callable as ``module:qualname``), so the summary, the
recording and the observers see the law that acts: with anything but consensus the paper's
theorems are reported as not applying (:mod:`sandbox.run.law_monitor`).

A scenario is data: loading one never imports the code it names. A law the scenario itself names by
``package.module:function`` is imported by :class:`Run` / :func:`run_scenario` only with ``trust_code=True``
(as ``laneless run --trust-code``); without it they raise :class:`sandbox.ScenarioError` with one line
saying so. Built-in laws, installed entry points of ``laneless.laws`` and laws given here in Python
need no opt-in.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sandbox.run.assembly import observers_for, recorder_for
from sandbox.run.laws import ResolvedLaw, as_law, require_trusted
from sandbox.run.records import Recorder, RunOutcome
from sandbox.run.tick import Pipeline
from sandbox.spec.scenario import Scenario

__all__ = ["Run", "RunState", "load_scenario", "run_scenario"]


def load_scenario(path_or_text: str | Path | Scenario, overrides: Sequence[str] = ()) -> Scenario:
    """A validated scenario from a file path, a shipped scenario's name, or YAML text.

    ``overrides`` are ``KEY=VALUE`` strings, as ``laneless run --set``. Text is told from a path by a
    newline or a ``key:`` mapping in it; problems raise :class:`sandbox.ScenarioError` (every problem,
    located, as the CLI prints them). Nothing the scenario names is imported (a run does that, with
    ``trust_code=True``).
    """
    from sandbox.io.catalog import locate
    from sandbox.io.scenario import load_scenario as _load
    from sandbox.io.scenario import parse_scenario

    if isinstance(path_or_text, Scenario):
        if overrides:
            return parse_scenario(path_or_text.text, path_or_text.source, [*path_or_text.overrides, *overrides])
        return path_or_text
    if isinstance(path_or_text, str) and ("\n" in path_or_text or ": " in path_or_text):
        return parse_scenario(path_or_text, "<string>", list(overrides))
    return _load(locate(str(path_or_text)), list(overrides))


class RunState(NamedTuple):
    """The state of a run after its last tick, as arrays in ascending car id order."""

    tick: int
    t_s: float
    ids: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    leader_y_m: float
    leader_vy_mps: float
    ay_mps2: np.ndarray
    """The last commanded longitudinal accelerations (zeros before the first tick)."""
    ax_mps2: np.ndarray
    levels: np.ndarray | None
    """Each car's level (A4) as sensed on the last tick (None before the first)."""


def _labelled(scn: Scenario, laws: dict[str, ResolvedLaw]) -> Scenario:
    """``scn`` with ``laws.<axis>.model`` (and params) set to what runs on each axis."""
    lw = scn.laws
    axes = {}
    for axis, law in laws.items():
        cur = getattr(lw, axis)
        params = () if law.name == "consensus" else tuple(law.params.items())
        axes[axis] = cur if (cur.model, cur.params) == (law.name, params) else replace(cur, model=law.name,
                                                                                         params=params)
    return replace(scn, laws=replace(lw, **axes)) if any(axes[a] is not getattr(lw, a) for a in axes) else scn


class Run:
    """One run of a scenario, stepped from Python: ``step()``, ``state``, ``summary()``, ``finish()``.

    ``recorder``: any recorder (``None``: the one assembly's, writing ``out`` when given, else
    nothing); ``theory``: attach the live theory observers (as ``laneless run`` without
    ``--no-theory``); ``max_ticks``: stop early; ``trust_code``: import the laws the scenario names by
    ``package.module:function`` (runs that code; :class:`sandbox.ScenarioError` without it);
    ``observers``: instead of the one assembly's (:func:`sandbox.run.assembly.observers_for`).
    """

    def __init__(self, scenario: Scenario | str | Path, recorder: Recorder | None = None, *, law_y=None,
                 law_x=None, out: str | Path | None = None, theory: bool = True, max_ticks: int | None = None,
                 trust_code: bool = False, observers: Sequence | None = None):
        scn = load_scenario(scenario)
        require_trusted(scn, trust_code, tuple(a for a, given in (("y", law_y), ("x", law_x)) if given is None))
        laws = {"y": as_law(law_y, scn.laws.y, "y", trust_code=trust_code),
                "x": as_law(law_x, scn.laws.x, "x", trust_code=trust_code)}
        self.scenario = scn = _labelled(scn, laws)
        self.recorder = recorder if recorder is not None else recorder_for(scn, out)
        if observers is None:
            observers = observers_for(scn, self.recorder, theory=theory)
        self._pipeline = Pipeline(scn, self.recorder, observers=observers,
                                  max_ticks=max_ticks, law_y=laws["y"], law_x=laws["x"])
        self._done = False
        self._wall_s = 0.0
        self._outcome: RunOutcome | None = None

    def step(self) -> bool:
        """One tick; False once the run is over (then the recorder is closed and :meth:`summary` is final).

        A fault (a non-finite or impossible state; a user's law that raises or returns anything but one
        finite real acceleration per car, :class:`sandbox.LawFault`) raises :class:`sandbox.SimulationFault`;
        :meth:`finish` and :func:`run_scenario` report it in the outcome instead.
        """
        if self._done:
            return False
        t0 = time.perf_counter()
        going = self._pipeline.tick()
        self._wall_s += time.perf_counter() - t0
        if not going:
            self._close(self._pipeline.outcome("completed", "", self._wall_s))
        return going

    @property
    def pipeline(self) -> Pipeline:
        """The tick itself, for tools that step it in halves (:mod:`sandbox.gym`: ``perceive``, ``propose``,
        ``commit``, ``advance``); :meth:`step` is the whole tick."""
        return self._pipeline

    def end(self, status: str, message: str = "") -> RunOutcome:
        """End the run now with ``status`` (an environment's episode that terminated early): the last state
        recorded, the summary written, the recorder closed, as a fault or an interrupt ends a run."""
        if self._outcome is None:
            self._pipeline.record_last_state()
            self._close(self._pipeline.outcome(status, message, self._wall_s))
        return self._outcome

    def _close(self, outcome: RunOutcome) -> None:
        self._done, self._outcome = True, outcome
        if hasattr(self.recorder, "run_summary"):
            self.recorder.run_summary(outcome.summary())
        self.recorder.close()

    @property
    def state(self) -> RunState:
        """The world now (after the last step's physics), the leader with it, the commands that led here and
        the levels sensed on the last tick."""
        r = self._pipeline
        if self._done or r.sensed is None:  # the last tick only observed (or nothing ran yet): its snapshot
            st, tick = r.state, r.state_tick
        else:
            st, tick = r.world.read(), r.tick_index
        return RunState(tick=tick, t_s=tick * r.dt, ids=r.ids, x_m=st.x, y_m=st.y, vx_mps=st.vx, vy_mps=st.vy,
                        leader_y_m=float(r.leader_y), leader_vy_mps=float(r.v0), ay_mps2=r.ay, ax_mps2=r.ax,
                        levels=r.sensed.levels if r.sensed is not None else None)

    def finish(self) -> RunOutcome:
        """Run to the end (faults and interrupts end it with that status), close the recorder, return the outcome."""
        if self._outcome is None:
            outcome = self._pipeline.tick_to_end()
            outcome.wall_s += self._wall_s
            self._close(outcome)
        return self._outcome

    def summary(self) -> dict:
        """The run summary (as ``laneless run --summary`` writes it): the final one once the run is over,
        else the summary of the run so far."""
        if self._outcome is not None:
            return self._outcome.summary()
        return self._pipeline.outcome("running", "", 0.0).summary()


def run_scenario(scenario: Scenario | str | Path, recorder: Recorder | None = None, *, law_y=None, law_x=None,
                 out: str | Path | None = None, theory: bool = True, max_ticks: int | None = None,
                 trust_code: bool = False) -> RunOutcome:
    """The whole run (``laneless run`` from Python): the :class:`~sandbox.run.records.RunOutcome`;
    ``outcome.summary()`` is the run summary (``trust_code``: as :class:`Run`)."""
    return Run(scenario, recorder, law_y=law_y, law_x=law_x, out=out, theory=theory, max_ticks=max_ticks,
               trust_code=trust_code).finish()
