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


#: What the command line leaves unloaded that the library may load: the numpy submodules scipy's array-API layer would
#: import at once (sandbox.cli.defer_numpy_submodules), tqdm off a terminal, package metadata for built-in laws, the
#: live viewer's sockets (scipy imports subprocess itself), and the other commands' modules.
UNUSED = ("numpy.f2py.f2py2e", "numpy.testing._private.utils", "tqdm", "importlib.metadata", "socket", "sandbox.cli.live",
          "sandbox.cli.sweep", "sandbox.cli.check", "sandbox.cli.export")


def test_the_command_line_loads_only_what_its_command_uses():
    code = ("import json, sys\nfrom sandbox.cli import main\n"
            "sys.argv = ['laneless', 'run', 'quick_convoy', '--duration', '1', '--no-record']\n"
            "code = main()\n"
            f"print(json.dumps([code, sorted(m for m in {UNUSED!r} if m in sys.modules)]))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    code, loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert code == 0
    assert loaded == [], f"the command line imported {loaded}"


def test_deferred_numpy_submodules_load_whole_on_first_use():
    code = ("import json, sys\nfrom sandbox.cli import defer_numpy_submodules\n"
            "deferred = defer_numpy_submodules()\n"
            "import scipy.sparse, scipy.linalg\n"
            "import numpy as np\n"
            "before = sorted(m for m in ('numpy.f2py.f2py2e', 'numpy.testing._private.utils', 'numpy.ma.core',"
            " 'numpy.polynomial.polynomial') if m in sys.modules)\n"
            "np.testing.assert_array_equal(np.ma.masked_array([1, 2], mask=[0, 1]).filled(0), [1, 0])\n"
            "p = np.polynomial.Polynomial([1, 2])(3)\n"
            "import numpy.f2py\n"
            "from numpy.ma import MaskedArray\n"
            "print(json.dumps([deferred, before, float(p), callable(numpy.f2py.run_main), MaskedArray.__name__,"
            " 'numpy.f2py.f2py2e' in sys.modules]))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    deferred, before, p, f2py_ok, masked, f2py_loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert deferred == ["f2py", "testing", "ma", "polynomial"]
    assert before == [], f"scipy's import loaded {before}"
    assert (p, f2py_ok, masked, f2py_loaded) == (7.0, True, "MaskedArray", True)


def test_a_named_command_builds_only_its_own_parser_and_any_other_line_builds_all():
    from sandbox.cli import COMMANDS, _named_command, _parser

    assert _named_command(["sweep-plot", "results"]) == "sweep_plot"
    assert _named_command(["run", "quick_convoy"]) == "run"
    assert [_named_command(a) for a in (["--help"], ["--version"], ["runn"], ["_run"], ["sweep_plot"], [])] == [None] * 6
    _, runners = _parser("sweep_plot")
    assert list(runners) == ["sweep-plot"]
    _, runners = _parser()
    assert list(runners) == [c.replace("_", "-") for c in COMMANDS]
