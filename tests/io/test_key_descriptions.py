"""One description per key: the descriptions ``laneless schema`` prints (:mod:`sandbox.io.schema`) are the
source of every key's name, type, default, bounds and doc; the frozen spec records (:mod:`sandbox.spec`)
are checked against them here, and every spec record is built by keyword.

The walk pairs each described section with its record and fails on a key without a field, a field without
a key (unless it is listed as not read from the file), a scalar field whose type or default is not the
description's, or a field docstring that restates a key's doc. A new key therefore needs its description,
a field of the same name, the code that uses it and a test (docs/adding-a-key.md).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
from pathlib import Path
from typing import Any, NamedTuple

import pytest

from sandbox.io import schema as S
from sandbox.io.checker import REQUIRED, Choice, Flag, Keys, Num, Text
from sandbox.io.validation.keyed import FIELD_OF_KEY
from sandbox.model.sensing import SensingParams
from sandbox.spec import scenario as spec
from sandbox.spec import vehicles as spec_vehicles

ROOT = Path(__file__).resolve().parents[2]


class Pair(NamedTuple):
    """A described mapping and the record it is read into."""

    where: str
    keys: Keys
    record: type
    #: Keys read into something other than a field of the same name: key -> where they go.
    elsewhere: dict[str, str] = {}
    #: Fields not read from a key of this mapping: field -> what fills it.
    not_keys: dict[str, str] = {}
    #: Fields whose type or default is another representation of the key's: field -> (type, default).
    represented: dict[str, tuple[str, Any]] = {}


_LIMITS = {k: ("float", math.inf) for k in ("max_accel_mps2", "max_brake_mps2", "max_lateral_accel_mps2")}
_EVENT = {"action": "the class's ClassVar action"}

PAIRS = [
    Pair("time", S.TIME, spec.TimeSpec),
    Pair("road", S.ROAD, spec.RoadSpec, not_keys={"ring_length_m": "road.length_m on a ring"}),
    Pair("car", S.CAR, spec.CarSpec),
    Pair("leader", S.LEADER, spec.LeaderSpec),
    Pair("sensing.y", S.SENSING["y"], spec.ConeSpec),
    Pair("sensing.x", S.SENSING["x"], spec.ConeSpec),
    Pair("sensing.noise", S.SENSING["noise"], spec.NoiseSpec),
    Pair("sensing", S.SENSING, spec.SensingSpec,
         represented={"obstacle_weight": ("float | None", None)}),  # 'equal' (the default) is None
    Pair("laws.y", S.AXIS_LAW, spec.AxisLaw),
    Pair("laws", S.LAWS, spec.LawSpec),
    Pair("formation", S.FORMATION, spec.FormationSpec),
    Pair("cars[]", S.CAR_INIT, spec.CarInit),
    Pair("vehicle_classes.<name>", S.VEHICLE_CLASS, spec_vehicles.VehicleClass,
         not_keys={"name": "the class's key in vehicle_classes"},
         represented=_LIMITS),  # absent: no limit (inf)
    Pair("graphs", S.GRAPHS, spec.GraphsSpec),
    Pair("graphs.y", S.FIXED_GRAPH, spec.FixedGraphSpec),
    Pair("impulses.rotate_y", S.ROTATE_Y, spec.ImpulseSpec,
         represented={"until_s": ("float", None)}),  # absent: time.duration_s, filled in by the validator
    Pair("obstacles[] (circle)", S.OBSTACLE, spec.CircleObstacle,
         elsewhere={"shape": "the class's ClassVar shape", "width_m": "BoxObstacle", "length_m": "BoxObstacle"},
         represented={"name": ("str", None)}),  # absent: obstacle<i>, filled in by the validator
    Pair("obstacles[] (box)", S.OBSTACLE, spec.BoxObstacle,
         elsewhere={"shape": "the class's ClassVar shape", "radius_m": "CircleObstacle"},
         represented={"name": ("str", None)}),
    Pair("expect", S.EXPECT, spec.ExpectSpec,
         elsewhere={k: "ExpectSpec.bounds" for k in ("collisions", "cars_off_road", "cars_without_head", "detectors", "ring",
                                                    *spec.EXPECT_BOUNDS)},
         not_keys={"bounds": "collisions, cars_off_road and the numeric keys", "duration_s": "expect.quick only"}),
    Pair("expect.quick", S.EXPECT_QUICK, spec.ExpectSpec,
         elsewhere={k: "ExpectSpec.bounds" for k in ("collisions", "cars_off_road", "cars_without_head", "detectors", "ring",
                                                    *spec.EXPECT_BOUNDS)},
         not_keys={"bounds": "collisions, cars_off_road and the numeric keys", "quick": "expect only"},
         represented={"duration_s": ("float | None", None)}),  # None: not a quick run
    Pair("events[] set_x_f", S.EVENT.variants["set_x_f"], spec.SetXF,
         elsewhere={**_EVENT, "level": "cars (that level's cars)", "x_f": "values"},
         not_keys={"line": "the event's line in its file", "values": "x_f"}),
    *(Pair(f"events[] {a}", S.EVENT.variants[a], spec.EVENT_CLASSES[a],
           elsewhere={**_EVENT, "level": "cars (that level's cars)"}, not_keys={"line": "the event's line"})
      for a in ("set_g_y", "set_g_x")),
    Pair("events[] set_leader_speed", S.EVENT.variants["set_leader_speed"], spec.SetLeaderSpeed,
         elsewhere=_EVENT, not_keys={"line": "the event's line"}),
    Pair("events[] lane_change", S.EVENT.variants["lane_change"], spec.LaneChange,
         elsewhere={**_EVENT, "to": "to_x_m, to_level, to_x_f"},
         not_keys={"line": "the event's line", "to_x_m": "to.x_m", "to_level": "to.level", "to_x_f": "to.x_f"}),
    Pair("events[] add_obstacle", S.EVENT.variants["add_obstacle"], spec.AddObstacle,
         elsewhere={**_EVENT, **{k: "obstacle" for k in S.OBSTACLE.names}},
         not_keys={"line": "the event's line", "obstacle": "the obstacle's keys"}),
    Pair("events[] remove_obstacle", S.EVENT.variants["remove_obstacle"], spec.RemoveObstacle,
         elsewhere=_EVENT, not_keys={"line": "the event's line"}),
    Pair("demand[]", S.DEMAND_SOURCE, spec.DemandSourceSpec,
         represented={"mix": ("tuple[tuple[str, float], ...] | None", None)}),  # None: one class
    Pair("detectors[]", S.DETECTOR, spec.DetectorSpec),
    Pair("road.ramps[]", S.RAMP, spec.RampSpec),
    Pair("(top level)", S.SCENARIO, spec.Scenario,
         not_keys={"source": "the file's path", "text": "the file's text", "overrides": "--set",
                   "dropped_events": "events past --duration"},
         represented={"vehicle_classes": ("tuple[VehicleClass, ...]", ())}),
]

#: What a scalar description reads as.
_SCALAR_TYPES = {Num: "float", Choice: "str", Text: "str", Flag: "bool"}


def _field_of(key: str) -> str:
    return FIELD_OF_KEY.get(key, key)


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return REQUIRED


def _scalar_type(node) -> str:
    base = "int" if isinstance(node, Num) and node.integer else _SCALAR_TYPES[type(node)]
    return f"{base} | None" if getattr(node, "default", REQUIRED) is None else base


def _record_type(node: Keys) -> str | None:
    """The record a nested description is read into (by the PAIRS), if any."""
    return next((p.record.__name__ for p in PAIRS if p.keys is node), None)


def _field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring (the string literal right after its annotation)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    out = {}
    for a, b in zip(body, body[1:]):
        if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)):
            out[a.target.id] = b.value.value
    return out


def mismatches(pair: Pair, docs: dict[str, str] | None = None) -> list[str]:
    """Every way ``pair.record`` differs from ``pair.keys`` (empty: they agree)."""
    out = []
    where, keys, cls = pair.where, pair.keys, pair.record
    fields = {f.name: f for f in dataclasses.fields(cls)}
    docs = _field_docs(cls) if docs is None else docs
    for key, node in keys.fields.items():
        name = _field_of(key)
        if key in pair.elsewhere:
            continue
        if name not in fields:
            out.append(f"{where}.{key}: described, but {cls.__name__} has no field {name}")
            continue
        f = fields[name]
        if name in pair.represented:
            typ, default = pair.represented[name]
            if f.type != typ:
                out.append(f"{where}.{key}: {cls.__name__}.{name} is {f.type}, expected {typ}")
            if _default(f) is not REQUIRED and _default(f) != default:
                out.append(f"{where}.{key}: {cls.__name__}.{name} defaults to {_default(f)!r}, expected {default!r}")
            continue
        if isinstance(node, (Num, Choice, Text, Flag)):
            if f.type != _scalar_type(node):
                out.append(f"{where}.{key}: {cls.__name__}.{name} is {f.type}, the description reads "
                           f"{_scalar_type(node)}")
            if _default(f) is not REQUIRED and _default(f) != node.default:
                out.append(f"{where}.{key}: {cls.__name__}.{name} defaults to {_default(f)!r}, the description "
                           f"to {node.default!r}")
            if node.doc and name in docs:
                out.append(f"{where}.{key}: {cls.__name__}.{name} restates the key's doc (it is written once, "
                           f"in sandbox/io/schema.py)")
        elif isinstance(node, Keys):
            sub = _record_type(node)
            if sub is not None and sub not in f.type:
                out.append(f"{where}.{key}: {cls.__name__}.{name} is {f.type}, expected {sub}")
            value = _default(f)
            if dataclasses.is_dataclass(value):
                for k, n in node.fields.items():
                    if getattr(value, _field_of(k)) != getattr(n, "default", REQUIRED):
                        out.append(f"{where}.{key}.{k}: {cls.__name__}.{name}'s default has "
                                   f"{getattr(value, _field_of(k))!r}, the description {n.default!r}")
    described = {_field_of(k) for k in keys.names if k not in pair.elsewhere}
    for name in fields:
        if name not in described and name not in pair.not_keys:
            out.append(f"{where}: {cls.__name__}.{name} is no key of the description (describe it, or say "
                       "what fills it)")
    return out


@pytest.mark.parametrize("pair", PAIRS, ids=[p.where for p in PAIRS])
def test_each_record_agrees_with_its_description(pair):
    assert mismatches(pair) == []


def _described_mappings(node, path: str):
    """Every Keys under ``node`` that holds a scalar key, with its path."""
    if isinstance(node, Keys):
        if any(isinstance(n, (Num, Choice, Text, Flag)) for n in node.fields.values()):
            yield path, node
        for key, sub in node.fields.items():
            yield from _described_mappings(sub, f"{path}.{key}" if path else key)
    for attr in ("item", "value"):
        if hasattr(node, attr) and not isinstance(getattr(node, attr), (int, float, str)):
            yield from _described_mappings(getattr(node, attr), f"{path}[]")
    for sub in getattr(node, "options", ()):
        yield from _described_mappings(sub, path)
    for tag, sub in getattr(node, "variants", {}).items():
        yield from _described_mappings(sub, f"{path}({tag})")


#: Described mappings read into no record of their own (their values go elsewhere).
READ_ELSEWHERE = [(S.COUNT_RANGE, "Bound.lo/hi"), (S.LANE_TARGET, "LaneChange.to_*"),
                 (S.EXPECT_DETECTOR, "Bound (detectors.<name>.<figure>)"), (S.EXPECT_RING, "Bound (ring.<figure>)"),
                  *((k, "Bound.lo/hi (ring.<figure>)") for k in S.EXPECT_RING.fields.values())]


def test_every_described_mapping_has_its_record():
    paired = {id(p.keys) for p in PAIRS} | {id(k) for k, _ in READ_ELSEWHERE}
    unpaired = [path for path, keys in _described_mappings(S.SCENARIO, "") if id(keys) not in paired]
    assert unpaired == []


def test_every_spec_record_is_paired_and_keyword_only():
    records = [obj for mod in (spec, spec_vehicles) for obj in vars(mod).values()
               if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == mod.__name__]
    not_from_a_file = {spec.Bound, spec.Event, spec.Delays}  # Delays: derived (Scenario.delays), no key of its own
    assert {r for r in records if r not in not_from_a_file} == {p.record for p in PAIRS}
    for r in records:
        assert all(f.kw_only for f in dataclasses.fields(r)), f"{r.__name__} must be kw_only"
    with pytest.raises(TypeError):
        getattr(spec, "ConeSpec")(120.0, 90.0)  # two fields of one type cannot be swapped by position


def test_the_sensing_parameters_share_the_description_defaults():
    """The model's :class:`SensingParams` (sensing, laws and road keys in one tuple) defaults as described."""
    described = {"W": S.LAWS["W"], "split": S.LAWS["split"], "boundary": S.ROAD["boundary"],
                 **{name: S.SENSING[name] for name in SensingParams._fields if name in S.SENSING.names}}
    assert {"level_tol_m", "level_rule"} <= set(described)
    for name, default in SensingParams._field_defaults.items():
        assert name in described and default == described[name].default, name
    assert not set(_field_docs(SensingParams)) & set(described), "a key's doc is written once, in its description"


def test_the_walk_finds_a_changed_default_type_field_or_restated_doc():
    """A record that differs from its description in each way is reported, once per difference."""

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Sensing(spec.SensingSpec):
        dropout: float = 0.1
        level_rule: int = 0

    pair = Pair("sensing", S.SENSING, Sensing, represented={"obstacle_weight": ("float | None", None)})
    got = mismatches(pair, docs={"delay_s": "restated"})
    assert got == [
        "sensing.level_rule: Sensing.level_rule is int, the description reads str",
        "sensing.level_rule: Sensing.level_rule defaults to 0, the description to 'longest'",
        "sensing.delay_s: Sensing.delay_s restates the key's doc (it is written once, in sandbox/io/schema.py)",
        "sensing.dropout: Sensing.dropout defaults to 0.1, the description to 0.0",
    ]
    extra = Keys({**S.TIME.fields, "warmup_s": Num(default=0.0)})
    assert mismatches(Pair("time", extra, spec.TimeSpec), docs={}) == [
        "time.warmup_s: described, but TimeSpec has no field warmup_s"]


# keyword construction ---------------------------------------------------------------------------------------

#: Every record a scenario is made of, and the model's sensing parameters.
RECORD_NAMES = {p.record.__name__ for p in PAIRS} | {"Bound", "SensingParams"}


def positional_constructions(root: Path = ROOT) -> list[str]:
    """``file:line Name(...)`` for every call of a spec record with a positional argument."""
    out = []
    for folder in ("sandbox", "tests", "benchmarks", "scripts", "examples"):
        for path in sorted((root / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not isinstance(node, ast.Call):
                    continue
                name = node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, "attr", None)
                if name in RECORD_NAMES and node.args:
                    out.append(f"{path.relative_to(root)}:{node.lineno} {name}(...)")
    return out


def test_every_spec_record_is_built_by_keyword():
    assert positional_constructions() == []


def test_the_keyword_walk_finds_a_positional_construction(tmp_path):
    (tmp_path / "sandbox").mkdir()
    (tmp_path / "sandbox" / "m.py").write_text("a = ConeSpec(cone_deg=1.0, range_m=2.0)\nb = spec.ConeSpec(1.0, 2.0)\n")
    assert positional_constructions(tmp_path) == ["sandbox/m.py:2 ConeSpec(...)"]
