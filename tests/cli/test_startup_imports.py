"""Start-up (issue 26): a run without a recording loads neither the recorder (rerun, pyarrow) nor the plotting and
table libraries nor scipy.optimize, nor scipy.spatial's package beyond its k-d tree (sandbox.model.kdtree: its
distances, through them scipy.special, its hulls and rotations). Structural, not timed: which modules a fresh
interpreter has imported."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from conftest import ROOT

HEAVY = ("rerun", "pyarrow", "matplotlib", "pandas", "scipy.optimize", "dask", "datafusion", "scipy.spatial",
         "scipy.special")


def test_a_run_without_a_recording_imports_no_recorder_and_no_plotting():
    code = ("import json, os, sys\nfrom sandbox.cli import main\n"
            "code = main(['run', 'quick_convoy', '--duration', '1', '--no-record'])\n"
            f"print(json.dumps([code, sorted(m for m in {HEAVY!r} if m in sys.modules),"
            " os.environ.get('OPENBLAS_NUM_THREADS')]))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS",
                                                             "OMP_NUM_THREADS")}
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=env)
    assert proc.returncode == 0, proc.stderr
    code, loaded, blas_threads = json.loads(proc.stdout.strip().splitlines()[-1])
    assert code == 0
    assert loaded == [], f"a --no-record run imported {loaded}"
    assert blas_threads == "1"  # numpy's BLAS pool is one thread (sandbox.cli.one_blas_thread)
