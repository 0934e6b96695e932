"""``demand:`` and ``detectors:`` (issue 22, open roads), and the rules across them and ``road.length_m``.

Each entry is read through its description (:data:`sandbox.io.schema.DEMAND_SOURCE`,
:data:`sandbox.io.schema.DETECTOR`); what a schema cannot say is checked here, one located line each:
demand without an exit (``road.length_m``), a detector off the road, a section of zero length, two
detectors of one name, and an entry whose lateral slots overlap (the first cars would).
"""

from __future__ import annotations

import math
from typing import Any

from sandbox.io.checker import Checker, is_finite_number, show_value
from sandbox.io.schema import DEMAND_SOURCE, DETECTOR
from sandbox.io.validation.keyed import fields, named_entries, read_keys
from sandbox.io.validation.vehicles import read_class
from sandbox.spec.scenario import DemandSourceSpec, DetectorSpec, Scenario

__all__ = ["check_entry_slots", "check_open_road", "demand", "detectors"]


def _mix(d: dict, path: str, chk: Checker) -> tuple[tuple[str, float], ...] | None:
    if "mix" not in d:
        return None
    raw = d["mix"]
    if not isinstance(raw, dict) or not raw:
        chk.fail(f"{path}.mix", f"must be a mapping of class names to shares (got {show_value(raw)})")
        return None
    out = []
    for name, share in raw.items():
        if not is_finite_number(share) or share <= 0:
            chk.fail(f"{path}.mix.{name}", f"must be a share > 0 (got {show_value(share)})")
            continue
        out.append((str(name), float(share)))
    return tuple(out) or None


def _slots(d: dict, path: str, chk: Checker) -> tuple[float, ...] | None:
    if "x_m" not in d:
        return None
    raw = d["x_m"]
    if (not isinstance(raw, list) or not raw or any(not is_finite_number(v) or v < 0 for v in raw)):
        chk.fail(f"{path}.x_m", f"must be a non-empty list of lateral positions >= 0 [m] (got {show_value(raw)})")
        return None
    return tuple(float(v) for v in raw)


def demand(raw: Any, chk: Checker, length_m: float | None) -> list[DemandSourceSpec]:
    """The ``demand:`` sources (``length_m``: the road's exit, which demand needs)."""
    if not isinstance(raw, list):
        chk.fail("demand", f"must be a list of sources (got {show_value(raw)})")
        return []
    if raw and length_m is None:
        chk.fail("demand", "an open road needs its exit: give road.length_m (cars leave past y = length_m)")
    out = []
    for i, item in enumerate(raw):
        path = f"demand[{i}]"
        d = chk.keys(item, path, DEMAND_SOURCE)
        if not isinstance(item, dict):
            continue
        rate = item.get("rate_veh_per_h")
        if isinstance(rate, float) and not math.isfinite(rate):
            chk.fail(f"{path}.rate_veh_per_h", f"must be a finite rate >= 0 [veh/h] (got {show_value(rate)})")
            continue
        values = fields(read_keys(chk, d, DEMAND_SOURCE, path, skip=("mix", "x_m"),
                                  custom={"class": lambda dd, p, path=path: read_class(dd, path, chk)}))
        mix, slots = _mix(d, path, chk), _slots(d, path, chk)
        if mix is not None and values.get("vehicle_class") is not None:
            chk.fail(f"{path}.mix", "give either class or mix, not both")
            continue
        if values.get("until_s") is not None and values.get("from_s") is not None and values["until_s"] < values["from_s"]:
            chk.fail(f"{path}.until_s", f"must be >= from_s={values['from_s']:g} (got {show_value(values['until_s'])})")
            continue
        if any(v is None for k, v in values.items() if k in ("rate_veh_per_h", "from_s", "headway")):
            continue
        out.append(DemandSourceSpec(**values, x_m=slots, mix=mix))
    return out


def detectors(raw: Any, chk: Checker, length_m: float | None) -> list[DetectorSpec]:
    """The ``detectors:``; each must lie on the road ``[0, length_m]`` (any y >= 0 without an exit)."""
    if not isinstance(raw, list):
        chk.fail("detectors", f"must be a list of detectors (got {show_value(raw)})")
        return []
    out = []
    top = length_m if length_m is not None else math.inf
    for path, item, v in named_entries(chk, raw, "detectors", DETECTOR, ("name", "kind", "interval_s"), "detector"):
        need = ("y_m",) if v["kind"] == "loop" else ("from_y_m", "to_y_m")
        other = ("from_y_m", "to_y_m") if v["kind"] == "loop" else ("y_m",)
        missing = [k for k in need if v[k] is None]
        if missing:
            chk.fail(f"{path}.{missing[0]}", f"a {v['kind']} needs {' and '.join(need)}")
            continue
        extra = [k for k in other if v[k] is not None]
        if extra:
            chk.fail(f"{path}.{extra[0]}", f"is for a {'section' if v['kind'] == 'loop' else 'loop'}; a {v['kind']} "
                     f"takes {' and '.join(need)}")
            continue
        off = [k for k in need if v[k] > top]
        if off:
            chk.fail(f"{path}.{off[0]}", f"is off the road: must be within [0, road.length_m={top:g}] "
                     f"(got {show_value(v[off[0]])})")
            continue
        if v["kind"] == "section" and not v["to_y_m"] > v["from_y_m"]:
            chk.fail(f"{path}.to_y_m", f"a section needs to_y_m > from_y_m={v['from_y_m']:g} (got "
                     f"{show_value(v['to_y_m'])}; a zero-length section measures nothing)")
            continue
        out.append(DetectorSpec(**v))
    return out


def check_entry_slots(sources: list[DemandSourceSpec], widths: dict[str | None, float], road_width_m: float | None,
                      chk: Checker) -> None:
    """An entry where the first cars would overlap: two lateral slots of one source closer than the widest
    of its classes, or a slot whose car would stick out of the road."""
    for i, src in enumerate(sources):
        if src.x_m is None:
            continue
        names = [n for n, _ in src.mix] if src.mix else [src.vehicle_class]
        known = [widths[n] for n in names if n in widths]
        if not known:
            continue
        w = max(known)
        xs = sorted(src.x_m)
        for a, b in zip(xs, xs[1:]):
            if b - a < w:
                chk.fail(f"demand[{i}].x_m", f"slots {a:g} and {b:g} m are closer than the cars' width {w:g} m: the "
                         f"first cars would overlap")
                break
        else:
            if road_width_m is not None:
                bad = [x for x in xs if x < w / 2 or x > road_width_m - w / 2]
                if bad:
                    chk.fail(f"demand[{i}].x_m", f"slot {bad[0]:g} m puts a {w:g} m wide car outside the road "
                             f"(centres must be within [{w / 2:g}, {road_width_m - w / 2:g}] m)")


def check_open_road(scn: Scenario, chk: Checker) -> None:
    """What an open road (``road.length_m``) does not support yet: one line naming the keys."""
    if scn.road.length_m is None:
        return
    parts = [("graphs", scn.graphs is not None), ("impulses", scn.impulses is not None),
             # (a head's virtual leader is placed from the head each tick, so its delayed value would be the
             # head's own past, not a leader's: the head would settle below the free speed)
             ("sensing.delay_s", scn.sensing.delay_s > 0),
             ("laws.c_policy: hold", scn.laws.c_policy == "hold"),
             ("cars[].ignores_law", any(c.ignores_law for c in scn.cars))]
    bad = [k for k, on in parts if on]
    if bad:
        chk.fail("road.length_m", f"an open road does not support {', '.join(bad)} yet (issue 22); remove them or "
                 "road.length_m")
