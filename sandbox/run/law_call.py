"""Calling a law in the decide stage: a user's law's exceptions and bad outputs become a fault, never a traceback.

:func:`call_law` calls one axis's law on its :class:`~sandbox.model.law_interface.LawInput`. A built-in
law (:mod:`sandbox.model.law_registry`) is called as it is (its exceptions are the sandbox's own bugs,
shown as such); a user's law runs with stop requests taking effect at once, and anything it raises but
an interrupt (``SystemExit`` and ``RecursionError`` included) is a :class:`~sandbox.run.records.LawFault`
naming the tick, the law and the error. The output must be one finite real acceleration per car
(:func:`checked_command`). :func:`compiled_commands` gives the built-in laws' commands (consensus on either axis,
IDM on Y) by the compiled kernels without their :class:`~sandbox.model.law_interface.LawInput`, where it can.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model import kernels
from sandbox.model.graphs import Graph
from sandbox.model.idm import idm_compiled, idm_y
from sandbox.model.law_interface import LawInput, consensus_x, consensus_y
from sandbox.model.law_registry import BUILTIN
from sandbox.run.guards import InterruptGuard
from sandbox.run.laws import ResolvedLaw
from sandbox.run.records import LawFault

__all__ = ["call_law", "checked_command", "compiled_commands", "one_line"]

#: The built-in laws (their exceptions are the sandbox's own bugs, shown as such).
_BUILTIN_LAWS = frozenset(fn for per_axis in BUILTIN.values() for fn in per_axis.values())


def call_law(law: ResolvedLaw, inp: LawInput, tick: int, t_s: float, interrupt: InterruptGuard | None) -> np.ndarray:
    """``law``'s command on ``inp`` at ``tick`` (module docstring); ``interrupt``: the run's stop request, if any."""
    if law.accel in _BUILTIN_LAWS:
        return checked_command(law, inp.axis, law.accel(inp, law.params), inp.ids, tick, t_s)
    if interrupt is not None:
        if interrupt.requested is not None:
            raise KeyboardInterrupt(interrupt.requested)
        interrupt.immediate = True
    try:
        out = law.accel(inp, law.params)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - a user's law must not end the run with a traceback
        raise LawFault(tick, t_s, inp.axis, law.name, f"raised {one_line(exc)}") from None
    finally:
        if interrupt is not None:
            interrupt.immediate = False
    return checked_command(law, inp.axis, out, inp.ids, tick, t_s)


def compiled_commands(law_y: ResolvedLaw, law_x: ResolvedLaw, gy: Graph, gx: Graph, C, nodes: tuple, cars: tuple,
                      g_y, g_x, n: int, body_length_m: float, lengths_m) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(ay, ax)``, each axis's command by a compiled kernel where its law is a built-in one the kernels cover (the
    consensus laws by :data:`sandbox.model.kernels.consensus_law`; IDM on Y by :func:`sandbox.model.idm.idm_compiled`,
    every body ``body_length_m`` long or each car's ``lengths_m``), else None for that axis: the very arrays
    :func:`call_law` returns on their LawInputs (graphs ``gy``, ``gx``, the node arrays ``nodes = (x, y, vx, vy)``, the
    cars' ``cars = (y, vy)``, the spacings ``g_y``, ``g_x``, ``C``, ``n`` cars), without building the LawInputs or
    checking the commands (a kernel's are one finite float64 a car, which :func:`checked_command` returns as they are).
    An axis is None too where its kernel is off or declines: the general path then runs it (its own numpy code where
    the kernel declines)."""
    node_x, node_y, node_vx, node_vy = nodes
    ay = ax = None
    if law_y.accel is consensus_y:
        ay = _consensus(law_y, gy, node_y, node_vy, g_y, None, n)
    elif law_y.accel is idm_y:
        ay = idm_compiled(gy, node_y, node_vy, cars[0], cars[1], law_y.params, body_length_m, lengths_m)
    if law_x.accel is consensus_x:
        ax = _consensus(law_x, gx, node_x, node_vx, g_x, C, n)
    return ay, ax


def _consensus(law: ResolvedLaw, g: Graph, q, p, spacing, C, n: int) -> np.ndarray | None:
    """One axis's consensus command by :data:`sandbox.model.kernels.consensus_law` (``C`` None: the longitudinal
    law), or None where there is no kernel or it declines."""
    kernel = kernels.consensus_law
    if kernel is None:
        return None
    out = np.empty(n)
    return out if kernel(out, g.src, g.tgt, g.w, q, p, law.params["k"], law.params["b"], spacing, C) else None


def one_line(exc: BaseException) -> str:
    """``RuntimeError: boom (at mylaws.py:12)``: the type, the message's first 200 characters on one
    line, and where the innermost frame was."""
    try:
        text = " ".join(str(exc).split())
    except Exception:  # noqa: BLE001 - a message that cannot be printed
        text = "(unprintable message)"
    if len(text) > 200:
        text = text[:200] + "..."
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    where = f" (at {tb.tb_frame.f_code.co_filename}:{tb.tb_lineno})" if tb is not None else ""
    return f"{type(exc).__name__}" + (f": {text}" if text else "") + where


def checked_command(law: ResolvedLaw, axis: str, a, ids: np.ndarray, tick: int, t_s: float) -> np.ndarray:
    """A law's output as one finite real acceleration per car; anything else is a :class:`LawFault`."""
    n = ids.shape[0]
    if type(a) is np.ndarray and a.shape == (n,) and a.dtype.kind == "f" and math.isfinite(float(a.sum())):
        return a  # the common case costs one reduction

    def fault(what: str):
        return LawFault(tick, t_s, axis, law.name, f"returned {what}; expected one finite real acceleration "
                                                   f"per car, shape ({n},)")

    if a is None:
        raise fault("None")
    try:
        arr = np.asarray(a)
    except Exception as exc:  # noqa: BLE001 - whatever the law returned
        raise fault(f"a {type(a).__name__} that is not an array ({one_line(exc)})") from None
    if arr.dtype.kind not in "fiu":
        raise fault(f"{'complex' if arr.dtype.kind == 'c' else 'non-numeric'} values (dtype {arr.dtype})")
    if arr.shape != (n,):
        raise fault(f"shape {arr.shape}")
    arr = arr.astype(float, copy=False)
    bad = ~np.isfinite(arr)
    if bad.any():
        raise fault(f"non-finite values for cars {ids[bad][:10].tolist()}")
    return arr
