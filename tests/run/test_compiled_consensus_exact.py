"""The decide stage's shortcut for the built-in laws (:func:`sandbox.run.law_call.compiled_commands`) gives the general
path's very commands.

With the compiled kernels built, the pipeline's ``propose`` takes each built-in law's command (consensus on either
axis, IDM on Y) from its kernel without building the laws' LawInputs or checking the commands; the general path
(LawInputs, ``call_law``, the laws' own kernel call or their numpy code) is the reference. Each run here is made three
ways, bit for bit the same: the shortcut, the general path, and the numpy code alone (the kernels off); a scenario
with sensor noise and dropouts (the measured graphs and C), one whose events change a car's spacing and formation
vector, and IDM on Y beside consensus on X (the Sugiyama ring; the quick convoy and the mixed traffic's vehicle
classes with ``laws.y.model=idm``). Where a kernel declines, the shortcut gives None for that axis.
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
from sandbox.run.law_call import compiled_commands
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
        out = compiled_commands(*args)
        taken.append(out[0] is not None and out[1] is not None)
        return out

    with monkeypatch.context() as m:
        m.setattr(tick, "compiled_commands", counted if mode == "shortcut" else lambda *args: (None, None))
        if mode == "numpy":
            m.setattr(kernels, "consensus_law", None)
            m.setattr(kernels, "idm_law", None)
        scn = load_scenario(ROOT / "scenarios" / name, overrides)
        rec = _Trajectory()
        out = tick.simulate(scn, rec, observers=[ContactGuard.for_scenario(scn)])
    return rec.rows, out.contacts, taken


@needs_kernels
@pytest.mark.parametrize("name, overrides", [
    ("noisy_sensing.yaml", ["time.duration_s=6", "time.record_every=1"]),
    ("rogue_driver.yaml", ["time.duration_s=130", "time.record_every=5"]),
    ("sugiyama_ring.yaml", ["time.duration_s=40", "time.record_every=5"]),
    ("quick_convoy.yaml", ["laws.y.model=idm", "time.duration_s=30", "time.record_every=2"]),
    ("mixed_traffic.yaml", ["laws.y.model=idm", "time.duration_s=40", "time.record_every=2"]),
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
    cars = (nodes[1][:n].copy(), nodes[3][:n].copy())
    law_y = ResolvedLaw("consensus", BUILTIN["consensus"]["y"], {"k": 0.4, "b": 1.2})
    law_x = ResolvedLaw("consensus", BUILTIN["consensus"]["x"], {"k": 0.4, "b": 1.2})
    idm = ResolvedLaw("idm", BUILTIN["idm"]["y"], {"v0": 15.0})

    def shortcut(ly, lx, node_values=nodes, lengths=None):
        return compiled_commands(ly, lx, g, g, np.ones(n), node_values, cars, np.full(n, 8.0), np.full(n, 4.0), n,
                                 4.5, lengths)

    for ly in (law_y, idm):
        ay, ax = shortcut(ly, law_x)
        assert ay.shape == ax.shape == (n,) and np.isfinite(ay).all() and np.isfinite(ax).all()
    ay, ax = shortcut(law_y, law_y)  # (the Y law on the X axis: no kernel stands for it there)
    assert ay is not None and ax is None
    ay, ax = shortcut(law_x, law_x)  # (the X law on the Y axis)
    assert ay is None and ax is not None
    spoiled = tuple(a.copy() for a in nodes)
    spoiled[2][int(src[0])] = np.nan  # (a source's lateral speed: the X law declines, the Y law ran)
    ay, ax = shortcut(law_y, law_x, spoiled)
    assert ay is not None and ax is None
    classes = rng.choice([2.0, 4.5, 12.0], n)  # (vehicle classes: each body its own length)
    assert not np.array_equal(shortcut(idm, law_x, lengths=classes)[0], shortcut(idm, law_x)[0])
    assert shortcut(idm, law_x, lengths=classes[:-1])[0] is None
    cars[1][0] = np.nan  # (a car's speed: its command is NaN, with a node ahead or without)
    assert shortcut(idm, law_x)[0] is None
