"""Compare two longitudinal laws on one scenario: the paper's consensus law and IDM, side by side.

Usage (from the repository, with the figures extra installed)::

    python examples/compare_laws.py                              # quick_convoy, 60 s
    python examples/compare_laws.py paper_steady --duration 600 --out recordings/compare

For each law it runs the scenario through the Python API (:mod:`sandbox.run.api`: the same loader,
assembly and tick as ``laneless run``), samples the state every tick, and writes

* ``<out>/<scenario>_laws.png``: per law, the spacing error of each level against the law's own
  equilibrium spacing (consensus: g_y/W; IDM: s_e + car length at the leader's speed), the speed
  error against the leader, and the closest gap between consecutive levels (bumper to bumper);
* ``<out>/<scenario>_laws.csv`` and the same table on stdout: spacing error, speed error, contacts and
  closest body gap (the contact guard's) per law, at the end and at their worst.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

import sandbox
from sandbox.model.idm import idm_linear_stability

LAWS = ("consensus", "idm")


def level_gaps(y: np.ndarray, levels: np.ndarray, leader_y: float) -> np.ndarray:
    """Gap from the leader to level 1 and between consecutive levels (mean y of a level's cars) [m]."""
    n_lv = int(levels.max())
    mean = np.bincount(levels, weights=y, minlength=n_lv + 1)[1:] / np.maximum(np.bincount(levels)[1:], 1)
    return np.concatenate(([leader_y], mean[:-1])) - mean


def trace(scn, law: str) -> dict:
    run = sandbox.Run(scn, law_y=law)
    spacing = (scn.laws.y.g_m / scn.laws.W if law == "consensus"
               else idm_linear_stability(scn.leader.speed_mps, dict(run.scenario.laws.y.params),
                                         scn.car.length_m).spacing_m)
    t, gap_err, speed_err, closest = [], [], [], []
    while run.step():
        st = run.state
        levels = st.levels  # the sensed levels of this tick (A4)
        t.append(st.t_s)
        gaps = level_gaps(st.y_m, levels, st.leader_y_m)
        gap_err.append(np.max(np.abs(gaps - spacing)))
        speed_err.append(np.max(np.abs(st.vy_mps - st.leader_vy_mps)))
        closest.append(float(np.min(gaps[1:])) - scn.car.length_m if gaps.size > 1 else np.nan)
    s = run.summary()
    return {"law": law, "t": np.array(t), "gap": np.array(gap_err), "speed": np.array(speed_err),
            "closest": np.array(closest), "spacing_m": spacing, "summary": s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="quick_convoy")
    ap.add_argument("--duration", type=float, default=None, help="time.duration_s override [s]")
    ap.add_argument("--out", default="recordings/compare_laws")
    args = ap.parse_args()
    overrides = [f"time.duration_s={args.duration}"] if args.duration else []
    scn = sandbox.load_scenario(args.scenario, overrides)
    runs = [trace(scn, law) for law in LAWS]

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for r in runs:
        s = r["summary"]
        rows.append({"scenario": scn.name, "law": r["law"], "target_spacing_m": round(r["spacing_m"], 4),
                     "spacing_error_end_m": float(r["gap"][-1]), "spacing_error_peak_m": float(r["gap"].max()),
                     "speed_error_end_mps": float(r["speed"][-1]), "speed_error_peak_mps": float(r["speed"].max()),
                     "contacts": sum(s["collisions"].values()), "min_gap_m": s["contacts"].get("min_gap_m"),
                     "status": s["status"]})
    with open(out / f"{scn.name}_laws.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for row in rows:
        print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for r in runs:
        axes[0].semilogy(r["t"], np.maximum(r["gap"], 1e-12), label=f"{r['law']} (target {r['spacing_m']:.3g} m)")
        axes[1].semilogy(r["t"], np.maximum(r["speed"], 1e-12), label=r["law"])
        axes[2].plot(r["t"], r["closest"], label=r["law"])
    axes[0].set_ylabel("spacing error [m]")
    axes[1].set_ylabel("speed error [m/s]")
    axes[2].set_ylabel("closest level-to-level gap,\nbumper to bumper [m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{scn.name}: consensus (eq. (2)) vs IDM on the same scenario")
    fig.tight_layout()
    png = out / f"{scn.name}_laws.png"
    fig.savefig(png, dpi=110)
    print(f"figure: {png}\ntable: {out / f'{scn.name}_laws.csv'}")


if __name__ == "__main__":
    main()
