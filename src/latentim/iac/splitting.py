"""How a region is cut in two (Section 5.2.2): V-IAC (variance) and PE-IAC (potential error).

Both rules try the same candidate cuts (``n_cut_values`` per SM dimension) and return
the one with the smallest score; a split rule is anything with ``find_split``.

>>> import numpy as np
>>> x = np.array([[0.0], [1.0], [2.0], [3.0]])
>>> y = np.array([[0.0], [0.0], [5.0], [5.0]])
>>> VarianceSplit(n_cut_values=3).find_split(x, y, np.arange(4)).value
1.5
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from latentim.config.iac import PE_AGGREGATES, PEAggregate
from latentim.iac.experts import knn_online_errors

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Split:
    """A chosen cut: exemplars with ``x[:, dim] < value`` go left, the others right.

    ``left_errors`` / ``right_errors`` are the children's online errors in collection
    order (PE-IAC only; NaN where a child's expert had nothing to predict from).
    """

    dim: int
    value: float
    score: float
    left_errors: FloatArray | None = None
    right_errors: FloatArray | None = None


class SplitRule(Protocol):
    """Choose where to cut a region from its exemplars (``order``: collection time)."""

    def find_split(
        self, x: FloatArray, y: FloatArray, order: NDArray[np.integer]
    ) -> Split | None: ...


def candidate_cuts(
    values: FloatArray, n_cut_values: int, placement: Literal["quantile", "uniform"] = "quantile"
) -> FloatArray:
    """Up to ``n_cut_values`` cut values along one dimension that leave both sides non-empty.

    ``quantile``: midpoints between the sorted values at positions ``round(i n / (m+1))``,
    i = 1..m (the sorted set split "from different cutting values", 5.2.2);
    ``uniform``: evenly spaced inside ``(min, max)``.
    """
    v = np.sort(np.asarray(values, dtype=np.float64))
    n = v.size
    if n < 2 or v[0] == v[-1]:
        return np.empty(0)
    m = n_cut_values
    if placement == "quantile":
        pos = np.clip(np.round(np.arange(1, m + 1) * n / (m + 1)).astype(int), 1, n - 1)
        cuts = 0.5 * (v[pos - 1] + v[pos])
    else:
        cuts = v[0] + (v[-1] - v[0]) * np.arange(1, m + 1) / (m + 1)
    cuts = np.unique(cuts)
    # A cut equal to the smallest value would leave the left side empty (ties at a wall).
    return cuts[(cuts > v[0]) & (cuts <= v[-1])]


def weighted_variance_scores(y: FloatArray, left: NDArray[np.bool_]) -> FloatArray:
    """V-IAC criterion (Oudeyer et al. 2007, 5.2.2): ``|L| Var(S_L) + |R| Var(S_R)``.

    Variances of S(t+1) summed over its components; ``left`` is ``[n_cuts, n]``.
    """
    y = np.asarray(y, dtype=np.float64)
    y = y - y.mean(axis=0)  # shift-invariant; improves the precision of the sums
    lf = left.astype(np.float64)
    n_l = lf.sum(axis=1)
    n_r = y.shape[0] - n_l
    s_l, q_l = lf @ y, lf @ (y * y)
    s_r, q_r = y.sum(0) - s_l, (y * y).sum(0) - q_l
    with np.errstate(invalid="ignore", divide="ignore"):
        ss_l = (q_l - s_l**2 / n_l[:, None]).sum(axis=1)
        ss_r = (q_r - s_r**2 / n_r[:, None]).sum(axis=1)
    return ss_l + ss_r


def potential_errors(
    online_errors: FloatArray,
    left: NDArray[np.bool_],
    aggregate: PEAggregate = "min_child_mean",
) -> FloatArray:
    """PE-IAC's ``pe_{j,i}`` for each cut (5.2.2), in one of its three readings.

    "The sum of the errors of each child region is divided into the length of the
    exemplar set, and the minimum of these two values is taken"; "the pair with the
    lowest total potential error is selected". With ``n`` the size of the region being
    split and ``|L|``, ``|R|`` its children's sizes:

    * ``'min_child'``: ``min(sum_L e / n, sum_R e / n)`` (the set = the parent's);
    * ``'sum_children'``: ``(sum_L e + sum_R e) / n`` (the pair's total);
    * ``'min_child_mean'``: ``min(sum_L e / |L|, sum_R e / |R|)`` (the set = the
      child's own: each child's mean error; an empty child counts as +inf).

    A child's first exemplar (no prediction, NaN) adds 0 to its sum and 1 to its size.
    """
    e = np.nan_to_num(online_errors, nan=0.0)
    n = e.shape[1]
    if aggregate == "min_child_mean":
        n_l = left.sum(axis=1)
        n_r = n - n_l
        sum_l, sum_r = (e * left).sum(axis=1), (e * ~left).sum(axis=1)
        mean_l = np.where(n_l > 0, sum_l / np.maximum(n_l, 1), np.inf)
        mean_r = np.where(n_r > 0, sum_r / np.maximum(n_r, 1), np.inf)
        return np.minimum(mean_l, mean_r)
    if aggregate not in ("min_child", "sum_children"):
        raise ValueError(f"aggregate must be one of {PE_AGGREGATES}, got {aggregate!r}")
    # these two expressions are kept as first written: stored runs stay bit for bit
    sum_l = (e * left).sum(axis=1) / n
    sum_r = (e * ~left).sum(axis=1) / n
    return np.minimum(sum_l, sum_r) if aggregate == "min_child" else sum_l + sum_r


@dataclass(frozen=True)
class VarianceSplit:
    """V-IAC: the cut minimising the cardinality-weighted variance of S(t+1)."""

    n_cut_values: int = 10
    placement: Literal["quantile", "uniform"] = "quantile"

    def find_split(self, x: FloatArray, y: FloatArray, order: NDArray[np.integer]) -> Split | None:
        best: Split | None = None
        for dim in range(x.shape[1]):
            cuts = candidate_cuts(x[:, dim], self.n_cut_values, self.placement)
            if cuts.size == 0:
                continue
            left = x[None, :, dim] < cuts[:, None]
            scores = weighted_variance_scores(y, left)
            i = int(np.argmin(scores))
            if best is None or scores[i] < best.score:
                best = Split(dim=dim, value=float(cuts[i]), score=float(scores[i]))
        return best


@dataclass(frozen=True)
class PotentialErrorSplit:
    """PE-IAC: the cut whose hypothetical children's online KNN errors are smallest.

    For every dimension and candidate cut, each child's expert is trained one
    exemplar at a time (``online_order='time'``: in collection order; ``'sorted'``:
    along the cut dimension), its error on each exemplar recorded before adding it;
    all of it comes from one distance matrix of the region.
    """

    k: int = 5
    scale: FloatArray | None = None
    n_cut_values: int = 10
    placement: Literal["quantile", "uniform"] = "quantile"
    online_order: Literal["time", "sorted"] = "time"
    aggregate: PEAggregate = "min_child_mean"
    max_columns: int = 64

    def find_split(self, x: FloatArray, y: FloatArray, order: NDArray[np.integer]) -> Split | None:
        xs = x * self.scale if self.scale is not None else x
        time_rank = np.argsort(np.argsort(order, kind="stable"), kind="stable")
        dims, values, lefts, ranks = [], [], [], []
        for dim in range(x.shape[1]):
            cuts = candidate_cuts(x[:, dim], self.n_cut_values, self.placement)
            dims += [dim] * cuts.size
            values += cuts.tolist()
            lefts.append(x[None, :, dim] < cuts[:, None])
            if self.online_order == "sorted":
                # along the cut dimension; ties keep collection order
                along = np.argsort(np.lexsort((time_rank, x[:, dim])), kind="stable")
                ranks.append(np.broadcast_to(along, (cuts.size, x.shape[0])))
        if not dims:
            return None
        left = np.concatenate(lefts)
        rank = np.concatenate(ranks) if ranks else time_rank
        errors = knn_online_errors(xs, y, rank, ~left, self.k, max_columns=self.max_columns)
        scores = potential_errors(errors, left, self.aggregate)
        best = int(np.argmin(scores))  # first minimum: lowest dimension, then lowest cut
        go_left = left[best]
        by_time = np.argsort(order, kind="stable")
        return Split(
            dim=dims[best],
            value=float(values[best]),
            score=float(scores[best]),
            left_errors=errors[best][by_time[go_left[by_time]]],
            right_errors=errors[best][by_time[~go_left[by_time]]],
        )
