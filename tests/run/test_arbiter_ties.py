"""The deepest penetration names the same pair in every run (sandbox/engine/arbiters.py): pymunk's arbiter
order differs between processes (hard_brake's three equally deep pairs were named [8, 4], [6, 2] or [7, 3])."""

from __future__ import annotations

import itertools

import numpy as np

from sandbox.engine.arbiters import ArbiterReader


class FakeWorld:
    """Bodies 100 + i are car i (row i); body 0 is the static body (a wall)."""

    space = None

    def car_of_body(self, body_id: int) -> int:
        return body_id - 100 if body_id >= 100 else -1

    def rows_of(self, cars):
        return np.asarray(cars)


def arbiters(pairs, depths):
    ints = np.array([[a, b, 2] for a, b in pairs], dtype=np.uintp)
    dist = np.array([[-d, -d / 2] for d in depths])
    return ints, dist


def test_equally_deep_pairs_give_one_answer_whatever_pymunks_order():
    reader = ArbiterReader.__new__(ArbiterReader)
    reader._world = FakeWorld()
    pairs = [(108, 104), (106, 102), (107, 103), (105, 100)]
    depths = [0.2, 0.2, 0.2, 0.1]
    seen = set()
    for order in itertools.permutations(range(4)):
        for swap in itertools.product((False, True), repeat=4):
            p = [pairs[i][::-1] if s else pairs[i] for i, s in zip(order, swap)]
            seen.add(reader.deepest_of(*arbiters(p, [depths[i] for i in order])))
    assert seen == {(0.2, 2, 6)}


def test_a_wall_is_named_last_and_the_deepest_wins():
    reader = ArbiterReader.__new__(ArbiterReader)
    reader._world = FakeWorld()
    assert tuple(reader.deepest_of(*arbiters([(100, 103), (0, 105)], [0.1, 0.3]))) == (0.3, 5, -1)
    assert tuple(reader.deepest_of(*arbiters([(103, 100)], [0.1]))) == (0.1, 0, 3)
