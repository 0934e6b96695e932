"""The shipped scenarios: found by name, wherever the package is installed.

The repository's ``scenarios/`` folder is installed as the package data of
``sandbox.scenarios`` (a package-dir mapping in ``pyproject.toml``) and read with
:mod:`importlib.resources`. An editable install or a bare checkout has no
importable ``sandbox.scenarios`` (setuptools' editable finder does not resolve a
namespace package nested in a regular one), so there the folder beside the
package is used: the same files.

A path always wins over a name: ``laneless run paper_steady`` runs
``./paper_steady`` if such a file exists, else the shipped ``paper_steady.yaml``.
"""

from __future__ import annotations

import difflib
import importlib.resources
from pathlib import Path
from typing import NamedTuple

from sandbox.spec.scenario import ScenarioError

__all__ = ["SWEEP_SUFFIX", "Shipped", "locate", "shipped", "shipped_dir"]

#: How a sweep file's name ends (a scenario file ends in plain ``.yaml``).
SWEEP_SUFFIX = ".sweep.yaml"


class Shipped(NamedTuple):
    """One shipped scenario or sweep file."""

    name: str
    """The file name without ``.yaml`` / ``.sweep.yaml`` (what ``laneless run NAME`` takes)."""
    path: Path
    sweep: bool
    """A sweep file (``*.sweep.yaml``), for ``laneless sweep``."""


def shipped_dir() -> Path | None:
    """The folder of the shipped scenarios, or ``None`` if this install has none."""
    try:
        folder = importlib.resources.files("sandbox.scenarios")
    except ModuleNotFoundError:
        folder = None
    if folder is not None:
        # A namespace package's files() is a MultiplexedPath over its folders: take the first real one.
        for candidate in (folder, *getattr(folder, "_paths", ())):
            if isinstance(candidate, Path) and candidate.is_dir():
                return candidate
    checkout = Path(__file__).resolve().parents[2] / "scenarios"  # sandbox/io/catalog.py -> the checkout
    return checkout if checkout.is_dir() else None


def shipped() -> list[Shipped]:
    """Every shipped scenario and sweep file, scenarios first, each group sorted by name."""
    folder = shipped_dir()
    if folder is None:
        return []
    out = []
    for p in folder.glob("*.yaml"):
        sweep = p.name.endswith(SWEEP_SUFFIX)
        out.append(Shipped(p.name[: -len(SWEEP_SUFFIX)] if sweep else p.stem, p, sweep))
    return sorted(out, key=lambda s: (s.sweep, s.name))


def locate(arg: str | Path, *, sweep: bool = False) -> Path:
    """The file ``arg`` means: the path itself if it exists, else the shipped file of that name.

    ``arg`` may be a path, a name (``paper_steady``) or a file name (``paper_steady.yaml``);
    ``sweep=True`` looks among the sweep files first (``laneless sweep paper_gains``). A name that
    matches nothing raises :class:`ScenarioError` with the closest shipped names; an argument with a
    folder in it (``a/b.yaml``) is a path only, and is returned as given (the reader says it is missing).
    """
    path = Path(arg)
    text = str(arg)
    if path.exists() or len(path.parts) != 1:
        return path
    key = text[: -len(SWEEP_SUFFIX)] if text.endswith(SWEEP_SUFFIX) else text.removesuffix(".yaml")
    files = shipped()
    for want_sweep in (sweep, not sweep):
        for s in files:
            if s.sweep == want_sweep and s.name == key:
                return s.path
    names = [s.name for s in files if s.sweep == sweep] or [s.name for s in files]
    close = difflib.get_close_matches(key, names, n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    kind = "sweep" if sweep else "scenario"
    raise ScenarioError([f"{text}: no such file, and no shipped {kind} of that name "
                         f"({hint}`laneless list` shows the shipped ones)"])
