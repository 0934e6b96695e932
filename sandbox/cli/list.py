"""``laneless list``: the scenarios shipped in ``scenarios/``, with the first line of each description."""

from __future__ import annotations

import json
from pathlib import Path

from sandbox.cli.common import EXIT_OK, InputError

__all__ = ["add_parser", "run", "shipped_dir"]


def shipped_dir() -> Path:
    """The ``scenarios/`` folder beside the package (a source checkout or an editable install)."""
    return Path(__file__).resolve().parents[2] / "scenarios"


def add_parser(sub) -> None:
    p = sub.add_parser("list", help="list the shipped scenarios with their descriptions")
    p.add_argument("--dir", help="list this folder instead of the shipped scenarios/")
    p.add_argument("--json", action="store_true", help="print a JSON list")


def run(args) -> int:
    from sandbox.io.scenario import load_scenario
    from sandbox.spec.scenario import ScenarioError

    folder = Path(args.dir) if args.dir else shipped_dir()
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder of scenarios")
    rows = []
    sweeps = sorted(p.name for p in folder.glob("*.sweep.yaml"))
    for path in sorted(set(folder.glob("*.yaml")) - set(folder.glob("*.sweep.yaml"))):
        try:
            scn = load_scenario(path)
            first = next((ln.strip() for ln in scn.description.splitlines() if ln.strip()), "(no description)")
            rows.append({"name": scn.name, "path": str(path), "description": first, "valid": True})
        except ScenarioError as exc:
            rows.append({"name": path.stem, "path": str(path), "description": f"INVALID: {exc.problems[0]}",
                         "valid": False})
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    width = max((len(r["name"]) for r in rows), default=0)
    for r in rows:
        print(f"{r['name']:<{width}}  {r['description']}")
    if not rows:
        print(f"(no scenarios in {folder})")
    if sweeps:
        print(f"(sweep files, for laneless sweep: {', '.join(sweeps)})")
    return EXIT_OK
