"""Digests of every shipped scenario's trajectory: sha256 of each tick's (x, y, vx, vy), in tick order.

Run as a script (``python tests/trajectory_digest.py OUT.json``) it writes one
entry per scenario of ``scenarios/`` (sweep files excepted), each run for its
first ``max_ticks`` ticks with the observers of the default ``laneless run``.
``tests/data/trajectories_before_redesign.json`` holds the digests the code
gave before the layer redesign; :mod:`tests.test_determinism` compares with it.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
REFERENCE = Path(__file__).resolve().parent / "data" / "trajectories_before_redesign.json"


def max_ticks_for(name: str) -> int:
    """Short runs that still reach each scenario's first event (t = 100 s at dt = 0.1 s)."""
    return 60 if name.startswith("dense") else 2100


class Hasher:
    """An observer that hashes the state every tick (it changes nothing)."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()
        self.n = 0

    def on_tick(self, view) -> None:
        st = view.state
        self.h.update(np.stack((st.x, st.y, st.vx, st.vy)).tobytes())
        self.n += 1

    def summary(self) -> dict:
        return {}


def digest(path: Path) -> dict:
    from sandbox.io.scenario import load_scenario
    from sandbox.run.assembly import observers_for
    from sandbox.run.records import NullRecorder
    from sandbox.run.tick import simulate

    scn = load_scenario(path)
    max_ticks = max_ticks_for(path.stem)
    h, rec = Hasher(), NullRecorder()
    out = simulate(scn, rec, max_ticks=max_ticks, observers=[h, *observers_for(scn, rec)])
    return {"max_ticks": max_ticks, "ticks": h.n, "status": out.status, "sha256": h.h.hexdigest(),
            "contacts": len(out.contacts)}


def shipped() -> list[Path]:
    return [p for p in sorted(SCENARIOS.glob("*.yaml")) if not p.name.endswith(".sweep.yaml")]


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(json.dumps({p.stem: digest(p) for p in shipped()}, indent=1))
