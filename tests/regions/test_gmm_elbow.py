"""GMM regions (Section 6.4) and the elbow finder."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from latentim.config.representation import RegionsConfig
from latentim.errors import DataError
from latentim.regions.elbow import chord_distances, find_elbow
from latentim.regions.gmm import GMMParams, fit_gmm


def params(**fields: object) -> GMMParams:
    """The GMM parameters of a ``representation.regions`` with ``fields`` changed."""
    return GMMParams.from_config(RegionsConfig.model_validate(fields))


def planted(n_per: int = 200, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Four 3D Gaussian blobs with one shared (tied) covariance."""
    rng = np.random.default_rng(seed)
    centres = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0], [0, 0, 3]], dtype=float)
    cov = np.array([[0.3, 0.1, 0.0], [0.1, 0.2, 0.0], [0.0, 0.0, 0.25]])
    x = np.concatenate([rng.multivariate_normal(c, cov, n_per) for c in centres])
    return x, np.repeat(np.arange(4), n_per)


def test_gmm_recovers_planted_clusters_and_their_tied_covariance() -> None:
    x, truth = planted()
    gmm = fit_gmm(x, 4, params(covariance_type="tied"), seed=0)
    assert adjusted_rand_score(truth, gmm.predict(x)) > 0.97
    assert gmm.covariances_.shape == (3, 3)  # tied: one matrix for all components
    np.testing.assert_allclose(gmm.covariances_[0, 0], 0.3, atol=0.06)
    centres = np.sort(np.round(gmm.means_).astype(int), axis=0)
    np.testing.assert_array_equal(centres, [[0, 0, 0], [0, 0, 0], [0, 0, 0], [3, 3, 3]])


def test_gmm_same_seed_same_labels() -> None:
    x, _ = planted(seed=3)
    a = fit_gmm(x, 5, params(), seed=7).predict(x)
    b = fit_gmm(x, 5, params(), seed=7).predict(x)
    np.testing.assert_array_equal(a, b)


def test_gmm_refuses_fewer_points_than_components() -> None:
    with pytest.raises(DataError, match="3 points are too few for 4 components"):
        fit_gmm(np.zeros((3, 2)), 4, params(), seed=0)


def test_log_likelihood_curve_on_planted_clusters_has_its_elbow_at_the_true_count() -> None:
    x, _ = planted(n_per=150)
    ks = list(range(1, 11))
    # the elbow scan's curve: the per-sample average log-likelihood of a GMM per count
    scores = np.array([fit_gmm(x, k, params(), seed=0).score(x) for k in ks])
    assert scores[3] - scores[0] > 10 * (scores[-1] - scores[3])  # gains stop after k = 4
    assert find_elbow(ks, scores) == 4


def test_elbow_of_a_piecewise_linear_curve_is_its_knee() -> None:
    ks = np.arange(2, 21)
    scores = np.where(ks <= 6, 10.0 * (ks - 2), 40 + 0.5 * (ks - 6))
    assert find_elbow(ks, scores) == 6


def test_elbow_of_a_decreasing_convex_curve() -> None:
    ks = np.arange(1, 11)
    assert find_elbow(ks, 1.0 / ks) == 3  # hand check: distance to chord peaks at k = 3


def test_chord_distances_vanish_at_the_ends_and_on_a_straight_line() -> None:
    d = chord_distances([1, 2, 3, 4], [0.0, 2.0, 2.5, 3.0])
    assert d[0] == pytest.approx(0) and d[-1] == pytest.approx(0)
    # normalised point (1/3, 2/3) is (2/3 - 1/3) / sqrt(2) above the chord
    assert d[1] == pytest.approx((2 / 3 - 1 / 3) / np.sqrt(2))
    np.testing.assert_allclose(chord_distances([1, 2, 3], [1.0, 2.0, 3.0]), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("ks", "scores", "match"),
    [([1, 2], [0.0, 1.0], "at least 3"), ([1, 2, 3], [0.0, np.nan, 1.0], "NaN")],
)
def test_elbow_bad_input(ks: list[int], scores: list[float], match: str) -> None:
    with pytest.raises(DataError, match=match):
        find_elbow(ks, scores)
