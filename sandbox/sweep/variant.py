"""One variant: its task, its run in this process, and its run in a fresh interpreter.

Every variant runs through :func:`run_variant`, in a process of its own: a
fresh interpreter started by :func:`run_isolated` (a spawned ``python -m
sandbox.sweep.worker``; pymunk and rerun are not safe to share across threads
or forks, and a crash of one variant cannot take others with it), or on local
cores a process forked from a warm server that has run nothing
(:func:`sandbox.sweep.forked.run_forked`). The run is assembled exactly as
``laneless run`` assembles it (:mod:`sandbox.run.assembly`): the same
recorder (walls, cones, name and self-description from the scenario) and the
same observers (the contact guard, the theory monitor and the ideal twin).
"""

from __future__ import annotations

import difflib
import json
import pickle
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from sandbox.io.jsonsafe import json_safe
from sandbox.io.scenario import parse_scenario
from sandbox.spec.scenario import ScenarioError
from sandbox.sweep.growth import GrowthObserver, wants_growth
from sandbox.sweep.plan import Variant
from sandbox.sweep.spec import Sweep

__all__ = [
    "STATUSES",
    "VariantTask",
    "WORKER_MODULE",
    "error_row",
    "flatten_summary",
    "recording_id",
    "resolve_figure",
    "run_isolated",
    "run_variant",
    "tasks_for",
]

#: Exit states of a variant: the run's own (completed, fault) or the sweep's.
STATUSES = ("completed", "fault", "invalid", "error")
#: The worker entry point that :func:`run_isolated` starts.
WORKER_MODULE = "sandbox.sweep.worker"
#: Summary sections that are inputs, not figures.
_NOT_FIGURES = ("overrides",)


@dataclass(frozen=True)
class VariantTask:
    """Everything a worker needs to run one variant; plain and picklable."""

    sweep: str
    index: int
    params: tuple[tuple[str, str], ...]
    """(key, table cell) of every varied key."""
    scenario_text: str
    scenario_source: str
    overrides: tuple[str, ...]
    """``KEY=VALUE`` strings: the fixed ones, then the varied ones."""
    measure: tuple[str, ...]
    check: bool
    recording: str
    """Absolute path of the variant's recording, or '' for none."""
    recording_id: str
    timeout_s: float | None = None
    max_ticks: int | None = None
    """Stop after this many ticks (the CLI's quick probe of the figures)."""
    keep_summary: bool = False
    """Also return the whole run summary (row key ``_summary``; not a table column)."""
    growth: bool = False
    """Also watch the run with :class:`sandbox.sweep.growth.GrowthObserver` (the sweep measures a
    ``growth.`` figure): the summary gains its ``growth`` section."""
    trust_code: bool = False
    """Import the laws the scenario names by ``package.module:function`` (the user's ``--trust-code``,
    carried to the worker, local or on Dask; without it such a variant is ``invalid``)."""


def recording_id(sweep: Sweep, variant: Variant) -> str:
    """A recording id unique to this sweep and these values (stable across reruns)."""
    token = json.dumps([sweep.name, sweep.scenario, [list(p) for p in sweep.fixed], list(variant.cells),
                        list(sweep.params)], default=str)
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "laneless-sweep:" + token))


def tasks_for(sweep: Sweep, variants: Iterable[Variant], out_dir: Path, record: bool, *,
              trust_code: bool = False) -> Iterable[VariantTask]:
    """The tasks of ``variants``, made one at a time (recordings go to ``out_dir/recordings``; ``trust_code``:
    the workers import the laws the scenarios name by import path)."""
    fixed = sweep.fixed_overrides
    for v in variants:
        rec = str((out_dir / "recordings" / f"{sweep.name}-{v.index:04d}.rrd").resolve()) if record else ""
        base = sweep.base(v.base)  # the variant's own base when the sweep lists them
        yield VariantTask(
            sweep=sweep.name, index=v.index, params=tuple(zip(sweep.params, v.cells)),
            scenario_text=base.text, scenario_source=base.path,
            overrides=fixed + v.overrides, measure=sweep.measure,
            check=sweep.check, recording=rec, recording_id=recording_id(sweep, v) if record else "",
            timeout_s=sweep.timeout_s, growth=wants_growth(sweep.measure), trust_code=trust_code,
        )


# --------------------------------------------------------------------------
# Figures: the summary by dotted path
# --------------------------------------------------------------------------


def flatten_summary(summary: dict, prefix: str = "") -> dict[str, Any]:
    """Every scalar of a run summary by dotted path (lists and the ``overrides`` inputs are left out)."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if not prefix and key in _NOT_FIGURES:
            continue
        if isinstance(value, dict):
            out.update(flatten_summary(value, path))
        elif isinstance(value, (bool, int, float, str)) or value is None:
            out[path] = value
    return out


def resolve_figure(figures: dict[str, Any], name: str) -> str:
    """The summary path a measure name means: the exact path, else the shallowest path
    ending in ``.name`` (``max_level_gap_error_m`` is ``theory.max_level_gap_error_m``,
    not the theory monitor's ``analysis.equilibrium.measured.max_level_gap_error_m``).
    Raises ``KeyError`` saying what is ambiguous or what is available."""
    if name in figures:
        return name
    hits = [p for p in figures if p.endswith("." + name)]
    if hits:
        depth = min(p.count(".") for p in hits)
        shallowest = sorted(p for p in hits if p.count(".") == depth)
        if len(shallowest) == 1:
            return shallowest[0]
        raise KeyError(f"figure {name!r} is ambiguous: {', '.join(shallowest)}")
    numeric = sorted(p for p, v in figures.items() if isinstance(v, (int, float)) and not isinstance(v, bool))
    leaf = {p.rsplit(".", 1)[-1]: p for p in sorted(numeric, key=lambda p: -p.count("."))}  # shallowest wins
    close = [leaf[c] for c in difflib.get_close_matches(name.rsplit(".", 1)[-1], leaf, n=3)]
    hint = f"did you mean {', '.join(close)}? " if close else ""
    raise KeyError(f"figure {name!r} is not in the run summary ({hint}available: {', '.join(numeric)})")


# --------------------------------------------------------------------------
# Running one variant
# --------------------------------------------------------------------------


def _expectations(scn, summary: dict) -> str:
    """'pass', or 'fail: ...' naming each failed expectation of the scenario's ``expect:``
    key (a scenario without one must complete), as ``laneless check`` judges them."""
    from sandbox.run.expect import evaluate, implicit

    results = evaluate(scn.expect or implicit(), summary)
    failed = [r for r in results if not r.passed]
    if not failed:
        return "pass"
    return "fail: " + "; ".join(f"{r.bound} (measured {r.measured})" for r in failed)


def error_row(task: VariantTask, message: str, start: float, status: str = "error") -> dict[str, Any]:
    """The row of a variant that gave no figures (``start``: its ``perf_counter`` start)."""
    return {"variant": task.index, **dict(task.params), "status": status, "message": message,
            **dict.fromkeys(task.measure, None), "check": "", "recording": "",
            "wall_s": round(time.perf_counter() - start, 3)}


def run_variant(task: VariantTask, *, own_process: bool = False) -> dict[str, Any]:
    """Run one variant in this process and return its table row.

    Never raises for a bad variant: a scenario that does not validate is
    ``invalid``, a numerical fault is ``fault`` (the run's own status), an
    interrupt at any moment is ``interrupted``, any other exception is
    ``error``; the message says why. ``own_process``: this process exists for
    this variant (a forked variant, a worker): pandas is kept out while its
    recording opens (:mod:`sandbox.io.pandas_hidden`).
    """
    from sandbox.io.pandas_hidden import pandas_hidden
    from sandbox.run.assembly import observers_for, recorder_for
    from sandbox.run.laws import require_trusted
    from sandbox.run.tick import simulate

    start = time.perf_counter()
    row = error_row(task, "", start)
    try:
        scn = parse_scenario(task.scenario_text, task.scenario_source, list(task.overrides))
        require_trusted(scn, task.trust_code)  # a scenario's code runs only when the user trusted it
    except ScenarioError as exc:
        row.update(status="invalid", message=" | ".join(exc.problems))
        row["wall_s"] = round(time.perf_counter() - start, 3)
        return row
    except KeyboardInterrupt:  # (stopped while its scenario was read: interrupted, as at any later moment)
        row.update(status="interrupted", message="interrupted")
        row["wall_s"] = round(time.perf_counter() - start, 3)
        return row
    try:
        with pandas_hidden(own_process and bool(task.recording)):  # (rerun's first conversions would import it)
            recorder = recorder_for(scn, task.recording or None, recording_id=task.recording_id or None,
                                    properties={"sweep": task.sweep, "variant": task.index})
        try:
            observers = observers_for(scn, recorder)
            if task.growth:  # measures only; the run itself is the one assembly's
                observers.append(GrowthObserver())
            outcome = simulate(scn, recorder, max_ticks=task.max_ticks, observers=observers, trust_code=task.trust_code)
            # As laneless run writes it (summary.json and the recording's copy): one summary, one rounding.
            summary = json_safe(outcome.summary())
            if task.recording:
                recorder.run_summary(summary)
        finally:
            recorder.close()
        if task.recording:
            row["recording"] = task.recording
        figures = flatten_summary(summary)
        for name in task.measure:
            row[name] = figures[resolve_figure(figures, name)]
        if task.keep_summary:
            row["_summary"] = summary
        row["status"], row["message"] = outcome.status, outcome.message
        if task.check:
            row["check"] = _expectations(scn, summary)
    except KeyboardInterrupt:
        row.update(status="interrupted", message="interrupted")
    except Exception as exc:  # a bad variant must not stop the others
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = round(time.perf_counter() - start, 3)
    return row


def run_isolated(task: VariantTask, started: Callable[[subprocess.Popen], None] | None = None) -> dict[str, Any]:
    """Run one variant in a fresh interpreter (spawned, never forked) and return its row.

    The same call is used on local cores and on Dask workers. A worker that
    dies, hangs past ``timeout_s`` or prints no row gives an ``error`` row.
    ``started`` receives the process (so a caller can stop it).
    """
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", WORKER_MODULE], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    if started is not None:
        started(proc)
    try:
        out, err = proc.communicate(pickle.dumps(task), timeout=task.timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return error_row(task, f"timed out after {task.timeout_s:g} s", start)
    if proc.returncode == 0:
        try:
            return json.loads(out.decode("utf-8"))
        except ValueError:
            pass
    tail = err.decode("utf-8", "replace").strip().splitlines()[-3:]
    rc = proc.returncode
    how = f"killed by signal {-rc}" if rc is not None and rc < 0 else f"exit code {rc}"
    if rc is not None and rc < 0 and -rc in (signal.SIGTERM, signal.SIGINT):
        return error_row(task, "interrupted", start, status="interrupted")
    return error_row(task, f"worker process died ({how})" + (f": {' / '.join(tail)}" if tail else ""), start)


def probe_task(task: VariantTask) -> VariantTask:
    """``task`` cut to one tick, measuring nothing and keeping the summary (to list the figures)."""
    return replace(task, measure=(), max_ticks=1, timeout_s=120.0, keep_summary=True)
