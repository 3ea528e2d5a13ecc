"""Probes that do not read the answer (issue 22), recorded beside the thesis's (Section 8.2).

The thesis's probe sends every point to the forward model (FM) of its own region; where the
regions are cut on the effect (EffectIM; LatentIM through the VAE of (S, A, E)) that label
tells the probe part of the answer. Beside it, at every probe step, for every region m:

* **per channel**: the thesis probe's scaled MSE of dx, dy, dz, sin and cos apart (its
  ``mse`` is their mean);
* **unseen**: the thesis probe over the region's points its FM has not trained on yet
  (``n_unseen`` of them; NaN when there are none);
* **(S, A)-routed**: FM m predicts the points whose *routed* label is m, the region an
  out-of-fold k-NN on (S, A) gives them (:mod:`latentim.fit.routing`), so no point's own
  label picks its model (NaN for a region no point is routed to, or without routing);
* **region-mean floor**: the same metric for a constant predictor, each region predicting
  its points' mean scaled effect: per channel, the region's (population) variance.

A method's number at a probe step is each one's weighted mean over regions, by the points it
was taken over (as :meth:`~latentim.exploration.data_model.RunRecord.weighted_mse` weighs the
thesis's: Σ n_points · mse / Σ n_points); :func:`weighted_by_count` is that one equation,
:func:`weighted_decomposition` applies it to a ``probe_decomposition.parquet`` table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.contract import EFFECT_CHANNELS, PROBE_DECOMPOSITION_COLUMNS


@dataclass
class ProbeDecomposition:
    """One run's decomposed probes; P probe steps, k regions, the 5 effect channels."""

    channel_mse: np.ndarray  # [P, k, 5] thesis probe, per channel
    n_unseen: np.ndarray  # [P, k] region points its FM has not trained on
    unseen_mse: np.ndarray  # [P, k] thesis probe over those (NaN where none)
    routed_n_points: np.ndarray  # [k] points routed to each region (0 without routing)
    routed_channel_mse: np.ndarray  # [P, k, 5] FM m over the points routed to m
    floor_channel_mse: np.ndarray  # [k, 5] region-mean predictor: each region's variance

    @property
    def routed_mse(self) -> np.ndarray:
        """[P, k] the routed probe's MSE, the mean of its channels (as the thesis's ``mse``)."""
        return np.asarray(self.routed_channel_mse.mean(axis=-1))

    @property
    def floor_mse(self) -> np.ndarray:
        """[k] the floor's MSE, the mean of its channels."""
        return np.asarray(self.floor_channel_mse.mean(axis=-1))


def region_floor(y: np.ndarray, points: list[np.ndarray]) -> np.ndarray:
    """[k, 5] each region's error when it predicts its points' mean effect: its variance."""
    out = np.full((len(points), y.shape[1]), np.nan)
    for m, pts in enumerate(points):
        if len(pts):
            v = np.asarray(y[pts], dtype=np.float64)
            out[m] = ((v - v.mean(axis=0)) ** 2).mean(axis=0)
    return out


def weighted_by_count(values: np.ndarray, counts: np.ndarray, region_axis: int = -1) -> np.ndarray:
    """Σ_m counts_m · values_m / Σ_m counts_m over the regions (axis ``region_axis``).

    ``counts`` broadcasts against ``values`` with the region axis moved last ([k], or [P, k]
    for [P, k] values). A region with count 0 adds nothing (its value may be NaN); NaN where
    every count is 0. The one equation of the thesis's per channel (counts = n_points), the
    unseen (n_unseen), the routed (routed_n_points) and the floor (n_points) probes.

    >>> weighted_by_count(np.array([1.0, np.nan, 4.0]), np.array([1, 0, 3]))
    array(3.25)
    """
    v = np.moveaxis(np.asarray(values, dtype=np.float64), region_axis, -1)
    n = np.broadcast_to(np.asarray(counts, dtype=np.float64), v.shape)
    total = n.sum(axis=-1)
    weighted = np.where(n > 0, v * n, 0.0).sum(axis=-1)
    return np.asarray(np.where(total > 0, weighted / np.where(total > 0, total, 1.0), np.nan))


def weighted_channel_mse(d: ProbeDecomposition, n_points: np.ndarray) -> np.ndarray:
    """[P, 5] the thesis probe per channel: Σ n_points · mse_ch / Σ n_points."""
    return weighted_by_count(d.channel_mse, n_points, region_axis=-2)


def weighted_unseen_mse(d: ProbeDecomposition) -> np.ndarray:
    """[P] over unseen points: Σ n_unseen · unseen_mse / Σ n_unseen."""
    return weighted_by_count(d.unseen_mse, d.n_unseen)


def weighted_routed_mse(d: ProbeDecomposition) -> np.ndarray:
    """[P] the (S, A)-routed probe: Σ routed_n · routed_mse / Σ routed_n."""
    return weighted_by_count(d.routed_mse, d.routed_n_points)


def weighted_floor_mse(d: ProbeDecomposition, n_points: np.ndarray) -> float:
    """The region-mean floor: Σ n_points · floor_mse / Σ n_points (constant over steps)."""
    return float(weighted_by_count(d.floor_mse, n_points))


def weighted_decomposition(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (run_id, step) of a ``probe_decomposition.parquet`` table: every column
    weighted over the regions by the count it was taken over (:func:`weighted_by_count`):
    ``mse_<ch>`` and ``floor_mse*`` by ``n_points``, ``unseen_mse`` by ``n_unseen``,
    ``routed_mse*`` by ``routed_n_points``; plus ``mse`` (the channels' mean) and the
    totals ``n_points``, ``n_unseen``, ``routed_n_points``."""
    missing = [c for c in PROBE_DECOMPOSITION_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"probe decomposition table: column(s) {', '.join(missing)} missing")
    by_count = {
        "n_points": [f"mse_{c}" for c in EFFECT_CHANNELS]
        + ["floor_mse", *(f"floor_mse_{c}" for c in EFFECT_CHANNELS)],
        "n_unseen": ["unseen_mse"],
        "routed_n_points": ["routed_mse", *(f"routed_mse_{c}" for c in EFFECT_CHANNELS)],
    }
    rows = []
    for (run_id, step), g in frame.groupby(["run_id", "step"], sort=True):
        row: dict[str, float | int] = {"run_id": int(run_id), "step": int(step)}
        for count, columns in by_count.items():
            n = g[count].to_numpy()
            row[count] = int(n.sum())
            for col in columns:
                row[col] = float(weighted_by_count(g[col].to_numpy(), n))
        row["mse"] = float(np.mean([row[f"mse_{c}"] for c in EFFECT_CHANNELS]))
        rows.append(row)
    return pd.DataFrame(rows)
