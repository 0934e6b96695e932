"""Start-up (issue 26): a run without a recording loads neither the recorder (rerun, pyarrow) nor the plotting and
table libraries nor scipy.optimize, nor scipy.spatial's package beyond its k-d tree (sandbox.model.kdtree: its
distances, through them scipy.special, its hulls and rotations). Structural, not timed: which modules a fresh
interpreter has imported."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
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


def _fresh(argv: list[str], command_line: bool, after: str = "extra = []\n") -> list:
    """``laneless ARGV`` in a fresh interpreter, as the command itself (``main()``, argv from sys.argv) or as a
    program's call (``main(argv)``): its exit code, whether it left pandas imported, its standard output, then the
    list ``extra`` that the code ``after`` makes once the command is done."""
    call = f"sys.argv = ['laneless', *{argv!r}]\ncode = main()\n" if command_line else f"code = main({argv!r})\n"
    code = ("import io, json, sys\nfrom contextlib import redirect_stdout\nfrom sandbox.cli import main\n"
            "buf = io.StringIO()\nwith redirect_stdout(buf):\n" + "".join(f"    {line}\n" for line in call.splitlines())
            + "loaded = 'pandas' in sys.modules\n" + after
            + "print(json.dumps([code, loaded, buf.getvalue(), *extra]))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _recorded_run(out, command_line: bool) -> list:
    """A recorded ``laneless run`` of quick_convoy (:func:`_fresh`): its exit code, whether it left pandas imported,
    its recording's car-frames as a DataFrame (their count), then pandas used through pyarrow (a null from a Series)
    and the DataFrame's package."""
    after = ("from sandbox.io.readback import read_car_frames\n"
             f"frame = read_car_frames({str(out)!r}).to_pandas()\n"
             "import pandas as pd, pyarrow as pa\n"
             "extra = [len(frame), pa.array(pd.Series([1.0, None])).null_count, type(frame).__module__.split('.')[0]]\n")
    code, loaded, _, *extra = _fresh(["run", "quick_convoy", "--duration", "1", "--out", str(out)], command_line, after)
    return [code, loaded, *extra]


def test_a_recorded_run_from_the_command_line_leaves_pandas_out_and_usable(tmp_path):
    from sandbox.io.readback import read_car_frames

    code, loaded, rows, nulls, kind = _recorded_run(tmp_path / "cli.rrd", command_line=True)
    assert code == 0
    assert loaded is False, "the command line's recorded run imported pandas (rerun's first conversions)"
    assert (nulls, kind) == (1, "pandas")  # pyarrow's pandas functions import it when called: it works as ever
    # The same run called by a program (pandas not hidden): the same car-frames, value for value.
    assert _recorded_run(tmp_path / "call.rrd", command_line=False)[:1] == [0]
    a, b = read_car_frames(tmp_path / "cli.rrd"), read_car_frames(tmp_path / "call.rrd")
    assert rows == len(a.id) > 0
    for name in ("tick", "id", "x_m", "y_m", "vx_mps", "vy_mps", "level"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_pandas_is_hidden_only_in_the_command_lines_process_and_only_while_the_recording_opens(monkeypatch):
    import sandbox.cli as cli

    monkeypatch.setattr(cli, "_command_line", False)
    with cli.pandas_hidden() as hidden:
        assert hidden is False  # a program's or a test's call of main: its pyarrow stays as it was
    monkeypatch.setattr(cli, "_command_line", True)
    monkeypatch.delitem(sys.modules, "pandas", raising=False)
    before = list(sys.meta_path)
    with cli.pandas_hidden() as hidden:
        assert hidden is True
        with pytest.raises(ModuleNotFoundError, match="pandas"):
            import pandas  # noqa: F401
        with pytest.raises(ModuleNotFoundError, match="pandas"):
            import pandas.core.api  # noqa: F401
        import json as again  # anything else imports as usual
        assert again is json
    assert sys.meta_path == before


def test_reading_a_recording_from_the_command_line_leaves_pandas_out(tmp_path):
    import pyarrow.parquet as pq

    rrd = tmp_path / "run.rrd"
    assert _recorded_run(rrd, command_line=False)[0] == 0
    cli, call = (_fresh(["inspect", str(rrd), "--json"], flag) for flag in (True, False))
    assert cli[:2] == [0, False], "laneless inspect imported pandas (rerun's reader)"
    assert cli[2] == call[2] and json.loads(cli[2])  # the same report either way
    assert _fresh(["export", str(rrd), "--out", str(tmp_path / "cli.parquet")], True)[:2] == [0, False]
    assert _fresh(["export", str(rrd), "--out", str(tmp_path / "call.parquet")], False)[0] == 0
    assert pq.read_table(tmp_path / "cli.parquet").equals(pq.read_table(tmp_path / "call.parquet"))
