"""benchmarks/startup.py: the timed runs leave PYTHONDONTWRITEBYTECODE out of their environment (unless
--keep-env), one untimed run comes first, and a failing command is named (a stand-in laneless that writes what
it was given)."""

from __future__ import annotations

import json
import os
import stat
import sys
from pathlib import Path

import pytest
from conftest import script_module


def _module():
    return script_module("benchmarks/startup.py", "_startup_bench")


def _stand_in(tmp_path: Path, code: int = 0) -> tuple[Path, Path]:
    """A laneless that appends its arguments and whether PYTHONDONTWRITEBYTECODE reached it, then exits ``code``."""
    log = tmp_path / "calls.txt"
    exe = tmp_path / "laneless"
    exe.write_text(f"""#!{sys.executable}
import os, sys
with open({str(log)!r}, "a") as f:
    f.write(" ".join(sys.argv[1:]) + " | " + ("set" if "PYTHONDONTWRITEBYTECODE" in os.environ else "unset") + "\\n")
if {code}:
    print("no such scenario", file=sys.stderr)
raise SystemExit({code})
""")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return exe, log


@pytest.mark.skipif(os.name != "posix", reason="the stand-in is an executable script")
def test_the_runs_get_the_bytecode_cache_unless_asked(tmp_path, capsys, monkeypatch):
    exe, log = _stand_in(tmp_path)
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    assert _module().main(["--runs", "3", "--laneless", str(exe), "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["runs"] == 3 and res["dropped_no_bytecode"] is True
    assert 0 < res["min_s"] <= res["median_s"] <= res["max_s"]
    calls = log.read_text().splitlines()
    assert len(calls) == 4  # one untimed, three timed
    assert all(c == "run quick_convoy --duration 1 --no-record | unset" for c in calls)

    log.unlink()
    assert _module().main(["--runs", "1", "--laneless", str(exe), "--keep-env", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["dropped_no_bytecode"] is False
    assert [c.split(" | ")[1] for c in log.read_text().splitlines()] == ["set", "set"]


@pytest.mark.skipif(os.name != "posix", reason="the stand-in is an executable script")
def test_record_times_the_run_writing_its_recording(tmp_path, capsys):
    exe, log = _stand_in(tmp_path)
    assert _module().main(["--runs", "2", "--laneless", str(exe), "--record", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["target_s"] is None and "--no-record" not in res["command"]
    calls = [c.split(" | ")[0].split() for c in log.read_text().splitlines()]
    assert len(calls) == 3
    assert all(c[:5] == ["run", "quick_convoy", "--duration", "1", "--out"] and len(c) == 6 for c in calls)
    assert all(Path(c[5]).name == "startup.rrd" and not Path(c[5]).parent.exists() for c in calls)  # (removed after)
    assert _module().RUN_ARGS[-1] == "--no-record"


@pytest.mark.skipif(os.name != "posix", reason="the stand-in is an executable script")
def test_a_failing_run_is_named(tmp_path):
    exe, _ = _stand_in(tmp_path, code=2)
    with pytest.raises(SystemExit, match=r"exited with 2: no such scenario"):
        _module().main(["--runs", "2", "--laneless", str(exe)])



@pytest.mark.skipif(os.name != "posix", reason="the stand-in is an executable script")
def test_against_times_two_commands_in_alternating_pairs(tmp_path, capsys):
    log = tmp_path / "order.txt"
    exes = []
    for name in ("first", "second"):
        exe = tmp_path / name
        exe.write_text(f"#!{sys.executable}\nwith open({str(log)!r}, 'a') as f:\n    f.write({name!r} + '\\n')\n")
        exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
        exes.append(str(exe))
    assert _module().main(["--runs", "3", "--laneless", exes[0], "--against", exes[1], "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["runs"] == 3 and res["against"]["runs"] == 3 and res["against"]["command"] == exes[1]
    assert 0 <= res["against"]["faster_pairs"] <= 3
    # one untimed start of each, then the pairs, the order swapped every pair
    assert log.read_text().split() == ["first", "second", "first", "second", "second", "first", "first", "second"]
