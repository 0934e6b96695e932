"""The variants of a sweep, in a fixed order, made on demand.

The grid's cartesian product (first key slowest), each point crossed with the
random samples (drawn once, from ``random.seed``, key by key in the order
given; a sample drawn twice is kept once). When ``scenario:`` lists several
bases, the whole of that is repeated for each base in turn (the base slowest). :class:`Plan` is a sequence that
computes a variant from its index, so a sweep of a million variants costs its
samples' memory, not the product's.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from sandbox.io.scenario import parse_scenario
from sandbox.spec.scenario import ScenarioError
from sandbox.sweep.spec import (
    SCENARIO_COLUMN,
    Distribution,
    GridAxis,
    Sweep,
    cell,
    load_sweep_file,
    override,
    round12,
)

__all__ = ["Plan", "Variant", "plan", "validate_sweep", "variant_problems"]


@dataclass(frozen=True)
class Variant:
    index: int
    values: tuple[tuple[str, Any], ...]
    """(key, value) of every varied key."""
    base: str | None = None
    """The base scenario's name when the sweep lists its bases (None: the sweep's one base)."""

    @property
    def cells(self) -> tuple[str, ...]:
        """The varied columns as written in the table (the resume key): the base first, if listed."""
        return ((self.base,) if self.base is not None else ()) + tuple(cell(v) for _, v in self.values)

    @property
    def named_cells(self) -> tuple[tuple[str, str], ...]:
        """(column, cell) of every varied column, in table order."""
        head = ((SCENARIO_COLUMN, self.base),) if self.base is not None else ()
        return head + tuple((k, cell(v)) for k, v in self.values)

    @property
    def overrides(self) -> tuple[str, ...]:
        """The varied values as ``--set`` strings."""
        return tuple(override(k, v) for k, v in self.values)


@dataclass(frozen=True)
class Plan(Sequence):
    """Every variant of a sweep; ``plan[i]`` is computed from ``i``."""

    axes: tuple[GridAxis, ...]
    samples: tuple[tuple[tuple[str, Any], ...], ...]
    """The distinct random samples, in draw order (one empty sample when there is no random part)."""
    bases: tuple[str, ...] = ()
    """The listed base scenarios' names, crossed with the rest (empty: the sweep's one base)."""

    @property
    def per_base(self) -> int:
        """Variants of one base."""
        return math.prod(len(a.values) for a in self.axes) * len(self.samples)

    def __len__(self) -> int:
        return self.per_base * max(len(self.bases), 1)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"variant {i} is not in a plan of {n}")
        b, rest = divmod(i, self.per_base)
        point, s = divmod(rest, len(self.samples))
        values = []
        for axis in reversed(self.axes):  # the last key varies fastest
            point, j = divmod(point, len(axis.values))
            values.append((axis.key, axis.values[j]))
        return Variant(i, tuple(reversed(values)) + self.samples[s], self.bases[b] if self.bases else None)

    def __iter__(self) -> Iterator[Variant]:
        index = itertools.count()
        for base in self.bases or (None,):
            points = itertools.product(*[[(a.key, v) for v in a.values] for a in self.axes])
            for point in points:
                for sample in self.samples:
                    yield Variant(next(index), tuple(point) + sample, base)

    @cached_property
    def _positions(self) -> tuple[list[dict[str, int]], dict[tuple[str, ...], int]]:
        axes = [{cell(v): j for j, v in enumerate(a.values)} for a in self.axes]
        samples = {tuple(cell(v) for _, v in s): j for j, s in enumerate(self.samples)}
        return axes, samples

    def find(self, cells: Sequence[str]) -> Variant | None:
        """The variant whose table cells are ``cells`` (in column order), or None."""
        axes, samples = self._positions
        offset = 0
        if self.bases:
            if not cells or cells[0] not in self.bases:
                return None
            offset = self.bases.index(cells[0]) * self.per_base
            cells = cells[1:]
        if len(cells) != len(axes) + (len(self.samples[0]) if self.samples else 0):
            return None
        point = 0
        for pos, c in zip(axes, cells):
            if c not in pos:
                return None
            point = point * len(pos) + pos[c]
        s = samples.get(tuple(cells[len(axes):]))
        return None if s is None else self[offset + point * len(self.samples) + s]


def _draw(d: Distribution, rng: np.random.Generator) -> Any:
    if d.kind == "uniform":
        return round12(float(rng.uniform(*d.args)))
    if d.kind == "loguniform":
        lo, hi = np.log(d.args[0]), np.log(d.args[1])
        return round12(float(np.exp(rng.uniform(lo, hi))))
    if d.kind == "integers":
        return int(rng.integers(d.args[0], d.args[1], endpoint=True))
    return d.args[int(rng.integers(len(d.args)))]


def plan(sweep: Sweep) -> Plan:
    """The sweep's variants (see the module's description for the order)."""
    rng = np.random.default_rng(sweep.sample_seed)
    drawn = [tuple((d.key, _draw(d, rng)) for d in sweep.random) for _ in range(sweep.samples)] or [()]
    distinct: dict[tuple[str, ...], tuple] = {}
    for s in drawn:
        distinct.setdefault(tuple(cell(v) for _, v in s), s)
    return Plan(sweep.grid, tuple(distinct.values()), sweep.base_names if sweep.listed else ())


def variant_problems(sweep: Sweep, variants: Iterable[Variant] | None = None) -> dict[int, list[str]]:
    """Validate each variant's scenario (nothing runs): variant index -> its problems."""
    fixed = list(sweep.fixed_overrides)
    out = {}
    for v in plan(sweep) if variants is None else variants:
        base = sweep.base(v.base)
        try:
            parse_scenario(base.text, base.path, fixed + list(v.overrides))
        except ScenarioError as exc:
            out[v.index] = list(exc.problems)
    return out


def validate_sweep(path: str | Path) -> tuple[Sweep, list[str]]:
    """Check a sweep file as ``laneless validate`` would: the file itself (raises
    :class:`ScenarioError`), then every variant's scenario. Returns the sweep and
    one line per distinct variant problem, with how many variants have it (of a
    sweep listing its bases: per base, each line naming the base and counting its variants)."""
    sweep = load_sweep_file(path)
    variants = plan(sweep)
    total = len(variants)
    seen: dict[tuple[str | None, str], list[int]] = {}
    for index, problems in variant_problems(sweep, variants).items():
        base = variants[index].base
        for line in problems:
            # "--set laws.y.b=20: laws.y.b: ..." -> "laws.y.b: ...": one line for all values.
            seen.setdefault((base, re.sub(r"^--set [^:]*: ", "", line)), []).append(index)
    lines = []
    for (base, line), idx in seen.items():
        which = ", ".join(str(i) for i in idx[:5]) + (", ..." if len(idx) > 5 else "")
        where = "" if base is None else f"scenario {base} ({sweep.base(base).path}): "
        of = total if base is None else variants.per_base
        lines.append(f"{sweep.source}: {where}variant{'s' if len(idx) > 1 else ''} {which} "
                     f"({len(idx)} of {of}): {line}")
    return sweep, lines
