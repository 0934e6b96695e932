"""Expectations of a scenario (its ``expect:`` key) checked against a run summary.

Pure: it reads the plain summary dict of :meth:`sandbox.run.tick.RunOutcome.summary`
(with the ``contacts`` section of :class:`sandbox.run.guards.ContactGuard`) and the
scenario's :class:`sandbox.spec.scenario.ExpectSpec`; it runs nothing and prints
nothing (``laneless check`` does both).

What each key measures (the bound's side is in ``scenario.EXPECT_BOUNDS``):

=========================  ====================================================
``status``                 how the run ended: completed, or fault
``collisions``             contacts that began (all kinds, or per kind)
``cars_off_road``          distinct cars that left the road
``cars_without_head``      cars that entered an open road with no path to a head
                           (the summary's ``analysis.entry``)
``min_gap_m``              smallest car-to-car body gap over the run (lower bound)
``min_wall_gap_m``         smallest car-to-wall-face gap over the run (lower bound)
``min_ttc_s``              smallest 2D time-to-collision over the run (lower
                           bound; no conflict at all: infinite, which passes)
``max_penetration_m``      deepest contact penetration over the run (upper bound)
``max_impulse_Ns``         largest contact impulse over the run (upper bound)
``max_*_error_m``, ...     theory errors at the last tick (upper bounds)
``string_gain_error``      measured growth per level against the predicted peak
                           gain ``||T||_inf`` (sampled), relative (upper bound)
``noise_spread_error``     measured steady spread against the linear
                           prediction, relative, the worse axis (upper bound)
=========================  ====================================================
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:  # pragma: no cover
    from sandbox.spec.scenario import Bound, ExpectSpec

__all__ = ["Result", "describe", "evaluate", "implicit", "measure"]


class Result(NamedTuple):
    """One expectation checked: what, the bound as text, the measured value, and whether it held."""

    key: str
    bound: str
    measured: Any
    passed: bool


def _fmt(v: Any) -> str:
    if isinstance(v, float) and math.isfinite(v) and not float(v).is_integer():
        return f"{v:.4g}"
    if isinstance(v, float) and float(v).is_integer():
        return str(int(v))
    return str(v)


def describe(b: Bound) -> str:
    """The bound as text: ``collisions.total == 0``, ``min_gap_m >= 0.5``, ``cars_off_road in [1, 3]``."""
    if b.lo is not None and b.hi is not None:
        return f"{b.key} == {_fmt(b.lo)}" if b.lo == b.hi else f"{b.key} in [{_fmt(b.lo)}, {_fmt(b.hi)}]"
    if b.lo is not None:
        return f"{b.key} >= {_fmt(b.lo)}"
    return f"{b.key} <= {_fmt(b.hi)}"


def measure(key: str, summary: dict) -> Any:
    """The value a bound's key names, read from a run summary (None when not measured)."""
    contacts = summary.get("contacts") or {}
    if key.startswith("collisions."):
        begun = contacts.get("begun")
        if begun is None:  # no guard: fall back on the loop's own counts
            col = summary.get("collisions") or {}
            begun = {**col, "total": sum(col.values())} if col else {}
        return begun.get(key.split(".", 1)[1])
    if key == "cars_off_road":
        off = contacts.get("cars_off_road")
        return None if off is None else len(off)
    if key == "cars_without_head":  # the open road's live theory (sandbox.run.open_observers.OpenTheoryMonitor)
        entry = (summary.get("analysis") or {}).get("entry") or {}
        return entry.get("without_path_to_head")
    if key in ("min_gap_m", "min_wall_gap_m", "max_penetration_m", "max_impulse_Ns"):
        return contacts.get(key)
    if key.startswith("detectors."):  # detectors.<name>.<figure> (the summary's whole-run figure)
        _, name, figure = key.split(".", 2)
        return ((summary.get("detectors") or {}).get(name) or {}).get(figure)
    if key.startswith("ring."):  # ring.<figure> (a ring's summary section, sandbox.run.ring_observer)
        return (summary.get("ring") or {}).get(key.split(".", 1)[1])
    if key == "min_ttc_s":
        section = summary.get("near_misses")
        if section is None:
            return None
        value = section.get("min_ttc_s")
        return math.inf if value is None else value  # JSON writes an infinite TTC (no conflict) as null
    if key == "string_gain_error":
        return _string_gain_error(summary.get("string_stability") or {})
    if key == "noise_spread_error":
        return _noise_spread_error(summary.get("noise") or {})
    return (summary.get("theory") or {}).get(key)


def _string_gain_error(section: dict) -> float | None:
    """``|measured geometric-mean ratio per level / predicted sampled peak gain - 1|`` (None: not measured)."""
    measured = (section.get("measured") or {}).get("geometric_mean_ratio")
    peak = ((section.get("predicted") or {}).get("peak_gain_per_level") or {}).get("sampled")
    if measured is None or not peak:
        return None
    return abs(measured / peak - 1.0)


def _noise_spread_error(section: dict) -> float | None:
    """The worse axis's ``|measured std / predicted std - 1|`` (None: no samples or no prediction)."""
    errs = [abs(a["measured_std_m"] / a["predicted_std_m"] - 1.0)
            for a in (section.get("axes") or {}).values()
            if a.get("measured_std_m") is not None and a.get("predicted_std_m")]
    return max(errs) if errs else None


def implicit() -> ExpectSpec:
    """What a scenario without ``expect:`` is held to: the run completes."""
    from sandbox.spec.scenario import ExpectSpec

    return ExpectSpec()


def evaluate(spec: ExpectSpec, summary: dict) -> list[Result]:
    """Check every expectation of ``spec`` on ``summary``; the status comes first."""
    status = summary.get("status")
    out = [Result("status", f"status == {spec.status}", f"{status}" + (f" ({summary.get('message')})"
                                                                       if status != "completed" else ""),
                  status == spec.status)]
    for b in spec.bounds:
        v = measure(b.key, summary)
        if v is None:
            out.append(Result(b.key, describe(b), "not measured", False))
            continue
        v = float(v)
        ok = not math.isnan(v) and (b.lo is None or v >= b.lo) and (b.hi is None or v <= b.hi)
        out.append(Result(b.key, describe(b), int(v) if b.integer and math.isfinite(v) else v, ok))
    return out
