"""Validation of a loaded scenario file into the frozen records of :mod:`sandbox.spec.scenario`.

One module per part of the file, each readable alone: :mod:`.top` (the top-level keys and the small
sections, and the assembly), :mod:`.cars` (formation or explicit cars), :mod:`.expect`,
:mod:`.events` (events and obstacles), :mod:`.geometry` (walls and the cross-field checks),
:mod:`.graphs` (fixed graphs and impulses). Key names, types, bounds and defaults come from
:mod:`sandbox.io.schema`, which also gives the JSON Schema.
"""

from sandbox.io.validation.top import TOP_KEYS, validate

__all__ = ["TOP_KEYS", "validate"]
