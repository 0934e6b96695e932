"""One instant of a run as an RGB image (the Gymnasium environment's ``rgb_array``), drawn with the figures'
renderer: the same boxes (:func:`sandbox.io.figures.car_rectangles`) and level colours as ``laneless figures``'
formation panels, on the Agg backend."""

from __future__ import annotations

import numpy as np

from sandbox.io.figures import _colour, car_rectangles
from sandbox.io.plotting import pyplot

__all__ = ["formation_rgb"]


def formation_rgb(x: np.ndarray, y: np.ndarray, widths: np.ndarray, lengths: np.ndarray, levels: np.ndarray,
                  road_width_m: float, *, highlight: int | None = None, centre_y_m: float | None = None,
                  span_m: float = 120.0, size_px: tuple[int, int] = (240, 480)) -> np.ndarray:
    """An ``(height, width, 3)`` uint8 picture of the cars in a window ``span_m`` long around ``centre_y_m``
    (default: the middle of the cars); row ``highlight`` (the agent's car) drawn in black."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    plt = pyplot()
    w_px, h_px = size_px
    fig = plt.figure(figsize=(w_px / 100, h_px / 100), dpi=100)
    try:
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, 1))
        cy = float(np.mean(y)) if centre_y_m is None and np.size(y) else float(centre_y_m or 0.0)
        ax.set_xlim(-1.0, road_width_m + 1.0)
        ax.set_ylim(cy - span_m / 2, cy + span_m / 2)
        ax.axis("off")
        ax.axvspan(-1.0, 0.0, color="0.4")
        ax.axvspan(road_width_m, road_width_m + 1.0, color="0.4")
        rects = car_rectangles(x, y, widths, lengths)
        colours = [_colour(int(lv)) for lv in np.asarray(levels)]
        if highlight is not None and 0 <= highlight < len(colours):
            colours[highlight] = (0.0, 0.0, 0.0)
        ax.add_collection(PatchCollection([Rectangle((r[0], r[1]), r[2], r[3]) for r in rects],
                                          facecolors=colours, edgecolors="none"))
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
    finally:
        plt.close(fig)
