"""The ``laneless`` command runs numpy's BLAS on one thread unless the user chose a number (sandbox/cli)."""

from __future__ import annotations

import os
import sys

import pytest

import sandbox.cli as cli


@pytest.fixture
def clean_env(monkeypatch):
    for var in cli._BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    return monkeypatch


def test_one_thread_when_numpy_is_not_yet_imported(clean_env):
    clean_env.delitem(sys.modules, "numpy", raising=False)
    cli.one_blas_thread()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"


@pytest.mark.parametrize("var", ["OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS"])
def test_a_number_the_user_chose_wins(clean_env, var):
    clean_env.delitem(sys.modules, "numpy", raising=False)
    clean_env.setenv(var, "2")
    cli.one_blas_thread()
    assert os.environ[var] == "2"
    assert var == "OPENBLAS_NUM_THREADS" or "OPENBLAS_NUM_THREADS" not in os.environ


def test_left_alone_once_numpy_is_imported(clean_env):
    import numpy  # noqa: F401  (the point is that it is imported)

    cli.one_blas_thread()
    assert "OPENBLAS_NUM_THREADS" not in os.environ
