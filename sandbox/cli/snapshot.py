"""``laneless snapshot RECORDING --at-s T --png FILE``: a picture of the recording in the real rerun viewer."""

from __future__ import annotations

from pathlib import Path

from sandbox.cli.common import EXIT_OK, InputError, OutputFailure, writable, write_atomic

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("snapshot", help="screenshot a recording in a headless rerun viewer (needs Vulkan)")
    p.add_argument("recording", help=".rrd file")
    p.add_argument("--at-s", type=float, help="simulated time to show [s], within the recording (default: the end)")
    p.add_argument("--png", required=True, help="output PNG file")
    p.add_argument("--view", help="capture only this view, e.g. 'Road' (default: the whole viewer)")
    p.add_argument("--max-size", type=int, help="scale the image so its longest side is at most this [px]")
    p.add_argument("--verbose", action="store_true", help="show the viewer's own warnings on stderr")


def run(args) -> int:
    from sandbox.cli import pandas_hidden
    from sandbox.io.readback import RecordingError, read_recording
    from sandbox.io.viewer import MissingDependency, NoSuchView, SnapshotError, snapshot

    path = Path(args.recording)
    if args.max_size is not None and args.max_size < 16:
        raise InputError(f"--max-size {args.max_size}: expected a size of at least 16 px")
    try:
        with pandas_hidden():  # (rerun's reader would import pandas: ~0.3 s a read never uses)
            rec = read_recording(path)
        if args.at_s is not None:
            rec.require_time(args.at_s)
    except RecordingError as exc:
        raise InputError(str(exc)) from None
    out = Path(args.png)
    writable(out, "--png", inputs=[path])
    try:
        png = snapshot(path, args.at_s, view=args.view, max_size=args.max_size, verbose=args.verbose, recording=rec)
    except NoSuchView as exc:
        raise InputError(str(exc)) from None
    except MissingDependency as exc:  # exit 4 (sandbox.cli.common.Exit), nothing written
        raise MissingDependency(f"snapshot: {exc}") from None
    except SnapshotError as exc:  # the viewer started but gave no picture: exit 3
        raise OutputFailure(f"snapshot failed: {exc}") from None
    write_atomic(out, png)  # an OSError (disk full) is exit 3, and leaves no half a PNG
    at = "the end" if args.at_s is None else f"t = {args.at_s:g} s"
    print(f"{out}: {len(png):,} bytes, {path} at {at}")
    return EXIT_OK
