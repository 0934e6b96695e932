"""Run summaries as standard JSON: the one conversion every writer of a summary uses.

``laneless run --summary``, the summary stored in a recording and a sweep variant's summary go
through :func:`json_safe`, so that they compare equal and read as the numbers they mean.
"""

from __future__ import annotations

import math

__all__ = ["json_safe"]

#: Significant digits of a float that is a short decimal plus rounding noise (``30.200000000000003``).
_DIGITS = 12
#: How close (in units in the last place) such a float lies to its short decimal.
_NOISE_ULPS = 16


def _meant(x: float) -> float:
    """``x`` as the decimal it means when it lies within float noise of a 12-digit decimal, else ``x`` exactly."""
    r = float(f"{x:.{_DIGITS}g}")
    return r if abs(r - x) <= _NOISE_ULPS * math.ulp(x) else x


def json_safe(obj, exact: tuple[str, ...] = ("final",), _exact: bool = False):
    """Plain data for standard JSON: non-finite floats become None, and a float that is a short decimal
    plus accumulated rounding noise (a time ``tick * dt``: ``30.200000000000003``) is written as that
    decimal (``30.2``). Other floats, and every float under a key in ``exact`` (the final state, which
    tests compare bit for bit), are kept exactly."""
    if isinstance(obj, float):
        if not math.isfinite(obj):
            return None
        return obj if _exact else _meant(obj)
    if isinstance(obj, dict):
        return {k: json_safe(v, exact, _exact or k in exact) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v, exact, _exact) for v in obj]
    return obj
