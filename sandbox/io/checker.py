"""A small validation library: a vocabulary to describe a file's keys, and a checker that reads plain
data through such a description and collects located problems, one line each (``file:line: key: message``).

The same description gives the JSON Schema of the file (:meth:`Keys.json`), so the validator and
the schema cannot drift apart: key names, types, bounds, enums and defaults are written once.
"""

from __future__ import annotations

import difflib
import math
import sys
from dataclasses import dataclass, field
from typing import Any

from sandbox.io.yaml_strict import Marks

__all__ = [
    "Absent", "AnyOf", "Checker", "Choice", "Const", "Flag", "Keys", "ListOf", "Num", "Tagged", "Text",
    "Tuple", "cut_key", "describe_value", "did_you_mean", "fmt_number", "is_finite_number", "show_value",
]


def is_finite_number(value: Any) -> bool:
    """True for an int or float that is finite; False for bools, strings, None, inf and NaN."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if isinstance(value, int):  # an int too large for a float (10**400) is not finite as a float (no OverflowError)
        return -sys.float_info.max <= value <= sys.float_info.max
    return math.isfinite(value)


# --------------------------------------------------------------------------
# The description vocabulary (each node knows its JSON Schema)
# --------------------------------------------------------------------------

#: ``default=REQUIRED``: the key must be given.
REQUIRED: Any = ...


def _doc(schema: dict, doc: str) -> dict:
    return {"description": doc, **schema} if doc else schema


@dataclass(frozen=True)
class Num:
    """A finite number (``integer``: a whole number), with optional bounds."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    integer: bool = False
    default: Any = REQUIRED
    doc: str = ""

    @property
    def bounds(self) -> dict:
        return {"gt": self.gt, "ge": self.ge, "lt": self.lt, "le": self.le, "integer": self.integer}

    def json(self) -> dict:
        s: dict = {"type": "integer" if self.integer else "number"}
        for name, key in (("gt", "exclusiveMinimum"), ("ge", "minimum"), ("lt", "exclusiveMaximum"),
                          ("le", "maximum")):
            if getattr(self, name) is not None:
                s[key] = _json_number(getattr(self, name))
        if self.default not in (REQUIRED, None):
            s["default"] = self.default
        return _doc(s, self.doc)


def _json_number(v: float) -> int | float:
    return int(v) if float(v).is_integer() else float(v)


@dataclass(frozen=True)
class Choice:
    """One of a few strings."""

    options: tuple[str, ...]
    default: Any = REQUIRED
    doc: str = ""

    def json(self) -> dict:
        s: dict = {"enum": list(self.options)}
        if self.default is not REQUIRED:
            s["default"] = self.default
        return _doc(s, self.doc)


@dataclass(frozen=True)
class Const:
    """Exactly this string (the tag of a tagged union)."""

    value: str
    doc: str = ""

    def json(self) -> dict:
        return _doc({"const": self.value}, self.doc)


@dataclass(frozen=True)
class Text:
    """A string (``nonempty``: with something other than blanks; ``pattern``: a full match)."""

    default: Any = REQUIRED
    pattern: str | None = None
    nonempty: bool = True
    doc: str = ""

    def json(self) -> dict:
        s: dict = {"type": "string"}
        if self.pattern is not None:
            s["pattern"] = self.pattern
        elif self.nonempty:
            s["pattern"] = r"\S"
        if self.default not in (REQUIRED, None):
            s["default"] = self.default
        return _doc(s, self.doc)


@dataclass(frozen=True)
class Flag:
    """true or false."""

    default: bool = False
    doc: str = ""

    def json(self) -> dict:
        return _doc({"type": "boolean", "default": self.default}, self.doc)


@dataclass(frozen=True)
class ListOf:
    item: Node
    min_items: int = 0
    max_items: int | None = None
    unique: bool = False
    doc: str = ""

    def json(self) -> dict:
        s: dict = {"type": "array", "items": self.item.json()}
        if self.min_items:
            s["minItems"] = self.min_items
        if self.max_items is not None:
            s["maxItems"] = self.max_items
        if self.unique:
            s["uniqueItems"] = True
        return _doc(s, self.doc)


@dataclass(frozen=True)
class Tuple:
    """A short list whose items each have their own type; the last ``len(items) - min_items`` are optional."""

    items: tuple[Node, ...]
    min_items: int
    doc: str = ""

    def json(self) -> dict:
        return _doc({"type": "array", "prefixItems": [i.json() for i in self.items], "items": False,
                     "minItems": self.min_items, "maxItems": len(self.items)}, self.doc)


@dataclass(frozen=True)
class AnyOf:
    options: tuple[Node, ...]
    doc: str = ""

    def json(self) -> dict:
        return _doc({"anyOf": [o.json() for o in self.options]}, self.doc)


@dataclass(frozen=True)
class Keys:
    """A mapping of known keys (any other key is an error), in the order messages list them.

    ``required`` are the keys :meth:`Checker.mapping` reports as missing; the JSON Schema also
    requires every scalar without a default and the keys in ``also_required`` (whose absence the
    validator reports in words of its own). ``extra`` adds JSON Schema keywords (cross-key rules).
    """

    fields: dict[str, Node]
    required: tuple[str, ...] = ()
    also_required: tuple[str, ...] = ()
    min_keys: int = 0
    extra: dict = field(default_factory=dict)
    doc: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.fields)

    def __getitem__(self, key: str) -> Node:
        return self.fields[key]

    def json(self) -> dict:
        need = list(self.required)
        for key, node in self.fields.items():
            if ((isinstance(node, (Num, Text, Choice)) and node.default is REQUIRED) or isinstance(node, Const)
                    or key in self.also_required) and key not in need:
                need.append(key)
        s: dict = {"type": "object", "properties": {k: v.json() for k, v in self.fields.items()},
                   "additionalProperties": False}
        if need:
            s["required"] = need
        if self.min_keys:
            s["minProperties"] = self.min_keys
        return _doc({**s, **self.extra}, self.doc)


@dataclass(frozen=True)
class Tagged:
    """A tagged union: a mapping whose ``tag`` key picks one of ``variants`` (each a :class:`Keys`)."""

    tag: str
    variants: dict[str, Keys]
    doc: str = ""

    def json(self) -> dict:
        # No "type"/"additionalProperties" here: each variant closes its own keys (and requires the tag).
        return _doc({"oneOf": [v.json() for v in self.variants.values()]}, self.doc)


Node = Num | Choice | Const | Text | Flag | ListOf | Tuple | AnyOf | Keys | Tagged


# --------------------------------------------------------------------------
# The checker
# --------------------------------------------------------------------------


class Absent(dict):
    """A mapping that is missing: reads of its keys report nothing more."""


class Checker:
    """Collects problems while reading typed values out of plain data."""

    def __init__(self, where: str, marks: Marks, set_keys: dict[str, str], kind: str = "scenario", *,
                 check_installed: bool = True):
        self.where = where
        self.marks = marks
        self.set_keys = set_keys
        self.kind = kind
        """What the file should be ("scenario", "sweep"), for the message of a file that is none."""
        self.foreign = False
        """The file's top level has none of the allowed keys: its one problem says so, the rest is not checked."""
        # Whether what a run needs installed (a law's module or entry point) is checked to be (False: a
        # recording's scenario read back, perhaps on another machine).
        self.check_installed = check_installed
        self.problems: list[str] = []
        self.warnings: list[str] = []

    def _where(self, path: str) -> str:
        """``file:line`` of ``path`` (``file`` when it has no line), or ``--set path=value``."""
        # The key a --set gave, or a key inside the value it gave (the most specific --set).
        given = [k for k in self.set_keys if path == k or path.startswith((f"{k}.", f"{k}["))]
        if given:
            key = max(given, key=len)
            return f"--set {key}={self.set_keys[key]}"
        line = self.marks.line(path)
        return f"{self.where}:{line}" if line is not None else self.where

    def fail(self, path: str, msg: str, *, shown: str | None = None) -> None:
        """A located problem; ``shown``: how the message writes ``path`` (an unknown key cut short)."""
        problem = f"{self._where(path)}: {path if shown is None else shown}: {msg}"
        # A required key is reported by mapping() and again by number()/text(): once is enough.
        if problem not in self.problems:
            self.problems.append(problem)

    def warn(self, path: str, msg: str) -> None:
        """A located warning (``file:line: warning: key.path: message``): the file still runs."""
        text = f"{self._where(path)}: warning: {path}: {msg}"
        if text not in self.warnings:
            self.warnings.append(text)

    def mapping(self, data: Any, path: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> dict:
        if data is None:
            return Absent()
        if not isinstance(data, dict):
            # The top level of a file that is not a mapping may be any file at all: never echo it.
            got = show_value(data) if path else describe_value(data)
            self.fail(path or "(top level)", f"must be a mapping (got {got})")
            return {}
        if not path and data and not any(key in allowed for key in data):
            # Not this kind of file at all (/etc/shadow's lines read as keys): say so without echoing any of it.
            self.fail("(top level)", f"not a {self.kind} file: none of its {len(data)} top-level keys is one "
                      f"(expected keys such as {', '.join(allowed[:5])})")
            self.foreign = True
            return {}
        for key in data:
            if key not in allowed:
                sub = f"{path}.{key}" if path else str(key)
                shown = f"{path}.{cut_key(key)}" if path else cut_key(key)
                self.fail(sub, f"unknown key (allowed: {', '.join(allowed)}){did_you_mean(key, allowed)}", shown=shown)
        for key in required:
            if data.get(key) is None:  # a required key given as null (``laws: ~``) is as missing
                sub = f"{path}.{key}" if path else key
                self.fail(sub, "missing (required)" if key not in data else "missing (required; got null)")
        return data

    def keys(self, data: Any, path: str, spec: Keys) -> dict:
        """:meth:`mapping` with the allowed and required keys of ``spec``."""
        return self.mapping(data, path, spec.names, spec.required)

    def value(self, data: dict, spec: Keys, key: str, path: str, **override: Any) -> Any:
        """Read ``key`` as ``spec`` describes it (``override``: a default known only at load time)."""
        node = spec[key]
        if isinstance(node, Num):
            return self.number(data, key, path, **{"default": node.default, **node.bounds, **override})
        if isinstance(node, Choice):
            return self.choice(data, key, path, node.options, override.get("default", node.default))
        if isinstance(node, Text):
            return self.text(data, key, path, override.get("default", node.default))
        raise TypeError(f"{path}.{key}: {type(node).__name__} is read by its own function")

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
        if not is_finite_number(value):  # first: float() of an int past the largest float overflows
            self.fail(sub, f"must be finite (got {show_value(value)})")
            return None
        if integer and not float(value).is_integer():
            self.fail(sub, f"must be {kind} (got {show_value(value)})")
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
        if "\x00" in value:  # no name, label or path has one (the system refuses it in a path)
            self.fail(sub, f"must not contain a NUL byte (got {show_value(value)})")
            return None
        return value


def fmt_number(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else repr(float(v))


#: The most characters of an unknown key a message shows (the key of a file that is not a scenario may be
#: a line of anything, a password hash included).
KEY_SHOWN_MAX = 40


def cut_key(key: Any) -> str:
    """An unknown key as a message shows it: at most :data:`KEY_SHOWN_MAX` characters, control characters escaped."""
    text = str(key)
    text = text.encode("unicode_escape").decode("ascii") if not text.isprintable() else text
    return text if len(text) <= KEY_SHOWN_MAX else text[: KEY_SHOWN_MAX - 3] + "..."


def did_you_mean(key: Any, allowed: tuple[str, ...]) -> str:
    """``; did you mean formation?`` for a misspelt key (the closest allowed name), else ''."""
    if not isinstance(key, str):
        return ""
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def describe_value(value: Any) -> str:
    """What a value is, without its contents (for the top level of a file that may be anything)."""
    if isinstance(value, str):
        return f"a text of {len(value)} characters"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    return show_value(value)


def show_value(value: Any) -> str:
    if isinstance(value, str):
        text = repr(value)
        return text if len(text) <= 60 else text[:56] + "...'"
    if value is None:
        return "nothing"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


