"""The five region formers share one interface; each baseline reads only its own space."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.errors import DataError
from latentim.regions import (
    REGION_FORMERS,
    FormerContext,
    RegionFormer,
    RegionSpaces,
    make_former,
    register_former,
)
from latentim.regions.gmm import fit_gmm
from latentim.representation.vae import LatentVAE

N = 300


def blobs(seed: int = 0) -> RegionSpaces:
    """Each space has its own three well separated groups, independent of the others."""
    rng = np.random.default_rng(seed)

    def space(dim: int) -> np.ndarray:
        group = rng.integers(0, 3, N)
        return np.clip(0.2 + 0.3 * group[:, None] + rng.normal(0, 0.02, (N, dim)), 0, 1)

    return RegionSpaces(state=space(8), action=space(5), effect=space(5))


def replace(spaces: RegionSpaces, name: str, seed: int) -> RegionSpaces:
    other = blobs(seed)
    fields = {n: getattr(spaces, n) for n in ("state", "action", "effect")}
    fields[name] = getattr(other, name)
    return RegionSpaces(**fields)


def vae() -> LatentVAE:
    v = LatentVAE.create(18, 9, 3, seed=0)
    v.fit(blobs().concatenated(), epochs=5, batch_size=100, seed=0)
    return v


@pytest.mark.parametrize("space", ["effect", "state", "action"])
def test_each_space_former_uses_only_its_own_space(space: str) -> None:
    s = blobs()
    ctx = FormerContext(seed=1)
    labels = make_former(space, 3, ctx).fit_predict(s)
    assert sorted(np.unique(labels)) == [0, 1, 2]
    for other in {"state", "action", "effect"} - {space}:
        changed = replace(s, other, seed=99)
        np.testing.assert_array_equal(make_former(space, 3, ctx).fit_predict(changed), labels)
    own_changed = replace(s, space, seed=99)
    assert not np.array_equal(make_former(space, 3, ctx).fit_predict(own_changed), labels)


def test_space_former_finds_the_planted_groups_of_its_space() -> None:
    s = blobs()
    labels = make_former("effect", 3, FormerContext(seed=0)).fit_predict(s)
    truth = np.round((s.effect[:, 0] - 0.2) / 0.3).astype(int)
    # each predicted region is exactly one planted group
    for r in range(3):
        assert len(np.unique(truth[labels == r])) == 1


def test_latent_former_reads_state_action_and_effect() -> None:
    s, v = blobs(), vae()
    ctx = FormerContext(seed=1, latent_encoder=v.encode)
    former = make_former("latent", 3, ctx).fit(s)
    base = v.encode(s.concatenated())
    for name in ("state", "action", "effect"):
        assert not np.allclose(v.encode(replace(s, name, 5).concatenated()), base)
    assert former.predict(s).shape == (N,)


def test_latent_former_clusters_what_its_encoder_gives() -> None:
    s = blobs()

    def first_effects(sae: np.ndarray) -> np.ndarray:
        return sae[:, 13:16]  # after the 8 state and 5 action features

    ctx = FormerContext(seed=1, latent_encoder=first_effects)
    labels = make_former("latent", 3, ctx).fit_predict(s)
    points = s.concatenated()[:, 13:16].astype(np.float64)
    np.testing.assert_array_equal(labels, fit_gmm(points, 3, ctx.gmm, seed=1).predict(points))


def test_latent_former_needs_a_vae() -> None:
    with pytest.raises(
        DataError, match=r"needs a trained VAE's encoding \(FormerContext\.latent_encoder\)"
    ):
        make_former("latent", 3, FormerContext(seed=0))


def test_random_former_ignores_the_data_and_is_balanced_and_seeded() -> None:
    s = blobs()
    a = make_former("random", 4, FormerContext(seed=3)).fit_predict(s)
    np.testing.assert_array_equal(np.bincount(a), [75, 75, 75, 75])
    np.testing.assert_array_equal(
        make_former("random", 4, FormerContext(seed=3)).fit_predict(blobs(8)), a
    )
    assert not np.array_equal(make_former("random", 4, FormerContext(seed=4)).fit_predict(s), a)
    iid = make_former("random", 4, FormerContext(seed=3, random_balanced=False)).fit_predict(s)
    assert set(np.unique(iid)) <= {0, 1, 2, 3} and not np.array_equal(iid, a)


def test_too_few_points_for_the_regions() -> None:
    s = RegionSpaces(np.zeros((3, 8)), np.zeros((3, 5)), np.zeros((3, 5)))
    for method in ("effect", "random"):
        with pytest.raises(DataError, match="3 valid interactions are too few for 5 regions"):
            make_former(method, 5, FormerContext(seed=0)).fit(s)


def test_spaces_refuse_nan_and_mismatched_rows() -> None:
    bad = np.zeros((4, 5))
    bad[2, 1] = np.nan
    with pytest.raises(DataError, match=r"effect contains 1 NaN/inf values \(first in row 2\)"):
        RegionSpaces(np.zeros((4, 8)), np.zeros((4, 5)), bad)
    with pytest.raises(DataError, match="same number of rows"):
        RegionSpaces(np.zeros((4, 8)), np.zeros((3, 5)), np.zeros((4, 5)))


def test_a_user_former_plugs_in_by_name() -> None:
    class ByLift(RegionFormer):
        def fit(self, spaces: RegionSpaces) -> ByLift:
            return self

        def predict(self, spaces: RegionSpaces) -> np.ndarray:
            return (spaces.effect[:, 2] > 0.5).astype(np.int64)

    register_former("by_lift", lambda n, ctx: ByLift(n))
    try:
        labels = make_former("by_lift", 2, FormerContext(seed=0)).fit_predict(blobs())
        np.testing.assert_array_equal(labels, blobs().effect[:, 2] > 0.5)
    finally:
        REGION_FORMERS.pop("by_lift")
    with pytest.raises(DataError, match="unknown region former 'by_lift'"):
        make_former("by_lift", 2, FormerContext(seed=0))
