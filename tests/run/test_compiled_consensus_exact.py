"""The decide stage's shortcut for the built-in consensus laws (:func:`sandbox.run.law_call.compiled_consensus`) gives
the general path's very commands.

With the compiled kernel built, the pipeline's ``propose`` takes both consensus commands from the kernel without
building the laws' LawInputs or checking the commands; the general path (LawInputs, ``call_law``, the laws' own
kernel call or their numpy code) is the reference. Each run here is made three ways, bit for bit the same: the
shortcut, the general path, and the numpy code alone (the kernels off); a scenario with sensor noise and dropouts
(the measured graphs and C) and one whose events change a car's spacing and formation vector. Where the kernel
declines, the shortcut gives None.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sandbox.run.tick as tick
from sandbox.io.scenario import load_scenario
from sandbox.model import kernels
from sandbox.model.graphs import Graph
from sandbox.model.law_registry import BUILTIN
from sandbox.run.guards import ContactGuard
from sandbox.run.law_call import compiled_consensus
from sandbox.run.laws import ResolvedLaw
from sandbox.run.records import NullRecorder

ROOT = Path(__file__).resolve().parents[2]
needs_kernels = pytest.mark.skipif(kernels.consensus_law is None, reason="sandbox.model._kernels is not built here")


class _Trajectory(NullRecorder):
    def __init__(self):
        self.rows = []

    def frame(self, f):
        st = f.state
        self.rows.append((f.tick, np.stack((st.x, st.y, st.vx, st.vy)).tobytes()))


def _run(monkeypatch, name: str, overrides: list[str], mode: str):
    taken = []

    def counted(*args):
        out = compiled_consensus(*args)
        taken.append(out is not None)
        return out

    with monkeypatch.context() as m:
        m.setattr(tick, "compiled_consensus", counted if mode == "shortcut" else lambda *args: None)
        if mode == "numpy":
            m.setattr(kernels, "consensus_law", None)
        scn = load_scenario(ROOT / "scenarios" / name, overrides)
        rec = _Trajectory()
        out = tick.simulate(scn, rec, observers=[ContactGuard.for_scenario(scn)])
    return rec.rows, out.contacts, taken


@needs_kernels
@pytest.mark.parametrize("name, overrides", [
    ("noisy_sensing.yaml", ["time.duration_s=6", "time.record_every=1"]),
    ("rogue_driver.yaml", ["time.duration_s=130", "time.record_every=5"]),
])
def test_the_shortcut_gives_the_general_paths_commands(monkeypatch, name, overrides):
    fast, contacts, taken = _run(monkeypatch, name, overrides, "shortcut")
    assert len(taken) > 50 and all(taken)  # (the shortcut ran every tick)
    for mode in ("general", "numpy"):
        rows, other, _ = _run(monkeypatch, name, overrides, mode)
        assert len(rows) == len(fast) > 20 and contacts == other
        for (ta, a), (tb, b) in zip(fast, rows):
            assert ta == tb and a == b, f"{mode}: diverged at tick {ta}"


@needs_kernels
def test_the_shortcut_declines_what_it_cannot_give():
    rng = np.random.default_rng(3)
    n, size = 30, 91
    src, tgt = rng.integers(0, size, 120), rng.integers(0, n, 120)
    g = Graph(src, tgt, rng.uniform(0.1, 1.0, 120))
    nodes = tuple(rng.normal(0.0, 5.0, size) for _ in range(4))
    law_y = ResolvedLaw("consensus", BUILTIN["consensus"]["y"], {"k": 0.4, "b": 1.2})
    law_x = ResolvedLaw("consensus", BUILTIN["consensus"]["x"], {"k": 0.4, "b": 1.2})
    args = (g, g, np.ones(n), nodes, np.full(n, 8.0), np.full(n, 4.0), n)
    ay, ax = compiled_consensus(law_y, law_x, *args)
    assert ay.shape == ax.shape == (n,) and np.isfinite(ay).all() and np.isfinite(ax).all()
    idm = ResolvedLaw("idm", BUILTIN["idm"]["y"], {"k": 0.4, "b": 1.2})
    assert compiled_consensus(idm, law_x, *args) is None
    assert compiled_consensus(law_y, law_y, *args) is None  # (the Y law on the X axis: not the built-in pair)
    spoiled = tuple(a.copy() for a in nodes)
    spoiled[2][int(src[0])] = np.nan  # (a source's lateral speed: the X law declines, the Y law ran)
    assert compiled_consensus(law_y, law_x, g, g, np.ones(n), spoiled, np.full(n, 8.0), np.full(n, 4.0), n) is None
