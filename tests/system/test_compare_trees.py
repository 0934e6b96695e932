"""benchmarks/compare_trees.py: each tree's own interpreter runs each benchmark in the tree's folder, and the
table shows each tree's figures from the JSON its benchmarks printed (two stand-in trees whose "python" prints
canned rows)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
from conftest import script_module


def _module():
    return script_module("benchmarks/compare_trees.py", "_compare_trees")


def _tree(tmp_path: Path, name: str, scale: float) -> Path:
    """A stand-in checkout: its .venv/bin/python answers each benchmark with rows whose ratios are ``scale`` times
    a base figure, and writes where it ran; .venv/bin/laneless does nothing."""
    tree = tmp_path / name
    bindir = tree / ".venv" / "bin"
    bindir.mkdir(parents=True)
    rows = {
        "bench.py": [{"n": n, "ratio_to_bare": scale * r, "ratio_to_no_theory": scale * 1.1,
                      "world_ratio_to_bare": scale * 1.2, "peak_rss_mib": 100.0 * scale}
                     for n, r in ((1000, 9.0), (10000, 4.0))],
        "bench100k": [{"n": 100000, "ratio_to_bare": scale * 3.0, "ratio_to_no_theory": scale * 1.2,
                       "world_ratio_to_bare": scale, "peak_rss_mib": 1000.0 * scale}],
        "sumo_platoon.py": [{"default_over_sumo_loop": scale * 1.05}],
        "sweep_overhead.py": [{"per_variant_overhead_s": scale * 0.2}],
        "theory_opcodes.py": [{"opcodes_per_tick": scale * 2400.0}],
    }
    script = f"""#!/usr/bin/env python3
import json, os, sys
rows = json.loads({json.dumps(json.dumps(rows))})
args = sys.argv[1:]
open(os.path.join({str(tree)!r}, "ran.txt"), "a").write(os.getcwd() + " " + " ".join(args) + "\\n")
key = os.path.basename(args[0])
if key == "bench.py" and "100000" in args:
    key = "bench100k"
print("a line that is no JSON")
for r in rows[key]:
    print(json.dumps(r))
"""
    for exe, text in (("python", script), ("laneless", "#!/bin/sh\nexit 0\n")):
        p = bindir / exe
        p.write_text(text)
        p.chmod(p.stat().st_mode | stat.S_IEXEC)
    return tree


@pytest.mark.skipif(os.name != "posix", reason="stand-in interpreters are shell-executable scripts")
def test_the_table_shows_each_trees_figures_from_its_own_runs(tmp_path, capsys):
    before, after = _tree(tmp_path, "before", 1.0), _tree(tmp_path, "after", 0.5)
    (after / "benchmarks").mkdir()
    (after / "benchmarks" / "theory_opcodes.py").write_text("")  # (the stand-in python answers for it)
    assert _module().main([str(before), str(after), "--rounds", "2", "--startups", "1"]) == 0
    out = capsys.readouterr().out
    lines = {ln.split("  ")[0].strip(): ln for ln in out.splitlines()}
    # two rounds of the 1,000-car benchmark in each tree: its ratio twice, each tree its own
    assert "9.00, 9.00" in lines["switching 1,000: default / bare step"]
    assert "4.50, 4.50" in lines["switching 1,000: default / bare step"]
    assert "1.05, 1.05" in lines["platoon: default laneless run / SUMO (loop car-steps/s)"]
    assert "1.50" in lines["switching 100,000: default / bare step"]
    assert "0.100" in lines["a sweep's overhead a variant [s]"]
    # the opcode count only where the tree has the benchmark (the one from before it has none)
    assert lines["the theory's Python opcodes a tick at 1,000 cars"].split()[-3:] == ["-", "1200", "reported"]
    for tree in (before, after):
        ran = (tree / "ran.txt").read_text().splitlines()
        assert all(line.startswith(str(tree)) for line in ran)  # in the tree's own folder
        assert sum("sumo_platoon.py" in line for line in ran) == 2 and sum("100000" in line for line in ran) == 1


def test_a_tree_without_its_venv_is_named(tmp_path):
    (tmp_path / "bare").mkdir()
    with pytest.raises(SystemExit, match="no .venv/bin/python"):
        _module().main([str(tmp_path / "bare"), str(tmp_path / "bare")])
