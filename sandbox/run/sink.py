"""Where the live-theory observers write: a small sink the run's recorder implements.

No rerun here: :class:`Sink` is the protocol (scalars, events, boxes, ghosts),
:class:`NullSink` drops everything, and :func:`as_sink` picks one for a recorder.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = ["NullSink", "Sink", "as_sink"]


class Sink(Protocol):
    """Where observers write (the run's recorder implements it)."""

    def scalars(self, tick: int, t_s: float, values: dict[str, float]) -> None: ...
    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None: ...
    def boxes(self, tick: int, t_s: float, path: str, centers: np.ndarray, half_sizes: np.ndarray,
              labels=None, color=None) -> None: ...
    # (labels: one a box, texts or an integer array such as car ids, each then drawn as its decimal text)
    def ghosts(self, tick: int, t_s: float, x_m, y_m, levels=None) -> None: ...


class NullSink:
    """A sink that keeps nothing."""

    def scalars(self, tick, t_s, values) -> None:
        pass

    def event(self, tick, t_s, text, level="INFO") -> None:
        pass

    def boxes(self, tick, t_s, path, centers, half_sizes, labels=None, color=None) -> None:
        pass

    def ghosts(self, tick, t_s, x_m, y_m, levels=None) -> None:
        pass


def as_sink(recorder) -> Sink:
    """The recorder if it can take scalars, events and boxes, else a sink that drops everything."""
    if recorder is not None and all(hasattr(recorder, m) for m in ("scalars", "event", "boxes", "ghosts")):
        return recorder
    return NullSink()
