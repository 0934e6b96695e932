"""An output has one writer, and a failed write leaves no half a file (issue 20, items 4 and 9).

- a second laneless process writing a recording (or a sweep's results folder) that another one is
  writing is refused with exit 3 and one line naming the other process; the first one's file stays
  readable;
- a full disk during a sweep is exit 3 with a line naming the file that could not be written, and
  leaves no temporary file.

The first writer is paused with SIGSTOP once it holds its output, so the second always meets it
running, however fast or slow the machine.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT, SCENARIOS, file_size, run_cli

from sandbox.cli import main


def _start(*args: str, cwd=ROOT) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sandbox", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(predicate, proc: subprocess.Popen, guard_s: float = 120.0) -> None:
    """Wait until ``predicate()`` holds while ``proc`` runs (a hang guard, far above the quiet time)."""
    end = time.monotonic() + guard_s
    while not predicate():
        assert proc.poll() is None, proc.communicate()
        if time.monotonic() > end:
            pytest.fail("the first writer never got going")
        time.sleep(0.05)


def _one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr and len(lines) == 1, stderr
    return lines[0]


@pytest.mark.system
@pytest.mark.slow
def test_a_second_run_writing_the_same_recording_is_refused(tmp_path, capsys):
    from sandbox.io.readback import read_recording

    rrd = tmp_path / "same.rrd"
    first = _start("run", "quick_convoy", "--duration", "20", "--no-theory", "--out", str(rrd))
    try:
        _wait_for(lambda: file_size(rrd) > 0, first)
        os.kill(first.pid, signal.SIGSTOP)  # holding the file, mid-run
        try:
            code = main(["run", "quick_convoy", "--duration", "20", "--no-theory", "--set", "laws.y.b=1.0",
                         "--out", str(rrd), "--summary", str(tmp_path / "second.json")])
        finally:
            os.kill(first.pid, signal.SIGCONT)
        out, err = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    captured = capsys.readouterr()
    assert code == 3, captured.err
    line = _one_line(captured.err)
    assert line.startswith(f"laneless: I/O error: {rrd}: another laneless process is writing this file "
                           f"(pid {first.pid}: "), line
    assert not (tmp_path / "second.json").exists()  # nothing ran
    rec = read_recording(rrd)  # the first run's recording, whole (two writers used to give a Protobuf error)
    assert rec.complete and rec.summary["status"] == "completed"
    assert "laws.y.b" not in rec.properties.get("overrides", "")


@pytest.mark.system
@pytest.mark.slow
def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path, capsys):
    shutil.copy(SCENARIOS / "quick_convoy.yaml", tmp_path / "base.yaml")
    sweep = tmp_path / "two.sweep.yaml"
    sweep.write_text("scenario: base.yaml\nset: {time.duration_s: 2, laws.y.b: 1.0}\ngrid: {seed: [1, 2, 3]}\n"
                     "results: {dir: out}\n")
    out = tmp_path / "out"
    first = _start("sweep", str(sweep), "--workers", "1", cwd=tmp_path)
    try:
        _wait_for(lambda: (out / "sweep.json").exists(), first)
        os.kill(first.pid, signal.SIGSTOP)
        cwd = os.getcwd()
        os.chdir(tmp_path)
        try:
            code = main(["sweep", str(sweep), "--workers", "1"])
        finally:
            os.chdir(cwd)
            os.kill(first.pid, signal.SIGCONT)
        _, err = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    captured = capsys.readouterr()
    assert code == 3, captured.err
    line = [ln for ln in captured.err.splitlines() if ln.strip()][-1]
    assert line.startswith("laneless: I/O error: out: another laneless process is writing this folder "
                           f"(pid {first.pid}: "), captured.err
    table = (out / "results.csv").read_text().splitlines()
    assert len(table) == 4 and all(",completed," in row for row in table[1:]), table


@pytest.fixture
def full_disk(tmp_path):
    """A 64 KB tmpfs, filled to the last block (needs root and mount); skipped where it cannot be mounted."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if not shutil.which("mount") or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                                                   capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            while os.write(fd, b"\0" * 4096):
                pass
        except OSError:
            pass
        finally:
            os.close(fd)
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_full_disk_during_a_sweep_names_the_file_and_leaves_no_temporary(tmp_path, full_disk):
    shutil.copy(SCENARIOS / "quick_convoy.yaml", tmp_path / "base.yaml")
    sweep = tmp_path / "full.sweep.yaml"
    sweep.write_text("scenario: base.yaml\nset: {time.duration_s: 2}\ngrid: {seed: [1, 2]}\n"
                     "results: {dir: disk/out}\n")
    proc = run_cli("sweep", str(sweep), "--workers", "1", cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    # It used to blame standard output and leave a 0-byte sweep.json.tmp.
    assert _one_line(proc.stderr) == "laneless: I/O error: disk/out/sweep.json: No space left on device"
    assert sorted(p.name for p in (full_disk / "out").iterdir()) == []  # no sweep.json.tmp
