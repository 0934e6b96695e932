"""Parameter sweeps: sweep files, local runs, failures, resume, the map.

The base scenario is the paper's formation cut to 20 s of simulated time, so
one variant costs about a second, most of it starting the variant's process.
"""

from __future__ import annotations

import csv
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS, local_cluster, run_cli, sigint_default

from sandbox.io.scenario import load_scenario
from sandbox.spec.scenario import ScenarioError
from sandbox.sweep.executors import LocalExecutor
from sandbox.sweep.plan import plan, validate_sweep
from sandbox.sweep.runner import run_sweep
from sandbox.sweep.spec import is_sweep_file, load_sweep_file
from sandbox.sweep.table import columns, read_table
from sandbox.sweep.variant import VariantTask, run_isolated, tasks_for

BASE = SCENARIOS / "paper_steady.yaml"


def write_sweep(folder: Path, body: str, name: str = "small.sweep.yaml") -> Path:
    path = folder / name
    path.write_text(f"scenario: {BASE}\nset: {{time.duration_s: 20, time.record_every: 100}}\n" + body)
    return path


def rows_of(table: Path) -> list[dict]:
    with open(table, newline="") as fh:
        return list(csv.DictReader(fh))


def without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


# --------------------------------------------------------------------------
# The sweep file
# --------------------------------------------------------------------------


def test_sweep_file_grid_random_and_order(tmp_path):
    path = write_sweep(tmp_path, """
grid:
  laws.y.b: [0.2, 0.4]
  laws.y.k: {log: [0.001, 0.004], num: 3}
random:
  samples: 2
  seed: 5
  params:
    seed: {integers: [0, 1000]}
    laws.W: {uniform: [0.9, 1.1]}
""")
    sw = load_sweep_file(path)
    assert sw.name == "small" and sw.params == ("laws.y.b", "laws.y.k", "seed", "laws.W")
    assert sw.grid[1].values == (0.001, 0.002, 0.004)
    variants = plan(sw)
    assert len(variants) == 2 * 3 * 2
    # Grid first key slowest, each grid point crossed with the same two samples.
    assert [v.values[0][1] for v in variants[:6]] == [0.2] * 6
    assert [v.values[1][1] for v in variants[:6]] == [0.001, 0.001, 0.002, 0.002, 0.004, 0.004]
    samples = {v.values[2:] for v in variants}
    assert len(samples) == 2
    for _, w in (s[1] for s in samples):
        assert 0.9 <= w <= 1.1
    # Seeded: the same file plans the same variants.
    assert plan(load_sweep_file(path)) == variants
    # Computed from the index, found from the table's cells (the resume key).
    assert list(variants) == [variants[i] for i in range(len(variants))] == variants[:]
    assert variants[-1] == variants[len(variants) - 1]
    assert all(variants.find(v.cells) == v for v in variants)
    assert variants.find(("0.3", "0.001", "1", "1.0")) is None
    # The overrides are exactly what --set would be given.
    task = next(tasks_for(sw, variants[:1], tmp_path, record=False))
    assert task.overrides[:2] == ("time.duration_s=20", "time.record_every=100")
    assert task.overrides[2:4] == ("laws.y.b=0.2", "laws.y.k=0.001")
    assert columns(sw)[:5] == ["variant", "laws.y.b", "laws.y.k", "seed", "laws.W"]


def test_a_huge_plan_is_not_built_to_be_used(tmp_path):
    """A 1,000 x 1,000 x 1,000 grid: its last variant and its size come without the product being made."""
    sw = load_sweep_file(write_sweep(tmp_path, "grid:\n  laws.y.b: {linear: [0.1, 1], num: 1000}\n"
                                               "  laws.y.k: {log: [0.0001, 0.01], num: 1000}\n"
                                               "  laws.W: {linear: [0.5, 1.5], num: 1000}\n"), max_variants=10**9)
    variants = plan(sw)
    assert len(variants) == 10**9
    last = variants[-1]
    assert last.index == 10**9 - 1 and last.values == (("laws.y.b", 1.0), ("laws.y.k", 0.01), ("laws.W", 1.5))
    assert variants.find(last.cells) == last
    assert variants[1234].values[2][1] == sw.grid[2].values[234] and variants[1234].values[1][1] == sw.grid[1].values[1]


@pytest.mark.parametrize("body, expected", [
    ("grid: {laws.y.b: [0.2, 0.2]}\n", "grid.laws.y.b: lists a value twice"),
    ("grid: {laws.y.b: {log: [0, 1], num: 3}}\n", "must be > 0 on a log scale"),
    ("grid: {'laws..b': [1]}\n", "must be a scenario key by dotted path"),
    ("grid: {time.duration_s: [1, 2]}\n", "grid.time.duration_s: is also given in set"),
    ("random: {samples: 2, params: {laws.W: {normal: [1, 2]}}}\n", "random.params.laws.W: must be one of"),
    ("grid: {laws.y.b: [1]}\nmeasure: [status]\n", "clashes with a column"),
    ("grid: {laws.y.b: [1]}\nresults: {format: xlsx}\n", "results.format: must be one of csv, parquet"),
    ("grid: {laws.y.b: [1]}\nbogus: 1\n", "bogus: unknown key"),
    ("measure: [max_level_gap_error_m]\n", "grid: missing: give a grid, random samples or both"),
])
def test_sweep_file_errors_name_the_key_and_line(tmp_path, body, expected):
    path = write_sweep(tmp_path, body)
    with pytest.raises(ScenarioError) as err:
        load_sweep_file(path)
    text = str(err.value)
    assert expected in text
    assert f"{path}:" in text


def test_sweep_files_are_told_apart_from_scenarios(tmp_path):
    path = write_sweep(tmp_path, "grid: {laws.y.b: [0.2]}\n")
    assert is_sweep_file(path) and not is_sweep_file(BASE)
    assert is_sweep_file(SCENARIOS / "paper_gains.sweep.yaml")
    with pytest.raises(ScenarioError, match="laneless sweep"):
        load_scenario(path)
    proc = run_cli("run", str(path))
    assert proc.returncode == 2
    assert "this is a sweep file, not a scenario: run it with `laneless sweep" in proc.stderr
    # `laneless check scenarios/*.yaml` matches sweep files too: they are skipped, not failed.
    proc = run_cli("check", str(path))
    assert proc.returncode == 0, proc.stderr
    assert "skipped (a sweep file, not a scenario: run it with `laneless sweep" in proc.stdout
    # validate checks a sweep as a sweep (the file, then every variant); analyze refuses it.
    proc = run_cli("validate", str(path), str(SCENARIOS / "paper_gains.sweep.yaml"))
    assert proc.returncode == 0, proc.stderr
    assert f"{path}: ok (sweep small: 1 variants of {BASE})" in proc.stdout
    assert "paper_gains.sweep.yaml: ok (sweep paper_gains: 49 variants" in proc.stdout
    bad = write_sweep(tmp_path, "grid: {laws.y.b: [0.4, 25.0]}\n", "bad.sweep.yaml")
    proc = run_cli("validate", str(bad))
    assert proc.returncode == 2 and "variant 1 (1 of 2): " in proc.stderr and "time.dt_s: the per-tick map is unstable for b = 25" in proc.stderr
    proc = run_cli("analyze", str(path))
    assert proc.returncode == 2 and "run it with `laneless sweep" in proc.stderr
    plain = tmp_path / "plain.yaml"
    plain.write_text(path.read_text())
    with pytest.raises(ScenarioError, match=r"must end in \.sweep\.yaml"):
        load_sweep_file(plain)


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.sweep.yaml")), ids=lambda p: p.name)
def test_every_shipped_sweep_validates_with_every_variant(path):
    sweep, problems = validate_sweep(path)
    assert problems == []
    assert len(plan(sweep)) >= 4


def test_the_example_sweep_validates():
    sw = load_sweep_file(SCENARIOS / "paper_gains.sweep.yaml")
    variants = plan(sw)
    assert len(variants) == 49
    bs = sorted({v.values[0][1] for v in variants})
    ks = sorted({v.values[1][1] for v in variants})
    assert 0.4 in bs and 0.001 in ks  # the paper's gains are on the grid
    for v in variants:  # every variant is a valid scenario
        load_scenario(BASE, list(next(tasks_for(sw, [v], Path("."), False)).overrides))


# --------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------


GAINS = """
grid:
  laws.y.b: [0.2, 0.8]
  laws.y.k: [0.001, 0.004]
measure: [max_level_gap_error_m, collisions.car_car, min_gap_m]
"""


@pytest.fixture(scope="module")
def gains_sweep(tmp_path_factory):
    """A 2 x 2 sweep over b and k, run once on two local workers: (sweep, SweepRun)."""
    folder = tmp_path_factory.mktemp("gains")
    sw = load_sweep_file(write_sweep(folder, GAINS))
    return sw, run_sweep(sw, LocalExecutor(2), folder / "local")


@pytest.mark.slow
def test_local_sweep_rows_match_a_direct_run(gains_sweep):
    """A row's figures equal those of the same scenario run here with the same --set overrides."""
    sw, res = gains_sweep
    rows = rows_of(res.table)
    assert [int(r["variant"]) for r in rows] == [0, 1, 2, 3]
    assert [(r["laws.y.b"], r["laws.y.k"]) for r in rows] == [
        ("0.2", "0.001"), ("0.2", "0.004"), ("0.8", "0.001"), ("0.8", "0.004")]
    assert res.counts == {"completed": 4} and not res.interrupted and res.ran == 4
    assert list(rows[0]) == columns(sw)

    from sandbox.run.guards import ContactGuard
    from sandbox.run.records import NullRecorder
    from sandbox.run.tick import simulate

    scn = load_scenario(BASE, ["time.duration_s=20", "time.record_every=100", "laws.y.b=0.8", "laws.y.k=0.004"])
    direct = simulate(scn, observers=[ContactGuard.for_scenario(scn, NullRecorder())]).summary()
    assert float(rows[3]["max_level_gap_error_m"]) == direct["theory"]["max_level_gap_error_m"]
    assert float(rows[3]["min_gap_m"]) == direct["contacts"]["min_gap_m"]
    # Different gains, different figures: the overrides reached the runs.
    assert len({r["max_level_gap_error_m"] for r in rows}) == 4


@pytest.mark.slow
def test_dask_cluster_gives_the_same_table(gains_sweep, tmp_path):
    """The same sweep on a dask.distributed LocalCluster (2 worker processes): identical table."""
    from sandbox.sweep.executors import DaskExecutor

    sw, local = gains_sweep
    with local_cluster(tmp_path, n_workers=2, threads_per_worker=1, processes=True) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        assert "2 worker threads" in ex.describe()
        res = run_sweep(sw, ex, tmp_path / "dask")
    assert res.counts == {"completed": 4}
    assert without_wall(rows_of(res.table)) == without_wall(rows_of(local.table))
    assert (tmp_path / "dask-tmp" / "dask-scratch-space").is_dir()  # (dask's scratch here, not in /tmp)


@pytest.mark.slow
def test_a_variant_past_its_time_limit_is_an_error_row(gains_sweep, tmp_path):
    sw, _ = gains_sweep
    task = next(tasks_for(sw, plan(sw)[:1], tmp_path, False))
    row = run_isolated(VariantTask(**{**task.__dict__, "timeout_s": 0.05}))
    assert row["status"] == "error" and "timed out after 0.05 s" in row["message"]
    assert row["variant"] == 0 and row["laws.y.b"] == "0.2"


@pytest.mark.slow
def test_cli_sweep_exit_code_failed_variant_and_checks(tmp_path):
    """An invalid variant is recorded and makes the exit code 1; ``check: true`` judges every run
    against its (overridden) ``expect:`` bounds as ``laneless check`` does."""
    path = write_sweep(tmp_path, """
grid:
  laws.y.b: [0.4, 25.0]
  expect.max_level_gap_error_m: [0.01, 1000]
measure: [max_level_gap_error_m]
check: true
""")
    path.write_text(path.read_text().replace(
        "set: {", "set: {expect.max_lateral_error_m: 1000, expect.max_speed_error_mps: 1000, "))
    proc = run_cli("sweep", str(path), "--workers", "2", "--out", str(tmp_path / "o"))
    assert proc.returncode == 1, proc.stderr
    assert "4 variants" in proc.stdout and "2 completed, 2 invalid" in proc.stdout
    assert "2 variant(s) did not run (2 invalid)" in proc.stderr
    tight, loose, bad, _ = rows_of(tmp_path / "o" / "results.csv")
    assert tight["status"] == loose["status"] == "completed"
    measured = float(tight["max_level_gap_error_m"])
    assert 0.01 < measured < 1000
    assert tight["check"] == f"fail: max_level_gap_error_m <= 0.01 (measured {measured})"
    assert loose["check"] == "pass"
    assert bad["status"] == "invalid" and bad["max_level_gap_error_m"] == "" and bad["check"] == ""
    assert "time.dt_s" in bad["message"] and "per-tick map is unstable" in bad["message"]
    # A sweep none of whose variants is a valid scenario is refused before anything runs.
    nothing = write_sweep(tmp_path, "grid: {laws.y.bogus: [1, 2]}\n", "nothing.sweep.yaml")
    proc = run_cli("sweep", str(nothing), "--out", str(tmp_path / "n"))
    assert proc.returncode == 2
    assert "no variant of this sweep is a valid scenario" in proc.stderr
    assert "variants 0, 1 (2 of 2): laws.y.bogus: unknown key" in proc.stderr
    # An unknown figure is refused before anything runs, with what is available.
    bad = write_sweep(tmp_path, "grid: {laws.y.b: [0.4]}\nmeasure: [max_levle_gap]\n", "bad.sweep.yaml")
    proc = run_cli("sweep", str(bad), "--out", str(tmp_path / "b"))
    assert proc.returncode == 2
    assert "figure 'max_levle_gap' is not in the run summary" in proc.stderr
    assert "theory.max_level_gap_error_m" in proc.stderr
    assert not (tmp_path / "b" / "results.csv").exists()


@pytest.mark.system
@pytest.mark.slow
def test_interrupted_sweep_resumes_without_rerunning_done_variants(tmp_path):
    path = write_sweep(tmp_path, "grid: {laws.y.k: [0.001, 0.002, 0.003, 0.004]}\n"
                                 "measure: [max_level_gap_error_m]\n")
    out = tmp_path / "out"
    table = out / "results.csv"
    proc = subprocess.Popen([sys.executable, "-m", "sandbox", "sweep", str(path), "--workers", "1",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if table.exists() and len(table.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "run the same command again to resume" in stderr
    first = rows_of(table)
    assert 1 <= len(first) < 4
    assert all(r["status"] == "completed" for r in first)  # the stopped variant is not in the table

    # A row cut short by a kill -9 is dropped and run again.
    with open(table, "a") as fh:
        fh.write("3,0.004,compl")
    proc = run_cli("sweep", str(path), "--workers", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert f"ran {4 - len(first)} of 4 variants ({len(first)} already in the table)" in proc.stdout
    assert "1 row(s) cut short by an earlier kill were dropped" in proc.stdout
    second = rows_of(table)
    assert [int(r["variant"]) for r in second] == list(range(4))
    assert second[: len(first)] == first  # done rows kept as they were (wall times too)
    proc = run_cli("sweep", str(path), "--out", str(out))
    assert "ran 0 of 4 variants (4 already in the table)" in proc.stdout
    assert rows_of(table) == second
    # Changing what every variant runs (here the fixed duration) makes the rows stale: refused.
    path.write_text(path.read_text().replace("time.duration_s: 20", "time.duration_s: 30"))
    proc = run_cli("sweep", str(path), "--out", str(out))
    assert proc.returncode == 2
    assert "was made with other runs than" in proc.stderr and "(the set: overrides changed)" in proc.stderr
    assert rows_of(table) == second


@pytest.mark.slow
def test_per_variant_recordings_have_unique_ids(tmp_path):
    path = write_sweep(tmp_path, "grid: {seed: [1, 2]}\nmeasure: [max_level_gap_error_m]\n"
                                 "results: {record: true}\n")
    sw = load_sweep_file(path)
    res = run_sweep(sw, LocalExecutor(2), tmp_path / "out")
    rows = rows_of(res.table)
    assert [r["recording"] for r in rows] == ["recordings/small-0000.rrd", "recordings/small-0001.rrd"]
    paths = [res.table.parent / r["recording"] for r in rows]
    assert len(set(paths)) == 2 and all(p.exists() and p.stat().st_size > 0 for p in paths)
    ids = {t.recording_id for t in tasks_for(sw, plan(sw), tmp_path, True)}
    assert len(ids) == 2
    # Each file carries its own id (read back with rerun's reader), and its variant's seed.
    from sandbox.io.readback import read_recording

    recs = [read_recording(p) for p in paths]
    assert {r.recording_id for r in recs} == ids
    assert [r.properties.get("seed") for r in recs] in (["1", "2"], [1, 2])
    other = load_sweep_file(write_sweep(tmp_path, "name: other\ngrid: {seed: [1, 2]}\n", "o.sweep.yaml"))
    assert not ids & {t.recording_id for t in tasks_for(other, plan(other), tmp_path, True)}


# --------------------------------------------------------------------------
# The map
# --------------------------------------------------------------------------


def _slowest_root(b: float, k: float, W: float) -> float:
    """Largest real part of the roots of lambda^2 + b W lambda + k W (every mu = W here)."""
    return max(r.real for r in np.roots([1.0, b * W, k * W]))


@pytest.mark.slow
def test_sweep_plot_draws_the_map_and_the_theory(gains_sweep, tmp_path):
    pytest.importorskip("matplotlib")
    import json

    from sandbox.sweep.plot import predicted

    _, res = gains_sweep
    out = res.table.parent
    png = tmp_path / "map.png"
    proc = run_cli("sweep-plot", str(out), "--x", "laws.y.b", "--y", "laws.y.k", "--metric",
                   "max_level_gap_error_m", "--png", str(png), "--threshold", "1.0")
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "stable everywhere on the map" in proc.stdout
    # The predicted margin per cell, against the paper's quadratic solved here independently.
    meta = json.loads((out / "sweep.json").read_text())
    for r in rows_of(res.table):
        margin, settle, duration, mus = predicted(meta, r, "y")
        b, k = float(r["laws.y.b"]), float(r["laws.y.k"])
        assert margin == pytest.approx(_slowest_root(b, k, 1.0), rel=1e-9)
        assert settle == pytest.approx(math.log(50.0) / -margin, rel=1e-9)
        assert duration == 20.0
    proc = run_cli("sweep-plot", str(out), "--x", "laws.y.b", "--y", "nope", "--metric", "max_level_gap_error_m")
    assert proc.returncode == 2 and "--y nope: not a column" in proc.stderr


def test_validate_sweep_reports_variant_problems_once(tmp_path):
    path = write_sweep(tmp_path, "grid: {laws.y.b: [0.4, 25.0, 30.0]}\n")
    sweep, lines = validate_sweep(path)
    assert len(plan(sweep)) == 3 and len(lines) == 2
    assert lines[0].startswith(f"{path}: variant 1 (1 of 3): ")
    assert "time.dt_s: the per-tick map is unstable for b = 25" in lines[0]
    assert validate_sweep(SCENARIOS / "paper_gains.sweep.yaml")[1] == []


@pytest.mark.slow
def test_parquet_copy_of_the_table(gains_sweep, tmp_path):
    """format: parquet also writes results.parquet (here on a resumed sweep with nothing left to run)."""
    pq = pytest.importorskip("pyarrow.parquet")
    import dataclasses
    import shutil

    sw, res = gains_sweep
    out = tmp_path / "copy"
    shutil.copytree(res.table.parent, out)
    again = run_sweep(dataclasses.replace(sw, format="parquet"), LocalExecutor(1), out)
    assert again.ran == 0 and again.skipped == 4
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["laws.y.b"] for r in table] == [0.2, 0.2, 0.8, 0.8]
    assert [r["max_level_gap_error_m"] for r in table] == [float(r["max_level_gap_error_m"])
                                                          for r in rows_of(res.table)]


@pytest.mark.slow
def test_measured_and_predicted_stability_agree_on_a_cyclic_graph(tmp_path):
    """The hand-drawn cyclic X graph (complex Laplacian eigenvalues 1 +- 0.974i): gains either side
    of the Ren-Atkins bound b^2/k > Im(mu)^2 / (Re(mu) |mu|^2). The margin drawn on the map is
    checked against the quadratic solved here; the runs diverge exactly on the predicted side."""
    base = SCENARIOS / "cyclic_lateral_graph.yaml"
    if not base.exists():
        pytest.skip("needs scenarios/cyclic_lateral_graph.yaml")
    pytest.importorskip("matplotlib")
    import json

    from sandbox.sweep.plot import predicted

    path = tmp_path / "cyc.sweep.yaml"
    path.write_text(f"scenario: {base}\nset: {{time.duration_s: 200}}\n"
                    "grid: {laws.x.b: [0.1, 0.4], laws.x.k: [0.05]}\nmeasure: [max_lateral_error_m]\n")
    res = run_sweep(load_sweep_file(path), LocalExecutor(2), tmp_path / "out")
    meta = json.loads((tmp_path / "out" / "sweep.json").read_text())
    unstable, stable = rows_of(res.table)
    # Theory, independently: mu = 1 +- 0.974i from the graph's reduced Laplacian, roots of the quadratic.
    L = np.array([[1.0, 0, 0, -0.9], [-1, 1, 0, 0], [0, -1, 1, 0], [0, 0, -1, 1]])
    mus = np.linalg.eigvals(L)
    for row in (unstable, stable):
        b, k = float(row["laws.x.b"]), float(row["laws.x.k"])
        expected = max(r.real for mu in mus for r in np.roots([1.0, b * mu, k * mu]))
        assert predicted(meta, row, "x")[0] == pytest.approx(expected, rel=1e-6, abs=1e-9)
    assert predicted(meta, unstable, "x")[0] > 0 > predicted(meta, stable, "x")[0]
    # Physics: the predicted-unstable gains diverge (a guard stops the run, or the error is huge).
    assert unstable["status"] == "fault" or float(unstable["max_lateral_error_m"]) > 10
    assert stable["status"] == "completed" and float(stable["max_lateral_error_m"]) < 1
    proc = run_cli("sweep-plot", str(tmp_path / "out"), "--x", "laws.x.b", "--y", "laws.x.k",
                   "--metric", "max_lateral_error_m", "--png", str(tmp_path / "m.png"))
    assert proc.returncode == 0 and "stability boundary drawn" in proc.stdout, proc.stdout + proc.stderr


@pytest.mark.slow
def test_retry_failed_reruns_only_failed_rows_and_foreign_rows_are_kept(gains_sweep, tmp_path):
    import shutil

    sw, res = gains_sweep
    out = tmp_path / "copy"
    shutil.copytree(res.table.parent, out)
    rows = rows_of(out / "results.csv")
    header = list(rows[0])
    broken = dict(rows[2], status="error", message="worker process died (killed by signal 9)",
                  max_level_gap_error_m="")
    foreign = dict(rows[0], variant="9", **{"laws.y.b": "0.3"})
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, header, lineterminator="\n")
        w.writeheader()
        w.writerows([rows[0], rows[1], broken, rows[3], foreign])
    plain = run_sweep(sw, LocalExecutor(1), out)
    assert plain.ran == 0 and plain.foreign_rows == 1  # an error row counts as done without the flag
    again = run_sweep(sw, LocalExecutor(1), out, retry_failed=True)
    assert again.ran == 1 and again.skipped == 3 and again.foreign_rows == 1
    after = rows_of(out / "results.csv")
    assert without_wall(after[:4]) == without_wall(rows)
    assert after[:2] == rows[:2] and after[3] == rows[3]  # untouched rows kept as they were
    assert after[4]["laws.y.b"] == "0.3"


def test_read_table_drops_cut_rows(tmp_path):
    t = tmp_path / "r.csv"
    t.write_text("variant,a,status\n0,1,completed\n1,2,comp")
    header, rows, broken = read_table(t)
    assert header == ["variant", "a", "status"] and len(rows) == 1 and broken == 1


def test_a_short_figure_name_means_the_shallowest_summary_path():
    from sandbox.sweep.variant import resolve_figure

    figures = {"theory.max_level_gap_error_m": 1.0, "analysis.equilibrium.measured.max_level_gap_error_m": 2.0,
               "contacts.min_gap_m": 3.0, "ideal.min_gap_m": 4.0, "sim_time_s": 5.0}
    assert resolve_figure(figures, "max_level_gap_error_m") == "theory.max_level_gap_error_m"
    assert resolve_figure(figures, "measured.max_level_gap_error_m").startswith("analysis.")
    assert resolve_figure(figures, "sim_time_s") == "sim_time_s"
    with pytest.raises(KeyError, match="ambiguous: contacts.min_gap_m, ideal.min_gap_m"):
        resolve_figure(figures, "min_gap_m")
    with pytest.raises(KeyError, match="did you mean theory.max_level_gap_error_m"):
        resolve_figure(figures, "max_levle_gap")


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.sweep.yaml")), ids=lambda p: p.name)
def test_every_shipped_sweep_measures_figures_the_run_summary_has(path):
    """With the default run's observers (theory monitor, ideal twin) every measure: name resolves."""
    from sandbox.sweep.runner import check_measure, probe_figures

    sweep = load_sweep_file(path)
    figures = probe_figures(sweep)
    assert any(f.startswith("analysis.") for f in figures) and "theory.max_level_gap_error_m" in figures
    check_measure(sweep, figures)
