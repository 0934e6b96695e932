"""``laneless export RECORDING``: a recording's trajectories, events and graph switches as tables.

Parquet (the default) or CSV: ``--out`` gets the per-car table and each other table goes to a sibling
``<stem>-<table><suffix>`` (docs/export.md lists every column); ``--format fcd``: SUMO floating-car
data XML. The format is ``--format`` or else ``--out``'s suffix. Nothing needs rerun to read the result.
"""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

from sandbox.cli.common import EXIT_OK, InputError, check_outputs

__all__ = ["add_parser", "run"]

_SUFFIX_FORMAT = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv", ".xml": "fcd"}


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="write a recording's trajectories as Parquet, CSV or SUMO FCD XML tables")
    p.add_argument("recording", metavar="RECORDING", help="a .rrd file written by laneless run")
    p.add_argument("--out", metavar="FILE",
                   help="the per-car table (default: RECORDING with the format's suffix); the other tables go "
                        "beside it as <stem>-frames, -events, -graph (Parquet and CSV); '-' or a device (needs "
                        "--format): the per-car table alone, there")
    p.add_argument("--format", choices=("parquet", "csv", "fcd"),
                   help="default: from --out's suffix (.parquet, .csv, .xml), else parquet")


def _format_and_out(args) -> tuple[str, Path]:
    from sandbox.io.export import FORMATS

    if args.out == "-":
        if not args.format:
            raise InputError("--out -: give --format parquet|csv|fcd (standard output has no suffix)")
        return args.format, Path("-")
    if args.out is None:
        fmt = args.format or "parquet"
        return fmt, Path(args.recording).with_suffix(FORMATS[fmt])
    out = Path(args.out)
    if args.format:
        return args.format, out
    fmt = _SUFFIX_FORMAT.get(out.suffix.lower())
    if fmt is None:
        raise InputError(f"--out {out}: cannot tell the format from the suffix {out.suffix or '(none)'!r}: "
                         "give .parquet, .csv or .xml, or --format parquet|csv|fcd")
    return fmt, out


def run(args) -> int:
    from sandbox.cli import pandas_hidden
    from sandbox.io.export import TABLES, encode_cars, export_tables, sibling, write_fcd, write_tables
    from sandbox.io.readback import RecordingError, read_recording

    fmt, out = _format_and_out(args)
    src = Path(args.recording)
    to_stdout = str(out) == "-"
    alone = to_stdout or fmt == "fcd" or _is_device(out)  # a stream or a device takes the per-car table alone
    names = ["cars"] if alone else list(TABLES)
    if not to_stdout:
        check_outputs([(sibling(out, t), "--out" if t == "cars" else f"--out ({t} table)") for t in names],
                      inputs=[src])
    try:
        with pandas_hidden():  # (rerun's reader would import pandas: ~0.3 s a read never uses)
            rec = read_recording(src)
    except RecordingError as exc:
        raise InputError(str(exc)) from None
    for p in rec.problems:
        print(f"laneless: {src}: incomplete ({p}); exporting what it holds", file=sys.stderr)
    tables = export_tables(rec)
    if alone:
        tables = {"cars": tables["cars"]}
    if to_stdout:
        sys.stdout.flush()
        sys.stdout.buffer.write(encode_cars(tables, fmt, rec.properties))
        print(f"standard output: cars, {len(tables['cars']['id'])} rows", file=sys.stderr)
        return EXIT_OK
    written = write_fcd(tables, out) if fmt == "fcd" else write_tables(tables, out, fmt, rec.properties)
    for path, table, rows in written:
        print(f"{path}: {table}, {rows} rows", file=sys.stderr if _is_device(path) else sys.stdout)
    return EXIT_OK


def _is_device(path: Path) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False
