"""How much, and how, the objects turn: the rotation effect per object x aperture x outcome.

Section 7.1.3 encodes the turn of the object about the vertical as (sin dphi_z, cos dphi_z);
how dphi_z is read from the two poses is ``tabletop.rotation_reading`` (docs/preregistration.md
§1). Issue 22 asks where our rotation comes from: this table gives, for the valid interactions
of a data set, the distribution of |dphi_z| in each cell of object x aperture x outcome, where
the outcome is *lifted* (dz above the lift threshold), *pushed* (not lifted, the centre moved
more than ``MOVED_THRESHOLD``) or *still*. A turn read for a still object is the reading's
own artefact or a turn in place; one read for a pushed object is the push's.

>>> effect = np.array([[0, 0, 0.1, 0, 1], [0.05, 0, 0, np.sin(0.5), np.cos(0.5)],
...                    [0, 0, 0, 0, 1.0]])
>>> t = rotation_table(effect, np.array([0, 0, 0]), np.array([2, 0, 0]), lift_threshold=0.05)
>>> t[["object", "aperture", "outcome", "n"]].values.tolist()
[['cup', 'closed', 'pushed', 1], ['cup', 'closed', 'still', 1], ['cup', 'open', 'lifted', 1]]
>>> round(float(t.loc[t.outcome == "pushed", "median_deg"].iloc[0]), 2)
28.65
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from latentim.envs.tabletop.names import APERTURE_NAMES, OBJECT_NAMES

MOVED_THRESHOLD = 0.01  # m: the centre moved (latentim data check's "moved")
OUTCOMES: tuple[str, ...] = ("lifted", "pushed", "still")
COLUMNS: tuple[str, ...] = (
    "object",
    "aperture",
    "outcome",
    "n",
    "share",
    "median_deg",
    "q75_deg",
    "over_45deg",
)


def abs_turn_deg(effect: np.ndarray) -> np.ndarray:
    """|dphi_z| in degrees from the effect's (sin, cos) columns (Section 7.1.3's encoding)."""
    return np.abs(np.rad2deg(np.arctan2(effect[:, 3], effect[:, 4])))


def outcome_of(effect: np.ndarray, lift_threshold: float) -> np.ndarray:
    """'lifted', 'pushed' or 'still' per interaction (see the module docstring)."""
    lifted = effect[:, 2] > lift_threshold
    moved = np.hypot(effect[:, 0], effect[:, 1]) > MOVED_THRESHOLD
    return np.where(lifted, "lifted", np.where(moved, "pushed", "still"))


def rotation_table(
    effect: np.ndarray,
    object_type: np.ndarray,
    aperture: np.ndarray,
    lift_threshold: float,
) -> pd.DataFrame:
    """One row per non-empty object x aperture x outcome cell of the given (valid) rows.

    ``share`` is the cell's share of its object x aperture; ``median_deg``/``q75_deg`` are
    quantiles of |dphi_z|; ``over_45deg`` the share that turned more than 45°.
    """
    effect = np.asarray(effect, dtype=np.float64)
    if effect.ndim != 2 or effect.shape[1] != 5:
        raise ValueError(f"effect has shape {effect.shape}, expected [N, 5]")
    turn = abs_turn_deg(effect)
    outcome = outcome_of(effect, lift_threshold)
    rows = []
    for o, obj in enumerate(OBJECT_NAMES):
        for a, ape in enumerate(APERTURE_NAMES):
            cell = (object_type == o) & (aperture == a)
            n_cell = int(cell.sum())
            for out in OUTCOMES:
                sel = cell & (outcome == out)
                n = int(sel.sum())
                if n == 0:
                    continue
                t = turn[sel]
                rows.append(
                    (
                        obj,
                        ape,
                        out,
                        n,
                        n / n_cell,
                        float(np.median(t)),
                        float(np.quantile(t, 0.75)),
                        float(np.mean(t > 45.0)),
                    )
                )
    return pd.DataFrame(rows, columns=list(COLUMNS))


__all__ = ["COLUMNS", "MOVED_THRESHOLD", "OUTCOMES", "abs_turn_deg", "outcome_of", "rotation_table"]
