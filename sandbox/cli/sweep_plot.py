"""``laneless sweep-plot RESULTS --x KEY --y KEY --metric FIGURE --png FILE``: a stability map.

RESULTS is a sweep's results folder or its ``results.csv``. The heat map shows
the measured figure over two varied keys; over it go the theory's predictions
for every cell, from the analysis of the cell's equilibrium graphs (what
``laneless analyze`` reports: Gamma's margin and the slowest mode's settling
time, eq. (6) and (11)): the predicted stability boundary (margin = 0) and the
curve where the predicted settling time equals the run's duration.

``laneless sweep-plot RESULTS --compare KEY`` draws the table side by side
instead: one panel per measured figure, bars per base scenario (the
``scenario`` column of a sweep listing its bases) and per value of KEY (for
example ``laws.y.model``), and prints the same numbers as a table.

``laneless sweep-plot RESULTS`` of a sweep over ``laws.reaction_delay_s`` alone (for example
``scenarios/reaction_delay.sweep.yaml``) draws the measured growth rate and final/initial error
ratio against the delay beside the predicted margins, continuous and sampled
(:mod:`sandbox.sweep.onset`), and prints predicted against measured onset.

``laneless sweep-plot RESULTS`` of a sweep over ``sensing.noise.position_m`` or ``speed_mps`` alone
(``scenarios/noisy_sensing.sweep.yaml``) draws the measured steady spread of both axes against the
noise level beside the linear prediction (:mod:`sandbox.sweep.noise_spread`) and prints both.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sandbox.cli.common import EXIT_OK, InputError, writable
from sandbox.io.files import read_input_text

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("sweep-plot", help="draw a sweep's results as a heat map with the predicted boundary")
    p.add_argument("results", help="results folder of a sweep, or its results.csv")
    p.add_argument("--x", metavar="KEY", help="varied key on the horizontal axis (laws.y.b)")
    p.add_argument("--y", metavar="KEY", help="varied key on the vertical axis (laws.y.k)")
    p.add_argument("--metric", help="figure column to colour by (max_level_gap_error_m)")
    p.add_argument("--compare", metavar="KEY",
                   help="instead of a map: every measured figure per base scenario and per value of KEY "
                        "(laws.y.model), as bars and a printed table")
    p.add_argument("--figure", action="append", metavar="FIGURE",
                   help="with --compare: a figure column to show (repeatable; default every measured one)")
    p.add_argument("--png", help="output PNG (default: RESULTS/<metric>.png, RESULTS/compare_<KEY>.png, or for a "
                                 "sweep over laws.reaction_delay_s alone RESULTS/delay_onset.png, over one "
                                 "sensing.noise key alone RESULTS/noise_spread.png)")
    p.add_argument("--agg", choices=("max", "mean", "median", "min"), default="max",
                   help="how rows sharing a cell combine (default max: the worst case)")
    p.add_argument("--axis", choices=("y", "x", "both"),
                   help="which axis's theory to draw (default: from the keys, laws.y.* or laws.x.*; else both)")
    p.add_argument("--threshold", type=float, help="also draw the measured contour metric = THRESHOLD")
    p.add_argument("--no-theory", action="store_true", help="draw the measured map only")
    p.add_argument("--congested", action="append", metavar="SUMMARY",
                   help="a demand sweep's fundamental diagram: also draw the congested branch from a bottleneck "
                        "run's summary.json (its first section's intervals after the first 60 s, as crosses in "
                        "the colour of the run's law; repeatable, one run per law)")
    scale = p.add_mutually_exclusive_group()
    scale.add_argument("--log", dest="log", action="store_true", default=None, help="log colour scale")
    scale.add_argument("--linear", dest="log", action="store_false", help="linear colour scale")


def _axis_for(x_key: str, y_key: str) -> str:
    for a in ("y", "x"):
        if x_key.startswith(f"laws.{a}.") and y_key.startswith(f"laws.{a}."):
            return a
    return "both"


def run(args) -> int:
    from sandbox.io.sweep_figures import stability_map
    from sandbox.sweep.plot import build_map, predicted, theory_overlay
    from sandbox.sweep.table import read_table

    path = Path(args.results)
    table = path / "results.csv" if path.is_dir() else path
    if not table.exists():
        raise InputError(f"{table}: no such results table (run `laneless sweep` first)")
    header, rows, broken = read_table(table)
    if args.compare is not None:
        return _compare(args, table, header, rows, broken)
    if args.figure:
        raise InputError("--figure is for --compare (a map shows one --metric)")
    varied = header[1: header.index("status")] if "status" in header else []
    if args.x is None and args.y is None and args.metric is None:
        from sandbox.sweep.onset import is_delay_sweep

        if is_delay_sweep(varied):
            return _delay(args, table, header, rows, broken)
        from sandbox.sweep.noise_spread import is_noise_sweep

        if is_noise_sweep(varied):
            return _noise(args, table, header, rows, broken)
        from sandbox.sweep.fundamental_plot import is_demand_sweep

        if is_demand_sweep(varied):
            return _fundamental(args, table, header, rows, varied)
    missing = [w for w, v in (("--x", args.x), ("--y", args.y), ("--metric", args.metric)) if v is None]
    if missing:
        raise InputError(f"a stability map needs {', '.join(missing)} (or give --compare KEY for bars side by side)")
    for key, what in ((args.x, "--x"), (args.y, "--y"), (args.metric, "--metric")):
        if key not in header:
            raise InputError(f"{what} {key}: not a column of {table} (columns: {', '.join(header)})")
    if not rows:
        raise InputError(f"{table}: the table has no rows yet")
    meta_path = table.parent / "sweep.json"
    meta = json.loads(read_input_text(meta_path)) if meta_path.exists() else None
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
            theory = theory_overlay(m, lambda row: predicted(meta, row, axis), axis,
                                    "equilibrium graphs as in laneless analyze")
    name = meta["sweep"] if meta else table.parent.name
    title = (f"{name}: {args.metric} ({args.agg} per cell, {int(m.runs.sum())} runs)\n"
             f"measured map; theory = Gamma's eigenvalues on each cell's equilibrium graphs")
    try:
        drawn = stability_map(m, png, theory=theory, threshold=args.threshold, log_color=args.log, title=title)
    except ImportError:
        raise InputError("sweep-plot needs matplotlib, the project's 'figures' extra: from the repository, "
                         "pip install -e '.[figures]' (or pip install matplotlib)") from None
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
            _agreement(m, theory, args.threshold, axis)
    elif note:
        print(f"  {note}")
    return EXIT_OK


def _agreement(m, theory, threshold: float, axis: str) -> None:
    from sandbox.sweep.plot import FINAL_ERRORS, agreement, final_error_axis

    for a in agreement(m, theory, threshold):
        print(f"  agreement on {'stability' if a.name == 'stable' else 'settling'}: {a.agree} of {a.cells} cells "
              f"(predicted {a.name}: {a.predicted_what}; measured {a.name}: {a.measured_what}); "
              f"predicted {a.name} {a.predicted}, measured {a.name} {a.measured}")
    measures = final_error_axis(m.metric)
    if measures is None:
        print(f"  no agreement on settling: {m.metric} is not an error of the final state "
              f"({', '.join(FINAL_ERRORS)})")
    elif "both" not in (axis, measures) and measures != axis:
        print(f"  note: {m.metric} measures the {measures} axis, the theory drawn is the {axis} axis's "
              f"(--axis {measures} or --axis both to compare like with like)")


def _compare(args, table: Path, header: list[str], rows: list[dict], broken: int) -> int:
    """``--compare KEY``: bars per base scenario and per value of KEY, and the same numbers printed."""
    from sandbox.io.sweep_figures import compare_bars
    from sandbox.sweep.plot import build_compare
    from sandbox.sweep.spec import SCENARIO_COLUMN

    for what, v in (("--x", args.x), ("--y", args.y), ("--metric", args.metric), ("--threshold", args.threshold)):
        if v is not None:
            raise InputError(f"{what} is for a stability map; --compare draws every figure side by side")
    key = args.compare
    # The figures: the columns between the run's message and its check (table.columns' order).
    measured = header[header.index("message") + 1: header.index("check")] if {"message", "check"} <= set(header) \
        else []
    if key not in header or key in measured or key in ("variant", "status", "message", "check", "recording",
                                                        "wall_s"):
        varied = header[1: header.index("status")] if "status" in header else []
        raise InputError(f"--compare {key}: not a varied column of {table} (varied: {', '.join(varied) or 'none'})")
    figures = args.figure or measured
    for f in figures:
        if f not in measured:
            raise InputError(f"--figure {f}: not a measured column of {table} (measured: {', '.join(measured)})")
    if not figures:
        raise InputError(f"{table}: measures no figure to compare")
    if not rows:
        raise InputError(f"{table}: the table has no rows yet")
    meta_path = table.parent / "sweep.json"
    meta = json.loads(read_input_text(meta_path)) if meta_path.exists() else None
    name = meta["sweep"] if meta else table.parent.name
    one_base = Path(meta["scenario"]).name.removesuffix(".yaml") if meta else ""
    c = build_compare(rows, key, figures, args.agg, SCENARIO_COLUMN, default_group=one_base)
    png = Path(args.png) if args.png else table.parent / f"compare_{key}.png"
    writable(png, "--png")
    several = bool((c.runs > 1).any())
    title = (f"{name}: per base scenario and {key}"
             + (f" ({args.agg} over the rows of each cell)" if several else ""))
    try:
        bars = compare_bars(c, png, title=title)
    except ImportError:
        raise InputError("sweep-plot needs matplotlib, the project's 'figures' extra: from the repository, "
                         "pip install -e '.[figures]' (or pip install matplotlib)") from None
    print(f"{png}: {len(c.figures)} figures per base scenario and {key} ({len(bars)} bars, "
          f"{int(c.runs.sum())} runs{f', {args.agg} per cell' if several else ''})")
    head = ["scenario", key, "runs", *c.figures]
    lines = []
    for g, group in enumerate(c.groups):
        for v, value in enumerate(c.values):
            if c.runs[g, v] == 0:
                continue
            nums = [_number(x) for x in c.table[g, v]]
            lines.append([group or "-", value, str(int(c.runs[g, v])) + ("*" if c.failed[g, v] else ""), *nums])
    widths = [max(len(r[i]) for r in [head, *lines]) for i in range(len(head))]
    for r in [head, *lines]:
        print("  " + "  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
    if c.failed.any():
        print("  * some runs of that cell did not complete (their figures are left out)")
    if broken:
        print(f"  {broken} broken row(s) of {table} skipped")
    return EXIT_OK


def _number(x: float) -> str:
    """A table figure as printed: whole numbers as such, others to 4 significant figures (the CSV keeps
    them in full precision)."""
    if not np.isfinite(x):
        return "n/a" if np.isnan(x) else repr(float(x))
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{float(x):.4g}"


def _sigma_head(key: str) -> str:
    """The noise table's first column: the varied noise, sigma_p [m] or sigma_v [m/s], after the sweep's key."""
    return "sigma_p_m" if key.endswith("position_m") else "sigma_v_mps" if key.endswith("speed_mps") else key


def _draw(draw, panels, png: Path, title: str) -> None:
    """``draw(panels, png, title=title)``, or exit 2 saying how to get matplotlib."""
    try:
        draw(panels, png, title=title)
    except ImportError:
        raise InputError("sweep-plot needs matplotlib, the project's 'figures' extra: from the repository, "
                         "pip install -e '.[figures]' (or pip install matplotlib)") from None


def _panels(args, table: Path, header: list[str], rows: list[dict], kind: str, against: str,
            needed: list[str], example: str, predict, build) -> tuple[dict | None, Path, list]:
    """The checks and per-base panels a one-key sweep's plot (delay or noise) shares: the options
    that only a map takes refused, the measured columns required, and per base scenario (the
    ``scenario`` column, else the one base) ``build(rows, predict(meta, base), base)``."""
    from sandbox.sweep.spec import SCENARIO_COLUMN

    for what, v in (("--threshold", args.threshold), ("--axis", args.axis), ("--log", args.log)):
        if v is not None:
            raise InputError(f"{what} is for a stability map; a {kind} sweep is drawn against {against}")
    if not rows:
        raise InputError(f"{table}: the table has no rows yet")
    missing = [c for c in needed if c not in header]
    if missing:
        raise InputError(f"{table}: a {kind} sweep's plot needs the measured figures {', '.join(missing)} "
                         f"(add them to the sweep's measure: list, as {example} does)")
    meta_path = table.parent / "sweep.json"
    meta = json.loads(read_input_text(meta_path)) if meta_path.exists() else None
    panels = []
    for g in dict.fromkeys(r.get(SCENARIO_COLUMN, "") for r in rows):
        pred = None
        if meta is not None and not args.no_theory:
            try:
                pred = predict(meta, g)
            except ValueError as exc:
                raise InputError(str(exc)) from None
        try:
            panels.append(build([r for r in rows if r.get(SCENARIO_COLUMN, "") == g], pred, g))
        except ValueError as exc:
            raise InputError(f"{table}: {exc}") from None
    return meta, meta_path, panels


def _delay(args, table: Path, header: list[str], rows: list[dict], broken: int) -> int:
    """A sweep over ``laws.reaction_delay_s``: the measured onset beside the predicted margins, drawn and printed."""
    from sandbox.io.sweep_figures import delay_onset
    from sandbox.sweep.onset import DELAY_KEY, build_onset, predict_delay

    meta, meta_path, panels = _panels(
        args, table, header, rows, "reaction-delay", "the delay",
        ["growth.rate_per_s", "growth.final_over_initial", "growth.verdict"],
        "scenarios/reaction_delay.sweep.yaml", predict_delay, build_onset)
    png = Path(args.png) if args.png else table.parent / "delay_onset.png"
    writable(png, "--png")
    name = meta["sweep"] if meta else table.parent.name
    title = (f"{name}: reaction delay, {len(rows)} runs\nmeasured = the speed-error envelope's trend; "
             "predicted = sandbox/model/delay.py on the base scenario's modes")
    _draw(delay_onset, panels, png, title)
    print(f"{png}: growth rate and final/initial error against {DELAY_KEY}, {len(rows)} runs")
    for d in panels:
        lead = f"  {d.group}: " if d.group else "  "
        p = d.prediction
        if p is not None:
            print(f"{lead}predicted (axis {p.axis}, modes {', '.join(f'{a}: {list(m)}' for a, m in p.modes.items())}): "
                  f"continuous tau_max {p.tau_max_s:.4g} s; sampled d_max {p.sampled_max_ticks} ticks = "
                  f"{p.sampled_max_s:.4g} s (first unstable {p.sampled_max_ticks + 1} ticks = "
                  f"{(p.sampled_max_ticks + 1) * p.dt_s:.4g} s)")
        elif meta is None:
            print(f"{lead}no prediction: {meta_path} is missing")
        lo = "none" if np.isnan(d.last_stable_s) else f"{d.last_stable_s:.4g} s"
        hi = "none (stable over the whole sweep)" if np.isnan(d.onset_s) else f"{d.onset_s:.4g} s"
        print(f"{lead}measured: largest stable delay {lo}, smallest unstable {hi}"
              + ("" if np.isnan(d.onset_s) else f": the onset lies in ({lo.removesuffix(' s')}, "
                 f"{hi.removesuffix(' s')}] s"))
        if d.out_of_order:
            print(f"{lead}  {d.out_of_order} run(s) above the onset measured stable (stability is not one run of delays)")
        if p is not None:
            print(f"{lead}the sampled margin's first unstable delay is {'inside' if d.sampled_in_bracket else 'OUTSIDE'} "
                  f"the measured bracket; verdicts as predicted (d <= d_max decays) on {d.agree} of "
                  f"{int(d.measured.sum())} runs")
        head = ["delay_s", "ticks", "predicted_rate", "measured_rate", "final/initial", "measured", "predicted"]
        lines = []
        for i, x in enumerate(d.delay_s):
            ticks = int(round(x / p.dt_s)) if p is not None else None
            lines.append([f"{x:g}", "-" if ticks is None else str(ticks),
                          "-" if p is None else f"{p.rate_at(x):.5g}", f"{d.rate_per_s[i]:.5g}", f"{d.ratio[i]:.3g}",
                          ("fault" if d.fault[i] else "grows" if d.unstable[i] else "decays") if d.measured[i]
                          else "not run",
                          "-" if p is None else ("grows" if d.predicted_unstable[i] else "decays")])
        widths = [max(len(r[i]) for r in [head, *lines]) for i in range(len(head))]
        for r in [head, *lines]:
            print("    " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    if broken:
        print(f"  {broken} broken row(s) of {table} skipped")
    return EXIT_OK


def _noise(args, table: Path, header: list[str], rows: list[dict], broken: int) -> int:
    """A sweep over one ``sensing.noise`` key: the measured steady spread beside the linear prediction."""
    from sandbox.io.sweep_figures import noise_spread
    from sandbox.sweep.noise_spread import AXES, MEASURED, build_spread, predict_spread

    meta, meta_path, panels = _panels(
        args, table, header, rows, "noise", "the noise level", [MEASURED[a] for a in AXES],
        "scenarios/noisy_sensing.sweep.yaml", predict_spread, build_spread)
    png = Path(args.png) if args.png else table.parent / "noise_spread.png"
    writable(png, "--png")
    name = meta["sweep"] if meta else table.parent.name
    key = panels[0].key
    title = (f"{name}: steady spread against {key}, {len(rows)} runs\nmeasured = each car's std over the second "
             "half, RMS over cars; predicted = formation_noise_covariance on the base's initial graphs")
    _draw(noise_spread, panels, png, title)
    print(f"{png}: steady std of the Y gap to the leader and of x against {key}, {len(rows)} runs")
    for d in panels:
        lead = f"  {d.group}: " if d.group else "  "
        p = d.prediction
        if p is not None:
            other = (f"sigma_v = {p.speed_mps:g} m/s" if key.endswith("position_m") else
                     f"sigma_p = {p.position_m:g} m")
            coef = "; ".join(f"{a}: a {p.coefficients(a)[0]:.5g}, b {p.coefficients(a)[1]:.5g}" for a in AXES)
            print(f"{lead}predicted (base's initial graphs, {len(p.car_ids)} cars, {other}): RMS std = "
                  f"sqrt(a sigma_p^2 + b sigma_v^2) with {coef}"
                  + (f"; assumes {', '.join(p.assumes)}" if p.assumes else ""))
            gaps = [d.monitor_gap(a) for a in AXES]
            if all(np.isfinite(gaps)):
                print(f"{lead}the runs' own monitor predictions agree to {max(gaps):.2g} (relative)")
        elif meta is None:
            print(f"{lead}no prediction: {meta_path} is missing")
        head = [_sigma_head(key), "predicted_y_m", "measured_y_m", "ratio_y", "predicted_x_m", "measured_x_m",
                "ratio_x"]
        lines = []
        for i, x in enumerate(d.level):
            cells = [f"{x:g}"]
            for a in AXES:
                pr, me, ra = d.predicted(a)[i], d.measured[a][i], d.ratio(a)[i]
                cells += ["-" if np.isnan(pr) else f"{pr:.4g}", "n/a" if np.isnan(me) else f"{me:.4g}",
                          "-" if np.isnan(ra) else f"{ra:.3f}"]
            lines.append(cells)
        widths = [max(len(r[i]) for r in [head, *lines]) for i in range(len(head))]
        for r in [head, *lines]:
            print("    " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        switched = [a for a in AXES if np.nansum(d.switches[a]) > 0]
        if switched:
            print(f"{lead}graphs switched inside the window on axis {', '.join(switched)} (the prediction assumes "
                  "fixed graphs)")
    if broken:
        print(f"  {broken} broken row(s) of {table} skipped")
    return EXIT_OK


def _fundamental(args, table: Path, header: list[str], rows: list[dict], varied: list[str]) -> int:
    """A demand sweep on an open road: each law's flow-density and speed-density points, and its capacity."""
    from sandbox.io.sweep_figures import fundamental_diagram
    from sandbox.sweep.fundamental_plot import build_fundamental

    try:
        series, section = build_fundamental(header, rows, varied)
    except ValueError as exc:
        raise InputError(f"{table}: {exc}") from None
    png = Path(args.png) if args.png else table.parent / "fundamental_diagram.png"
    writable(png, "--png")
    theory = {} if args.no_theory else _fundamental_theory(table.parent / "sweep.json", [s.law for s in series])
    congested = _congested(args.congested or [])
    try:
        fundamental_diagram(series, png, title=f"{table.parent.name}: fundamental diagram from {section} "
                            f"(filled: the entry queue does not grow; dashed: the homogeneous equilibrium)",
                            theory=theory, congested=congested)
    except ImportError:
        raise InputError("sweep-plot needs matplotlib, the project's 'figures' extra: from the repository, "
                         "pip install -e '.[figures]' (or pip install matplotlib)") from None
    print(f"{png}: {len(series)} law(s), section {section}")
    for s in series:
        cap = s.capacity_veh_per_h
        th = theory.get(s.law)
        print(f"  {s.law}: capacity {f'{cap:,.0f} veh/h' if cap is not None else 'below the lowest demand'} "
              f"(the largest demand whose queue does not grow); largest flow measured "
              f"{np.nanmax(s.flow_veh_per_h):,.0f} veh/h"
              + (f"; homogeneous equilibrium capacity {th.capacity_veh_per_h:,.0f} veh/h" if th is not None else ""))
    for law, (k, q, u) in congested.items():
        pts = ", ".join(f"({a:.0f} veh/km, {b:,.0f} veh/h, {c:.1f} m/s)" for a, b, c in zip(k, q, u))
        print(f"  {law}: congested branch, {k.size} interval(s): {pts}")
    return EXIT_OK


#: The congested branch skips a bottleneck run's first seconds (the queue has not formed yet).
CONGESTED_FROM_S = 60.0


def _congested(paths: list[str]) -> dict:
    """law -> (density, flow, speed) of each bottleneck summary's first section's intervals after
    :data:`CONGESTED_FROM_S`; the law is the summary's ``lane_drop.law`` (bad input: one line naming the file)."""
    out: dict = {}
    for p in paths:
        try:
            summ = json.loads(read_input_text(Path(p)))
            law = summ["lane_drop"]["law"]
            sec = next(d for d in summ["detectors"].values() if d.get("kind") == "section")
            ivs = [iv for iv in sec["intervals"] if iv["start_s"] >= CONGESTED_FROM_S
                   and iv.get("density_veh_per_km") is not None]
        except (OSError, ValueError, KeyError, TypeError, StopIteration):
            raise InputError(f"--congested {p}: expected a bottleneck run's summary.json (lane_drop.law and a "
                             "section detector's intervals)") from None
        out[law] = tuple(np.array([iv[k] or np.nan for iv in ivs], dtype=float)
                         for k in ("density_veh_per_km", "flow_veh_per_h", "mean_speed_mps"))
    return out


def _fundamental_theory(meta_path: Path, laws: list[str]) -> dict:
    """Each law's homogeneous equilibrium curve (:mod:`sandbox.model.fundamental`) on the sweep's base road: the
    base scenario from ``sweep.json`` with the sweep's fixed overrides; {} when it cannot be read."""
    from sandbox.io.scenario import parse_scenario
    from sandbox.model.fundamental import consensus_diagram, idm_diagram, lateral_slots
    from sandbox.model.idm import IDM_DEFAULTS

    try:
        meta = json.loads(read_input_text(meta_path))
        scn = parse_scenario(meta["scenario_text"], meta.get("scenario", "<sweep>"), list(meta.get("set") or ()))
    except Exception:  # noqa: BLE001 - the figure is drawn without theory
        return {}
    slots = (len(scn.demand[0].x_m) if scn.demand and scn.demand[0].x_m else
             lateral_slots(scn.road.width_m, scn.car.width_m, scn.laws.x.g_m))
    v = (scn.demand[0].speed_mps if scn.demand and scn.demand[0].speed_mps is not None else scn.leader.speed_mps)
    out = {}
    for law in laws:
        if law == "consensus":
            out[law] = consensus_diagram(v, scn.laws.y.g_m, scn.laws.W, slots, scn.car.length_m)
        elif law == "idm":
            out[law] = idm_diagram({**IDM_DEFAULTS, **dict(scn.laws.y.params)}, slots, scn.car.length_m)
    return out
