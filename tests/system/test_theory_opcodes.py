"""benchmarks/theory_opcodes.py: the count of Python opcodes the theory observers execute is the same from one
process to the next, whatever the hash seed (what makes it a measure of their glue on a noisy machine), and it is
charged to them, not to the guards."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: A hang guard (never a deadline): the run takes a few seconds.
HANG_GUARD_S = 300


def _count(hash_seed: str) -> str:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "theory_opcodes.py"), "--cars", "100", "--ticks",
                          "40", "--skip", "10", "--top", "5"], capture_output=True, text=True, env=env,
                         timeout=HANG_GUARD_S, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_the_count_is_the_same_in_two_processes_and_only_the_theorys():
    a, b = _count("1"), _count("2")
    assert a == b
    lines = a.splitlines()
    total = int(lines[0].split(": ")[1].split(" Python")[0].replace(",", ""))
    per = {ln.split()[0]: int(ln.split()[1].replace(",", "")) for ln in lines[1:] if ln.startswith("  ") and
           ln.split()[0][0].isupper()}
    assert {"TheoryMonitor", "IdealTwinObserver", "StringStabilityObserver"} <= per.keys()
    assert "ContactGuard" not in per and "NearMissMonitor" not in per
    assert total > 0 and abs(sum(per.values()) - total) <= len(per)  # (each rounded to a whole opcode a tick)
    assert "the 5 functions that execute the most:" in a
