"""Helpers shared by the command modules: exit codes, output checks, JSON, progress."""

from __future__ import annotations

import errno
import os
import stat
import sys
from enum import IntEnum
from pathlib import Path

from sandbox.io.atomic import write_atomic
from sandbox.io.files import own_stdio
from sandbox.io.jsonsafe import json_safe
from sandbox.io.viewer import MissingDependency

__all__ = ["EXIT_FAULT", "EXIT_INPUT", "EXIT_INTERRUPTED", "EXIT_IO", "EXIT_MISSING", "EXIT_OK", "Exit", "InputError",
           "MissingDependency", "OutputFailure", "Progress", "check_outputs", "json_safe", "os_message",
           "write_atomic", "writable"]


class Exit(IntEnum):
    """The exit codes of every command: the one rule, written once. ``laneless --help`` prints
    :meth:`rule`; docs/exit-codes.md explains each code with examples."""

    def __new__(cls, value: int, meaning: str):
        member = int.__new__(cls, value)
        member._value_ = value
        member.meaning = meaning
        return member

    OK = 0, "done"
    FAULT = 1, ("a numerical fault or a failed expectation (check: an expectation failed; sweep: a variant did "
                "not run)")
    INPUT = 2, ("bad input, nothing ran (also an input or output that is a folder, FIFO or socket, or an output "
                "equal to an input or another output)")
    IO = 3, ("an I/O failure (disk full, read-only target, device error, an output another laneless process is "
             "writing), the summary still written where it can be")
    MISSING = 4, ("a missing system dependency (no display for --spawn, no Vulkan driver for snapshot), nothing "
                  "written")
    INTERRUPTED = 130, "interrupted (Ctrl-C, SIGTERM)"

    @classmethod
    def rule(cls) -> str:
        """The rule in one paragraph, as ``laneless --help`` ends."""
        return "exit codes: " + "; ".join(f"{c.value} {c.meaning}" for c in cls)


#: The codes by their old names (every command module uses these).
EXIT_OK, EXIT_FAULT, EXIT_INPUT, EXIT_IO, EXIT_MISSING, EXIT_INTERRUPTED = (
    Exit.OK, Exit.FAULT, Exit.INPUT, Exit.IO, Exit.MISSING, Exit.INTERRUPTED)


class InputError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


class OutputFailure(Exception):
    """An input or output failed at the system level (disk full, read-only, device error): one line, exit code 3."""


#: errno values of a target the system will not let us write: an I/O failure (exit 3), not bad input.
_SYSTEM_ERRNOS = {errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG}


def os_message(exc: OSError, path=None) -> str:
    """An ``OSError`` as ``file: reason`` (the reason as the system words it; ``path`` when it names none)."""
    name = getattr(exc, "filename", None) or path
    return f"{name}: {exc.strerror or exc}" if name else str(exc.strerror or exc)


def _identity(path: Path) -> tuple:
    """What makes two paths one file: (device, inode) of an existing file, else its resolved path."""
    try:
        st = os.stat(path)
        return ("file", st.st_dev, st.st_ino)
    except OSError:
        return ("path", os.path.realpath(path))


def _label(path: Path, what: str, default_of: str | None) -> str:
    return f"{path} ({default_of})" if default_of else f"{what} {path}"


def writable(path: Path, what: str, *, inputs=(), default_of: str | None = None) -> None:
    """Fail (:class:`InputError`, exit 2) before a run when an output cannot be written or must not be.

    Refused: a folder, a FIFO or a socket (a FIFO would block until a reader comes; this process's own
    piped stdout is allowed), and a path that is one of ``inputs`` (it would be overwritten). A
    character device (``/dev/null``, ``/dev/stdout``) is allowed: its write errors are I/O failures
    (exit 3). ``what`` names the option; ``default_of`` says where the path came from when the user
    gave none (``"the default of --out"``), so that the message blames the right thing.
    """
    path = Path(path)
    label = _label(path, what, default_of)
    if "\x00" in str(path):
        raise InputError(f"{label}: a file name has no NUL byte; refused")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        _refuse(label, exc)
    if st is not None:
        mode = st.st_mode
        if stat.S_ISCHR(mode):
            return
        if stat.S_ISDIR(mode):
            raise InputError(f"{label}: is a folder (give a file name)")
        if stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
            if (st.st_dev, st.st_ino) in own_stdio():
                return
            kind = "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a socket"
            raise InputError(f"{label}: is {kind}; refused (writing to it would wait for a reader): "
                             "give a regular file, or a device such as /dev/null")
        for inp in inputs:
            if _identity(Path(inp)) == _identity(path):
                raise InputError(f"{label}: is the input {inp}; refused (it would be overwritten)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        existed = path.exists()
        with open(path, "ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as exc:
        _refuse(label, exc)


def _refuse(label: str, exc: OSError):
    """An output that cannot be written: a read-only or full target is an I/O failure (exit 3), a path
    that cannot be a file (a file where a folder should be, a name too long) bad input (exit 2)."""
    text = f"{label}: cannot be written ({exc.strerror or exc})"
    if exc.errno in _SYSTEM_ERRNOS:
        raise OutputFailure(text) from None
    raise InputError(text) from None


def check_outputs(outputs, inputs=()) -> None:
    """Every output writable (:func:`writable`) and no two of them one file, before anything runs.

    ``outputs``: ``(path, what)`` or ``(path, what, default_of)`` tuples; character devices may repeat.
    """
    seen: dict[tuple, str] = {}
    for out in outputs:
        path, what, default_of = (*out, None)[:3]
        path = Path(path)
        writable(path, what, inputs=inputs, default_of=default_of)
        try:
            if stat.S_ISCHR(os.stat(path).st_mode):
                continue
        except OSError:
            pass
        key = _identity(path)
        label = _label(path, what, default_of)
        if key in seen:
            raise InputError(f"{label}: is also {seen[key]}; refused (one would overwrite the other)")
        seen[key] = label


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
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.cars = cars
        self.unit = unit
        self.ticks_per_unit = ticks_per_unit
        self.approx = "~" if approximate else ""
        self.note = ""
        self.bar = None  # (tqdm is imported only for a bar that is drawn: about 8 ms of every start otherwise)
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True,
                            mininterval=0.5, delay=delay_s, smoothing=0.2)

    def rates(self) -> tuple[float, float] | None:
        """(ticks/s, car-steps/s) at tqdm's smoothed rate, or ``None`` before there is one."""
        if not self.enabled:
            return None
        fmt = self.bar.format_dict
        rate = fmt.get("rate")
        if not rate and fmt.get("elapsed", 0) > 0:  # before tqdm has a smoothed rate (a run that ends soon
            rate = fmt.get("n", 0) / fmt["elapsed"]  # after the bar appears): the mean rate so far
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
        if self.bar is not None:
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
