"""Worker process of ``laneless sweep`` (not a user command).

``python -m sandbox.sweep.worker`` reads one pickled
:class:`sandbox.sweep.variant.VariantTask` on stdin, runs it with
:func:`sandbox.sweep.variant.run_variant` and writes the row as JSON on stdout.
Anything else the run prints goes to stderr, so it cannot corrupt the row.
SIGTERM ends the run cleanly (the recording is closed) as an interrupted row.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import sys


def _on_term(signum, frame):
    raise KeyboardInterrupt


def main() -> int:
    signal.signal(signal.SIGTERM, _on_term)
    out = os.fdopen(os.dup(sys.stdout.fileno()), "w", encoding="utf-8")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    from sandbox.sweep.variant import run_variant

    task = pickle.load(sys.stdin.buffer)
    row = run_variant(task, own_process=True)
    out.write(json.dumps(row))
    out.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
