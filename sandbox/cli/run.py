"""``laneless run SCENARIO``: run a scenario to a rerun recording and a summary."""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

from sandbox.cli.common import EXIT_FAULT, EXIT_INTERRUPTED, EXIT_OK, json_safe, writable
from sandbox.io.catalog import locate
from sandbox.io.scenario import load_scenario
from sandbox.spec.scenario import Scenario

__all__ = ["StopOnSignal", "add_parser", "load_from_args", "open_recorder", "run"]


def add_parser(sub) -> None:
    r = sub.add_parser("run", help="run a scenario to a rerun recording")
    r.add_argument("scenario", help="scenario YAML file, or the name of a shipped one (see laneless list)")
    r.add_argument("--out", help="recording path (default recordings/<name>.rrd)")
    r.add_argument("--summary", help="write the run summary as JSON to this path")
    r.add_argument("--duration", type=float, help="override time.duration_s [s]")
    r.add_argument("--seed", type=int, help="override the scenario's seed")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario key by its dotted path (repeatable)")
    r.add_argument("--no-record", action="store_true", help="run without writing a recording")
    r.add_argument("--no-theory", action="store_true",
                   help="run without the live theory monitors and the ideal twin")
    r.add_argument("--cone-car", type=int, metavar="ID",
                   help="car whose viewing cones the recording draws (default: the one nearest the centre)")


def load_from_args(args) -> Scenario:
    overrides = list(args.set)
    if args.duration is not None:
        overrides.append(f"time.duration_s={args.duration!r}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    return load_scenario(locate(args.scenario), overrides)


class _Progress:
    """A one-line progress display on a terminal, for runs longer than a few seconds."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, tick: int, ticks: int) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < 2.0 or ticks <= 0:
            return
        frac = tick / ticks
        eta = elapsed / frac - elapsed if frac > 0 else math.inf
        sys.stderr.write(f"\r  tick {tick}/{ticks} ({100 * frac:5.1f}%), {eta:6.1f} s left ")
        sys.stderr.flush()
        self.shown = True

    def done(self) -> None:
        if self.shown:
            sys.stderr.write("\r" + " " * 60 + "\r")
            sys.stderr.flush()


def open_recorder(scn: Scenario, out: Path, cone_car_id: int | None = None):
    """The run's rerun recorder writing to ``out`` (the path was checked writable)."""
    from sandbox.run.assembly import recorder_for

    return recorder_for(scn, out, command=sys.argv, cone_car_id=cone_car_id)


class StopOnSignal:
    """SIGINT and SIGTERM ask the run to stop at the next tick (a second one stops at once).

    Use as a context manager around ``simulate``; the previous handlers come back on exit.
    """

    def __init__(self):
        from sandbox.run.guards import InterruptGuard

        self.guard = InterruptGuard()
        self._previous: dict = {}

    def _handler(self, signum, frame):
        if self.guard.requested is not None:
            raise KeyboardInterrupt
        self.guard.request(signal.Signals(signum).name)

    def __enter__(self) -> StopOnSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.getsignal(sig)
            signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run(args) -> int:
    from sandbox.run.assembly import observers_for
    from sandbox.run.records import NullRecorder
    from sandbox.run.tick import simulate

    scn = load_from_args(args)
    out = Path(args.out) if args.out else Path("recordings") / f"{scn.name}.rrd"
    summary_path = Path(args.summary) if args.summary else None
    if not args.no_record:
        writable(out, "--out")
    if summary_path is not None:
        writable(summary_path, "--summary")
    recorder = NullRecorder() if args.no_record else open_recorder(scn, out, args.cone_car)
    progress = _Progress(sys.stderr.isatty())
    stop = StopOnSignal()
    try:
        with stop:
            outcome = simulate(scn, recorder, progress=progress,
                               observers=observers_for(scn, recorder, theory=not args.no_theory, stop=stop.guard))
        if not args.no_record:
            recorder.run_summary(json_safe(outcome.summary()))
    finally:
        try:
            recorder.close()
        finally:
            progress.done()
    summary = outcome.summary()
    if summary_path is not None:
        summary_path.write_text(json.dumps(json_safe(summary), indent=2) + "\n")
    th = summary["theory"]
    col = summary["collisions"]
    print(f"{scn.name}: {outcome.status} after {outcome.sim_time_s:g} s ({outcome.ticks} ticks, "
          f"{len(outcome.ids)} cars) in {outcome.wall_s:.2f} s wall, {outcome.car_steps_per_s:,.0f} car-steps/s")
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
        print(f"  theory: margins Y {an['margins']['y']['final']:.4g}, X {an['margins']['x']['final']:.4g} 1/s "
              + (f"({per_tick}, worst graph) " if per_tick else "")
              + f"({an['graphs_seen']['y']} Y / {an['graphs_seen']['x']} X graphs seen, {ana['y']} / {ana['x']} "
              f"analysed); settling predicted "
              f"{st_['y']['predicted_s']:.4g} s, measured {st_['y']['measured_s']} s (Y); ideal twin gap "
              f"{summary.get('ideal_gap_m', float('nan')):.3g} m; switching certificate Y {lyap['y']}, X {lyap['x']}")
    print(f"  contacts: car-car {col['car_car']}, car-wall {col['car_wall']}, car-obstacle {col['car_obstacle']}")
    sw, fired = summary.get("switches", {}), summary.get("events", [])
    if sw or fired:
        settled = [e for e in fired if e.get("settle_s") is not None]
        print(f"  graph switches: Y {sw.get('y', 0)}, X {sw.get('x', 0)}; events fired {len(fired)}"
              + (f"; longest settling {max(e['settle_s'] for e in settled):.0f} s (per event: summary 'events')"
                 if settled else ""))
    cs = summary.get("contacts")
    if cs is not None:
        print(f"  closest: car-car gap {cs['min_gap_m']:.3g} m, wall gap {cs['min_wall_gap_m']:.3g} m; deepest "
              f"penetration {cs['max_penetration_m']:.3g} m, largest impulse {cs['max_impulse_Ns']:.3g} N s, "
              f"cars off road {len(cs['cars_off_road'])}")
    if not args.no_record:
        print(f"  recording: {out}  (open with: rerun {out})")
    if summary_path is not None:
        print(f"  summary: {summary_path}")
    if outcome.status == "fault":
        print(f"laneless: error: {outcome.message}", file=sys.stderr)
        return EXIT_FAULT
    if outcome.status == "interrupted":
        print(f"laneless: {outcome.message}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK
