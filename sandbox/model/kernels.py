"""The compiled loops (``sandbox/model/_kernels.c``), or None where they are not built or are turned off.

Pure math. Each kernel gives the very bits of the numpy code it stands for, or declines (returns False and writes
nothing) where numpy's result could differ: a NaN or an infinity on its way (which NaN survives depends on
numpy's SIMD loops), an input of another kind. The numpy code then runs, so a run is the same with or without
them; they only make the theory's per-tick work cheaper (docs/performance.md).

``pip install`` builds them with the C compiler it finds (setup.py); without one, the install goes on and
:data:`held_pair` and :data:`consensus_law` are None. ``LANELESS_KERNELS=0`` in the environment turns them off (the
numpy code everywhere), to compare or to rule them out.
"""

from __future__ import annotations

import os

__all__ = ["available", "consensus_law", "held_pair"]

held_pair = None
"""``held_pair(zy, qy, py, srcy, tgty, wy, hy, negy, ky, by, zx, ..., kx, bx, dt, c, work) -> bool``: one tick of
the ideal twin's held-command map on both axes, in place (:meth:`sandbox.model.ideal.IdealTwin.step`)."""

consensus_law = None
"""``consensus_law(out, src, tgt, w, q, p, k, b, g, C) -> bool``: the paper's consensus law of one axis into ``out``
(:func:`sandbox.model.laws.y_acceleration` with ``C`` None, :func:`sandbox.model.laws.x_acceleration` otherwise);
False leaves ``out`` as scratch (nothing of it is kept)."""

if os.environ.get("LANELESS_KERNELS", "1").strip().lower() not in ("0", "off", "false", "no"):
    try:
        from sandbox.model import _kernels
    except ImportError:  # (not built: no compiler at install time)
        _kernels = None
    if _kernels is not None:
        held_pair = _kernels.held_pair
        consensus_law = getattr(_kernels, "consensus_law", None)  # (None from a build older than it)


def available() -> bool:
    """Whether the compiled kernels are in use in this process."""
    return held_pair is not None
