"""Learning machines of the regions (Section 5.2.3): KNN regression, and its online errors.

The thesis (after Oudeyer et al. 2007) uses K-nearest-neighbour experts without giving
k; we use k = 5 neighbours, uniform weights, Euclidean distance on SM vectors scaled
to [0, 1] per dimension (otherwise x, y in [0, 8] would drown f in [0, 1)).

>>> import numpy as np
>>> knn = KNNExpert(k=1).fit(np.array([[0.0], [1.0]]), np.array([[10.0], [20.0]]))
>>> knn.predict(np.array([[0.9]]))
array([[20.]])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from latentim.iac.smoothed_progress import prediction_error

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class Expert(Protocol):
    """A region's learning machine: sklearn-style ``fit`` / ``predict``."""

    def fit(self, x: FloatArray, y: FloatArray) -> Expert: ...

    def predict(self, x: FloatArray) -> FloatArray: ...


def squared_distances(a: FloatArray, b: FloatArray) -> FloatArray:
    """Pairwise squared Euclidean distances ``[len(a), len(b)]`` (clipped at 0)."""
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    return np.maximum(d2, 0.0)


@dataclass
class KNNExpert:
    """Brute-force KNN regressor; inputs are multiplied by ``scale`` before distances.

    Brute force over a leaf (< 1000 exemplars) beats refitting a tree index at every
    step (docs/iac.md has the measurement).
    """

    k: int = 5
    scale: FloatArray | None = None
    # Growable buffers; the first ``_n`` rows are the stored exemplars (scaled inputs).
    _xbuf: FloatArray = field(default_factory=lambda: np.empty((0, 0)), repr=False)
    _ybuf: FloatArray = field(default_factory=lambda: np.empty((0, 0)), repr=False)
    _n: int = field(default=0, repr=False)

    def fit(self, x: FloatArray, y: FloatArray) -> KNNExpert:
        x = np.asarray(x, dtype=np.float64)
        self._xbuf = x * self.scale if self.scale is not None else x.copy()
        self._ybuf = np.array(y, dtype=np.float64)
        self._n = x.shape[0]
        return self

    def partial_fit(self, x: FloatArray, y: FloatArray) -> KNNExpert:
        """Add exemplars to the stored ones (what ``fit`` on all of them would give)."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        y = np.atleast_2d(np.asarray(y, dtype=np.float64))
        if self._n == 0:
            return self.fit(x, y)
        m = x.shape[0]
        if self._n + m > self._xbuf.shape[0]:
            cap = max(2 * self._xbuf.shape[0], self._n + m)
            self._xbuf = np.resize(self._xbuf, (cap, self._xbuf.shape[1]))
            self._ybuf = np.resize(self._ybuf, (cap, self._ybuf.shape[1]))
        self._xbuf[self._n : self._n + m] = x * self.scale if self.scale is not None else x
        self._ybuf[self._n : self._n + m] = y
        self._n += m
        return self

    @property
    def _x(self) -> FloatArray:
        return self._xbuf[: self._n]

    @property
    def _y(self) -> FloatArray:
        return self._ybuf[: self._n]

    @property
    def n_samples(self) -> int:
        return self._n

    def predict(self, x: FloatArray) -> FloatArray:
        """Mean outcome of the k nearest stored exemplars (all of them if fewer)."""
        if self.n_samples == 0:
            raise ValueError("KNNExpert has no exemplars to predict from")
        q = np.asarray(x, dtype=np.float64)
        if self.scale is not None:
            q = q * self.scale
        d2 = squared_distances(q, self._x)
        k = min(self.k, self.n_samples)
        if k < self.n_samples:
            idx = np.argpartition(d2, k - 1, axis=1)[:, :k]
        else:
            idx = np.broadcast_to(np.arange(self.n_samples), (q.shape[0], k))
        return self._y[idx].mean(axis=1)


def knn_online_errors(
    xs: FloatArray,
    y: FloatArray,
    rank: NDArray[np.integer],
    sides: NDArray[np.integer] | NDArray[np.bool_],
    k: int,
    max_columns: int = 64,
    d2: FloatArray | None = None,
) -> FloatArray:
    """Online KNN errors of hypothetical children, from one distance matrix.

    For each partition ``c`` of the exemplars (``sides[c, i]`` is the child of exemplar
    ``i``), the error of exemplar ``i`` (Eq. 5.1) is that of a KNN expert holding only
    the exemplars of its own child that come before it in ``rank`` order: the error
    it made before it was added, as if the child's expert had been trained one
    exemplar at a time (5.2.2). The first exemplar of a child has no prediction: NaN.
    ``rank`` is ``[n]`` (one order for every partition) or ``[n_partitions, n]``.

    Only the ``max_columns`` nearest neighbours of each exemplar are scanned, for all
    partitions at once; rows that do not find k valid neighbours there fall back to
    an exact masked search, so the result does not depend on ``max_columns``.

    ``xs`` must already be scaled; returns ``[n_partitions, n]``.
    """
    xs = np.asarray(xs, dtype=np.float64)
    n = xs.shape[0]
    sides = np.atleast_2d(np.asarray(sides)).astype(np.int8)
    ranks = np.broadcast_to(np.asarray(rank), sides.shape)
    out = np.full(sides.shape, np.nan)
    if n < 2:
        return out
    d2 = squared_distances(xs, xs) if d2 is None else d2.copy()
    np.fill_diagonal(d2, np.inf)
    n_cols = min(max_columns, n - 1)
    if n_cols < n - 1:
        nbr = np.argpartition(d2, n_cols - 1, axis=1)[:, :n_cols]
    else:
        nbr = np.broadcast_to(np.arange(n), (n, n))[~np.eye(n, dtype=bool)].reshape(n, n - 1)
    order = np.argsort(np.take_along_axis(d2, nbr, axis=1), axis=1, kind="stable")
    nbr = np.take_along_axis(nbr, order, axis=1)
    # valid[c, i, p]: the p-th nearest neighbour of i is in i's child and came before i.
    rank_arr = np.asarray(rank)
    if rank_arr.ndim == 1:  # one training order for all partitions: compare once
        earlier = (rank_arr[nbr] < rank_arr[:, None])[None]
    else:
        earlier = ranks[:, nbr] < ranks[:, :, None]
    valid = earlier & (sides[:, nbr] == sides[:, :, None])
    counts = np.cumsum(valid, axis=2, dtype=np.int32)
    ok = counts[:, :, -1] >= k
    take = (valid & (counts <= k)).astype(np.float64)
    # pred[c, i] = mean outcome of the k selected neighbours: a batched matmul over i.
    pred = np.matmul(take.transpose(1, 0, 2), y[nbr]).transpose(1, 0, 2) / k
    out[ok] = prediction_error(np.broadcast_to(y, pred.shape)[ok], pred[ok])
    # Exact fallback, child by child: a row only needs the columns of its own child.
    for c in np.flatnonzero(~ok.all(axis=1)):
        for side in (0, 1):
            rows = np.flatnonzero(~ok[c] & (sides[c] == side))
            if rows.size:
                cols = np.flatnonzero(sides[c] == side)
                out[c, rows] = _exact_online_errors(d2, y, ranks[c], rows, cols, k)
    return out


def _exact_online_errors(
    d2: FloatArray,
    y: FloatArray,
    rank: NDArray[np.integer],
    rows: IntArray,
    cols: IntArray,
    k: int,
) -> FloatArray:
    """Online errors of exemplars ``rows`` against the earlier ones among ``cols`` (full scan)."""
    dist = np.where(rank[cols][None, :] < rank[rows][:, None], d2[np.ix_(rows, cols)], np.inf)
    kk = min(k, cols.size)
    if kk < cols.size:
        idx = np.argpartition(dist, kk - 1, axis=1)[:, :kk]
    else:
        idx = np.broadcast_to(np.arange(cols.size), (rows.size, kk))
    finite = np.isfinite(np.take_along_axis(dist, idx, axis=1))
    n_found = finite.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        pred = np.einsum("rk,rkd->rd", finite, y[cols][idx]) / n_found[:, None]
    err = prediction_error(y[rows], pred)
    err[n_found == 0] = np.nan
    return err
