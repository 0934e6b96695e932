"""``np.bincount(bins, weights=v, minlength=m)[rows]`` for one ``bins`` array and many ``v``, bit for bit.

Pure numpy/scipy. ``np.bincount`` adds each value to its bin in the order of the values, starting from +0.0;
per call it scans the bins twice (their lowest and highest) and fills every bin. With the bins fixed (a graph's
targets or a formation's levels kept from tick to tick) the same sums are a product with a CSR matrix whose row
``r`` lists the values of bin ``rows[r]`` in their order (a stable sort of the bins) with coefficient 1.0: scipy's
``csr_matvec`` starts each row at the output's +0.0 and adds ``1.0 * v[j]`` (that is ``v[j]``, NaN and -0.0
included: the product by 1.0 is exact) in row order, as bincount does (one sum per bin, in the values' order, both
left to right, the running sum first). :func:`supported` checks that on this build (a compiler that fused the
product and the sum or reordered them would be caught there) and the users fall back to bincount otherwise.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BinSums", "supported"]

_OK: bool | None = None


def _matvec():
    from scipy.sparse import _sparsetools  # (scipy's own CSR kernels; imported on first use)

    return _sparsetools.csr_matvec


def supported() -> bool:
    """Whether :class:`BinSums` gives bincount's bits on this build (checked once, on values that tell)."""
    global _OK
    if _OK is None:
        try:
            neg_nan = np.copysign(np.nan, -1.0)
            v = np.array([1e16, 1.0, -1e16, 1.0, np.nan, neg_nan, -0.0, -0.0, 0.1, 0.2, 0.3, neg_nan, np.nan,
                          np.inf, -np.inf, 3.0])
            bins = np.array([0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 3, 4, 4, 5, 5, 6])
            want = np.bincount(bins, weights=v, minlength=8)
            got = BinSums(bins, 8, _checked=True)(v)
            _OK = got.tobytes() == want.tobytes()
        except Exception:  # (no such kernel in this scipy: bincount)
            _OK = False
    return _OK


class BinSums:
    """``np.bincount(bins, weights=v, minlength)[rows]`` (``rows``: every bin when None) for float64 ``v`` as long as
    ``bins`` (module docstring). ``bins`` are non-negative integers below ``minlength``: checked here (else
    ValueError: the caller keeps bincount)."""

    def __init__(self, bins: np.ndarray, minlength: int, rows: np.ndarray | None = None, *, _checked: bool = False):
        bins = np.asarray(bins)
        if bins.ndim != 1 or bins.dtype.kind not in "iu" or (bins.shape[0] and (int(bins.min()) < 0
                                                                              or int(bins.max()) >= minlength)):
            raise ValueError("bins: non-negative integers below minlength expected")
        counts = np.bincount(bins, minlength=minlength)
        order = np.argsort(bins, kind="stable").astype(np.int64)
        if rows is None:
            self.n_rows = int(minlength)
            ptr_counts = counts
        else:
            rows = np.asarray(rows, dtype=np.int64)
            if rows.shape[0] and (np.any(np.diff(rows) <= 0) or int(rows[0]) < 0 or int(rows[-1]) >= minlength):
                raise ValueError("rows: increasing bins expected")
            keep = np.zeros(minlength, dtype=bool)
            keep[rows] = True
            order = order[keep[bins[order]]]
            self.n_rows = int(rows.shape[0])
            ptr_counts = counts[rows]
        self.indptr = np.zeros(self.n_rows + 1, dtype=np.int64)
        np.cumsum(ptr_counts, out=self.indptr[1:])
        self.cols = order
        self.ones = np.ones(order.shape[0])
        self.n_values = int(bins.shape[0])
        self.bins, self.minlength, self.rows = bins, int(minlength), rows
        self._kernel = _matvec()

    def of_float64(self, v: np.ndarray) -> np.ndarray:
        """``self(v)`` for a ``v`` the caller knows to be float64 and as long as the bins (no checks: the kernel reads
        ``n_values`` values)."""
        out = np.zeros(self.n_rows)
        self._kernel(self.n_rows, self.n_values, self.indptr, self.cols, self.ones, v, out)
        return out

    def __call__(self, v: np.ndarray) -> np.ndarray:
        if not (isinstance(v, np.ndarray) and v.dtype == np.float64 and v.shape == (self.n_values,)):
            out = np.bincount(self.bins, weights=v, minlength=self.minlength)  # (anything else: bincount, as it is)
            return out if self.rows is None else out[self.rows]
        return self.of_float64(v)
