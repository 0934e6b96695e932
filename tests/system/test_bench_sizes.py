"""benchmarks/bench.py's formations for any car count, and benchmarks/theory_overhead.py timing every theory observer.

Both benchmarks serve the others (``first_tick.py``, ``step_in_run.py``, ``heap.py`` build ``bench.py``'s formation),
so a car count that makes no whole formation, or an observer list that grew, broke them all with a bare assertion.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest
from conftest import ROOT, script_module

from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.run.monitor import monitors


@pytest.mark.parametrize("workload", ["switching", "steady"])
@pytest.mark.parametrize("n", [16, 100, 200, 997, 1000, 1200, 10000])
def test_every_car_count_makes_a_whole_formation(n, workload):
    bench = script_module("benchmarks/bench.py", "_bench_sizes")
    scn = parse_scenario(bench.scenario_text(n, 5, 10, workload), f"<bench {n}>")
    per, levels = scn.formation.per_level, scn.formation.levels
    assert per * levels == n
    # the rule's own count where it divides n (the sizes the docs' tables used), else a divisor nearest to it
    want = (40 if n >= 1000 else round(math.sqrt(n))) if workload == "switching" else \
        {16: 4, 100: 10, 1000: 25, 10000: 100}.get(n, round(math.sqrt(n)))
    if n % want == 0:
        assert per == want
    else:
        assert all(abs(d - want) >= abs(per - want) for d in range(1, n + 1) if n % d == 0)


def test_theory_overhead_times_each_observer_the_run_attaches(capsys):
    mod = script_module("benchmarks/theory_overhead.py", "_theory_overhead")
    path = ROOT / "scenarios" / "quick_convoy.yaml"
    assert mod.main([str(path), "--duration", "0.5", "--json"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    scn = load_scenario(path, ["time.duration_s=0.5"])
    assert set(row["us_per_tick"]) == {type(o).__name__ for o in monitors(scn)}
    assert all(us > 0 for us in row["us_per_tick"].values())
    assert row["ticks"] == round(0.5 / scn.time.dt_s) + 1 and row["cars"] == 9


def test_theory_stages_alternates_the_sides_and_takes_each_stages_median(tmp_path):
    mod = script_module("benchmarks/theory_stages.py", "_theory_stages")
    order = []
    # per round (default, no-theory): the act stage's seconds over 10 ticks; the theory monitor on the default side only
    acts = {"default": iter([0.002, 0.004, 0.003]), "no_theory": iter([0.001, 0.003, 0.002])}

    def run(scn, path, theory):
        side = "default" if theory else "no_theory"
        order.append(side)
        stages = {"act": next(acts[side]), "observe/ContactGuard": 0.0005}
        if theory:
            stages["observe/TheoryMonitor"] = 0.001
        return SimpleNamespace(ticks=10, stage_s=stages)

    rows = {k: (d, n) for k, d, n in mod.medians(mod.stage_split(None, 3, tmp_path, run))}
    assert order == ["default", "no_theory", "no_theory", "default", "default", "no_theory"]
    assert rows["act"] == pytest.approx((300.0, 200.0))  # medians of 200, 400, 300 and of 100, 300, 200 us a tick
    assert rows["observe/TheoryMonitor"] == pytest.approx((100.0, 0.0))
    assert rows["observe/ContactGuard"] == pytest.approx((50.0, 50.0))
