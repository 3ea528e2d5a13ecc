"""Loading experiment folders: validation messages, run-id renumbering, weighted MSE."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from latentim.errors import DataError
from latentim.report.records import (
    load_experiment,
    load_experiments,
    region_count,
    region_labels,
    weighted_probe_errors,
)


def test_weighted_mse_hand_computed():
    probes = pd.DataFrame(
        {"run_id": [0, 0, 0, 0], "step": [0, 0, 10, 10], "region": [0, 1, 0, 1],
         "n_points": [1, 3, 1, 3], "mse": [0.4, 0.0, 0.2, 0.2],
         "mae_dx_cm": [4.0, 0.0, 1.0, 1.0], "mae_dy_cm": [0.0] * 4, "mae_dz_cm": [0.0] * 4,
         "mae_dphi_deg": [8.0, 0.0, 2.0, 2.0]}
    )  # fmt: skip
    w = weighted_probe_errors(probes)
    assert w["wmse"].tolist() == pytest.approx([0.1, 0.2])
    assert w["mae_dx_cm"].tolist() == pytest.approx([1.0, 1.0])
    assert w["mae_dphi_deg"].tolist() == pytest.approx([2.0, 2.0])


def test_load_keeps_grid_and_infers_it_when_absent(make_experiment):
    exp = load_experiment(make_experiment("fig8_2", n_runs=2, steps=21))
    assert exp.grids == ["fig8_2"]
    assert len(exp.runs) == 10
    inferred = load_experiment(
        make_experiment("table8_1", n_runs=2, steps=21, with_grid_column=False)
    )
    assert inferred.grids == ["table8_1"]


def test_run_ids_unique_across_folders(make_experiment):
    a = make_experiment("fig8_2", n_runs=2, steps=21)
    b = make_experiment("strategies", n_runs=2, steps=21)
    exp = load_experiments([a, b])
    assert exp.runs["run_id"].is_unique
    assert len(exp.runs) == 10 + 6
    # every steps/probes row still belongs to a run of its own folder
    merged = exp.probes.merge(exp.runs[["run_id", "grid"]], on="run_id")
    assert len(merged) == len(exp.probes)
    assert set(exp.runs.loc[exp.runs["grid"] == "strategies", "source_run_id"]) == set(range(6))


def test_missing_file_names_it(make_experiment):
    folder = make_experiment("fig8_2", n_runs=1, steps=11)
    (folder / "probes.parquet").unlink()
    with pytest.raises(DataError, match=r"probes\.parquet: missing"):
        load_experiment(folder)


def test_missing_column_names_it(make_experiment):
    folder = make_experiment("fig8_2", n_runs=1, steps=11)
    pd.read_parquet(folder / "steps.parquet").drop(columns="lp").to_parquet(
        folder / "steps.parquet"
    )
    with pytest.raises(DataError, match=r"steps\.parquet: missing column\(s\) lp"):
        load_experiment(folder)


def test_nan_probe_and_corrupt_file_are_refused(make_experiment):
    folder = make_experiment("fig8_2", n_runs=1, steps=11)
    probes = pd.read_parquet(folder / "probes.parquet")
    probes.loc[3, "mse"] = np.nan
    probes.to_parquet(folder / "probes.parquet")
    with pytest.raises(DataError, match=r"column mse has 1 non-finite value"):
        load_experiment(folder)
    (folder / "runs.parquet").write_bytes(b"not parquet")
    with pytest.raises(DataError, match=r"runs\.parquet: not a readable Parquet"):
        load_experiment(folder)


def test_orphan_run_and_unknown_method_are_refused(make_experiment):
    folder = make_experiment("fig8_2", n_runs=1, steps=11)
    runs = pd.read_parquet(folder / "runs.parquet")
    runs.iloc[1:].to_parquet(folder / "runs.parquet")
    with pytest.raises(DataError, match=r"run_id\(s\) \[0\] not in runs\.parquet"):
        load_experiment(folder)
    runs.loc[0, "method"] = "vae"
    runs.to_parquet(folder / "runs.parquet")
    with pytest.raises(DataError, match="unknown method"):
        load_experiment(folder)


def test_a_registered_former_listed_by_the_grid_is_readable(make_experiment):
    folder = make_experiment("fig8_2", n_runs=1, steps=11)
    runs = pd.read_parquet(folder / "runs.parquet")
    runs.loc[0, "method"] = "mine"  # a user's former: explore lists it in the grid it ran
    runs.to_parquet(folder / "runs.parquet")
    header = {"grid": {"name": "custom", "methods": ["mine", "effect"]}}
    (folder / "experiment.yaml").write_text(yaml.safe_dump(header))
    assert "mine" in set(load_experiment(folder).runs["method"])
    runs.loc[1, "method"] = "vae"  # named by no grid: a damaged cell, still refused
    runs.to_parquet(folder / "runs.parquet")
    with pytest.raises(DataError, match=r"unknown method\(s\) \['vae'\]"):
        load_experiment(folder)


def test_region_labels_prefix_and_fallback():
    regions = pd.DataFrame(
        {"method": ["latent", "latent"], "n_regions": [3, 3], "region": [0, 2],
         "n_points": [1, 1], "label": ["n_push", "l_pinch"]}
    )  # fmt: skip
    assert region_labels(regions, "latent", 3) == {0: "R1 n_push", 1: "R2", 2: "R3 l_pinch"}


def test_the_region_count_is_read_from_the_runs_not_voted() -> None:
    runs = pd.DataFrame(
        {
            "grid": ["fig8_2", "table8_2", "table8_2", "table8_2", "strategies"],
            "method": ["latent"] * 5,
            "n_regions": [5, 2, 2, 3, 5],
        }
    )
    # Table 8.2's runs use k = 2 most, but they vary k: the other grids name the one k
    assert region_count(runs, "latent") == 5
    assert region_count(runs[runs["grid"] == "table8_2"], "latent") is None
    # two grids that explored different k: the records hold no one k
    runs.loc[4, "n_regions"] = 3
    assert region_count(runs, "latent") is None
