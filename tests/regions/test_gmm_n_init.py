"""Several GMM initialisations (regions.n_init): they reach scikit-learn, the best one is kept."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from latentim.config import load_config_dict
from latentim.config.representation import RegionsConfig
from latentim.regions.base import RegionSpaces
from latentim.regions.formers import FormerContext, make_former
from latentim.regions.gmm import GMMParams, fit_gmm


def params(**fields: object) -> GMMParams:
    """The GMM parameters of a ``representation.regions`` with ``fields`` changed."""
    return GMMParams.from_config(RegionsConfig.model_validate(fields))


def blobs(seed: int = 0) -> np.ndarray:
    """Eight random 2D blobs: k-means starts often fall into a worse local optimum."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 10, size=(8, 2))
    return np.concatenate([rng.normal(c, 0.5, size=(40, 2)) for c in centres])


@pytest.mark.parametrize("seed", [0, 2, 4])
def test_n_init_keeps_the_best_of_the_single_fits_drawn_from_the_seed(seed: int) -> None:
    x = blobs()
    best = fit_gmm(x, 8, params(n_init=10), seed)
    assert best.n_init == 10
    # scikit-learn draws the 10 starts one after the other from RandomState(seed):
    # the same as 10 single-start fits sharing that generator
    shared = np.random.RandomState(seed)
    singles = [
        GaussianMixture(8, covariance_type="tied", random_state=shared).fit(x) for _ in range(10)
    ]
    bounds = [g.lower_bound_ for g in singles]
    assert best.lower_bound_ == max(bounds)
    np.testing.assert_array_equal(best.predict(x), singles[int(np.argmax(bounds))].predict(x))
    # the first start is what n_init = 1 fits
    one = fit_gmm(x, 8, params(n_init=1), seed)
    assert one.lower_bound_ == bounds[0] <= best.lower_bound_


def test_more_starts_find_a_better_optimum_on_some_seeds() -> None:
    x = blobs()
    gains = [
        fit_gmm(x, 8, params(n_init=10), s).lower_bound_
        - fit_gmm(x, 8, params(n_init=1), s).lower_bound_
        for s in range(4)
    ]
    assert min(gains) >= 0 and max(gains) > 1e-3


def test_the_config_default_reaches_every_space_former() -> None:
    cfg = load_config_dict({})
    assert cfg.representation.regions.n_init == 10
    assert cfg.representation.regions.elbow_n_init == 1
    params = GMMParams.from_config(cfg.representation.regions)
    rng = np.random.default_rng(0)
    spaces = RegionSpaces(
        rng.uniform(size=(60, 8)), rng.uniform(size=(60, 5)), rng.uniform(size=(60, 5))
    )
    for method in ("effect", "state", "action"):
        former = make_former(method, 3, FormerContext(seed=1, gmm=params))
        former.fit(spaces)
        assert former.gmm.n_init == 10  # type: ignore[attr-defined]
    custom = GMMParams.from_config(
        load_config_dict({"representation": {"regions": {"n_init": 4}}}).representation.regions
    )
    assert custom.n_init == 4


def test_every_gmm_parameter_comes_from_the_config() -> None:
    cfg = RegionsConfig(covariance_type="diag", n_init=3, max_iter=7, tol=0.5, reg_covar=0.25)
    got = GMMParams.from_config(cfg)
    for f in dataclasses.fields(GMMParams):
        assert getattr(got, f.name) == getattr(cfg, f.name), f.name
    with pytest.raises(TypeError):
        GMMParams()  # type: ignore[call-arg]  # no defaults of its own: they are the config's
