"""The ``laneless`` command keeps the memory a tick frees for the next tick's arrays (sandbox.cli.keep_heap): glibc's
malloc thresholds set once, left alone where the user tuned malloc or the C library is another."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

import sandbox.cli as cli


def _glibc() -> bool:
    try:
        return (os.confstr("CS_GNU_LIBC_VERSION") or "").startswith("glibc")
    except (AttributeError, OSError, ValueError):
        return False


_FAULTS = textwrap.dedent("""
    import resource, sys
    import numpy as np
    import sandbox.cli as cli
    kept = cli.keep_heap() if sys.argv[1] == "keep" else None
    def faults_of_one():  # a 3 MiB array (below numpy's 4 MiB huge-page advice) made, written and freed
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        a = np.ones(3 << 17)
        f = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
        del a
        return f
    print(kept, *[faults_of_one() for _ in range(4)])
""")


def _faults(mode: str) -> tuple[str, list[int]]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
    out = subprocess.run([sys.executable, "-c", _FAULTS, mode], capture_output=True, text=True, env=env, timeout=120,
                         check=True).stdout.split()
    return out[0], [int(f) for f in out[1:]]


@pytest.mark.skipif(not _glibc(), reason="glibc's malloc only")
def test_an_array_freed_is_reused_without_a_page_fault():
    kept, faults = _faults("keep")
    assert kept == "True"
    assert faults[0] > 500  # (the first one's pages are new to the process: the test sees faults)
    assert sum(faults[1:]) < 50, faults  # the next ones reuse them (glibc's defaults: the second one faults again)


def test_left_alone_when_the_user_tunes_malloc(monkeypatch):
    for var, value in (("MALLOC_ARENA_MAX", "2"), ("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=0")):
        monkeypatch.setenv(var, value)
        assert cli.keep_heap() is False
        monkeypatch.delenv(var)


def test_the_command_keeps_the_heap_and_a_call_from_a_program_does_not(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(cli, "keep_heap", lambda: calls.append(1) or True)
    # (and the collector's pause and exit freeze, which are the command's too: tests/run/test_gc_frozen.py)
    monkeypatch.setattr(cli, "pause_until_loop", lambda: calls.append("pause"))
    monkeypatch.setattr(cli, "spare_the_exit", lambda: calls.append("spare"))
    assert cli.main(["list"]) == 0  # (a program, or a test, sharing the process: its malloc left as it is)
    assert calls == []
    monkeypatch.setattr(sys, "argv", ["laneless", "list"])
    handlers = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    try:
        assert cli.main() == 0  # (the command: it also sets the signals' handlers, restored below)
    finally:
        signal.signal(signal.SIGTERM, handlers[0])
        signal.signal(signal.SIGINT, handlers[1])
    assert calls == ["pause", 1, "spare"]
