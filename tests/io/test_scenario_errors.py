"""Bad scenarios give one exact message per problem (file:line: key.path: what (got value)),
and the CLI exits 2 with those lines on stderr and no traceback."""

from __future__ import annotations

import textwrap

import pytest
from conftest import run_cli, scenario_problems

from sandbox.io.scenario import load_scenario, parse_scenario
from sandbox.spec.scenario import ScenarioError

BASE = textwrap.dedent("""\
    name: tiny
    seed: 1
    time: {dt_s: 0.1, duration_s: 10}
    road: {width_m: 20}
    laws:
      W: 1.0
      y: {b: 0.4, k: 0.001, g_m: 50}
      x: {b: 0.4, k: 0.001, g_m: 5}
    formation: {levels: 2, per_level: 2}
    """)

CARS = textwrap.dedent("""\
    name: tiny_cars
    time: {dt_s: 0.1, duration_s: 10}
    road: {width_m: 20}
    laws:
      y: {b: 0.4, k: 0.001, g_m: 50}
      x: {b: 0.4, k: 0.001, g_m: 5}
    cars:
      - {id: 1, x_m: 5, y_m: 0}
      - {id: 2, x_m: 15, y_m: 0}
    """)


def problems(text: str, overrides=(), where="bad.yaml") -> list[str]:
    return scenario_problems(text, overrides, where)


def test_the_bases_are_valid():
    scn = parse_scenario(BASE, "bad.yaml")
    assert scn.laws.y.k == 0.001 and scn.formation.levels == 2
    assert len(parse_scenario(CARS, "bad.yaml").cars) == 2


def test_bad_value_names_file_line_key_and_value():
    text = BASE.replace("y: {b: 0.4, k: 0.001, g_m: 50}", "y: {b: 0.4, k: -1, g_m: 50}")
    assert problems(text) == ["bad.yaml:7: laws.y.k: must be > 0 (got -1)"]


def test_every_problem_is_reported_once():
    text = BASE.replace("k: 0.001, g_m: 50", "k: -1, g_m: 50").replace("width_m: 20", "width_m: -3")
    assert problems(text) == [
        "bad.yaml:4: road.width_m: must be > 0 (got -3)",
        "bad.yaml:7: laws.y.k: must be > 0 (got -1)",
    ]


def test_duplicate_keys():
    assert problems(BASE + "seed: 2\n") == ["bad.yaml:10: seed: duplicate key (first given on line 2)"]
    nested = BASE.replace("road: {width_m: 20}", "road: {width_m: 20, width_m: 30}")
    assert problems(nested) == ["bad.yaml:4: road.width_m: duplicate key (first given on line 4)"]


def test_unknown_keys():
    out = problems(BASE.replace("road: {width_m: 20}", "road: {width_m: 20, lanes: 3}"))
    assert out == ["bad.yaml:4: road.lanes: unknown key (allowed: width_m, length_m, shape, boundary, left, right, ramps)"]
    out = problems(BASE.replace("y: {b: 0.4, k: 0.001, g_m: 50}", "y: {b: 0.4, k: 0.001, g: 50}"))
    assert len(out) == 2 and out[0].startswith("bad.yaml:7: laws.y.g: unknown key (allowed: b, k, g_m")
    assert out[1] == "bad.yaml:7: laws.y.g_m: missing (required)"
    top = problems(BASE + "colour: red\n")
    assert len(top) == 1 and top[0].startswith("bad.yaml:10: colour: unknown key (allowed: name, description, seed,")


def test_yaml_1_1_traps():
    # 1e3 is a float (YAML 1.1 would read the string '1e3').
    scn = parse_scenario(BASE.replace("duration_s: 10", "duration_s: 1e3"), "bad.yaml")
    assert scn.time.duration_s == 1000.0 and isinstance(scn.time.duration_s, float)
    # 'no' is a string (YAML 1.1 would read False): an error for a number field.
    assert problems(BASE.replace("duration_s: 10", "duration_s: no")) == [
        "bad.yaml:3: time.duration_s: must be a number (got 'no')"]
    # 'yes' for a number, and a real boolean for a number: both refused.
    assert problems(BASE.replace("W: 1.0", "W: true")) == ["bad.yaml:6: laws.W: must be a number (got True)"]
    # 'no' stays a string where a string is expected.
    assert parse_scenario(BASE.replace("name: tiny", "name: 'no'"), "bad.yaml").name == "no"
    assert parse_scenario(BASE.replace("name: tiny", "name: no"), "bad.yaml").name == "no"


def test_missing_required_keys():
    assert problems(BASE.replace("road: {width_m: 20}\n", "")) == ["bad.yaml: road: missing (required)"]
    assert problems(BASE.replace("road: {width_m: 20}", "road: {boundary: left}")) == [
        "bad.yaml:4: road.width_m: missing (required)"]
    assert problems(BASE.replace("y: {b: 0.4, k: 0.001, g_m: 50}", "y: {b: 0.4, g_m: 50}")) == [
        "bad.yaml:7: laws.y.k: missing (required)"]


def test_set_overrides_are_validated_and_named():
    assert problems(BASE, ["laws.y.b=-1"]) == ["--set laws.y.b=-1: laws.y.b: must be > 0 (got -1)"]
    assert problems(BASE, ["laws.y.b=no"]) == ["--set laws.y.b=no: laws.y.b: must be a number (got 'no')"]
    (bb,) = problems(BASE, ["laws.y.bb=1"])
    assert bb.startswith("--set laws.y.bb=1: laws.y.bb: unknown key (allowed: b, k, g_m") and bb.endswith(
        "; did you mean b?")
    assert problems(BASE, ["laws.y.b"]) == ["--set laws.y.b: expected KEY=VALUE (for example laws.y.b=0.8)"]
    scn = parse_scenario(BASE, "bad.yaml", ["laws.y.b=0.8", "time.duration_s=2e1"])
    assert scn.laws.y.b == 0.8 and scn.time.duration_s == 20.0
    assert dict(scn.overrides) == {"laws.y.b": "0.8", "time.duration_s": "2e1"}


def test_off_road_and_overlapping_cars():
    text = CARS.replace("{id: 2, x_m: 15, y_m: 0}", "{id: 2, x_m: 25, y_m: 0}\n  - {id: 3, x_m: 5.5, y_m: 2}")
    assert problems(text) == [
        "bad.yaml:9: cars[1].x_m: car 2 is off the road: must be in [0.9, 19.1] (got 25)",
        "bad.yaml:10: cars[2]: car 3 overlaps car 1 at the start",
    ]


def test_formation_off_the_road():
    text = BASE.replace("formation: {levels: 2, per_level: 2}", "formation: {levels: 2, per_level: 2, jitter_m: 1e1}")
    assert problems(text) == [
        "bad.yaml:9: formation.x_f: level 1 puts cars at x = 5..10 m (±10 jitter), off a road of width 20 m"]


def test_not_yaml_and_empty_and_missing_file(tmp_path):
    assert problems("name: [1\n") == ["bad.yaml:2: not valid YAML: did not find expected ',' or ']'"]
    assert problems("") == ["bad.yaml: the file is empty (expected a mapping of scenario keys)"]
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ScenarioError) as exc:
        load_scenario(missing)
    assert exc.value.problems == [f"{missing}: no such file"]


# ---------------------------------------------------------------- through the CLI


def _cli_bad(tmp_path, text, *extra):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    proc = run_cli("run", str(path), "--out", str(tmp_path / "x.rrd"), "--summary", str(tmp_path / "x.json"), *extra)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    assert not (tmp_path / "x.rrd").exists() and not (tmp_path / "x.json").exists()
    return path, proc.stderr.splitlines()


def test_cli_bad_value_exit_2_exact_text(tmp_path):
    text = BASE.replace("y: {b: 0.4, k: 0.001, g_m: 50}", "y: {b: 0.4, k: -1, g_m: 50}")
    path, lines = _cli_bad(tmp_path, text)
    assert lines == [f"{path}:7: laws.y.k: must be > 0 (got -1)"]


def test_cli_bad_set_exit_2_exact_text(tmp_path):
    path, lines = _cli_bad(tmp_path, BASE, "--set", "laws.y.b=-1")
    assert lines == ["--set laws.y.b=-1: laws.y.b: must be > 0 (got -1)"]


def test_cli_duplicate_key_exit_2(tmp_path):
    path, lines = _cli_bad(tmp_path, BASE + "seed: 3\n")
    assert lines == [f"{path}:10: seed: duplicate key (first given on line 2)"]


def test_cli_relative_path_is_named_as_given(tmp_path):
    """The message names the file as the user typed it (here relative to the working directory)."""
    bad = tmp_path / "scen"
    bad.mkdir()
    (bad / "x.yaml").write_text(BASE.replace("width_m: 20", "width_m: 0"))
    proc = run_cli("run", "scen/x.yaml", "--no-record", cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.splitlines() == ["scen/x.yaml:4: road.width_m: must be > 0 (got 0)"]


def test_events_and_obstacles_load_as_one_class_per_action_and_shape():
    from sandbox.spec.scenario import (
        EVENT_ACTIONS,
        EVENT_CLASSES,
        AddObstacle,
        BoxObstacle,
        CircleObstacle,
        LaneChange,
        SetLeaderSpeed,
    )

    text = BASE.replace("time: {dt_s: 0.1, duration_s: 10}", "time: {dt_s: 0.1, duration_s: 100}") + textwrap.dedent("""\
        obstacles: [{name: rock, x_m: 10, y_m: 300, radius_m: 1.5}]
        events:
          - {at_s: 20, action: lane_change, car: 2, to: {x_m: 12}, duration_s: 10}
          - {at_s: 5, action: set_leader_speed, speed_mps: 2, ramp_s: 4}
          - {at_s: 30, action: add_obstacle, name: cone, shape: box, x_m: 4, y_m: 400, width_m: 3, length_m: 4}
        """)
    scn = parse_scenario(text, "bad.yaml")
    speed, lane, add = scn.events  # in time order
    assert isinstance(speed, SetLeaderSpeed) and speed.action == "set_leader_speed" and speed.end_s == 9
    assert isinstance(lane, LaneChange) and lane.end_s == 30 and lane.to_level is None
    assert not hasattr(lane, "speed_mps") and not hasattr(speed, "car")  # only the action's own fields
    assert isinstance(add, AddObstacle) and isinstance(add.obstacle, BoxObstacle)
    assert (add.obstacle.shape, add.obstacle.radius_m) == ("box", 2.5)  # half the 3 x 4 diagonal
    (rock,) = scn.obstacles
    assert isinstance(rock, CircleObstacle) and (rock.shape, rock.width_m, rock.length_m) == ("circle", 3, 3)
    assert tuple(EVENT_CLASSES) == EVENT_ACTIONS


def test_level_rule_is_read_validated_and_passed_to_sensing():
    from sandbox.model.analysis import sensing_params
    from sandbox.model.sensing import SensingParams

    default = parse_scenario(BASE, "bad.yaml")
    assert default.sensing.level_rule == "longest"
    assert sensing_params(default).level_rule == "longest" == SensingParams._field_defaults["level_rule"]
    hops = parse_scenario(BASE + "sensing: {level_rule: hops}\n", "bad.yaml")
    assert hops.sensing.level_rule == "hops" and sensing_params(hops).level_rule == "hops"
    assert parse_scenario(BASE, "bad.yaml", ["sensing.level_rule=hops"]).sensing.level_rule == "hops"
    assert problems(BASE + "sensing: {level_rule: shortest}\n") == [
        "bad.yaml:10: sensing.level_rule: must be one of longest, hops (got 'shortest')"]
    assert problems(BASE, ["sensing.level_rule=3"]) == [
        "--set sensing.level_rule=3: sensing.level_rule: must be one of longest, hops (got 3)"]
