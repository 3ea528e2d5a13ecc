"""EffectIM's effect-space variants (docs/preregistration.md §4): each reads only its columns
of the effect, with EffectIM's GMM; the config asks for them and grid effect_spaces runs them."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config import ConfigError, LatentIMConfig, load_config, load_config_dict
from latentim.contract import EFFECT_SPACES, labels_key
from latentim.envs.tabletop.names import EFFECT_NAMES
from latentim.errors import DataError
from latentim.exploration.runner import Grid
from latentim.regions import FormerContext, RegionSpaces, make_former
from latentim.regions.formers import GMM_SPACES, SpaceGMMFormer, space_features
from latentim.regions.gmm import fit_gmm

N = 360


def two_structures(seed: int = 0) -> RegionSpaces:
    """Three groups in the effect's position and, independently, three in its rotation."""
    rng = np.random.default_rng(seed)

    def groups(dim: int) -> np.ndarray:
        g = rng.integers(0, 3, N)
        return np.clip(0.2 + 0.3 * g[:, None] + rng.normal(0, 0.02, (N, dim)), 0, 1)

    effect = np.concatenate([groups(3), groups(2)], axis=1)
    return RegionSpaces(rng.uniform(size=(N, 8)), rng.uniform(size=(N, 5)), effect)


def with_rows_permuted(spaces: RegionSpaces, columns: list[int], seed: int) -> RegionSpaces:
    """The effect with ``columns`` shuffled across interactions: their structure is kept,
    their pairing with the other columns is broken."""
    effect = spaces.effect.copy()
    rows = np.random.default_rng(seed).permutation(N)
    effect[:, columns] = effect[rows][:, columns]
    return RegionSpaces(spaces.state, spaces.action, effect)


def labels(method: str, spaces: RegionSpaces, k: int = 3) -> np.ndarray:
    return make_former(method, k, FormerContext(seed=4)).fit_predict(spaces)


POSITION = [EFFECT_NAMES.index(c) for c in ("dx", "dy", "dz")]
ROTATION = [EFFECT_NAMES.index(c) for c in ("sin_dphi_z", "cos_dphi_z")]


def test_the_variants_cluster_the_effect_s_position_and_rotation_columns() -> None:
    assert GMM_SPACES["effect_position"] == ("effect", (0, 1, 2))
    assert GMM_SPACES["effect_rotation"] == ("effect", (3, 4))
    s = two_structures()
    np.testing.assert_array_equal(space_features("effect_position", s), s.effect[:, :3])
    np.testing.assert_array_equal(space_features("effect_rotation", s), s.effect[:, 3:])
    with pytest.raises(DataError, match="'latent' is no space former"):
        space_features("latent", s)


def test_the_position_former_ignores_the_rotation() -> None:
    s = two_structures()
    shuffled = with_rows_permuted(s, ROTATION, seed=1)
    swapped = RegionSpaces(s.state, s.action, s.effect[:, [0, 1, 2, 4, 3]])  # sin <-> cos
    base = labels("effect_position", s)
    np.testing.assert_array_equal(labels("effect_position", shuffled), base)
    np.testing.assert_array_equal(labels("effect_position", swapped), base)
    # the full effect reads the rotation: the same shuffle moves its regions
    assert not np.array_equal(labels("effect", shuffled, 9), labels("effect", s, 9))


def test_the_rotation_former_ignores_the_position() -> None:
    s = two_structures()
    shuffled = with_rows_permuted(s, POSITION, seed=2)
    base = labels("effect_rotation", s)
    np.testing.assert_array_equal(labels("effect_rotation", shuffled), base)
    assert not np.array_equal(labels("effect", shuffled, 9), labels("effect", s, 9))
    # and it reads its own columns
    own = with_rows_permuted(s, ROTATION, seed=3)
    assert not np.array_equal(labels("effect_rotation", own), base)


def test_each_space_finds_its_planted_groups() -> None:
    s = two_structures()
    for method, column in (("effect_position", 0), ("effect_rotation", 3)):
        found = labels(method, s)
        truth = np.round((s.effect[:, column] - 0.2) / 0.3).astype(int)
        assert all(len(np.unique(truth[found == r])) == 1 for r in range(3)), method


def test_the_full_effect_former_is_the_thesis_s_effectim_and_only_the_columns_differ() -> None:
    s = two_structures()
    ctx = FormerContext(seed=4)
    for method, x in (
        ("effect", s.effect),
        ("effect_position", s.effect[:, POSITION]),
        ("effect_rotation", s.effect[:, ROTATION]),
    ):
        former = make_former(method, 4, ctx)
        assert isinstance(former, SpaceGMMFormer) and former.space == "effect"
        gmm = fit_gmm(x, 4, ctx.gmm, ctx.seed)  # EffectIM's GMM: same settings, same seed
        np.testing.assert_array_equal(former.fit_predict(s), gmm.predict(x))
        assert former.gmm.covariance_type == "tied" and former.name == method
    assert make_former("effect", 4, ctx).columns is None  # the whole effect, as before


# ----------------------------------------------------------------------------- config


def test_the_variants_are_fitted_only_when_asked() -> None:
    rcfg = LatentIMConfig().representation.regions
    assert rcfg.effect_space_variants == [] and "effect_position" not in rcfg.fitted_methods()
    assert load_config("demo").representation.regions.fitted_methods() == rcfg.methods
    asked = load_config_dict(
        {"representation": {"regions": {"effect_space_variants": ["effect_rotation"]}}}
    ).representation.regions
    assert asked.fitted_methods() == [*rcfg.methods, "effect_rotation"]
    assert asked.scanned_spaces() == [*rcfg.elbow_methods, "effect_rotation"]


@pytest.mark.parametrize(
    ("variants", "message"),
    [
        (["effect_size"], "effect_space_variants.0 = 'effect_size'"),
        (["effect_position", "effect_position"], "'effect_position' listed twice"),
    ],
)
def test_a_bad_variant_list_is_one_line(variants: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config_dict({"representation": {"regions": {"effect_space_variants": variants}}})
    assert message in str(err.value) and "\n" not in str(err.value)


# ----------------------------------------------------------------------------- the grid


def test_the_effect_spaces_grid_is_the_preregistered_one() -> None:
    cfg = LatentIMConfig()
    specs = Grid.named(cfg, EFFECT_SPACES).expand(cfg)
    assert len(specs) == 60
    for method in ("effect", "effect_position", "effect_rotation"):
        mine = [s for s in specs if s.method == method]
        assert len(mine) == 20  # N = 20 each
        assert {(s.strategy, s.steps, s.n_regions, s.epsilon) for s in mine} == {
            ("ime", 400, 5, 0.3)  # Fig. 8.2's region count for EffectIM: exploration.n_regions
        }
    keys = {s.labels_key for s in specs}
    assert keys == {labels_key(m, 5) for m in ("effect", "effect_position", "effect_rotation")}
    assert "labels_effect_position_k5" in keys and "labels_effect_rotation_k5" in keys
    # analysis runs: seeds of their own, none shared with Fig. 8.2's EffectIM
    fig = {s.seed for s in Grid.named(cfg, "fig8_2").expand(cfg) if s.method == "effect"}
    assert not fig & {s.seed for s in specs}
    # Fig. 8.2 keeps its five methods
    assert Grid.named(cfg, "fig8_2").methods == ("latent", "effect", "state", "action", "random")
