"""``laneless analyze SCENARIO``: is the scenario stable, and where will it settle? Nothing is simulated.

The analysis is :func:`sandbox.model.analysis.analyze_scenario` of the
scenario's seeded initial state; this module parses the arguments and prints it.
A law the scenario names (``package.module:function`` or an entry point) is never
imported: the output says which, and analyses what does not depend on it (the
graphs, the consensus gains ``b`` and ``k``, the built-in laws).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

from sandbox.cli.common import json_safe

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    a = sub.add_parser("analyze", help="stability and equilibrium of a scenario's graphs, before running it")
    a.add_argument("scenario", help="scenario YAML file, or the name of a shipped one (see laneless list)")
    a.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    a.add_argument("--seed", type=int, help="override the scenario's seed (the initial jitter)")
    a.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario key by its dotted path (repeatable)")


#: "car indices 6, 10" in a model message (row numbers of the car arrays, ascending id order).
_INDICES = re.compile(r"car indices ((?:\d+)(?:, \d+)*)")


def _name_cars(text: str, ids) -> str:
    """A model message with car indices replaced by the car ids the rest of the output uses."""
    return _INDICES.sub(lambda m: "cars " + ", ".join(str(int(ids[int(i)])) for i in m.group(1).split(", ")), text)


def _modes(d: dict) -> np.ndarray:
    """The L~ eigenvalues of an axis as the analysis wrote them (a number, or [re, im] when complex)."""
    return np.array([complex(*m) if isinstance(m, list) else m for m in d["laplacian_eigenvalues"]])


def _discrete(d: dict, b: float, k: float, dt_s: float, substeps: int) -> dict:
    """The per-tick map's figures of an axis: the analysis's own, or computed on its eigenvalues."""
    if d.get("discrete") is not None:
        return d["discrete"]
    from sandbox.model.discrete import discrete_stability

    st = discrete_stability(_modes(d), b, k, dt_s, substeps) if d["laplacian_eigenvalues"] else None
    if st is None:
        return {}
    return {"spectral_radius": st.spectral_radius, "rate_per_s": st.rate_per_s,
            "largest_stable_dt_s": st.largest_stable_dt_s, "stable": st.stable,
            "continuous_rate_per_s": st.continuous_rate_per_s}


def _discrete_line(dd: dict, dt_s: float, substeps: int) -> str:
    if not dd:
        return "     per-tick map: no modes"
    state = "stable" if dd["stable"] else "UNSTABLE"
    return (f"     per-tick map (dt {dt_s:g} s, {substeps} substep{'s' * (substeps != 1)}): {state}, spectral radius "
            f"{dd['spectral_radius']:.6g}, slowest discrete rate {dd['rate_per_s']:.6g} 1/s, "
            f"largest stable dt {dd['largest_stable_dt_s']:.4g} s")


def _axis_lines(name: str, d: dict, dt_s: float, substeps: int) -> list[str]:
    mu = d["laplacian_eigenvalues"]
    real = [m for m in mu if not isinstance(m, list)]
    cplx = [m for m in mu if isinstance(m, list)]
    spec = (f"{len(real)} real in [{min(real):.4g}, {max(real):.4g}]" if real else "no real") + (
        f", {len(cplx)} complex" if cplx else "")
    check = ""
    if d.get("margin_direct") is not None:
        check = f" (dense eigvals: {d['margin_direct']:.6g})"
    lines = [f"  {name}: {'STABLE' if d['stable'] else 'NOT STABLE'}, margin {d['margin']:.6g} 1/s{check}; "
             f"L~ eigenvalues: {spec}; settling {d['settling_time_s']:.4g} s",
             _discrete_line(d["discrete"], dt_s, substeps),
             f"     Ren-Atkins: {d['ren_atkins']['detail']}"]
    for k, v in d["assumptions"].items():
        if not v["holds"]:
            lines.append(f"     FAILS {k}: {v['detail']}")
    return lines


def _g(v, fmt: str = ".4g") -> str:
    """A figure, or 'unbounded' / 'n/a' for inf / None."""
    if v is None:
        return "n/a"
    if isinstance(v, float) and math.isinf(v):
        return "unbounded"
    return format(v, fmt)


def _theory_lines(name: str, d: dict) -> list[str]:
    """Beyond the ideal cars, for one axis: delay margins, string stability, saturation (analysis's dict)."""
    lines = []
    rd = d.get("reaction_delay")
    if rd:
        ticks = rd["sampled_max_ticks"]
        sampled = ("unstable even without delay" if ticks < 0 else
                   f"{ticks} tick(s) = {rd['sampled_max_s']:.4g} s")
    if rd and rd["tau_max_s"] == 0:
        lines.append(f"  {name} reaction delay: continuous: the undelayed modes are not stable, no delay margin; "
                     f"sampled (dt {rd['dt_s']:g} s): {sampled}")
    elif rd:
        lines.append(f"  {name} reaction delay: continuous tau_max {rd['tau_max_s']:.4g} s (crossover "
                     f"{rd['crossover_rad_s']:.4g} rad/s, phase margin {rd['phase_margin_rad']:.4g} rad = "
                     f"{math.degrees(rd['phase_margin_rad']):.3g} deg); sampled (dt {rd['dt_s']:g} s, "
                     f"{rd['substeps']} substep{'s' * (rd['substeps'] != 1)}): {sampled}")
    nd = d.get("neighbour_delay")
    if nd:
        if nd["acyclic"]:
            head = "no margin needed"
        elif not nd["computed"]:
            head = "margin not computed"
        elif nd["margin_ticks"] < 0:
            head = "UNSTABLE without delay"
        elif nd["margin_ticks"] == math.inf:
            head = "no margin needed"
        elif nd.get("capped"):
            head = f"margin larger than {nd['margin_ticks']} tick(s) = {nd['margin_s']:.4g} s"
        else:
            head = f"margin {nd['margin_ticks']} tick(s) = {nd['margin_s']:.4g} s"
        lines.append(f"  {name} neighbour-only delay: {head}: {nd['reason']}")
    st = d.get("string_stability")
    if st:
        sampled = (f"sampled {st['sampled_peak_gain']:.6g} at {st['sampled_peak_rad_s']:.4g} rad/s"
                   if st.get("sampled_peak_gain") is not None else f"sampled: {st.get('sampled_detail', 'n/a')}")
        after = (f"; after {st['levels']} level(s): x{st['amplification']:.6g}"
                 + (f" (sampled x{st['sampled_amplification']:.6g})" if st.get("sampled_amplification") is not None
                    else "")) if st["levels"] else f"; {st.get('detail', 'no levels')}"
        lines.append(f"  {name} string stability (W = {st['W']:g}): peak gain per level {st['peak_gain']:.6g} at "
                     f"{st['peak_rad_s']:.4g} rad/s, {sampled}{after}")
    sat = d.get("saturation")
    if sat:
        what = ("initial gap error", "leader speed step") if name == "Y" else ("initial lateral error",
                                                                             "lateral speed step")
        lines.append(f"  {name} saturation ({sat['class']} {sat['limit']} = {sat['a_max_mps2']:g} m/s^2, the "
                     f"smallest limit present): no car saturates for an {what[0]} up to "
                     f"{_g(sat['max_initial_error_m'])} m or a {what[1]} up to {_g(sat['max_speed_step_mps'])} m/s "
                     "(linear solution, one level)")
    return lines


def _open_road(args, scn, init) -> int:
    """An open road's analysis: its initial fleet, per component (:func:`sandbox.model.analysis.components.analyze_open_road`)."""
    from sandbox.model.analysis.components import analyze_open_road

    out = analyze_open_road(scn, init)
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
        return 0
    comps = out["components"]
    print(f"{scn.name}: an open road ({len(scn.demand)} demand source(s), exit at y = {scn.road.length_m:g} m); "
          f"the initial fleet: {out['cars']} cars in {len(comps)} component(s) behind {out.get('heads', 0)} head(s)")
    print(f"  each component rooted at its heads' virtual leaders is the paper's system: Theorem 3.1 per component, "
          f"predicted level spacing g_y/W = {out['predicted_level_spacing_m']:.4g} m behind its own head")
    for c in comps[:10]:
        mu = ", ".join(f"{z:.4g}" if isinstance(z, float) else f"{z[0]:.4g}{z[1]:+.4g}i"
                       for z in c["laplacian_eigenvalues"][:6])
        print(f"  component of car {c['first_car']}: {c['cars']} cars, {c['heads']} head(s), {c['levels']} level(s); "
              f"{'stable' if c['stable'] else 'NOT stable'}, margin "
              + (f"{c['margin']:.4g} 1/s" if c["margin"] is not None else "not computed")
              + f", mu of L~ {{{mu}}}"
              + (f", per-tick radius {c['spectral_radius']:.6g}" if c["spectral_radius"] is not None else ""))
        for name, detail in c["assumptions_failed"].items():
            print(f"    {name} fails: {detail}")
    if len(comps) > 10:
        print(f"  ... {len(comps) - 10} more component(s) (--json lists them all)")
    print(f"  {out['note']}")
    return 0


def run(args) -> int:
    from sandbox.io.catalog import locate
    from sandbox.io.scenario import load_scenario
    from sandbox.model.analysis import analyze_scenario
    from sandbox.model.law_registry import builtin_law
    from sandbox.run.initial import initial_state

    overrides = list(args.set) + ([f"seed={args.seed}"] if args.seed is not None else [])
    scn = load_scenario(locate(args.scenario), overrides)
    if getattr(scn.road, "shape", "straight") == "ring":  # before the open road's branch: a ring has a length too
        return _run_ring(scn, args)
    if scn.road.length_m is not None:  # an open road: Theorem 3.1 per component of the initial fleet
        return _open_road(args, scn, initial_state(scn, np.random.default_rng(scn.seed)))
    init = initial_state(scn, np.random.default_rng(scn.seed))
    out = analyze_scenario(scn, init)
    # The user's laws (an import path, an entry point) are data here: named, never imported.
    out.setdefault("law", {})["not_imported"] = {a: getattr(scn.laws, a).model for a in ("y", "x")
                                                 if builtin_law(getattr(scn.laws, a).model, a) is None}
    dt_s, m = scn.time.dt_s, scn.time.substeps
    for part in (out, out["equilibrium_graphs"]):
        for axis in ("y", "x"):
            law = getattr(scn.laws, axis)
            part[axis]["discrete"] = _discrete(part[axis], law.b, law.k, dt_s, m)
    for axis in ("y", "x"):
        out["lyapunov"][axis]["detail"] = _name_cars(out["lyapunov"][axis]["detail"], init.ids)
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
        return 0
    eq = out["equilibrium"]
    print(f"{scn.name}: {out['cars']} cars")
    print(" initial graphs:")
    for axis in ("y", "x"):
        for line in _axis_lines(axis.upper(), out[axis], dt_s, m):
            print(line)
    gaps = ", ".join(f"{g:.4g}" for g in eq["level_gaps_m"])
    print(f"  equilibrium: level gaps [{gaps}] m (paper: g_y/W = {eq['paper_level_gap_m']:.4g} m), "
          f"v = {eq['v_mps']:g} m/s")
    if "max_x_deviation_from_paper_m" in eq:
        print(f"  lateral: max |x - (x_boundary + g_x x_f)| = {eq['max_x_deviation_from_paper_m']:.3g} m")
    if eq.get("detail"):
        print(f"  note: {eq['detail']}")
    e2 = out["equilibrium_graphs"]
    print(f" equilibrium graphs ({'self-consistent' if e2['self_consistent'] else 'NOT self-consistent'}):")
    for axis in ("y", "x"):
        for line in _axis_lines(axis.upper(), e2[axis], dt_s, m):
            print(line)
    gaps = ", ".join(f"{g:.4g}" for g in e2["equilibrium"]["level_gaps_m"])
    print(f"  equilibrium: level gaps [{gaps}] m")
    ly = out["lyapunov"]
    print(f" switching (Theorem 5.1): the paper's P = diag(I/q, R) fails: {ly['paper_form']['detail']}")
    for axis in ("y", "x"):
        c = ly[axis]
        print(f"  {axis.upper()} common Lyapunov function over {c['graphs']} graph(s): "
              f"{'FOUND' if c['found'] else 'none'}: {c['detail']}")
    print(f" predicted settling time (slowest mode to 2%): {out['settling_time_s']:.4g} s")
    law = out.get("law", {})
    if not law.get("theorems_apply", True):
        print(f" laws: Y {law['models']['y']}, X {law['models']['x']}: the paper's theorems do not apply (the "
              "analysis above is of the consensus laws with laws.<axis>.b and k)")
    for axis, model in law.get("not_imported", {}).items():
        print(f"  laws.{axis}.model {model!r}: not imported (analyze never runs a scenario's code): every figure "
              "here is of the graphs and the consensus gains, none depends on it")
    idm = law.get("idm")
    if idm and "error" in idm:
        print(f" IDM: {idm['error']}")
    elif idm:
        cls = idm.get("spacing_with_classes_m")
        spacing = (f"spacing {idm['spacing_m']:.4g} m" if cls is None else
                   f"spacing s_e + (L_i + L_j)/2 = {cls['min']:.4g}..{cls['max']:.4g} m over the classes")
        print(f" IDM at v_e = {idm['v_e_mps']:.4g} m/s: gap s_e = {idm['s_e_m']:.4g} m ({spacing}); "
              f"f_s = {idm['f_s']:.4g} 1/s^2, f_dv = {idm['f_dv']:.4g} 1/s, f_v = {idm['f_v']:.4g} 1/s")
        print(f"  string stability (Wilson and Ward 2011, dv = v_ahead - v): f_v^2 - 2 f_dv f_v - 2 f_s = "
              f"{idm['string_condition']:.4g} 1/s^2: {idm['verdict']}")
    print(" delays, string stability, saturation (the initial graphs' modes; W for the cone rule's normal case):")
    for axis in ("y", "x"):
        for line in _theory_lines(axis.upper(), out[axis]):
            print(line)
    keys = ("reaction_delay", "neighbour_delay", "string_stability")
    changed = [line for axis in ("y", "x")
               for line, before in zip(_theory_lines(axis.upper(), {key: e2[axis].get(key) for key in keys}),
                                       _theory_lines(axis.upper(), {key: out[axis].get(key) for key in keys}))
               if line != before]
    if changed:
        print(" on the equilibrium graphs, where different:")
        for line in changed:
            print(line)
    return 0


# -- the ring road (sandbox.model.ring) ---------------------------------------------------------------------


def _ring_cars(scn) -> int:
    """The ring's car count: the scenario's ``cars:``, else its formation's."""
    if scn.cars:
        return len(scn.cars)
    f = scn.formation
    return 0 if f is None else f.levels * f.per_level


def _verdict(ok) -> str:
    return "stable" if ok else "UNSTABLE"


def _ring_modes(ms: list[dict]) -> str:
    return "; ".join(f"j {m['j']}: {m['continuous_rate_per_s']:.4g}"
                     + (f" / {m['tick_rate_per_s']:.4g}" if "tick_rate_per_s" in m else "") for m in ms)


def _consensus_lines(c: dict) -> list[str]:
    """The consensus law on the ring (:func:`sandbox.model.ring.ring_consensus_report`) as text."""
    if "error" in c:
        return [f"  consensus law: {c['error']}"]
    ct, pt = c["continuous"], c["per_tick"]
    exact = "" if not math.isfinite(ct["critical_cars_exact"]) else f" (N* = {ct['critical_cars_exact']:.5g})"
    lines = [
        f"  consensus law (b {c['b']:g}, k {c['k']:g}, W {c['W']:g}) on {c['cars']} cars, {c['graph']}:",
        f"    continuous {_verdict(ct['stable'])} (slowest relative mode {ct['rate_per_s']:.6g} 1/s; Ren-Atkins "
        f"{ct['ren_atkins']['detail']}); per tick (dt {c['dt_s']:g} s, {c['substeps']} substep(s)) "
        f"{_verdict(pt['stable'])} ({pt['rate_per_s']:.6g} 1/s)",
        f"    critical car count: continuous {ct['largest_stable_cars']} stable / {ct['largest_stable_cars'] + 1} "
        f"unstable{exact}; per tick {pt['largest_stable_cars']} stable / "
        + (f"{pt['first_unstable_cars']} unstable" if pt["first_unstable_cars"] is not None else
           f"none unstable up to {pt['scanned_to_cars']}")
        + (f"; longest stable ring at g_y/W = {c['law_spacing_m']:.4g} m: {ct['largest_stable_length_m']:.5g} m "
           f"continuous, {pt['largest_stable_length_m']:.5g} m per tick" if "law_spacing_m" in c else ""),
        f"    least stable modes (rate 1/s continuous / per tick): {_ring_modes(c['least_stable_modes'])}"]
    sr = c.get("speed_reference")
    if sr:
        lines.append(f"  speed reference: {sr['detail']}")
    return lines


def _idm_ring_lines(i: dict) -> list[str]:
    """IDM on the ring (:func:`sandbox.model.ring.idm_ring_report`) as text."""
    if "error" in i:
        return [f"  IDM: {i['error']}"]
    ct, pt = i["continuous"], i["per_tick"]

    def band(b: list) -> str:
        return ", ".join(f"{lo:.5g}..{hi:.5g} m" for lo, hi in b) or "none"

    return [
        f"  IDM at the ring's equilibrium: gap {i['gap_m']:.4g} m, v_e {i['v_e_mps']:.4g} m/s; f_s {i['f_s']:.4g} "
        f"1/s^2, f_dv {i['f_dv']:.4g} 1/s, f_v {i['f_v']:.4g} 1/s; long-wave string condition "
        f"{i['string_condition']:.4g} 1/s^2 ({'holds' if i['string_stable'] else 'fails'})",
        f"  IDM on the ring's wave numbers 2 pi j/N: continuous {_verdict(ct['stable'])} ({ct['rate_per_s']:.6g} "
        f"1/s), per tick {_verdict(pt['stable'])} ({pt['rate_per_s']:.6g} 1/s)",
        f"  IDM critical car count at this spacing (the first unstable): continuous "
        f"{ct['critical_cars_at_spacing'] or 'none up to 2000'}, per tick "
        f"{pt['critical_cars_at_spacing'] or 'none up to 2000'}; unstable ring lengths (scanned from the jam "
        f"spacing N (car + s0) up), for {i['cars']} cars: continuous {band(ct['unstable_lengths_m'])}, per tick "
        f"{band(pt['unstable_lengths_m'])}",
        f"  least stable modes (rate 1/s continuous / per tick): {_ring_modes(i['least_stable_modes'])}"]


def _ring_lines(r: dict) -> list[str]:
    """The ring's analysis (:func:`sandbox.model.ring.ring_report`) as text."""
    lines = [f"  Laplacian: {r['laplacian']['form']}; {r['laplacian']['consensus_mode']}"]
    if r.get("consensus"):
        lines += _consensus_lines(r["consensus"])
    if r.get("idm"):
        lines += _idm_ring_lines(r["idm"])
    return lines


def _run_ring(scn, args) -> int:
    """``analyze`` of a ring road: the ring's modes and the laws' stability on it (no leader, no levels)."""
    from sandbox.model.ring import ring_report

    n = _ring_cars(scn)
    length = getattr(scn.road, "ring_length_m", None) or scn.road.length_m  # i23-ring keeps it in ring_length_m
    r = ring_report(n, float(length), scn.car.length_m, scn.laws, scn.time.dt_s, scn.time.substeps,
                    y_range_m=scn.sensing.y.range_m)
    if args.json:
        print(json.dumps(json_safe({"scenario": scn.name, "source": scn.source, "cars": n, "ring": r}), indent=2))
        return 0
    print(f"{scn.name}: {n} cars on a ring of {r['length_m']:g} m (spacing {r['spacing_m']:.4g} m), "
          f"Y law {r['y_model']}")
    for line in _ring_lines(r):
        print(line)
    return 0
