"""A sweep's figures as PNGs (``laneless sweep-plot``; matplotlib, optional extra ``figures``).

* :func:`stability_map`: a sweep's measured map over two keys with the theory over it;
* :func:`compare_bars`: its figures side by side, per base scenario and per law (``--compare``);
* :func:`delay_onset`: a reaction-delay sweep's measured onset beside the predicted margins;
* :func:`noise_spread`: a noise sweep's measured steady spread beside the linear prediction.

Each draws records of :mod:`sandbox.model.sweep_records`, built by :mod:`sandbox.sweep` from a
results table, and returns what it drew (for the CLI's report and the tests). The figures of one
run's recording are :mod:`sandbox.io.figures`.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sandbox.io.plotting import pyplot, save_figure
from sandbox.model.sweep_records import CompareData, DelayOnset, FundamentalSeries, MapData, NoiseSpread, TheoryOverlay

__all__ = ["Bar", "DelayOnsetDrawn", "NoiseSpreadDrawn", "compare_bars", "delay_onset", "fundamental_diagram",
           "noise_spread",
           "stability_map"]


# --------------------------------------------------------------------------
# Stability maps (``laneless sweep-plot``): a sweep's measured map with the theory over it
# --------------------------------------------------------------------------


def stability_map(m: MapData, png: str | Path, *, theory: TheoryOverlay | None = None,
                  threshold: float | None = None, log_color: bool | None = None, title: str = "") -> dict:
    """Draw the map to ``png``: cells coloured by the metric, failed cells hatched, cells with
    car-car contacts ringed, the predicted stability boundary (margin = 0), the curve where the
    predicted settling time equals the run's length and, with ``threshold``, the measured contour.
    Returns what was drawn (for the CLI's report)."""
    import matplotlib

    plt = pyplot()
    norm, log_color = _map_norm(m.values, log_color)
    fig, ax = plt.subplots(figsize=(8.2, 6.4), dpi=110)
    ex, ey = m.x_edges, m.y_edges
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#bbbbbb")  # (a copy: set_bad is being deprecated)
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(m.values), cmap=cmap, norm=norm, shading="flat")
    cb = fig.colorbar(mesh, ax=ax)
    cb.set_label(m.metric + (" (log scale)" if log_color else ""))
    if m.log_x:
        ax.set_xscale("log")
    if m.log_y:
        ax.set_yscale("log")
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    handles: list = []
    _map_cells(ax, m, norm, handles)
    drawn = {"boundary": False, "settled_curve": False, "threshold_curve": False}
    if theory is not None:
        _theory_curves(ax, theory, handles, drawn)
    if threshold is not None and np.isfinite(m.values).sum() >= 4 and m.xs.size > 1 and m.ys.size > 1:
        _threshold_curve(ax, m, threshold, handles, drawn)
    ax.set_xlabel(m.x_key)
    ax.set_ylabel(m.y_key)
    ax.set_title(title or f"{m.metric} over {m.x_key} x {m.y_key}", fontsize=10)
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.11), fontsize=7.5, frameon=False)
    fig.tight_layout()
    save_figure(fig, png)
    plt.close(fig)
    return drawn


def _map_norm(values: np.ndarray, log_color: bool | None):
    """The colour scale over the finite values (log when asked, or by default when they are positive
    and span 100 x), and whether it is a log scale."""
    from matplotlib.colors import LogNorm, Normalize

    finite = values[np.isfinite(values)]
    if log_color is None:
        log_color = bool(finite.size and (finite > 0).all() and finite.max() / finite.min() >= 100)
    if log_color and finite.size and not (finite > 0).all():
        log_color = False
    if not finite.size:
        return Normalize(0, 1), log_color
    return (LogNorm if log_color else Normalize)(finite.min(), finite.max()), log_color


def _map_cells(ax, m: MapData, norm, handles: list) -> None:
    """Failed cells hatched, cells with car-car contacts ringed, and (on a small map) each cell's value."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    ex, ey = m.x_edges, m.y_edges
    for iy, ix in zip(*np.nonzero(m.failed)):
        ax.add_patch(Rectangle((ex[ix], ey[iy]), ex[ix + 1] - ex[ix], ey[iy + 1] - ey[iy],
                               fill=False, hatch="xx", edgecolor="#d62728", lw=0))
    if m.failed.any():
        handles.append(Patch(facecolor="none", edgecolor="#d62728", hatch="xx", label="run did not complete"))
    cx, cy = m.x_centres, m.y_centres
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
                    ax.text(cx[ix], cy[iy], f"{v:.2g}", ha="center", va="center", fontsize=7,
                            color="white" if norm(v) < 0.6 else "black", zorder=5)


def _theory_curves(ax, theory: TheoryOverlay, handles: list, drawn: dict) -> None:
    """The predicted stability boundary (margin = 0; or a note that the map is on one side of it) and
    the curve where the predicted settling time equals the run's length."""
    from matplotlib import patheffects
    from matplotlib.lines import Line2D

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


def _threshold_curve(ax, m: MapData, threshold: float, handles: list, drawn: dict) -> None:
    """The measured contour where the metric crosses ``threshold`` (missing cells count as the largest value)."""
    from matplotlib.lines import Line2D

    vals = np.where(np.isfinite(m.values), m.values, np.nanmax(m.values))
    CX, CY = np.meshgrid(m.x_centres, m.y_centres)
    if vals.min() < threshold < vals.max():
        ax.contour(CX, CY, vals, levels=[threshold], colors="#ff7f0e", linewidths=1.8, linestyles=":", zorder=6)
        drawn["threshold_curve"] = True
        handles.append(Line2D([], [], color="#ff7f0e", lw=1.8, ls=":", label=f"measured: {m.metric} = {threshold:g}"))


# --------------------------------------------------------------------------
# Side by side (``laneless sweep-plot --compare``): each figure per base scenario and per law
# --------------------------------------------------------------------------


class Bar(NamedTuple):
    """One bar as drawn: what it shows and where it is in the PNG."""

    figure: str
    group: str
    value: str
    """The compared key's value (the law)."""
    height: float
    box_px: tuple[int, int, int, int]
    """(left, top, right, bottom) in the PNG's pixels, origin at the top left."""


def compare_bars(c: CompareData, png: str | Path, *, title: str = "") -> list[Bar]:
    """One panel per figure, bars grouped by base scenario, one colour per compared value, each
    bar labelled with its number (a log scale when a panel's positive values span 100 x or more;
    a zero or a missing value is written at the foot of its place, a cell with failed runs hatched).
    Returns the bars drawn, with their pixel boxes."""
    plt = pyplot()
    from matplotlib.patches import Patch

    n_fig, n_val = len(c.figures), len(c.values)
    ncols = min(n_fig, 3)
    nrows = -(-n_fig // ncols)
    dpi = 100
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 3.5 * nrows + 0.8), dpi=dpi, squeeze=False)
    colours = [plt.get_cmap("tab10")(i % 10) for i in range(n_val)]
    drawn: list[tuple[str, str, str, float, object]] = []
    for f in range(n_fig):
        _bar_panel(axes[f // ncols][f % ncols], c, f, colours, drawn)
    for f in range(n_fig, nrows * ncols):
        axes[f // ncols][f % ncols].axis("off")
    handles = [Patch(facecolor=colours[v], edgecolor="black", label=f"{c.key} = {c.values[v]}") for v in range(n_val)]
    if c.failed.any():
        handles.append(Patch(facecolor="white", edgecolor="black", hatch="xx", label="some runs did not complete"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.canvas.draw()
    height_px = int(round(fig.get_size_inches()[1] * dpi))
    bars = []
    for name, group, value, h, rect in drawn:
        bb = rect.get_window_extent()
        bars.append(Bar(name, group, value, h, (int(np.floor(bb.x0)), int(np.floor(height_px - bb.y1)),
                                               int(np.ceil(bb.x1)), int(np.ceil(height_px - bb.y0)))))
    save_figure(fig, Path(png), dpi=dpi)
    plt.close(fig)
    return bars


def _bar_panel(ax, c: CompareData, f: int, colours: list, drawn: list) -> None:
    """The panel of figure ``f``: its scale (log when its positive values span 100 x), one bar per
    group and value with its number (a zero or a missing value written at the foot), failed cells
    hatched; each bar drawn is appended to ``drawn`` as (figure, group, value, height, artist)."""
    name, n_grp, n_val = c.figures[f], len(c.groups), len(c.values)
    width = 0.8 / max(n_val, 1)
    vals = c.table[:, :, f]
    finite = vals[np.isfinite(vals)]
    log = bool(finite.size and (finite > 0).all() and finite.max() / finite.min() >= 100)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(finite.min() / 10, finite.max() * 10)
    elif finite.size:
        top = max(float(finite.max()), 0.0)
        ax.set_ylim(min(float(finite.min()), 0.0) * 1.15, top * 1.2 if top > 0 else 1.0)
    else:
        ax.set_ylim(0, 1)
    foot = ax.get_ylim()[0]
    for g in range(n_grp):
        for v in range(n_val):
            x = g + (v - (n_val - 1) / 2) * width
            h = vals[g, v]
            hatch = "xx" if c.failed[g, v] else None
            if np.isfinite(h) and h != 0:
                bottom = foot if log else 0.0
                (rect,) = ax.bar(x, h - bottom, width * 0.92, bottom=bottom, color=colours[v], hatch=hatch,
                                 edgecolor="black", linewidth=0.6)
                drawn.append((name, c.groups[g], c.values[v], float(h), rect))
                ax.text(x, h, f"{h:.3g}", ha="center", va="bottom", fontsize=7)
            else:
                ax.text(x, foot, "0" if np.isfinite(h) else "n/a", ha="center", va="bottom", fontsize=8,
                        color=colours[v], fontweight="bold")
    ax.set_xticks(range(n_grp))
    ax.set_xticklabels([g or "(base)" for g in c.groups], fontsize=8)
    ax.set_xlim(-0.6, n_grp - 0.4)
    ax.set_title(name + (" (log scale)" if log else ""), fontsize=9)
    ax.grid(axis="y", alpha=0.3)


# --------------------------------------------------------------------------
# Reaction-delay sweeps: measured onset beside the predicted margins (``laneless sweep-plot``)
# --------------------------------------------------------------------------


class DelayOnsetDrawn(NamedTuple):
    """What :func:`delay_onset` drew in one panel row, read back from the artists (for tests)."""

    group: str
    tau_max_s: float
    """x of the continuous-margin line (NaN when not drawn) [s]."""
    sampled_s: float
    """x of the sampled-margin line d_max dt (NaN when not drawn) [s]."""
    bracket_s: tuple[float, float]
    """The shaded measured bracket (largest stable, onset) [s] (NaN where open)."""
    points: int
    """Measured rates drawn."""


def delay_onset(panels: Iterable[DelayOnset], png: str | Path, *, title: str = "") -> list[DelayOnsetDrawn]:
    """Per base scenario, two panels against the reaction delay: the measured growth rate of the
    speed-error envelope (symmetric log scale; circles decay, crosses grow, triangles faulted) with
    the predicted rate of the sampled system (a line), and the final/initial envelope ratio (log
    scale); in both, vertical lines at the predicted continuous margin tau_max (dashed) and the
    sampled margin d_max dt (dotted), and the measured onset bracket shaded."""
    plt = pyplot()

    panels = list(panels)
    dpi = 100
    fig, axes = plt.subplots(len(panels), 2, figsize=(11, 4.6 * len(panels) + 0.6), dpi=dpi, squeeze=False)
    out = [_delay_row(axes[row][0], axes[row][1], d) for row, d in enumerate(panels)]
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, Path(png), dpi=dpi)
    plt.close(fig)
    return out


#: A panel's legend below its axes (under the x label), where it covers no point or line.
_BELOW = dict(loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)


def _delay_row(ax_r, ax_q, d: DelayOnset) -> DelayOnsetDrawn:
    """One base scenario's row: the growth rates (left), the envelope ratios (right), and in both the
    predicted margins and the measured onset bracket."""
    ok = d.measured & np.isfinite(d.rate_per_s)
    _delay_rates(ax_r, d, ok)
    qok = d.measured & np.isfinite(d.ratio) & (d.ratio > 0)
    ax_q.set_yscale("log")
    for mask, style, colour in ((qok & ~d.unstable, "o", "tab:blue"), (qok & d.unstable & ~d.fault, "x", "tab:red"),
                                (qok & d.fault, "^", "tab:red")):
        ax_q.plot(d.delay_s[mask], d.ratio[mask], style, color=colour, ms=7)
    ax_q.axhline(1.0, color="black", lw=0.6)
    ax_q.set_ylabel("final / initial envelope")
    lo = d.last_stable_s if np.isfinite(d.last_stable_s) else float("nan")
    hi = d.onset_s if np.isfinite(d.onset_s) else float("nan")
    for ax in (ax_r, ax_q):
        tau, samp = _delay_marks(ax, d, lo, hi)
    ax_r.set_title((f"{d.group}: " if d.group else "") + "measured growth rate vs delay", fontsize=9)
    ax_q.set_title((f"{d.group}: " if d.group else "") + "final / initial speed-error envelope", fontsize=9)
    ax_r.legend(fontsize=7, **_BELOW)
    return DelayOnsetDrawn(d.group, tau, samp, (lo, hi), int(ok.sum()))


def _delay_rates(ax, d: DelayOnset, ok: np.ndarray) -> None:
    """The measured growth rates (symmetric log scale) and the sampled system's predicted rate."""
    p = d.prediction
    rates = d.rate_per_s[ok]
    small = np.abs(rates[rates != 0]) if rates.size else np.array([])
    lin = 10.0 ** float(np.floor(np.log10(small.min()))) if small.size else 1e-3
    ax.set_yscale("symlog", linthresh=lin)
    if p is not None:
        xs = np.asarray(p.ticks) * p.dt_s
        keep = xs <= max(float(d.delay_s.max()) if d.delay_s.size else 0.0, p.tau_max_s) * 1.05
        ax.plot(xs[keep], np.asarray(p.rate_per_s)[keep], "-", color="0.45", lw=1.2,
                label="predicted rate, sampled: log(rho(d)) / dt")
    stable = ok & ~d.unstable
    grows = ok & d.unstable & ~d.fault
    faulted = ok & d.fault
    ax.plot(d.delay_s[stable], d.rate_per_s[stable], "o", color="tab:blue", label="measured: decays")
    ax.plot(d.delay_s[grows], d.rate_per_s[grows], "x", color="tab:red", ms=8, mew=2, label="measured: grows")
    ax.plot(d.delay_s[faulted], d.rate_per_s[faulted], "^", color="tab:red", label="measured: fault (unstable)")
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set_ylabel("growth rate of the speed-error envelope [1/s]")


def _delay_marks(ax, d: DelayOnset, lo: float, hi: float) -> tuple[float, float]:
    """The predicted margins tau_max (dashed) and d_max dt (dotted) and the measured bracket (lo, hi]
    (shaded); returns the margins' x as drawn (NaN when there is no prediction)."""
    p = d.prediction
    tau = samp = float("nan")
    if p is not None:
        tl = ax.axvline(p.tau_max_s, color="tab:green", ls="--", lw=1.4,
                        label=f"predicted tau_max (continuous) {p.tau_max_s:.4g} s")
        sl = ax.axvline(p.sampled_max_s, color="tab:purple", ls=":", lw=1.8,
                        label=f"predicted d_max dt (sampled) {p.sampled_max_s:.4g} s")
        tau, samp = float(tl.get_xdata()[0]), float(sl.get_xdata()[0])
    if np.isfinite(lo) or np.isfinite(hi):
        a = lo if np.isfinite(lo) else float(d.delay_s.min())
        b = hi if np.isfinite(hi) else float(d.delay_s.max())
        ax.axvspan(a, b, color="tab:orange", alpha=0.25, label=f"measured onset in ({lo:.4g}, {hi:.4g}] s")
    ax.set_xlabel("reaction delay laws.reaction_delay_s [s]")
    ax.grid(alpha=0.3)
    return tau, samp


# --------------------------------------------------------------------------
# Noise sweeps: measured steady spread beside the linear prediction (``laneless sweep-plot``)
# --------------------------------------------------------------------------


class NoiseSpreadDrawn(NamedTuple):
    """What :func:`noise_spread` drew in one panel row, read back from the artists (for tests)."""

    group: str
    points: dict
    """Axis -> measured points drawn."""
    curve: dict
    """Axis -> (levels, predicted std) of the drawn prediction line ((), () when not drawn)."""


def noise_spread(panels: Iterable[NoiseSpread], png: str | Path, *, title: str = "") -> list[NoiseSpreadDrawn]:
    """Per base scenario, three panels against the noise level: the measured steady std of the Y gap
    to the leader and of x (circles, the RMS over the cars) with the linear prediction (a line) and
    the run monitor's own prediction (plus signs, on the line when both read the same graphs), and
    the measured/predicted ratio of both axes with 1 marked."""
    plt = pyplot()

    panels = list(panels)
    dpi = 100
    fig, axes = plt.subplots(len(panels), 3, figsize=(14, 4.6 * len(panels) + 0.6), dpi=dpi, squeeze=False)
    out = [_noise_row(axes[row], d) for row, d in enumerate(panels)]
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, Path(png), dpi=dpi)
    plt.close(fig)
    return out


def _noise_row(axes_row, d: NoiseSpread) -> NoiseSpreadDrawn:
    """One base scenario's row: the Y gap and x spreads against the level, then both ratios."""
    unit = "m/s" if d.key.endswith("_mps") else "m"
    top = float(d.level.max()) if d.level.size else 1.0
    grid = np.linspace(0.0, top * 1.05 if top > 0 else 1.0, 200)
    points, curves = {}, {}
    ax_q = axes_row[2]
    for col, (axis, what, colour) in enumerate((("y", "Y gap to the leader", "tab:blue"),
                                                ("x", "lateral position x", "tab:orange"))):
        points[axis], curves[axis] = _noise_axis(axes_row[col], d, axis, what, colour, grid, unit)
        r = d.ratio(axis)
        keep = d.ok & np.isfinite(d.measured[axis]) & np.isfinite(r)
        ax_q.plot(d.level[keep], r[keep], "o" if axis == "y" else "s", color=colour, ms=7,
                  label=f"{axis}: measured / predicted")
    ax_q.axhline(1.0, color="black", lw=0.8)
    shown = [v for a in ("y", "x") for v in d.ratio(a)[d.ok] if np.isfinite(v)]
    ax_q.set_ylim(min([0.8, *[v - 0.05 for v in shown]]), max([1.2, *[v + 0.05 for v in shown]]))
    ax_q.set_xlim(left=0.0)
    ax_q.set_xlabel(f"{d.key} [{unit}]")
    ax_q.set_ylabel("measured / predicted std")
    ax_q.set_title((f"{d.group}: " if d.group else "") + "ratio (1 = the prediction)", fontsize=9)
    ax_q.grid(alpha=0.3)
    ax_q.legend(fontsize=7, **_BELOW)
    return NoiseSpreadDrawn(d.group, points, curves)


def _noise_axis(ax, d: NoiseSpread, axis: str, what: str, colour: str, grid: np.ndarray,
                unit: str) -> tuple[int, tuple]:
    """One axis's panel: the prediction line, the measured points and the run monitor's prediction;
    returns the points drawn and the line as (levels, std) (((), ()) when there is no prediction)."""
    curve: tuple = ((), ())
    if d.prediction is not None:
        (line,) = ax.plot(grid, d.prediction.curve(axis, grid), "-", color="0.35", lw=1.3,
                          label="predicted: sqrt(mean_i(sigma_p^2 A_i + sigma_v^2 B_i))")
        curve = (tuple(line.get_xdata()), tuple(line.get_ydata()))
    ok = d.ok & np.isfinite(d.measured[axis])
    (pts,) = ax.plot(d.level[ok], d.measured[axis][ok], "o", color=colour, ms=7,
                     label="measured (RMS over cars of each car's std)")
    mon = ok & np.isfinite(d.monitor[axis])
    if mon.any():
        ax.plot(d.level[mon], d.monitor[axis][mon], "+", color="black", ms=10, mew=1.2,
                label="the run's own monitor prediction")
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel(f"{d.key} [{unit}]")
    ax.set_ylabel(f"steady std of the {what} [m]")
    ax.set_title((f"{d.group}: " if d.group else "") + f"{what}: measured vs predicted", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, **_BELOW)
    return len(pts.get_xdata()), curve


# --------------------------------------------------------------------------
# Fundamental diagrams (``laneless sweep-plot`` of a demand sweep on an open road)
# --------------------------------------------------------------------------


def fundamental_diagram(series: Iterable[FundamentalSeries], png: str | Path, *, title: str = "",
                        theory: dict | None = None, congested: dict | None = None) -> list[int]:
    """Flow against density and speed against density, one series per law (filled: the queue does not grow;
    open: it grows), each law's measured capacity as a horizontal line on the flow panel, and with
    ``theory`` (law -> :class:`sandbox.model.fundamental.FundamentalDiagram`) each law's homogeneous
    equilibrium curve (dashed) and its capacity; with ``congested`` (law -> ``(density, flow, speed)`` arrays,
    e.g. the intervals of a bottleneck's upstream section) the congested branch as crosses. Returns the points
    drawn per law (free branch)."""
    plt = pyplot()
    series = list(series)
    dpi = 100
    fig, (aq, au) = plt.subplots(1, 2, figsize=(12, 4.8), dpi=dpi)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    drawn = []
    for i, s in enumerate(series):
        c = colours[i % len(colours)]
        ok = np.isfinite(s.flow_veh_per_h) & np.isfinite(s.density_veh_per_km)
        for ax, y in ((aq, s.flow_veh_per_h), (au, s.speed_mps)):
            ax.plot(s.density_veh_per_km[ok], y[ok], "-", color=c, alpha=0.5)
            free = ok & ~s.grows
            ax.plot(s.density_veh_per_km[free], y[free], "o", color=c, label=f"{s.law}" if ax is aq else None)
            ax.plot(s.density_veh_per_km[ok & s.grows], y[ok & s.grows], "o", mfc="none", color=c,
                    label=f"{s.law}: queue grows" if ax is aq else None)
        th = (theory or {}).get(s.law)
        if th is not None:
            aq.plot(th.density_veh_per_km, th.flow_veh_per_h, "--", color=c, lw=1,
                    label=f"{s.law} equilibrium, capacity {th.capacity_veh_per_h:,.0f} veh/h")
            au.plot(th.density_veh_per_km, th.speed_mps, "--", color=c, lw=1)
        cap = s.capacity_veh_per_h
        if cap is not None:
            aq.axhline(cap, color=c, ls=":", lw=1, label=f"{s.law} capacity {cap:,.0f} veh/h (demand)")
        drawn.append(int(ok.sum()))
    known = [s.law for s in series]
    for law, (k, q, u) in (congested or {}).items():
        i = known.index(law) if law in known else len(known) + list(congested).index(law)
        c = colours[i % len(colours)]
        aq.plot(k, q, "x", color=c, label=f"{law}: congested (bottleneck upstream)")
        au.plot(k, u, "x", color=c)
    aq.set_xlabel("density [veh/km]")
    aq.set_ylabel("flow [veh/h]")
    au.set_xlabel("density [veh/km]")
    au.set_ylabel("space-mean speed [m/s]")
    aq.legend(fontsize=7, loc="upper right")
    for ax in (aq, au):
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, Path(png), dpi=dpi)
    plt.close(fig)
    return drawn
