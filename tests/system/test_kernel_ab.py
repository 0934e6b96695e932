"""benchmarks/kernel_ab.py: the calls captured from a run are replayed on two builds (here this tree's, loaded a second
time under another name) with the same bits, every kernel the run calls is timed, and a build that writes other bits
is told apart."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import script_module

from sandbox.model import kernels

pytestmark = pytest.mark.skipif(not kernels.available(), reason="the compiled kernels are not built")


def _module():
    return script_module("benchmarks/kernel_ab.py", "_kernel_ab")


def test_this_build_against_itself_gives_the_same_bits(capsys):
    ab = _module()
    assert ab.main([kernels._kernels.__file__, "--cars", "196", "--ticks", "12", "--rounds", "2", "--calls", "2",
                    "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    names = {r["kernel"] for r in rows}
    assert {"held_pair", "consensus_law", "axis_update", "cert_switch"} <= names
    assert all(r["same_bits"] and r["this_us"] > 0 and r["other_us"] > 0 for r in rows)


def test_a_kernel_that_writes_other_bits_is_told_apart():
    ab = _module()

    def one(out, x):
        out[:] = x * 2.0
        return float(out.sum())

    def other(out, x):
        out[:] = x * 2.0
        out[-1] = np.nextafter(out[-1], np.inf)  # one bit of one value
        return float(out[:-1].sum() + x[-1] * 2.0)

    args = (np.zeros(4), np.arange(4.0))
    assert ab.outcome(one, args) == ab.outcome(one, args)
    assert ab.outcome(one, args) != ab.outcome(other, args)
    assert args[0].tobytes() == np.zeros(4).tobytes()  # (the calls got copies)


def test_an_unknown_kernel_or_a_missing_build_is_named(tmp_path):
    ab = _module()
    with pytest.raises(SystemExit, match="no such kernel: nope"):
        ab.main([kernels._kernels.__file__, "--kernels", "nope"])
    with pytest.raises(SystemExit, match="no such file"):
        ab.main([str(tmp_path / "missing.so")])
