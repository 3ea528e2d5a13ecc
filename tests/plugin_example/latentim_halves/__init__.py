"""latentim_halves: a latentim plug-in with a region former and a selection strategy.

Importing this module registers both, under the names "halves" and "greedy_lp";
``latentim ... --plugin latentim_halves`` (or the entry point in pyproject.toml)
imports it in latentim and in every worker process.
"""

from __future__ import annotations

import numpy as np

from latentim.exploration.selection import greedy, register_strategy
from latentim.regions import RegionFormer, RegionSpaces, register_former


class EffectHalves(RegionFormer):
    """Regions of equal size along one effect dimension, cut at its quantiles.

    With two regions along dz (dimension 2), the interactions that lifted the object
    the most fall in one region and the rest in the other.
    """

    def __init__(self, n_regions: int, dim: int = 2) -> None:
        super().__init__(n_regions)
        self.dim = dim

    def fit(self, spaces: RegionSpaces) -> EffectHalves:
        self.check_enough_points(len(spaces))
        quantiles = np.linspace(0, 1, self.n_regions + 1)[1:-1]
        # What fit learns ends in "_": the models folder stores it and loads it back.
        self.edges_ = np.quantile(spaces.effect[:, self.dim], quantiles)
        return self

    def predict(self, spaces: RegionSpaces) -> np.ndarray:
        self.check_is_fitted()
        values = spaces.effect[:, self.dim]
        return np.searchsorted(self.edges_, values, side="right").astype(np.int64)


class GreedyLP:
    """Always the region of highest learning progress: IME without its random steps."""

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        return greedy(lp, rng)


register_former("halves", lambda n_regions, context: EffectHalves(n_regions))
register_strategy("greedy_lp", lambda spec: GreedyLP())
