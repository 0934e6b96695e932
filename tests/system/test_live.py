"""What a user sees while a run goes: ``--connect`` / ``--spawn`` stream live beside the file, and the progress bar.

The live tests are headless: the receiving side is rerun's own gRPC server saving what it gets
(``rerun --bind 127.0.0.1 --port P --save FILE``); both files are read back with
:mod:`sandbox.io.readback` and must hold the same run. For ``--spawn`` a stand-in ``rerun`` on PATH
records the arguments it was started with and runs that same saving server, so the test sees that
the viewer is started bound to 127.0.0.1 and that the run streams to it.
"""

from __future__ import annotations

import dataclasses
import fcntl
import os
import pty
import select
import signal
import socket
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_main

from sandbox.io.readback import read_recording

BIN = Path(sys.executable).parent
LANELESS = str(BIN / "laneless")
RERUN = str(BIN / "rerun")
#: Fields of a read-back recording that describe the file, not the run.
_FILE_FIELDS = {"path", "complete", "problems", "bytes_total", "bytes_read"}

pytestmark = [pytest.mark.skipif(not Path(RERUN).exists(), reason="needs the rerun command of rerun-sdk"), pytest.mark.system]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_listening(port: int, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"nothing listens on 127.0.0.1:{port}")


def _listeners(port: int) -> set[str]:
    """Local addresses listening on ``port`` (from /proc/net/tcp and tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                found.add(socket.inet_ntoa(bytes.fromhex(addr)[::-1]) if len(addr) == 8 else addr)
    return found


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(_same, a, b))
    if dataclasses.is_dataclass(a):
        return _same(dataclasses.asdict(a), dataclasses.asdict(b))
    return a == b


def _received(path: Path, timeout_s: float = 30.0):
    """The receiver's file once the run's closing marker has arrived in it."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            rec = read_recording(path)
            if rec.closed is not None:
                return rec
        except Exception:
            if time.monotonic() > deadline:
                raise
        if time.monotonic() > deadline:
            raise AssertionError(f"{path}: the run's closing marker never arrived")
        time.sleep(0.3)


def _assert_same_run(sent: Path, received: Path) -> None:
    a, b = read_recording(sent), _received(received)
    assert a.complete and a.tick.size > 10
    diff = [f.name for f in dataclasses.fields(a)
            if f.name not in _FILE_FIELDS and not _same(getattr(a, f.name), getattr(b, f.name))]
    assert not diff, f"the streamed recording differs from the file in {diff}"


def _stop(proc: subprocess.Popen) -> None:
    """Stop a process group this test started (by its id)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def _saving_server(port: int, out: Path, log: Path) -> subprocess.Popen:
    with open(log, "wb") as fh:
        proc = subprocess.Popen([RERUN, "--bind", "127.0.0.1", "--port", str(port), "--save", str(out)],
                                stdin=subprocess.DEVNULL, stdout=fh, stderr=fh, start_new_session=True)
    _wait_listening(port)
    return proc


def _laneless(*argv, cwd: Path, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([LANELESS, *argv], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)


@pytest.mark.slow
def test_connect_streams_the_run_that_the_file_holds(tmp_path):
    port = _free_port()
    server = _saving_server(port, tmp_path / "received.rrd", tmp_path / "server.log")
    try:
        assert _listeners(port) <= {"127.0.0.1"}
        run = _laneless("run", "quick_convoy", "--duration", "10", "--out", "sent.rrd",
                        "--connect", f"rerun+http://127.0.0.1:{port}/proxy", cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        assert f"streamed live to rerun+http://127.0.0.1:{port}/proxy" in run.stdout
        _assert_same_run(tmp_path / "sent.rrd", tmp_path / "received.rrd")
    finally:
        _stop(server)


_FAKE_RERUN = """#!{python}
# A stand-in for `rerun` on PATH: note the arguments, then run rerun's saving gRPC server on that bind and port.
import os, sys
args = sys.argv[1:]
open({argv_file!r}, "w").write(" ".join(args))
os.execv({rerun!r}, [{rerun!r}, "--bind", args[args.index("--bind") + 1], "--port", args[args.index("--port") + 1],
                     "--save", {save!r}])
"""


@pytest.mark.slow
def test_spawn_starts_a_viewer_on_localhost_and_streams_to_it(tmp_path):
    fake = tmp_path / "bin" / "rerun"
    fake.parent.mkdir()
    argv_file, save = tmp_path / "viewer_argv", tmp_path / "received.rrd"
    fake.write_text(_FAKE_RERUN.format(python=sys.executable, argv_file=str(argv_file), rerun=RERUN, save=str(save)))
    fake.chmod(0o755)
    # The stand-in needs no display, but --spawn first checks that a real viewer could open a window.
    env = {**os.environ, "PATH": f"{fake.parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "DISPLAY": os.environ.get("DISPLAY") or ":0"}
    run = _laneless("run", "quick_convoy", "--duration", "10", "--out", "sent.rrd", "--spawn", cwd=tmp_path, env=env)
    viewer_args = argv_file.read_text().split() if argv_file.exists() else []
    port = int(viewer_args[viewer_args.index("--port") + 1]) if "--port" in viewer_args else None
    try:
        assert run.returncode == 0, run.stderr
        assert viewer_args[viewer_args.index("--bind") + 1] == "127.0.0.1"
        assert _listeners(port) == {"127.0.0.1"}  # the viewer listens on this machine only
        _assert_same_run(tmp_path / "sent.rrd", save)
    finally:
        if port is not None:  # the spawned viewer is detached: stop it by the pid listening on its port
            for pid in _pids_listening(port):
                os.kill(pid, signal.SIGTERM)


def _pids_listening(port: int) -> list[int]:
    out = subprocess.run(["ss", "-ltnpH", f"sport = :{port}"], capture_output=True, text=True).stdout
    return sorted({int(p.split("=")[1]) for p in out.replace(",", " ").split() if p.startswith("pid=")})


@pytest.mark.parametrize("argv, expected", [
    (["--connect", "http://127.0.0.1:9/proxy"], "expected a rerun gRPC URL"),
    (["--connect", "rerun+http://127.0.0.1/proxy"], "expected a rerun gRPC URL"),
    (["--connect", "PORT"], "expected a rerun gRPC URL"),
    (["--connect", "CLOSED"], "nothing listens on 127.0.0.1"),
    (["--connect", "CLOSED", "--no-record"], "drop --no-record"),
])
def test_bad_live_input_is_one_line_exit_2(tmp_path, argv, expected):
    closed = str(_free_port())
    argv = [closed if a == "CLOSED" else a for a in argv]
    run = run_main("run", "quick_convoy", "--duration", "1", "--out", "x.rrd", *argv, cwd=tmp_path)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(lines) == 1, run.stderr
    assert expected in lines[0] and "Traceback" not in run.stderr
    assert not (tmp_path / "x.rrd").exists()


def _stderr_on_a_terminal(argv: list[str], cwd: Path) -> tuple[int, str]:
    """The command with its standard error on a pseudo-terminal: its exit code and what it wrote there.

    The parent keeps its end of the slave open until everything is read: a child that exits at once (a
    fast run) would otherwise hang the terminal up before the reader got to it, and Linux may then drop
    what was still buffered (seen as an empty capture on a busy machine)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a 120-column terminal
    proc = subprocess.Popen([LANELESS, *argv], stdout=subprocess.DEVNULL, stderr=slave, cwd=cwd)
    chunks: list[bytes] = []
    give_up = time.monotonic() + 300  # a hang guard only
    try:
        while time.monotonic() < give_up:
            ready, _, _ = select.select([master], [], [], 0.1)
            if ready:
                chunks.append(os.read(master, 65536))
            elif proc.poll() is not None:  # exited and nothing left to read
                break
        rc = proc.wait(10)
    finally:
        os.close(slave)
        os.close(master)
    return rc, b"".join(chunks).decode(errors="replace")


@pytest.mark.slow
def test_progress_on_a_terminal_only_with_ticks_and_car_steps_per_second(tmp_path):
    argv = ["run", "quick_convoy", "--duration", "300", "--no-record", "--no-theory"]
    piped = run_main(*argv, cwd=tmp_path)  # standard error not a terminal (in this process)
    assert piped.returncode == 0 and piped.stderr == "", piped.stderr
    # On a terminal, a run long enough to outlast the bar's one-second delay on a fast machine (about 6 s here:
    # 300 s of simulated time, 0.7 s of wall time, once ended before the bar appeared)
    rc, seen = _stderr_on_a_terminal([*argv[:3], "2400", *argv[4:]], tmp_path)
    assert rc == 0, seen
    assert "tick/s" in seen and "car-steps/s" in seen and "/48000" in seen, seen
