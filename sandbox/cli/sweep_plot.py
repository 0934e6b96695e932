"""``laneless sweep-plot RESULTS --x KEY --y KEY --metric FIGURE --png FILE``: a stability map.

RESULTS is a sweep's results folder or its ``results.csv``. The heat map shows
the measured figure over two varied keys; over it go the theory's predictions
for every cell, from the analysis of the cell's equilibrium graphs (what
``laneless analyze`` reports: Gamma's margin and the slowest mode's settling
time, eq. (6) and (11)): the predicted stability boundary (margin = 0) and the
curve where the predicted settling time equals the run's duration.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sandbox.cli.common import EXIT_OK, InputError, writable

__all__ = ["add_parser", "predicted", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("sweep-plot", help="draw a sweep's results as a heat map with the predicted boundary")
    p.add_argument("results", help="results folder of a sweep, or its results.csv")
    p.add_argument("--x", required=True, metavar="KEY", help="varied key on the horizontal axis (laws.y.b)")
    p.add_argument("--y", required=True, metavar="KEY", help="varied key on the vertical axis (laws.y.k)")
    p.add_argument("--metric", required=True, help="figure column to colour by (max_level_gap_error_m)")
    p.add_argument("--png", help="output PNG (default: RESULTS/<metric>.png)")
    p.add_argument("--agg", choices=("max", "mean", "median", "min"), default="max",
                   help="how rows sharing a cell combine (default max: the worst case)")
    p.add_argument("--axis", choices=("y", "x", "both"),
                   help="which axis's theory to draw (default: from the keys, laws.y.* or laws.x.*; else both)")
    p.add_argument("--threshold", type=float, help="also draw the measured contour metric = THRESHOLD")
    p.add_argument("--no-theory", action="store_true", help="draw the measured map only")
    scale = p.add_mutually_exclusive_group()
    scale.add_argument("--log", dest="log", action="store_true", default=None, help="log colour scale")
    scale.add_argument("--linear", dest="log", action="store_false", help="linear colour scale")


def _axis_for(x_key: str, y_key: str) -> str:
    for a in ("y", "x"):
        if x_key.startswith(f"laws.{a}.") and y_key.startswith(f"laws.{a}."):
            return a
    return "both"


def _margin(eqg: dict, axis: str) -> tuple[float, float]:
    axes = ("y", "x") if axis == "both" else (axis,)
    margin = max(float(eqg[a]["margin"]) for a in axes)
    settle = max(float(eqg[a]["settling_time_s"]) if eqg[a]["settling_time_s"] is not None else math.inf
                 for a in axes)
    return margin, settle


def predicted(meta: dict, rows: list[dict], axis: str):
    """(margin, settling time, duration, mu) for one row's variant, from its equilibrium graphs."""
    from sandbox.cli.analyze import analyze_scenario
    from sandbox.io.scenario import parse_scenario

    overrides = list(meta["set"]) + [f"{p}={rows[p]}" for p in meta["params"]]
    scn = parse_scenario(meta["scenario_text"], meta["scenario"], overrides)
    out = analyze_scenario(scn)
    eqg = out["equilibrium_graphs"]
    margin, settle = _margin(eqg, axis)
    mus = None if axis == "both" else tuple(
        complex(*v) if isinstance(v, list) else complex(v) for v in eqg[axis]["laplacian_eigenvalues"])
    return margin, settle, scn.time.duration_s, mus


def _theory(meta: dict, m, axis: str):
    """A TheoryOverlay: on a fine grid when the map's keys are one axis's b and k
    (the spectrum does not depend on them), else one value per cell."""
    from sandbox.model.analysis import gamma_roots, settling_time_s
    from sandbox.sweep.plot import TheoryOverlay, use_log

    shape = m.values.shape
    margin = np.full(shape, np.nan)
    settle = np.full(shape, np.nan)
    durations, spectra = set(), set()
    for (iy, ix), rs in m.cell_rows.items():
        for r in rs:
            mg, st, dur, mus = predicted(meta, r, axis)
            margin[iy, ix] = mg if np.isnan(margin[iy, ix]) else max(margin[iy, ix], mg)
            settle[iy, ix] = st if np.isnan(settle[iy, ix]) else max(settle[iy, ix], st)
            durations.add(dur)
            spectra.add(None if mus is None else tuple(np.round(np.array(mus), 12)))
    duration = max(durations)
    keys = {m.x_key, m.y_key}
    source = "equilibrium graphs as in laneless analyze"
    if axis != "both" and keys == {f"laws.{axis}.b", f"laws.{axis}.k"} and len(spectra) == 1 and None not in spectra:
        mu = np.array(next(iter(spectra)), dtype=complex)
        gx = _fine(m.xs, use_log(m.xs))
        gy = _fine(m.ys, use_log(m.ys))
        fm = np.empty((gy.size, gx.size))
        for j, yv in enumerate(gy):
            for i, xv in enumerate(gx):
                b, k = (xv, yv) if m.x_key.endswith(".b") else (yv, xv)
                lam = gamma_roots(mu, k, b)
                fm[j, i] = max(float(lam.real.max()), 0.0 if np.any(np.abs(mu) < 1e-12) else -math.inf)
        fs = np.vectorize(settling_time_s)(fm)
        return TheoryOverlay(gx, gy, fm, fs, duration, f"{axis} axis, {source}")
    # One value per cell: draw on the cell centres.
    from sandbox.sweep.plot import cell_edges

    ex, ey = cell_edges(m.xs, use_log(m.xs)), cell_edges(m.ys, use_log(m.ys))
    cx = np.sqrt(ex[:-1] * ex[1:]) if use_log(m.xs) else (ex[:-1] + ex[1:]) / 2
    cy = np.sqrt(ey[:-1] * ey[1:]) if use_log(m.ys) else (ey[:-1] + ey[1:]) / 2
    return TheoryOverlay(cx, cy, margin, settle, duration, f"{axis} axis, {source}")


def _fine(centres: np.ndarray, log: bool, n: int = 160) -> np.ndarray:
    from sandbox.sweep.plot import cell_edges

    e = cell_edges(centres, log)
    return np.geomspace(e[0], e[-1], n) if log else np.linspace(e[0], e[-1], n)


def run(args) -> int:
    from sandbox.sweep.plot import build_map, render
    from sandbox.sweep.runner import read_table

    path = Path(args.results)
    table = path / "results.csv" if path.is_dir() else path
    if not table.exists():
        raise InputError(f"{table}: no such results table (run `laneless sweep` first)")
    header, rows, broken = read_table(table)
    for key, what in ((args.x, "--x"), (args.y, "--y"), (args.metric, "--metric")):
        if key not in header:
            raise InputError(f"{what} {key}: not a column of {table} (columns: {', '.join(header)})")
    if not rows:
        raise InputError(f"{table}: the table has no rows yet")
    meta_path = table.parent / "sweep.json"
    meta = json.loads(meta_path.read_text(encoding="utf-8")) if meta_path.exists() else None
    png = Path(args.png) if args.png else table.parent / f"{args.metric}.png"
    writable(png, "--png")
    try:
        m = build_map(rows, args.x, args.y, args.metric, args.agg)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    axis = args.axis or _axis_for(args.x, args.y)
    theory, note = None, ""
    if not args.no_theory:
        if meta is None:
            note = f"no theory drawn: {meta_path} is missing"
        else:
            theory = _theory(meta, m, axis)
    name = meta["sweep"] if meta else table.parent.name
    title = (f"{name}: {args.metric} ({args.agg} per cell, {int(m.runs.sum())} runs)\n"
             f"measured map; theory = Gamma's eigenvalues on each cell's equilibrium graphs")
    try:
        drawn = render(m, str(png), theory=theory, threshold=args.threshold, log_color=args.log, title=title)
    except ImportError:
        raise InputError("sweep-plot needs matplotlib: pip install 'laneless-sandbox[figures]'") from None
    failed = int(m.failed.sum())
    print(f"{png}: {m.xs.size} x {m.ys.size} cells of {args.metric} over {args.x} x {args.y}"
          f"{f', {failed} with failed runs' if failed else ''}")
    if broken:
        print(f"  {broken} broken row(s) of {table} skipped")
    if theory is not None:
        lo, hi = float(np.nanmin(theory.margin)), float(np.nanmax(theory.margin))
        print(f"  theory ({theory.label}): margin {lo:.3g} .. {hi:.3g} 1/s; "
              + ("stability boundary drawn" if drawn["boundary"] else
                 ("stable everywhere on the map" if hi < 0 else "no stable cell")))
        print("  predicted settling-time = run-length curve " + ("drawn" if drawn["settled_curve"] else
              "outside the map"))
        if args.threshold is not None:
            _agreement(m, theory, args.threshold)
    elif note:
        print(f"  {note}")
    return EXIT_OK


def _agreement(m, theory, threshold: float) -> None:
    """How often theory and measurement agree, cell by cell: stability (margin < 0 vs the run
    completed with metric <= threshold) and settling (predicted settling time <= the run's
    duration vs the same). Cells whose variants did not run (invalid, error) are left out;
    a fault (the run diverged until a guard stopped it) counts as not settled."""
    from sandbox.sweep.plot import use_log

    if theory.margin.shape != m.values.shape:  # fine grid: sample it at the cell centres
        lx, ly = use_log(m.xs), use_log(m.ys)
        gx = np.log(theory.gx) if lx else theory.gx
        gy = np.log(theory.gy) if ly else theory.gy
        ix = np.abs(gx[None, :] - (np.log(m.xs) if lx else m.xs)[:, None]).argmin(axis=1)
        iy = np.abs(gy[None, :] - (np.log(m.ys) if ly else m.ys)[:, None]).argmin(axis=1)
        margin = theory.margin[np.ix_(iy, ix)]
        settle = theory.settling_s[np.ix_(iy, ix)]
    else:
        margin, settle = theory.margin, theory.settling_s
    cells = (m.runs > 0) & ~m.unmeasured
    measured = np.isfinite(m.values) & (m.values <= threshold) & ~m.failed
    n = int(cells.sum())
    for what, pred in (("predicted stable (margin < 0)", margin < 0),
                       (f"predicted settled within {theory.duration_s:g} s", settle <= theory.duration_s)):
        agree = int((pred == measured)[cells].sum())
        print(f"  agreement: {agree} of {n} cells ({what} <=> measured {m.metric} <= {threshold:g}, run "
              f"completed); predicted {int(pred[cells].sum())}, measured {int(measured[cells].sum())}")
