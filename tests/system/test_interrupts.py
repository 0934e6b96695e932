"""Ctrl-C, SIGTERM and kill -9 during `laneless run`: nothing recorded is lost.

Each test starts the real CLI on paper_steady (a ~15 s run), waits until the
recording has grown (so the run is well under way), signals it, and checks
what is left. Every wait is bounded.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import file_size, run_cli, sigint_default

pytestmark = [pytest.mark.system, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
STEADY = ROOT / "scenarios" / "paper_steady.yaml"
RERUN = Path(sys.executable).parent / "rerun"


def _start(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, Path, Path]:
    rrd, summ = tmp_path / "run.rrd", tmp_path / "run.json"
    proc = subprocess.Popen([sys.executable, "-m", "sandbox", "run", str(STEADY), "--out", str(rrd),
                             "--summary", str(summ), "--set", "time.record_every=10", *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)
    deadline = time.monotonic() + 120  # a hang guard: ~3 s quiet, 20 s seen under load
    while time.monotonic() < deadline:
        if file_size(rrd) > 200_000:  # a few hundred frames flushed
            return proc, rrd, summ
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it could be interrupted: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the recording did not grow within 120 s")


def _recorded_ticks(rrd: Path) -> list[int]:
    from rerun.chunk import RrdReader

    df = RrdReader(str(rrd)).stream().collect().reader(index="tick", contents="/world/cars").to_pandas()
    return sorted(int(t) for t in df["tick"])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_ends_the_run_cleanly(tmp_path, sig):
    proc, rrd, summ = _start(tmp_path)
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the run did not stop within 60 s of the signal")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    summary = json.loads(summ.read_text())
    assert summary["status"] == "interrupted"
    tick = summary["ticks"]
    assert 0 < tick < 50_000 and summary["message"] == f"interrupted at tick {tick}"
    assert f"laneless: interrupted at tick {tick}" in err
    assert "contacts" in summary and summary["contacts"]["begun"]["total"] == 0
    # A complete file: the footer is there, and every frame up to the interrupt is in it.
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    ticks = _recorded_ticks(rrd)
    # Every frame before the interrupt (record_every = 10), then the state the run stopped on.
    regular = [t for t in ticks if t % 10 == 0]
    assert regular == list(range(0, regular[-1] + 1, 10)) and tick - 10 <= regular[-1] <= tick, (ticks[-3:], tick)
    assert ticks[-1] == tick and set(ticks) - set(regular) <= {tick}, (ticks[-3:], tick)


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_kill_9_leaves_a_readable_recording(tmp_path):
    proc, rrd, summ = _start(tmp_path)
    # Two more of rerun's flushes after the size threshold, seen as the file growing (not a fixed sleep: a
    # loaded machine flushed fewer frames in 0.5 s); the wait is bounded as a hang guard only.
    for _ in range(2):
        size, deadline = rrd.stat().st_size, time.monotonic() + 60
        while rrd.stat().st_size == size and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
    proc.kill()
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not summ.exists()
    ticks = _recorded_ticks(rrd)  # readable without the footer
    assert len(ticks) > 10 and ticks == list(range(0, ticks[-1] + 1, 10))  # every frame up to the kill
    # No footer (the process had no chance to write it), but every chunk in the file is valid.
    strict = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60)
    lenient = subprocess.run([str(RERUN), "rrd", "verify", "--check-footers", "false", str(rrd)],
                             capture_output=True, text=True, timeout=60)
    assert strict.returncode != 0
    assert lenient.returncode == 0, lenient.stdout + lenient.stderr


def test_unwritable_out_fails_before_the_run(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    for bad in (blocker / "x.rrd", Path("/proc/laneless.rrd")):
        proc = subprocess.run([sys.executable, "-m", "sandbox", "run", str(STEADY), "--out", str(bad)],
                              cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2
        assert proc.stderr.startswith(f"laneless: --out {bad}: cannot be written"), proc.stderr
        assert proc.stdout == ""  # nothing ran


def _wait_for_numpy(proc: subprocess.Popen) -> None:
    """Until the process has numpy mapped: the command line is being parsed (the command modules import)."""
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if "_multiarray_umath" in Path(f"/proc/{proc.pid}/maps").read_text():
                return
        except OSError:
            pass
        time.sleep(0.003)
    pytest.fail("the command did not start within 30 s")


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_command_starts_is_a_clean_interrupt(tmp_path, sig):
    """Before the run is under way (imports, argument parsing, loading): 130 and one line, no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "sandbox", "run", str(STEADY), "--out", str(tmp_path / "r.rrd")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)
    _wait_for_numpy(proc)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, err)
    assert "Traceback" not in err and "interrupted" in err, err


def test_repeated_ctrl_c_still_writes_the_summary(tmp_path):
    """A burst of Ctrl-C: the first stops the run, the others (the run already ending) change nothing."""
    proc, rrd, summ = _start(tmp_path)
    for _ in range(12):
        proc.send_signal(signal.SIGINT)
        time.sleep(0.02)
    out, err = proc.communicate(timeout=60)
    # 130, or killed by a SIGINT that came after the program had finished (the shell shows 130 for both)
    assert proc.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err
    summary = json.loads(summ.read_text())
    assert summary["status"] == "interrupted"
    from sandbox.io.readback import read_recording

    rec = read_recording(rrd)
    assert rec.complete and rec.summary["ticks"] == summary["ticks"]


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_kill_9_right_after_the_start_leaves_a_recording_that_names_its_run(tmp_path):
    """The scenario and run properties reach the file before the first tick."""
    rrd = tmp_path / "early.rrd"
    proc = subprocess.Popen([sys.executable, "-m", "sandbox", "run", str(STEADY), "--out", str(rrd)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=sigint_default)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not file_size(rrd):
        time.sleep(0.005)
    time.sleep(0.15)
    proc.kill()
    proc.communicate(timeout=30)
    inspect = subprocess.run([sys.executable, "-m", "sandbox", "inspect", str(rrd), "--json"], cwd=ROOT,
                             capture_output=True, text=True, timeout=60)
    assert inspect.returncode == 0, inspect.stderr
    r = json.loads(inspect.stdout)
    assert r["scenario"] == "paper_steady" and r["seed"] == 7 and not r["complete"]


# From tests/cli/test_inspect.py: what inspect makes of a run killed while it writes.
def test_inspect_on_a_killed_run_says_incomplete(tmp_path):
    out = tmp_path / "killed.rrd"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "sandbox", "run", str(STEADY),
                             "--out", str(out), "--no-theory"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=sigint_default)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and file_size(out) < 300_000:
            time.sleep(0.1)
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    proc = run_cli("inspect", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert not r["complete"]
    assert r["frames"] > 0 and r["last_tick"] < 50_000
    assert any("closing record" in p or "footer" in p or "cut short" in p for p in r["problems"])
    assert r["status"].startswith("unknown")
    assert np.isfinite(r["theory_final"]["max_level_gap_error_m"])
