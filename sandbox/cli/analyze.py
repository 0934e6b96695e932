"""``laneless analyze SCENARIO``: is the scenario stable, and where will it settle? Nothing is simulated.

The initial graphs are what the cones (or the scenario's ``graphs:``) give on
the initial state; the equilibrium graphs are what they give with every car
at the equilibrium the initial graphs predict. For both: margins, Laplacian
spectra, the Ren-Atkins gain condition, every assumption with the cars and
edges that break it, the predicted spacing, the settling time of the slowest
mode, and the switching certificate over the two.
"""

from __future__ import annotations

import json

import numpy as np

from sandbox.cli.common import json_safe

__all__ = ["add_parser", "analyze_scenario", "run"]


def add_parser(sub) -> None:
    a = sub.add_parser("analyze", help="stability and equilibrium of a scenario's graphs, before running it")
    a.add_argument("scenario", help="scenario YAML file")
    a.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    a.add_argument("--seed", type=int, help="override the scenario's seed (the initial jitter)")
    a.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario key by its dotted path (repeatable)")


def _graphs_at(scn, x, y, layout, fixed):
    from sandbox.model.sensing import sense
    from sandbox.run.tick import sensing_params

    n = layout.n_cars
    sensed = sense(x, y, np.zeros(n), np.full(n, scn.road.width_m), layout, sensing_params(scn))
    return fixed.apply(sensed, x) if fixed is not None else sensed


def analyze_scenario(scn) -> dict:
    """The whole analysis of a scenario as a plain dict (what ``--json`` prints)."""
    from sandbox.model.analysis import analyse_pair, common_lyapunov, node_xf, paper_form_check, reduced_laplacian
    from sandbox.model.fixed_graphs import FixedGraphs
    from sandbox.model.graphs import NodeLayout
    from sandbox.model.laws import formation_offsets
    from sandbox.run.tick import initial_state

    init = initial_state(scn, np.random.default_rng(scn.seed))
    n = init.ids.shape[0]
    layout = NodeLayout(n)
    fixed = FixedGraphs(scn, init.ids, layout) if FixedGraphs.needed(scn) else None
    lw = scn.laws
    xf_nodes = node_xf(layout, init.x_f, scn.road.width_m, lw.x.g_m)
    node_x = np.zeros(layout.size)
    node_x[2 * n + 1: 3 * n + 1] = scn.road.width_m
    for i, ob in enumerate(getattr(scn, "obstacles", ()) or ()):
        if layout.obstacle(i) < layout.size:
            node_x[layout.obstacle(i)] = ob.x_m

    def analyse(sensed):
        C = formation_offsets(sensed.x, xf_nodes, n)
        return analyse_pair(sensed.y, sensed.x, layout, init.ids, ky=lw.y.k, by=lw.y.b, kx=lw.x.k, bx=lw.x.b,
                            W=lw.W, g_y=lw.y.g_m, g_x=lw.x.g_m, C=C, node_x=node_x, v0=scn.leader.speed_mps,
                            x_f=init.x_f, levels=sensed.levels)

    s0 = _graphs_at(scn, init.x, init.y, layout, fixed)
    a0 = analyse(s0)
    # Equilibrium graphs: place every car where a0 says it settles, sense again (a few rounds to a fixed point).
    sensed, a = s0, a0
    consistent = False
    for _ in range(4):
        eq = a.eq
        off = eq.y_offset_m if eq.y_offset_m is not None else eq.paper_offset_m
        ex = eq.x_m if eq.x_m is not None else eq.paper_x_m
        s1 = _graphs_at(scn, ex, init.leader_y - off, layout, fixed)
        same = s1.y.same_edges(sensed.y) and s1.x.same_edges(sensed.x)
        sensed, a = s1, analyse(s1)
        if same:
            consistent = True
            break
    graphs_y = [s0.y] + ([sensed.y] if not sensed.y.same_edges(s0.y) else [])
    graphs_x = [s0.x] + ([sensed.x] if not sensed.x.same_edges(s0.x) else [])
    cert_y = common_lyapunov(graphs_y, n, k=lw.y.k, b=lw.y.b)
    cert_x = common_lyapunov(graphs_x, n, k=lw.x.k, b=lw.x.b)
    out = {"scenario": scn.name, "source": scn.source, "cars": n, **a0.as_dict(init.ids)}
    out["failing_assumptions"] = {k: v.detail for k, v in a0.failing().items()}
    out["graphs"] = {"y": s0.y.triples(layout, init.ids), "x": s0.x.triples(layout, init.ids)}
    eqd = a.as_dict(init.ids)
    eqd["failing_assumptions"] = {k: v.detail for k, v in a.failing().items()}
    eqd["self_consistent"] = consistent
    eqd["graphs"] = {"y": sensed.y.triples(layout, init.ids), "x": sensed.x.triples(layout, init.ids)}
    out["equilibrium_graphs"] = eqd
    out["lyapunov"] = {
        "paper_form": paper_form_check(reduced_laplacian(s0.y, n).toarray(), lw.y.k, lw.y.b).as_dict()
        if n <= 400 else {"holds": False, "detail": "top-left block of Gamma^T P + P Gamma is zero for every R"},
        "y": cert_y.as_dict(), "x": cert_x.as_dict()}
    return out


def _axis_lines(name: str, d: dict) -> list[str]:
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
             f"     Ren-Atkins: {d['ren_atkins']['detail']}"]
    for k, v in d["assumptions"].items():
        if not v["holds"]:
            lines.append(f"     FAILS {k}: {v['detail']}")
    return lines


def run(args) -> int:
    from sandbox.io.scenario import load_scenario

    overrides = list(args.set) + ([f"seed={args.seed}"] if args.seed is not None else [])
    scn = load_scenario(args.scenario, overrides)
    out = analyze_scenario(scn)
    if args.json:
        print(json.dumps(json_safe(out), indent=2))
        return 0
    eq = out["equilibrium"]
    print(f"{scn.name}: {out['cars']} cars")
    print(" initial graphs:")
    for axis in ("y", "x"):
        for line in _axis_lines(axis.upper(), out[axis]):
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
        for line in _axis_lines(axis.upper(), e2[axis]):
            print(line)
    gaps = ", ".join(f"{g:.4g}" for g in e2["equilibrium"]["level_gaps_m"])
    print(f"  equilibrium: level gaps [{gaps}] m")
    ly = out["lyapunov"]
    print(f" switching (Theorem 5.1): paper's P = diag(I/q, R): fails ({ly['paper_form']['detail'][:60]}...)")
    for axis in ("y", "x"):
        c = ly[axis]
        print(f"  {axis.upper()} common Lyapunov function over {c['graphs']} graph(s): "
              f"{'FOUND' if c['found'] else 'none'}: {c['detail']}")
    print(f" predicted settling time (slowest mode to 2%): {out['settling_time_s']:.4g} s")
    return 0
