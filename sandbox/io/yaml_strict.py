"""A strict YAML 1.2 loader with line marks (the only module that imports yaml)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from sandbox.spec.scenario import ScenarioError


class StrictLoader(yaml.SafeLoader):
    """Safe loader that refuses duplicate keys and reads 1e3 as a float."""


_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+][0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
StrictLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
# YAML 1.2 booleans only: "no", "yes", "on", "off" stay strings.
_BOOL_12 = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
for _k in list(StrictLoader.yaml_implicit_resolvers):
    StrictLoader.yaml_implicit_resolvers[_k] = [
        (t, rx) for t, rx in StrictLoader.yaml_implicit_resolvers[_k] if t != "tag:yaml.org,2002:bool"
    ]
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:bool", _BOOL_12, list("tTfF"))


class Marks:
    """Line numbers of every key path in a composed YAML document."""

    def __init__(self) -> None:
        self.lines: dict[str, int] = {}
        self._walked: set[int] = set()
        self._active: set[int] = set()

    def walk(self, node: yaml.Node, path: str, problems: list[str], where: str) -> None:
        self.lines.setdefault(path, node.start_mark.line + 1)
        if id(node) in self._active:
            raise ScenarioError([f"{where}:{node.start_mark.line + 1}: {path or '(top level)'}: "
                                 "a YAML alias inside its own anchor (the value would contain itself)"])
        if id(node) in self._walked:  # an alias of a node seen before: walk it once, not once per use
            return
        self._walked.add(id(node))
        self._active.add(id(node))
        try:
            self._walk_children(node, path, problems, where)
        finally:
            self._active.discard(id(node))

    def _walk_children(self, node: yaml.Node, path: str, problems: list[str], where: str) -> None:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for knode, vnode in node.value:
                key = knode.value if isinstance(knode, yaml.ScalarNode) else f"<{knode.id} key>"
                line = knode.start_mark.line + 1
                sub = f"{path}.{key}" if path else str(key)
                if key in seen:
                    problems.append(
                        f"{where}:{line}: {sub}: duplicate key (first given on line {seen[key]})"
                    )
                seen[key] = line
                self.lines[sub] = line
                self.walk(vnode, sub, problems, where)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self.walk(item, f"{path}[{i}]", problems, where)

    def line(self, path: str) -> int | None:
        while path:
            if path in self.lines:
                return self.lines[path]
            path = re.sub(r"(\[\d+\]|\.[^.\[\]]+)$", "", path) if re.search(r"[.\[]", path) else ""
        return None


def load_yaml(text: str, where: str) -> tuple[Any, Marks]:
    marks = Marks()
    try:
        loader = StrictLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                raise ScenarioError([f"{where}: the file is empty (expected a mapping of scenario keys)"])
            problems: list[str] = []
            marks.walk(node, "", problems, where)
            if problems:
                raise ScenarioError(problems)
            data = loader.construct_document(node)
        finally:
            loader.dispose()
    except RecursionError:
        raise ScenarioError([f"{where}: nested too deeply to be a scenario"]) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError([f"{where}{line}: not valid YAML: {problem}"]) from None
    return data, marks


def parse_value(raw: str) -> Any:
    """Read one ``--set`` value with the same YAML rules as a file."""
    data, _ = load_yaml(raw, "--set")
    return data


def read_text(path: Path) -> str:
    """A scenario or sweep file's text; a missing or unreadable file is a ScenarioError."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{path}: no such file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{path}: cannot read the file ({exc})"]) from None


