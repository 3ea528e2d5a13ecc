"""An empty region is recorded by the fit and skipped (with its reason) by the grid."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml

from latentim.config import load_config_dict
from latentim.errors import DataError
from latentim.exploration.runner import Grid, run_grid, small_regions
from latentim.fit import fit_all, steps
from latentim.regions.base import RegionSpaces
from latentim.regions.formers import SpaceGMMFormer, make_former
from representation.synthetic import make_interactions, small_config_dict


class DropsLastRegion(SpaceGMMFormer):
    """An effect former whose last region never gets an interaction."""

    def predict(self, spaces: RegionSpaces) -> np.ndarray:
        labels = super().predict(spaces)
        labels[labels == self.n_regions - 1] = 0
        return labels


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    def make(method: str, k: int, ctx: Any) -> Any:
        if (method, k) == ("effect", 3):
            return DropsLastRegion("effect", k, ctx.gmm, ctx.seed)
        return make_former(method, k, ctx)

    out = tmp_path_factory.mktemp("empty") / "models"
    cfg = small_config_dict()
    cfg["representation"]["regions"]["elbow_methods"] = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(steps, "make_former", make)
        fit_all(load_config_dict(cfg), make_interactions(n=240), out, progress=False, figures=False)
    return out


def test_the_fit_records_the_empty_region_instead_of_refusing(models: Path) -> None:
    manifest = json.loads((models / "manifest.json").read_text())
    (entry,) = manifest["empty_regions"]
    assert entry["method"] == "effect" and entry["n_regions"] == 3 and entry["regions"] == [2]
    assert "most probable component of no interaction" in entry["reason"]
    regions = pd.read_parquet(models / "regions.parquet")
    row = regions[(regions["method"] == "effect") & (regions["n_regions"] == 3)].iloc[2]
    assert row["n_points"] == 0 and row["label"] == "empty"


def tiny() -> Any:
    return load_config_dict(
        {"exploration": {"hidden_units": 16, "K": 16, "steps": 3, "probe_every": 3}}
    )


def test_the_grid_skips_the_cell_with_an_empty_region_and_says_why(
    models: Path, tmp_path: Path
) -> None:
    grid = Grid.of(methods=("latent", "effect"), region_counts=(2, 3), runs=2)
    # the CLI's note on small regions no longer stops at the empty one
    assert small_regions(tiny(), models / "exploration_inputs.npz", grid.expand(tiny())) == []
    exp = run_grid(tiny(), models, tmp_path / "exp", grid, progress=False)
    runs = pd.read_parquet(exp / "runs.parquet")
    cells = set(zip(runs["method"], runs["n_regions"], strict=True))
    assert cells == {("latent", 2), ("latent", 3), ("effect", 2)}
    header = yaml.safe_load((exp / "experiment.yaml").read_text())
    assert header["n_runs"] == 8  # the grid's size; 2 of its runs were skipped
    (skipped,) = header["skipped_cells"]
    assert skipped["method"] == "effect" and skipped["n_regions"] == 3
    assert skipped["runs"] == 2 and skipped["empty_regions"] == [2]
    assert "most probable component of no interaction" in skipped["reason"]
    regions = pd.read_parquet(exp / "regions.parquet")
    assert ((regions["method"] == "effect") & (regions["n_regions"] == 3)).sum() == 3
    # resuming the same grid on the same inputs is accepted
    run_grid(tiny(), models, tmp_path / "exp", grid, progress=False)


def test_a_grid_with_only_empty_cells_is_refused_in_one_line(models: Path, tmp_path: Path) -> None:
    grid = Grid.of(methods=("effect",), region_counts=(3,), runs=1)
    with pytest.raises(DataError, match=r"every run of grid 'custom'.*labels_effect_k3: \[2\]"):
        run_grid(tiny(), models, tmp_path / "exp", grid, progress=False)
