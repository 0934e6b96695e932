"""The variants of a sweep, in a fixed order, made on demand.

The grid's cartesian product (first key slowest), each point crossed with the
random samples (drawn once, from ``random.seed``, key by key in the order
given; a sample drawn twice is kept once). :class:`Plan` is a sequence that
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
from sandbox.sweep.spec import Distribution, GridAxis, Sweep, cell, load_sweep_file, override, round12

__all__ = ["Plan", "Variant", "plan", "validate_sweep", "variant_problems"]


@dataclass(frozen=True)
class Variant:
    index: int
    values: tuple[tuple[str, Any], ...]
    """(key, value) of every varied key."""

    @property
    def cells(self) -> tuple[str, ...]:
        """The values as written in the table (the resume key)."""
        return tuple(cell(v) for _, v in self.values)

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

    def __len__(self) -> int:
        return math.prod(len(a.values) for a in self.axes) * len(self.samples)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"variant {i} is not in a plan of {n}")
        point, s = divmod(i, len(self.samples))
        values = []
        for axis in reversed(self.axes):  # the last key varies fastest
            point, j = divmod(point, len(axis.values))
            values.append((axis.key, axis.values[j]))
        return Variant(i, tuple(reversed(values)) + self.samples[s])

    def __iter__(self) -> Iterator[Variant]:
        points = itertools.product(*[[(a.key, v) for v in a.values] for a in self.axes])
        index = itertools.count()
        for point in points:
            for sample in self.samples:
                yield Variant(next(index), tuple(point) + sample)

    @cached_property
    def _positions(self) -> tuple[list[dict[str, int]], dict[tuple[str, ...], int]]:
        axes = [{cell(v): j for j, v in enumerate(a.values)} for a in self.axes]
        samples = {tuple(cell(v) for _, v in s): j for j, s in enumerate(self.samples)}
        return axes, samples

    def find(self, cells: Sequence[str]) -> Variant | None:
        """The variant whose table cells are ``cells`` (in column order), or None."""
        axes, samples = self._positions
        if len(cells) != len(axes) + (len(self.samples[0]) if self.samples else 0):
            return None
        point = 0
        for pos, c in zip(axes, cells):
            if c not in pos:
                return None
            point = point * len(pos) + pos[c]
        s = samples.get(tuple(cells[len(axes):]))
        return None if s is None else self[point * len(self.samples) + s]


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
    return Plan(sweep.grid, tuple(distinct.values()))


def variant_problems(sweep: Sweep, variants: Iterable[Variant] | None = None) -> dict[int, list[str]]:
    """Validate each variant's scenario (nothing runs): variant index -> its problems."""
    fixed = list(sweep.fixed_overrides)
    out = {}
    for v in plan(sweep) if variants is None else variants:
        try:
            parse_scenario(sweep.scenario_text, sweep.scenario, fixed + list(v.overrides))
        except ScenarioError as exc:
            out[v.index] = list(exc.problems)
    return out


def validate_sweep(path: str | Path) -> tuple[Sweep, list[str]]:
    """Check a sweep file as ``laneless validate`` would: the file itself (raises
    :class:`ScenarioError`), then every variant's scenario. Returns the sweep and
    one line per distinct variant problem, with how many variants have it."""
    sweep = load_sweep_file(path)
    total = len(plan(sweep))
    seen: dict[str, list[int]] = {}
    for index, problems in variant_problems(sweep).items():
        for line in problems:
            # "--set laws.y.b=20: laws.y.b: ..." -> "laws.y.b: ...": one line for all values.
            seen.setdefault(re.sub(r"^--set [^:]*: ", "", line), []).append(index)
    lines = []
    for line, idx in seen.items():
        which = ", ".join(str(i) for i in idx[:5]) + (", ..." if len(idx) > 5 else "")
        lines.append(f"{sweep.source}: variant{'s' if len(idx) > 1 else ''} {which} "
                     f"({len(idx)} of {total}): {line}")
    return sweep, lines
