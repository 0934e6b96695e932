"""``laneless run --spawn`` and ``--connect``: a rerun viewer to stream a run to, started or found.

Apart from :mod:`sandbox.cli.run` so that a run without a live viewer imports no sockets and no process tools."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

from sandbox.cli.common import InputError, MissingDependency
from sandbox.io.viewer import BIND_ADDRESS, free_port

__all__ = ["connect_url", "spawn_viewer", "viewer_exe"]


#: How a rerun gRPC URL may start (rerun's own ``--connect`` takes these).
_SCHEMES = ("rerun", "rerun+http", "rerun+https")
#: How long ``--spawn`` waits for the new viewer to listen [s].
_SPAWN_WAIT_S = 20.0


def _listening(host: str, port: int, timeout_s: float = 1.0) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def connect_url(arg: str) -> str:
    """``--connect``'s URL, checked: a rerun gRPC URL whose server answers (a bare port means 127.0.0.1)."""
    url = f"rerun+http://127.0.0.1:{arg}/proxy" if arg.isdigit() else arg
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in _SCHEMES or not parts.hostname or port is None or parts.path != "/proxy":
        raise InputError(f"--connect {arg}: expected a rerun gRPC URL such as rerun+http://127.0.0.1:9876/proxy "
                         "(scheme rerun, rerun+http or rerun+https, a host, a port, the path /proxy) or a port")
    if not _listening(parts.hostname, port):
        raise InputError(f"--connect {arg}: nothing listens on {parts.hostname}:{port} "
                         "(start a viewer first with `rerun`, or use --spawn)")
    return url


def viewer_exe() -> str:
    """The ``rerun`` viewer ``--spawn`` starts, once it is known that it can start here; else
    :class:`MissingDependency` (exit 4) before anything is written."""
    from sandbox.io.viewer import display_problem

    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        raise MissingDependency("--spawn: the rerun viewer was not found (the `rerun` command of rerun-sdk, "
                                "expected on PATH or beside this Python); nothing was written")
    why = display_problem()
    if why is not None:
        raise MissingDependency(f"--spawn: the rerun viewer needs a display to open its window ({why}); nothing "
                                "was written: run without --spawn and open the recording later with `rerun FILE`, "
                                "or --connect to a viewer running elsewhere")
    return exe


#: How long a viewer that listens must stay up before the run starts streaming to it [s] (a viewer that
#: cannot open its window listens for a moment, then exits).
_SPAWN_ALIVE_S = 1.0


def spawn_viewer(exe: str) -> str:
    """Start a rerun viewer bound to 127.0.0.1 on a free port, detached; return its gRPC URL."""
    port = free_port()
    proc = subprocess.Popen([exe, "--bind", BIND_ADDRESS, "--port", str(port), "--expect-data-soon"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # the viewer outlives the run
    deadline = time.monotonic() + _SPAWN_WAIT_S
    while not _listening(BIND_ADDRESS, port, 0.2) or _exits_within(proc, _SPAWN_ALIVE_S):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise MissingDependency(
                f"--spawn: the rerun viewer did not stay up on 127.0.0.1:{port} "
                f"({'it exited with ' + str(proc.returncode) if proc.poll() is not None else 'timed out'}"
                "; a viewer needs a display and a graphics driver: use --connect to a viewer running elsewhere)")
    return f"rerun+http://127.0.0.1:{port}/proxy"


def _exits_within(proc: subprocess.Popen, wait_s: float) -> bool:
    try:
        proc.wait(wait_s)
        return True
    except subprocess.TimeoutExpired:
        return False
