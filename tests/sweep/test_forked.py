"""Variants forked from the warm server (sandbox/sweep/forked.py): the same rows as a fresh interpreter's, each
variant still its own process (a timeout, a kill or a stop ends that variant only, with the rows
run_isolated gives)."""

from __future__ import annotations

import threading

import pytest
from conftest import SCENARIOS

from sandbox.sweep import forked
from sandbox.sweep.executors import LocalExecutor
from sandbox.sweep.variant import VariantTask, run_isolated

pytestmark = pytest.mark.skipif(not forked.available(), reason="no fork server on this platform")

MEASURE = ("sim_time_s", "max_level_gap_error_m", "contacts.min_gap_m")


def task(seconds: float = 1.0, **kw) -> VariantTask:
    text = (SCENARIOS / "quick_convoy.yaml").read_text()
    fields = dict(sweep="forked", index=3, params=(("seed", "7"),), scenario_text=text,
                  scenario_source="quick_convoy.yaml", overrides=(f"time.duration_s={seconds}", "seed=7"),
                  measure=MEASURE, check=True, recording="", recording_id="")
    return VariantTask(**{**fields, **kw})


def without_wall(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "wall_s"}


def test_a_forked_variant_gives_the_fresh_interpreters_row():
    fresh, warm = run_isolated(task()), forked.run_forked(task())
    assert fresh["status"] == "completed" and fresh["check"] == "pass"
    assert without_wall(warm) == without_wall(fresh)
    # and a second one from the same server: nothing of the first run is left in it
    assert without_wall(forked.run_forked(task())) == without_wall(fresh)


def test_the_local_executor_forks_unless_the_variant_imports_the_users_laws():
    assert not LocalExecutor(1).fork_server  # the command's choice (laneless sweep), not a library default
    ex = LocalExecutor(1, fork_server=True)
    try:
        assert ex.fork_server
        seen = []
        original = forked.run_forked

        def spy(t, started=None):
            seen.append(t.trust_code)
            return original(t, started)

        forked.run_forked = spy
        try:
            assert ex.submit(task(0.2)).result()["status"] == "completed"
            ex.submit(task(0.2, trust_code=True)).result()  # a fresh interpreter: not through run_forked
        finally:
            forked.run_forked = original
        assert seen == [False]
    finally:
        ex.close()


def test_past_its_time_limit_is_an_error_row():
    row = forked.run_forked(task(3600.0, timeout_s=0.3))  # 72,000 ticks: seconds, however fast the machine
    assert row["status"] == "error" and "timed out after 0.3 s" in row["message"]
    assert row["variant"] == 3 and row["seed"] == "7" and row["sim_time_s"] is None


def test_a_killed_variant_is_an_error_row_naming_the_signal():
    row = forked.run_forked(task(3600.0), started=lambda p: p.kill())
    assert row["status"] == "error"
    assert row["message"].startswith("worker process died (killed by signal 9)")


def test_a_stopped_variant_is_interrupted():
    """Stopped at any moment, the variant's row says interrupted; stopped in its ticks, at which tick. A slow or
    loaded machine may not reach the ticks within the wait: it is doubled until one does."""
    rows = []
    for wait_s in (1.0, 2.0, 4.0, 8.0, 16.0):
        row = forked.run_forked(task(600.0), started=lambda p, s=wait_s: threading.Timer(s, p.terminate).start())
        rows.append(row)
        assert row["status"] == "interrupted", rows
        if row["message"] != "interrupted":  # (stopped before its first tick)
            break
    assert row["message"].startswith("interrupted at tick "), rows


def test_a_variant_stopped_while_its_scenario_is_read_is_interrupted(monkeypatch):
    from sandbox.sweep import variant

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(variant, "parse_scenario", stopped)
    try:
        row = variant.run_variant(task())
    except KeyboardInterrupt:
        pytest.fail("the interrupt escaped run_variant (the forked variant then dies with exit code 1: an error row)")
    assert (row["status"], row["message"]) == ("interrupted", "interrupted")


def test_two_workers_read_every_variants_exit_status():
    """Process.start polls the earlier children: two threads reading one child's status at once left one of
    them EOF, reported as exit code 255 for a variant that had completed (2 to 7 in 300 before the lock)."""
    ex = LocalExecutor(2, fork_server=True)
    try:
        rows = [f.result() for f in [ex.submit(task(0.05 * (i % 5 + 1))) for i in range(80)]]
    finally:
        ex.close()
    assert [r["status"] for r in rows] == ["completed"] * 80, {r["message"] for r in rows}


def test_a_variants_own_process_opens_its_recording_without_pandas(tmp_path):
    """A recorded variant in a process of its own keeps pandas out while its recording opens
    (sandbox/io/pandas_hidden.py); its recording holds what the same variant's in this process (pandas imported
    here, nothing hidden) holds."""
    import json
    import pickle
    import subprocess
    import sys

    import numpy as np
    from conftest import ROOT

    from sandbox.io.readback import read_car_frames
    from sandbox.sweep.variant import run_variant

    code = ("import json, pickle, sys\nfrom sandbox.sweep.variant import run_variant\n"
            "row = run_variant(pickle.loads(sys.stdin.buffer.read()), own_process=True)\n"
            "print(json.dumps([row['status'], 'pandas' in sys.modules]))\n")
    proc = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(task(recording=str(tmp_path / "own.rrd"))),
                          capture_output=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()
    assert json.loads(proc.stdout.decode().strip().splitlines()[-1]) == ["completed", False]
    warm = forked.run_forked(task(recording=str(tmp_path / "forked.rrd")))
    here = run_variant(task(recording=str(tmp_path / "here.rrd")))
    assert warm["status"] == here["status"] == "completed"
    assert {k: v for k, v in without_wall(warm).items() if k != "recording"} == \
        {k: v for k, v in without_wall(here).items() if k != "recording"}
    frames = [read_car_frames(tmp_path / f"{name}.rrd") for name in ("own", "forked", "here")]
    for name in ("tick", "id", "x_m", "y_m", "vx_mps", "vy_mps", "level"):
        assert all(np.array_equal(getattr(f, name), getattr(frames[2], name)) for f in frames[:2]), name
