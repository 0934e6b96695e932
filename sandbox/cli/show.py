"""``laneless show NAME``: one scenario's (or sweep's) full description, its file, and what it runs."""

from __future__ import annotations

from sandbox.cli.common import EXIT_OK

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("show", help="print one scenario's full description and its file")
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario or sweep name (see laneless list), or a file")
    p.add_argument("--yaml", action="store_true", help="also print the file's text")


def run(args) -> int:
    from sandbox.io.catalog import SWEEP_SUFFIX, locate
    from sandbox.io.scenario import load_scenario

    path = locate(args.scenario)
    if path.name.endswith(SWEEP_SUFFIX):
        from sandbox.sweep.spec import load_sweep_file

        sweep = load_sweep_file(path)
        print(f"{sweep.name} (sweep)")
        print(f"file: {path}")
        print(f"runs: variants of {sweep.scenario} over {', '.join(sweep.params)}; with laneless sweep {path}")
        description = sweep.description
    else:
        scn = load_scenario(path)
        n = scn.formation.levels * scn.formation.per_level if scn.formation else len(scn.cars)
        print(scn.name)
        print(f"file: {path}")
        print(f"runs: {n} cars for {scn.time.duration_s:g} s of sim time (dt {scn.time.dt_s:g} s), seed {scn.seed}; "
              f"with laneless run {scn.name}")
        description = scn.description
    print()
    print(description.strip() or "(no description)")
    if args.yaml:
        print()
        print(path.read_text(encoding="utf-8").rstrip("\n"))
    return EXIT_OK
