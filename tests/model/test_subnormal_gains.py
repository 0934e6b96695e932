"""A gain so small that its square underflows (b = 5e-324, a valid positive number) gives answers, not
tracebacks: `laneless analyze` raised LinAlgError in the common Lyapunov search and ZeroDivisionError in the
string gain's closed form (fuzz seed 2, case 4121)."""

from __future__ import annotations

import math

import numpy as np

from sandbox.cli import main
from sandbox.model.analysis.switching import common_lyapunov
from sandbox.model.graphs import make_graph
from sandbox.model.string_stability import string_gain

TINY = 5e-324


def test_the_string_gains_root_has_its_limit_when_b_squared_underflows():
    g = string_gain(TINY, 0.05, 1.0)
    assert math.isclose(g.peak_rad_s, math.sqrt(0.05), rel_tol=1e-12)  # x -> q as p -> 0 ((S2))
    assert g.peak > 1e15  # undamped: the peak grows without bound as b -> 0
    # and a normal gain is the closed form as it was, bit for bit
    p, q = 0.4, 0.001
    assert string_gain(p, q, 1.0).peak_rad_s == math.sqrt(q * q * (math.sqrt(1 + 2 * p * p / q) - 1) / (p * p))


def test_no_common_lyapunov_function_of_this_form_for_a_subnormal_gain():
    g = make_graph(np.array([2, 0]), np.array([0, 1]), np.array([1.0, 1.0]), 3)  # leader (node 2) -> car 0 -> car 1
    cert = common_lyapunov([g], 2, k=0.05, b=TINY)
    assert not cert.found and "not finite" in cert.detail


def test_a_lapack_failure_is_no_proof_not_a_traceback(monkeypatch):
    def no_convergence(a):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    g = make_graph(np.array([2, 0]), np.array([0, 1]), np.array([1.0, 1.0]), 3)  # leader (node 2) -> car 0 -> car 1
    assert common_lyapunov([g], 2, k=0.05, b=0.4).found  # the dense search's answer when LAPACK converges
    monkeypatch.setattr(np.linalg, "eigvalsh", no_convergence)
    cert = common_lyapunov([g], 2, k=0.05, b=0.4)
    assert not cert.found and cert.worst_eig == math.inf


def test_analyze_answers_with_a_subnormal_gain(tmp_path, capsys):
    case = tmp_path / "tiny.yaml"
    case.write_text("""name: tiny_b
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 10}
road: {width_m: 12, boundary: left}
leader: {speed_mps: 5.0}
laws: {W: 1.0, y: {b: 5e-324, k: 0.05, g_m: 15}, x: {b: 0.8, k: 0.05, g_m: 4}}
cars: [{id: 1, x_m: 4, y_m: 50, vy_mps: 5, x_f: 1}, {id: 2, x_m: 8, y_m: 30, vy_mps: 5, x_f: 2}]
""")
    code = main(["analyze", str(case)])
    out = capsys.readouterr()
    assert code in (0, 1), out.err
    assert "Traceback" not in out.err
    assert "common Lyapunov function" in out.out
