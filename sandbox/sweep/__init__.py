"""Parameter sweeps: many variants of one scenario, each run in its own process.

One concept per module, in the order a sweep uses them:

* :mod:`~sandbox.sweep.spec`: the sweep file's schema, read into a frozen :class:`Sweep`;
* :mod:`~sandbox.sweep.plan`: the variants, computed on demand, and their validation;
* :mod:`~sandbox.sweep.variant`: one variant's task and its run (in this process, or isolated
  in a fresh one started as ``python -m sandbox.sweep.worker``, :mod:`~sandbox.sweep.worker`);
* :mod:`~sandbox.sweep.forked`: a variant in a process forked from a warm server (the local cores' way:
  its own process, without its own imports);
* :mod:`~sandbox.sweep.table`: the results table (CSV, and a parquet copy);
* :mod:`~sandbox.sweep.executors`: local cores or a Dask cluster, both as ``concurrent.futures``;
* :mod:`~sandbox.sweep.runner`: :func:`run_sweep`, resumable;
* :mod:`~sandbox.sweep.plot`: a results table as a stability map (the maths; drawing is
  :func:`sandbox.io.sweep_figures.stability_map`).
* :mod:`~sandbox.sweep.growth`: a run's measured decay or growth (an observer a variant carries when
  the sweep measures a ``growth.`` figure);
* :mod:`~sandbox.sweep.onset`: a reaction-delay sweep's measured onset of instability beside the
  predicted margins (drawn by :func:`sandbox.io.sweep_figures.delay_onset`);
* :mod:`~sandbox.sweep.noise_spread`: a noise sweep's measured steady spread beside the linear
  prediction (drawn by :func:`sandbox.io.sweep_figures.noise_spread`).

The names below are importable from the package; each loads its module on first use.
"""

from __future__ import annotations

import importlib

_HOME = {
    "DEFAULT_MEASURE": "spec", "SWEEP_SUFFIX": "spec", "Sweep": "spec", "is_sweep_file": "spec",
    "load_sweep_file": "spec",
    "Plan": "plan", "Variant": "plan", "plan": "plan", "validate_sweep": "plan", "variant_problems": "plan",
    "STATUSES": "variant", "VariantTask": "variant", "flatten_summary": "variant", "resolve_figure": "variant",
    "run_isolated": "variant", "run_variant": "variant", "tasks_for": "variant",
    "columns": "table", "read_table": "table",
    "DaskExecutor": "executors", "LocalExecutor": "executors",
    "SweepRun": "runner", "check_measure": "runner", "probe_figures": "runner", "run_sweep": "runner",
}

__all__ = sorted(_HOME)


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module 'sandbox.sweep' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"sandbox.sweep.{_HOME[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOME))
