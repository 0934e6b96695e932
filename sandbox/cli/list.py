"""``laneless list``: the shipped scenarios (or a folder's), each with the first sentence of its description.

The text shows each description's first sentence whole (the files wrap their descriptions by hand,
so a first line stops mid-sentence); ``--json`` gives every description in full, and
``laneless show NAME`` prints one.
"""

from __future__ import annotations

import json
import re
import shutil
import textwrap
from pathlib import Path

from sandbox.cli.common import EXIT_OK, InputError

__all__ = ["add_parser", "first_sentence", "run"]

#: A sentence ends at . ! or ? followed by a space and a capital letter or an opening bracket.
_SENTENCE_END = re.compile(r"(?<=[.!?])\s+(?=[A-Z(\"'])")


def first_sentence(description: str) -> str:
    """The description's first sentence, its hand-wrapped lines joined; ``(no description)`` if empty."""
    para = " ".join(description.split())
    if not para:
        return "(no description)"
    return _SENTENCE_END.split(para, maxsplit=1)[0]


def add_parser(sub) -> None:
    p = sub.add_parser("list", help="list the shipped scenarios with their descriptions")
    p.add_argument("--dir", help="list the scenarios of this folder instead of the shipped ones")
    p.add_argument("--json", action="store_true", help="print a JSON list (descriptions in full)")


def _files(folder: Path | None) -> tuple[list[Path], list[Path], str]:
    """(scenario files, sweep files, where) of ``folder`` or of the shipped scenarios."""
    from sandbox.io.catalog import shipped, shipped_dir

    if folder is None:
        where = shipped_dir()
        if where is None:
            raise InputError("this installation ships no scenarios (no sandbox.scenarios package data): "
                             "reinstall laneless-sandbox, or give --dir FOLDER")
        files = shipped()
        return [s.path for s in files if not s.sweep], [s.path for s in files if s.sweep], str(where)
    if not folder.is_dir():
        raise InputError(f"--dir {folder}: no such folder (expected a folder of scenario .yaml files)")
    sweeps = sorted(folder.glob("*.sweep.yaml"))
    return sorted(set(folder.glob("*.yaml")) - set(sweeps)), sweeps, str(folder)


def run(args) -> int:
    from sandbox.io.scenario import load_scenario
    from sandbox.spec.scenario import ScenarioError

    scenarios, sweeps, where = _files(Path(args.dir) if args.dir else None)
    rows = []
    for path in scenarios:
        try:
            scn = load_scenario(path)
            rows.append({"name": scn.name, "path": str(path), "summary": first_sentence(scn.description),
                         "description": scn.description.strip(), "valid": True})
        except ScenarioError as exc:
            rows.append({"name": path.stem, "path": str(path), "summary": f"INVALID: {exc.problems[0]}",
                         "description": "", "valid": False, "problems": list(exc.problems)})
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    if not rows:
        print(f"(no scenarios in {where})")
    width = max((len(r["name"]) for r in rows), default=0)
    text_width = max(40, shutil.get_terminal_size((100, 24)).columns - width - 3)
    for r in rows:
        lines = textwrap.wrap(r["summary"], text_width) or [""]
        print(f"{r['name']:<{width}}  {lines[0]}")
        for line in lines[1:]:
            print(f"{'':<{width}}  {line}")
    if sweeps:
        print(f"(sweep files, for laneless sweep: {', '.join(p.name for p in sweeps)})")
    if rows:
        print(f"(from {where}; the full description: laneless show NAME)")
    return EXIT_OK
