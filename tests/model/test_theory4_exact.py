"""The fourth theory pass's shortcut (issue 26) gives the very ranks of the code it replaces: the certificate's rank
repair (:meth:`sandbox.model.analysis.incremental.CertificateTracker._repair`) against a written-out copy of it as
it was, over random unions: cycles, recounts past the visit limit, spaced, squeezed and random ranks; the compiled
walk (:func:`sandbox.model.kernels.rank_repair`) and the Python one.

(The pass's other shortcut, the ideal twin's Laplacian by in-edge slot, was measured slower inside a run at 1,000
cars, 0.062 against 0.058 ms a tick, and no faster at 10,000, and was taken out.)
"""

from __future__ import annotations

import numpy as np
import pytest


def _repair_before(self, srcs, tgts):
    """CertificateTracker._repair as it was before this pass (main at 650de07), written out."""
    rank, limit, n, u = self.rank, max(self.n, 64), self.n, self.union
    visits = 0
    for s0, t0 in zip(srcs, tgts):
        stack = [(t0, int(rank[s0]) + 1)]
        while stack:
            v, r = stack.pop()
            if rank[v] >= r:
                continue
            if v == s0:
                return self._recount()
            rank[v] = r
            visits += 1
            if visits > limit:
                return self._recount()
            lo, hi = u.searchsorted((v * n, (v + 1) * n)).tolist()
            for c in (u[lo:hi] - v * n).tolist():
                if rank[c] <= r:
                    stack.append((c, r + 1))
    return True


def _tracker(rng: np.random.Generator, n: int, chain: bool):
    """A certificate tracker holding a random union of car edges and ranks, and new edges s -> t against them."""
    from sandbox.model.analysis.incremental import CertificateTracker, _unique_ints

    tr = CertificateTracker(n, 0.4, 1.2)
    if chain:  # long chains: the repair visits many cars (past the limit of max(n, 64) visits too)
        s = np.arange(n - 1)
        t = s + 1
    else:
        m = int(rng.integers(1, 4 * n))
        s, t = rng.integers(0, n, m), rng.integers(0, n, m)
        if rng.random() < 0.7:  # acyclic: every edge up the index order
            s, t = np.minimum(s, t), np.maximum(s, t)
            keep = s != t
            s, t = s[keep], t[keep]
    tr.union = _unique_ints((s * n + t).astype(np.int64))
    # ranks: a recount's (spaced) or compressed ones (consecutive), or random ones
    mode = rng.integers(0, 3)
    if mode == 0:
        tr._recount()
    elif mode == 1:
        tr.rank = np.arange(1, n + 1, dtype=np.int64)
    else:
        tr.rank = rng.integers(1, 3 * n, n).astype(np.int64)
    k = int(rng.integers(1, 12))
    fs, ft = rng.integers(0, n, k), rng.integers(0, n, k)
    keep = fs != ft
    fs, ft = fs[keep], ft[keep]
    keys = _unique_ints(np.concatenate((tr.union, fs * n + ft)).astype(np.int64))
    tr.union = keys
    tr._ends = np.concatenate((keys, [n * n]))
    against = np.flatnonzero(tr.rank[fs] >= tr.rank[ft])
    return tr, fs[against].tolist(), ft[against].tolist()


@pytest.mark.parametrize("compiled", [True, False])  # (sandbox.model.kernels.rank_repair, or the Python walk)
@pytest.mark.parametrize("seed", range(120))
def test_repair_is_the_repair_before(seed, compiled, monkeypatch):
    import copy

    from sandbox.model import kernels
    from sandbox.model.analysis.incremental import CertificateTracker

    if compiled and kernels.rank_repair is None:
        pytest.skip("sandbox.model._kernels is not built here")
    if not compiled:
        monkeypatch.setattr(kernels, "rank_repair", None)

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40)) if seed % 3 else int(rng.integers(60, 300))
    tr, srcs, tgts = _tracker(rng, n, chain=seed % 5 == 0)
    before = copy.deepcopy(tr)
    got = CertificateTracker._repair(tr, srcs, tgts)
    want = _repair_before(before, srcs, tgts)
    assert got == want
    assert tr.rank.tobytes() == before.rank.tobytes()
    assert (tr.levels is None) == (before.levels is None)
    if tr.levels is not None:
        assert tr.levels.tobytes() == before.levels.tobytes()
