"""The predictability bound of a data set: how well (S, A) alone can predict each effect channel.

Every forward model predicts the effect E from (S, A). Whatever part of E is not a function
of (S, A) (the physics' own scatter, a tumble the depth image cannot foresee) no forward
model can learn, so the best error any (S, A)-only model reaches out of fold is a floor under
the methods' probe errors. A probe error below it means the probe was told part of the answer
(issue 22: a region cut on the effect itself picks the model).

The regressor is scikit-learn's ``HistGradientBoostingRegressor``: a standard, strong
nonparametric regressor that needs no feature scaling and no tuning to fit smooth and
discontinuous functions alike (a lift or a tip-over is a step in E). Beside it, a constant
(the training folds' mean) guards the channels where boosting only adds variance (pure noise);
"best" is the smaller of the two. Both are scored out of fold (``KFold``, shuffled, seeded),
so no point is predicted by a model that saw it. Two tried models give an estimate of the
floor, not a proof: a better (S, A) model could go lower.

The errors are in the scaling of the probes' MSE (``exploration_inputs.npz``'s ``effect``,
min-max scaled to [0, 1]); the row ``mean`` averages the five channels as the probes' ``mse``
does, so the bound stands beside every method's weighted MSE.

>>> rng = np.random.default_rng(0)
>>> x = rng.uniform(size=(400, 3))
>>> noise = rng.uniform(size=400)  # dz: independent of x
>>> e = np.column_stack([x[:, 0], x[:, 1] ** 2, noise, x[:, 2], x[:, 0]])
>>> table = predictability_bound(x, e, folds=3, seed=0)
>>> list(table.columns)
['group', 'channel', 'n', 'variance', 'constant_mse', 'model_mse', 'bound', 'ratio', 'best']
>>> row = table[(table.group == "all") & (table.channel == "dz")].iloc[0]
>>> bool(0.9 < row.ratio < 1.1), row.best
(True, 'constant')
"""

from __future__ import annotations

import numpy as np
import pandas as pd

CHANNELS: tuple[str, ...] = ("dx", "dy", "dz", "sin", "cos")
MEAN_ROW = "mean"  # the five channels' mean: the probes' ``mse``
ALL_GROUP = "all"
# One row per (group, channel); ``ratio`` = bound / variance and ``best`` follow.
ROW_COLUMNS = ("group", "channel", "n", "variance", "constant_mse", "model_mse", "bound")


def predictability_bound(
    features: np.ndarray,
    effect: np.ndarray,
    groups: np.ndarray | None = None,
    folds: int = 5,
    seed: int = 0,
) -> pd.DataFrame:
    """Per channel (and their mean), overall and per group: out-of-fold MSE of the constant
    and of gradient boosting on ``features``, the channel's variance, and bound / variance.

    ``features``: [N, d], (S, A); ``effect``: [N, 5], scaled like the probes'; ``groups``:
    [N] labels (object x aperture) or None. One model per channel is fitted on all points and
    scored per group from the same out-of-fold predictions; a group's constant is the
    training folds' overall mean, since (S, A) does not name the group. Pinned to one thread:
    the numbers depend on ``seed`` only, never on the machine's cores.
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(effect, dtype=np.float64)
    if x.ndim != 2 or len(x) == 0:
        raise ValueError(f"features: shape {x.shape}, expected [N, d] with N >= 1")
    if y.shape != (len(x), len(CHANNELS)):
        raise ValueError(f"effect: shape {y.shape}, expected [{len(x)}, {len(CHANNELS)}]")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("features / effect: hold NaN or infinite values")
    if not 2 <= folds <= len(x):
        raise ValueError(f"folds = {folds}: must be in 2..{len(x)} (the number of points)")
    if groups is not None and np.shape(groups) != (len(x),):
        raise ValueError(f"groups: shape {np.shape(groups)}, expected [{len(x)}]")

    model_pred, const_pred = _out_of_fold(x, y, folds, seed)
    masks: list[tuple[str, np.ndarray]] = [(ALL_GROUP, np.ones(len(x), dtype=bool))]
    if groups is not None:
        labels = np.asarray(groups).astype(str)
        masks += [(str(g), labels == g) for g in np.unique(labels)]
    rows = []
    for name, mask in masks:
        yg = y[mask]
        variance = yg.var(axis=0)
        const_mse = ((const_pred[mask] - yg) ** 2).mean(axis=0)
        model_mse = ((model_pred[mask] - yg) ** 2).mean(axis=0)
        bound = np.minimum(const_mse, model_mse)
        for c, channel in enumerate(CHANNELS):
            rows.append(
                (name, channel, int(mask.sum()), variance[c], const_mse[c], model_mse[c], bound[c])
            )
        # The mean of per-channel bests: each channel may take its own best model, a valid
        # (S, A)-only predictor of all five, scored like the probes' mse (channel mean).
        rows.append(
            (
                name,
                MEAN_ROW,
                int(mask.sum()),
                variance.mean(),
                const_mse.mean(),
                model_mse.mean(),
                bound.mean(),
            )
        )
    table = pd.DataFrame(rows, columns=list(ROW_COLUMNS))
    with np.errstate(divide="ignore", invalid="ignore"):  # a constant channel: ratio NaN
        table["ratio"] = table["bound"] / table["variance"]
    table["best"] = np.where(table["model_mse"] < table["constant_mse"], "model", "constant")
    return table


def object_aperture_groups(parts: list[tuple[np.ndarray, tuple[str, ...]]]) -> np.ndarray | None:
    """[N] group names ("cup closed") from integer codes and their names, one pair per
    field (object type, aperture; either may be absent); None when there is none."""
    names = [
        np.asarray(names_of, dtype=object)[np.asarray(values).astype(np.int64)]
        for values, names_of in parts
    ]
    if not names:
        return None
    return np.array([" ".join(p) for p in zip(*names, strict=True)])


def _out_of_fold(
    x: np.ndarray, y: np.ndarray, folds: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """([N, 5] boosting, [N, 5] constant) predictions, each point from the folds without it."""
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.model_selection import KFold, cross_val_predict
    from threadpoolctl import threadpool_limits

    splitter = KFold(n_splits=folds, shuffle=True, random_state=seed)
    model_pred = np.empty_like(y)
    const_pred = np.empty_like(y)
    for train, test in splitter.split(x):
        const_pred[test] = y[train].mean(axis=0)
    # OpenMP sums a histogram's bins over threads in another order with more of them; one
    # thread (as the fit pins, fit/threads.py) keeps the bytes the same on every machine.
    with threadpool_limits(limits=1):
        for c in range(y.shape[1]):
            # random_state seeds the early-stopping split (used from 10,000 points on).
            regressor = HistGradientBoostingRegressor(random_state=seed)
            model_pred[:, c] = cross_val_predict(regressor, x, y[:, c], cv=splitter, n_jobs=1)
    return model_pred, const_pred
