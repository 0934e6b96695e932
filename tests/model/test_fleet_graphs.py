"""Sensing, graphs and levels with a fleet that changes (issue 22, items 1 and 3; docs/fleet-engine.md).

Head cars (nobody ahead in the Y cone) and hops from the nearest head are
checked on hand-built graphs; the virtual leader is checked against eq. (2);
the sensing cache, given each tick's car ids, must give exactly what a fresh
computation gives while cars enter and leave, and must not re-query the k-d
tree when cars only leave.
"""

from __future__ import annotations

import numpy as np
import pytest

from sandbox.model.graphs import NodeLayout, levels_by_hops, make_graph
from sandbox.model.heads import find_heads, head_components, hop_levels, virtual_leader_edges, virtual_leaders
from sandbox.model.laws import y_acceleration
from sandbox.model.sensing import SensingCache, SensingParams, sense
from sandbox.model.verlet import VerletPairs, candidate_pairs, fleet_change


def E(*pairs):
    a = np.array([p[0] for p in pairs], dtype=np.int64)
    b = np.array([p[1] for p in pairs], dtype=np.int64)
    return a, b


# -- heads and hops on hand-built graphs ---------------------------------------------


def test_two_platoons_have_two_heads_and_their_own_levels():
    src, tgt = E((0, 1), (1, 2), (3, 4))
    h = hop_levels(src, tgt, 5)
    assert h.is_head.tolist() == [True, False, False, True, False]
    assert h.level.tolist() == [1, 2, 3, 1, 2]
    assert h.head.tolist() == [0, 0, 0, 3, 3]
    count, labels = head_components(src, tgt, 5)
    assert count == 2 and labels[0] == labels[2] != labels[3] == labels[4]


def test_a_car_counts_hops_from_its_nearest_head():
    # Car 2 senses head 0 directly and head 1 through car 3: it is one hop from head 0.
    src, tgt = E((0, 2), (1, 3), (3, 2), (2, 4))
    h = hop_levels(src, tgt, 5)
    assert h.is_head.tolist() == [True, True, False, False, False]
    assert h.level.tolist() == [1, 1, 2, 2, 3]
    assert h.head.tolist() == [0, 1, 0, 1, 0]
    assert head_components(src, tgt, 5)[0] == 1


def test_ties_between_heads_go_to_the_lowest_row():
    src, tgt = E((4, 2), (1, 2))
    h = hop_levels(src, tgt, 5)
    assert h.head.tolist() == [0, 1, 1, 3, 4] and h.level.tolist() == [1, 1, 2, 1, 1]


def test_no_edges_every_car_is_a_head_and_no_car_is_nothing():
    h = hop_levels(np.zeros(0), np.zeros(0), 3)
    assert h.is_head.all() and h.level.tolist() == [1, 1, 1] and h.head.tolist() == [0, 1, 2]
    h0 = hop_levels(np.zeros(0), np.zeros(0), 0)
    assert h0.level.shape == (0,) and head_components(np.zeros(0), np.zeros(0), 0)[0] == 0


def test_a_cycle_without_a_head_has_no_level():
    src, tgt = E((0, 1), (1, 0), (2, 0))
    h = hop_levels(src, tgt, 3)
    assert h.is_head.tolist() == [False, False, True]
    assert h.level.tolist() == [2, 3, 1] and h.head.tolist() == [2, 2, 2]
    h = hop_levels(*E((0, 1), (1, 0)), 2)
    assert h.level.tolist() == [0, 0] and h.head.tolist() == [-1, -1]


@pytest.mark.parametrize("seed", range(5))
def test_hop_levels_equal_levels_by_hops_on_random_acyclic_graphs(seed):
    rng = np.random.default_rng(seed)
    n = 60
    y = rng.permutation(n).astype(float)  # edges from the car further ahead (larger y) only: acyclic
    a, b = rng.integers(0, n, 200), rng.integers(0, n, 200)
    keep = y[a] > y[b]
    src, tgt = a[keep], b[keep]
    h = hop_levels(src, tgt, n)
    assert np.array_equal(h.is_head, find_heads(src, tgt, n))
    assert np.array_equal(h.level, levels_by_hops(src, tgt, np.flatnonzero(h.is_head), n))
    assert np.all(h.level >= 1) and np.all(h.is_head[h.head])
    # The named head is at exactly level - 1 hops: BFS from it alone reaches the car at that depth.
    for i in rng.choice(n, 10, replace=False):
        alone = levels_by_hops(src, tgt, np.array([h.head[i]]), n)
        assert alone[i] == h.level[i]


# -- the virtual leader and the layout --------------------------------------------------


@pytest.mark.parametrize("g_y", [0.0, 8.0])
def test_a_head_behind_its_virtual_leader_tracks_the_free_speed_without_spacing_pull(g_y):
    W, b, k, v_free = 1.0, 0.4, 0.05, 25.0
    y = np.array([100.0, 90.0, 0.0, -9.0])
    vy = np.array([20.0, 21.0, 30.0, 29.0])
    src, tgt = E((0, 1), (2, 3))  # two platoons: heads 0 and 2
    h = hop_levels(src, tgt, 4)
    heads = np.flatnonzero(h.is_head)
    layout = NodeLayout(4, n_virtual=heads.shape[0])
    ls, lt, lw = virtual_leader_edges(heads, layout.virtual_leader(0), W)
    g = make_graph(np.r_[src, ls], np.r_[tgt, lt], np.r_[np.full(src.shape[0], W), lw], layout.size)
    y_nodes, v_nodes = np.zeros(layout.size), np.zeros(layout.size)
    y_nodes[layout.cars], v_nodes[layout.cars] = y, vy
    y_nodes[layout.virtual_leaders], v_nodes[layout.virtual_leaders] = virtual_leaders(y[heads], g_y, W, v_free)
    a = y_acceleration(g, y_nodes, v_nodes, 4, k, b, g_y)
    assert a[heads] == pytest.approx(b * W * (v_free - vy[heads]), abs=1e-12)
    # The followers feel their head as today: -k W (y_i - y_j + g_y / W) - b W (v_i - v_j).
    assert a[1] == pytest.approx(-k * W * (y[1] - y[0]) - b * W * (vy[1] - vy[0]) - k * g_y, abs=1e-12)


def test_the_layout_without_virtual_leaders_is_today_s():
    for n, o in ((0, 0), (5, 0), (5, 3)):
        lay = NodeLayout(n, o)
        assert lay.size == 3 * n + 1 + o and lay.obstacles == slice(3 * n + 1, 3 * n + 1 + o)
        assert lay.virtual_leaders == slice(lay.size, lay.size)
    lay = NodeLayout(2, 1, n_virtual=2)
    assert lay.size == 10 and lay.virtual_leader(1) == 9 and lay.obstacle(0) == 7
    assert [lay.label(i, [11, 12]) for i in range(10)] == [11, 12, 0, "B1", "B2", "BR1", "BR2", "O0", "V0", "V1"]


# -- sensing with a fleet that changes -------------------------------------------------


P = SensingParams(y_cone_deg=120.0, y_range_m=15.0, x_cone_deg=180.0, x_range_m=6.0, level_tol_m=1.0, W=1.0)


def _same(a, b) -> bool:
    a, b = a.canonical(), b.canonical()
    return (np.array_equal(a.src, b.src) and np.array_equal(a.tgt, b.tgt)
            and np.allclose(a.w, b.w, rtol=0, atol=1e-12))


def _platoon(rng):
    lv = np.repeat(np.arange(8), 4)
    x = 4.0 * np.tile(np.arange(1, 5), 8) + rng.uniform(-0.3, 0.3, lv.size)
    y = 10.0 * (8 - lv) + rng.uniform(-0.3, 0.3, lv.size)
    return x, y, 20.0


@pytest.mark.parametrize("level_rule", ["longest", "hops"])
def test_cached_sensing_with_entries_and_exits_equals_fresh_sensing(level_rule):
    rng = np.random.default_rng(5)
    p = P._replace(level_rule=level_rule)
    x, y, width = _platoon(rng)
    ids = np.arange(x.size)
    next_id = ids.size
    cache = SensingCache()
    kinds = {"enter": 0, "leave": 0, "swap": 0}
    for tick in range(240):
        x = x + rng.normal(0, 0.001, x.size)
        y = y + 1.0 + rng.normal(0, 0.001, x.size)
        event = ("leave", "enter", "swap", None, None, None)[tick % 6] if tick > 3 else None
        if event in ("leave", "swap") and ids.size > 4:
            keep = np.arange(ids.size) != rng.integers(ids.size)
            x, y, ids = x[keep], y[keep], ids[keep]
        if event in ("enter", "swap"):
            # A car enters behind the last row, at a lateral slot (new id, last row).
            x = np.r_[x, 4.0 * rng.integers(1, 5) + rng.uniform(-0.3, 0.3)]
            y = np.r_[y, y.min() - 10.0 + rng.uniform(-0.3, 0.3)]
            ids = np.r_[ids, next_id]
            next_id += 1
        if event:
            kinds[event] += 1
        n = x.size
        left, right = np.zeros(n), np.full(n, width)
        got = sense(x, y, left, right, NodeLayout(n), p, cache, ids=ids)
        want = sense(x, y, left, right, NodeLayout(n), p)
        assert _same(got.y, want.y) and _same(got.x, want.x), tick
        assert np.array_equal(got.levels, want.levels), tick
        assert np.array_equal(got.leftmost, want.leftmost) and np.array_equal(got.rightmost, want.rightmost)
    assert min(kinds.values()) > 30
    assert cache.fleet_changes == sum(kinds.values())
    # Between changes the graphs are still reused; with a change on every other tick or so the back-off (a
    # change counts as a failed reuse, so the costly margins are not computed for ticks that change again)
    # leaves few reuses: sensing equals fresh sensing either way (above).
    assert cache.reuses > 0
    # No change re-queries the k-d tree: exits renumber the list, entries extend it with the entered cars' pairs
    # (the graphs above equal fresh sensing at every tick, so the extended list held every pair it had to).
    assert cache.verlet.renumbered == sum(kinds.values())
    assert cache.verlet.extended == kinds["enter"] + kinds["swap"]
    assert cache.queries <= 5


def test_a_swap_that_keeps_the_count_is_not_mistaken_for_the_same_cars():
    rng = np.random.default_rng(2)
    x, y, width = _platoon(rng)
    n = x.size
    ids = np.arange(n)
    cache = SensingCache()
    left, right = np.zeros(n), np.full(n, width)
    sense(x, y, left, right, NodeLayout(n), P, cache, ids=ids)
    sense(x, y, left, right, NodeLayout(n), P, cache, ids=ids)  # reused
    reuses = cache.reuses
    # Car 0 (the front) leaves and a car enters at the back: same count, other cars, other graph.
    x2, y2 = np.r_[x[1:], 6.0], np.r_[y[1:], y.min() - 10.0]
    ids2 = np.r_[ids[1:], n]
    got = sense(x2, y2, left, right, NodeLayout(n), P, cache, ids=ids2)
    want = sense(x2, y2, left, right, NodeLayout(n), P)
    assert cache.reuses == reuses and cache.fleet_changes == 1
    assert _same(got.y, want.y) and np.array_equal(got.levels, want.levels)


def test_verlet_list_renumbered_on_exits_stays_a_superset():
    rng = np.random.default_rng(9)
    x, y = rng.uniform(0, 30, 80), rng.uniform(0, 300, 80)
    ids = np.arange(80) * 3  # any ascending ids
    v = VerletPairs(skin_m=2.0)
    v.follow(ids)
    v.pairs(x, y, 10.0)
    assert v.queries == 1
    keep = rng.random(80) > 0.3
    x, y, ids2 = x[keep] + 0.2, y[keep] + 0.5, ids[keep]  # a common motion: still valid
    ch = v.follow(ids2)
    assert ch.left == int((~keep).sum()) and ch.entered == 0
    a, b = v.pairs(x, y, 10.0)
    assert v.queries == 1 and v.renumbered == 1
    want = set(zip(*candidate_pairs(x, y, 10.0)))
    assert want <= set(zip(a.tolist(), b.tolist()))
    # Entries (one, then many at once, with pairs among themselves): the list is extended, not queried afresh,
    # and still holds every pair closer than the radius.
    x, y, ids3 = np.r_[x, 5.0], np.r_[y, 10.0], np.r_[ids2, 1000]
    v.follow(ids3)
    a, b = v.pairs(x, y, 10.0)
    assert v.queries == 1 and v.extended == 1
    assert set(zip(*candidate_pairs(x, y, 10.0))) <= set(zip(a.tolist(), b.tolist()))
    x, y = np.r_[x, rng.uniform(0, 30, 20)] + 0.3, np.r_[y, rng.uniform(0, 20, 20)] + 0.4
    v.follow(np.r_[ids3, 1001 + np.arange(20)])
    a, b = v.pairs(x, y, 10.0)
    assert v.queries == 1 and v.extended == 2 and np.all(a < b)
    got = set(zip(a.tolist(), b.tolist()))
    assert set(zip(*candidate_pairs(x, y, 10.0))) <= got and len(got) == a.size  # a superset, no duplicates
    x[-1] += 1.5  # one car moves more than half the skin: the list is queried afresh
    v.pairs(x, y, 10.0)
    assert v.queries == 2


def test_fleet_change_matches_rows_and_remaps_values():
    ch = fleet_change(np.array([1, 4, 6, 9]), np.array([4, 9, 11]))
    assert ch.old_rows.tolist() == [1, 3] and ch.new_rows.tolist() == [0, 1]
    assert (ch.entered, ch.left, ch.n_new) == (1, 2, 3)
    assert ch.remap(np.array([10, 40, 60, 90]), -1).tolist() == [40, 90, -1]


def test_passing_unchanged_ids_changes_nothing():
    """Wiring ``ids=`` into the tick must keep every closed run as it is: same graphs, same cache work."""
    rng = np.random.default_rng(4)
    x, y, width = _platoon(rng)
    n = x.size
    ids = np.arange(n) + 1
    with_ids, without = SensingCache(), SensingCache()
    left, right = np.zeros(n), np.full(n, width)
    for _ in range(120):
        x = x + rng.normal(0, 0.003, n)
        y = y + 1.0 + rng.normal(0, 0.003, n)
        a = sense(x, y, left, right, NodeLayout(n), P, with_ids, ids=ids)
        b = sense(x, y, left, right, NodeLayout(n), P, without)
        assert _same(a.y, b.y) and _same(a.x, b.x) and np.array_equal(a.levels, b.levels)
    assert with_ids.fleet_changes == 0
    assert (with_ids.reuses, with_ids.queries) == (without.reuses, without.queries) and without.reuses > 20


def test_a_road_that_empties_and_fills_again_is_sensed_as_fresh():
    """Found by the fundamental-diagram sweep (IDM at 800 veh/h): every car left, then one entered, and the
    cache's pair list mapped its tree rows through an empty renumbering (IndexError)."""
    rng = np.random.default_rng(3)
    x, y, width = _platoon(rng)
    ids = np.arange(x.size)
    cache = SensingCache()

    def both(x, y, ids):
        n = x.size
        left, right = np.zeros(n), np.full(n, width)
        got = sense(x, y, left, right, NodeLayout(n), P, cache, ids=ids)
        want = sense(x, y, left, right, NodeLayout(n), P)
        assert _same(got.y, want.y) and np.array_equal(got.levels, want.levels)

    both(x, y, ids)
    both(x + 0.001, y + 1.0, ids)
    both(np.zeros(0), np.zeros(0), ids[:0])  # everybody left
    both(np.array([8.0]), np.array([0.0]), np.array([ids.size]))  # a car enters an empty road
    both(np.array([8.0, 4.0]), np.array([1.0, -20.0]), np.array([ids.size, ids.size + 1]))
