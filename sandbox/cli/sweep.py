"""``laneless sweep SWEEP.yaml``: run every variant of a sweep, locally or on a Dask cluster."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

from sandbox.cli.common import EXIT_FAULT, EXIT_INTERRUPTED, EXIT_OK, InputError, Progress, check_outputs
from sandbox.io.catalog import locate

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep (SWEEP.sweep.yaml) to a results table")
    p.add_argument("sweep", help="sweep file (*.sweep.yaml), or the name of a shipped one (see laneless list)")
    p.add_argument("--workers", type=int, help="variants run at once on this machine (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster (for example tcp://10.0.0.5:8786)")
    p.add_argument("--out", metavar="DIR", help="results folder (default: the sweep's results.dir)")
    rec = p.add_mutually_exclusive_group()
    rec.add_argument("--record", dest="record", action="store_true", default=None,
                     help="write one recording per variant (DIR/recordings/)")
    rec.add_argument("--no-record", dest="record", action="store_false", help="write no recordings")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the variants whose rows say invalid or error")
    p.add_argument("--dry-run", action="store_true", help="list the variants and exit")
    p.add_argument("--max-variants", type=int, metavar="N",
                   help="refuse a sweep that plans more than N variants (default 100,000)")
    p.add_argument("--allow-outside-paths", action="store_true",
                   help="let scenario: and results.dir name places outside the sweep file's folder")
    from sandbox.cli.run import add_trust_code

    add_trust_code(p)  # carried with every variant to its worker, local or on the Dask cluster


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _work(sweep) -> tuple[float, int, bool]:
    """(ticks, cars) of one variant, from the base scenario(s) with the fixed overrides (the mean ticks
    and the most cars over listed bases), and whether they vary (then the rates are approximate);
    (0, 0, False) if a base alone does not validate."""
    from sandbox.io.scenario import parse_scenario
    from sandbox.spec.scenario import ScenarioError

    work = []
    for base in sweep.bases or (sweep.base(),):
        try:
            scn = parse_scenario(base.text, str(base.path), list(sweep.fixed_overrides))
        except ScenarioError:
            return 0.0, 0, False
        work.append((float(scn.time.ticks),
                     scn.formation.levels * scn.formation.per_level if scn.formation else len(scn.cars)))
    varied = any(p.startswith(("time.", "formation.", "cars")) for p in sweep.keys) or len(set(work)) > 1
    return sum(t for t, _ in work) / len(work), max(c for _, c in work), varied


def _of(sweep) -> str:
    """What the sweep varies, for its first line: the base scenario, or the listed ones."""
    return ", ".join(sweep.base_names) if sweep.listed else str(sweep.scenario)


def run(args) -> int:
    from sandbox.spec.scenario import ScenarioError
    from sandbox.sweep.executors import DaskExecutor, LocalExecutor
    from sandbox.sweep.plan import plan, validate_sweep, variant_problems
    from sandbox.sweep.runner import check_measures, run_sweep, untrusted_code
    from sandbox.sweep.spec import load_sweep_file

    limits = {"allow_outside": args.allow_outside_paths}
    if args.max_variants is not None:
        if args.max_variants < 1:
            raise InputError(f"--max-variants must be at least 1 (got {args.max_variants})")
        limits["max_variants"] = args.max_variants
    sweep = load_sweep_file(locate(args.sweep, sweep=True), **limits)
    untrusted = [] if args.dry_run else untrusted_code(sweep, args.trust_code)
    if untrusted:  # before anything is written or run (the figures' probe included)
        raise ScenarioError(untrusted)
    out = Path(args.out) if args.out else Path(sweep.results_dir)
    check_outputs([(out / "results.csv", "--out", None if args.out else f"results.dir of {sweep.source}")],
                  inputs=[Path(sweep.source), *(Path(b.path) for b in sweep.bases or (sweep.base(),))])
    variants = plan(sweep)
    if args.dry_run:
        bad = variant_problems(sweep, variants)
        print(f"{sweep.name}: {len(variants)} variants of {_of(sweep)}"
              f"{f', {len(bad)} of them invalid' if bad else ''}")
        for v in variants:
            print(f"  {v.index:4d}  " + "  ".join(f"{k}={c}" for k, c in v.named_cells)
                  + (f"  INVALID: {' | '.join(bad[v.index])}" if v.index in bad else ""))
        return EXIT_OK
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1 (got {args.workers})")
    if args.scheduler and args.workers is not None:
        raise InputError("--workers is for local runs; a Dask cluster runs as many variants as it has threads")
    for v in variants:  # stop at the first variant that validates
        if not variant_problems(sweep, [v]):
            break
    else:
        raise ScenarioError([f"{sweep.source}: no variant of this sweep is a valid scenario:"]
                            + validate_sweep(sweep.source)[1])
    check_measures(sweep, trust_code=args.trust_code)  # per base when the sweep lists them
    executor = DaskExecutor(args.scheduler) if args.scheduler else LocalExecutor(args.workers or _cores(), fork_server=True)
    record = sweep.record if args.record is None else args.record
    print(f"{sweep.name}: {len(variants)} variants of {_of(sweep)} on {executor.describe()}"
          f"{', recording each' if record else ''}")
    ticks, cars, varied = _work(sweep)
    bar = Progress(len(variants), unit="variant", desc=sweep.name, cars=cars, ticks_per_unit=ticks,
                   approximate=varied)
    failed = 0

    def on_row(row: dict, done: int, to_run: int) -> None:
        nonlocal failed
        failed += row.get("status") not in ("completed", "fault")
        bar.update_to(done, f"{failed} failed" if failed else "")
    previous = signal.getsignal(signal.SIGTERM)

    def _on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _on_term)
    try:
        result = run_sweep(sweep, executor, out, record=record, retry_failed=args.retry_failed, on_row=on_row,
                           on_wait=lambda done, to_run: bar.update_to(done), trust_code=args.trust_code)
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
    counts = ", ".join(f"{n} {s}" for s, n in sorted(result.counts.items())) or "no rows"
    print(f"  ran {result.ran} of {result.total} variants ({result.skipped} already in the table) "
          f"in {result.wall_s:.1f} s wall; table: {counts}")
    if result.broken_rows:
        print(f"  {result.broken_rows} row(s) cut short by an earlier kill were dropped and run again")
    if result.foreign_rows:
        print(f"  {result.foreign_rows} row(s) of the table are not in this sweep's plan (kept)")
    parquet = result.table.with_suffix(".parquet") if sweep.format == "parquet" and not result.interrupted else None
    print(f"  results: {parquet} (and {result.table}, the table a resumed sweep reads)" if parquet
          else f"  results: {result.table}")
    if result.interrupted:
        print(f"laneless: sweep interrupted; run the same command again to resume "
              f"({result.total - sum(result.counts.values())} variants left)", file=sys.stderr)
        return EXIT_INTERRUPTED
    bad = {s: n for s, n in result.counts.items() if s in ("invalid", "error")}
    if bad:
        print(f"laneless: {sum(bad.values())} variant(s) did not run "
              f"({', '.join(f'{n} {s}' for s, n in bad.items())}); see the message column of {result.table}",
              file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK
