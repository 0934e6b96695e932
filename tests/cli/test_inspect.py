"""``laneless inspect``, ``validate`` and ``list``: the recording read back with rerun's reader,
the final errors recomputed from recorded positions, recordings cut short (a run killed with kill -9:
tests/system/test_interrupts.py)."""

from __future__ import annotations

import json

import pytest
from conftest import SCENARIOS, run_cli, run_scenario


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    return run_scenario(SCENARIOS / "paper_steady.yaml", tmp_path_factory.mktemp("inspect"),
                        "--duration", "300", "--no-theory")


def _inspect_json(path) -> dict:
    proc = run_cli("inspect", str(path), "--json")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_recomputation_is_independent_of_the_logged_metrics(short_run):
    """The errors come from the recorded state: moving one recorded car moves the recomputed error."""
    from sandbox.io.readback import final_errors, read_recording
    from sandbox.model.metrics import theory_errors

    rec = read_recording(short_run.rrd_path)
    th = final_errors(rec)
    assert th.max_level_gap_error_m == pytest.approx(short_run.summary["theory"]["max_level_gap_error_m"], rel=1e-9)
    y = rec.y_m[-1].copy()
    y[rec.levels[-1] == 4] -= 7.0  # push level 4 back by 7 m
    moved = theory_errors(rec.x_m[-1], y, rec.vx_mps[-1], rec.vy_mps[-1], rec.levels[-1], rec.leader_y_m[-1],
                          rec.leader_vy_mps[-1], rec.x_f[-1], rec.left_x_m[-1], rec.g_y_m[-1], rec.g_x_m[-1][0], 1.0)
    assert moved.max_level_gap_error_m > th.max_level_gap_error_m + 5.0


def test_inspect_text_report(short_run):
    proc = run_cli("inspect", str(short_run.rrd_path))
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "complete" in out and "INCOMPLETE" not in out
    assert "paper_steady" in out and "seed 7" in out and "rerun-sdk 0.41" in out
    assert "61 frames" in out and "12 cars" in out and "collisions: 0" in out
    assert "final theory errors at t = 300 s" in out


@pytest.mark.parametrize("fraction", [0.35, 0.7, 0.95])
def test_inspect_on_a_truncated_file_says_incomplete(short_run, tmp_path, fraction):
    data = short_run.rrd_path.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: int(len(data) * fraction)])
    proc = run_cli("inspect", str(cut), "--json")
    assert "Traceback" not in proc.stderr
    if proc.returncode == 2:  # so little is left that no run data precede the cut: a clean message
        assert "cut short" in proc.stderr
        return
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert not r["complete"]
    assert any("cut short" in p for p in r["problems"])
    assert r["frames"] <= 61
    text = run_cli("inspect", str(cut))
    assert text.returncode == 0 and "INCOMPLETE" in text.stdout


def test_inspect_rejects_what_is_not_a_recording(tmp_path):
    bad = tmp_path / "x.rrd"
    bad.write_text("hello")
    proc = run_cli("inspect", str(bad))
    assert proc.returncode == 2 and "not a rerun recording" in proc.stderr and "Traceback" not in proc.stderr
    proc = run_cli("inspect", str(tmp_path / "missing.rrd"))
    assert proc.returncode == 2 and "no such file" in proc.stderr


def test_validate_reports_every_problem_of_every_file(tmp_path):
    a = tmp_path / "a.yaml"
    a.write_text("name: a\ntime: {dt_s: -1, duration_s: 10}\nroad: {width_m: 10}\n"
                 "laws: {y: {b: 1}, x: {b: 1, k: 1, g_m: 1}}\nformation: {levels: 1, per_level: 1}\nfoo: 1\n")
    b = tmp_path / "b.yaml"
    b.write_text("name: b\n")
    proc = run_cli("validate", str(a), str(SCENARIOS / "paper_steady.yaml"), str(b))
    assert proc.returncode == 2
    err = proc.stderr
    assert f"{a}:6: foo: unknown key" in err and f"{a}:2: time.dt_s: must be > 0" in err
    assert f"{a}:4: laws.y.k: missing" in err
    assert f"{b}" in err and "time: missing" in err
    assert "2 of 3 scenario files have problems" in err
    assert "paper_steady.yaml: ok" in proc.stdout
    ok = run_cli("validate", str(SCENARIOS / "paper_steady.yaml"), str(SCENARIOS / "quick_convoy.yaml"))
    assert ok.returncode == 0, ok.stderr


def test_list_shows_the_shipped_scenarios():
    proc = run_cli("list", "--json")
    assert proc.returncode == 0, proc.stderr
    rows = {r["name"]: r for r in json.loads(proc.stdout)}
    assert "paper_steady" in rows and rows["paper_steady"]["valid"]
    assert rows["paper_steady"]["description"].startswith("The paper's Section VII example")
    names = {p.stem for p in SCENARIOS.glob("*.yaml") if not p.name.endswith(".sweep.yaml")}
    assert set(rows) == names
    text = run_cli("list")
    assert text.returncode == 0 and "paper_steady" in text.stdout


def test_every_event_of_a_tick_reads_back(tmp_path):
    """The obstacle switches both graphs on one tick: each switch event is read back,
    so inspect's count equals the run summary's (rows on `tick` alone kept one per tick)."""
    from sandbox.io.readback import read_recording

    # 300 s: past the rock that appears at t = 100 s (the tick whose both graphs switch at once) and the
    # switches of the cars steering round it
    run = run_scenario(SCENARIOS / "paper_obstacle.yaml", tmp_path, "--no-theory", "--duration", "300")
    rec = read_recording(run.rrd_path)
    switch_events = [e for e in rec.events if e.text.startswith("switch ")]
    sw = run.summary["switches"]
    assert len(switch_events) == sw["y"] + sw["x"] > 2
    ticks = [e.tick for e in switch_events]
    assert len(set(ticks)) < len(ticks)  # some tick carries more than one event


def test_a_corrupt_recording_is_named_as_the_user_gave_it(short_run, tmp_path):
    """A cut, damaged copy: the message names this file, not the salvaged prefix's temporary copy (the damaged
    payload is found before rerun's reader is given that copy: sandbox.io.rrd_check)."""
    data = bytearray(short_run.rrd_path.read_bytes()[: short_run.rrd_path.stat().st_size // 2])
    data[60_000:60_400] = b"\xab" * 400
    bad = tmp_path / "damaged.rrd"
    bad.write_bytes(bytes(data))
    proc = run_cli("inspect", str(bad))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"laneless: {bad}: the file is damaged: message ")
    assert "/tmp" not in proc.stderr.replace(str(bad), "")


def test_a_prefix_cut_before_the_first_frame_still_names_its_run(tmp_path):
    """The recorder's self-description is on disk when it is constructed, before any frame."""
    from sandbox.io.readback import read_recording
    from sandbox.io.scenario import load_scenario
    from sandbox.run.assembly import recorder_for

    scn = load_scenario(SCENARIOS / "quick_convoy.yaml")
    live = tmp_path / "live.rrd"
    recorder = recorder_for(scn, live, command=["test"])
    try:
        cut = tmp_path / "cut.rrd"
        cut.write_bytes(live.read_bytes())
    finally:
        recorder.close()
    rec = read_recording(cut)
    assert rec.name == "quick_convoy" and rec.properties["seed"] == str(scn.seed) and rec.n_frames == 0
    assert "the recording holds no frames" in rec.problems
    proc = run_cli("inspect", str(cut))
    assert proc.returncode == 0 and "scenario: quick_convoy" in proc.stdout and "recorded: no frames" in proc.stdout


# Last in this file: the session's paper_steady run (conftest) is still running in its child early on.
def test_inspect_recomputes_the_summary_errors_of_the_paper_run(paper_steady_run):
    r = _inspect_json(paper_steady_run.rrd_path)
    s = paper_steady_run.summary
    assert r["complete"] and r["problems"] == []
    for k, v in s["theory"].items():
        assert r["theory_final"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert r["frames"] == s["ticks"] // 50 + 1 and r["cars"] == 12 and r["duration_s"] == s["sim_time_s"]
    assert r["scenario"] == "paper_steady" and r["seed"] == 7 and r["status"] == "completed"
    assert r["collisions"]["count"] == sum(s["collisions"].values())
    assert r["graph_switches"]["per_tick_from_summary"] == s["switches"]
