"""The VAE seed study and --reuse-encoder: seeds on the same state codes, one folder each."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml
from sklearn.metrics import adjusted_rand_score

from latentim.cli import main
from latentim.config import ConfigError, load_config_dict
from latentim.contract import (
    INPUTS_FILE,
    REGIONS_FILE,
    STATE_CODES_FILE,
    VAE_SEEDS_FILE,
    VAE_SEEDS_SUMMARY,
    labels_key,
)
from latentim.errors import DataError
from latentim.exploration.inputs import load_inputs
from latentim.exploration.runner import Grid, run_grid
from latentim.fit import fit_all, load_fitted, with_vae_seed
from latentim.representation.autoencoder import DepthAutoencoder
from representation.synthetic import make_interactions, small_config_dict

N_SEEDS = 3
COUNTS = (2, 3)


@pytest.fixture(scope="module")
def data():
    d = make_interactions(n=240, n_invalid=12, seed=0)
    return replace(d, flags=d.flags.copy())


@pytest.fixture(scope="module")
def config():
    return load_config_dict(small_config_dict())


@pytest.fixture(scope="module")
def study(data, config, tmp_path_factory) -> Iterator[tuple[Path, int]]:
    """The fit with the seed study, and how many times it trained the autoencoder."""
    out = tmp_path_factory.mktemp("seeds") / "models"
    calls = []
    original = DepthAutoencoder.fit

    def counting_fit(ae: DepthAutoencoder, *args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        return original(ae, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(DepthAutoencoder, "fit", counting_fit)
        fit_all(config, data, out, progress=False, vae_seeds=N_SEEDS)
    yield out, len(calls)


def arrays(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / INPUTS_FILE) as z:
        return {k: z[k] for k in z.files}


def no_autoencoder_training(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError("the autoencoder was trained although it is reused")


def test_the_autoencoder_is_trained_once_for_all_seeds(study) -> None:
    assert study[1] == 1


def test_study_records_usage_regions_and_ari_of_every_seed(study, data) -> None:
    out, _ = study
    rec = json.loads((out / VAE_SEEDS_FILE).read_text())
    assert rec["n_seeds"] == N_SEEDS and rec["variant"] == "keras"
    assert [s["seed_index"] for s in rec["seeds"]] == list(range(N_SEEDS))
    assert len({s["streams"]["init"] for s in rec["seeds"]}) == N_SEEDS
    n_valid = int((data.flags == 0).sum())
    for s in rec["seeds"]:
        usage = s["latent_usage"]
        assert len(usage["kl_per_dim_nats"]) == 3
        assert usage["n_active"] == sum(k > rec["active_kl_nats"] for k in usage["kl_per_dim_nats"])
        regions = pd.DataFrame(s["regions"])
        assert set(regions["method"]) == {"latent"}
        assert (regions.groupby("n_regions")["n_points"].sum() == n_valid).all()
        assert {"label", "share_lifted", "share_open", "share_cup"} <= set(regions.columns)
    labels = {
        k: [arrays(out / s["folder"])[labels_key("latent", k)] for s in rec["seeds"]]
        for k in COUNTS
    }
    for k in COUNTS:
        matrix = np.array(rec["ari"][str(k)]["matrix"])
        assert matrix.shape == (N_SEEDS, N_SEEDS)
        np.testing.assert_array_equal(np.diag(matrix), 1.0)
        for i in range(N_SEEDS):
            for j in range(N_SEEDS):
                assert matrix[i, j] == pytest.approx(
                    adjusted_rand_score(labels[k][i], labels[k][j])
                )
        pairs = matrix[np.triu_indices(N_SEEDS, 1)]
        assert rec["ari"][str(k)]["mean"] == pytest.approx(pairs.mean())
    md = (out / VAE_SEEDS_SUMMARY).read_text()
    assert "Adjusted Rand index" in md and md.count("\n| 2 |") >= 1
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["vae_seed_study"] == {"n_seeds": N_SEEDS, "file": VAE_SEEDS_FILE}


def test_seed_folders_are_complete_models_folders(study, data) -> None:
    out, _ = study
    main_arrays = arrays(out)
    valid = data.subset(data.flags == 0)
    for s in range(N_SEEDS):
        folder = out / "vae_seeds" / f"seed_{s}"
        load_inputs(folder)  # what `latentim explore --inputs` reads
        models = load_fitted(folder)
        assert models.config.representation.vae.seed_index == s
        assert models.manifest["vae"]["seed_index"] == s
        assert models.manifest["vae_seed_of"] == {"parent": "../..", "seed_index": s}
        got = arrays(folder)
        for k in COUNTS:
            np.testing.assert_array_equal(
                models.predict(valid, "latent", k), got[labels_key("latent", k)]
            )
        for name, value in main_arrays.items():
            if s == 0 or not (name == "latent" or name.startswith("labels_latent")):
                np.testing.assert_array_equal(got[name], value, err_msg=f"seed {s}: {name}")
        regions = pd.read_parquet(folder / REGIONS_FILE)
        assert set(regions["method"]) == {"latent", "effect", "state", "action", "random"}
        assert (folder / STATE_CODES_FILE).is_file()
        assert (folder / "figures" / "latent_by_region.png").is_file()
    one, two = arrays(out / "vae_seeds" / "seed_1"), arrays(out / "vae_seeds" / "seed_2")
    assert not np.array_equal(one["latent"], two["latent"])


@pytest.mark.parametrize("seed_index", [0, 2])
def test_reuse_encoder_gives_the_folder_of_that_vae_seed(
    study, data, config, tmp_path, monkeypatch, seed_index: int
) -> None:
    out, _ = study
    monkeypatch.setattr(DepthAutoencoder, "fit", no_autoencoder_training)
    again = fit_all(
        with_vae_seed(config, seed_index),
        data,
        tmp_path / "again",
        progress=False,
        reuse_encoder=out,
    )
    expected = out if seed_index == 0 else out / "vae_seeds" / f"seed_{seed_index}"
    want, got = arrays(expected), arrays(again)
    assert sorted(want) == sorted(got)
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    pd.testing.assert_frame_equal(
        pd.read_parquet(again / REGIONS_FILE), pd.read_parquet(expected / REGIONS_FILE)
    )
    manifest = json.loads((again / "manifest.json").read_text())
    assert manifest["autoencoder"]["reused_from"] == str(out)
    assert (again / "figures" / "ae_reconstructions.png").is_file()  # copied


def test_reuse_encoder_refuses_what_it_cannot_reuse(study, data, config, tmp_path) -> None:
    out, _ = study
    other_ae = load_config_dict(
        {**small_config_dict(), "representation": {"autoencoder": {"epochs": 3}}}
    )
    with pytest.raises(ConfigError, match=r"representation\.autoencoder\.\w+ is"):
        fit_all(other_ae, data, tmp_path / "a", progress=False, reuse_encoder=out)
    with pytest.raises(ConfigError, match="fitted with seed 0, this config has seed 4"):
        fit_all(
            load_config_dict(small_config_dict(seed=4)),
            data,
            tmp_path / "b",
            progress=False,
            reuse_encoder=out,
        )
    other_data = make_interactions(n=240, n_invalid=12, seed=1)
    with pytest.raises(DataError, match="fitted on another data set"):
        fit_all(config, other_data, tmp_path / "c", progress=False, reuse_encoder=out)
    assert not (tmp_path / "c").exists()  # nothing written
    old = tmp_path / "old"
    old.mkdir()
    for f in out.iterdir():
        if f.is_file() and f.name != STATE_CODES_FILE:
            (old / f.name).write_bytes(f.read_bytes())
    with pytest.raises(DataError, match=r"state_codes\.npz is missing"):
        fit_all(config, data, tmp_path / "d", progress=False, reuse_encoder=old)
    with pytest.raises(ConfigError, match="--vae-seeds 1"):
        fit_all(config, data, tmp_path / "e", progress=False, vae_seeds=1)


def test_explore_runs_on_a_seed_folder(study, tmp_path) -> None:
    out, _ = study
    cfg = load_config_dict(
        {"exploration": {"hidden_units": 16, "K": 16, "steps": 3, "probe_every": 3, "n_regions": 3}}
    )
    exp = run_grid(
        cfg, out / "vae_seeds" / "seed_1", tmp_path / "exp", Grid.of(runs=1), progress=False
    )
    runs = pd.read_parquet(exp / "runs.parquet")
    assert list(runs["method"]) == ["latent"] and list(runs["n_regions"]) == [3]


def test_cli_fit_runs_the_seed_study_and_reuses_an_encoder(data, tmp_path, capsys) -> None:
    cfg = small_config_dict()
    cfg["representation"]["vae"]["epochs"] = 2
    cfg["representation"]["regions"]["elbow_methods"] = []
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(cfg))
    npz = tmp_path / "d.npz"
    fields = ("depth", "object_type", "object_params", "action", "effect", "flags", "index")
    np.savez(npz, **{f: getattr(data, f) for f in fields})
    common = ["--data", str(npz), "--config", str(path), "-q", "--no-figures"]
    with pytest.raises(SystemExit) as ok:
        main(["fit", *common, "--out", str(tmp_path / "m"), "--vae-seeds", "2"])
    assert ok.value.code in (0, None)
    printed = capsys.readouterr().out
    assert "VAE seed study, 2 seeds" in printed and "active" in printed
    assert (tmp_path / "m" / "vae_seeds" / "seed_1" / INPUTS_FILE).is_file()
    with pytest.raises(SystemExit) as reuse:
        main(
            [
                "fit",
                *common,
                "--out",
                str(tmp_path / "m1"),
                "--reuse-encoder",
                str(tmp_path / "m"),
                "--set",
                "representation.vae.seed_index=1",
            ]
        )
    assert reuse.value.code in (0, None)
    np.testing.assert_array_equal(
        arrays(tmp_path / "m1")["latent"], arrays(tmp_path / "m" / "vae_seeds" / "seed_1")["latent"]
    )
    capsys.readouterr()
    with pytest.raises(SystemExit) as bad:
        main(["fit", *common, "--out", str(tmp_path / "m2"), "--vae-seeds", "1"])
    assert bad.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: --vae-seeds 1: give 0 (no study) or at least 2 seeds"
    ]
