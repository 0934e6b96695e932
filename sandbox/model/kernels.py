"""The compiled loops (``sandbox/model/_kernels.c``), or None where they are not built or are turned off.

Pure math. Each kernel gives the very bits of the numpy code it stands for, or declines (returns False or None and
writes nothing that is kept) where numpy's result could differ: a NaN or an infinity on its way (which NaN survives
depends on numpy's SIMD loops), an input of another kind. The numpy code then runs, so a run is the same with or
without them; they only make the per-tick work cheaper (docs/performance.md#compiled-kernels).

``pip install`` builds them with the C compiler it finds (setup.py); without one, the install goes on and every
kernel here is None. ``LANELESS_KERNELS=0`` in the environment turns them off (the numpy code everywhere), to
compare or to rule them out.
"""

from __future__ import annotations

import os

__all__ = ["ENABLED", "available", "axis_update", "cert_switch", "consensus_law", "coupling_flush", "edges_into", "held_pair",
           "frame_errors", "idm_law", "longest_levels", "rank_repair", "string_levels", "union_add", "x_residual_sums"]

held_pair = None
"""``held_pair(zy, qy, py, srcy, tgty, wy, hy, negy, ky, by, zx, ..., kx, bx, dt, c, work, x, y) -> float | None``:
the cars' largest distance from the ideal twin, then one tick of the twin's held-command map on both axes, in place
(:meth:`sandbox.model.ideal.IdealTwin.gap_then_step`)."""

consensus_law = None
"""``consensus_law(out, src, tgt, w, q, p, k, b, g, C) -> bool``: the paper's consensus law of one axis into ``out``
(:func:`sandbox.model.laws.y_acceleration` with ``C`` None, :func:`sandbox.model.laws.x_acceleration` otherwise);
False leaves ``out`` as scratch (nothing of it is kept)."""

idm_law = None
"""``idm_law(out, src, tgt, node_y, node_vy, y, vy, pw, offset, s0, T, c, a, min_gap, lengths) -> bool``: the IDM law
on the nearest node ahead into ``out`` (:func:`sandbox.model.idm.idm_y`: every body ``offset`` long, or each car's
``lengths``; ``pw`` numpy's ``(max(vy, 0) / v0) ** delta``); False leaves ``out`` as scratch (nothing of it is kept)."""

string_levels = None
"""``string_levels(lv, y, vy, size, idx, counts, target, leader_y, leader_vy, peak_gap, peak_speed, work)`` ->
``(first level's gap error, last level's)`` or None: one tick of the string monitor's level errors and peaks
(:meth:`sandbox.run.string_monitor.StringStabilityObserver.on_tick`)."""

rank_repair = None
"""``rank_repair(rank, union, n, srcs, tgts, limit) -> bool | None``: the certificate's rank repair, step for step
(:meth:`sandbox.model.analysis.incremental.CertificateTracker._repair`)."""

union_add = None
"""``union_add(ends, s, t, n, rank, out, against_s, against_t) -> (length, new, against) | None``: the certificate's
union grown by a graph's car edges (:meth:`sandbox.model.analysis.incremental.CertificateTracker._grow_union`)."""

edges_into = None
"""``edges_into(changed, src, tgt, w, n, out_s, out_t, out_w) -> int | None``: a graph's car edges into the changed
targets (:meth:`sandbox.model.analysis.incremental.CertificateTracker._old_edges`)."""
cert_switch = None
"""``cert_switch(ends, s, t, w, n, rank, against_s, against_t, changed, osrc, otgt, ow, bs, bt, bw, k, empty, int64)``
``-> (out, new, against, m0, m1) | None``: :func:`union_add` of a switch's new car edges and :func:`edges_into` of the
old graph into the queue's buffers, the new car edges after them, in one call
(:meth:`sandbox.model.analysis.incremental.CertificateTracker._switch`)."""

axis_update = None
"""``axis_update(tsum0, tsum1, changed, src, tgt, w, levels, table, wi, y, empty, intp, src_dtype, tgt_dtype,
w_dtype) -> (T, at, s, t, ws, flags) | None``: the common path of a switch in one axis's tracker, its changed targets,
their in-edges and whether an in-weight moved or an edge is a violation
(:meth:`sandbox.model.analysis.incremental.AxisTracker._update_compiled`)."""

longest_levels = None
"""``longest_levels(src, tgt, n_cars, level) -> True | None``: the levels (A4) of car edges into ``level``
(:func:`sandbox.model.graphs.levels_from_edges`)."""

x_residual_sums = None
"""``x_residual_sums(tgt, src, w, vals, node_x, n, lap, src_sum) -> True | None``: the X closed form's two per-car
sums over the edges, ``L vals`` and the boundary inputs (:meth:`sandbox.model.analysis.incremental.IncrementalAnalysis._x_sums`)."""

coupling_flush = None
"""``coupling_flush(rq, rp, pk, s, t, w, lens, R) -> float | None``: the certificate's queued coupling deltas, switch
by switch, and the new running maximum (:meth:`sandbox.model.analysis.incremental.CertificateTracker._flush`)."""

frame_errors = None
"""``frame_errors(levels, y, vx, vy, leader_y, v0, gap, x, left_x, x_f, g_x) -> (gap, lateral, speed, spread) | None``:
the largest errors of :func:`sandbox.model.metrics.theory_errors` past its level gap (``x`` ... ``g_x`` None: the
spacing and speed errors of :func:`sandbox.model.metrics.spacing_speed_errors`, the others 0)."""

ENABLED = os.environ.get("LANELESS_KERNELS", "1").strip().lower() not in ("0", "off", "false", "no")
"""Whether the environment lets the compiled code run (``LANELESS_KERNELS``; :mod:`sandbox.engine.world`'s body
accessors follow it too)."""

if ENABLED:
    try:
        from sandbox.model import _kernels
    except ImportError:  # (not built: no compiler at install time)
        _kernels = None
    if _kernels is not None:  # (getattr: a build older than a kernel lacks it, and its numpy code runs)
        held_pair = getattr(_kernels, "held_pair", None)
        consensus_law = getattr(_kernels, "consensus_law", None)
        idm_law = getattr(_kernels, "idm_law", None)
        string_levels = getattr(_kernels, "string_levels", None)
        rank_repair = getattr(_kernels, "rank_repair", None)
        union_add = getattr(_kernels, "union_add", None)
        edges_into = getattr(_kernels, "edges_into", None)
        axis_update = getattr(_kernels, "axis_update", None)
        longest_levels = getattr(_kernels, "longest_levels", None)
        x_residual_sums = getattr(_kernels, "x_residual_sums", None)
        coupling_flush = getattr(_kernels, "coupling_flush", None)
        cert_switch = getattr(_kernels, "cert_switch", None)
        frame_errors = getattr(_kernels, "frame_errors", None)


def available() -> bool:
    """Whether the compiled kernels are in use in this process."""
    return held_pair is not None
