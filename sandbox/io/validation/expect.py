"""``expect:``: what ``laneless check`` asserts about a run (its end status and bounds on what it measured)."""

from __future__ import annotations

from typing import Any

from sandbox.io.checker import Checker, is_finite_number, show_value
from sandbox.io.schema import COUNT_RANGE, EXPECT, EXPECT_DETECTOR, EXPECT_NUMBERS, EXPECT_QUICK, EXPECT_RING
from sandbox.spec.scenario import CONTACT_KINDS, EXPECT_BOUNDS, Bound, ExpectSpec

__all__ = ["expect"]


def _count_bound(value: Any, key: str, path: str, chk: Checker) -> Bound | None:
    """A count: a whole number (exactly that many) or ``{min: a, max: b}`` (inclusive, either optional)."""
    if isinstance(value, dict) and value and set(value) <= set(COUNT_RANGE.names):
        lo = chk.value(value, COUNT_RANGE, "min", path)
        hi = chk.value(value, COUNT_RANGE, "max", path)
        if lo is not None and hi is not None and lo > hi:
            chk.fail(f"{path}.min", f"must be <= {path}.max={hi} (got {lo})")
            return None
        if ("min" in value and lo is None) or ("max" in value and hi is None):
            return None
        return Bound(key=key, lo=lo, hi=hi, integer=True)
    if isinstance(value, dict):
        chk.fail(path, f"must be a whole number or a mapping with min and/or max (got {show_value(value)})")
        return None
    if not is_finite_number(value) or not float(value).is_integer() or not 0 <= value < 2**63:
        chk.fail(path, f"must be a whole number >= 0 or a mapping with min and/or max (got {show_value(value)})")
        return None
    return Bound(key=key, lo=int(value), hi=int(value), integer=True)


#: ``expect.detectors.<name>`` key -> (the summary figure it bounds, "lower" or "upper").
DETECTOR_BOUNDS = {"min_flow_veh_per_h": ("flow_veh_per_h", "lower"), "max_flow_veh_per_h": ("flow_veh_per_h", "upper"),
                   "min_mean_speed_mps": ("mean_speed_mps", "lower")}


def _detector_bounds(raw: Any, path: str, chk: Checker) -> list[Bound]:
    """``expect.detectors``: per detector name, bounds on its whole-run figures (``detectors.<name>.<figure>``);
    that the names are the scenario's detectors is checked once the detectors are read."""
    if not isinstance(raw, dict) or not raw:
        chk.fail(path, f"must be a mapping of detector names to bounds (got {show_value(raw)})")
        return []
    out = []
    for name, sub in raw.items():
        d = chk.keys(sub, f"{path}.{name}", EXPECT_DETECTOR)
        if not isinstance(sub, dict):
            continue
        for key, (figure, side) in DETECTOR_BOUNDS.items():
            if key in d:
                v = chk.number(d, key, f"{path}.{name}", **EXPECT_DETECTOR[key].bounds)
                if v is not None:
                    out.append(Bound(key=f"detectors.{name}.{figure}", lo=v if side == "lower" else None,
                                     hi=v if side == "upper" else None))
    return out


def _ring_bounds(raw: Any, path: str, chk: Checker) -> list[Bound]:
    """``expect.ring``: per figure of a ring's summary, ``{min, max}`` (``ring.<figure>``)."""
    r = chk.keys(raw, path, EXPECT_RING)
    if not isinstance(raw, dict):
        return []
    out = []
    for fig, spec in EXPECT_RING.fields.items():
        if fig not in r:
            continue
        sub = chk.keys(r[fig], f"{path}.{fig}", spec)
        if not isinstance(r[fig], dict):
            continue
        lo = chk.value(sub, spec, "min", f"{path}.{fig}")
        hi = chk.value(sub, spec, "max", f"{path}.{fig}")
        if lo is not None and hi is not None and lo > hi:
            chk.fail(f"{path}.{fig}.min", f"must be <= {path}.{fig}.max={hi} (got {lo})")
            continue
        if lo is not None or hi is not None:
            out.append(Bound(key=f"ring.{fig}", lo=lo, hi=hi))
    return out


def expect(raw: Any, chk: Checker, duration_s: float | None, path: str = "expect") -> ExpectSpec | None:
    quick = path == "expect.quick"
    spec = EXPECT_QUICK if quick else EXPECT
    if not isinstance(raw, dict):
        chk.fail(path, f"must be a mapping of expectations (got {show_value(raw)})")
        return None
    e = chk.keys(raw, path, spec)
    status = chk.value(e, spec, "status", path)
    bounds: list[Bound] = []
    if "collisions" in e:
        value, sub = e["collisions"], f"{path}.collisions"
        if isinstance(value, dict) and value and not set(value) <= set(COUNT_RANGE.names):
            for kind in value:
                if kind not in CONTACT_KINDS:
                    chk.fail(f"{sub}.{kind}", f"unknown contact kind (allowed: {', '.join(CONTACT_KINDS)}, "
                             "or min/max for the total)")
                else:
                    b = _count_bound(value[kind], f"collisions.{kind}", f"{sub}.{kind}", chk)
                    bounds.append(b) if b else None
        else:
            b = _count_bound(value, "collisions.total", sub, chk)
            bounds.append(b) if b else None
    if "cars_off_road" in e:
        b = _count_bound(e["cars_off_road"], "cars_off_road", f"{path}.cars_off_road", chk)
        bounds.append(b) if b else None
    if "cars_without_head" in e:
        b = _count_bound(e["cars_without_head"], "cars_without_head", f"{path}.cars_without_head", chk)
        bounds.append(b) if b else None
    for key, (side, _what) in EXPECT_BOUNDS.items():
        if key not in e:
            continue
        v = chk.number(e, key, path, **EXPECT_NUMBERS[key].bounds)
        if v is not None:
            bounds.append(Bound(key=key, lo=v, hi=None) if side == "lower" else Bound(key=key, lo=None, hi=v))
    if "detectors" in e:
        bounds += _detector_bounds(e["detectors"], f"{path}.detectors", chk)
    if "ring" in e:
        bounds += _ring_bounds(e["ring"], f"{path}.ring", chk)
    dur = None
    if quick:
        # Longer than time.duration_s (say after --duration) just runs the whole scenario.
        dur = chk.value(e, spec, "duration_s", path)
    sub_quick = None
    if not quick and "quick" in e:
        sub_quick = expect(e["quick"], chk, duration_s, "expect.quick")
    return ExpectSpec(status=status or "completed", bounds=tuple(bounds), duration_s=dur, quick=sub_quick)
