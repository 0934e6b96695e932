"""Variants in processes forked from a warm server: each still its own process, without each one's imports.

A variant run by :func:`sandbox.sweep.variant.run_isolated` starts a fresh
interpreter and imports numpy, scipy, pymunk and the package before its first
tick: about half a second a variant on a 2-core machine
(``benchmarks/sweep_overhead.py``), more than the ticks of a short variant.
:func:`run_forked` runs the variant in a child of Python's fork server
(:mod:`multiprocessing`'s ``forkserver`` context), a single-threaded process
started once per sweep that has imported those modules (:data:`PRELOAD`) and
nothing else: it has run no tick, opened no space and no recording, and
started no thread (numpy's BLAS runs on one thread under ``laneless``, and
rerun, whose native side starts threads, is not preloaded). Each variant is
still a process of its own (a crash, a hang or a timeout ends that variant
only), starts from the same state as a fresh interpreter's after those
imports, and gets the sweep's working directory and environment at its
submission. Variants that import the user's own laws (``--trust-code``) keep
the fresh interpreter, whose module search path is the one a user's
``laneless run`` would have. ``laneless sweep`` uses it
(:class:`sandbox.sweep.executors.LocalExecutor` with ``fork_server=True``);
like every multiprocessing child, the server and each variant first import
the calling program's main module, which for ``laneless`` does nothing.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from sandbox.sweep.variant import VariantTask, error_row, run_variant

__all__ = ["PRELOAD", "available", "run_forked"]

#: What the fork server imports once (what every variant's run imports; not rerun; scipy's k-d tree without the rest of
#: scipy.spatial, as a run takes it: sandbox.model.kdtree).
PRELOAD = ["numpy", "scipy.linalg", "scipy.sparse", "sandbox.model.kdtree", "pymunk", "yaml", "sandbox.io.scenario",
           "sandbox.run.assembly", "sandbox.run.tick", "sandbox.sweep.variant", "sandbox.sweep.forked"]

_CONTEXT: multiprocessing.context.BaseContext | None = None
_LOCK = threading.Lock()
#: Held while a process starts and while a variant's exit status is read. A child's status is one read from
#: its sentinel, and ``Process.start`` polls every earlier child (multiprocessing's ``_cleanup``): two threads
#: reading the same sentinel at once leave one of them EOF, which multiprocessing reports as exit code 255
#: ("the forkserver ... got killed") for a variant that ran to its end (seen with two local workers).
_STATUS = threading.Lock()
#: The BLAS thread pool's size variables (as sandbox/cli reads them: a number the user chose wins).
_BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def available() -> bool:
    """Whether this platform has a fork server (Linux and macOS; not Windows)."""
    return "forkserver" in multiprocessing.get_all_start_methods()


def _context() -> multiprocessing.context.BaseContext:
    """The fork server's context, the server started: its numpy on one BLAS thread unless the user chose a
    number (a server forks, and a pool of BLAS threads would be one more thing a fork does not carry), whatever
    the calling process's numpy was started with."""
    global _CONTEXT
    with _LOCK:
        if _CONTEXT is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(PRELOAD)
            chosen = any(v in os.environ for v in _BLAS_THREAD_VARS)
            if not chosen:
                os.environ["OPENBLAS_NUM_THREADS"] = "1"
            try:
                from multiprocessing import forkserver

                forkserver.ensure_running()
            finally:
                if not chosen:
                    os.environ.pop("OPENBLAS_NUM_THREADS", None)
            _CONTEXT = ctx
    return _CONTEXT


def _on_term(signum, frame):
    raise KeyboardInterrupt


def _child(task: VariantTask, cwd: str, env: dict[str, str], log: str, result: str) -> None:
    """The variant's process: detached from the terminal (the sweep stops its variants itself), in the
    sweep's working directory and environment, its output to ``log``, its row to ``result``."""
    os.setsid()
    signal.signal(signal.SIGTERM, _on_term)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    fd = os.open(log, os.O_WRONLY | os.O_TRUNC)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    row = run_variant(task, own_process=True)
    Path(result).write_text(json.dumps(row), encoding="utf-8")
    sys.stdout.flush()
    sys.stderr.flush()


class ForkedProcess:
    """A variant's process as :class:`sandbox.sweep.executors.LocalExecutor` stops one (``poll``, ``terminate``,
    like :class:`subprocess.Popen`)."""

    def __init__(self, proc: multiprocessing.process.BaseProcess):
        self._proc = proc

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def poll(self) -> int | None:
        with _STATUS:
            return self._proc.exitcode

    def terminate(self) -> None:
        self._proc.terminate()

    def kill(self) -> None:
        self._proc.kill()


def _exit_code(proc: multiprocessing.process.BaseProcess) -> int:
    """The exit code of a process whose sentinel is ready (it has ended), read under :data:`_STATUS`."""
    with _STATUS:
        return proc.exitcode


def run_forked(task: VariantTask, started: Callable[[ForkedProcess], None] | None = None) -> dict[str, Any]:
    """Run one variant in a process forked from the warm server and return its row, as
    :func:`sandbox.sweep.variant.run_isolated` does (the same rows for a variant that dies, hangs past
    ``timeout_s``, prints no row or is stopped)."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="laneless-variant-") as tmp:
        log, result = os.path.join(tmp, "output.log"), os.path.join(tmp, "row.json")
        Path(log).touch()
        proc = _context().Process(target=_child, args=(task, os.getcwd(), dict(os.environ), log, result),
                                  name=f"variant-{task.index}")
        with _STATUS:
            proc.start()
        if started is not None:
            started(ForkedProcess(proc))
        if not wait([proc.sentinel], task.timeout_s):  # (a wait on the sentinel reads nothing from it)
            proc.kill()
            wait([proc.sentinel])
            _exit_code(proc)
            return error_row(task, f"timed out after {task.timeout_s:g} s", start)
        rc = _exit_code(proc)
        if rc == 0:
            try:
                return json.loads(Path(result).read_text(encoding="utf-8"))
            except (OSError, ValueError):
                pass
        if rc < 0 and -rc in (signal.SIGTERM, signal.SIGINT):
            return error_row(task, "interrupted", start, status="interrupted")
        tail = Path(log).read_text(encoding="utf-8", errors="replace").strip().splitlines()[-3:]
    how = f"killed by signal {-rc}" if rc < 0 else f"exit code {rc}"
    return error_row(task, f"worker process died ({how})" + (f": {' / '.join(tail)}" if tail else ""), start)
