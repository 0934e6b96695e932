"""Bad scenario files, generated (hypothesis): each one validates or fails with a ScenarioError naming the key.

Every example starts from a valid scenario (explicit cars or a formation) and
applies one or more mutations: a key removed, an unknown key added, a key
given twice, a value of the wrong type, a huge, infinite, negative or zero
number, cars overlapping or off the road, zero cars, more cars than
``MAX_CARS``, events at impossible times or naming unknown cars, or plain
garbage text. The file text goes through :func:`parse_scenario` (in process:
fast); the assertion is that it either returns a Scenario (which then runs a
couple of ticks without an exception other than a reported fault) or raises
ScenarioError whose every line names the file and, for a targeted mutation,
the mutated key. Any other exception, or an example still running after 20 s
(a hang: SIGALRM), fails the test; there is no Hypothesis deadline (the suite
must pass on a loaded machine).

The suite runs a moderate number of examples; ``LANELESS_HYPOTHESIS_EXAMPLES``
raises it (the issue's note used 2000).
"""

from __future__ import annotations

import copy
import json
import math
import os
import signal
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from conftest import cpu_bound, fuzz_script  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from sandbox.io.scenario import parse_scenario  # noqa: E402
from sandbox.io.validation import TOP_KEYS  # noqa: E402
from sandbox.run.tick import simulate  # noqa: E402
from sandbox.spec.scenario import MAX_CARS, Scenario, ScenarioError  # noqa: E402

EXAMPLES = int(os.environ.get("LANELESS_HYPOTHESIS_EXAMPLES", "150"))
HAS_EVENTS = "events" in TOP_KEYS

BASE_CARS = {
    "name": "gen", "description": "generated", "seed": 3,
    "time": {"dt_s": 0.1, "substeps": 1, "duration_s": 20, "record_every": 5},
    "road": {"width_m": 30, "boundary": "left"},
    "car": {"length_m": 4.5, "width_m": 1.8, "mass_kg": 1200},
    "leader": {"speed_mps": 1.0},
    "sensing": {"y": {"cone_deg": 120, "range_m": 40}, "x": {"cone_deg": 180, "range_m": 15}, "level_tol_m": 2},
    "laws": {"W": 1.0, "y": {"b": 0.8, "k": 0.05, "g_m": 15}, "x": {"b": 0.8, "k": 0.05, "g_m": 10},
             "split": "equal"},
    "cars": [{"id": 1, "x_m": 10, "y_m": 50, "vy_mps": 1, "x_f": 1},
             {"id": 2, "x_m": 20, "y_m": 50, "vy_mps": 1, "x_f": 2},
             {"id": 3, "x_m": 10, "y_m": 30, "vy_mps": 1, "x_f": 1}],
    "expect": {"collisions": 0, "min_gap_m": 0.5},
}
BASE_FORMATION = {k: v for k, v in BASE_CARS.items() if k != "cars"}
BASE_FORMATION["formation"] = {"levels": 2, "per_level": 2, "x_f": [1, 2], "jitter_m": 0.5, "jitter_mps": 0.1}
if HAS_EVENTS:
    BASE_CARS = {**BASE_CARS, "events": [{"at_s": 5, "action": "set_g_y", "cars": [1, 2], "g_m": 12},
                                         {"at_s": 8, "action": "set_leader_speed", "speed_mps": 1.5}]}

WRONG_VALUES = [None, "fast", "", [], [1, 2], {}, {"a": 1}, True, False, "1e3x", "0x10", "nan", ".nan", ".inf",
                "-.inf", 1e308, -1e308, 10**30, -(10**30), -1, 0, -0.0, 1e-320, 3.5, 2**63, "~", "null"]


# The generator's helpers are the fuzz script's (scripts/fuzz.py), which grew out of this file:
# every key path of a nested mapping, YAML flow text, block style at the top level.
_FUZZ = fuzz_script()
_paths, _dump, _text = _FUZZ._paths, _FUZZ._dump, _FUZZ._text


@st.composite
def mutated(draw):
    """(file text, the key path a failure must name or None, whether it must fail)."""
    data = copy.deepcopy(draw(st.sampled_from([BASE_CARS, BASE_FORMATION])))
    kinds = ["delete", "unknown", "wrong", "number", "duplicate", "overlap", "off_road", "zero_cars",
             "too_many", "garbage", "huge_list"] + (["event_time", "event_car", "lane_off_road", "obstacle_on_car"]
                                                    if HAS_EVENTS else [])
    kind = draw(st.sampled_from(kinds))
    paths = [p for p in _paths(data)]
    if kind == "delete":
        path, parent, key = draw(st.sampled_from(paths))
        del parent[key]
        return _text(data), None, False
    if kind == "unknown":
        maps = [("", data)] + [(p, c[k]) for p, c, k in paths if isinstance(c[k], dict)]
        where, m = draw(st.sampled_from(maps))
        name = draw(st.sampled_from(["colour", "lanes", "speed", "dt", "b", "x_m2", "Name", "id "]))
        if name in m:
            return _text(data), None, False
        m[name] = draw(st.sampled_from([1, "x", None, [1]]))
        return _text(data), f"{where}.{name}" if where else name, True
    if kind in ("wrong", "number"):
        leaves = [(p, c, k) for p, c, k in paths if not isinstance(c[k], (dict, list))]
        path, parent, key = draw(st.sampled_from(leaves))
        if kind == "wrong":
            value = draw(st.sampled_from(WRONG_VALUES))
        else:
            value = draw(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                                   st.sampled_from([0, -1, -4.5, 1e7, 1e9, 2**63, 1e-300])))
        parent[key] = value
        return _text(data), path, False
    if kind == "duplicate":
        top = list(data)
        key = draw(st.sampled_from(top))
        text = _text(data) + f"{json.dumps(key)}: {_dump(data[key])}\n"
        return text, key, True
    if kind == "overlap" and "cars" in data:
        j = draw(st.integers(0, len(data["cars"]) - 1))
        car = dict(data["cars"][0])
        car["id"] = 99
        car["x_m"] += draw(st.floats(-1.7, 1.7))
        car["y_m"] += draw(st.floats(-4.4, 4.4))
        data["cars"].insert(j, car)
        return _text(data), "cars[", True
    if kind == "off_road" and "cars" in data:
        i = draw(st.integers(0, len(data["cars"]) - 1))
        data["cars"][i]["x_m"] = draw(st.sampled_from([-5, 0, 0.5, 29.5, 30, 31, 1e6]))
        return _text(data), f"cars[{i}].x_m", True
    if kind == "zero_cars":
        data.pop("formation", None)
        data["cars"] = []
        return _text(data), "cars", True
    if kind == "too_many":
        data.pop("cars", None)
        data.pop("events", None)
        data["formation"] = {"levels": draw(st.integers(MAX_CARS // 100 + 1, 10**6)), "per_level": 100}
        return _text(data), "formation", True
    if kind == "huge_list":
        return "cars: [" + ", ".join(["{id: 1}"] * draw(st.integers(0, 3000))) + "]\n", None, True
    if kind == "event_time" and "events" in data:
        data["events"][0]["at_s"] = draw(st.sampled_from([-1, 20.5, 1e6, 1e12, math.inf, "soon", None]))
        return _text(data), "events[0].at_s", True
    if kind == "event_car" and "events" in data:
        data["events"][0]["cars"] = [draw(st.sampled_from([0, 4, 99, 10**9, -3]))]
        return _text(data), "events[0].cars", True
    if kind == "lane_off_road" and "cars" in data:  # refused at load, not mid-run
        data["events"].append({"at_s": 2, "action": "lane_change", "car": 1, "duration_s": 5,
                               "to": {"x_m": draw(st.sampled_from([-5, 0.5, 29.5, 31, 1e6]))}})
        return _text(data), "events[2].to.x_m", True
    if kind == "obstacle_on_car" and "cars" in data:  # an obstacle on a car at the start
        car = data["cars"][draw(st.integers(0, len(data["cars"]) - 1))]
        data["obstacles"] = [{"name": "rock", "x_m": car["x_m"] + draw(st.floats(-1.5, 1.5)),
                              "y_m": car["y_m"] + draw(st.floats(-3, 3)), "radius_m": 1}]
        return _text(data), "obstacles[0]", True
    # garbage (or a kind that does not apply to this base): arbitrary text
    text = draw(st.one_of(st.text(max_size=200), st.binary(max_size=100).map(lambda b: b.decode("latin-1")),
                          st.sampled_from(["", "---", "[1, 2]", "name: [", "a: !!python/object:os.system x",
                                           "*alias", "&a [*a]", "name: x\nname: y\n", "\t\x00"])))
    return text, None, True


def _ancestors(path: str) -> list[str]:
    """``cars[1].x_m`` -> [``cars[1].x_m``, ``cars[1]``, ``cars``]: an error may name the key or what holds it."""
    out = [path]
    while True:
        cut = max(path.rfind("."), path.rfind("["))
        if cut <= 0:
            return out
        path = path[:cut]
        out.append(path)


#: Cross-field checks report where the conflict shows: a valid-looking value may be
#: refused under the key it conflicts with (a narrower road puts a car off it).
RELATED = {
    "laws.x.g_m": ["formation.x_f"],
    "laws.W": ["laws.y.g_m", "laws.y.b", "laws.y.k", "laws.x.b", "laws.x.k"],
    "laws.y.g_m": ["laws.y.g_m"],
    "car.width_m": ["cars[", "formation.x_f"],
    "car.length_m": ["laws.y.g_m", "cars["],
    "road.width_m": ["car.width_m", "cars[", "formation.x_f"],
    "time.dt_s": ["laws.y.b", "laws.y.k", "laws.x.b", "laws.x.k", "time.duration_s"],
    "time.duration_s": ["events[", "time.duration_s"],
    "leader.speed_mps": ["time.duration_s"],
    "formation.jitter_m": ["laws.y.g_m", "formation.x_f"],
    "formation.levels": ["formation.x_f", "laws.y.g_m"],
    "formation.per_level": ["formation.x_f"],
    "formation.x_f": ["formation.x_f"],
    "cars[i].id": ["events["],
    "cars[i].x_m": ["cars["],
    "cars[i].y_m": ["cars["],
}


def _related(path: str) -> list[str]:
    import re

    return RELATED.get(re.sub(r"\[\d+\]", "[i]", path), []) + RELATED.get(re.sub(r"\[\d+\].*", "", path), [])


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang("an example took more than 20 s")


def _check(text: str, key: str | None, must_fail: bool) -> None:
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(20)  # hypothesis' deadline only reports slowness after the fact; this stops a hang
    try:
        _check_inner(text, key, must_fail)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _check_inner(text: str, key: str | None, must_fail: bool) -> None:
    try:
        scn = parse_scenario(text, "gen.yaml")
    except ScenarioError as exc:
        assert exc.problems, "a ScenarioError with no message"
        for line in exc.problems:
            assert line.startswith("gen.yaml"), line
        if key is not None:
            names = _ancestors(key) + _related(key)
            assert any(f": {n}" in line for n in names for line in exc.problems), \
                (key, exc.problems)
        return
    assert not must_fail, f"accepted a file that must fail ({key}):\n{text}"
    assert isinstance(scn, Scenario)
    n = len(scn.cars) if scn.formation is None else scn.formation.levels * scn.formation.per_level
    if n <= 200:
        out = simulate(scn, max_ticks=3)
        assert out.status in ("completed", "fault"), out.message


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=not os.environ.get("LANELESS_HYPOTHESIS_RANDOM"))
@given(mutated())
def test_generated_bad_scenarios_fail_cleanly(case):
    _check(*case)


@pytest.mark.parametrize("base", [BASE_CARS, BASE_FORMATION], ids=["cars", "formation"])
def test_bases_are_valid(base):
    scn = parse_scenario(_text(base), "gen.yaml")
    assert simulate(scn, max_ticks=3).status == "completed"


def test_max_cars_is_enforced_both_ways():
    over = {k: v for k, v in BASE_FORMATION.items()}
    over["formation"] = {"levels": MAX_CARS // 100 + 1, "per_level": 100}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_text(over), "gen.yaml")
    assert f"at most {MAX_CARS} are allowed" in str(err.value)


def test_alias_bomb_is_refused_quickly():
    """A 'billion laughs' document (10^9 elements once aliases are expanded) must not be walked element by element."""
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    with cpu_bound(2.0, "refusing the alias bomb"), pytest.raises(ScenarioError) as err:  # ~0.01 s quiet
        parse_scenario("\n".join(lines) + "\n", "lol.yaml")
    assert err.value.problems == ["lol.yaml:7: a6[0]: more than 2,000,000 values (aliases counted as what they "
                                  "stand for); a file holds at most that many"]


@pytest.mark.parametrize("text, problem", [
    ("&a [*a]", "gen.yaml:1: [0]: a YAML alias inside its own anchor"),
    ("cars: &c [*c]\n", "gen.yaml:1: cars[0]: a YAML alias inside its own anchor"),
    ("---\n", "gen.yaml: (top level): the file holds no scenario"),
    ("[" * 5000 + "]" * 5000, "gen.yaml:1: (top level): nested more than 32 lists or mappings deep"),
    ("[" * 40 + "]" * 40, "gen.yaml:1: [0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0][0]"
                          "[0][0][0][0][0][0]: nested more than 32 lists or mappings deep"),
])
def test_found_by_hypothesis(text, problem):
    """Inputs the generated tests found crashing the loader (RecursionError, an empty error, ...)."""
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "gen.yaml")
    assert err.value.problems[0].startswith(problem), err.value.problems


def test_negative_zero_jitter_is_zero():
    data = copy.deepcopy(BASE_FORMATION)
    data["formation"]["jitter_m"] = -0.0
    scn = parse_scenario(_text(data), "gen.yaml")
    assert math.copysign(1.0, scn.formation.jitter_m) == 1.0
    assert simulate(scn, max_ticks=2).status == "completed"


def test_a_run_needing_too_much_road_is_refused():
    data = copy.deepcopy(BASE_CARS)
    data.pop("events", None)
    data["time"] = {**data["time"], "duration_s": 2e6}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_text(data), "gen.yaml")
    assert "time.duration_s: the leader would travel 2e+06 m" in str(err.value)


@pytest.mark.parametrize("change, problem", [
    (("laws", "W", 1e-320), "gen.yaml:9: laws.W: the formation and its leader span inf m of road"),
    (("leader", "y_m", 1e300), "gen.yaml:7: leader.y_m: must be <= 10000000 (got 1e+300)"),
    (("leader", "y_m", 9e6), "gen.yaml:7: leader.y_m: the formation and its leader span 9e+06 m of road"),
])
def test_more_road_than_supported_is_refused(change, problem):
    """Found by the generated tests: a denormal W made the level gap infinite and the walls impossible to build."""
    data = copy.deepcopy(BASE_CARS)
    section, key, value = change
    data[section] = {**data[section], key: value}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_text(data), "gen.yaml")
    assert err.value.problems[0].startswith(problem), err.value.problems


@pytest.mark.parametrize("section", ["laws", "road", "time"])
def test_a_required_section_given_as_null_is_missing(section):
    """Found by scripts/fuzz.py --seed 2 (case 1031): ``--set laws=~`` passed the required-key check and the
    geometry check divided by a None g_m (a traceback)."""
    from sandbox.io.scenario import load_scenario as load

    with pytest.raises(ScenarioError) as err:
        load(Path("scenarios/quick_convoy.yaml"), [f"{section}=~"])
    assert f"{section}: missing (required; got null)" in "\n".join(err.value.problems)


def test_a_delay_over_a_vanishing_dt_is_refused_by_the_tick_bound_not_a_traceback():
    """Found by scripts/fuzz.py --seed 1 (case 6865): dt_s = 1e-320 made the delay's tick count infinite and
    round() raised OverflowError before the tick bound could say what is wrong."""
    from sandbox.io.scenario import load_scenario as load

    with pytest.raises(ScenarioError) as err:
        load(Path("scenarios/quick_convoy.yaml"), ["time.dt_s=1e-320", "laws.reaction_delay_s=1"])
    assert any("time.duration_s: gives inf ticks" in p for p in err.value.problems), err.value.problems
