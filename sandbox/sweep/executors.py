"""Where variants run: this machine's cores or a Dask cluster.

Both executors hand out :class:`concurrent.futures.Future` objects (Dask's
through ``client.get_executor()``), so :func:`sandbox.sweep.runner.run_sweep`
waits on either with the same loop. Either way each variant runs in its own
process: on this machine one forked from a warm server
(:func:`sandbox.sweep.forked.run_forked`: no imports a variant), on a Dask
task, or for a variant that imports the user's laws, a fresh interpreter
(:func:`sandbox.sweep.variant.run_isolated`).
"""

from __future__ import annotations

import subprocess
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Protocol

from sandbox.spec.scenario import ScenarioError
from sandbox.sweep import forked
from sandbox.sweep.variant import VariantTask, error_row, run_isolated

__all__ = ["DaskExecutor", "Executor", "LocalExecutor"]


class Executor(Protocol):
    """What the sweep needs of a place to run variants."""

    slots: int
    """Variants to keep submitted at once (enough to keep every worker busy)."""
    failure: str
    """How a future that raised is described in its row's message."""

    def describe(self) -> str: ...
    def submit(self, task: VariantTask) -> Future: ...
    def stop(self) -> None:
        """Stop launching and end the running variants (Ctrl-C)."""

    def close(self) -> None:
        """Release the executor after a sweep that ran to its end."""


class LocalExecutor:
    """``workers`` variants at a time on this machine, each in its own process: a fresh interpreter, or with
    ``fork_server`` (what ``laneless sweep`` asks for) a process forked from a warm server where the platform
    has one (:mod:`sandbox.sweep.forked`), except a variant that imports the user's own laws.

    The fork server is the command's choice, not the default: like every multiprocessing child it imports the
    calling program's main module (the ``laneless`` script, which does nothing on import), and a user's script
    that starts a sweep without an ``if __name__ == "__main__":`` guard would run again in every variant."""

    failure = "sweep thread failed"

    def __init__(self, workers: int, *, fork_server: bool = False):
        self.workers = workers
        self.fork_server = fork_server and forked.available()
        self.slots = 2 * workers
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sweep")
        self._procs: set[subprocess.Popen] = set()
        self._lock = threading.Lock()
        self._stopping = False

    def describe(self) -> str:
        return f"{self.workers} local worker{'s' if self.workers != 1 else ''}"

    def _run(self, task: VariantTask) -> dict:
        if self._stopping:
            return error_row(task, "interrupted", time.perf_counter(), status="interrupted")
        holder: list[subprocess.Popen] = []

        def started(proc):
            holder.append(proc)
            with self._lock:
                self._procs.add(proc)
                if self._stopping:
                    proc.terminate()

        try:
            if self.fork_server and not task.trust_code:
                return forked.run_forked(task, started)
            return run_isolated(task, started)
        finally:
            with self._lock:
                for p in holder:
                    self._procs.discard(p)

    def submit(self, task: VariantTask) -> Future:
        return self._pool.submit(self._run, task)

    def stop(self) -> None:
        """Stop launching, and end running variants (SIGTERM: they close their recordings)."""
        with self._lock:
            self._stopping = True
            for p in self._procs:
                if p.poll() is None:
                    p.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        self._pool.shutdown(wait=True)


class DaskExecutor:
    """Variants as tasks on a Dask distributed cluster; each task runs
    :func:`run_isolated` on its worker, so each variant still gets its own process."""

    failure = "dask task failed"

    def __init__(self, address: str):
        try:
            from dask.distributed import Client
        except ImportError:
            raise ScenarioError(["--scheduler needs dask.distributed: from the repository, pip install '.[dask]' (or pip install 'dask[distributed]')"]) from None
        try:
            self.client = Client(address, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ScenarioError([f"--scheduler {address}: cannot connect ({exc})"]) from None
        self.address = address
        self._pool = self.client.get_executor(pure=False)

    @property
    def slots(self) -> int:
        # Asked each time: workers may join (or leave) while the sweep runs.
        return max(2, 2 * self._threads())

    def _threads(self) -> int:
        return sum(self.client.nthreads().values())

    def describe(self) -> str:
        n = self._threads()
        return f"Dask cluster {self.address} ({n} worker thread{'s' if n != 1 else ''})"

    def submit(self, task: VariantTask) -> Future:
        return self._pool.submit(run_isolated, task)

    def stop(self) -> None:
        self._pool.shutdown(wait=False)
        self.client.close()

    def close(self) -> None:
        self._pool.shutdown(wait=True)
        self.client.close()
