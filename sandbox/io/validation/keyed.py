"""Read a section of a scenario file through its description (:mod:`sandbox.io.schema`), key by key.

:func:`read_keys` walks a :class:`~sandbox.io.checker.Keys` description in its order and reads every
scalar key (a number, a choice, a text) as the description says, and every nested mapping the same
way; what the description cannot read alone (a wall line, an ``anyOf``, a named map, a flag) is left
to the caller, or to a reader of its own passed as ``custom``. The result maps each key to its value,
so a spec record is built from it by keyword (``SensingSpec(**values)``): a new scalar key in the
description is read and passed on with no change here or in the section's validator.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from sandbox.io.checker import Checker, Choice, Keys, Num, Text

__all__ = ["FIELD_OF_KEY", "fields", "named_entries", "read_keys"]

#: A key whose spec field has another name (``class`` is a Python keyword); every other key is its field's name.
FIELD_OF_KEY = {"class": "vehicle_class"}


def read_keys(chk: Checker, data: dict, keys: Keys, path: str, *,
              custom: dict[str, Callable[[dict, str], Any]] | None = None,
              then: dict[str, Callable[[Any], Any]] | None = None,
              skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """The keys of ``keys`` read from ``data`` (already checked by :meth:`Checker.keys`) in the description's
    order: ``{key: value}`` (None where a problem was reported, into ``chk``).

    ``custom[key](data, path)`` reads a key its own way; ``then[key](value)`` checks or converts a value
    right after it is read (its problems then come in the same place); ``skip`` keys are left out. A nested
    :class:`Keys` is checked for unknown keys and read the same way (into a dict of its own); any other kind
    of node is left to the caller.
    """
    custom = custom or {}
    then = then or {}
    out: dict[str, Any] = {}
    for key, node in keys.fields.items():
        if key in skip:
            continue
        sub = f"{path}.{key}" if path else key
        if key in custom:
            value = custom[key](data, path)
        elif isinstance(node, (Num, Choice, Text)):
            value = chk.value(data, keys, key, path)
        elif isinstance(node, Keys):
            value = read_keys(chk, chk.keys(data.get(key), sub, node), node, sub)
        else:
            continue
        out[key] = then[key](value) if key in then else value
    return out


def fields(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` (by key) renamed to the spec record's field names (:data:`FIELD_OF_KEY`)."""
    return {FIELD_OF_KEY.get(key, key): value for key, value in values.items()}


def named_entries(chk: Checker, raw: list, section: str, keys: Keys, required: tuple[str, ...],
                  what: str) -> Iterator[tuple[str, dict, dict[str, Any]]]:
    """``(path, entry, values)`` of each entry of the list ``raw`` (``section[i]``) read through ``keys``: entries
    that are not mappings, miss one of ``required`` or repeat another's ``name`` are reported (the name as
    ``another <what> is named ...``) and skipped."""
    seen: set = set()
    for i, item in enumerate(raw):
        path = f"{section}[{i}]"
        d = chk.keys(item, path, keys)
        if not isinstance(item, dict):
            continue
        v = read_keys(chk, d, keys, path)
        if any(v[k] is None for k in required):
            continue
        if v["name"] in seen:
            chk.fail(f"{path}.name", f"another {what} is named {v['name']!r}; names must be unique")
            continue
        seen.add(v["name"])
        yield path, item, v
