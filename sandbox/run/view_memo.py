"""What several theory observers read of the same tick, worked out once per tick.

:class:`ExternalAny` answers ``bool(view.external.any())`` (is any car an external input this tick, a lane
change) for the observers that share one instance (:func:`sandbox.run.monitor.monitors` gives the theory
monitor, the string monitor and the ideal twin the same): the first to ask this tick computes it, the others
read it. A tick is identified by its index and the very mask array (a run observes each tick once, and no
observer writes the mask).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ExternalAny"]


class ExternalAny:
    """``bool(view.external.any())``, once per tick (module docstring)."""

    __slots__ = ("tick", "mask", "value")

    def __init__(self):
        self.tick, self.mask, self.value = None, None, False

    def __call__(self, view) -> bool:
        ext = view.external
        if self.tick == view.tick and self.mask is ext:
            return self.value
        value = bool(np.count_nonzero(ext))  # (bool(ext.any()): ~0.6 us less)
        self.tick, self.mask, self.value = view.tick, ext, value
        return value
