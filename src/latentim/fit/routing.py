"""(S, A) routing of the region labels: which region a point belongs to, told by (S, A) alone.

The thesis's probe (Section 8.2) sends every point to the forward model of its own region.
A point's region label is computed from its own effect where the regions are cut on it
(EffectIM: a GMM on E; LatentIM: a GMM on the VAE of (S, A, E)), so that probe is told part
of the answer it scores (issue 22). The routed probe sends each point instead to the region
a classifier predicts from x = (S, A), the 13 scaled inputs every forward model sees.

The routed label of a point is an **out-of-fold** prediction (scikit-learn's
``cross_val_predict``): the classifier that routes it never saw its label. The folds are
``StratifiedKFold(5, shuffle=True)`` seeded per label array from the root seed; where a
region has fewer than 5 points the folds drop to that count (at least 2), and where one has
a single point, to a plain shuffled ``KFold(5)`` (stratification is impossible then).

The classifier is ``KNeighborsClassifier`` (k = 15 neighbours, uniform votes, Euclidean, a
k-d tree): nonparametric like the thesis's Chapter 5 experts (a region's label is often a
patchy, nonlinear function of (S, A)), with no training randomness and no tuning, and its
answer (exact distances, a vote) does not depend on the number of threads. It runs under
threadpoolctl at one thread anyway. Ties of the vote go to the lower label (scikit-learn's).

>>> x = np.repeat(np.eye(2), 20, axis=0) + 0.01 * np.arange(40)[:, None]
>>> labels = np.repeat([0, 1], 20)
>>> r = route_out_of_fold(x, labels, seed=0)
>>> r.accuracy, r.folds, r.splitter
(1.0, 5, 'StratifiedKFold')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from latentim.contract import former_seed_name

if TYPE_CHECKING:
    import pandas as pd

ROUTING_NEIGHBOURS = 15  # k of the k-NN router
ROUTING_FOLDS = 5
CLASSIFIER_NAME = f"KNeighborsClassifier(n_neighbors={ROUTING_NEIGHBOURS}, algorithm=kd_tree)"


@dataclass(frozen=True)
class RoutedLabels:
    """One label array's out-of-fold routing: the routed labels [N] and how they were made."""

    routed: np.ndarray  # [N] int64, labels predicted from (S, A), out of fold
    accuracy: float  # share of points routed to their own region
    folds: int
    splitter: str  # "StratifiedKFold" or "KFold"
    neighbours: int  # k actually used (at most the smallest training fold)


def route_out_of_fold(
    x: np.ndarray,
    labels: np.ndarray,
    seed: int,
    folds: int = ROUTING_FOLDS,
    neighbours: int = ROUTING_NEIGHBOURS,
) -> RoutedLabels:
    """Predict every point's label from ``x`` by a k-NN classifier that never saw it.

    ``x``: [N, d] (S, A), scaled; ``labels``: [N] integer region labels; ``seed`` seeds the
    folds' shuffle. ValueError (one line, naming the argument) on unusable input.
    """
    from sklearn.model_selection import KFold, StratifiedKFold, cross_val_predict
    from sklearn.neighbors import KNeighborsClassifier
    from threadpoolctl import threadpool_limits

    x = np.asarray(x, dtype=np.float64)
    labels = np.asarray(labels)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"x: shape {x.shape}, expected [N, d] with N >= 2")
    if labels.shape != (len(x),) or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(
            f"labels: shape {labels.shape}, dtype {labels.dtype}; expected [{len(x)}] integers"
        )
    if not np.isfinite(x).all():
        raise ValueError("x: holds NaN or infinite values")
    if folds < 2:
        raise ValueError(f"folds = {folds}: must be >= 2")
    smallest = int(np.unique(labels, return_counts=True)[1].min())
    n_folds = min(folds, len(x))
    splitter: KFold | StratifiedKFold
    if smallest >= 2:
        n_folds = min(n_folds, smallest)
        splitter = StratifiedKFold(n_splits=n_folds, shuffle=True, random_state=seed)
    else:  # a region of one point cannot be in every fold's training part
        splitter = KFold(n_splits=n_folds, shuffle=True, random_state=seed)
    # the smallest training part bounds k (scikit-learn refuses more neighbours than points)
    train_sizes = [len(train) for train, _ in splitter.split(x, labels)]
    k = max(1, min(neighbours, min(train_sizes)))
    classifier = KNeighborsClassifier(n_neighbors=k, algorithm="kd_tree")
    with threadpool_limits(limits=1):
        routed = cross_val_predict(classifier, x, labels, cv=splitter, n_jobs=1)
    routed = np.asarray(routed, dtype=np.int64)
    return RoutedLabels(
        routed=routed,
        accuracy=float(np.mean(routed == labels)),
        folds=n_folds,
        splitter=type(splitter).__name__,
        neighbours=k,
    )


def route_label_arrays(
    x: np.ndarray,
    labels: dict[tuple[str, int], np.ndarray],
    seed: int,
    cache: dict[tuple[str, int], tuple[np.ndarray, RoutedLabels]] | None = None,
) -> tuple[dict[str, np.ndarray], pd.DataFrame]:
    """Route every label array: (``{routed_<method>_k<K>: [N] int64}``, one row per array of
    :data:`~latentim.contract.ROUTING_COLUMNS`). Each array's folds take their own seed,
    derived from the root ``seed`` and the array's name (``routing.<method>.k<K>``).

    ``cache`` keeps each array's routing for a later call with the same labels (the VAE
    seed study's folders share every non-latent label array with the main one)."""
    import pandas as pd

    from latentim.contract import ROUTING_COLUMNS, labels_key, routed_key
    from latentim.fit.seeding import derive_seed

    arrays: dict[str, np.ndarray] = {}
    rows = []
    for method, k in labels:
        known = cache.get((method, k)) if cache is not None else None
        if known is not None and np.array_equal(known[0], labels[(method, k)]):
            r = known[1]
        else:
            r = route_out_of_fold(
                x, labels[(method, k)], derive_seed(seed, former_seed_name(method, k, "routing"))
            )
            if cache is not None:
                cache[(method, k)] = (labels[(method, k)], r)
        arrays[routed_key(method, k)] = r.routed
        rows.append(
            (
                labels_key(method, k),
                method,
                k,
                CLASSIFIER_NAME,
                r.splitter,
                r.folds,
                r.neighbours,
                r.accuracy,
            )
        )
    return arrays, pd.DataFrame(rows, columns=list(ROUTING_COLUMNS))


def fit_predictability(
    x: np.ndarray,
    effect: np.ndarray,
    object_type: np.ndarray,
    aperture: np.ndarray,
    folds: int,
    seed: int,
) -> pd.DataFrame:
    """The data set's (S, A) predictability bound per channel, overall and per object x
    aperture (:func:`latentim.data.predictability.predictability_bound`, one thread), seeded
    by the root ``seed``: the table ``latentim data predictability MODELS --folds N``
    prints for the same models folder."""
    from latentim.data.predictability import object_aperture_groups, predictability_bound
    from latentim.envs.tabletop.names import APERTURE_NAMES, OBJECT_NAMES
    from latentim.errors import DataError

    if folds > len(x):
        raise DataError(
            f"representation.predictability_folds = {folds}: more than the {len(x)} valid"
            " interactions (0 skips the bound)"
        )
    groups = object_aperture_groups([(object_type, OBJECT_NAMES), (aperture, APERTURE_NAMES)])
    return predictability_bound(x, effect, groups, folds=folds, seed=seed)
