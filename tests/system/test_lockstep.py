"""benchmarks/lockstep.py: four runs ticked in turn, a chunk at a time, the order rotated every cycle; the figures are
each run's whole time a tick and the median of the cycles' own ratios (stand-in runs on a stand-in clock, so the
figures are known); and a real round ticks every run to its end, the default run's trajectory the very one it has
when run alone."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import script_module


def _module():
    return script_module("benchmarks/lockstep.py", "_lockstep")


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class _Stand:
    """A run of ``ticks`` ticks whose each tick takes ``costs[cycle]`` seconds of the stand-in clock."""

    def __init__(self, name, ticks, costs, clock, order):
        self.name, self.left, self.costs, self.clock, self.order = name, ticks, costs, clock, order
        self.cycle = 0
        self.done = ticks <= 0

    def run(self, k):
        self.order.append(self.name)
        k = min(k, self.left)
        self.clock.now += k * self.costs[self.cycle]
        self.cycle += 1
        self.left -= k
        self.done = self.left <= 0


def test_the_runs_take_turns_rotated_and_the_figures_are_the_totals_and_the_cycles_medians(monkeypatch):
    ls = _module()
    clock, order = _Clock(), []
    # 6 ticks in chunks of 2: three cycles; "b" has 4 ticks (done after two cycles). In cycle 2 the host is 5x slower
    # for everyone: the totals' ratio a/b mixes that cycle in, the cycles' own ratios do not see it.
    runs = {"a": _Stand("a", 6, [2.0, 10.0, 2.0], clock, order), "b": _Stand("b", 4, [1.0, 5.0], clock, order),
            "c": _Stand("c", 6, [1.0, 1.0, 1.0], clock, order)}
    chunks = ls.lockstep(runs, 2, clock=clock)
    assert order == ["a", "b", "c", "b", "c", "a", "c", "a"]  # (cycle 3: b is done, skipped)
    assert chunks == {"a": [4.0, 20.0, 4.0], "b": [2.0, 10.0, None], "c": [2.0, 2.0, 2.0]}
    monkeypatch.setattr(ls, "RATIOS", {"theory": ("a", "b"), "default_bare": ("a", "c")})
    f = ls.figures(chunks, 4)
    assert f["ms_per_tick"] == pytest.approx({"a": 7000.0, "b": 3000.0, "c": 1500.0})
    assert f["theory"] == pytest.approx(28.0 / 12.0)  # the totals (b's 4 ticks over a's 6: per the given ticks)
    assert f["cycles"]["theory"] == pytest.approx(2.0)  # 4/2, 20/10; cycle 3 has no b
    assert f["cycles"]["default_bare"] == pytest.approx(2.0)  # 2, 10, 2: the slow cycle is not the median


def test_the_summary_counts_the_rounds_over_each_target():
    ls = _module()

    def rnd(theory, default_bare, world_bare):
        ms = dict.fromkeys(ls.RUNS, 1.0)
        return {"ms_per_tick": ms, "theory": theory, "default_bare": default_bare, "no_theory_bare": 1.0,
                "world_bare": world_bare, "cycles": {"theory": theory, "default_bare": default_bare,
                                                      "no_theory_bare": 1.0, "world_bare": world_bare}}

    rounds = [rnd(1.25, 4.0, 1.1), rnd(1.35, 6.0, 1.2), rnd(1.31, 4.5, 1.4)]
    s = ls.summary(rounds, 10000)
    assert s["theory"] == pytest.approx(1.31) and s["default_bare"] == pytest.approx(4.5)
    assert s["rounds_over"] == {"theory": 2, "default_bare": 1, "world_bare": 1}
    assert ls.summary(rounds, 1000)["rounds_over"]["default_bare"] == 0  # (10 at 1,000 cars)
    assert "default_bare" not in ls.summary(rounds, 500)["rounds_over"]  # (no target at other sizes)


def test_a_real_round_ticks_every_run_to_its_end_and_the_default_run_is_the_run_alone(tmp_path):
    ls = _module()
    from sandbox.run.assembly import observers_for, recorder_for
    from sandbox.run.tick import simulate

    ticks = 12
    scn = ls.parse_scenario(ls.bench.scenario_text(16, ticks, 5, "switching"), "<lockstep test>")
    runs = {"default": ls.PipelineRun(scn, tmp_path / "d.rrd", theory=True),
            "no_theory": ls.PipelineRun(scn, tmp_path / "n.rrd", theory=False),
            "world": ls.WorldRun(scn, ticks), "bare": ls.BareRun(scn, ticks)}
    try:
        chunks = ls.lockstep(runs, 5)
    finally:
        for r in runs.values():
            r.close()
    assert runs["default"].pipeline.tick_index == runs["no_theory"].pipeline.tick_index == ticks
    assert runs["world"].left == runs["bare"].left == 0
    assert len(chunks["default"]) == 3 and chunks["world"][2] is not None  # 13 calls (the last perceives only); 12
    assert all(t > 0 for t in chunks["bare"])
    rec = recorder_for(scn, tmp_path / "alone.rrd", recording_id="alone", command=["test"])
    try:
        alone = simulate(scn, rec, observers=observers_for(scn, rec, theory=True))
    finally:
        rec.close()
    st = runs["default"].pipeline.state
    for field in ("x", "y", "vx", "vy"):
        assert np.array_equal(getattr(st, field), getattr(alone.state, field)), field
    assert (tmp_path / "d.rrd").stat().st_size > 0 and (tmp_path / "n.rrd").stat().st_size > 0
