"""The representation config section: thesis defaults, and bad values named in one line."""

from __future__ import annotations

import pytest

from latentim.config import ConfigError, LatentIMConfig, load_config_dict


def test_thesis_defaults() -> None:
    rep = LatentIMConfig().representation
    assert rep.autoencoder.latent_dim == 8
    assert (rep.vae.hidden_dim, rep.vae.latent_dim, rep.vae.batch_size) == (9, 3, 100)
    assert rep.vae.train_fraction == 0.1
    assert rep.regions.covariance_type == "tied" and rep.regions.n_regions == 5
    assert (rep.regions.elbow_min, rep.regions.elbow_max) == (2, 20)
    assert rep.regions.all_counts() == [2, 3, 4, 5, 6, 7]
    assert rep.regions.lifted_threshold_m == 0.05


@pytest.mark.parametrize(
    ("section", "match"),
    [
        ({"autoencoder": {"strides": [4, 2]}}, "same length"),
        ({"vae": {"train_fraction": 0}}, r"representation\.vae\.train_fraction = 0"),
        ({"regions": {"region_counts": [1, 5]}}, ">= 2"),
        ({"regions": {"elbow_min": 5, "elbow_max": 4}}, "elbow_max"),
        (
            {"regions": {"methods": ["latent", "latent"]}},
            r"representation\.regions\.methods = .*listed twice",
        ),
        ({"regions": {"n_region": 5}}, "unknown field"),
    ],
)
def test_bad_values_are_named(section: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_config_dict({"representation": section})
