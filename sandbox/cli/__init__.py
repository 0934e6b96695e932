"""The ``laneless`` command: the only package that prints, reads argv or exits.

Each command lives in its own module of this package and exposes
``add_parser(subparsers)`` and ``run(args) -> int``; :data:`COMMANDS` lists them.

Exit codes: 0 done, 1 the run stopped on a numerical fault (or, for
``check``, an expectation failed), 2 bad input (a clear message, no
traceback), 130 interrupted (Ctrl-C or SIGTERM; the recording and summary
still hold everything up to then).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from sandbox._version import __version__
from sandbox.cli.common import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, InputError
from sandbox.spec.scenario import ScenarioError

__all__ = ["COMMANDS", "main"]

#: Command modules of this package, in the order ``--help`` lists them.
COMMANDS = ["run", "check", "sweep", "sweep_plot", "analyze", "inspect", "validate", "schema", "list", "show", "figures", "snapshot"]


def _parser() -> tuple[argparse.ArgumentParser, dict]:
    p = argparse.ArgumentParser(prog="laneless", description="Laneless traffic sandbox (Chavan et al.).")
    p.add_argument("--version", action="version", version=f"laneless {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    runners = {}
    for name in COMMANDS:
        mod = importlib.import_module(f".{name}", __name__)
        mod.add_parser(sub)
        runners[name.replace("_", "-")] = mod.run
    return p, runners


def main(argv: list[str] | None = None) -> int:
    parser, runners = _parser()
    args = parser.parse_args(argv)
    try:
        return runners[args.command](args)
    except ScenarioError as exc:
        for line in exc.problems:
            print(line, file=sys.stderr)
        return EXIT_INPUT
    except InputError as exc:
        print(f"laneless: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("laneless: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
