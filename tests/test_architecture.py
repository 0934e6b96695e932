"""The layer rules of the house style, enforced by an ast walk over sandbox/.

* pure modules import only the standard library, numpy and scipy (and each other);
* only scenario.py imports yaml;
* only recording-side modules (name starts with ``recording`` or ``readback``) import rerun;
* only engine-glue modules import pymunk;
* ``print(`` and ``sys.exit`` appear only under sandbox/cli/.

Extend the lists below when you add a module of that kind (module names are
dotted paths relative to the ``sandbox`` package, e.g. ``"world"``, ``"cli.run"``).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "sandbox"

#: Pure math: numpy/scipy and the standard library only (plus other pure modules).
PURE_MODULES = ["graphs", "laws", "metrics", "sensing", "analysis", "events", "road", "switches", "obstacle_sense",
                "fixed_graphs", "ideal", "monitor"]
#: Third-party packages a pure module may import.
PURE_ALLOWED_THIRD_PARTY = ["numpy", "scipy"]
#: The only modules that may import yaml.
YAML_MODULES = ["scenario"]
#: Modules that may import rerun, besides any whose name starts with one of RERUN_PREFIXES.
RERUN_MODULES: list[str] = ["viewer"]  # headless viewer screenshots (laneless snapshot)
RERUN_PREFIXES = ["recording", "readback"]
#: Engine glue: the only modules that may import pymunk (besides world*).
PYMUNK_MODULES = ["world", "obstacles", "guards"]
PYMUNK_PREFIXES = ["world"]
#: The only package whose modules may call print() or sys.exit().
IO_PACKAGES = ["cli"]


def modules(root: Path = PACKAGE) -> list[tuple[str, Path]]:
    """(dotted module name below the package, file) for every .py file under ``root``."""
    out = []
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1] or ["__init__"]
        out.append((".".join(parts), path))
    return out


def imported_roots(tree: ast.AST, package: list[str]) -> set[str]:
    """Top-level names of every imported package; imports inside sandbox give ``sandbox.<module>``.

    ``package`` is the file's package as parts below ``sandbox`` (where relative imports start).
    """
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                roots.add(node.module.split(".")[0])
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
                roots.add(name.split(".")[0])
    return roots


def _is(module: str, names: list[str], prefixes: list[str] = ()) -> bool:
    leaf = module.split(".")[-1]
    return module in names or any(leaf.startswith(p) for p in prefixes)


def _is_stdlib(name: str) -> bool:
    return name in sys.stdlib_module_names or name == "__future__"


def import_violations(module: str, tree: ast.AST, package: list[str]) -> list[str]:
    roots = imported_roots(tree, package)
    third = {r for r in roots if not r.startswith("sandbox")}
    out = []
    if "yaml" in third and module not in YAML_MODULES:
        out.append(f"sandbox/{module} imports yaml; only {YAML_MODULES} may")
    if "rerun" in third and not _is(module, RERUN_MODULES, RERUN_PREFIXES):
        out.append(f"sandbox/{module} imports rerun; only {RERUN_PREFIXES}* modules (or {RERUN_MODULES}) may")
    if "pymunk" in third and not _is(module, PYMUNK_MODULES, PYMUNK_PREFIXES):
        out.append(f"sandbox/{module} imports pymunk; only engine glue {PYMUNK_MODULES} (and world*) may")
    if module in PURE_MODULES:
        bad = {r for r in third if not _is_stdlib(r)} - set(PURE_ALLOWED_THIRD_PARTY)
        if bad:
            out.append(f"pure module sandbox/{module} imports {sorted(bad)}; allowed: {PURE_ALLOWED_THIRD_PARTY}")
        inner = {r[len("sandbox."):].split(".")[0] for r in roots if r.startswith("sandbox.")}
        if inner - set(PURE_MODULES):
            out.append(f"pure module sandbox/{module} imports non-pure sandbox modules {sorted(inner - set(PURE_MODULES))}")
    return out


def io_violations(module: str, tree: ast.AST) -> list[str]:
    if module.split(".")[0] in IO_PACKAGES:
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
        out += import_violations(module, tree, list(path.relative_to(root).parts[:-1]))
        out += io_violations(module, tree)
    return out


def test_the_walk_sees_the_package():
    names = {m for m, _ in modules()}
    for expected in ("graphs", "laws", "sensing", "scenario", "sim", "world", "recording", "cli", "cli.run"):
        assert expected in names, f"sandbox/{expected} not found by the walk"


def test_sandbox_follows_the_layer_rules():
    assert layer_violations() == []


def test_the_checker_catches_violations(tmp_path):
    """A fake package with one violation of each rule: every one is reported."""
    pkg = tmp_path / "sandbox"
    (pkg / "cli").mkdir(parents=True)
    (pkg / "graphs.py").write_text("import numpy as np\nfrom .sim import simulate\n")
    (pkg / "laws.py").write_text("from __future__ import annotations\nimport math\nimport pymunk.batch\n")
    (pkg / "sim.py").write_text("import yaml\nimport rerun as rr\nimport sys\nprint('x')\nsys.exit(1)\n")
    (pkg / "world.py").write_text("import pymunk\nfrom sys import argv\n")
    (pkg / "recording_extra.py").write_text("import rerun\n")
    (pkg / "cli" / "__init__.py").write_text("import sys\nfrom ..scenario import load_scenario\nprint(sys.argv)\nsys.exit(2)\n")
    assert sorted(layer_violations(pkg)) == sorted([
        "pure module sandbox/graphs imports non-pure sandbox modules ['sim']",
        "sandbox/laws imports pymunk; only engine glue " + str(PYMUNK_MODULES) + " (and world*) may",
        "pure module sandbox/laws imports ['pymunk']; allowed: " + str(PURE_ALLOWED_THIRD_PARTY),
        "sandbox/sim imports yaml; only " + str(YAML_MODULES) + " may",
        "sandbox/sim imports rerun; only " + str(RERUN_PREFIXES) + "* modules (or " + str(RERUN_MODULES) + ") may",
        "sandbox/sim:4: print() outside sandbox/cli/",
        "sandbox/sim:5: sys.exit outside sandbox/cli/",
        "sandbox/world:2: imports exit/argv from sys outside sandbox/cli/",
    ])
    tree = ast.parse("from .world import World\nfrom .. import scenario\n")
    assert imported_roots(tree, ["cli"]) == {"sandbox.cli.world", "sandbox.scenario"}
