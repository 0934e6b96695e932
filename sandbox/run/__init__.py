"""Orchestration: initial state, the tick, events, observers and the one assembly of a run."""
