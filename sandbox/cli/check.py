"""``laneless check SCENARIO...``: run scenarios and check their ``expect:`` keys.

Each scenario runs in this process (no recording unless ``--record DIR``) with
the reliability guards, and every expectation is reported with the value the
run measured. A scenario without ``expect:`` is held to one implicit
expectation: the run completes. With ``--quick`` a scenario whose ``expect:``
has a ``quick:`` part runs only ``quick.duration_s`` and is checked against
that part instead (the test suite uses this; scenarios without ``quick:`` run
in full).

Exit codes: 0 every expectation held, 1 at least one failed, 2 a scenario
could not be loaded (the others are still checked and reported), 3 a recording
(``--record``) or ``--json`` could not be written (disk full, read-only), 130
interrupted.
"""

from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path

from sandbox.cli.common import (
    EXIT_FAULT,
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    EXIT_IO,
    EXIT_OK,
    check_outputs,
    json_safe,
    os_message,
    write_atomic,
)
from sandbox.io.catalog import locate
from sandbox.io.scenario import load_scenario
from sandbox.spec.scenario import ScenarioError
from sandbox.sweep import is_sweep_file

__all__ = ["add_parser", "check_one", "run"]


def add_parser(sub) -> None:
    c = sub.add_parser("check", help="run scenarios and check their expect: keys (exit 1 on a failure)")
    c.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                   help="scenario YAML files, or names of shipped ones (see laneless list)")
    c.add_argument("--quick", action="store_true",
                   help="check expect.quick on a run of expect.quick.duration_s where a scenario gives one")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one key of every scenario by its dotted path (repeatable)")
    c.add_argument("--seed", type=int, help="override every scenario's seed")
    c.add_argument("--record", metavar="DIR", help="also write each run's recording to DIR/<name>.rrd")
    c.add_argument("--json", metavar="PATH", help="write every result as JSON to this path")
    from sandbox.cli.run import add_trust_code

    add_trust_code(c)


def check_one(scn, *, quick: bool = False, recorder=None, stop=None,
              trust_code: bool = False) -> tuple[dict, list, str]:
    """Run ``scn`` with the guards and check it: (summary, results, mode description); ``trust_code``:
    import the laws it names by ``package.module:function``."""
    from sandbox.run.assembly import observers_for
    from sandbox.run.expect import evaluate, implicit
    from sandbox.run.records import NullRecorder
    from sandbox.run.tick import simulate

    spec = scn.expect or implicit()
    max_ticks = None
    mode = f"full run, {scn.time.duration_s:g} s"
    if quick and spec.quick is not None:
        spec = spec.quick
        max_ticks = min(int(round(spec.duration_s / scn.time.dt_s)), scn.time.ticks)
        mode = f"quick run, {spec.duration_s:g} s"
    recorder = recorder or NullRecorder()
    observers = observers_for(scn, recorder, stop=stop.guard if stop is not None else None)
    write_error = None
    try:
        outcome = simulate(scn, recorder, max_ticks=max_ticks, observers=observers, trust_code=trust_code)
    finally:
        try:
            recorder.close()
        except OSError as exc:  # a full disk under --record: the check stands, the summary says so
            write_error = os_message(exc)
    summary = outcome.summary()
    if write_error is not None:
        summary["recording"] = {"path": str(getattr(recorder, "path", "")), "complete": False, "error": write_error}
    if scn.expect is None:
        mode += ", no expect: key (only checks that the run completes)"
    return summary, evaluate(spec, summary), mode


def run(args) -> int:
    from sandbox.cli.run import StopOnSignal, open_recorder
    from sandbox.run.laws import require_trusted

    overrides = list(args.set) + ([f"seed={args.seed}"] if args.seed is not None else [])
    record_dir = Path(args.record) if args.record else None
    json_path = Path(args.json) if args.json else None
    sources = []
    for arg in args.scenarios:  # a shipped name means its file; names that match nothing are reported below
        try:
            sources.append(locate(arg))
        except ScenarioError:
            sources.append(None)
    inputs = [s for s in sources if s is not None]
    if json_path is not None:
        check_outputs([(json_path, "--json")], inputs=inputs)
    bad_input = failed = io_failed = 0
    outputs: list = [(json_path, "--json")] if json_path is not None else []
    report = []
    stop = StopOnSignal()
    with stop:
        for path, source in zip(args.scenarios, sources):
            if is_sweep_file(source or path):  # `laneless check scenarios/*.yaml` also matches the sweeps
                print(f"{path}: skipped (a sweep file, not a scenario: run it with `laneless sweep {path}`)")
                continue
            try:
                scn = load_scenario(locate(path), overrides)
                require_trusted(scn, args.trust_code)  # a scenario's code runs only when trusted
            except ScenarioError as exc:
                bad_input += 1
                print(f"{path}: BAD INPUT")
                for line in exc.problems:
                    print(f"  {line}", file=sys.stderr)
                report.append({"scenario": path, "verdict": "bad input", "problems": exc.problems})
                continue
            recorder = None
            if record_dir is not None:
                out = record_dir / f"{scn.name}.rrd"
                check_outputs(outputs + [(out, "--record")], inputs=inputs)
                outputs.append((out, "--record"))
                recorder = open_recorder(scn, out)
            try:
                summary, results, mode = check_one(scn, quick=args.quick, recorder=recorder, stop=stop,
                                                   trust_code=args.trust_code)
            except Exception as exc:  # a crash is a failed check, reported, and the others still run
                failed += 1
                print(f"{path} ({scn.name}): CRASH: {type(exc).__name__}: {exc}")
                traceback.print_exc(file=sys.stderr)
                report.append({"scenario": path, "name": scn.name, "verdict": "crash",
                               "error": f"{type(exc).__name__}: {exc}"})
                continue
            if summary.get("recording"):
                io_failed += 1
                print(f"laneless: --record {summary['recording']['error']}; the file holds what was written before",
                      file=sys.stderr)
            ok = all(r.passed for r in results)
            failed += not ok
            print(f"{path} ({scn.name}; {mode}; {summary['performance']['wall_s']:.1f} s wall): "
                  f"{'PASS' if ok else 'FAIL'}")
            width = max(len(r.bound) for r in results)
            for r in results:
                shown = f"{r.measured:.4g}" if isinstance(r.measured, float) else str(r.measured)
                print(f"  {'ok  ' if r.passed else 'FAIL'} {r.bound:<{width}}  measured {shown}")
            if summary.get("ring"):  # a ring's figures (docs/rings.md), whatever expect: bounds
                from sandbox.run.ring_observer import describe_ring

                print("  " + describe_ring(summary["ring"]))
            report.append({"scenario": path, "name": scn.name, "mode": mode, "verdict": "pass" if ok else "fail",
                           "results": [r._asdict() for r in results], "contacts": summary.get("contacts"),
                           "status": summary["status"], "message": summary["message"]})
            if stop.guard.requested is not None:
                break
    if json_path is not None:
        try:
            write_atomic(json_path, json.dumps(json_safe(report), indent=2) + "\n")
        except OSError as exc:
            io_failed += 1
            print(f"laneless: --json {os_message(exc, json_path)}; the results were not written", file=sys.stderr)
    checked = len(report)
    print(f"checked {checked} scenario(s): {checked - failed - bad_input} passed, {failed} failed, "
          f"{bad_input} bad input")
    if stop.guard.requested is not None:
        print("laneless: check interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if io_failed:
        return EXIT_IO
    if bad_input:
        return EXIT_INPUT
    return EXIT_FAULT if failed else EXIT_OK
