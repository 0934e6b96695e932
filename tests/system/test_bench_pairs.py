"""benchmarks/bench.py --repeat: the default run and --no-theory swap places every other round, and the paired
figures are the median of each round's own ratios (stand-in runs whose times are given, so the figures are known)."""

from __future__ import annotations

from types import SimpleNamespace

from conftest import script_module


def test_the_rounds_alternate_and_the_paired_ratios_are_the_median_of_each_rounds_own(tmp_path, monkeypatch):
    bench = script_module("benchmarks/bench.py", "_bench_pairs")
    # per round: (default ms, --no-theory ms, bare ms) a tick; the host "drifts": round 2 is twice as slow
    rounds = [(1.2, 1.0, 0.1), (2.6, 2.0, 0.2), (1.3, 1.0, 0.1)]
    order, calls = [], {"default": 0, "no_theory": 0, "bare": 0}
    ticks = 10

    def run(scn, path, theory, near_misses=True):
        path.write_bytes(b"rrd")
        graph = SimpleNamespace(n_edges=1)
        if path.name == "warm-up.rrd":
            ms = 5.0
        else:
            side = "default" if theory else "no_theory"
            order.append(side)
            ms = rounds[calls[side]][0 if theory else 1]
            calls[side] += 1
        return SimpleNamespace(wall_s=ms * ticks / 1000.0, ticks=ticks, stage_s={}, switches={}, extras={},
                               y_graph=graph, x_graph=graph, collisions={})

    def bare(scn, n_ticks):
        ms = rounds[calls["bare"]][2]
        calls["bare"] += 1
        return ms * n_ticks / 1000.0

    monkeypatch.setattr(bench, "_run", run)
    monkeypatch.setattr(bench, "bare_step", bare)
    monkeypatch.setattr(bench, "floor", lambda scn, n_ticks: 0.05 * n_ticks / 1000.0)
    row = bench.bench(16, ticks, 10, tmp_path, "steady", repeat=3)
    assert order == ["default", "no_theory", "no_theory", "default", "default", "no_theory"]
    # the ratios of the medians mix the rounds (1.3 / 1.0); each round's own ratios are 1.2, 1.3, 1.3
    assert abs(row["ratio_to_no_theory"] - 1.3) < 1e-9
    assert abs(row["ratio_to_no_theory_paired"] - 1.3) < 1e-9
    rounds[1] = (2.2, 2.0, 0.2)  # round 2's ratio 1.1: the median of 1.2, 1.1, 1.3 is 1.2, the medians' ratio 1.3
    order.clear()
    calls.update(default=0, no_theory=0, bare=0)
    row = bench.bench(16, ticks, 10, tmp_path, "steady", repeat=3)
    assert abs(row["ratio_to_no_theory"] - 1.3) < 1e-9
    assert abs(row["ratio_to_no_theory_paired"] - 1.2) < 1e-9
    assert abs(row["ratio_to_bare_paired"] - 12.0) < 1e-9  # 1.2 / 0.1, 2.2 / 0.2 = 11, 1.3 / 0.1 = 13
