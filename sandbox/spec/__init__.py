"""Typed, frozen scenario records (no yaml): importable from every layer."""
