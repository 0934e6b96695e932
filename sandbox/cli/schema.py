"""``laneless schema``: print the JSON Schema of scenario files (draft 2020-12).

The shipped ``scenarios/scenario.schema.json`` is this command's output; each shipped
scenario's first line (``# yaml-language-server: $schema=scenario.schema.json``) points
editors at it. The schema checks keys, types, bounds and enums; ``laneless validate``
also checks what a schema cannot say (cars on the road, event times, graph nodes).
"""

from __future__ import annotations

import sys
from pathlib import Path

from sandbox.cli.common import EXIT_INPUT, EXIT_OK

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("schema", help="print the JSON Schema of scenario files")
    p.add_argument("-o", "--output", metavar="FILE", help="write it to FILE instead of stdout")
    p.add_argument("--check", metavar="FILE",
                   help="exit 2 if FILE differs from the schema (for CI: the kept copy is current)")


def run(args) -> int:
    from sandbox.io.schema import schema_text

    text = schema_text()
    if args.check:
        path = Path(args.check)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            print(f"{path}: differs from `laneless schema`: regenerate it with "
                  f"`laneless schema -o {path}`", file=sys.stderr)
            return EXIT_INPUT
        return EXIT_OK
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
        return EXIT_OK
    sys.stdout.write(text)
    return EXIT_OK
