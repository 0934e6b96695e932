"""The layer rules, enforced by an ast walk over sandbox/ that denies by default.

A module's layer is the sub-package it lives in (``sandbox/<layer>/...``);
a module outside every layer fails, and so does an import of a layer above
its own. Third-party packages are allowed per layer, and a few only in one
module each (yaml, rerun, matplotlib). ``print``/``sys.exit``/``sys.argv``
appear only under ``sandbox/cli/``. A runtime check confirms that importing
the pure maths loads no pymunk, rerun or yaml.

Layers, lowest first (a layer imports only layers of a lower rank; ``engine``
and ``io`` share a rank and do not import each other: they are the two edges,
physics and files, that ``run`` joins):

  spec (0) -> model (1) -> engine, io (2) -> run (3) -> sweep, gym (4) -> cli (5)
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

PACKAGE = Path(__file__).resolve().parents[2] / "sandbox"

RANK = {"spec": 0, "model": 1, "engine": 2, "io": 2, "run": 3, "sweep": 4, "gym": 4, "cli": 5}
#: Modules at the package's top: the lazy public API and the entry point (they may import any layer).
TOP = {"__init__", "__main__", "_version"}
#: Third-party packages each layer may import (standard library always allowed).
THIRD_PARTY = {
    "spec": set(),
    "model": {"numpy", "scipy"},
    "engine": {"numpy", "scipy", "pymunk"},
    "io": {"numpy", "yaml", "rerun", "pyarrow", "matplotlib"},
    "run": {"numpy", "scipy"},
    "sweep": {"numpy", "dask", "distributed", "pyarrow"},
    "gym": {"numpy", "gymnasium"},
    "cli": {"numpy", "tqdm"},
}
#: Packages that only these modules may import, whatever their layer allows.
ONLY_IN = {
    "yaml": {"io.yaml_strict"},
    "rerun": {"io.recording", "io.columns", "io.rrd", "io.viewer", "io.layout", "io.blueprint"},
    "pyarrow": {"io.recording", "io.columns", "io.rrd", "io.rrd_check", "io.export", "sweep.table"},
    "matplotlib": {"io.plotting", "io.figures", "io.sweep_figures", "io.frame_image"},
    "gymnasium": {"gym", "gym.env"},
    "pymunk": {"engine.world", "engine.obstacles", "engine.arbiters", "engine.ring", "engine.ramps"},
}


def modules(root: Path = PACKAGE) -> list[tuple[str, Path]]:
    """(dotted module name below the package, file) for every .py file under ``root``."""
    out = []
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        out.append((".".join(parts), path))
    return out


def imported_roots(tree: ast.AST, package: list[str]) -> set[str]:
    """Top-level names of every imported package; imports inside sandbox give ``sandbox.<module>``.

    ``package`` is the file's package as parts below ``sandbox`` (where relative imports start).
    """
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                roots.add(alias.name if alias.name.startswith("sandbox.") else alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                mod = node.module or ""
                if mod == "sandbox":
                    roots.update(f"sandbox.{a.name}" for a in node.names)
                else:
                    roots.add(mod if mod.startswith("sandbox.") else mod.split(".")[0])
                continue
            base = package[: len(package) - (node.level - 1)]
            if node.module:
                roots.add(".".join(["sandbox", *base, node.module]))
            else:
                roots.update(".".join(["sandbox", *base, a.name]) for a in node.names)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "__import__":
            if node.args and isinstance(node.args[0], ast.Constant):
                roots.add(str(node.args[0].value).split(".")[0])
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args and isinstance(node.args[0], ast.Constant)):
            name = str(node.args[0].value)
            if not name.startswith("."):
                roots.add(name if name.startswith("sandbox.") else name.split(".")[0])
    return roots


def layer_of(module: str) -> str | None:
    head = module.split(".")[0]
    return head if head in RANK else None


def _is_stdlib(name: str) -> bool:
    return name in sys.stdlib_module_names or name == "__future__"


def import_violations(module: str, tree: ast.AST, package: list[str]) -> list[str]:
    if module in TOP:
        return []
    layer = layer_of(module)
    if layer is None:
        return [f"sandbox/{module} is in no layer (put it under one of {sorted(RANK)})"]
    out = []
    for root in sorted(imported_roots(tree, package)):
        if root == "sandbox._version":
            continue  # the version string: importable from every layer
        if root.startswith("sandbox."):
            other = layer_of(root[len("sandbox."):])
            if other is None:
                out.append(f"sandbox/{module} imports {root}, which is in no layer")
            elif other != layer and RANK[other] >= RANK[layer]:
                out.append(f"sandbox/{module} ({layer}) imports {root} ({other}): upward or sideways")
        elif root == "sandbox":
            out.append(f"sandbox/{module} imports the sandbox package itself")
        elif not _is_stdlib(root):
            if root not in THIRD_PARTY[layer]:
                out.append(f"sandbox/{module} ({layer}) imports {root}; {layer} may import {sorted(THIRD_PARTY[layer])}")
            elif root in ONLY_IN and module not in ONLY_IN[root]:
                out.append(f"sandbox/{module} imports {root}; only {sorted(ONLY_IN[root])} may")
    return out


def io_violations(module: str, tree: ast.AST) -> list[str]:
    if layer_of(module) == "cli" or module == "__main__":
        return []
    out = []
    for node in ast.walk(tree):
        where = f"sandbox/{module}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("print", "exit", "quit"):
            out.append(f"{where}: {node.func.id}() outside sandbox/cli/")
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.value.id in ("sys", "os") and node.attr in ("exit", "_exit"):
                out.append(f"{where}: {node.value.id}.{node.attr} outside sandbox/cli/")
            elif node.value.id == "sys" and node.attr == "argv":
                out.append(f"{where}: sys.argv outside sandbox/cli/")
        elif isinstance(node, ast.ImportFrom) and node.module in ("sys", "os"):
            if {a.name for a in node.names} & {"exit", "_exit", "argv"}:
                out.append(f"{where}: imports exit/argv from {node.module} outside sandbox/cli/")
    return out


def layer_violations(root: Path = PACKAGE) -> list[str]:
    out = []
    for module, path in modules(root):
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        rel = list(path.relative_to(root).parts[:-1])
        out += import_violations(module, tree, rel)
        out += io_violations(module, tree)
    return out


def test_the_walk_sees_every_layer():
    names = {m for m, _ in modules()}
    for expected in ("spec.scenario", "model.graphs", "model.laws", "engine.world", "run.tick", "io.scenario",
                     "io.recording", "sweep", "cli", "cli.run"):
        assert expected in names, f"sandbox/{expected} not found by the walk"


def test_sandbox_follows_the_layer_rules():
    assert layer_violations() == []


def test_the_checker_catches_violations(tmp_path):
    """A fake package with one violation of each rule: every one is reported."""
    pkg = tmp_path / "sandbox"
    for d in ("model", "run", "io", "engine", "cli"):
        (pkg / d).mkdir(parents=True)
    (pkg / "model" / "graphs.py").write_text("import numpy as np\nfrom sandbox.run.tick import simulate\n")
    (pkg / "model" / "laws.py").write_text("from __future__ import annotations\nimport math\nimport pymunk.batch\n")
    (pkg / "run" / "tick.py").write_text("import yaml\nimport sys\nprint('x')\nsys.exit(1)\n")
    (pkg / "engine" / "world.py").write_text("import pymunk\nfrom sys import argv\nfrom ..io.recording import RerunRecorder\n")
    (pkg / "io" / "extra.py").write_text("import rerun\n")
    (pkg / "stray.py").write_text("import numpy\n")
    (pkg / "cli" / "__init__.py").write_text("import sys\nfrom ..io.scenario import load_scenario\nprint(sys.argv)\n")
    assert sorted(layer_violations(pkg)) == sorted([
        "sandbox/model.graphs (model) imports sandbox.run.tick (run): upward or sideways",
        "sandbox/model.laws (model) imports pymunk; model may import ['numpy', 'scipy']",
        "sandbox/run.tick (run) imports yaml; run may import ['numpy', 'scipy']",
        "sandbox/run.tick:3: print() outside sandbox/cli/",
        "sandbox/run.tick:4: sys.exit outside sandbox/cli/",
        "sandbox/engine.world:2: imports exit/argv from sys outside sandbox/cli/",
        "sandbox/engine.world (engine) imports sandbox.io.recording (io): upward or sideways",
        "sandbox/io.extra imports rerun; only " + str(sorted(ONLY_IN["rerun"])) + " may",
        "sandbox/stray is in no layer (put it under one of " + str(sorted(RANK)) + ")",
    ])
    tree = ast.parse("from .world import World\nfrom .. import scenario\n")
    assert imported_roots(tree, ["cli"]) == {"sandbox.cli.world", "sandbox.scenario"}


def test_importing_the_pure_maths_loads_no_engine_or_io_package():
    """``python -X importtime -c "import sandbox.model.analysis"``: no pymunk, rerun or yaml among the imports."""
    for module in ("sandbox.model.analysis", "sandbox.spec.scenario", "sandbox.model.sensing"):
        proc = subprocess.run([sys.executable, "-X", "importtime", "-c", f"import {module}"], capture_output=True,
                              text=True, timeout=60, cwd=PACKAGE.parent)
        assert proc.returncode == 0, proc.stderr
        loaded = {line.split("|")[-1].strip().split(".")[0] for line in proc.stderr.splitlines() if "|" in line}
        assert not loaded & {"pymunk", "rerun", "yaml", "matplotlib"}, (module, sorted(loaded & {"pymunk", "rerun", "yaml"}))
        assert module.split(".")[-1] in {line.split("|")[-1].strip().split(".")[-1] for line in proc.stderr.splitlines()}


def import_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the sandbox modules it imports: every import (also inside functions and under
    ``if TYPE_CHECKING:``), ``from pkg import name`` counted as an import of ``pkg``."""
    mods = modules(root)
    names = {m for m, _ in mods}
    graph = {}
    for module, path in mods:
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        rel = list(path.relative_to(root).parts[:-1])
        targets = set()
        for r in imported_roots(tree, rel):
            if r.startswith("sandbox."):
                t = r[len("sandbox."):]
                t = t if t in names else t.rsplit(".", 1)[0]
                if t in names and t != module:
                    targets.add(t)
        graph[module] = targets
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (each an import circle), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out = []

    def visit(v: str) -> None:  # Tarjan; the module graph is shallow, recursion is fine
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_no_two_modules_import_each_other():
    """No import circle inside sandbox, not even one half of it for type checking only (as
    model.idm <-> model.law_interface was before the law registry moved out)."""
    assert import_cycles(import_graph()) == []


def test_the_cycle_check_catches_a_circle_through_type_checking(tmp_path):
    pkg = tmp_path / "sandbox"
    (pkg / "model").mkdir(parents=True)
    (pkg / "model" / "a.py").write_text("from sandbox.model.b import f\n")
    (pkg / "model" / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                        "    from sandbox.model.c import g\n")
    (pkg / "model" / "c.py").write_text("def g():\n    from .a import h\n")
    (pkg / "model" / "d.py").write_text("from sandbox.model import a\n")
    assert import_cycles(import_graph(pkg)) == [["model.a", "model.b", "model.c"]]


def test_one_class_is_called_run():
    """``Run`` is the public API's class (sandbox.run.api); no other class takes the name."""
    found = [module for module, path in modules()
             for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
             if isinstance(node, ast.ClassDef) and node.name == "Run"]
    assert found == ["run.api"]
