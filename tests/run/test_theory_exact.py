"""The theory monitor's reuse of its last stream (issue 26) writes what the general path writes.

While the analysis hands back the very analyses it streamed last (nothing changed: the same frozen
analyses; the equilibrium is not streamed), :meth:`TheoryMonitor._stream` resends the same values and "not stable"
events without rebuilding them, and the failing checks come from the last analyses'. A monitor whose
caches are emptied before every stream takes the general path every time; both monitors see the
same run and every sink call (scalars, events, ghosts) and the summary must be equal, bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import switching_text

from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.run.theory import TheoryMonitor
from sandbox.run.tick import simulate

ROOT = Path(__file__).resolve().parents[2]

SWITCHING = switching_text("switching_stream", duration_s=1.5, road_width_m=84, levels=20, per_level=20)


class _Capture:
    """A sink keeping every call, arrays as (dtype, shape, bytes)."""

    def __init__(self):
        self.calls = []

    @staticmethod
    def _v(x):
        if isinstance(x, np.ndarray):
            return ("array", str(x.dtype), x.shape, np.ascontiguousarray(x).tobytes())
        if isinstance(x, dict):
            return ("dict", tuple((k, repr(v)) for k, v in x.items()))
        return repr(x)

    def scalars(self, tick, t_s, values):
        self.calls.append(("scalars", tick, repr(t_s), self._v(values)))

    def event(self, tick, t_s, text, level="INFO"):
        self.calls.append(("event", tick, repr(t_s), text, level))

    def boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None):
        self.calls.append(("boxes", tick, path, self._v(np.asarray(centers))))

    def ghosts(self, tick, t_s, x_m, y_m, levels=None):
        self.calls.append(("ghosts", tick, None if x_m is None else self._v(np.asarray(x_m)),
                           None if y_m is None else self._v(np.asarray(y_m))))


class _General(TheoryMonitor):
    """The monitor with its stream caches emptied before every stream: the general path each time."""

    def _stream(self, view, pair):
        self._streamed = self._failing_of = None
        super()._stream(view, pair)


class _Counting(TheoryMonitor):
    """The monitor as it is, counting the streams that reuse the last one."""

    reused = 0

    def _stream(self, view, pair):
        last = self._streamed
        self.reused += last is not None and last[0].y is pair.y and last[0].x is pair.x  # (the very analyses)
        super()._stream(view, pair)


def _canon(o):
    if isinstance(o, dict):
        return {str(k): _canon(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_canon(v) for v in o]
    if isinstance(o, np.ndarray):
        return ["array", str(o.dtype), o.tolist()]
    if isinstance(o, float):
        return repr(o)
    return o if isinstance(o, (str, int, bool, type(None))) else repr(o)


@pytest.mark.parametrize("which", ["switching", "multi_level_influence"])
def test_the_reused_stream_writes_what_the_general_path_writes(which):
    if which == "switching":
        scn = parse_scenario(SWITCHING, "<switching_stream>")
    else:  # influence over two levels: the full analysis, a failing check (A5) on every switch
        scn = load_scenario(ROOT / "scenarios" / f"{which}.yaml", ["time.duration_s=20"])
    sinks = (_Capture(), _Capture())
    monitors = (_Counting(scn.laws, scn.time, sinks[0], delays=scn.delays),
                _General(scn.laws, scn.time, sinks[1], delays=scn.delays))
    simulate(scn, observers=list(monitors))
    fast, general = sinks
    assert len(fast.calls) >= 10 and fast.calls == general.calls
    assert json.dumps(_canon(monitors[0].summary())) == json.dumps(_canon(monitors[1].summary()))
    assert monitors[0]._analyses == monitors[1]._analyses >= 5
    if which == "switching":  # the reuse was taken (the same analyses streamed again)
        assert monitors[0].reused >= 5
