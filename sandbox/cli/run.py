"""``laneless run SCENARIO``: run a scenario to a rerun recording and a summary."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
from pathlib import Path

from sandbox.cli.common import (
    EXIT_FAULT,
    EXIT_INTERRUPTED,
    EXIT_IO,
    EXIT_OK,
    InputError,
    OutputFailure,
    Progress,
    assumption_lines,
    check_outputs,
    json_safe,
    os_message,
    write_atomic,
)
from sandbox.io.catalog import locate
from sandbox.io.scenario import load_scenario_checked
from sandbox.spec.scenario import Scenario

__all__ = ["StopOnSignal", "add_parser", "add_trust_code", "car_ids", "live_url", "load_from_args", "open_recorder",
           "run"]


def add_trust_code(p) -> None:
    """``--trust-code``, for the commands that run scenarios (run, check, sweep)."""
    p.add_argument("--trust-code", action="store_true",
                   help="import the laws a scenario names by package.module:function (this runs that code: only "
                        "for files you trust; installed laneless.laws entry points need no opt-in)")


def add_parser(sub) -> None:
    r = sub.add_parser("run", help="run a scenario to a rerun recording")
    r.add_argument("scenario", help="scenario YAML file, or the name of a shipped one (see laneless list)")
    r.add_argument("--out", help="recording path (default recordings/<name>.rrd)")
    r.add_argument("--summary", metavar="PATH",
                   help="write the run summary as JSON to this path ('-': standard output, as --json)")
    r.add_argument("--json", action="store_true",
                   help="write the run summary as JSON to standard output and nothing else there (the report goes "
                        "to standard error)")
    r.add_argument("--duration", type=float, help="override time.duration_s [s]")
    r.add_argument("--seed", type=int, help="override the scenario's seed")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario key by its dotted path (repeatable)")
    r.add_argument("--no-record", action="store_true", help="run without writing a recording")
    r.add_argument("--no-theory", action="store_true",
                   help="run without the live theory monitors and the ideal twin")
    r.add_argument("--cone-car", type=int, metavar="ID",
                   help="car whose viewing cones the recording draws (default: the one nearest the centre)")
    live = r.add_mutually_exclusive_group()
    live.add_argument("--spawn", action="store_true",
                      help="start a rerun viewer (on 127.0.0.1) and stream the run to it live, still writing --out")
    live.add_argument("--connect", metavar="URL",
                      help="stream the run live to a running viewer or gRPC server, still writing --out "
                           "(rerun+http://HOST:PORT/proxy, or a port on 127.0.0.1)")
    add_trust_code(r)


def load_from_args(args) -> Scenario:
    overrides = list(args.set)
    if args.duration is not None:
        overrides.append(f"time.duration_s={args.duration!r}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    loaded = load_scenario_checked(locate(args.scenario), overrides)
    for line in loaded.warnings:  # e.g. events after a shortened --duration, dropped
        print(line, file=sys.stderr)
    return loaded.scenario


def open_recorder(scn: Scenario, out: Path, cone_car_id: int | None = None, live: str | None = None):
    """The run's rerun recorder writing to ``out`` (the path was checked writable), and streaming to ``live``.

    A file that cannot take even the recording's start (``/dev/full``) is an :class:`OutputFailure` (exit 3)."""
    from sandbox.cli import pandas_hidden
    from sandbox.io.recording_errors import RecordingWriteError
    from sandbox.run.assembly import recorder_for

    try:
        with pandas_hidden():  # (rerun's first conversions would import pandas: ~0.3 s no run uses)
            return recorder_for(scn, out, command=sys.argv, cone_car_id=cone_car_id, live_url=live)
    except RecordingWriteError as exc:
        raise OutputFailure(f"--out {os_message(exc)}") from None


def car_ids(scn: Scenario) -> list[int]:
    """The scenario's car ids, ascending (a formation's are the paper's node numbers)."""
    from sandbox.spec.scenario import formation_car_ids

    if scn.formation is not None:
        return sorted(i for level in formation_car_ids(scn.formation.levels, scn.formation.per_level) for i in level)
    return sorted(int(c.id) for c in scn.cars)


def check_cone_car(scn: Scenario, cone_car: int | None) -> None:
    """``--cone-car ID`` names a car of the scenario."""
    if cone_car is None:
        return
    ids = car_ids(scn)
    if cone_car not in ids:
        shown = ", ".join(map(str, ids[:20])) + (f" and {len(ids) - 20} more" if len(ids) > 20 else "")
        raise InputError(f"--cone-car {cone_car}: no such car in {scn.name} (its car ids: {shown})")


def live_url(args) -> str | None:
    """Where ``--spawn`` / ``--connect`` stream the run (``None``: the file only)."""
    if not (args.spawn or args.connect):
        return None
    flag = "--spawn" if args.spawn else "--connect"
    if args.no_record:
        raise InputError(f"{flag} streams the recording beside its file: drop --no-record")
    from sandbox.cli.live import connect_url, spawn_viewer, viewer_exe  # (sockets and processes: only here)

    return spawn_viewer(viewer_exe()) if args.spawn else connect_url(args.connect)


def _interrupt_guard():
    """The run's :class:`~sandbox.run.guards.InterruptGuard`, which also notes when the run has seen the request."""
    from sandbox.run.guards import InterruptGuard

    class Guard(InterruptGuard):
        seen = False
        """The tick loop has taken the stop request: the run is ending by itself."""

        def on_tick(self, view) -> None:
            if self.requested is not None:
                self.seen = True
            super().on_tick(view)

    return Guard()


def _in_finaliser(frame, depth: int = 64) -> bool:
    """Whether the signal arrived inside a ``__del__`` (a garbage collection, such as rerun's stream
    finaliser): an exception raised there is printed as "Exception ignored" and lost, so the stop is left
    to the next tick, which takes the request already made."""
    while frame is not None and depth > 0:
        if frame.f_code.co_name == "__del__":
            return True
        frame, depth = frame.f_back, depth - 1
    return False


class StopOnSignal:
    """SIGINT and SIGTERM ask the run to stop at the next tick; a second one, while a tick has not yet
    taken the first, stops the simulation at once (a tick that hangs). While a user's law executes
    (``InterruptGuard.immediate``) the first one stops it at once: a law need not return.

    Use as a context manager around the simulation *and* the writing of its outputs: once the run is
    ending (the tick loop took the request, or :meth:`finishing` was called) further signals are
    ignored, so that the recording's end and the summary are always written. The previous handlers
    come back on exit.
    """

    def __init__(self):
        self.guard = _interrupt_guard()
        self._previous: dict = {}
        self._finishing = False
        self._raised = False

    def _handler(self, signum, frame):
        if self._finishing or self.guard.seen or self._raised:
            return
        if (self.guard.requested is not None or self.guard.immediate) and not _in_finaliser(frame):
            self.guard.request(self.guard.requested or signal.Signals(signum).name)
            self._raised = True  # once: a further signal must not break the interrupted ending
            raise KeyboardInterrupt
        self.guard.request(self.guard.requested or signal.Signals(signum).name)

    def finishing(self) -> None:
        """The simulation has ended: from now on a signal changes nothing (the outputs are being written)."""
        self._finishing = True

    def __enter__(self) -> StopOnSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.getsignal(sig)
            signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run(args) -> int:
    from sandbox.io.recording_errors import RecordingWriteError
    from sandbox.run.assembly import observers_for
    from sandbox.run.laws import require_trusted
    from sandbox.run.records import NullRecorder
    from sandbox.run.tick import simulate

    source = locate(args.scenario)
    scn = load_from_args(args)
    require_trusted(scn, args.trust_code)  # before anything is written: a scenario's code runs only if trusted
    out = Path(args.out) if args.out else Path("recordings") / f"{scn.name}.rrd"
    to_stdout = bool(getattr(args, "json", False)) or is_stdout(args.summary)
    summary_path = Path(args.summary) if args.summary and not is_stdout(args.summary) else None
    outputs = [] if args.no_record else [(out, "--out", None if args.out else "the default of --out")]
    if summary_path is not None:
        outputs.append((summary_path, "--summary"))
    if args.spawn and not args.no_record:
        from sandbox.cli.live import viewer_exe

        viewer_exe()  # no viewer can start here: exit 4 before any output is touched
    check_outputs(outputs, inputs=[source])
    check_cone_car(scn, args.cone_car)
    live = live_url(args)
    cars = scn.formation.levels * scn.formation.per_level if scn.formation else len(scn.cars)
    stop = StopOnSignal()
    recording_error = summary_error = None
    with stop:  # from here on a signal ends the run cleanly: the summary is written whatever happens
        recorder = NullRecorder() if args.no_record else open_recorder(scn, out, args.cone_car, live)
        progress = Progress(scn.time.ticks, unit="tick", desc=scn.name, cars=cars)
        try:
            try:
                outcome = simulate(scn, recorder, progress=lambda tick, ticks: progress.update_to(tick),
                                   observers=observers_for(scn, recorder, theory=not args.no_theory, stop=stop.guard),
                                   trust_code=args.trust_code)
            finally:
                stop.finishing()
            if not args.no_record:
                recorder.run_summary(json_safe(outcome.summary()))
        finally:
            try:
                recorder.close()
            except RecordingWriteError as exc:
                recording_error = os_message(exc)
            finally:
                progress.close()
        summary = outcome.summary()
        if recording_error is not None:  # the summary says what the recording lacks
            summary["recording"] = {"path": str(out), "complete": False, "error": recording_error}
        if summary_path is not None:
            try:
                write_atomic(summary_path, json.dumps(json_safe(summary), indent=2) + "\n")
            except OSError as exc:
                summary_error = os_message(exc, summary_path)
    if to_stdout:  # standard output holds the JSON alone: the human report goes to standard error
        with contextlib.redirect_stdout(sys.stderr):
            _report(args, scn, outcome, summary, out, live, summary_path if summary_error is None else None,
                    to_stdout)
        sys.stdout.write(json.dumps(json_safe(summary), indent=2) + "\n")
    else:
        _report(args, scn, outcome, summary, out, live, summary_path if summary_error is None else None)
    if recording_error is not None:
        print(f"laneless: --out {recording_error}; the file holds what was written before"
              + ("" if summary_path is None or summary_error else f" (the summary {summary_path} says so)"),
              file=sys.stderr)
    if summary_error is not None:
        print(f"laneless: --summary {summary_error}; the summary was not written"
              + (f" (the recording {out} holds it)" if not args.no_record and recording_error is None else ""),
              file=sys.stderr)
    if outcome.status == "fault":
        print(f"laneless: error: {outcome.message}", file=sys.stderr)
    if outcome.status == "interrupted":
        print(f"laneless: {outcome.message}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if recording_error is not None or summary_error is not None:
        return EXIT_IO
    return EXIT_FAULT if outcome.status == "fault" else EXIT_OK


def is_stdout(path: str | None) -> bool:
    """Whether ``--summary PATH`` means standard output: ``-``, or a path that is this process's standard
    output (``/dev/stdout``, ``/dev/fd/1``), which would otherwise get the JSON and the report mixed."""
    if not path:
        return False
    if path == "-":
        return True
    if os.path.realpath(path) == os.devnull:  # a discarded summary beside a discarded stdout: still discarded
        return False
    try:
        st, out = os.stat(path), os.fstat(sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no such file, or a stdout without a descriptor (capsys)
        return False
    return (st.st_dev, st.st_ino) == (out.st_dev, out.st_ino)


def _report_open_road(summary: dict) -> None:
    """An open road's fleet, demand, detectors and the observers that are off."""
    fl = summary["fleet"]
    per = fl["per_class"]
    tt = next(iter(per.values())).get("travel_time_s") if len(per) == 1 else None
    by = fl.get("left_by_exit")
    left = (f"{fl['left']} left ({by['road_end']} past y = {fl['exit_y_m']:g} m, "
            + ", ".join(f"{v} by {k}" for k, v in by.items() if k != "road_end") + ")" if by and len(by) > 1
            else f"{fl['left']} left past y = {fl['exit_y_m']:g} m")
    print(f"  fleet: {fl['entered']} entered, {left}, "
          f"{fl['on_road_at_end']} on the road at the end"
          + (f"; travel time {tt['mean']:.4g} s (min {tt['min']:.4g}, max {tt['max']:.4g})" if tt else ""))
    for name, c in (per.items() if len(per) > 1 else ()):  # vehicle classes: one line each
        t = c.get("travel_time_s")
        print(f"    {name}: {c['entered']} entered, {c['left']} left, {c['on_road_at_end']} on the road"
              + (f"; travel time {t['mean']:.4g} s (min {t['min']:.4g}, max {t['max']:.4g})" if t else ""))
    for name, r in summary.get("ramps", {}).items():  # issue 23 (sandbox.run.ramps)
        if r["kind"] == "on":
            print(f"  on-ramp {name}: {r['entered']} entered, {r['merged']} merged past y = {r['merge_y_m']:g} m, "
                  f"{r['yield_car_ticks']} car-ticks yielding, {r['squeeze_car_ticks']} braking in the taper")
        else:
            print(f"  off-ramp {name}: {r['left']} left by it of {r['assigned']} given it ({r['offered']} offered), "
                  f"{r['missed']} missed it")
    for d in summary.get("demand", ()):
        print(f"  demand[{d['source']}]: {d['demanded']} demanded, {d['inserted']} inserted, {d['waiting']} waiting, "
              f"longest wait {d['max_wait_s']:.3g} s")
    for name, d in summary.get("detectors", {}).items():
        tot = d
        parts = [f"flow {tot['flow_veh_per_h']:.0f} veh/h"]
        if tot.get("flow_veh_per_h") is None:
            print(f"  detector {name} ({d['kind']}): no samples")
            continue
        if tot.get("mean_speed_mps") is not None:
            parts.append(f"mean speed {tot['mean_speed_mps']:.3g} m/s")
        if tot.get("density_veh_per_km") is not None:
            parts.append(f"density {tot['density_veh_per_km']:.3g} veh/km")
        if tot.get("count") is not None:
            parts.insert(0, f"{tot['count']} cars")
        print(f"  detector {name} ({d['kind']}): " + ", ".join(parts) + f" over {len(d['intervals'])} interval(s)")
    for what in summary.get("not_computed", ()):
        print(f"  {what['observer']}: {what['why']}")
    an = summary.get("analysis") or {}
    if "fleet_switches" in an:  # the live theory per component (sandbox.run.open_observers.OpenTheoryMonitor)
        c, m, eq = an["components"], an["y_margin"], an["equilibrium"]
        print(f"  theory per component (Theorem 3.1): {'stable' if an['stable_throughout'] else 'NOT stable'} "
              f"throughout, worst Y margin " + (f"{m['worst']:.4g} 1/s" if m["worst"] is not None else "n/a")
              + f"; {an['fleet_switches']} fleet switches, {an['sensing_switches']} sensing switches; "
              f"{c['analyses']} component analyses, {c['reused']} reused; {c['at_end']} component(s) at the end")
        if eq.get("max_error_m") is not None:
            st = eq.get("settled") or {}
            print(f"  equilibrium of the last fleet (each level g_y/W = {eq['predicted_level_spacing_m']:.4g} m behind "
                  f"its head): median error {eq['median_error_m']:.3g} m, largest {eq['max_error_m']:.3g} m"
                  + (f" ({st['max_error_m']:.3g} m over the {st['cars']} cars on the road longer than the settling "
                     f"time {st['settling_time_s']:.3g} s)" if st.get("max_error_m") is not None else ""))


def _report(args, scn, outcome, summary: dict, out: Path, live: str | None, summary_path: Path | None,
            to_stdout: bool = False) -> None:
    """The run's report on stdout (redirected to stderr by the caller when stdout holds the JSON)."""
    th = summary["theory"]
    col = summary["collisions"]
    print(f"{scn.name}: {outcome.status} after {outcome.sim_time_s:g} s ({outcome.ticks} ticks, "
          f"{len(outcome.ids)} cars) in {outcome.wall_s:.2f} s wall, {outcome.car_steps_per_s:,.0f} car-steps/s")
    if "fleet" in summary:  # an open road: no one leader, so no level gap or same-level spread against it
        print(f"  level gap g_y/W = {th['level_gap_m']:.4g} m; errors: level gap and same-level spread not computed "
              f"(open road: one leader per head car), lateral {th['max_lateral_error_m']:.3g} m, speed "
              f"{th['max_speed_error_mps']:.3g} m/s")
        _report_open_road(summary)
    else:
        print(f"  level gap g_y/W = {th['level_gap_m']:.4g} m; errors: level gap {th['max_level_gap_error_m']:.3g} m, "
              f"lateral {th['max_lateral_error_m']:.3g} m, speed {th['max_speed_error_mps']:.3g} m/s, "
              f"same-level spread {th['max_same_level_spread_m']:.3g} m")
    an = summary.get("analysis")
    if an and "margins" in an:
        st_ = an["settling_time_s"]
        disc = an.get("discrete", {})
        per_tick = "; ".join(
            f"{a.upper()} per-tick radius {d['spectral_radius']:.6g} ({d['rate_per_s']:.4g} 1/s, largest stable "
            f"dt {d['largest_stable_dt_s']:.4g} s)" for a, d in disc.items())
        ana = an.get("graphs_analysed", an["graphs_seen"])
        lyap = {a: ("found" if an["lyapunov"][a]["found"] else
                    f"none (first uncovered: {an['lyapunov'][a].get('first_uncovered') or 'n/a'})") for a in ("y", "x")}
        measured = st_["y"]["measured_s"]
        print(f"  theory: margins Y {an['margins']['y']['final']:.4g}, X {an['margins']['x']['final']:.4g} 1/s"
              + (f"; {per_tick} (worst graph)" if per_tick else "")
              + f"; graphs seen Y {an['graphs_seen']['y']}, X {an['graphs_seen']['x']}, analysed Y {ana['y']}, "
              f"X {ana['x']}")
        print(f"  settling (Y): predicted {st_['y']['predicted_s']:.4g} s, measured "
              + (f"{measured:.4g} s" if isinstance(measured, (int, float)) else "not settled by the end")
              + f"; ideal twin gap {summary.get('ideal_gap_m', float('nan')):.3g} m; switching certificate "
              f"Y {lyap['y']}, X {lyap['x']}")
        for line in beyond_ideal_lines(an):
            print("  " + line)
    if an and an.get("applies") is False:
        print(f"  theory: {an['detail']}")
    law = summary.get("law")
    if law and "spacing_error_m" in law and an and an.get("applies") is False:  # consensus: the theory line says it
        target = (f"{law['target_spacing_m']:.4g} m" if law.get("target_spacing_m") is not None else
                  "per level " + ", ".join(f"{v:.4g}" for v in law.get("target_spacing_m_per_level", ())[:6]) + " m")
        print(f"  law: spacing {target} ({law['target_spacing_source']}); errors at the end: "
              f"spacing {law['spacing_error_m']:.3g} m, speed {law['speed_error_mps']:.3g} m/s (peaks "
              f"{law['peak_spacing_error_m']:.3g} m, {law['peak_speed_error_mps']:.3g} m/s)"
              + (f"; IDM {law['idm']['verdict']}" if "idm" in law else ""))
    veh = summary.get("vehicles")
    if veh:
        sat = veh.get("saturation") or {}
        per = ", ".join(f"{c} {d['cars_saturated']}/{d['cars']} (max share {d['max_share']:.0%})"
                        for c, d in sat.get("per_class", {}).items())
        first = sat.get("first")
        print(f"  vehicles: {len(veh.get('class_per_car', {}))} cars of {len(veh.get('classes', {}))} classes; "
              f"saturated {per or 'never'}"
              + (f"; first car {first['car']} at tick {first['tick']}, linear theory out for {sat['nonlinear_ticks']}"
                 f" ticks" if first else ""))
    _report_sensing(summary)
    if summary.get("ring"):  # a ring's figures (docs/rings.md)
        from sandbox.run.ring_observer import describe_ring

        print("  " + describe_ring(summary["ring"]))
    nr = summary.get("no_reverse")
    if nr:
        print("  never reverse: " + (f"{nr['cars_stopped']} car(s) braked to a stop instead of reversing "
                                     f"({nr['car_ticks']} car-ticks; first car {nr['first']['car']} at tick "
                                     f"{nr['first']['tick']})" if nr["cars_stopped"] else "no car reached zero speed braking"))
    lv = summary.get("levels")
    if lv:
        print(f"  levels ({lv['rule']} rule): {lv['start']} at the start, {lv['end']} at the end"
              + (f" ({lv['changes']} changes, between {lv['fewest']} and {lv['most']})" if lv["changes"] else ""))
    failed = an.get("assumptions_failed") if an else None
    if failed:
        print(f"  assumptions failed during the run: {len(failed)}")
        for line in assumption_lines(failed):
            print("  " + line)
    print(f"  contacts: car-car {col['car_car']}, car-wall {col['car_wall']}, car-obstacle {col['car_obstacle']}")
    sw, fired = summary.get("switches", {}), summary.get("events", [])
    if sw or fired:
        settled = [e for e in fired if e.get("settle_s") is not None]
        ring = (summary.get("ring") or {}).get("switches")
        # (on a ring the switch log also sees the seam: a car crossing it is sensed through its ghost node)
        y_sw = (f"Y {ring} (the cars' graph; {sw.get('y', 0)} with seam crossings)" if ring is not None
                else f"Y {sw.get('y', 0)}")
        print(f"  graph switches: {y_sw}, X {sw.get('x', 0)}; events fired {len(fired)}"
              + (f"; longest settling {max(e['settle_s'] for e in settled):.0f} s (per event: summary 'events')"
                 if settled else ""))
    cs = summary.get("contacts")
    if cs is not None:
        print(f"  closest: car-car gap {cs['min_gap_m']:.3g} m, wall gap {cs['min_wall_gap_m']:.3g} m; deepest "
              f"penetration {cs['max_penetration_m']:.3g} m, largest impulse {cs['max_impulse_Ns']:.3g} N s, "
              f"cars off road {len(cs['cars_off_road'])}")
    if not args.no_record:
        print(f"  recording: {out}  (open with: rerun {out})" + (f"; streamed live to {live}" if live else ""))
    if summary_path is not None:
        print(f"  summary: {summary_path}" + (" and standard output" if to_stdout else ""))
    elif to_stdout:
        print("  summary: standard output")


def beyond_ideal_lines(an: dict) -> list[str]:
    """The monitor's delay margins, string-stability gain and saturation bound, one line each (Y first)."""
    out = []
    st = an.get("string_stability") or {}
    y = st.get("y")
    if y:
        samp = y.get("sampled_peak_gain")
        out.append(f"string stability (Y): peak gain {y['peak_gain']:.6g} per level"
                   + (f" (sampled {samp:.6g})" if samp is not None else "")
                   + f", x{y['amplification']:.4g} after {y['levels']} level(s)")
    dl = an.get("delays") or {}
    parts = []
    for axis in ("y", "x"):
        d = dl.get(axis) or {}
        if d.get("reaction_margin_s") is not None:
            parts.append(f"{axis.upper()} {d['reaction_margin_s']:.4g} s ({d['reaction_margin_sampled_ticks']} ticks "
                         "sampled)")
    if parts:
        line = "reaction-delay margin: " + ", ".join(parts)
        if dl.get("reaction_ticks") or dl.get("sensing_ticks"):
            worst = [f"{a.upper()} " + ("not computed" if not (dl.get(a) or {}).get("worst", {}).get("computed") else
                                        f"{dl[a]['worst']['spectral_radius']:.6g} "
                                        f"({'stable' if dl[a]['worst']['stable'] else 'UNSTABLE'})")
                     for a in ("y", "x") if (dl.get(a) or {}).get("worst")]
            line += (f"; this run: reaction {dl['reaction_delay_s']:g} s, sensing {dl['sensing_delay_s']:g} s, "
                     f"worst delayed per-tick radius {', '.join(worst)}")
        out.append(line)
    sat = an.get("saturation") or {}
    for axis in ("y", "x"):
        s = sat.get(axis)
        if s:
            out.append(f"saturation ({axis.upper()}): no car reaches {s['class']}'s {s['limit']} "
                       f"{s['a_max_mps2']:g} m/s^2 for an initial error up to {s['max_initial_error_m']:.3g} m "
                       f"or a speed step up to {s['max_speed_step_mps']:.3g} m/s (linear solution)")
    return out


def _report_sensing(summary: dict) -> None:
    """The noise line (measured vs predicted steady spread) and the dropout line, when the run had them."""
    nz = summary.get("noise")
    if nz and nz.get("samples"):
        parts = []
        for a, what in (("y", "Y gap to the leader"), ("x", "X")):
            d = nz["axes"][a]
            pred = d.get("predicted_std_m")
            parts.append(f"{what} std {d['measured_std_m']:.4g} m"
                         + (f" (predicted {pred:.4g} m, ratio {d['ratio']:.3f})" if pred is not None else ""))
        print(f"  noise: position {nz['position_m']:g} m, speed {nz['speed_mps']:g} m/s; steady spread over "
              f"t >= {nz['settle_s']:g} s ({nz['samples']} ticks): " + "; ".join(parts)
              + (f"; prediction assumes {', '.join(nz['assumes'])}" if nz.get("assumes") else ""))
    dr = (summary.get("sensing") or {}).get("dropout")
    if dr:
        rate = dr["measured_rate"]
        measured = f"measured {rate:.4f} of {dr['edge_ticks']:,} edge-ticks" if rate is not None else "no edge-ticks"
        print(f"  dropout: p {dr['p']:g}, {measured}; every in-edge missed (nominal edges kept) on "
              f"{dr['all_missed_car_ticks']} car-ticks")
