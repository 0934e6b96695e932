"""`laneless check` and the `expect:` key: the detector itself.

Every file in scenarios/ is checked with ``--quick`` by tests/system/test_shipped_scenarios.py;
the full-length expectations are run by hand (`laneless check scenarios/*.yaml`) since paper_steady
alone takes ~15 s.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sandbox.cli import main
from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.run.expect import describe, evaluate, measure
from sandbox.spec.scenario import Bound, ExpectSpec, ScenarioError

ROOT = Path(__file__).resolve().parents[2]
COLLIDE = ROOT / "scenarios" / "must_collide_ignores_law.yaml"


def test_must_collide_scenario_counts_its_contacts(capsys):
    assert main(["check", str(COLLIDE)]) == 0
    out = capsys.readouterr().out
    lines = [" ".join(o.split()) for o in out.splitlines()]
    assert "ok collisions.car_car == 1 measured 1" in lines
    assert "ok collisions.car_wall == 1 measured 1" in lines


@pytest.mark.parametrize("override, line", [
    ("expect.collisions.car_car=0", "FAIL collisions.car_car == 0       measured 1"),
    ("expect.collisions.car_wall=2", "FAIL collisions.car_wall == 2      measured 1"),
    ("expect.max_penetration_m=0.01", "FAIL max_penetration_m <= 0.01     measured 0.1"),
    ("expect.min_gap_m=0", "FAIL min_gap_m >= 0                 measured -0.1"),
    ("expect.status=fault", "FAIL status == fault measured completed"),
])
def test_changed_expectation_fails_with_the_measured_value(override, line, capsys):
    rc = main(["check", str(COLLIDE), "--set", override])
    out = capsys.readouterr().out
    assert rc == 1
    assert " ".join(line.split()) in [" ".join(o.split()) for o in out.splitlines()], out
    assert "checked 1 scenario(s): 0 passed, 1 failed, 0 bad input" in out


def test_bad_input_exits_2_and_still_checks_the_others(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(COLLIDE.read_text().replace("cars_off_road: 0", "cars_off_road: -1"))
    rc = main(["check", str(bad), str(COLLIDE)])
    cap = capsys.readouterr()
    assert rc == 2
    assert f"{bad}: BAD INPUT" in cap.out
    assert "expect.cars_off_road: must be a whole number >= 0 or a mapping with min and/or max (got -1)" in cap.err
    assert "checked 2 scenario(s): 1 passed, 0 failed, 1 bad input" in cap.out


def test_missing_file_is_bad_input(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nope.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err


BASE = COLLIDE.read_text().split("expect:")[0]


@pytest.mark.parametrize("expect, problem", [
    ("{collisions: {min: 3, max: 1}}", "expect.collisions.min: must be <= expect.collisions.max=1 (got 3)"),
    ("{collisions: {bus: 1}}", "expect.collisions.bus: unknown contact kind"),
    ("{collisions: 1.5}", "expect.collisions: must be a whole number >= 0"),
    ("{collisions: true}", "expect.collisions: must be a whole number >= 0"),
    ("{min_gap_m: .inf}", "expect.min_gap_m: must be finite (got inf)"),
    ("{max_penetration_m: -1}", "expect.max_penetration_m: must be >= 0 (got -1)"),
    ("{status: crashed}", "expect.status: must be one of completed, fault (got 'crashed')"),
    ("{quick: {collisions: 0}}", "expect.quick.duration_s: missing (required)"),
    ("{quick: {duration_s: 0}}", "expect.quick.duration_s: must be > 0 (got 0)"),
    ("{quick: {duration_s: 1, quick: {}}}", "expect.quick.quick: unknown key"),
    ("{min_gap: 1}", "expect.min_gap: unknown key (allowed: status, collisions, cars_off_road, cars_without_head, min_gap_m,"),
    ("[1, 2]", "expect: must be a mapping of expectations (got [1, 2])"),
])
def test_expect_key_is_strict(expect, problem):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(BASE + f"expect: {expect}\n", "x.yaml")
    assert any(problem in p for p in err.value.problems), err.value.problems
    assert all(p.startswith("x.yaml:") for p in err.value.problems)


def test_expect_parses_to_bounds():
    scn = parse_scenario(BASE + "expect: {collisions: {car_car: {min: 1}}, cars_off_road: {max: 2}, "
                         "min_gap_m: -0.5, max_lateral_error_m: 0.1, quick: {duration_s: 10, collisions: 0}}\n")
    e = scn.expect
    assert e.status == "completed"
    assert e.bounds == (Bound(key="collisions.car_car", lo=1, hi=None, integer=True),
                        Bound(key="cars_off_road", lo=None, hi=2, integer=True),
                        Bound(key="min_gap_m", lo=-0.5, hi=None), Bound(key="max_lateral_error_m", lo=None, hi=0.1))
    assert [describe(b) for b in e.bounds] == ["collisions.car_car >= 1", "cars_off_road <= 2",
                                               "min_gap_m >= -0.5", "max_lateral_error_m <= 0.1"]
    assert e.quick == ExpectSpec(status="completed", bounds=(Bound(key="collisions.total", lo=0, hi=0, integer=True),),
                                duration_s=10.0)
    assert load_scenario(ROOT / "scenarios" / "paper_steady.yaml").expect.quick.duration_s == 300


def test_evaluate_reads_the_summary():
    summary = {"status": "completed", "message": "", "theory": {"max_lateral_error_m": 0.2},
               "contacts": {"begun": {"car_car": 2, "total": 2}, "cars_off_road": [5], "min_gap_m": 0.3}}
    spec = ExpectSpec(status="completed", bounds=(
        Bound(key="collisions.total", lo=2, hi=2, integer=True), Bound(key="cars_off_road", lo=0, hi=0, integer=True),
        Bound(key="min_gap_m", lo=0.5, hi=None), Bound(key="max_lateral_error_m", lo=None, hi=0.25),
        Bound(key="max_impulse_Ns", lo=None, hi=10.0)))
    res = evaluate(spec, summary)
    assert [(r.key, r.measured, r.passed) for r in res] == [
        ("status", "completed", True), ("collisions.total", 2, True), ("cars_off_road", 1, False),
        ("min_gap_m", 0.3, False), ("max_lateral_error_m", 0.2, True), ("max_impulse_Ns", "not measured", False)]
    assert measure("collisions.car_wall", {"collisions": {"car_car": 1, "car_wall": 3}}) == 3


def test_string_gain_and_noise_spread_errors_are_relative_to_the_predictions():
    summary = {"status": "completed",
               "string_stability": {"predicted": {"peak_gain_per_level": {"continuous": 1.05, "sampled": 1.06}},
                                    "measured": {"geometric_mean_ratio": 1.0494}},
               "noise": {"axes": {"y": {"measured_std_m": 0.09, "predicted_std_m": 0.1},
                                  "x": {"measured_std_m": 0.22, "predicted_std_m": 0.2}}}}
    assert measure("string_gain_error", summary) == pytest.approx(abs(1.0494 / 1.06 - 1))
    assert measure("noise_spread_error", summary) == pytest.approx(0.1)  # the worse axis: x, 10 % over
    spec = ExpectSpec(status="completed", bounds=(Bound(key="string_gain_error", lo=None, hi=0.005),
                                                  Bound(key="noise_spread_error", lo=None, hi=0.15)))
    assert [(r.key, r.passed) for r in evaluate(spec, summary)][1:] == [("string_gain_error", False),
                                                                      ("noise_spread_error", True)]
    # a run without the sections (no noise, one level) has nothing to measure: the check fails, saying so
    res = evaluate(spec, {"status": "completed", "noise": {"samples": 0, "axes": {"y": {"measured_std_m": None}}}})
    assert [(r.measured, r.passed) for r in res][1:] == [("not measured", False), ("not measured", False)]


def test_cyclic_graph_divergence_is_seen_through_its_contacts(capsys):
    """The explicit X graph that breaks the Ren-Atkins bound must collide: zero contacts fails."""
    path = ROOT / "scenarios" / "cyclic_lateral_graph.yaml"
    if not path.exists():
        pytest.skip("cyclic_lateral_graph.yaml not shipped")
    rc = main(["check", "--quick", str(path), "--set", "expect.quick.collisions=0"])
    out = capsys.readouterr().out
    assert rc == 1
    assert "FAIL collisions.total == 0 measured 7" in [" ".join(o.split()) for o in out.splitlines()], out


def test_a_crashing_run_is_a_failed_check_and_the_others_still_run(monkeypatch, capsys):
    import sandbox.run.tick as sim

    real = sim.simulate
    calls = {"n": 0}

    def flaky(scn, *a, **k):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("boom")
        return real(scn, *a, **k)

    monkeypatch.setattr(sim, "simulate", flaky)
    rc = main(["check", str(COLLIDE), str(COLLIDE)])
    cap = capsys.readouterr()
    assert rc == 1
    assert f"{COLLIDE} (must_collide_ignores_law): CRASH: RuntimeError: boom" in cap.out
    assert "checked 2 scenario(s): 1 passed, 1 failed, 0 bad input" in cap.out
    assert "Traceback" in cap.err
