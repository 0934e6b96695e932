"""Whole-file outputs written atomically: to a temporary file beside the target, then renamed.

A run summary, a figure or a results table is either the old file or the new one, never half of
one: a full disk or a kill while writing leaves the target as it was (and no temporary file). A
target that is not a regular file (a character device such as ``/dev/null``, ``/dev/stdout`` or
``/dev/full``, or this process's own standard output) is written in place: it cannot be renamed
over, and a write error there still raises.

Recordings are not written this way: an ``.rrd`` streams to its final name so that a run that is
killed leaves a readable prefix (:mod:`sandbox.io.recording`).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["write_atomic"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` (text is UTF-8) to ``path`` atomically; an ``OSError`` leaves ``path`` untouched."""
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    try:
        _write(path, st, payload)
    except OSError as exc:
        if not exc.filename:  # a write error on an open file names no file: name it
            exc.filename = str(path)
        raise


def _write(path: Path, st, payload: bytes) -> None:
    if st is not None and not stat.S_ISREG(st.st_mode):  # a device or a stream: write in place
        with open(path, "wb") as fh:
            fh.write(payload)
        return
    target = path.resolve() if path.is_symlink() else path  # replace the file a link points to, not the link
    import tempfile  # (about 8 ms of imports, for a command that writes a file)

    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), st.st_mode & 0o7777 if st is not None else 0o666 & ~_umask())
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
