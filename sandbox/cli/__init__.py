"""The ``laneless`` command: the only package that prints, reads argv or exits.

Each command lives in its own module of this package and exposes
``add_parser(subparsers)`` and ``run(args) -> int``; :data:`COMMANDS` lists them.

Exit codes (every command): one rule, :class:`sandbox.cli.common.Exit`, which ``laneless --help``
prints and docs/exit-codes.md explains: 0 done; 1 a numerical fault or a failed expectation; 2 bad
input, nothing ran; 3 an I/O failure (disk full, read-only target, device error, an output another
laneless process is writing); 4 a missing system dependency (display, Vulkan driver); 130 interrupted.
"""

from __future__ import annotations

import errno
import os
import signal
import sys

from sandbox._version import __version__
from sandbox.cli.common import (
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    EXIT_IO,
    EXIT_MISSING,
    EXIT_OK,
    Exit,
    InputError,
    MissingDependency,
    OutputFailure,
    os_message,
)
from sandbox.io.files import InputKindError
from sandbox.run.collector import pause_until_loop, resume, spare_the_exit

__all__ = ["COMMANDS", "EPILOG", "defer_numpy_submodules", "keep_heap", "main", "one_blas_thread", "pandas_hidden"]

#: Command modules of this package, in the order ``--help`` lists them.
COMMANDS = ["run", "check", "sweep", "sweep_plot", "analyze", "inspect", "validate", "schema", "list", "show", "figures", "snapshot",
            "export"]

#: The exit codes, as ``laneless --help`` ends (the rule itself: :class:`sandbox.cli.common.Exit`).
EPILOG = Exit.rule()

#: rerun's own log lines for a failed file write are off (the command prints one line of its own instead;
#: a RUST_LOG of the user's wins).
_RERUN_LOG = "warn,re_log_encoding::rrd=off,re_sdk::recording_stream=off,re_sdk::log_sink=error"


#: The BLAS thread pool's size variables, any of which a user may set (OpenBLAS reads them in this order).
_BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def one_blas_thread() -> None:
    """One BLAS thread unless the user chose a number: numpy's OpenBLAS otherwise starts a thread per core at
    import, and those threads spin after each call, about 0.3 s of CPU time in a short run (``laneless run
    quick_convoy --duration 1``: 0.70 s of CPU with the pool, 0.42 s without; ``laneless run long_convoy``
    1.6-1.7 s against 1.3 s, the wall time the same or shorter), and on a machine shared by several runs that CPU
    is taken from them. Too late,
    and left alone, once numpy is imported (``main`` called in-process). A sweep's worker processes inherit it."""
    if "numpy" not in sys.modules and not any(v in os.environ for v in _BLAS_THREAD_VARS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


#: numpy's submodules that numpy itself imports only on first use, and that scipy's array-API layer
#: (``scipy._lib.array_api_compat.numpy``, imported by scipy.sparse and scipy.linalg) imports at once by naming every
#: name of ``numpy.__all__``: f2py, testing, ma and polynomial are about 50 ms of every start (``python -X importtime``).
#: A run that uses one (``np.unique`` reads numpy.ma; the delay margins numpy.polynomial) loads it then.
_DEFERRED_NUMPY = ("f2py", "testing", "ma", "polynomial")


def defer_numpy_submodules() -> list[str]:
    """Keep numpy's rarely used submodules unloaded until first used, where scipy would load them all at its import.

    Each of :data:`_DEFERRED_NUMPY` that is not yet imported becomes a module that loads itself on its first
    attribute access (the standard library's :class:`importlib.util.LazyLoader`, as its documentation's "implementing
    lazy imports" does), bound where numpy's own ``__getattr__`` would bind it; ``import numpy.ma`` or any use of
    ``numpy.ma.X`` loads it whole. Called by ``laneless`` from the command line (like :func:`one_blas_thread`), not
    by the library. Returns the submodules it deferred."""
    # datetime before numpy: numpy's C part imports it by PyCapsule_Import, which turns an interrupt inside that
    # import into an ImportError (a traceback, not exit code 130).
    import datetime  # noqa: F401
    import importlib.util

    import numpy

    deferred = []
    for name in _DEFERRED_NUMPY:
        full = f"numpy.{name}"
        if full in sys.modules:
            continue
        spec = importlib.util.find_spec(full)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[full] = module
        spec.loader.exec_module(module)  # (a lazy loader only arms the module: nothing of it runs yet)
        setattr(numpy, name, module)
        deferred.append(name)
    return deferred


#: Set by :func:`main` when it is the command itself (``argv`` None): the process is the command line's own.
_command_line = False


def pandas_hidden():
    """While the command line opens or reads a recording, pandas cannot be imported (:mod:`sandbox.io.pandas_hidden`:
    rerun's first conversions through pyarrow would import it, 0.25-0.3 s of every recorded run's start, for a library
    no run uses): a context manager that yields whether it was hidden. Only in the command line's own process
    (:func:`main` called as the command, like :func:`keep_heap`) and only while pandas is not imported yet: a program
    or a test that calls ``main`` keeps its pyarrow as it was."""
    from sandbox.io.pandas_hidden import pandas_hidden as hidden

    return hidden(_command_line)


#: glibc's malloc thresholds for a run (:func:`keep_heap`): mallopt's M_MMAP_THRESHOLD (-3) at its largest value on
#: a 64-bit system, 32 MiB, and M_TRIM_THRESHOLD (-1).
_HEAP_THRESHOLDS = ((-3, 32 << 20), (-1, 256 << 20))


def keep_heap() -> bool:
    """Keep the memory a tick frees for the next tick's arrays instead of handing it back to the system, where glibc
    is the C library and the user has not tuned its malloc (GLIBC_TUNABLES or a MALLOC_* variable: left alone).

    glibc's defaults return freed memory to the system: an array above a threshold that adapts (128 KiB at first)
    is an mmap of its own, and a heap whose free top passes twice that threshold is trimmed. A run of 100,000 cars
    with the theory on holds the last tick's graphs while it builds this tick's, so its heap's top keeps being
    trimmed and regrown: about 1,800 page faults and 11-13 ms of system time a tick, against 800-900 and 6 ms with
    these thresholds (``benchmarks/heap.py``; docs/performance.md, "The heap"). Every array up to 32 MiB then comes
    from the heap, and up to 256 MiB of free heap top is kept. Returns whether both were set;
    called by ``laneless`` run from the command line and by the benchmarks, not by the library (an application
    that imports it keeps its own malloc settings)."""
    if "GLIBC_TUNABLES" in os.environ or any(k.startswith("MALLOC_") for k in os.environ):
        return False
    try:
        libc = os.confstr("CS_GNU_LIBC_VERSION")
    except (AttributeError, OSError, ValueError):  # (no confstr, or no such name: not glibc)
        return False
    if not libc or not libc.startswith("glibc"):
        return False
    import ctypes  # (numpy imports it anyway)

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return all([mallopt(param, value) == 1 for param, value in _HEAP_THRESHOLDS])


#: errno values of a failed write.
_WRITE_ERRNOS = {errno.ENOSPC, errno.EIO, errno.EFBIG, errno.EDQUOT, errno.EROFS}


def _named_command(argv: list[str] | None) -> str | None:
    """The command module ``argv`` names first (``sweep_plot`` for ``sweep-plot``), or None: no command, an
    option first (``--help``, ``--version``), or a name that is not a command as ``--help`` spells it."""
    args = sys.argv[1:] if argv is None else argv
    module = args[0].replace("-", "_") if args else ""
    return module if module in COMMANDS and module.replace("_", "-") == args[0] else None


def _parser(only: str | None = None):
    """The ``laneless`` parser and each command's ``run``: every command's, or ``only`` that command's (a command
    line that names one imports and builds no other: about 14 ms of every start; ``--help`` and a mistyped name
    still see them all)."""
    import argparse
    import importlib

    p = argparse.ArgumentParser(prog="laneless", description="Laneless traffic sandbox (Chavan et al.).",
                                epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"laneless {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    runners = {}
    for name in COMMANDS if only is None else [only]:
        mod = importlib.import_module(f".{name}", __name__)
        mod.add_parser(sub)
        runners[name.replace("_", "-")] = mod.run
    return p, runners


def _on_term(signum, frame):
    raise KeyboardInterrupt


def _stdout_broken() -> bool:
    """Whether standard output fails to take its buffered text; if so it is pointed at /dev/null, so that
    Python's own flush at exit does not fail again with a traceback."""
    try:
        sys.stdout.flush()
        return False
    except OSError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return True


#: The commands whose tick loop switches the collector back on (sandbox.run.collector); the others get it back at once.
_LOOP_COMMANDS = frozenset({"run", "check"})


def main(argv: list[str] | None = None) -> int:
    global _command_line
    if argv is None:  # (the command itself, not a call from a program or a test that shares the process)
        _command_line = True
        pause_until_loop()  # (the cyclic collector off through the imports and the set-up: a run's loop resumes it)
    # SIGTERM is an interrupt from the first moment (a command that runs installs its own handlers).
    previous_term = signal.signal(signal.SIGTERM, _on_term) if argv is None else None
    os.environ.setdefault("RUST_LOG", _RERUN_LOG)
    one_blas_thread()
    if argv is None:
        keep_heap()
    try:
        if argv is None:
            defer_numpy_submodules()  # (numpy's import: an interrupt in it is an interrupt like any other)
        parser, runners = _parser(_named_command(argv))
        args = parser.parse_args(argv)
        if args.command not in _LOOP_COMMANDS:
            resume()
        code = runners[args.command](args)
        try:
            sys.stdout.flush()
        except OSError as exc:
            if isinstance(exc, BrokenPipeError):
                raise
            _stdout_broken()
            print(f"laneless: I/O error: standard output: {exc.strerror or exc}", file=sys.stderr)
            return EXIT_IO
        return code
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except KeyboardInterrupt:
        print("laneless: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (InputError, InputKindError) as exc:
        print(f"laneless: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except MissingDependency as exc:
        print(f"laneless: {exc}", file=sys.stderr)
        return EXIT_MISSING
    except OutputFailure as exc:
        print(f"laneless: {exc}", file=sys.stderr)
        return EXIT_IO
    except OSError as exc:  # disk full, read-only, device error: one line, no traceback
        # Every file this program writes names itself in its error (sandbox.io.atomic); a nameless
        # write error is standard output's (print to a full or broken device).
        where = "standard output: " if not exc.filename and exc.errno in _WRITE_ERRNOS else ""
        _stdout_broken()
        print(f"laneless: I/O error: {where}{os_message(exc)}", file=sys.stderr)
        return EXIT_IO
    except Exception as exc:
        from sandbox.spec.scenario import ScenarioError

        if not isinstance(exc, ScenarioError):
            raise
        for line in exc.problems:
            print(line, file=sys.stderr)
        return EXIT_INPUT
    finally:
        if previous_term is not None:
            spare_the_exit()  # (the process ends next: its objects need no collecting)
            # Everything is written: a signal from now on (rerun's shutdown at exit) ends the process quietly.
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
