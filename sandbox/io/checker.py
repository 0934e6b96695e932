"""A small validation library: collects located problems, one line each (``file:line: key: message``)."""

from __future__ import annotations

import math
from typing import Any

from sandbox.io.yaml_strict import Marks


class Absent(dict):
    """A mapping that is missing: reads of its keys report nothing more."""


class Checker:
    """Collects problems while reading typed values out of plain data."""

    def __init__(self, where: str, marks: Marks, set_keys: dict[str, str]):
        self.where = where
        self.marks = marks
        self.set_keys = set_keys
        self.problems: list[str] = []

    def fail(self, path: str, msg: str) -> None:
        if path in self.set_keys:
            problem = f"--set {path}={self.set_keys[path]}: {path}: {msg}"
        else:
            line = self.marks.line(path)
            loc = f"{self.where}:{line}" if line is not None else self.where
            problem = f"{loc}: {path}: {msg}"
        # A required key is reported by mapping() and again by number()/text(): once is enough.
        if problem not in self.problems:
            self.problems.append(problem)

    def mapping(self, data: Any, path: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> dict:
        if data is None:
            return Absent()
        if not isinstance(data, dict):
            self.fail(path or "(top level)", f"must be a mapping (got {show_value(data)})")
            return {}
        for key in data:
            if key not in allowed:
                sub = f"{path}.{key}" if path else str(key)
                self.fail(sub, f"unknown key (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in data:
                sub = f"{path}.{key}" if path else key
                self.fail(sub, "missing (required)")
        return data

    def number(
        self,
        data: dict,
        key: str,
        path: str,
        *,
        default: Any = ...,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        lt: float | None = None,
        integer: bool = False,
    ) -> Any:
        sub = f"{path}.{key}" if path else key
        if key not in data:
            if default is ... and not isinstance(data, Absent):
                self.fail(sub, "missing (required)")
                return None
            return None if default is ... else default
        value = data[key]
        kind = "a whole number" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(sub, f"must be {kind} (got {show_value(value)})")
            return None
        if integer and not float(value).is_integer():
            self.fail(sub, f"must be {kind} (got {show_value(value)})")
            return None
        if not math.isfinite(value):
            self.fail(sub, f"must be finite (got {show_value(value)})")
            return None
        for bound, op, ok in (
            (gt, ">", lambda v, b: v > b),
            (ge, ">=", lambda v, b: v >= b),
            (lt, "<", lambda v, b: v < b),
            (le, "<=", lambda v, b: v <= b),
        ):
            if bound is not None and not ok(value, bound):
                self.fail(sub, f"must be {op} {fmt_number(bound)} (got {show_value(value)})")
                return None
        return int(value) if integer else float(value) + 0.0  # + 0.0: no -0.0

    def choice(self, data: dict, key: str, path: str, options: tuple[str, ...], default: str) -> str | None:
        sub = f"{path}.{key}" if path else key
        value = data.get(key, default)
        if value not in options:
            self.fail(sub, f"must be one of {', '.join(options)} (got {show_value(value)})")
            return None
        return value

    def text(self, data: dict, key: str, path: str, default: Any = ...) -> str | None:
        sub = f"{path}.{key}" if path else key
        if key not in data:
            if default is ...:
                self.fail(sub, "missing (required)")
                return None
            return default
        value = data[key]
        if not isinstance(value, str) or not value.strip():
            self.fail(sub, f"must be a non-empty string (got {show_value(value)})")
            return None
        return value


def fmt_number(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else repr(float(v))


def show_value(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if value is None:
        return "nothing"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


