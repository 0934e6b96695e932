"""The recording's write error, apart from :mod:`sandbox.io.recording`, so that a command can catch it without
importing rerun (``laneless run --no-record`` never loads the recorder)."""

from __future__ import annotations

__all__ = ["RecordingWriteError"]


class RecordingWriteError(OSError):
    """The ``.rrd`` file could not be written (disk full, read-only, device error): what reached it is
    readable (:mod:`sandbox.io.readback`), the rest is lost. ``str()`` is one line naming the file."""
