"""``laneless figures RECORDING --out DIR``: the paper's kinds of figure as PNGs (needs the ``figures`` extra)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from sandbox.cli.common import EXIT_OK, InputError, OutputFailure, check_outputs, os_message

__all__ = ["FIGURES", "STRING_FIGURE", "add_parser", "run"]

#: The PNGs ``figures`` writes, as ``<prefix><name>.png`` (sandbox.io.figures.write_all).
FIGURES = ("formation", "x_vs_time", "vy_vs_time", "spacing_errors", "space_time")
#: Written too where it measures something (sandbox.io.figures.string_figure_reason: more than 3 levels of
#: string-stability data and a driven leader or a level-1 disturbance above the numerical floor); else
#: ``figures`` prints why it is not drawn.
STRING_FIGURE = "error_vs_level"


def add_parser(sub) -> None:
    p = sub.add_parser("figures", help="write formation snapshots, x/v_y/error plots and the space-time diagram of a recording as PNGs "
                                       "(and, where it measures something, the peak error per level against the "
                                       "predicted string gain)")
    p.add_argument("recording", help=".rrd file")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--at-s", type=float, action="append", metavar="T",
                   help="time of a formation snapshot [s], within the recording (repeatable; default: before, during "
                        "and after the scenario's first event, else start, 40%%, end)")
    p.add_argument("--cars", help="comma-separated car ids for the x and v_y plots (default: all, thinned to 24)")
    p.add_argument("--reference", metavar="RECORDING",
                   help="a second recording (e.g. without the obstacle) drawn dashed in the v_y plot")
    p.add_argument("--prefix", default="", help="prefix of the file names")


def run(args) -> int:
    if importlib.util.find_spec("matplotlib") is None:
        raise InputError("figures needs matplotlib, the project's 'figures' extra: from the repository, "
                         "pip install -e '.[figures]' (or pip install matplotlib)")
    from sandbox.cli import pandas_hidden
    from sandbox.io.figures import string_figure_reason, write_all
    from sandbox.io.readback import RecordingError, read_recording

    try:
        with pandas_hidden():  # (rerun's reader would import pandas: ~0.3 s a read never uses)
            rec = read_recording(args.recording)
            ref = read_recording(args.reference) if args.reference else None
    except RecordingError as exc:
        raise InputError(str(exc)) from None
    cars = None
    if args.cars:
        try:
            cars = [int(c) for c in args.cars.split(",") if c.strip()]
        except ValueError:
            raise InputError(f"--cars {args.cars}: expected comma-separated car ids") from None
    out = Path(args.out)
    why_not = string_figure_reason(rec)
    kinds = FIGURES + ((STRING_FIGURE,) if why_not is None else ())
    names = [out / f"{args.prefix}{kind}.png" for kind in kinds]
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is not a folder (figures writes {len(names)} PNGs into a folder)")
    inputs = [Path(args.recording)] + ([Path(args.reference)] if args.reference else [])
    check_outputs([(p, "--out") for p in names], inputs=inputs)
    try:
        paths = write_all(rec, out, times_s=args.at_s, cars=cars, reference=ref, prefix=args.prefix)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    except OSError as exc:  # disk full, device error: each PNG is whole or absent
        raise OutputFailure(f"--out {os_message(exc)}; the figures written before it are whole, the others absent") \
            from None
    if not rec.complete:
        print(f"note: {rec.path} is incomplete ({'; '.join(rec.problems)}); the figures show what it holds")
    for p in paths:
        print(p)
    if why_not is not None:
        print(f"{STRING_FIGURE}.png not drawn: {why_not}")
    return EXIT_OK
