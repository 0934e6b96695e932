"""Shared fixtures: CLI runs that several test modules reuse.

The paper's steady scenario takes ~15 s, so it is run once per session through
the real command line (``python -m sandbox run ...``) and its summary and
recording are shared by the convergence and recording tests.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

try:  # No test may depend on the machine's speed: no Hypothesis deadline, on any profile.
    from hypothesis import HealthCheck
    from hypothesis import settings as _hypothesis_settings

    _hypothesis_settings.register_profile("laneless", deadline=None,
                                          suppress_health_check=[HealthCheck.too_slow])
    _hypothesis_settings.load_profile(os.environ.get("LANELESS_HYPOTHESIS_PROFILE", "laneless"))
except ImportError:  # the test extra is not installed; the tests that need hypothesis skip themselves
    pass


def sigint_default() -> None:
    """``preexec_fn`` for a child that a test interrupts: SIGINT back to its default.

    A shell starts background jobs (``nohup pytest ... &``) with SIGINT ignored, children inherit that, and
    Python does not install its KeyboardInterrupt handler for a signal that was ignored at start: without
    this a test's Ctrl-C would never reach the child."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def file_size(path: Path) -> int:
    """The size of ``path`` in bytes, 0 while there is no such file: one ``stat``, so a file that comes and goes
    (``laneless run`` tries each output by creating and removing it before the recorder claims it) cannot
    vanish between the ``exists()`` and the ``stat()`` of a test that waits for it to grow."""
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


@contextmanager
def cpu_bound(limit_s: float, what: str):
    """Fail if the block uses more than ``limit_s`` s of this process's CPU: a bound on the work done (a
    quadratic walk, an alias bomb), not on the wall clock, so other processes on the machine cannot fail it.
    Give ``limit_s`` at least 5x the block's quiet-machine CPU time."""
    t0 = time.process_time()
    yield
    used = time.process_time() - t0
    assert used < limit_s, f"{what} used {used:.2f} s of CPU; a bound of {limit_s:g} s"



class CliRun(NamedTuple):
    """One finished ``laneless run``: its exit code, outputs and parsed summary."""

    returncode: int
    stdout: str
    stderr: str
    summary: dict
    summary_path: Path
    rrd_path: Path


def run_cli(*args: str, cwd: Path = ROOT, timeout_s: float = 300.0,
            process: bool = False) -> subprocess.CompletedProcess:
    """``laneless ARGS``: its exit code, standard output and standard error; never raises on a bad exit code.

    In this process by default (:func:`run_main`: no interpreter to start, about 0.6 s of CPU saved per call);
    with ``process=True`` as ``python -m sandbox ARGS`` in a child of this interpreter, for what only a
    process shows (signals, output written below Python, a full disk, an exit through the interpreter).
    In this process, exit 130 (interrupted) is a Ctrl-C of the session and raises KeyboardInterrupt."""
    if not process:
        return run_main(*args, cwd=cwd)
    return subprocess.run([sys.executable, "-m", "sandbox", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout_s)


def _rerun_log_as_laneless_sets_it() -> None:
    """rerun reads RUST_LOG once, when a process first uses it; ``laneless`` sets it before that (its own one-line
    messages replace rerun's log lines). The tests use rerun before calling main, so set it here, as at start."""
    from sandbox.cli import _RERUN_LOG

    os.environ.setdefault("RUST_LOG", _RERUN_LOG)


_rerun_log_as_laneless_sets_it()


def run_main(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``sandbox.cli.main([ARGS])`` in this process, from ``cwd``: the code it returns (or a SystemExit's, as
    argparse raises), and what it printed, to sys.stdout / sys.stderr and to file descriptors 1 / 2 alike
    (rerun's own log lines, a write to /dev/stdout), so that "one line on stderr" means what it means for a
    process. An exception that escapes main is a traceback the user would see: it fails the test."""
    import contextlib
    import io
    import tempfile

    from sandbox.cli import main

    out, err = io.StringIO(), io.StringIO()
    here, argv = os.getcwd(), sys.argv
    with tempfile.TemporaryFile() as fd_out, tempfile.TemporaryFile() as fd_err:
        for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
            with contextlib.suppress(Exception):
                stream.flush()
        saved = os.dup(1), os.dup(2)
        try:
            os.chdir(cwd)
            sys.argv = ["laneless", *map(str, args)]  # what the recording's `command` property reads
            os.dup2(fd_out.fileno(), 1)
            os.dup2(fd_err.fileno(), 2)
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main([str(a) for a in args])
                except SystemExit as exc:
                    code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                    if isinstance(exc.code, str):
                        print(exc.code, file=sys.stderr)
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            os.chdir(here)
            sys.argv = argv
        fd_out.seek(0)
        fd_err.seek(0)
        below_out, below_err = (f.read().decode(errors="replace") for f in (fd_out, fd_err))
    if code == 130:
        # Interrupted: in this process that was a Ctrl-C (or SIGTERM) of the test session itself, which the
        # command turned into its clean ending. Pass it on, so that it stops pytest as it would have.
        raise KeyboardInterrupt(f"laneless {' '.join(map(str, args))}: interrupted (exit 130)")
    return subprocess.CompletedProcess(["laneless", *map(str, args)], code, out.getvalue() + below_out,
                                       err.getvalue() + below_err)


def run_scenario(scenario: Path, out_dir: Path, *extra: str) -> CliRun:
    """Run a scenario to a recording and a summary in ``out_dir``; fail the test if the CLI fails."""
    summary_path = out_dir / f"{scenario.stem}.json"
    rrd_path = out_dir / f"{scenario.stem}.rrd"
    proc = run_cli("run", str(scenario), "--summary", str(summary_path), "--out", str(rrd_path), *extra)
    if proc.returncode != 0:
        pytest.fail(f"laneless run {scenario.name} exited {proc.returncode}\n"
                    f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}")
    summary = json.loads(summary_path.read_text())
    return CliRun(proc.returncode, proc.stdout, proc.stderr, summary, summary_path, rrd_path)


@pytest.fixture(scope="session", autouse=True)
def ahead_jobs(request, tmp_path_factory):
    """Child processes for tests that only read their outcome, started at the session's first test when those
    tests are selected, so that they run on the second core beside the suite (tests/ahead.py)."""
    from ahead import Ahead

    jobs = Ahead(tmp_path_factory.mktemp("ahead"))
    jobs.start(request.session.items)
    yield jobs
    jobs.stop()


def ahead_run(jobs, name: str) -> CliRun:
    """The ``laneless run`` of shipped scenario ``name`` that tests/ahead.py started with the session."""
    job = jobs.outcome(name, hang_guard_s=1800)
    if job.returncode != 0:
        pytest.fail(f"laneless run {name} exited {job.returncode}\nstdout:\n{job.stdout}\nstderr:\n{job.stderr}")
    summary_path = job.out / f"{name}.json"
    return CliRun(job.returncode, job.stdout, job.stderr, json.loads(summary_path.read_text()), summary_path,
                  job.out / f"{name}.rrd")


@pytest.fixture(scope="session")
def paper_steady_run(ahead_jobs) -> CliRun:
    """``scenarios/paper_steady.yaml`` run once to its end (5000 s of sim time, ~15 s wall), in a child process
    started with the session (tests/ahead.py)."""
    return ahead_run(ahead_jobs, "paper_steady")


@pytest.fixture(scope="session")
def quick_convoy_run(ahead_jobs) -> CliRun:
    """``scenarios/quick_convoy.yaml`` run once to its end (a few seconds of wall time), in a child process
    started with the session."""
    return ahead_run(ahead_jobs, "quick_convoy")


@pytest.fixture(scope="session")
def paper_steady_scenario():
    from sandbox.io.scenario import load_scenario

    return load_scenario(SCENARIOS / "paper_steady.yaml")


class BuiltWheel(NamedTuple):
    wheel: Path
    src: Path
    """The copy of the sources it was built from."""


@pytest.fixture(scope="session")
def built_wheel(tmp_path_factory) -> BuiltWheel:
    """The project's wheel, built once per session from a copy of the sources (setuptools' build/ cache in
    the work tree could hold stale modules), without network (no build isolation)."""
    import shutil

    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for rel in ("pyproject.toml", "README.md", "sandbox", "scenarios"):
        (shutil.copytree if (ROOT / rel).is_dir() else shutil.copy2)(ROOT / rel, src / rel)
    for junk in src.rglob("__pycache__"):
        shutil.rmtree(junk)
    dist = tmp / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(dist), str(src)], check=True, capture_output=True, timeout=300)
    return BuiltWheel(next(dist.glob("laneless_sandbox-*.whl")), src)


def venv_with_wheel(wheel: Path, where: Path) -> tuple[Path, Path]:
    """A fresh venv at ``where`` with only ``wheel`` installed; the dependencies come from this environment's
    site-packages through a .pth file (no network, and not this checkout's editable install).
    Returns (venv, its site-packages)."""
    import sysconfig

    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(where)], check=True, timeout=120)
    py = where / "bin" / "python"
    site = Path(subprocess.check_output([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                        text=True).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", "-q",
                    str(wheel)], check=True, capture_output=True, timeout=300)
    return where, site


def scenario_problems(text: str, overrides=(), where: str = "bad.yaml") -> list[str]:
    """The problems the loader reports for scenario ``text`` (it must refuse it)."""
    from sandbox.io.scenario import parse_scenario
    from sandbox.spec.scenario import ScenarioError

    with pytest.raises(ScenarioError) as exc:
        parse_scenario(text, where, list(overrides))
    return exc.value.problems


#: A valid formation whose jitter warns twice on line 17 (tests/io/test_validate_warnings.py, tests/cli/test_json_output.py).

def switching_text(name: str, *, duration_s: float, road_width_m: float, levels: int, per_level: int) -> str:
    """The switching workload of benchmarks/bench.py, small: 20 m levels of cars 4 m apart under W 2, b 1.2,
    k 0.4, dt 0.05 s, jittered, so the X graph switches on most ticks."""
    return f"""
name: {name}
seed: 1
time: {{dt_s: 0.05, substeps: 1, duration_s: {duration_s}, record_every: 10}}
road: {{width_m: {road_width_m}, boundary: left}}
car: {{length_m: 3.0, width_m: 1.5, mass_kg: 1000}}
leader: {{speed_mps: 1.0}}
sensing:
  y: {{cone_deg: 120, range_m: 14}}
  x: {{cone_deg: 180, range_m: 10}}
  level_tol_m: 1.0
laws:
  W: 2.0
  y: {{b: 1.2, k: 0.4, g_m: 20}}
  x: {{b: 1.2, k: 0.4, g_m: 4}}
formation: {{levels: {levels}, per_level: {per_level}, jitter_m: 0.2, jitter_mps: 0.1}}
"""

JITTERY = textwrap.dedent("""\
    name: jittery
    seed: 3
    time: {dt_s: 0.05, duration_s: 5}
    road: {width_m: 20, boundary: left}
    leader: {speed_mps: 10.0}
    sensing:
      y: {cone_deg: 120, range_m: 30}
      x: {cone_deg: 180, range_m: 7}
      level_tol_m: 1.0
    laws:
      y: {b: 1.2, k: 0.36, g_m: 20}
      x: {b: 1.2, k: 0.36, g_m: 5}
    formation:
      levels: 3
      per_level: 3
      x_f: [1, 2, 3]
      jitter_m: 1.5
    """)


def script_module(path: str, name: str):
    """The script at ``path`` (from the project's root: benchmarks/ and scripts/ are no packages) as the module
    ``name``, loaded once per process."""
    import importlib.util

    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@contextmanager
def local_cluster(tmp_path: Path, **kwargs):
    """A dask.distributed ``LocalCluster`` (no dashboard; ``kwargs`` as its own) whose scratch folder is under
    ``tmp_path``: by default dask leaves ``dask-scratch-space`` with its lock files in the system's temporary
    folder. Skips where dask.distributed is not installed."""
    distributed = pytest.importorskip("dask.distributed")
    import dask

    with dask.config.set({"temporary-directory": str(tmp_path / "dask-tmp")}), \
            distributed.LocalCluster(dashboard_address=None, **kwargs) as cluster:
        yield cluster


def fuzz_script():
    """scripts/fuzz.py as a module (the hostile generator; loaded once per process)."""
    return script_module("scripts/fuzz.py", "laneless_fuzz")


def random_edges(rng, n: int, size: int, dtype, ordered: bool, zeros: bool = False):
    """A random :class:`sandbox.model.graphs.Graph` into ``n`` cars from any of ``size`` nodes, for the compiled
    kernels' tests: up to ``6 n + 1`` edges with indices of ``dtype``; ``ordered``: in target order, then a few edges
    into targets already met (a target met again after another); ``zeros``: about 5 % zero weights."""
    import numpy as np

    from sandbox.model.graphs import Graph

    m = int(rng.integers(0, 6 * n + 2))
    src = rng.integers(0, size, m)
    tgt = rng.integers(0, n, m)
    if ordered:
        order = np.argsort(tgt, kind="stable")
        src, tgt = src[order], tgt[order]
        extra = int(rng.integers(0, 4))
        src = np.concatenate((src, rng.integers(0, size, extra)))
        tgt = np.concatenate((tgt, rng.integers(0, n, extra)))
    w = rng.uniform(0.05, 2.0, src.shape[0])
    if zeros:
        w[rng.random(w.shape[0]) < 0.05] = 0.0  # (a zero weight: a -0.0 or +0.0 term)
    return Graph(src.astype(dtype), tgt.astype(dtype), w)
