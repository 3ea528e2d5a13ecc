"""How well the state codes (Section 6.2) hold what the depth image shows: each object
parameter predicted from the 8D state by k nearest neighbours (docs/representation.md)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from latentim.envs.tabletop.names import OBJECT_NAMES


def state_decodability(
    state: np.ndarray,
    object_type: np.ndarray,
    object_params: np.ndarray,
    param_names: Sequence[str] = ("radius", "height", "yaw"),
    n_neighbors: int = 10,
    seed: int = 0,
) -> pd.DataFrame:
    """How well the 8D state predicts each object parameter: 3-fold kNN R^2, per object.

    Yaw is scored through its sine and cosine. A parameter constant for an object (or
    invisible in a depth image, such as the yaw of a cylinder) scores about 0 or below.
    """
    from sklearn.model_selection import KFold, cross_val_score
    from sklearn.neighbors import KNeighborsRegressor

    rows = []
    folds = KFold(3, shuffle=True, random_state=seed)
    for o, name in enumerate(OBJECT_NAMES):
        m = object_type == o
        if m.sum() < 3 * n_neighbors:
            continue
        for j, pname in enumerate(param_names):
            y = object_params[m, j]
            targets = (
                [(pname, y)] if pname != "yaw" else [("sin yaw", np.sin(y)), ("cos yaw", np.cos(y))]
            )
            for tname, t in targets:
                if np.std(t) < 1e-9:
                    rows.append({"object": name, "target": tname, "knn_r2": float("nan")})
                    continue
                r2 = cross_val_score(
                    KNeighborsRegressor(n_neighbors), state[m], t, cv=folds, scoring="r2"
                ).mean()
                rows.append({"object": name, "target": tname, "knn_r2": float(r2)})
    return pd.DataFrame(rows)
