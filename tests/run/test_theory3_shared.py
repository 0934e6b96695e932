"""The theory's third pass of shortcuts (issue 26) in the run's observers: what they share gives what each
computed on its own.

:class:`sandbox.run.view_memo.ExternalAny` (one answer a tick to ``view.external.any()`` for the theory monitor,
the string monitor and the ideal twin): the observers built by :func:`sandbox.run.monitor.monitors` share one,
and a run with lane changers (external inputs) writes the very calls and summaries as observers that each ask
the mask themselves.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from sandbox.io.scenario import load_scenario
from sandbox.run.ideal_twin import IdealTwinObserver
from sandbox.run.monitor import monitors
from sandbox.run.string_monitor import StringStabilityObserver
from sandbox.run.theory import TheoryMonitor
from sandbox.run.tick import simulate
from sandbox.run.view_memo import ExternalAny

ROOT = Path(__file__).resolve().parents[2]


class _Capture:
    def __init__(self):
        self.calls = []

    @staticmethod
    def _v(x):
        if x is None:
            return None
        a = np.asarray(x)
        return (str(a.dtype), a.shape, np.ascontiguousarray(a).tobytes())

    def scalars(self, tick, t_s, values):
        self.calls.append(("scalars", tick, repr(t_s), tuple((k, float(v).hex()) for k, v in values.items())))

    def event(self, tick, t_s, text, level="INFO"):
        self.calls.append(("event", tick, repr(t_s), text, level))

    def boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None):
        self.calls.append(("boxes", tick, path, self._v(centers), self._v(half_sizes)))

    def ghosts(self, tick, t_s, x_m, y_m, levels=None):
        self.calls.append(("ghosts", tick, self._v(x_m), self._v(y_m), self._v(levels)))


class _Asking(ExternalAny):
    """An answer of its own for every question (no sharing)."""

    def __call__(self, view) -> bool:
        return bool(view.external.any())


def test_the_shared_external_answer_is_asked_once_a_tick_and_follows_the_mask():
    memo, mask = ExternalAny(), np.zeros(4, dtype=bool)
    view = SimpleNamespace(tick=0, external=mask)
    assert memo(view) is False
    mask[2] = True  # (the same tick again: the answer it gave; no observer writes the mask)
    assert memo(view) is False
    assert memo(SimpleNamespace(tick=1, external=mask)) is True  # a new tick: asked again
    assert memo(SimpleNamespace(tick=1, external=np.zeros(4, dtype=bool))) is False  # another mask: asked again
    obs = monitors(load_scenario(ROOT / "scenarios" / "paper_lane_change.yaml"))
    shared = {id(o._external_any) for o in obs if isinstance(o, (TheoryMonitor, StringStabilityObserver,
                                                                 IdealTwinObserver))}
    assert len(shared) == 1


def test_a_lane_change_run_writes_with_the_shared_answer_what_it_writes_without():
    scn = load_scenario(ROOT / "scenarios" / "paper_lane_change.yaml", ["time.duration_s=500"])
    out = []
    for memo in (ExternalAny(), None):
        sink = _Capture()
        kw = [dict(external_any=memo if memo is not None else _Asking()) for _ in range(3)]
        obs = [TheoryMonitor(scn.laws, scn.time, sink, delays=scn.delays, **kw[0]),
               StringStabilityObserver(scn.laws, scn.time, sink, delays=scn.delays, **kw[1]),
               IdealTwinObserver(scn.laws, scn.time, scn.car, sink, delays=scn.delays, **kw[2])]
        lane = SimpleNamespace(ticks=0, summary=dict)
        lane.on_tick = lambda v, lane=lane: setattr(lane, "ticks", lane.ticks + bool(v.external.any()))
        simulate(scn, observers=[*obs, lane])
        assert lane.ticks > 100  # (the lane changer is an external input on these ticks)
        out.append((sink.calls, json.dumps([o.summary() for o in obs], sort_keys=True, default=repr)))
    assert out[0] == out[1] and len(out[0][0]) > 100
    assert any(c[0] == "boxes" for c in out[0][0])
