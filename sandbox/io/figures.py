"""The paper's kinds of figure as PNGs, from a recording read back (matplotlib, optional extra ``figures``).

* :func:`formation_snapshots`: X-Y snapshots of the formation at given times
  (the paper's Changing formations figures; by default before, during and after
  the scenario's first event, :func:`default_times`), cars drawn to scale,
  each car at its own recorded size (its vehicle class's, :func:`car_sizes`), coloured by level, the
  walls as recorded and the obstacles on the road;
* :func:`x_against_time`: x-coordinates against time (the Obstacle figure);
* :func:`vy_against_time`: y-velocities against time, with the same cars of a
  reference run (for example the same scenario without the obstacle) dashed;

The time plots mark the scenario's scheduled events and each obstacle's time on the road.
* :func:`errors_against_time`: the theory's spacing errors against time (log scale),
  recomputed from the recorded state.
* :func:`space_time`: the space-time diagram, position along the road against time, one line per car
  coloured by its speed along the road (a colour bar), so a jam reads as a band running backwards; on a
  ring, position modulo the ring's length with each line broken at the wrap. From the long read
  (:attr:`sandbox.io.readback.Recording.car_frames`), so an open road's thousands of cars cost their
  car-frames; the segments are :func:`space_time_segments`'.
* :func:`error_vs_level`: the peak gap error per level (log scale) beside the predicted amplification
  ``e1 peak^(l-1)`` (continuous and sampled), and the measured ratio per level beside both peaks, from the
  summary's ``string_stability`` section stored in the recording (:func:`string_levels`); written by
  :func:`write_all` only where it measures something (:func:`string_figure_reason`): more than
  :data:`MIN_STRING_LEVELS` levels, and a driven leader (its recorded speed varies by more than
  :data:`DRIVEN_LEADER_MPS`) or a level-1 peak gap error of at least :data:`NUMERICAL_FLOOR_M` (below it
  the level-by-level ratios are ratios of rounding noise) and of :data:`HEAD_FRACTION` of the largest level's
  peak (the disturbance enters at the head), that passes (with an undriven leader, a final
  gap error below :data:`LASTING_FRACTION` of the largest peak: else it is a lasting offset).

Long formations stay readable: past :data:`LEGEND_CARS` cars a plot colours by level on a colour bar
instead of one legend entry per car, car id labels are thinned to :data:`ID_LABELS` per panel, event
labels to :data:`EVENT_LABELS` per plot (events of one action in a row share a label), and a formation
much longer than the road is wide is drawn with the along-road axis compressed (the panel says by how
much) beside a panel zoomed on the leader's end at true scale. Every legend sits outside the axes.

Each function takes a :class:`sandbox.io.readback.Recording` and writes one PNG.
A sweep's figures (``laneless sweep-plot``) are :mod:`sandbox.io.sweep_figures`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sandbox.io.plotting import pyplot, save_figure
from sandbox.io.readback import Recording, errors_over_time, final_errors, recorded_overrides

__all__ = ["DRIVEN_LEADER_MPS", "FIGURES", "MIN_STRING_LEVELS", "NUMERICAL_FLOOR_M", "STRING_FIGURE",
           "car_rectangles", "car_sizes", "default_times", "error_vs_level", "errors_against_time",
           "formation_snapshots", "leader_driven", "pick_cars", "ring_length", "space_time", "space_time_segments",
           "string_figure_reason", "string_levels", "vy_against_time", "write_all", "x_against_time"]

FIGURES = ("formation", "x_vs_time", "vy_vs_time", "spacing_errors", "space_time")
#: The figure written beside :data:`FIGURES` when the recording has per-level string-stability data.
STRING_FIGURE = "error_vs_level"
#: ``error_vs_level`` needs more levels than this.
MIN_STRING_LEVELS = 3
#: A level-1 peak gap error below this is the numerical floor, not a disturbance [m] (float64 positions of
#: a few km round at ~1e-12 m; the consensus law's residual after settling is of that order).
NUMERICAL_FLOOR_M = 1e-6
#: With an undriven leader, a final gap error of at least this fraction of the largest peak is a lasting
#: offset (the formation settled somewhere else than g_y/W), not a passing disturbance.
LASTING_FRACTION = 0.5
#: With an undriven leader, level 1's peak must be at least this fraction of the largest level's peak: a
#: disturbance entering further down (an obstacle at level 3, a lane change at level 2) is not measured
#: from the head.
HEAD_FRACTION = 1e-3
#: The leader is driven when its recorded speed varies by more than this [m/s].
DRIVEN_LEADER_MPS = 1e-6
#: Up to this many cars a time plot has one legend entry per car; past it, a colour bar of the levels.
LEGEND_CARS = 12
#: Past this many levels the formation colours its levels on a colour bar instead of legend entries.
LEGEND_LEVELS = 8
#: Car id labels drawn per formation panel at most (every k-th car past it).
ID_LABELS = 24
#: Scheduled-event labels per time plot at most (the marks are all drawn).
EVENT_LABELS = 8
#: A formation taller than this many times its width is drawn compressed along the road, with a zoom.
MAX_ASPECT = 6.0


def _colour(level: int):
    from sandbox.io.recording import level_colour

    r, g, b = level_colour(int(level))
    return (r / 255, g / 255, b / 255)


def pick_cars(rec: Recording, cars=None, limit: int = 24) -> np.ndarray:
    """Column indices of the cars to plot: the given ids, or all (evenly thinned past ``limit``)."""
    if cars:
        want = [int(c) for c in cars]
        missing = sorted(set(want) - set(rec.ids.tolist()))
        if missing:
            raise ValueError(f"cars {missing} are not in the recording (ids {rec.ids.min()}..{rec.ids.max()})")
        return np.array([int(np.flatnonzero(rec.ids == c)[0]) for c in want])
    n = rec.n_cars
    return np.arange(n) if n <= limit else np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def _title(rec: Recording) -> str:
    p = rec.properties
    inc = "" if rec.complete else " [incomplete recording]"
    return f"{p.get('scenario', '?')} (seed {p.get('seed', '?')}){inc}"


def default_times(rec: Recording) -> list[float]:
    """Snapshot times when none are given: before, during and after the scenario's first scheduled event
    (during = the recorded frame, between it and the next event at another time, that is furthest, in
    the leader's frame, both from the formation before it and from the formation at the end of that
    interval); without events the start, 40 % of the way and the end. On an open road, each of these moves
    to the next frame with a car on the road (an empty road has no formation to draw)."""
    t = rec.t_s
    if not rec.scripted:
        picks = [0, int(0.4 * (rec.n_frames - 1)), rec.n_frames - 1]
        if rec.fleet_changes:
            occupied = np.flatnonzero(np.diff(rec.car_frames.offsets) > 0)
            if occupied.size:
                picks = sorted({int(occupied[min(np.searchsorted(occupied, k), occupied.size - 1)]) for k in picks})
        return [float(t[k]) for k in picks]
    first = rec.scripted[0].at_s
    later = [e.at_s for e in rec.scripted if e.at_s > first]
    stop = later[0] if later else float(t[-1]) + 1.0
    before = t[t < first]
    b = float(before[-1]) if before.size else float(t[0])
    window = np.flatnonzero((t >= first) & (t < stop))
    if window.size:
        rel = rec.y_m[window] - rec.leader_y_m[window, None]

        def away(k: int) -> np.ndarray:
            return np.nanmax(np.hypot(rec.x_m[window] - rec.x_m[k], rel - (rec.y_m[k] - rec.leader_y_m[k])), axis=1)

        # Furthest from both where the formation was before and where it is at the end of the window:
        # the middle of a lasting change, the peak of a passing one.
        dist = np.minimum(away(max(before.size - 1, 0)), away(int(window[-1])))
        d = float(t[window[int(np.nanargmax(dist))]])
    else:
        d = float(first)
    return sorted({b, d, float(t[-1])})


def car_sizes(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Each car's (width, length) [m] in column order, as the recording drew it: the half sizes of the
    ``world/cars`` boxes (a vehicle class each, snapped to the class sizes in the ``vehicle_classes``
    property when they match to float32), else the scenario-wide ``car_width_m`` x ``car_length_m``."""
    n = rec.n_cars
    halves = getattr(rec, "half_sizes_m", None)
    if halves is None:
        halves = _recorded_halves(rec.path, n)
    if halves is None or np.shape(halves) != (n, 2):
        w, ln = float(rec.properties.get("car_width_m", "1.8")), float(rec.properties.get("car_length_m", "4.5"))
        return np.full(n, w), np.full(n, ln)
    size = 2 * np.asarray(halves, dtype=np.float64)
    try:
        classes = json.loads(rec.properties.get("vehicle_classes") or "{}")
    except ValueError:
        classes = {}
    for length, width, *_ in classes.values():  # the exact class sizes for the float32 the viewer holds
        exact = np.array([float(width), float(length)])
        hit = np.all(np.abs(size - exact) <= 1e-6 * np.maximum(exact, 1.0), axis=1)
        size[hit] = exact
    return size[:, 0], size[:, 1]


def _recorded_halves(path: Path, n: int):
    """The static half sizes of ``world/cars`` read from the ``.rrd`` (None when absent or unreadable)."""
    try:
        from sandbox.io import layout as L
        from sandbox.io.rrd import RrdStore, first_value

        if not Path(path).is_file():
            return None
        v = first_value(RrdStore(Path(path)).table(None, [L.CARS.query]), L.CARS.column("half_sizes", "Boxes2D"))
    except Exception:  # noqa: BLE001 - an older or cut recording: the scenario-wide size
        return None
    return None if v is None or len(v) != n else np.asarray(v, dtype=np.float64)


def car_rectangles(x: np.ndarray, y: np.ndarray, width: np.ndarray, length: np.ndarray) -> np.ndarray:
    """The cars' boxes as (n, 4) rows of (left, bottom, width, length) [m]: centred on (x, y), ``width``
    across the road, ``length`` along it (axis-aligned; on a road with ramps the formation panels draw the
    bodies turned, :func:`sandbox.model.ramps.outlines`)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    width, length = np.broadcast_to(width, x.shape).astype(float), np.broadcast_to(length, x.shape).astype(float)
    return np.column_stack((x - width / 2, y - length / 2, width, length))


def _obstacle_patch(o, on: bool):
    from matplotlib.patches import Circle, Rectangle

    style = dict(facecolor="0.15" if on else "none", edgecolor="0.15", lw=1.2, hatch=None if on else "//",
                 ls="-" if on else "--", zorder=3)
    if o.shape == "box":
        return Rectangle((o.x_m - o.width_m / 2, o.y_m - o.length_m / 2), o.width_m, o.length_m, **style)
    return Circle((o.x_m, o.y_m), o.width_m / 2, **style)


def _span_text(o) -> str:
    until = f"{o.until_s:g} s" if o.until_s is not None else "the end"
    return f"on the road {o.from_s:g} s to {until}"


def _wall_x_range(rec: Recording, lo: float, hi: float, width: float) -> tuple[float, float]:
    """The walls' lateral extent over the y-window [lo, hi] (the road's width when no walls were recorded)."""
    xs = []
    for w in rec.walls:
        if w.shape[0] == 0:
            continue
        ys = np.linspace(lo, hi, 64)
        order = np.argsort(w[:, 1])
        xs.append(np.interp(ys, w[order, 1], w[order, 0]))
    if xs:
        allx = np.concatenate(xs)
        return float(allx.min()), float(allx.max())
    return (0.0, width) if np.isfinite(width) else (np.nan, np.nan)


def formation_snapshots(rec: Recording, out: Path, times_s=None, label_limit: int = ID_LABELS) -> Path:
    """One panel per time: the walls as recorded (polylines), the obstacles on the road then (shape and
    name; dashed when not on the road at that time), each car at its recorded size (:func:`car_sizes`)
    coloured by level with its id (thinned to ``label_limit`` labels), the leader (a triangle pointing in
    the direction of travel); travel up. A formation more than :data:`MAX_ASPECT` times longer than the
    road is wide is drawn compressed along the road, with a second row zoomed on its head at true scale.
    Past :data:`LEGEND_LEVELS` levels the levels are a colour bar. Times must lie in the recording."""
    plt = pyplot()
    if times_s is None or len(times_s) == 0:
        times_s = default_times(rec)
    for t in times_s:
        rec.require_time(t)
    frames = [rec.frame_at(t) for t in times_s]
    sizes = car_sizes(rec)
    windows = [_window(rec, k) for k in frames]
    long_ = any(w.tall for w in windows)
    ratio = max(min((w.y_hi - w.y_lo) / (w.x_hi - w.x_lo), MAX_ASPECT) for w in windows)  # panel height / width
    size = (3.4 * len(frames) + 1.2, 11.5) if long_ else (4.4 * len(frames), min(6.6, 3.5 * ratio + 1.8))
    fig, axes = plt.subplots(2 if long_ else 1, len(frames), figsize=size, squeeze=False, layout="constrained")
    shown = sorted({int(v) for k in frames for v in rec.frame_cars(k)[3]})
    scale = _level_scale(shown) if len(shown) > LEGEND_LEVELS else None
    drawn = _Drawn(set(), False, False)
    for j, (k, w) in enumerate(zip(frames, windows)):
        drawn = drawn.join(_formation_panel(axes[0][j], rec, k, label_limit, sizes, w, scale))
        if long_:
            _formation_panel(axes[1][j], rec, k, label_limit, sizes, w.zoom(float(rec.properties.get(
                "level_gap_m", "50"))), scale)
    handles = _formation_legend(drawn, levels=scale is None, leader=not rec.fleet_changes)
    if scale is not None:
        _level_colour_bar(fig, axes.ravel().tolist(), scale)
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6), fontsize=8, frameon=False)
    fig.suptitle(f"{_title(rec)}: formation")
    save_figure(fig, out, dpi=110)
    plt.close(fig)
    return out


class _Drawn(NamedTuple):
    """What the formation panels drew, for the legend."""

    levels: set
    obstacle: bool
    """Some obstacle was drawn."""
    gone: bool
    """Some obstacle was drawn while not on the road (dashed)."""

    def join(self, other: _Drawn) -> _Drawn:
        return _Drawn(self.levels | other.levels, self.obstacle or other.obstacle, self.gone or other.gone)


class _Window(NamedTuple):
    """The part of the road a formation panel shows."""

    y_lo: float
    y_hi: float
    x_lo: float
    x_hi: float
    obstacles: tuple
    """The obstacles near the formation (drawn)."""
    tall: bool
    """Longer than :data:`MAX_ASPECT` times its width: drawn compressed along the road."""
    zoomed: bool = False

    def zoom(self, gap_m: float) -> _Window:
        """The head of the formation (its leading end): :data:`MAX_ASPECT` road widths long (true scale), or
        its first four levels when they are longer (compressed less than the whole)."""
        true = MAX_ASPECT * (self.x_hi - self.x_lo)
        span = min(self.y_hi - self.y_lo, max(true, 4.3 * gap_m))
        return self._replace(y_lo=self.y_hi - span, tall=span > true * 1.0001, zoomed=True)


def _window(rec: Recording, k: int) -> _Window:
    """Frame ``k``'s window: the cars and the leader with a margin, the obstacles near them, the walls' width."""
    width = float(rec.properties.get("road_width_m", "nan"))
    gap = float(rec.properties.get("level_gap_m", "50"))
    _, x, y, _ = rec.frame_cars(k)  # an open road: the cars on the road at that frame
    ly = np.nan if rec.fleet_changes else float(rec.leader_y_m[k])  # an open road's heads have virtual leaders
    ends = np.concatenate([y, [ly] if np.isfinite(ly) else []])
    if not ends.size:  # an empty road: its first stretch
        ends = np.array([0.0, gap])
    lo, hi = float(ends.min()) - 0.4 * gap, float(ends.max()) + 0.3 * gap
    near = tuple(o for o in rec.obstacles if lo - gap <= o.y_m <= hi + gap)
    for o in near:
        lo, hi = min(lo, o.y_m - 0.2 * gap), max(hi, o.y_m + 0.2 * gap)
    if not x.size:
        x = np.array([0.0, width if np.isfinite(width) else 1.0])
    x0, x1 = _wall_x_range(rec, lo, hi, width)
    if np.isfinite(x0) and np.isfinite(x1) and x1 > x0:
        pad = 0.05 * (x1 - x0)
        x0, x1 = min(x0, float(x.min())) - pad, max(x1, float(x.max())) + pad
    else:
        x0, x1 = float(x.min()) - 5.0, float(x.max()) + 5.0
    h, w = hi - lo, x1 - x0
    if h < w:  # a road wider than the formation is long: more of the road ahead and behind, up to MAX_ASPECT x
        grow = min(w, MAX_ASPECT * h) - h
        lo, hi = lo - grow / 2, hi + grow / 2
    return _Window(lo, hi, x0, x1, near, (hi - lo) > MAX_ASPECT * (x1 - x0))


def _formation_panel(ax, rec: Recording, k: int, label_limit: int, sizes, win: _Window, scale=None) -> _Drawn:
    """Frame ``k`` in ``win``: the cars at their sizes (with their ids, thinned to ``label_limit``), the
    leader, the obstacles near the formation and the walls."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    width = float(rec.properties.get("road_width_m", "nan"))
    t = float(rec.t_s[k])
    on, x, y, lv = rec.frame_cars(k)  # an open road: only the cars on the road at that frame
    ids = rec.ids[on]
    sizes = tuple(np.asarray(a)[on] for a in sizes)
    ly = np.nan if rec.fleet_changes else float(rec.leader_y_m[k])
    lo, hi = win.y_lo, win.y_hi
    if rec.properties.get("turned_bodies") == "true":  # a road with ramps: bodies turned to their heading
        from matplotlib.patches import Polygon

        from sandbox.model.ramps import headings, outlines

        if not rec.fleet_changes or rec.wide_built:
            vx, vy = rec.vx_mps[k][on], rec.vy_mps[k][on]
        else:  # the same rows of the long table as frame_cars'
            rows = rec.car_frames.rows_of_frame(k)
            vx, vy = rec.car_frames.vx_mps[rows], rec.car_frames.vy_mps[rows]
        turned = outlines(x, y, sizes[0], sizes[1], headings(vx, vy))
        boxes = [Polygon(p[:4], closed=True) for p in turned]
    else:
        boxes = [Rectangle((r[0], r[1]), r[2], r[3]) for r in car_rectangles(x, y, *sizes)]
    ax.add_collection(PatchCollection(boxes, facecolors=_level_colours(lv, scale), edgecolors="none", zorder=4,
                                      gid="cars"))
    seen = np.flatnonzero((y >= lo) & (y <= hi))
    step = max(1, -(-seen.size // max(label_limit, 1)))
    for i in seen[::step]:
        ax.annotate(str(int(ids[i])), (x[i], y[i]), xytext=(5, -3), textcoords="offset points", fontsize=7,
                    zorder=5, annotation_clip=True)
    lx = float(np.mean(x)) if x.size else 0.0
    if np.isfinite(ly):  # (an open road's heads follow virtual leaders: none is recorded)
        ax.plot([lx], [ly], marker="^", color="k", ms=8, ls="none", zorder=5)
        ax.annotate("leader", (lx, ly), xytext=(7, -3), textcoords="offset points", fontsize=8, zorder=5)
    any_obstacle = any_gone = False
    for o in win.obstacles:
        on = o.on_at(t)
        any_obstacle = True
        any_gone |= not on
        _draw_obstacle(ax, o, t, on, inward=o.x_m > lx)
    for w in rec.walls:
        ax.plot(w[:, 0], w[:, 1], color="0.4", lw=2, zorder=2)
    if not rec.walls and np.isfinite(width):
        ax.plot([0, 0], [lo, hi], color="0.4", lw=2)
        ax.plot([width, width], [lo, hi], color="0.4", lw=2)
    ax.set_xlim(win.x_lo, win.x_hi)
    ax.set_ylim(lo, hi)
    title = f"t = {t:g} s" + (", the head" if win.zoomed else "")
    if win.tall:  # the box MAX_ASPECT times taller than wide: one metre along the road drawn 1/c of one across
        c = (hi - lo) / (MAX_ASPECT * (win.x_hi - win.x_lo))
        ax.set_aspect(1.0 / c, adjustable="box")
        title += f"\ny compressed x{c:.2g}"
    elif hi - lo < 0.999 * (win.x_hi - win.x_lo):  # still wider than long: across the road compressed
        c = (win.x_hi - win.x_lo) / (hi - lo)
        ax.set_aspect(c, adjustable="box")
        # boxes c times thinner than drawn to scale: a dot at each centre keeps every car visible
        ax.scatter(x, y, s=9, c=_level_colours(lv, scale), zorder=4, linewidths=0)
        title += f"\nx compressed x{c:.2g}"
    else:
        ax.set_aspect("equal", adjustable="box")
        if win.zoomed:
            title += "\nto scale"
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (lateral) [m]")
    ax.set_ylabel("y (along the road) [m]")
    ax.grid(alpha=0.3)
    return _Drawn({int(v) for v in lv}, any_obstacle, any_gone)


class _LevelScale(NamedTuple):
    """Levels on a colour bar (a long formation): a sequential map, one colour per whole level."""

    cmap: object
    norm: object
    lo: int
    hi: int


def _level_scale(levels) -> _LevelScale:
    """A colour scale over ``levels``: viridis, one step per level (the viewer's palette repeats every 10)."""
    import matplotlib
    from matplotlib.colors import BoundaryNorm

    lo, hi = int(min(levels)), int(max(levels))
    cmap = matplotlib.colormaps["viridis"].resampled(hi - lo + 1)
    return _LevelScale(cmap, BoundaryNorm(np.arange(lo - 0.5, hi + 1.5), cmap.N), lo, hi)


def _level_colours(levels, scale: _LevelScale | None) -> list:
    """The colour of each level: the viewer's (:func:`_colour`), or on ``scale``."""
    if scale is None:
        return [_colour(v) for v in levels]
    return [tuple(scale.cmap(scale.norm(int(v)))) for v in levels]


def _level_colour_bar(fig, axes, scale: _LevelScale) -> None:
    """The levels as a colour bar beside ``axes`` (ticks thinned to about 10)."""
    from matplotlib.cm import ScalarMappable

    bar = fig.colorbar(ScalarMappable(norm=scale.norm, cmap=scale.cmap), ax=axes, shrink=0.8, pad=0.01, aspect=40)
    step = max(1, -(-(scale.hi - scale.lo + 1) // 10))
    bar.set_ticks(list(range(scale.lo, scale.hi + 1, step)))
    bar.set_label("level (0: no path to the leader)" if scale.lo < 1 else "level (hops from the leader)")


def _draw_obstacle(ax, o, t: float, on: bool, inward: bool) -> None:
    """An obstacle's shape and its label (name, state at ``t``, time on the road), the label towards
    the middle of the road (``inward``: to its left), away from the wall."""
    ax.add_patch(_obstacle_patch(o, on))
    state = "" if on else (" (not yet)" if t < o.from_s else " (removed)")
    ax.annotate(f"{o.name}{state}\n{_span_text(o)}", (o.x_m, o.y_m), xytext=(-8 if inward else 8, 6),
                textcoords="offset points", ha="right" if inward else "left", fontsize=7, color="0.1", zorder=6,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", alpha=0.85))


def _formation_legend(drawn: _Drawn, levels: bool = True, leader: bool = True) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color=_colour(v), label=f"level {v}" if v >= 1 else "no path to the leader")
               for v in sorted(drawn.levels)] if levels else []
    if leader:  # (an open road's heads follow virtual leaders, which are not drawn)
        handles.append(Line2D([], [], marker="^", color="k", ls="none", label="leader (travel up)"))
    handles.append(Line2D([], [], color="0.4", lw=2, label="walls"))
    if drawn.obstacle:
        handles.append(Patch(facecolor="0.15", edgecolor="0.15", label="obstacle on the road"))
    if drawn.gone:
        handles.append(Patch(facecolor="none", edgecolor="0.15", hatch="//", ls="--",
                             label="obstacle not on the road at this time"))
    return handles


_STYLES = ("-", "--", ":", "-.")


def _lines(ax, rec: Recording, values: np.ndarray, cols: np.ndarray, label: bool = True):
    """One line per car: colour = its level at the end (of its time on the road), line style = its rank
    within that level; past :data:`LEGEND_CARS` cars, solid lines coloured on a level scale (returned, for a
    colour bar) and no legend entries. ``values`` are the chosen cars' columns, (frames, len(cols)), in
    ``cols`` order (:meth:`sandbox.io.readback.Recording.car_series`)."""
    seen: dict[int, int] = {}
    levels = rec.car_series("levels", cols)
    present = np.isfinite(values)
    last = [int(np.flatnonzero(present[:, j])[-1]) if present[:, j].any() else -1 for j in range(len(cols))]
    end = [int(levels[k, j]) if rec.n_frames else 1 for j, k in enumerate(last)]
    scale = _level_scale(end) if len(cols) > LEGEND_CARS else None
    for j, (c, lv) in enumerate(zip(cols, end)):
        rank = seen.get(lv, 0)
        seen[lv] = rank + 1
        if scale is not None:
            ax.plot(rec.t_s, values[:, j], "-", color=_level_colours([lv], scale)[0], lw=1.0)
            continue
        ax.plot(rec.t_s, values[:, j], _STYLES[rank % len(_STYLES)], color=_colour(lv), lw=1.3,
                label=f"car {int(rec.ids[c])} (level {lv})" if label else None)
    return scale


def _event_runs(scripted, limit: int = EVENT_LABELS) -> list[tuple[int, int]]:
    """The scheduled events grouped for labels: (first, count) of each run of consecutive events of one
    action, every event its own run while there are at most ``limit``."""
    if len(scripted) <= limit:
        return [(i, 1) for i in range(len(scripted))]
    runs: list[tuple[int, int]] = []
    for i, e in enumerate(scripted):
        if runs and scripted[runs[-1][0]].action == e.action:
            runs[-1] = (runs[-1][0], runs[-1][1] + 1)
        else:
            runs.append((i, 1))
    return runs


def _event_marks(ax, rec: Recording) -> None:
    """The scenario's scheduled events as dotted vertical lines labelled at the top (a span when the event
    lasts, such as a lane change), and each obstacle's time on the road as a light band. Past
    :data:`EVENT_LABELS` events, consecutive events of one action share one label ("set_leader_speed x 80,
    5 - 200 s") and their marks are drawn lighter; at most :data:`EVENT_LABELS` labels are written."""
    import matplotlib.transforms as mtransforms

    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    for o in rec.obstacles:
        ax.axvspan(o.from_s, o.until_s if o.until_s is not None else rec.duration_s, color="0.5", alpha=0.1, lw=0,
                   zorder=0, label=f"{o.name} on the road")
    many = len(rec.scripted) > EVENT_LABELS
    for e in rec.scripted:
        ax.axvline(e.at_s, color="0.25", lw=0.6 if many else 0.9, alpha=0.35 if many else 1.0, ls=(0, (2, 2)),
                   zorder=1)
        if e.end_s > e.at_s:
            ax.axvspan(e.at_s, e.end_s, color="#ff7f0e", alpha=0.06 if many else 0.12, lw=0, zorder=0)
    runs = _event_runs(rec.scripted)
    shown = runs if len(runs) <= EVENT_LABELS else runs[:EVENT_LABELS - 1]
    for i, (first, count) in enumerate(shown):
        e = rec.scripted[first]
        if count == 1:
            text = f" {e.label} ({e.at_s:g} s)"
        else:
            last = rec.scripted[first + count - 1]
            text = f" {e.action} x {count} ({e.at_s:g} - {last.at_s:g} s)"
        ax.text(e.at_s, 0.99 - 0.06 * (i % 3), text, transform=trans, fontsize=7,
                va="top", ha="left", color="0.15", zorder=7,
                bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.7))
    if len(runs) > len(shown):
        rest = sum(c for _, c in runs[len(shown):])
        ax.text(0.995, 0.01, f"{rest} more events (marks only)", transform=ax.transAxes, fontsize=7, ha="right",
                va="bottom", color="0.3")


def _finish(plt, fig, ax, out: Path, n_lines: int, scale: _LevelScale | None = None) -> Path:
    """Grid, legend outside the plot (it covers no curve), the level colour bar of a long formation,
    layout, save and close: the end of every per-car plot."""
    ax.grid(alpha=0.3)
    if scale is not None:
        _level_colour_bar(fig, [ax], scale)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=2 if n_lines > 14 else 1, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0, frameon=False)
    save_figure(fig, out, dpi=110)
    plt.close(fig)
    return out


def x_against_time(rec: Recording, out: Path, cars=None) -> Path:
    plt = pyplot()
    cols = pick_cars(rec, cars)
    fig, ax = plt.subplots(figsize=(11, 4.8), layout="constrained")
    _event_marks(ax, rec)
    x = rec.car_series("x_m", cols)
    scale = _lines(ax, rec, x, cols)
    _floor_axis(ax, x)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x (lateral) [m]")
    ax.set_title(f"{_title(rec)}: x-coordinates" + _thinned(rec, cols))
    return _finish(plt, fig, ax, out, len(cols), scale)


def _floor_axis(ax, values: np.ndarray) -> None:
    """A y axis whose data barely move (rounding noise only): no offset notation (``1e-12+1``), and a
    range of +-1 % around the value (at least +-0.01) so the noise reads as a flat line."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return
    mid, span = float(np.median(v)), float(v.max() - v.min())
    half = max(0.01 * abs(mid), 0.01)
    if span < 1e-3 * half:
        ax.set_ylim(mid - half, mid + half)
        ax.ticklabel_format(axis="y", useOffset=False)


def _thinned(rec: Recording, cols) -> str:
    """Title suffix when not every car is drawn."""
    return "" if len(cols) == rec.n_cars else f" ({len(cols)} of {rec.n_cars} cars, evenly spaced)"


def _reference_label(ref: Recording, rec: Recording) -> str:
    """What the reference run is: its scenario, and what it changed (``--set``) or its seed, and its file."""
    p = ref.properties
    sets = recorded_overrides(p)
    what = ", ".join(f"{k}={v}" for k, v in sets.items())
    if not what and p.get("seed") != rec.properties.get("seed"):
        what = f"seed {p.get('seed', '?')}"
    return f"reference run: {p.get('scenario', '?')}" + (f" with {what}" if what else "") + f"\n({ref.path.name})"


def vy_against_time(rec: Recording, out: Path, cars=None, reference: Recording | None = None) -> Path:
    """v_y of the chosen cars (solid, coloured by level), the leader's v0 (thin grey) and, with ``reference``,
    the same cars of the reference run (black dashed, drawn on top so it is never hidden)."""
    plt = pyplot()
    cols = pick_cars(rec, cars)
    fig, ax = plt.subplots(figsize=(11, 4.8), layout="constrained")
    _event_marks(ax, rec)
    ax.plot(rec.t_s, rec.leader_vy_mps, color="0.55", lw=2.4, alpha=0.6, zorder=1, label="leader v0 (this run)")
    vy = rec.car_series("vy_mps", cols)
    scale = _lines(ax, rec, vy, cols)
    _floor_axis(ax, np.concatenate([vy.ravel(), np.asarray(rec.leader_vy_mps, dtype=float)]))
    if reference is not None:
        drawn = 0
        for c in cols:
            hit = np.flatnonzero(reference.ids == rec.ids[c])
            if hit.size:
                ax.plot(reference.t_s, reference.car_series("vy_mps", hit[:1])[:, 0], color="k", lw=1.1,
                        ls=(0, (5, 3)), zorder=6)
                drawn += 1
        ax.plot([], [], color="k", lw=1.1, ls=(0, (5, 3)),
                label=f"{_reference_label(reference, rec)}: the same {drawn} cars")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("v_y [m/s]")
    ax.set_title(f"{_title(rec)}: y-velocities" + _thinned(rec, cols))
    return _finish(plt, fig, ax, out, len(cols), scale)


def errors_against_time(rec: Recording, out: Path) -> Path:
    """The theory's largest errors per frame, recomputed from the recorded state (log scale). On an open road
    there is no one platoon behind one leader to measure them against: the plot says so (as ``laneless run``
    and ``inspect`` do) instead of computing them, and builds no frames x ids matrix."""
    plt = pyplot()
    if rec.fleet_changes:
        fig, ax = plt.subplots(figsize=(11, 4.8), layout="constrained")
        ax.text(0.5, 0.5, "spacing errors: not computed: the fleet changes (open road)\n"
                "(each component behind its head is the paper's system; see the space-time diagram)",
                transform=ax.transAxes, ha="center", va="center", fontsize=11, color="0.25")
        ax.set_axis_off()
        ax.set_title(f"{_title(rec)}: spacing errors (Theorems 3.1, 4.1)")
        save_figure(fig, out, dpi=110)
        plt.close(fig)
        return out
    err = errors_over_time(rec)
    fig, ax = plt.subplots(figsize=(11, 4.8), layout="constrained")
    _event_marks(ax, rec)
    for field, label in (("max_level_gap_error_m", "level gap |gap - g_y/W| [m]"),
                         ("max_lateral_error_m", "lateral |x - g_x x_f| [m]"),
                         ("max_speed_error_mps", "speed |v - v0| [m/s]"),
                         ("max_same_level_spread_m", "same-level spread [m]")):
        ax.semilogy(rec.t_s, np.maximum(err[field], 1e-12), label=label, lw=1.3)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("largest error")
    ax.set_title(f"{_title(rec)}: spacing errors (Theorems 3.1, 4.1)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    save_figure(fig, out, dpi=110)
    plt.close(fig)
    return out


def ring_length(rec: Recording) -> float | None:
    """The ring's length [m] when the recorded road is a ring (``road.shape: ring``, docs/rings.md), else None:
    the recording's ``ring_length_m`` property (the recorder writes it on a ring), else the scenario the
    recording holds, parsed again (``road.shape``, ``road.ring_length_m`` or ``road.length_m``)."""
    prop = rec.properties.get("ring_length_m")
    if prop:
        return float(prop) if float(prop) > 0 else None
    from sandbox.io.readback import recorded_scenario

    road = getattr(recorded_scenario(rec), "road", None)
    if road is None or getattr(road, "shape", "straight") != "ring":
        return None
    length = getattr(road, "ring_length_m", None) or getattr(road, "length_m", None)
    return float(length) if length is not None and float(length) > 0 else None


class SpaceTimeSegments(NamedTuple):
    """The space-time diagram's line pieces: one polyline per car, split into segments between consecutive
    recorded frames (so each segment has its own colour)."""

    segments: np.ndarray
    """(segments, 2, 2): ((t0, s0), (t1, s1)) [s, m], car by car in ascending id, each car's in time order."""
    speed_mps: np.ndarray
    """(segments,) the mean of the two ends' speeds along the road [m/s] (the segment's colour)."""
    car_id: np.ndarray
    """(segments,) the car each segment belongs to."""


def space_time_segments(rec: Recording, ring_length_m: float | None = None) -> SpaceTimeSegments:
    """Each car's recorded (t, position along the road) joined frame to frame, from the long read. A car's
    line is broken where it was not recorded at the next frame (it left, or the recording skipped it) and,
    on a ring of ``ring_length_m``, where its position modulo the length wraps (drops by more than half the
    ring): the diagram never draws a line across the plot."""
    cf = rec.car_frames
    if len(cf) == 0:
        return SpaceTimeSegments(np.zeros((0, 2, 2)), np.zeros(0), np.zeros(0, dtype=np.int64))
    _, order, _ = cf._by_car()
    cid, fr = cf.id[order], cf.frame[order]
    t, v = cf.t_s[order], cf.vy_mps[order]
    pos = cf.y_m[order]
    if ring_length_m:
        pos = np.mod(pos, ring_length_m)
    same = (cid[1:] == cid[:-1]) & (fr[1:] == fr[:-1] + 1)
    if ring_length_m:
        same &= np.abs(pos[1:] - pos[:-1]) < 0.5 * ring_length_m
    k = np.flatnonzero(same)
    seg = np.stack((np.column_stack((t[k], pos[k])), np.column_stack((t[k + 1], pos[k + 1]))), axis=1)
    return SpaceTimeSegments(seg, 0.5 * (v[k] + v[k + 1]), cid[k])


def space_time(rec: Recording, out: Path) -> Path:
    """Position along the road against time, one line per car coloured by its speed along the road (a colour
    bar, red slow to green fast), so a jam shows as a band running backwards; the scheduled events marked as in
    the other time plots, an open road's exit as a dashed line. On a ring the position is modulo its length,
    each line broken at the wrap. Every car is drawn (one collection of segments)."""
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    plt = pyplot()
    ring = ring_length(rec)
    st = space_time_segments(rec, ring)
    cf = rec.car_frames
    fig, ax = plt.subplots(figsize=(11, 5.6), layout="constrained")
    _event_marks(ax, rec)
    v = cf.vy_mps[np.isfinite(cf.vy_mps)]
    hi = float(v.max()) if v.size and float(v.max()) > 0 else 1.0
    norm = Normalize(vmin=min(0.0, float(v.min()) if v.size else 0.0), vmax=hi)
    cmap = "RdYlGn"
    lines = LineCollection(st.segments, array=st.speed_mps, cmap=cmap, norm=norm, linewidths=0.9, gid="cars",
                           zorder=3, rasterized=len(st.segments) > 20_000)
    ax.add_collection(lines)
    lone = np.setdiff1d(cf.ids, st.car_id)  # cars recorded at a single frame: a dot each
    if lone.size:
        rows = np.concatenate([cf.car_rows(int(c)) for c in lone])
        pos = np.mod(cf.y_m[rows], ring) if ring else cf.y_m[rows]
        ax.scatter(cf.t_s[rows], pos, c=cf.vy_mps[rows], cmap=cmap, norm=norm, s=4, zorder=3, linewidths=0,
                   gid="lone cars")
    bar = fig.colorbar(lines, ax=ax, pad=0.01, aspect=40)
    bar.set_label("speed along the road v_y [m/s]")
    exit_m = _exit_y(rec)
    if ring:
        ax.set_ylim(0, ring)
        ax.set_ylabel(f"position along the ring, modulo {ring:g} m [m]")
    else:
        ax.set_ylabel("y, position along the road [m]")
        if exit_m is not None:
            ax.axhline(exit_m, color="0.3", lw=0.8, ls="--", zorder=2)
            ax.annotate(f"exit y = {exit_m:g} m", (0.005, exit_m), xycoords=("axes fraction", "data"),
                        xytext=(0, -9), textcoords="offset points", fontsize=7, color="0.3")
    if len(cf):
        t0, t1 = float(cf.frame_t_s[0]), float(cf.frame_t_s[-1])
        ax.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
        if not ring:
            y = cf.y_m[np.isfinite(cf.y_m)]
            lo, top = float(y.min()), float(y.max())
            if exit_m is not None:
                top = max(top, exit_m)
            pad = 0.02 * max(top - lo, 1.0)
            ax.set_ylim(lo - pad, top + pad)
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.set_title(f"{_title(rec)}: space-time diagram, {cf.ids.size:,} cars" + (" on a ring" if ring else ""))
    save_figure(fig, out, dpi=110)
    plt.close(fig)
    return out


def _exit_y(rec: Recording) -> float | None:
    """An open road's exit line (``fleet.exit_y_m`` of the stored summary), else None."""
    fleet = (rec.summary or {}).get("fleet")
    v = fleet.get("exit_y_m") if isinstance(fleet, dict) else None
    return float(v) if v is not None else None


def string_levels(rec: Recording) -> dict | None:
    """The run summary's ``string_stability`` section stored in the recording (``run/summary``, written by
    :class:`sandbox.run.string_monitor.StringStabilityObserver`) when it has more than
    :data:`MIN_STRING_LEVELS` levels with a positive peak error, else None. Whether it measures anything
    is :func:`string_figure_reason`'s."""
    ss = (rec.summary or {}).get("string_stability")
    if not isinstance(ss, dict):
        return None
    m = ss.get("measured") or {}
    err = np.asarray(m.get("peak_gap_error_m_per_level") or [], dtype=float)
    if err.size <= MIN_STRING_LEVELS or not (err > 0).any():
        return None
    return ss


def leader_driven(rec: Recording) -> bool:
    """The leader's recorded speed varies by more than :data:`DRIVEN_LEADER_MPS` (a speed profile, a brake)."""
    v = np.asarray(rec.leader_vy_mps, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size and float(v.max() - v.min()) > DRIVEN_LEADER_MPS)


def string_figure_reason(rec: Recording) -> str | None:
    """Why ``error_vs_level`` is not drawn for ``rec``, or None when it is. The rule: the figure measures the
    growth of a disturbance from level to level, from level 1's peak on, so it needs per-level data for more
    than :data:`MIN_STRING_LEVELS` levels (:func:`string_levels`) and a disturbance entering at the head:
    a driven leader (:func:`leader_driven`) or a level-1 peak gap error of at least
    :data:`NUMERICAL_FLOOR_M` and of :data:`HEAD_FRACTION` of the largest level's (so the disturbance enters
    at the head, not downstream) that passes (the last frame's gap error below :data:`LASTING_FRACTION` of the
    largest peak; a formation that settles off ``g_y / W`` has a lasting offset, not a disturbance). Below
    that floor, with a leader at constant speed, the level-1 peak is rounding noise and every ratio from it
    (``x6.94e+11 from level 1 to 4`` on a stable run) is meaningless."""
    ss = (rec.summary or {}).get("string_stability")
    if not isinstance(ss, dict):
        return "the recording has no per-level string-stability data (a consensus run with the theory monitors on)"
    err = np.asarray((ss.get("measured") or {}).get("peak_gap_error_m_per_level") or [], dtype=float)
    if err.size <= MIN_STRING_LEVELS:
        return f"{err.size} level(s) of string-stability data, the figure needs more than {MIN_STRING_LEVELS}"
    if not (err > 0).any():
        return "every level's peak gap error is 0"
    if leader_driven(rec):
        return None
    e1, top = float(err[0]), float(err.max())
    if e1 >= NUMERICAL_FLOOR_M and e1 < HEAD_FRACTION * top:
        return (f"the leader keeps a constant speed and the disturbance enters downstream of the head: level 1's "
                f"peak gap error is {e1:.2g} m, level {int(np.argmax(err)) + 1}'s {top:.2g} m (the figure's ratios "
                f"from level 1 need level 1 at {HEAD_FRACTION:g} of the largest peak or more)")
    if e1 >= NUMERICAL_FLOOR_M:
        final = float(final_errors(rec).max_level_gap_error_m) if rec.n_frames else 0.0
        if final >= LASTING_FRACTION * float(err.max()):
            return (f"the leader keeps a constant speed and the largest gap error does not pass: it ends at "
                    f"{final:.3g} m of a peak of {float(err.max()):.3g} m, a lasting offset from g_y/W (another "
                    "equilibrium), not a disturbance growing or decaying along the levels")
        return None
    return (f"the leader keeps a constant speed and level 1's peak gap error is {e1:.2g} m, below the numerical "
            f"floor {NUMERICAL_FLOOR_M:g} m: no disturbance enters at the head to grow or decay along the levels"
            + (f" (the largest, {float(err.max()):.2g} m at level {int(np.argmax(err)) + 1}, enters there, "
               "downstream of the head)" if float(err.max()) >= NUMERICAL_FLOOR_M else ""))


def error_vs_level(rec: Recording, out: Path) -> Path:
    """Left: the measured peak over time of each level's gap error |gap_l - g_y/W| (log scale) and the
    predicted ``e1 peak^(l-1)`` from the measured level 1, with the continuous (S2) and the sampled (S3)
    peak gain. Right: the measured ratio of consecutive levels' peaks beside both peak gains."""
    why = string_figure_reason(rec)
    if why is not None:
        raise ValueError(f"{rec.path}: no error-per-level figure: {why}")
    ss = string_levels(rec)
    plt = pyplot()
    pred, meas = ss["predicted"], ss["measured"]
    lv = np.asarray(meas["levels"], dtype=float)
    err = np.asarray(meas["peak_gap_error_m_per_level"], dtype=float)
    peaks = pred["peak_gain_per_level"]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 5.6), gridspec_kw={"width_ratios": [3, 2]},
                                  layout="constrained")
    ok = err > 0
    ax.semilogy(lv[ok], err[ok], "o", color="#1f77b4", ms=4, label="measured: peak over time of |gap - g_y/W|")
    e1 = float(err[0]) if err[0] > 0 else float(err[ok][0])
    styles = {"continuous": ("#d62728", "--"), "sampled": ("#2ca02c", ":")}
    for name, (colour, ls) in styles.items():
        g = peaks.get(name)
        if g:
            ax.semilogy(lv, e1 * g ** (lv - lv[0]), ls, color=colour, lw=1.8,
                        label=f"predicted e1 peak^(l-1), {name} peak {g:.5f} (x{g ** (lv[-1] - lv[0]):.3g})")
    geo = meas.get("geometric_mean_ratio")
    amp = meas.get("amplification")
    ax.set_xlabel("level l (1 follows the leader)")
    ax.set_ylabel("peak gap error [m] (log scale)")
    ax.set_title("peak gap error per level" + (f": x{amp:.3g} from level 1 to {lv[-1]:g}" if amp else ""))
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)  # below: covers no point
    ratio = np.asarray([np.nan if r is None else r for r in meas.get("ratio_per_level", [])], dtype=float)
    if ratio.size:
        ax2.plot(lv[1:], ratio, "o-", color="#1f77b4", ms=3, lw=0.8, label="measured peak_l / peak_(l-1)")
    for name, (colour, ls) in styles.items():
        g = peaks.get(name)
        if g:
            ax2.axhline(g, color=colour, ls=ls, lw=1.8, label=f"predicted {name} peak gain {g:.5f}")
    if geo:
        ax2.axhline(geo, color="#1f77b4", lw=1.0, alpha=0.6, label=f"measured geometric mean {geo:.5f}")
    ax2.set_xlabel("level l")
    from matplotlib.ticker import MaxNLocator

    for a in (ax, ax2):
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax2.set_ylabel("ratio per level [-]")
    ax2.set_title("growth per level")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)
    gains = pred.get("gains", {})
    note = ("" if leader_driven(rec) else "\nthe leader keeps a constant speed: each level's peak is its own "
            "start-up transient, not only the head's travelling down")
    fig.suptitle(f"{_title(rec)}: string stability (b = {gains.get('b', '?')}, k = {gains.get('k', '?')}, "
                 f"W = {gains.get('W', '?')}, dt = {gains.get('dt_s', '?')} s){note}")
    save_figure(fig, out, dpi=110)
    plt.close(fig)
    return out


def write_all(rec: Recording, out_dir: Path, *, times_s=None, cars=None, reference: Recording | None = None,
              prefix: str = "") -> list[Path]:
    """Every figure into ``out_dir`` as ``<prefix><figure>.png`` (``error_vs_level`` only where it measures
    something, :func:`string_figure_reason`)."""
    if rec.n_frames == 0:
        raise ValueError(f"{rec.path}: the recording holds no frames")
    for t in times_s or ():
        rec.require_time(t)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [
        formation_snapshots(rec, out_dir / f"{prefix}formation.png", times_s),
        x_against_time(rec, out_dir / f"{prefix}x_vs_time.png", cars),
        vy_against_time(rec, out_dir / f"{prefix}vy_vs_time.png", cars, reference),
        errors_against_time(rec, out_dir / f"{prefix}spacing_errors.png"),
        space_time(rec, out_dir / f"{prefix}space_time.png"),
    ]
    if string_figure_reason(rec) is None:
        paths.append(error_vs_level(rec, out_dir / f"{prefix}{STRING_FIGURE}.png"))
    return paths
