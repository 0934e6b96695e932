"""pandas kept out of a process while its rerun recording opens (issue 26: a recorded run's start).

rerun's first conversions through pyarrow (a blueprint's ``VisualBounds2D``, a run's properties as ``AnyValues``)
make pyarrow look for pandas, to recognise pandas objects: its Python shim (``pyarrow/pandas-shim.pxi``) and its
C++ sequence conversion each try ``import pandas`` once. Where pandas is installed (laneless needs only pyarrow;
pandas comes with the ``test`` extra, and most of its users have it), that import is 0.25-0.3 s of every recorded
run's start, for a library no run uses.

:func:`pandas_hidden` refuses pandas imports (a meta-path finder) for the length of a ``with`` block. Both of
pyarrow's tries then find it missing, as on an install without pandas, and neither tries again by itself;
pyarrow's pandas functions import it when they are called (``to_pandas``, whose check retries), and any code after
the block, a user's law included, imports it as usual. Until one of those functions is called, pyarrow converts a
pandas object handed to ``pa.array`` as any other sequence (as without pandas: a NaN stays a NaN, not a null); no
part of laneless hands it one. It is for a process that is laneless's own (the command
line's, a sweep's variant), around the recording's opening only: it changes what pyarrow knows for the whole
process, which a program that merely calls laneless should not have done to it.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

__all__ = ["pandas_hidden"]


class _NoPandas:
    """A meta-path finder that refuses ``pandas`` and its submodules."""

    def find_spec(self, name, path=None, target=None):
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError(f"No module named {name!r} (hidden while the recording opens)", name=name)
        return None


@contextlib.contextmanager
def pandas_hidden(enabled: bool = True) -> Iterator[bool]:
    """pandas cannot be imported inside the block (module docstring); yields whether it was hidden: not when
    ``enabled`` is false or pandas is imported already (then nothing changes)."""
    if not enabled or "pandas" in sys.modules:
        yield False
        return
    finder = _NoPandas()
    sys.meta_path.insert(0, finder)
    try:
        yield True
    finally:
        sys.meta_path.remove(finder)
