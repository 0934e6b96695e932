"""``road.ramps`` (issue 23: on- and off-ramps) and the ``demand[]`` keys that name them (``entry``, ``exit``,
``exit_share``). Each ramp is read through :data:`sandbox.io.schema.RAMP`; what a schema cannot say is checked
here, one located line each: a ramp without an open road, two ramps of one name, a key of the other kind, a
merge before its start, a ramp off the road, a target outside the road, a demand entry or exit that names no
ramp of that kind, a share without an exit, lateral slots on a ramp entry.
"""

from __future__ import annotations

from typing import Any

from sandbox.io.checker import Checker, show_value
from sandbox.io.schema import RAMP
from sandbox.io.validation.keyed import named_entries
from sandbox.spec.scenario import DemandSourceSpec, RampSpec

__all__ = ["check_ramp_demand", "check_ramp_laws", "ramps"]

_OWN = {"on": ("from_y_m", "merge_y_m"), "off": ("diverge_y_m",)}
_OTHER = {"on": ("diverge_y_m",), "off": ("from_y_m", "merge_y_m")}


def ramps(raw: Any, chk: Checker, road: dict) -> tuple[RampSpec, ...]:
    """The ``road.ramps`` entries (``road``: the road's keys as read, for its length and width)."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        chk.fail("road.ramps", f"must be a list of ramps (got {show_value(raw)})")
        return ()
    length, width = road.get("length_m"), road.get("width_m")
    if raw and road.get("ring_length_m") is not None:
        chk.fail("road.ramps", "ramps are for a straight open road, not a ring (road.shape: ring)")
        return ()
    if raw and length is None:
        chk.fail("road.ramps", "ramps need an open road: give road.length_m (cars leave past y = length_m)")
        return ()
    out = []
    for path, item, v in named_entries(chk, raw, "road.ramps", RAMP, ("name", "kind", "side", "width_m", "taper_m"),
                                 "ramp"):
        kind = v["kind"]
        missing = [k for k in _OWN[kind] if v[k] is None]
        if missing:
            chk.fail(f"{path}.{missing[0]}", f"an {kind}-ramp needs {' and '.join(_OWN[kind])}")
            continue
        extra = [k for k in _OTHER[kind] if k in item]
        if extra:
            chk.fail(f"{path}.{extra[0]}", f"is for an {'off' if kind == 'on' else 'on'}-ramp; an {kind}-ramp takes "
                     f"{' and '.join(_OWN[kind])}")
            continue
        if kind == "on" and not v["merge_y_m"] > v["from_y_m"]:
            chk.fail(f"{path}.merge_y_m", f"the merge must come after the ramp's start from_y_m={v['from_y_m']:g} "
                     f"(got {show_value(v['merge_y_m'])})")
            continue
        end = (v["merge_y_m"] if kind == "on" else v["diverge_y_m"]) + v["taper_m"]
        if length is not None and end > length:
            what = "merge_y_m + taper_m" if kind == "on" else "diverge_y_m + taper_m"
            chk.fail(f"{path}.{'merge_y_m' if kind == 'on' else 'diverge_y_m'}", f"the ramp is off the road: {what} = "
                     f"{end:g} m must be within road.length_m={length:g}")
            continue
        if v["target_x_m"] is not None and width is not None and not 0 < v["target_x_m"] < width:
            chk.fail(f"{path}.target_x_m", f"must be inside the road, in (0, road.width_m={width:g}) "
                     f"(got {show_value(v['target_x_m'])})")
            continue
        out.append(RampSpec(**v))
    return tuple(out)


def check_ramp_demand(sources: list[DemandSourceSpec], raw: Any, chk: Checker) -> None:
    """Each source's ``entry`` names an on-ramp, its ``exit`` an off-ramp (of ``road.ramps`` as written: a
    ramp with a problem of its own is reported once, there); a share needs an exit; a ramp entry takes no
    lateral slots (its cars enter on the lane's centre line)."""
    # (a raw entry's name may be any YAML value: only a text names a ramp; the others are reported as names)
    kinds = {r["name"]: r.get("kind") for r in (raw if isinstance(raw, list) else [])
             if isinstance(r, dict) and isinstance(r.get("name"), str)}
    for i, src in enumerate(sources):
        path = f"demand[{i}]"
        for key, kind in (("entry", "on"), ("exit", "off")):
            name = getattr(src, key)
            if name is not None and kinds.get(name) != kind:
                have = sorted(str(n) for n, k in kinds.items() if k == kind)  # (a raw name may be any YAML value)
                chk.fail(f"{path}.{key}", f"names no {kind}-ramp of road.ramps (got {name!r}; {kind}-ramps: "
                         + (", ".join(have) or "none") + ")")
        if (src.exit_share or 0) > 0 and src.exit is None:
            chk.fail(f"{path}.exit_share", "needs exit: the off-ramp (road.ramps[].name) its share of cars takes")
        if src.entry is not None and src.x_m is not None:
            chk.fail(f"{path}.x_m", "a ramp entry takes no lateral slots: its cars enter on the ramp lane's centre line")


def check_ramp_laws(specs: tuple[RampSpec, ...], x_model: str | None, g_x: float | None, chk: Checker) -> None:
    """Ramps steer cars by their x_f (as set_x_f does), which the consensus X law follows: the X law must be
    the consensus law, with a lateral gap g_m > 0 (x = g_x x_f)."""
    if not specs:
        return
    if x_model is not None and x_model != "consensus":
        chk.fail("laws.x.model", f"ramps steer cars through x_f, which only the consensus X law follows (got "
                 f"{x_model!r}); expected consensus, or no road.ramps")
    elif g_x is not None and not g_x > 0:
        chk.fail("laws.x.g_m", f"ramps steer cars to x = g_x x_f: needs g_m > 0 (got {show_value(g_x)})")
