"""Stability maps: a sweep's results table as a PNG heat map, with theory drawn over it.

Two steps, kept apart: :func:`build_map` turns table rows into a grid of
measured values over two varied keys (aggregating rows that share a cell),
and :func:`render` draws it with matplotlib (the ``figures`` extra), with the
predicted curves that the caller computed from the theory (the CLI uses
``laneless analyze``'s analysis of each cell's equilibrium graph). This module
runs nothing and prints nothing.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["AGGREGATES", "MapData", "TheoryOverlay", "build_map", "cell_edges", "render", "use_log"]

AGGREGATES = ("max", "mean", "median", "min")
_OK = ("completed",)


class MapData(NamedTuple):
    x_key: str
    y_key: str
    metric: str
    xs: np.ndarray
    """Distinct values of the x key, ascending."""
    ys: np.ndarray
    values: np.ndarray
    """Aggregated metric, shape (len(ys), len(xs)); NaN where no completed run measured it."""
    failed: np.ndarray
    """Cells where some run did not complete (fault, invalid, error), shape as values."""
    contacts: np.ndarray | None
    """Cells where some run had car-car contacts (None when the table has no such column)."""
    runs: np.ndarray
    """Rows per cell."""
    cell_rows: dict
    """(iy, ix) -> the table rows of that cell."""
    unmeasured: np.ndarray
    """Cells where some variant did not run at all (invalid or error): no physical outcome."""


class TheoryOverlay(NamedTuple):
    """The predicted quantities on a grid of (x, y) points (shape (len(gy), len(gx)))."""

    gx: np.ndarray
    gy: np.ndarray
    margin: np.ndarray
    """Largest real part of Gamma's eigenvalues [1/s]; the boundary is margin = 0."""
    settling_s: np.ndarray
    """Predicted settling time of the slowest mode [s] (inf when not stable)."""
    duration_s: float
    """The runs' simulated time: the settled curve is settling_s = duration_s."""
    label: str
    """Which axis, and where it came from, for the legend."""


def _num(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def build_map(rows: list[dict], x_key: str, y_key: str, metric: str, agg: str = "max") -> MapData:
    """Grid the rows over ``x_key`` and ``y_key`` (numeric table columns)."""
    if agg not in AGGREGATES:
        raise ValueError(f"agg must be one of {AGGREGATES} (got {agg!r})")
    xs = np.unique([_num(r[x_key]) for r in rows])
    ys = np.unique([_num(r[y_key]) for r in rows])
    if np.isnan(xs).any() or np.isnan(ys).any():
        raise ValueError(f"{x_key} and {y_key} must be numeric in every row")
    contact_col = next((c for c in (rows[0] if rows else {}) if c.endswith("car_car")), None)
    shape = (ys.size, xs.size)
    cells: dict[tuple[int, int], list[dict]] = {}
    for r in rows:
        ix = int(np.searchsorted(xs, _num(r[x_key])))
        iy = int(np.searchsorted(ys, _num(r[y_key])))
        cells.setdefault((iy, ix), []).append(r)
    values = np.full(shape, np.nan)
    failed = np.zeros(shape, dtype=bool)
    contacts = np.zeros(shape, dtype=bool) if contact_col else None
    runs = np.zeros(shape, dtype=int)
    unmeasured = np.zeros(shape, dtype=bool)
    fn = {"max": np.max, "mean": np.mean, "median": np.median, "min": np.min}[agg]
    for (iy, ix), rs in cells.items():
        runs[iy, ix] = len(rs)
        failed[iy, ix] = any(r["status"] not in _OK for r in rs)
        unmeasured[iy, ix] = any(r["status"] in ("invalid", "error") for r in rs)
        vals = [_num(r[metric]) for r in rs if r["status"] in _OK]
        vals = [v for v in vals if not math.isnan(v)]
        if vals:
            values[iy, ix] = float(fn(vals))
        if contacts is not None:
            contacts[iy, ix] = any(_num(r.get(contact_col, "")) > 0 for r in rs)
    return MapData(x_key, y_key, metric, xs, ys, values, failed, contacts, runs, cells, unmeasured)


def use_log(values: np.ndarray, ratio: float = 10.0) -> bool:
    """A log axis for positive values spanning at least ``ratio``."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size >= 2 and (v > 0).all() and v.max() / v.min() >= ratio)


def cell_edges(centres: np.ndarray, log: bool) -> np.ndarray:
    """Cell boundaries around sorted centres (midpoints; geometric on a log axis)."""
    c = np.log(centres) if log else np.asarray(centres, dtype=float)
    if c.size == 1:
        edges = np.array([c[0] - 0.5, c[0] + 0.5]) if not log else np.array([c[0] - 0.35, c[0] + 0.35])
    else:
        mid = (c[1:] + c[:-1]) / 2
        edges = np.concatenate(([c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]))
    if not log and c[0] > 0 and edges[0] <= 0:
        edges[0] = c[0] / 2  # positive keys (gains, weights) keep a positive axis
    return np.exp(edges) if log else edges


def render(m: MapData, png: str, *, theory: TheoryOverlay | None = None, threshold: float | None = None,
           log_color: bool | None = None, title: str = "") -> dict:
    """Draw the map to ``png``; returns what was drawn (for the CLI's report)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import patheffects
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    logx, logy = use_log(m.xs), use_log(m.ys)
    finite = m.values[np.isfinite(m.values)]
    if log_color is None:
        log_color = bool(finite.size and (finite > 0).all() and finite.max() / finite.min() >= 100)
    if log_color and finite.size and not (finite > 0).all():
        log_color = False
    if finite.size:
        norm = LogNorm(finite.min(), finite.max()) if log_color else Normalize(finite.min(), finite.max())
    else:
        norm = Normalize(0, 1)
    fig, ax = plt.subplots(figsize=(8.2, 6.4), dpi=110)
    ex, ey = cell_edges(m.xs, logx), cell_edges(m.ys, logy)
    cmap = matplotlib.colormaps["viridis"].copy()
    cmap.set_bad("#bbbbbb")
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(m.values), cmap=cmap, norm=norm, shading="flat")
    cb = fig.colorbar(mesh, ax=ax)
    cb.set_label(m.metric + (" (log scale)" if log_color else ""))
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    handles = []
    # Failed cells: hatched; cells with contacts: a ring.
    for iy, ix in zip(*np.nonzero(m.failed)):
        ax.add_patch(matplotlib.patches.Rectangle((ex[ix], ey[iy]), ex[ix + 1] - ex[ix], ey[iy + 1] - ey[iy],
                                                  fill=False, hatch="xx", edgecolor="#d62728", lw=0))
    if m.failed.any():
        handles.append(Patch(facecolor="none", edgecolor="#d62728", hatch="xx", label="run did not complete"))
    cx = np.sqrt(ex[:-1] * ex[1:]) if logx else (ex[:-1] + ex[1:]) / 2
    cy = np.sqrt(ey[:-1] * ey[1:]) if logy else (ey[:-1] + ey[1:]) / 2
    if m.contacts is not None and m.contacts.any():
        iy, ix = np.nonzero(m.contacts)
        ax.scatter(cx[ix], cy[iy], s=140, facecolors="none", edgecolors="#ff7f0e", linewidths=2.0, zorder=4)
        handles.append(Line2D([], [], marker="o", ls="", markerfacecolor="none", markeredgecolor="#ff7f0e",
                              markeredgewidth=2, markersize=10, label="car-car contacts"))
    if m.values.size <= 150:
        for iy in range(m.ys.size):
            for ix in range(m.xs.size):
                v = m.values[iy, ix]
                if np.isfinite(v):
                    shade = norm(v)
                    ax.text(cx[ix], cy[iy], f"{v:.2g}", ha="center", va="center", fontsize=7,
                            color="white" if shade < 0.6 else "black", zorder=5)
    drawn = {"boundary": False, "settled_curve": False, "threshold_curve": False}
    if theory is not None:
        TX, TY = np.meshgrid(theory.gx, theory.gy)
        marg = np.asarray(theory.margin, dtype=float)
        if np.nanmin(marg) < 0 < np.nanmax(marg):
            ax.contour(TX, TY, marg, levels=[0.0], colors="#d62728", linewidths=2.5, zorder=6)
            drawn["boundary"] = True
            handles.append(Line2D([], [], color="#d62728", lw=2.5,
                                  label=f"predicted stability boundary (margin = 0), {theory.label}"))
        else:
            state = "stable" if np.nanmax(marg) < 0 else "not stable"
            handles.append(Line2D([], [], color="none",
                                  label=f"theory ({theory.label}): {state} everywhere on this map, "
                                        f"margin in [{np.nanmin(marg):.2g}, {np.nanmax(marg):.2g}] 1/s"))
        ratio = np.log(np.where(np.isfinite(theory.settling_s), theory.settling_s, 1e300) / theory.duration_s)
        if np.nanmin(ratio) < 0 < np.nanmax(ratio):
            halo = [patheffects.withStroke(linewidth=3.6, foreground="black")]
            cs = ax.contour(TX, TY, ratio, levels=[0.0], colors="white", linewidths=2.0, linestyles="--", zorder=6)
            cs.set(path_effects=halo)
            drawn["settled_curve"] = True
            handles.append(Line2D([], [], color="white", lw=2.0, ls="--", path_effects=halo,
                                  label=f"predicted settling time of the slowest mode (to 2 %) = "
                                        f"the run's {theory.duration_s:g} s"))
    if threshold is not None and np.isfinite(m.values).sum() >= 4 and m.xs.size > 1 and m.ys.size > 1:
        vals = np.where(np.isfinite(m.values), m.values, np.nanmax(m.values))
        CX, CY = np.meshgrid(cx, cy)
        if vals.min() < threshold < vals.max():
            ax.contour(CX, CY, vals, levels=[threshold], colors="#ff7f0e", linewidths=1.8, linestyles=":", zorder=6)
            drawn["threshold_curve"] = True
            handles.append(Line2D([], [], color="#ff7f0e", lw=1.8, ls=":",
                                  label=f"measured: {m.metric} = {threshold:g}"))
    ax.set_xlabel(m.x_key)
    ax.set_ylabel(m.y_key)
    ax.set_title(title or f"{m.metric} over {m.x_key} x {m.y_key}", fontsize=10)
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.11), fontsize=7.5, frameon=False)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return drawn
