"""``laneless inspect RECORDING [--json]``: what a recording holds, read back with rerun's reader."""

from __future__ import annotations

import json
import re
from collections import Counter

import numpy as np

from sandbox.cli.common import EXIT_OK, InputError, assumption_lines, json_safe

__all__ = ["add_parser", "assumption_lines", "detector_lines", "fleet_from_recording", "report", "run"]

#: A detector's whole-run measures, as reported (the summary's names; docs/open-roads.md).
_DETECTOR_MEASURES = ("count", "flow_veh_per_h", "mean_speed_mps", "density_veh_per_km", "occupancy")

_CONTACT = re.compile(r"^contact (car_car|car_wall|car_obstacle):")
_SWITCH = re.compile(r"^switch ([XY]) graph:")
#: The live monitor's assumption events: "theory: x.spanning_tree starts failing: ..." / "... holds again".
_ASSUMPTION = re.compile(r"^theory: ([a-z]\.[a-z_]+) (starts failing|holds again)")


def add_parser(sub) -> None:
    p = sub.add_parser("inspect", help="describe a recording: scenario, frames, collisions, switches, final errors")
    p.add_argument("recording", help=".rrd file written by laneless run")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--events", type=int, default=10, metavar="N",
                   help="list at most N contact events and N assumption events (default 10)")


def fleet_from_recording(rec) -> dict:
    """What the recorded frames say of a changing fleet (the long read, no frames x ids matrix): the ids
    recorded, the cars on the road at the first and last frames, and those recorded that are gone by the last.
    A car that entered and left between two recorded frames is not in the recording: the summary's counts
    (``fleet``) are the run's own."""
    cf = rec.car_frames
    last = cf.id[cf.rows_of_frame(cf.n_frames - 1)] if cf.n_frames else cf.id[:0]
    first = cf.id[cf.rows_of_frame(0)] if cf.n_frames else cf.id[:0]
    return {"ids": int(cf.ids.size), "car_frames": len(cf), "on_road_at_first_frame": int(first.size),
            "on_road_at_last_frame": int(last.size), "gone_by_last_frame": int(cf.ids.size - np.unique(last).size),
            "unnamed_car_frames": cf.unnamed}


def _detectors_from_recording(path) -> dict:
    """Each detector's closed intervals as recorded (``metrics/detectors/<name>/<measure>``), when the recording
    holds no summary (a run cut short): per measure the mean over the recorded intervals."""
    from sandbox.io import layout as L
    from sandbox.io.rrd import RrdStore, arrow_column

    try:
        tb = RrdStore(path).table(L.TICK, L.metric("detectors").subtree)
    except Exception:  # noqa: BLE001 - no such series (an older or cut recording)
        return {}
    out: dict = {}
    prefix = L.metric("detectors").query + "/"
    for name in tb.column_names:
        if not (name.startswith(prefix) and name.endswith(":Scalars:scalars")):
            continue
        det, measure = name[len(prefix):].split(":", 1)[0].rsplit("/", 1)
        vals = [v[0] for v in (arrow_column(tb, name).to_pylist()) if v]
        d = out.setdefault(det, {"source": "recorded intervals (no run summary)"})
        d[measure] = float(np.mean(vals)) if vals else None
        d["intervals"] = max(d.get("intervals", 0), len(vals))
    return out


def _detectors(rec) -> dict:
    """Each detector's whole-run figures: the run summary's (stored in the recording), else the recorded
    interval series'."""
    dets = (rec.summary or {}).get("detectors")
    if isinstance(dets, dict):
        out = {}
        for name, d in dets.items():
            row = {"kind": d.get("kind"), **{k: d[k] for k in _DETECTOR_MEASURES if k in d}}
            row.update({k: d[k] for k in ("y_m", "from_y_m", "to_y_m", "interval_s") if k in d})
            row["intervals"] = len(d.get("intervals") or ())
            row["source"] = "run summary"
            out[name] = row
        return out
    return _detectors_from_recording(rec.path) if rec.path.is_file() else {}


def detector_lines(detectors: dict) -> list[str]:
    """One line per detector: count (loops), flow, mean speed, density (sections), over how many intervals."""
    lines = []
    for name, d in detectors.items():
        if d.get("flow_veh_per_h") is None:
            lines.append(f"  {name} ({d.get('kind') or 'detector'}): no samples")
            continue
        parts = [f"flow {d['flow_veh_per_h']:.0f} veh/h"]
        if d.get("count") is not None:
            parts.insert(0, f"{d['count']:.0f} cars")
        if d.get("mean_speed_mps") is not None:
            parts.append(f"mean speed {d['mean_speed_mps']:.3g} m/s")
        if d.get("density_veh_per_km") is not None:
            parts.append(f"density {d['density_veh_per_km']:.3g} veh/km")
        if d.get("occupancy") is not None:
            parts.append(f"occupancy {d['occupancy']:.3g}")
        where = (f" at y = {d['y_m']:g} m" if d.get("y_m") is not None else
                 f" y = {d['from_y_m']:g}..{d['to_y_m']:g} m" if d.get("from_y_m") is not None else "")
        lines.append(f"  {name} ({d.get('kind') or 'detector'}{where}): " + ", ".join(parts)
                     + f" over {d.get('intervals', 0)} interval(s)"
                     + ("" if d.get("source") == "run summary" else f" [{d.get('source')}]"))
    return lines


def report(rec, max_events: int = 10) -> dict:
    """The inspect report of a :class:`sandbox.io.readback.Recording` as plain data."""
    from sandbox.io.readback import final_errors, recorded_overrides

    props = rec.properties
    contacts = [e for e in rec.events if _CONTACT.match(e.text)]
    kinds = Counter(_CONTACT.match(e.text).group(1) for e in contacts)
    switch_events = Counter(_SWITCH.match(e.text).group(1).lower() for e in rec.events if _SWITCH.match(e.text))
    levels = Counter(e.level for e in rec.events)
    assumption_events = [e for e in rec.events if _ASSUMPTION.match(e.text)]
    summary = rec.summary or {}
    analysis = summary.get("analysis") if isinstance(summary.get("analysis"), dict) else None
    out = {
        "recording": str(rec.path),
        "bytes": rec.bytes_total,
        "complete": rec.complete,
        "problems": list(rec.problems),
        "recording_id": rec.recording_id,
        "scenario": props.get("scenario"),
        "source": props.get("source"),
        "seed": int(props["seed"]) if props.get("seed", "").lstrip("-").isdigit() else props.get("seed"),
        "overrides": recorded_overrides(props),
        "laneless_version": props.get("laneless_version"),
        "rerun_sdk_version": props.get("rerun_sdk_version"),
        "command": props.get("command"),
        "created_utc": props.get("created_utc"),
        "status": summary.get("status", "unknown (no run summary in the recording)"),
        "duration_s": rec.duration_s,
        "frames": rec.n_frames,
        "first_tick": int(rec.tick[0]) if rec.n_frames else None,
        "last_tick": int(rec.tick[-1]) if rec.n_frames else None,
        "cars": rec.n_cars,
        "levels_final": _levels_final(rec),
        "collisions": {
            "count": len(contacts),
            "by_kind": {k: kinds.get(k, 0) for k in ("car_car", "car_wall", "car_obstacle")},
            "events": [{"tick": e.tick, "t_s": e.t_s, "text": e.text} for e in contacts[:max_events]],
        },
        "events": {"count": len(rec.events), "by_level": dict(levels),
                   "assumptions": {"count": len(assumption_events),
                                   "events": [{"tick": e.tick, "t_s": e.t_s, "text": e.text}
                                              for e in assumption_events[:max_events]]}},
        # name -> {first_t_s, episodes, detail, and (when the run gives them) ticks, cars, spans};
        # None when the summary holds no theory analysis (--no-theory, or no summary).
        "assumptions_failed": None if analysis is None else dict(analysis.get("assumptions_failed") or {}),
        "graph_switches": {
            "recorded_changes": {a: len(v) for a, v in rec.graph_changes.items()},
            "recorded_change_ticks": {a: v[:20] for a, v in rec.graph_changes.items()},
            "switch_events": {a: switch_events.get(a, 0) for a in ("y", "x")},
            "per_tick_from_summary": summary.get("switches"),
        },
    }
    dets = _detectors(rec)
    if dets:
        out["detectors"] = dets
    if summary.get("demand"):
        out["demand"] = summary["demand"]
    if rec.fleet_changes or summary.get("fleet"):  # an open road: no one platoon to measure against
        recorded = fleet_from_recording(rec)
        fleet = dict(summary.get("fleet") or {})
        if fleet:
            fleet["source"] = "run summary"
        else:  # a run cut short: what its frames show (cars between two frames missed)
            fleet = {"entered": recorded["ids"], "left": recorded["gone_by_last_frame"],
                     "on_road_at_end": recorded["on_road_at_last_frame"],
                     "source": "recorded frames (no run summary: a car that entered and left between two "
                               "recorded frames is missed)"}
        fleet["recorded"] = recorded
        out["fleet"] = fleet
        if rec.n_frames:
            out["theory_final"] = {"t_s": rec.duration_s, "not_computed": "the fleet changes (open road)"}
    elif rec.n_frames:
        th = final_errors(rec)
        out["theory_final"] = {"t_s": rec.duration_s, **th.as_dict()}
        if summary.get("theory"):
            out["theory_summary"] = summary["theory"]
    return out


def _levels_final(rec) -> int:
    """The largest level at the last frame (from the long read on an open road: no wide matrix built)."""
    if not rec.n_frames or not rec.n_cars:
        return 0
    if rec.fleet_changes:
        cf = rec.car_frames
        last = cf.level[cf.rows_of_frame(cf.n_frames - 1)]
        return int(last.max()) if last.size else 0
    return int(rec.levels[-1].max())


def _fmt_errors(d: dict) -> str:
    def m(key: str, unit: str) -> str:  # None (NaN in the summary): not computed, as on an open road
        v = d.get(key)
        return "not computed" if v is None or v != v else f"{v:.3g} {unit}"

    return (f"level gap {m('max_level_gap_error_m', 'm')}, lateral {m('max_lateral_error_m', 'm')}, "
            f"speed {m('max_speed_error_mps', 'm/s')}, same-level spread {m('max_same_level_spread_m', 'm')}")


def run(args) -> int:
    from sandbox.cli import pandas_hidden
    from sandbox.io.readback import RecordingError, read_recording

    try:
        with pandas_hidden():  # (rerun's reader would import pandas: ~0.3 s a read never uses)
            rec = read_recording(args.recording)
    except RecordingError as exc:
        raise InputError(str(exc)) from None
    r = report(rec, args.events)
    if args.json:
        print(json.dumps(json_safe(r), indent=2))
        return EXIT_OK
    state = "complete" if r["complete"] else "INCOMPLETE"
    print(f"{r['recording']}: {r['bytes'] / 1e6:.2f} MB, {state}")
    for p in r["problems"]:
        print(f"  incomplete: {p}")
    print(f"scenario: {r['scenario']} ({r['source'] or 'built in code'}), seed {r['seed']}, "
          f"overrides {r['overrides'] or 'none'}")
    print(f"  written by laneless {r['laneless_version']} with rerun-sdk {r['rerun_sdk_version']} "
          f"at {r['created_utc']}; recording id {r['recording_id']}")
    print(f"  command: {r['command']}")
    print(f"run: {r['status']}")
    fleet = r.get("fleet")
    if fleet:  # an open road: the fleet changed during the run
        exit_ = f", exit at y = {fleet['exit_y_m']:g} m" if fleet.get("exit_y_m") is not None else ""
        rc = fleet["recorded"]
        print(f"fleet: {fleet['entered']} entered, {fleet['left']} left, {fleet['on_road_at_end']} on the road at "
              f"the end (open road{exit_}; {fleet['source']})")
        print(f"  recorded: {rc['ids']} car ids, {rc['car_frames']} car-frames, {rc['on_road_at_last_frame']} on "
              "the road at the last frame" + (f"; {rc['unnamed_car_frames']} car-frames without their ids (the "
                                              "file was cut before they reached it)" if rc["unnamed_car_frames"]
                                              else ""))
        for d in r.get("demand", ()):
            print(f"  demand[{d['source']}]: {d['demanded']} demanded, {d['inserted']} inserted, "
                  f"{d['waiting']} waiting, longest wait {d['max_wait_s']:.3g} s")
    if r.get("detectors"):
        print(f"detectors: {len(r['detectors'])}")
        for line in detector_lines(r["detectors"]):
            print(line)
    if r["frames"]:
        print(f"recorded: {r['duration_s']:g} s simulated, {r['frames']} frames (ticks {r['first_tick']}.."
              f"{r['last_tick']}), {r['cars']} cars, {r['levels_final']} levels at the end")
    else:
        print(f"recorded: no frames, {r['cars']} cars")
    c = r["collisions"]
    print(f"collisions: {c['count']} (car-car {c['by_kind']['car_car']}, car-wall {c['by_kind']['car_wall']}, "
          f"car-obstacle {c['by_kind']['car_obstacle']})")
    for e in c["events"]:
        print(f"  t = {e['t_s']:g} s (tick {e['tick']}): {e['text']}")
    if c["count"] > len(c["events"]):
        print(f"  ... {c['count'] - len(c['events'])} more")
    ev = r["events"]
    print(f"events: {ev['count']} logged" + (f" ({', '.join(f'{k} {v}' for k, v in sorted(ev['by_level'].items()))})"
                                            if ev["by_level"] else ""))
    ae = ev["assumptions"]
    for e in ae["events"]:
        print(f"  t = {e['t_s']:g} s (tick {e['tick']}): {e['text']}")
    if ae["count"] > len(ae["events"]):
        print(f"  ... {ae['count'] - len(ae['events'])} more assumption events")
    failed = r["assumptions_failed"]
    if failed is None:
        print("assumptions failed: unknown (the run summary holds no theory analysis)")
    else:
        print(f"assumptions failed during the run: {len(failed) or 'none'}")
        for line in assumption_lines(failed):
            print(line)
    g = r["graph_switches"]
    line = (f"graph switches: edge-set changes between recorded frames Y {g['recorded_changes'].get('y', 0)}, "
            f"X {g['recorded_changes'].get('x', 0)}; switch events Y {g['switch_events']['y']}, "
            f"X {g['switch_events']['x']}")
    if g["per_tick_from_summary"]:
        line += f"; per tick (run summary) Y {g['per_tick_from_summary'].get('y')}, X {g['per_tick_from_summary'].get('x')}"
    print(line)
    if fleet and "theory_final" in r:
        print("final theory errors: not computed: the fleet changes (open road)")
        if "theory_summary" in r:
            print(f"  run summary: {_fmt_errors(r['theory_summary'])}")
    elif "theory_final" in r:
        th = r["theory_final"]
        print(f"final theory errors at t = {th['t_s']:g} s, recomputed from the recorded state "
              f"(level gap g_y/W = {th['level_gap_m']:.4g} m):")
        print(f"  {_fmt_errors(th)}")
        if "theory_summary" in r:
            print(f"  run summary: {_fmt_errors(r['theory_summary'])}")
    return EXIT_OK
