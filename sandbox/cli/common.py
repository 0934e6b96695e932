"""Helpers shared by the command modules."""

from __future__ import annotations

import math
import sys
from pathlib import Path

__all__ = ["EXIT_FAULT", "EXIT_INPUT", "EXIT_INTERRUPTED", "EXIT_OK", "InputError", "Progress", "json_safe",
           "writable"]

EXIT_OK, EXIT_FAULT, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class InputError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def writable(path: Path, what: str) -> None:
    """Fail before a run when an output cannot be written."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        existed = path.exists()
        with open(path, "ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot be written ({exc.strerror or exc})") from None


def json_safe(obj):
    """Replace non-finite floats by None so the JSON stays standard."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


class Progress:
    """The one progress display of ``run`` and ``sweep``: a tqdm bar on stderr, only on a terminal.

    It counts ``unit`` (ticks for a run, variants for a sweep) and shows, beside tqdm's own rate,
    the rate in ticks/s and car-steps/s: ``ticks_per_unit`` ticks of ``cars`` cars make one unit
    (``approximate``: marked ``~``, for a sweep whose variants differ in length or size).
    Quiet (draws nothing, costs nothing) when stderr is not a terminal; it appears after
    ``delay_s`` so short runs do not flash a bar.
    """

    def __init__(self, total: int, *, unit: str, desc: str, cars: int, ticks_per_unit: float = 1.0,
                 approximate: bool = False, enabled: bool | None = None, delay_s: float = 1.0):
        from tqdm import tqdm

        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.cars = cars
        self.unit = unit
        self.ticks_per_unit = ticks_per_unit
        self.approx = "~" if approximate else ""
        self.note = ""
        self.bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, disable=not self.enabled, leave=False,
                        dynamic_ncols=True, mininterval=0.5, delay=delay_s, smoothing=0.2)

    def rates(self) -> tuple[float, float] | None:
        """(ticks/s, car-steps/s) at tqdm's smoothed rate, or ``None`` before there is one."""
        rate = self.bar.format_dict.get("rate") if self.enabled else None
        if not rate or self.ticks_per_unit <= 0:
            return None
        ticks = rate * self.ticks_per_unit
        return ticks, ticks * self.cars

    def update_to(self, done: int, note: str = "") -> None:
        """Show ``done`` units finished (and a short ``note``, such as a count of failures)."""
        if not self.enabled:
            return
        self.note = note or self.note
        r = self.rates()
        a = self.approx
        postfix = [] if r is None else [f"{r[1]:,.0f} car-steps/s"] if self.unit == "tick" else [
            f"{a}{r[0]:,.0f} ticks/s", f"{a}{r[1]:,.0f} car-steps/s"]  # a run's tqdm rate is already in ticks/s
        postfix += [self.note] if self.note else []
        self.bar.set_postfix_str(", ".join(postfix), refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        """Clear the bar (a finished command prints its own summary)."""
        self.bar.close()


def fmt_time_s(t) -> str:
    """A time in seconds as the reports print it (? when unknown)."""
    return f"{t:g} s" if isinstance(t, (int, float)) else "?"


def assumption_lines(failed: dict) -> list[str]:
    """One line per failed assumption of a run summary's ``analysis.assumptions_failed``: which, from when
    (and the spans), how many episodes and ticks, which cars, and the last detail; whichever fields are present."""
    lines = []
    for name, f in failed.items():
        f = f if isinstance(f, dict) else {"detail": str(f)}
        parts = []
        if f.get("first_t_s") is not None:
            parts.append(f"from t = {fmt_time_s(f['first_t_s'])}")
        spans = f.get("spans")
        if spans:
            shown = ", ".join(f"{fmt_time_s(sp.get('from_s'))}.."
                              + (fmt_time_s(sp["to_s"]) if sp.get("to_s") is not None else "the end") for sp in spans[:5])
            parts.append(f"spans {shown}" + (f" and {len(spans) - 5} more" if len(spans) > 5 else ""))
        if f.get("episodes") is not None:
            parts.append(f"{f['episodes']} episode{'s' * (f['episodes'] != 1)}")
        if f.get("ticks") is not None:
            parts.append(f"{f['ticks']} tick{'s' * (f['ticks'] != 1)}")
        cars = f.get("cars")
        if cars:
            parts.append("cars " + ", ".join(map(str, cars[:10])) + (f" and {len(cars) - 10} more" if len(cars) > 10 else ""))
        detail = f.get("detail")
        lines.append(f"  {name}: {', '.join(parts) or 'failed'}" + (f": {detail}" if detail else ""))
    return lines
