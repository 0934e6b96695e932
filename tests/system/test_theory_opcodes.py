"""benchmarks/theory_opcodes.py: the count of Python opcodes the theory observers execute is the same from run to
run (what makes it a measure of their glue on a noisy machine), charged to them and not to the guards."""

from __future__ import annotations

from conftest import script_module


def test_the_count_is_the_same_twice_and_only_the_theorys(capsys):
    mod = script_module("benchmarks/theory_opcodes.py", "_theory_opcodes")
    args = ["--cars", "100", "--ticks", "40", "--skip", "10", "--top", "5"]
    outs = []
    for _ in range(2):
        assert mod.main(args) == 0
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1]
    lines = outs[0].splitlines()
    total = int(lines[0].split(": ")[1].split(" Python")[0].replace(",", ""))
    per = {ln.split()[0]: int(ln.split()[1].replace(",", "")) for ln in lines[1:] if ln.startswith("  ") and
           ln.split()[0][0].isupper()}
    assert {"TheoryMonitor", "IdealTwinObserver", "StringStabilityObserver"} <= per.keys()
    assert "ContactGuard" not in per and "NearMissMonitor" not in per
    assert total > 0 and sum(per.values()) in range(total - len(per), total + len(per) + 1)  # (rounded per tick)
    assert "the 5 functions that execute the most:" in outs[0]
