"""The fit writes EffectIM's effect-space variants when asked, and nothing else changes;
grid effect_spaces explores them (docs/preregistration.md §4)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from latentim.config import ConfigError, LatentIMConfig, load_config_dict
from latentim.contract import (
    EFFECT_SPACES,
    ELBOW_FILE,
    GMMS_FILE,
    INPUTS_FILE,
    MANIFEST_FILE,
    REGIONS_FILE,
    labels_key,
)
from latentim.errors import DataError
from latentim.exploration.runner import Grid, run_grid
from latentim.fit import fit_all, load_fitted
from latentim.pipeline import PipelinePlan, run_pipeline
from latentim.regions.formers import space_features
from latentim.regions.gmm import GMMParams, fit_gmm
from representation.synthetic import make_interactions, small_config_dict

VARIANTS = ["effect_position", "effect_rotation"]
FIVE = ("latent", "effect", "state", "action", "random")
COUNTS = (2, 3)


def config(variants: list[str]) -> LatentIMConfig:
    data = small_config_dict()
    data["representation"]["regions"]["effect_space_variants"] = variants
    data["exploration"].update(hidden_units=16, K=32, steps=6, probe_every=3, shard_runs=6)
    data["exploration"]["grids"][EFFECT_SPACES] = {
        "methods": ["effect", *VARIANTS],
        "runs": 2,
    }
    return load_config_dict(data)


@pytest.fixture(scope="module")
def data():
    return make_interactions(n=240, seed=0)


@pytest.fixture(scope="module")
def plain(data, tmp_path_factory) -> Path:
    return fit_all(config([]), data, tmp_path_factory.mktemp("plain") / "models", progress=False)


@pytest.fixture(scope="module")
def asked(data, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("asked") / "models"
    return fit_all(config(VARIANTS), data, out, progress=False)


def test_fit_writes_the_variants_labels_regions_and_elbow_scans(asked: Path) -> None:
    inputs = np.load(asked / INPUTS_FILE)
    n = len(inputs["effect"])
    for method in VARIANTS:
        for k in COUNTS:
            labels = inputs[labels_key(method, k)]
            assert labels.shape == (n,) and labels.min() >= 0 and labels.max() < k
    regions = pd.read_parquet(asked / REGIONS_FILE)
    for method in VARIANTS:
        mine = regions[regions["method"] == method]
        assert sorted(set(mine["n_regions"])) == list(COUNTS)
        assert (mine.groupby("n_regions")["n_points"].sum() == n).all()
    elbow = pd.read_csv(asked / ELBOW_FILE)
    assert set(elbow["method"]) == {"latent", "effect", *VARIANTS}
    manifest = json.loads((asked / MANIFEST_FILE).read_text())
    assert manifest["methods"] == [*FIVE, *VARIANTS]
    assert set(manifest["elbow"]["found"]) == {"latent", "effect", *VARIANTS}


def test_the_variants_elbow_scores_their_own_columns() -> None:
    from dataclasses import replace

    from latentim.config.representation import RegionsConfig
    from latentim.contract import former_seed_name
    from latentim.fit.progress import Progress
    from latentim.fit.seeding import derive_seed
    from latentim.fit.steps import elbow_scan
    from latentim.fit.threads import FitJobs
    from latentim.regions import RegionSpaces

    rng = np.random.default_rng(0)
    spaces = RegionSpaces(*(rng.uniform(size=(120, d)) for d in (8, 5, 5)))
    rcfg = RegionsConfig(
        elbow_methods=["effect"], effect_space_variants=VARIANTS, elbow_max=5, n_init=2
    )
    with Progress(False) as bar:
        scan = elbow_scan(rcfg, spaces, np.zeros((120, 3)), 7, bar, FitJobs.here(1))
    assert list(dict.fromkeys(scan.table["method"])) == ["effect", *VARIANTS]
    params = replace(GMMParams.from_config(rcfg), n_init=rcfg.elbow_n_init)
    for method in ("effect", *VARIANTS):
        x = space_features(method, spaces)
        seed = derive_seed(7, former_seed_name(method, 4, "elbow"))
        row = scan.table[(scan.table["method"] == method) & (scan.table["n_components"] == 4)]
        assert float(row["score"].iloc[0]) == fit_gmm(x, 4, params, seed).score(x)
    assert set(scan.found) == {"effect", *VARIANTS}


def test_asking_for_the_variants_changes_nothing_the_five_formers_wrote(
    plain: Path, asked: Path
) -> None:
    old, new = np.load(plain / INPUTS_FILE), np.load(asked / INPUTS_FILE)
    assert set(new.files) - set(old.files) == {labels_key(m, k) for m in VARIANTS for k in COUNTS}
    for name in old.files:
        np.testing.assert_array_equal(new[name], old[name], err_msg=name)
    old_gmms, new_gmms = np.load(plain / GMMS_FILE), np.load(asked / GMMS_FILE)
    for name in old_gmms.files:
        np.testing.assert_array_equal(new_gmms[name], old_gmms[name], err_msg=name)
    old_regions = pd.read_parquet(plain / REGIONS_FILE)
    new_regions = pd.read_parquet(asked / REGIONS_FILE)
    pd.testing.assert_frame_equal(
        new_regions[new_regions["method"].isin(FIVE)].reset_index(drop=True), old_regions
    )
    old_elbow, new_elbow = pd.read_csv(plain / ELBOW_FILE), pd.read_csv(asked / ELBOW_FILE)
    pd.testing.assert_frame_equal(new_elbow[new_elbow["method"].isin(FIVE)], old_elbow)


def test_the_stored_variants_predict_their_labels_again(asked: Path) -> None:
    models = load_fitted(asked)
    spaces = models.stored_spaces()
    for method in VARIANTS:
        former = models.formers[(method, 3)]
        np.testing.assert_array_equal(former.predict(spaces), models.labels(method, 3))


def test_explore_runs_the_effect_spaces_grid(asked: Path, tmp_path: Path) -> None:
    cfg = config(VARIANTS)
    out = run_grid(cfg, asked, tmp_path / "exp", Grid.named(cfg, EFFECT_SPACES), progress=False)
    runs = pd.read_parquet(out / "runs.parquet")
    assert runs.groupby("method").size().to_dict() == {m: 2 for m in ("effect", *VARIANTS)}
    assert set(runs["grid"]) == {EFFECT_SPACES} and set(runs["n_regions"]) == {3}
    probes = pd.read_parquet(out / "probes.parquet")
    assert probes["mse"].notna().all() and set(probes["run_id"]) == set(runs["run_id"])
    regions = pd.read_parquet(out / "regions.parquet")
    assert set(regions["method"]) == {"effect", *VARIANTS}


def test_explore_without_the_variants_says_how_to_fit_them(plain: Path, tmp_path: Path) -> None:
    cfg = config([])
    with pytest.raises(DataError) as err:
        run_grid(cfg, plain, tmp_path / "exp", Grid.named(cfg, EFFECT_SPACES), progress=False)
    message = str(err.value)
    assert "no label array 'labels_effect_position_k3'" in message and "\n" not in message
    assert "effect_space_variants=[effect_position,effect_rotation]" in message
    assert not (tmp_path / "exp").exists()


def test_a_pipeline_that_would_not_fit_the_variants_stops_before_it_starts(
    tmp_path: Path,
) -> None:
    plan = PipelinePlan(
        tmp_path / "out", stages=("fit", "explore"), grids=(EFFECT_SPACES,), progress=False
    )
    with pytest.raises(ConfigError, match="effect_space_variants"):
        run_pipeline(config([]), plan)
    assert not (tmp_path / "out").exists()
