"""An empty region: found, and explained in one line for the records (the fit and the grid
use it: tests/fit/test_empty_regions.py)."""

from __future__ import annotations

import numpy as np

from latentim.config.representation import RegionsConfig
from latentim.regions.base import RegionSpaces
from latentim.regions.formers import (
    RandomFormer,
    SpaceGMMFormer,
    empty_region_reason,
    empty_regions,
)
from latentim.regions.gmm import GMMParams


def test_empty_regions_are_found_and_explained() -> None:
    rng = np.random.default_rng(0)
    effect = np.concatenate([rng.normal(0.2, 0.02, (50, 5)), rng.normal(0.8, 0.02, (50, 5))])
    spaces = RegionSpaces(rng.uniform(size=(100, 8)), rng.uniform(size=(100, 5)), effect)
    params = GMMParams.from_config(RegionsConfig(n_init=2))
    former = SpaceGMMFormer("effect", 3, params, seed=0).fit(spaces)
    assert former.is_fitted()
    # move the third Gaussian far away with a tiny weight: the most probable for no one
    former.means_[2] = 50.0
    former.weights_ = np.array([0.5, 0.5 - 1e-9, 1e-9])
    labels = former.predict(spaces)
    assert empty_regions(labels, 3) == [2]
    assert empty_regions(np.array([0, 1, 2]), 3) == []
    reason = empty_region_reason(former, [2])
    assert "R3 1e-09" in reason and "n_init = 2" in reason
    iid = RandomFormer(4, seed=0, balanced=False)
    assert "independent random labels" in empty_region_reason(iid, [3])
