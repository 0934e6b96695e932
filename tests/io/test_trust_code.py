"""A scenario and a recording are data (issue 20, item 1): reading one never imports the code it names.

The measured cases: a module beside the scenario, named by ``laws.y.model: "<module>:law"``, writes a
marker file when it is imported. ``validate``, ``analyze``, ``show``, ``list``, ``inspect``, ``figures``,
``snapshot``, ``sweep --dry-run`` and ``sandbox.load_scenario`` must not create it, even with the
module importable (its folder on ``sys.path``: ``python -m`` puts the current folder there, and the old
advice was ``PYTHONPATH=.``); ``laws.y.model: "this:x"`` must not print the Zen of Python; ``run``,
``check``, ``sweep`` and the Python API import it only with ``--trust-code`` / ``trust_code=True``
(exit 2 and one line without it), and the opt-in travels with a sweep to its local and Dask workers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from conftest import local_cluster

import sandbox
from sandbox.cli import main

ROOT = Path(__file__).resolve().parents[2]
HINT = "reading a scenario never runs code: pass --trust-code (or trust_code=True) to import it"
#: Unique per test session: a module once imported is cached in sys.modules and would not run again.
MOD = f"evil_import_{uuid.uuid4().hex[:8]}"


def _scenario(model: str, name: str = "evil") -> str:
    """quick_convoy, 2 s, with ``laws.y.model`` set to ``model``."""
    text = (ROOT / "scenarios" / "quick_convoy.yaml").read_text(encoding="utf-8")
    text = text.replace("name: quick_convoy", f"name: {name}").replace("duration_s: 60", "duration_s: 2")
    old = "  y: {b: 1.2, k: 0.36, g_m: 20}"
    assert old in text
    return text.replace(old, f'  y: {{b: 1.2, k: 0.36, g_m: 20, model: "{model}"}}')


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """A folder with the module, its scenario, a sweep of it and a recording of it (made trusting it)."""
    d = tmp_path_factory.mktemp("trust")
    marker = d / "MARKER"
    (d / f"{MOD}.py").write_text(
        f"import pathlib\npathlib.Path({str(marker)!r}).write_text('imported')\n"
        "import numpy as np\n\ndef law(inp, params):\n    return np.zeros_like(inp.y_m)\n")
    (d / "evil.yaml").write_text(_scenario(f"{MOD}:law"))
    (d / "zen.yaml").write_text(_scenario("this:x", "zen"))
    (d / "evil.sweep.yaml").write_text(
        "name: evil_sweep\ndescription: two variants of a scenario whose law is local code\nscenario: evil.yaml\n"
        "grid:\n  laws.y.b: [1.0, 1.2]\nmeasure:\n  - contacts.min_gap_m\n"
        "results:\n  dir: out\n  format: csv\n  record: false\n")
    sys.path.insert(0, str(d))
    try:
        sandbox.run_scenario(str(d / "evil.yaml"), out=d / "evil.rrd", trust_code=True, theory=False)
    finally:
        sys.path.remove(str(d))
        sys.modules.pop(MOD, None)
    assert marker.exists()  # the law ran when trusted: the marker is a faithful witness
    marker.unlink()
    return d


@pytest.fixture
def beside(case, monkeypatch):
    """In the case's folder with it on sys.path (the module importable, as under ``python -m`` or
    ``PYTHONPATH=.``), the marker absent and the module not yet imported; forgets it again after."""
    monkeypatch.chdir(case)
    monkeypatch.syspath_prepend(str(case))
    (case / "MARKER").unlink(missing_ok=True)
    sys.modules.pop(MOD, None)
    yield case
    sys.modules.pop(MOD, None)
    (case / "MARKER").unlink(missing_ok=True)


def _imported(case: Path) -> bool:
    return (case / "MARKER").exists() or MOD in sys.modules


@pytest.mark.parametrize("argv", [
    ["validate", "evil.yaml"],
    ["analyze", "evil.yaml"],
    ["analyze", "evil.yaml", "--json"],
    ["show", "evil.yaml", "--yaml"],
    ["list", "--dir", "."],
    ["inspect", "evil.rrd"],
    ["inspect", "evil.rrd", "--json"],
    ["figures", "evil.rrd", "--out", "figs"],
    ["sweep", "evil.sweep.yaml", "--dry-run"],
    ["validate", "evil.sweep.yaml"],
], ids=lambda a: " ".join(a))
def test_reading_a_scenario_or_a_recording_never_imports_its_law(beside, argv, capsys):
    assert main(argv) == 0, capsys.readouterr().err
    assert not _imported(beside)


def test_snapshot_of_the_recording_does_not_import_its_law(beside, capsys):
    main(["snapshot", "evil.rrd", "--png", "s.png"])  # with or without a Vulkan driver: never the law
    assert not _imported(beside)


def test_load_scenario_from_a_notebook_beside_the_module_does_not_import_it(beside):
    scn = sandbox.load_scenario("evil.yaml")
    assert scn.laws.y.model == f"{MOD}:law"
    assert not _imported(beside)


@pytest.mark.system
@pytest.mark.slow
def test_python_dash_m_with_and_without_pythonpath_does_not_import_it(case):
    """The measured commands as a user types them: ``python -m`` puts the current folder on sys.path."""
    for env_extra in ({}, {"PYTHONPATH": "."}):
        env = {**os.environ, **env_extra}
        if not env_extra:
            env.pop("PYTHONPATH", None)
        r = subprocess.run([sys.executable, "-m", "sandbox", "validate", "evil.yaml"], cwd=case, env=env,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and "evil.yaml: ok" in r.stdout, r.stderr
        assert not (case / "MARKER").exists(), env_extra
        r = subprocess.run([sys.executable, "-m", "sandbox", "inspect", "evil.rrd"], cwd=case, env=env,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert not (case / "MARKER").exists(), env_extra


def test_an_installed_module_named_by_a_scenario_is_not_imported_either(beside, capsys):
    """``laws.y.model: "this:x"``: validating printed the Zen of Python (importing ``this`` runs it)."""
    assert main(["validate", "zen.yaml"]) == 0
    assert main(["analyze", "zen.yaml"]) == 0
    assert main(["run", "zen.yaml", "--no-record"]) == 2
    out = capsys.readouterr()
    assert "Beautiful is better than ugly" not in out.out + out.err
    assert "laws.y.model 'this:x' is code, not imported: run it with --trust-code" in out.out  # validate says so
    assert out.err.strip() == f"zen.yaml: laws.y.model: 'this:x' is code; {HINT}"


def test_a_missing_module_is_named_without_importing_anything(beside, capsys):
    assert main(["validate", "evil.yaml", "--set", "laws.y.model=no_such_pkg_xyz.laws:accel"]) == 2
    err = capsys.readouterr().err
    assert "laws.y.model" in err and "'no_such_pkg_xyz'" in err and "not installed or on PYTHONPATH" in err


def test_run_without_the_opt_in_exits_2_with_one_line_and_writes_nothing(beside, capsys):
    assert main(["run", "evil.yaml", "--summary", "s.json"]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [f"evil.yaml: laws.y.model: '{MOD}:law' is code; {HINT}"]
    assert not _imported(beside)
    assert not (beside / "s.json").exists() and not (beside / "recordings").exists()


def test_run_with_trust_code_imports_and_runs_the_law(beside, capsys):
    assert main(["run", "evil.yaml", "--no-record", "--summary", "s.json", "--trust-code"]) == 0
    assert (beside / "MARKER").exists()
    assert json.loads((beside / "s.json").read_text())["law"]["y"] == f"{MOD}:law"


def test_check_refuses_untrusted_code_as_bad_input_and_runs_it_when_trusted(beside, capsys):
    assert main(["check", "evil.yaml"]) == 2
    out = capsys.readouterr()
    assert "BAD INPUT" in out.out and f"'{MOD}:law' is code" in out.err
    assert not _imported(beside)
    assert main(["check", "evil.yaml", "--trust-code"]) == 0
    assert (beside / "MARKER").exists()


def test_the_api_needs_trust_code_for_a_scenario_law(beside):
    scn = sandbox.load_scenario("evil.yaml")
    with pytest.raises(sandbox.ScenarioError, match="is code; reading a scenario never runs code"):
        sandbox.Run(scn, max_ticks=2)
    with pytest.raises(sandbox.ScenarioError):
        sandbox.run_scenario(scn, max_ticks=2)
    assert not _imported(beside)
    out = sandbox.run_scenario(scn, max_ticks=5, trust_code=True)
    assert out.summary()["law"]["y"] == f"{MOD}:law" and (beside / "MARKER").exists()


def test_a_law_named_in_python_or_replacing_the_scenarios_needs_no_opt_in(beside):
    scn = sandbox.load_scenario("evil.yaml")
    run = sandbox.Run(scn, law_y="consensus", max_ticks=2)  # the scenario's law is not used: not imported
    assert run.step() and not _imported(beside)
    out = sandbox.run_scenario("quick_convoy", law_y=f"{MOD}:law", max_ticks=2)  # the caller's own choice, in code
    assert out.summary()["law"]["y"] == f"{MOD}:law" and (beside / "MARKER").exists()


def test_the_engine_refuses_an_untrusted_law_too(beside):
    """Below the API (sandbox.run.tick): the default is not to import."""
    from sandbox.run.laws import UntrustedCode
    from sandbox.run.tick import simulate

    with pytest.raises(UntrustedCode):
        simulate(sandbox.load_scenario("evil.yaml"), max_ticks=1)
    assert not _imported(beside)


def test_analyze_names_the_law_it_did_not_import(beside, capsys):
    assert main(["analyze", "evil.yaml"]) == 0
    text = capsys.readouterr().out
    assert f"laws.y.model '{MOD}:law': not imported" in text and "Y: STABLE" in text
    assert main(["analyze", "evil.yaml", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["law"]["not_imported"] == {"y": f"{MOD}:law"}
    assert not _imported(beside)


def test_a_recordings_scenario_reads_back_where_its_law_is_not_installed():
    from sandbox.io.readback import _scenario_spec

    spec = _scenario_spec(_scenario("gone_module_xyz:law"), {})
    assert spec is not None and spec.laws.y.model == "gone_module_xyz:law"


def test_a_sweep_without_the_opt_in_is_refused_before_anything_runs(beside, capsys):
    assert main(["sweep", "evil.sweep.yaml"]) == 2
    assert capsys.readouterr().err.strip() == f"evil.yaml: laws.y.model: '{MOD}:law' is code; {HINT}"
    assert not _imported(beside) and not (beside / "out" / "results.csv").exists()


def test_a_worker_refuses_a_task_without_the_opt_in(beside):
    from sandbox.sweep.plan import plan
    from sandbox.sweep.spec import load_sweep_file
    from sandbox.sweep.variant import run_variant, tasks_for

    sw = load_sweep_file("evil.sweep.yaml")
    task = next(iter(tasks_for(sw, plan(sw)[:1], beside, False)))
    row = run_variant(task)
    assert row["status"] == "invalid" and "is code" in row["message"] and not _imported(beside)


def test_trust_travels_with_a_sweep_to_local_workers(beside):
    from sandbox.sweep.executors import LocalExecutor
    from sandbox.sweep.runner import run_sweep
    from sandbox.sweep.spec import load_sweep_file

    res = run_sweep(load_sweep_file("evil.sweep.yaml"), LocalExecutor(1), beside / "local", trust_code=True)
    assert res.counts == {"completed": 2}
    assert (beside / "MARKER").exists()  # imported in the worker processes


@pytest.mark.slow
def test_trust_travels_with_a_sweep_to_dask_workers(beside, tmp_path):
    from sandbox.sweep.executors import DaskExecutor
    from sandbox.sweep.runner import run_sweep
    from sandbox.sweep.spec import load_sweep_file

    sw = load_sweep_file("evil.sweep.yaml")
    with local_cluster(tmp_path, n_workers=1, threads_per_worker=1, processes=False) as cluster:
        res = run_sweep(sw, DaskExecutor(cluster.scheduler_address), beside / "dask", trust_code=True)
    assert res.counts == {"completed": 2}
    assert (beside / "MARKER").exists()
    assert (tmp_path / "dask-tmp" / "dask-scratch-space").is_dir()  # (dask's scratch here, not in /tmp)
