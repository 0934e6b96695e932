"""The platoon against SUMO: 1,000 IDM followers in single file behind a leader at 10 m/s, 100 s at dt 0.1 s.

Usage::

    python benchmarks/sumo_platoon.py                 # laneless run (default, --no-record), SUMO if installed
    python benchmarks/sumo_platoon.py --repeat 5      # interleaved repeats; the figures are medians
    python benchmarks/sumo_platoon.py --json

The platoon (issue 26): IDM with v0 15 m/s, T 1 s, s0 2 m, a 1 m/s^2, b 1.5 m/s^2, delta 4, cars 4.5 m
long, every follower at the IDM equilibrium gap s_e(10) = (s0 + 10 T) / sqrt(1 - (10/15)^4) = 13.3958 m
behind the car ahead (17.8958 m centre to centre), the leader at 10 m/s. The project runs it as a
scenario of one car a level (``laws.y.model: idm``; the fictitious leader is the platoon's leader),
through ``laneless run`` in a process of its own: by default (a rerun recording every 10th tick), then
with ``--no-record``. SUMO (``pip install 'laneless-sandbox[sumo]'``, the ``eclipse-sumo`` package) runs
the same platoon on one straight lane (``carFollowModel="IDM"``, the same parameters, speedDev 0, no GUI,
no output), and once more with the floating car data of its last step, for the physics agreement: the
largest difference in bumper gap and in speed over the 1,000 followers at t = 100 s. Without SUMO the
script says so and prints the project's figures alone.

Figures: car-steps/s in the simulation loop (the project: the summary's ``performance.car_steps_per_s``;
SUMO: its own "UPS", vehicle updates per second of its loop) and over the whole process (cars x ticks
over the process's wall time, start-up included). This machine is shared: interleave repeats and read
the medians.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from startup import laneless, run_env

ROOT = Path(__file__).resolve().parents[1]

N_FOLLOWERS = 1000
V_LEADER = 10.0
LENGTH_M = 4.5
DT_S = 0.1
DURATION_S = 100.0
IDM = {"v0": 15.0, "T": 1.0, "s0": 2.0, "a": 1.0, "b": 1.5, "delta": 4.0}


def equilibrium_gap_m(v: float = V_LEADER, p: dict = IDM) -> float:
    """IDM's equilibrium bumper gap at speed ``v``: (s0 + v T) / sqrt(1 - (v/v0)^delta)."""
    return (p["s0"] + v * p["T"]) / math.sqrt(1.0 - (v / p["v0"]) ** p["delta"])


def scenario_text(n: int = N_FOLLOWERS, duration_s: float = DURATION_S) -> str:
    """The platoon as a laneless scenario: one car a level, IDM on Y, each car sensing only the one ahead."""
    spacing = equilibrium_gap_m() + LENGTH_M
    params = ", ".join(f"{k}: {v:g}" for k, v in IDM.items())
    return f"""name: sumo_platoon
description: The platoon of issue 26 (benchmarks/sumo_platoon.py), {n} IDM followers at the equilibrium gap.
seed: 1
time: {{dt_s: {DT_S}, substeps: 1, duration_s: {duration_s:g}, record_every: 10}}
road: {{width_m: 4, boundary: left}}
car: {{length_m: {LENGTH_M}, width_m: 1.8, mass_kg: 1200}}
leader: {{speed_mps: {V_LEADER}}}
sensing:
  # the car ahead ({spacing:.2f} m) is in range, the one two ahead ({2 * spacing:.2f} m) is not
  y: {{cone_deg: 60, range_m: {1.5 * spacing:.3f}}}
  x: {{cone_deg: 180, range_m: 3}}
laws:
  W: 1.0
  y: {{model: idm, b: 1.2, k: 0.4, g_m: {spacing!r}, params: {{{params}}}}}
  x: {{b: 1.2, k: 0.4, g_m: 2}}
formation: {{levels: {n}, per_level: 1, x_f: [1], jitter_m: 0, jitter_mps: 0}}
"""


def run_laneless(scenario: Path, tmp: Path, *extra: str) -> dict:
    """One ``laneless run`` in its own process: loop and whole-process car-steps/s, the final gaps and speeds."""
    summ = tmp / "summary.json"
    cmd = [*laneless(), "run", str(scenario), "--out", str(tmp / "platoon.rrd"), "--summary", str(summ), *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=run_env()[0])  # (bytecode cached)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"laneless run failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    s = json.loads(summ.read_text())
    cars = s["final"]["cars"]
    steps = len(cars) * s["ticks"]
    y = sorted(((c["y_m"], c.get("vy_mps")) for c in cars), reverse=True)
    return {"loop_car_steps_per_s": s["performance"]["car_steps_per_s"], "process_s": wall,
            "process_car_steps_per_s": steps / wall, "loop_s": s["performance"]["wall_s"],
            "positions_m": [p for p, _ in y], "speeds_mps": [v for _, v in y],
            "leader_y_m": s["final"].get("leader", {}).get("y_m")}


def sumo_binaries() -> tuple[str, str] | None:
    """``sumo`` and ``netconvert`` from the eclipse-sumo package (or PATH), or None."""
    try:
        import sumo  # eclipse-sumo: the binaries under sumo.SUMO_HOME/bin

        home = Path(sumo.SUMO_HOME) / "bin"
        if (home / "sumo").exists() and (home / "netconvert").exists():
            return str(home / "sumo"), str(home / "netconvert")
    except ImportError:
        pass
    s, n = shutil.which("sumo"), shutil.which("netconvert")
    return (s, n) if s and n else None


def sumo_files(tmp: Path, netconvert: str, n: int = N_FOLLOWERS) -> tuple[Path, Path]:
    """The straight one-lane road and the platoon as SUMO's network and route files."""
    spacing = equilibrium_gap_m() + LENGTH_M
    front = n * spacing + 100.0
    length = front + V_LEADER * DURATION_S + 500.0
    (tmp / "road.nod.xml").write_text(
        f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{length:.1f}" y="0"/></nodes>\n')
    (tmp / "road.edg.xml").write_text('<edges><edge id="road" from="a" to="b" numLanes="1" speed="50"/></edges>\n')
    net = tmp / "road.net.xml"
    subprocess.run([netconvert, "-n", str(tmp / "road.nod.xml"), "-e", str(tmp / "road.edg.xml"), "-o", str(net),
                    "--no-warnings"], check=True, capture_output=True)
    common = (f'carFollowModel="IDM" accel="{IDM["a"]}" decel="{IDM["b"]}" tau="{IDM["T"]}" minGap="{IDM["s0"]}" '
              f'delta="{IDM["delta"]}" length="{LENGTH_M}" speedFactor="1" speedDev="0" sigma="0"')
    lines = ["<routes>",
             f'  <vType id="leader" maxSpeed="{V_LEADER}" {common}/>',
             f'  <vType id="follower" maxSpeed="{IDM["v0"]}" {common}/>',
             '  <route id="r" edges="road"/>']
    for i in range(n + 1):
        pos = front - i * spacing  # SUMO's pos is the front bumper; the gaps are the same as centre to centre
        lines.append(f'  <vehicle id="v{i}" type="{"leader" if i == 0 else "follower"}" route="r" depart="0" '
                     f'departPos="{pos:.6f}" departSpeed="{V_LEADER}" departLane="0"/>')
    lines.append("</routes>")
    routes = tmp / "platoon.rou.xml"
    routes.write_text("\n".join(lines) + "\n")
    return net, routes


def run_sumo(sumo: str, net: Path, routes: Path, tmp: Path, fcd: bool = False) -> dict:
    """SUMO on the platoon: no GUI, no output (or, ``fcd``, the floating car data every 100 s)."""
    cmd = [sumo, "-n", str(net), "-r", str(routes), "--step-length", str(DT_S), "--begin", "0",
           "--end", f"{DURATION_S:g}", "--no-step-log", "--no-warnings", "--duration-log.statistics",
           "--seed", "1"]
    if fcd:
        cmd += ["--fcd-output", str(tmp / "fcd.xml"), "--device.fcd.period", f"{DURATION_S:g}", "--precision", "6"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"sumo failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    text = proc.stdout + proc.stderr
    ups = re.search(r"UPS:\s*([\d.]+)", text)
    dur = re.search(r"Duration:\s*([\d.]+)\s*s", text)
    inserted = re.search(r"Inserted:\s*(\d+)", text)
    steps = (N_FOLLOWERS + 1) * round(DURATION_S / DT_S)
    out = {"loop_car_steps_per_s": float(ups.group(1)) if ups else None, "process_s": wall,
           "process_car_steps_per_s": steps / wall, "loop_s": float(dur.group(1)) if dur else None,
           "inserted": int(inserted.group(1)) if inserted else None}
    if fcd:
        last = None
        for _, el in ET.iterparse(tmp / "fcd.xml"):
            if el.tag == "timestep":
                last = [(float(v.get("pos")), float(v.get("speed"))) for v in el.iter("vehicle")]
        last.sort(reverse=True)
        out["positions_m"] = [p for p, _ in last]
        out["speeds_mps"] = [v for _, v in last]
    return out


def agreement(ours: dict, theirs: dict) -> dict:
    """Largest differences over the followers at the end: bumper gap to the car ahead, speed."""
    def gaps(pos):
        return [a - b - LENGTH_M for a, b in zip(pos[:-1], pos[1:])]

    # laneless: the followers only (the leader is a node); SUMO: the leader is its first vehicle.
    g_ours = gaps([ours["leader_y_m"], *ours["positions_m"]]) if ours.get("leader_y_m") is not None \
        else [math.nan, *gaps(ours["positions_m"])]
    g_theirs = gaps(theirs["positions_m"])
    v_theirs = theirs["speeds_mps"][1:]
    dg = [abs(a - b) for a, b in zip(g_ours, g_theirs) if math.isfinite(a)]
    dv = [abs(a - b) for a, b in zip(ours["speeds_mps"], v_theirs)]
    return {"max_gap_diff_m": max(dg), "max_speed_diff_mps": max(dv), "followers": len(dv),
            "gap_ours_m": [min(g_ours[1:]), max(g_ours[1:])], "gap_sumo_m": [min(g_theirs[1:]), max(g_theirs[1:])]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats (medians are printed)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    bins = sumo_binaries()
    rows: dict[str, list[dict]] = {"default": [], "no_record": [], "sumo": []}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        scn = tmp / "sumo_platoon.yaml"
        scn.write_text(scenario_text())
        net = routes = None
        if bins is not None:
            net, routes = sumo_files(tmp, bins[1])
        for _ in range(max(1, args.repeat)):
            rows["default"].append(run_laneless(scn, tmp))
            rows["no_record"].append(run_laneless(scn, tmp, "--no-record"))
            if bins is not None:
                rows["sumo"].append(run_sumo(bins[0], net, routes, tmp))
        agree = None
        if bins is not None:
            agree = agreement(rows["default"][-1], run_sumo(bins[0], net, routes, tmp, fcd=True))
    med = {k: {f: statistics.median(r[f] for r in v) for f in ("loop_car_steps_per_s", "process_s",
                                                                "process_car_steps_per_s") if v and v[0][f] is not None}
           for k, v in rows.items() if v}
    result = {"followers": N_FOLLOWERS, "duration_s": DURATION_S, "dt_s": DT_S, "equilibrium_gap_m":
              equilibrium_gap_m(), "repeat": max(1, args.repeat), "median": med, "agreement": agree,
              "sumo": "installed" if bins else "not installed"}
    if bins is not None and "sumo" in med:
        result["default_over_sumo_loop"] = med["default"]["loop_car_steps_per_s"] / med["sumo"]["loop_car_steps_per_s"]
        result["default_over_sumo_process"] = med["default"]["process_car_steps_per_s"] / \
            med["sumo"]["process_car_steps_per_s"]
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"platoon: {N_FOLLOWERS} IDM followers at s_e(10) = {equilibrium_gap_m():.4f} m, {DURATION_S:g} s at dt "
          f"{DT_S:g} s; medians of {result['repeat']} interleaved runs (uptime: {os.getloadavg()[0]:.2f} load)")
    print(f"{'run':>22} {'loop car-steps/s':>17} {'process s':>10} {'process car-steps/s':>20}")
    names = {"default": "laneless run", "no_record": "laneless --no-record", "sumo": "sumo"}
    for k, m in med.items():
        loop = m.get("loop_car_steps_per_s")
        print(f"{names[k]:>22} {loop:>17,.0f} {m['process_s']:>10.2f} {m['process_car_steps_per_s']:>20,.0f}")
    if bins is None:
        print("SUMO is not installed (pip install 'laneless-sandbox[sumo]', the eclipse-sumo package): "
              "the project's figures alone")
    else:
        print(f"default laneless run / SUMO: x{result['default_over_sumo_loop']:.2f} in the loop, "
              f"x{result['default_over_sumo_process']:.2f} over the whole process")
        print(f"physics agreement at t = {DURATION_S:g} s over {agree['followers']} followers: gaps within "
              f"{agree['max_gap_diff_m']:.3g} m, speeds within {agree['max_speed_diff_mps']:.3g} m/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
