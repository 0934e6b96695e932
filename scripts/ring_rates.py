"""Measured against predicted growth rates of a perturbation on a ring road (issue 23, docs/rings.md).

Long runs, not tests (about 2 minutes on one core)::

    .venv/bin/python scripts/ring_rates.py            # everything
    .venv/bin/python scripts/ring_rates.py --quick    # the b 1.2, k 0.4 rings and the IDM rings only

Consensus law (eq. (2) as written) on single-file rings of N cars, g_y/W = length/N: the prediction is the
slowest mode of the per-tick map the sandbox integrates (:func:`sandbox.model.discrete.discrete_stability`)
over the ring's Laplacian eigenvalues mu_j = W (1 - exp(-2 pi i j / N)), j != 0 (mu_0 = 0 is the common
motion), beside the continuous rate; the measurement is the summary's ``ring.spacing_rate_per_s``: the
slope of log RMS arc-gap error over the run's second half. The runs start from the ring's j = 1 mode
(the per-tick map's eigenvector of its slowest mode, positions and speeds), so the slowest mode is the one excited.

IDM on Sugiyama's ring: the linearisation at the ring's equilibrium (Wilson and Ward's partials,
:func:`sandbox.model.idm.idm_partials`) at every discrete wave number theta_j = 2 pi j / N:
``lambda^2 - lambda (f_Dv (e^{i theta} - 1) + f_v) - f_s (e^{i theta} - 1) = 0``; measured from a run
with a tiny perturbation (linear regime) the same way.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sandbox.io.scenario import load_scenario
from sandbox.model.discrete import discrete_stability, tick_map
from sandbox.model.idm import equilibrium_gap_m, idm_params, idm_partials
from sandbox.run.ring_observer import RingObserver
from sandbox.run.tick import simulate

ROOT = Path(__file__).resolve().parents[1]


def ring_mus(n: int, W: float = 1.0) -> np.ndarray:
    """The ring's Laplacian eigenvalues but mu_0."""
    return W * (1 - np.exp(-2j * np.pi * np.arange(1, n) / n))


def consensus_prediction(n: int, b: float, k: float, dt_s: float, W: float = 1.0) -> tuple[float, float]:
    """(per-tick, continuous) slowest rate [1/s]."""
    st = discrete_stability(ring_mus(n, W), b, k, dt_s, 1)
    return st.rate_per_s, st.continuous_rate_per_s


def consensus_ring_yaml(n: int, b: float, k: float, dt_s: float, duration_s: float, spacing_m: float = 10.0,
                        amplitude_m: float = 0.3, speed_mps: float = 10.0) -> str:
    # The slowest mode's eigenvector: y_i = Re(A e_y e^{i theta i}), v_i = Re(A e_v e^{i theta i}), car i following
    # car i + 1, mu = W (1 - e^{i theta}).
    # The mode j whose per-tick rate is the largest (not always j = 1: the held command's discretisation).
    j = 1 + int(np.argmax([discrete_stability([m], b, k, dt_s, 1).rate_per_s for m in ring_mus(n)]))
    theta = 2 * math.pi * j / n
    mu = 1 - np.exp(1j * theta)
    # The per-tick map's eigenvector of its largest eigenvalue (the continuous one differs at dt 0.05 s).
    w, vec = np.linalg.eig(tick_map(mu, b, k, dt_s, 1))
    e_y, e_v = vec[:, int(np.argmax(np.abs(w)))]
    cars = []
    for i in range(n):
        z = amplitude_m * np.exp(1j * theta * i) / e_y
        y = i * spacing_m + (z * e_y).real + 5.0
        v = speed_mps + (z * e_v).real
        cars.append(f"  - {{id: {i + 1}, x_m: 1.5, y_m: {y:.12g}, vx_mps: 0, vy_mps: {v:.12g}, x_f: 1}}")
    return "\n".join([
        f"name: consensus_ring_rate_{n}", "seed: 1",
        f"time: {{dt_s: {dt_s}, substeps: 1, duration_s: {duration_s}, record_every: 100}}",
        f"road: {{shape: ring, length_m: {n * spacing_m}, width_m: 3.0}}",
        "car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}", f"leader: {{speed_mps: {speed_mps}}}",
        "sensing:", f"  y: {{cone_deg: 60, range_m: {1.5 * spacing_m}}}", "  x: {cone_deg: 180, range_m: 4}",
        "  level_tol_m: 0.5", "laws:", "  W: 1.0", f"  y: {{b: {b}, k: {k}, g_m: {spacing_m}}}",
        "  x: {b: 1.2, k: 0.36, g_m: 1.5}", "cars:", *cars, ""])


def measured_rate(text: str | None = None, path: Path | None = None, overrides: tuple = ()) -> dict:
    if text is not None:
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
            f.write(text)
        path = Path(f.name)
        try:
            scn = load_scenario(path, list(overrides))
        finally:
            path.unlink()
    else:
        scn = load_scenario(path, list(overrides))
    ob = RingObserver(scn)
    out = simulate(scn, observers=[ob])
    ring = ob.summary()["ring"]
    ring["status"], ring["contacts"] = out.status, sum(out.collisions.values())
    return ring


class IDMRing(NamedTuple):
    v_e_mps: float
    """The ring's equilibrium speed."""
    continuous_per_s: float
    """Largest Re(lambda) over j != 0."""
    tick_per_s: float
    """Largest log|z| / dt of the per-tick map (command held over dt, one explicit step)."""
    j: int
    e_y: complex
    e_v: complex
    """The per-tick map's eigenvector of that mode (position, speed)."""


def idm_ring(params: dict, n: int, length_m: float, car_length_m: float, dt_s: float) -> IDMRing:
    """IDM's linearisation on the ring at every discrete wave number, continuous and per tick."""
    p = idm_params(params)
    s = length_m / n - car_length_m
    lo, hi = 0.0, p["v0"] * (1 - 1e-12)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if equilibrium_gap_m(mid, p) < s else (lo, mid)
    fs, fdv, fv = idm_partials(s, lo, p)
    cont, best = -math.inf, (-math.inf, 0, 1.0, 0.0)
    for j in range(1, n):
        e = np.exp(2j * np.pi * j / n) - 1
        cont = max(cont, float(np.roots([1, -(fdv * e + fv), -fs * e]).real.max()))
        w, vec = np.linalg.eig(np.array([[1, dt_s], [dt_s * fs * e, 1 + dt_s * (fdv * e + fv)]]))
        i = int(np.argmax(np.abs(w)))
        rate = math.log(abs(w[i])) / dt_s
        if rate > best[0]:
            best = (rate, j, vec[0, i], vec[1, i])
    return IDMRing(lo, cont, *best)


def idm_mode_yaml(path: Path, ring: IDMRing, n: int, length_m: float, duration_s: float,
                  amplitude_m: float = 0.01) -> str:
    """The scenario of ``path`` with its formation replaced by cars on the slowest mode's eigenvector."""
    theta = 2 * math.pi * ring.j / n
    cars = ["cars:"]
    for i in range(n):
        z = amplitude_m * np.exp(1j * theta * i) / ring.e_y
        y = i * length_m / n + 2.5 + (z * ring.e_y).real
        v = ring.v_e_mps + (z * ring.e_v).real
        cars.append(f"  - {{id: {i + 1}, x_m: 1.5, y_m: {y:.12g}, vx_mps: 0, vy_mps: {v:.12g}, x_f: 1}}")
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith(("formation:", "expect:", "  "))
             or ln.startswith(("  y:", "  x:", "  W:", "  level_tol_m", "      params", "  # b, k"))]
    lines = [ln.replace("duration_s: 300", f"duration_s: {duration_s:g}") for ln in lines]
    return "\n".join(lines + cars + [""])


def _row(name: str, predicted: float, measured: float, extra: str = "") -> None:
    err = abs(measured / predicted - 1) * 100 if predicted else math.nan
    print(f"{name:<34} predicted {predicted:+.4e}  measured {measured:+.4e}  ({err:.1f} %){extra}")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="leave out the paper's gains (45 and 70 cars)")
    args = ap.parse_args(argv)
    print("consensus law on a ring, b 1.2, k 0.4, W 1, dt 0.05 s (cot(pi/N) < b sqrt(2W/k) at N <= 8):")
    for n in (8, 9):
        # From the slowest mode, 5 cm: at 9 cars a 0.3 m start grows to gaps 7 m short by 100 s, where a car sees
        # two cars ahead within 15 m and the graph (hence the law) changes. The shipped rings start from a seeded
        # jitter (every mode, 0.1 m): the slowest mode dominates the second half.
        tick, cont = consensus_prediction(n, 1.2, 0.4, 0.05)
        r = measured_rate(text=consensus_ring_yaml(n, 1.2, 0.4, 0.05, 100.0, amplitude_m=0.05))
        _row(f"  N = {n} (per tick; continuous {cont:+.4f})", tick, r["spacing_rate_per_s"],
             f"  contacts {r['contacts']}")
        shipped = measured_rate(path=ROOT / "scenarios" / f"consensus_ring_{n}.yaml")
        _row(f"  scenarios/consensus_ring_{n}.yaml", tick, shipped["spacing_rate_per_s"],
             f"  contacts {shipped['contacts']}")
    if not args.quick:
        print("consensus law on a ring, the paper's gains b 0.4, k 0.001, W 1, dt 0.1 s (3000 s runs):")
        for n in (45, 70):
            tick, cont = consensus_prediction(n, 0.4, 0.001, 0.1)
            r = measured_rate(text=consensus_ring_yaml(n, 0.4, 0.001, 0.1, 3000.0))
            _row(f"  N = {n} (per tick; continuous {cont:+.3e})", tick, r["spacing_rate_per_s"],
                 f"  contacts {r['contacts']}")
    print("IDM on Sugiyama's ring (22 cars of 5 m, 230 m, dt 0.1 s), from the slowest mode (1 cm, 200 s):")
    for name in ("sugiyama_ring", "sugiyama_ring_stable"):
        path = ROOT / "scenarios" / f"{name}.yaml"
        scn = load_scenario(path)
        ring = idm_ring(dict(scn.laws.y.params), 22, 230.0, scn.car.length_m, scn.time.dt_s)
        r = measured_rate(text=idm_mode_yaml(path, ring, 22, 230.0, 200.0))
        _row(f"  {name} (per tick; continuous {ring.continuous_per_s:+.4f}, v_e {ring.v_e_mps:.3f} m/s)",
             ring.tick_per_s, r["spacing_rate_per_s"], f"  {'un' if ring.tick_per_s > 0 else ''}stable, j = {ring.j}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
