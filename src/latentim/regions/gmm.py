"""Section 6.4: Gaussian mixture clustering with tied covariance (scikit-learn).

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> x = np.concatenate([rng.normal(0, .1, (50, 2)), rng.normal(3, .1, (50, 2))])
>>> from latentim.config.representation import RegionsConfig
>>> gmm = fit_gmm(x, 2, GMMParams.from_config(RegionsConfig()), seed=0)
>>> len(set(gmm.predict(x[:50]))), len(set(gmm.predict(x[50:])))
(1, 1)
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from latentim.config.representation import RegionsConfig
from latentim.errors import DataError


@dataclass(frozen=True)
class GMMParams:
    """Clustering parameters shared by every space (Section 8: same algorithm, same parameters).

    ``n_init`` k-means starts are each run to convergence and the fit with the highest
    log-likelihood is kept (scikit-learn's ``GaussianMixture(n_init=...)``, whose default is 1).
    The defaults live in :class:`~latentim.config.representation.RegionsConfig`: build the
    parameters with :meth:`from_config`.
    """

    covariance_type: Literal["full", "tied", "diag", "spherical"]
    n_init: int
    max_iter: int
    tol: float
    reg_covar: float

    @classmethod
    def from_config(cls, config: RegionsConfig) -> GMMParams:
        """The GMM parameters of ``representation.regions``."""
        return cls(
            covariance_type=config.covariance_type,
            n_init=config.n_init,
            max_iter=config.max_iter,
            tol=config.tol,
            reg_covar=config.reg_covar,
        )


def fit_gmm(x: np.ndarray, n_components: int, params: GMMParams, seed: int) -> GaussianMixture:
    """Fit a GaussianMixture on ``x`` [N, D]; N must be at least ``n_components``."""
    if len(x) < n_components:
        raise DataError(
            f"GMM: {len(x)} points are too few for {n_components} components"
            " (need at least one point per component)"
        )
    gmm = GaussianMixture(
        n_components=n_components,
        covariance_type=params.covariance_type,
        n_init=params.n_init,
        max_iter=params.max_iter,
        tol=params.tol,
        reg_covar=params.reg_covar,
        random_state=seed,
    )
    # Not converging within max_iter is reported in the fit summary, not as a warning spray.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gmm.fit(x)
    return gmm
