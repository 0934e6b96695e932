"""``--set KEY.PATH=VALUE``: overrides applied to a file's plain data before it is validated."""

from __future__ import annotations

import re
from typing import Any

from sandbox.io.yaml_strict import parse_value
from sandbox.spec.scenario import ScenarioError

__all__ = ["apply_overrides"]


def _check_key(path: str, raw: str) -> None:
    if not path:
        raise ScenarioError([f"--set {path}={raw}: no key before '=' (expected KEY.PATH=VALUE, for example "
                             "laws.y.b=0.8)"])
    if not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", k) for k in path.split(".")):
        raise ScenarioError([f"--set {path}={raw}: expected KEY.PATH=VALUE with a dotted key path"])


def _apply_override(data: dict, path: str, raw: str, where: str) -> None:
    value = parse_value(raw, f"--set {path}={raw}")
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        nxt = node.get(key) if isinstance(node, dict) else None
        if nxt is None:
            nxt = {}
            node[key] = nxt
        if not isinstance(nxt, dict):
            raise ScenarioError([f"--set {path}={raw}: {key} in {where} is not a mapping"])
        node = nxt
    node[keys[-1]] = value


def apply_overrides(data: Any, overrides: list[str] | tuple, where: str) -> tuple[dict[str, str], tuple]:
    """Apply ``KEY=VALUE`` strings to ``data`` in place (when it is a mapping).

    Returns the raw value per key (so a problem names the ``--set`` that caused it) and the
    (key, raw value) pairs in order, as the Scenario keeps them.
    """
    set_keys: dict[str, str] = {}
    pairs = []
    for item in overrides:
        if "=" not in item:
            raise ScenarioError([f"--set {item}: expected KEY=VALUE (for example laws.y.b=0.8)"])
        key, raw = item.split("=", 1)
        key = key.strip()
        _check_key(key, raw)
        if isinstance(data, dict):
            _apply_override(data, key, raw, where)
        set_keys[key] = raw
        pairs.append((key, raw))
    return set_keys, tuple(pairs)
