"""fit_all / load_fitted / `latentim fit`: the contract files, identical labels, bad input."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from latentim.cli import main
from latentim.config import load_config_dict
from latentim.contract import (
    INPUTS_FILE,
    INTERACTION_FIELDS,
    MANIFEST_FILE,
    REGION_COLUMNS,
    REGIONS_FILE,
    labels_key,
)
from latentim.errors import DataError
from latentim.fit import fit_all, load_fitted
from latentim.versions import PROVENANCE_KEY, library_versions
from representation.synthetic import make_interactions, small_config_dict

METHODS = ("latent", "effect", "state", "action", "random")
COUNTS = (2, 3)


@pytest.fixture(scope="module")
def data():
    d = make_interactions(n=240, n_invalid=12, seed=0)
    flags = d.flags.copy()
    flags[[5, 7]] = 0  # the rows the bad-input cases spoil must be valid ones
    return replace(d, flags=flags)


@pytest.fixture(scope="module")
def fitted(data, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fit") / "models"
    return fit_all(load_config_dict(small_config_dict()), data, out, progress=False)


def test_the_manifest_records_the_install_that_fitted(fitted: Path) -> None:
    from latentim.fit import read_manifest

    manifest = read_manifest(fitted)
    assert manifest[PROVENANCE_KEY] == library_versions()


def test_exploration_inputs_follow_the_contract(fitted: Path, data) -> None:
    z = np.load(fitted / INPUTS_FILE)
    valid = data.flags == 0
    n = int(valid.sum())
    for name, dim in (("state", 8), ("action", 5), ("effect", 5)):
        assert z[name].shape == (n, dim) and z[name].dtype == np.float32
        assert z[name].min() >= 0 and z[name].max() <= 1
    assert z["effect_min"].dtype == np.float64 and z["effect_max"].shape == (5,)
    physical = z["effect_min"] + z["effect"] * (z["effect_max"] - z["effect_min"])
    np.testing.assert_allclose(physical, data.effect[valid], atol=1e-6)
    np.testing.assert_array_equal(z["index"], data.index[valid])
    assert z["index"].dtype == np.int64 and z["object_type"].dtype == np.int8
    np.testing.assert_array_equal(z["object_type"], data.object_type[valid])
    for method in METHODS:
        for k in COUNTS:
            labels = z[labels_key(method, k)]
            assert labels.dtype == np.int64 and labels.shape == (n,)
            assert labels.min() >= 0 and labels.max() < k


def test_regions_table_follows_the_contract(fitted: Path, data) -> None:
    df = pd.read_parquet(fitted / REGIONS_FILE)
    assert tuple(df.columns) == REGION_COLUMNS
    assert set(df["method"]) == set(METHODS)
    sizes = df.groupby(["method", "n_regions"])["n_points"].sum()
    assert (sizes == int((data.flags == 0).sum())).all()
    assert len(df) == len(METHODS) * sum(COUNTS)
    shares = df[["share_closed", "share_half_open", "share_open"]].sum(axis=1)
    np.testing.assert_allclose(shares[df["n_points"] > 0], 1.0)
    # effect regions with 2 components split lifted from non-lifted interactions
    eff = df[(df["method"] == "effect") & (df["n_regions"] == 2)]
    assert sorted(eff["share_lifted"].round(2)) == [0.0, 1.0]


def test_models_folder_has_models_config_hash_and_figures(fitted: Path) -> None:
    for name in (
        "autoencoder.pt",
        "vae.pt",
        "gmms.npz",
        "scaling.npz",
        "config.yaml",
        MANIFEST_FILE,
        "elbow.csv",
    ):
        assert (fitted / name).is_file(), name
    for fig in ("elbow", "latent_by_region", "latent_by_aperture", "ae_reconstructions"):
        assert (fitted / "figures" / f"{fig}.png").stat().st_size > 1000
    models = load_fitted(fitted)
    assert len(models.manifest["data_hash_sha256"]) == 64
    assert set(models.manifest["elbow"]["found"]) == {"latent", "effect"}
    assert models.config.representation.regions.n_regions == 3


def test_loading_gives_identical_labels(fitted: Path, data) -> None:
    models = load_fitted(fitted)
    valid = data.subset(data.valid)
    for method in METHODS:
        for k in COUNTS:
            np.testing.assert_array_equal(
                models.predict(valid, method, k), models.labels(method, k), err_msg=method
            )


def test_same_seed_same_everything_other_seed_differs(fitted: Path, data, tmp_path) -> None:
    again = fit_all(
        load_config_dict(small_config_dict()), data, tmp_path / "a", progress=False, figures=False
    )
    a, b = np.load(fitted / INPUTS_FILE), np.load(again / INPUTS_FILE)
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    other = fit_all(
        load_config_dict(small_config_dict(seed=1)),
        data,
        tmp_path / "b",
        progress=False,
        figures=False,
    )
    assert not np.array_equal(np.load(other / INPUTS_FILE)["state"], a["state"])


def _with(data, **fields):
    return replace(data, **fields)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda d: _with(d, effect=None), "field 'effect' is missing"),
        (lambda d: _with(d, action=d.action[:, :4]), r"'action' has shape \[240, 4\]"),
        (lambda d: _with(d, flags=d.flags[:10]), r"'flags' has shape \[10\]"),
        (lambda d: _with(d, depth=d.depth[:, :, :16]), "must be square"),
        (
            lambda d: _with(d, effect=np.where(np.arange(240)[:, None] == 7, np.nan, d.effect)),
            r"'effect' has 5 NaN/inf values in valid interactions \(first in row 7, index 7\)",
        ),
        (
            lambda d: _with(d, depth=np.where(np.arange(240)[:, None, None] == 5, np.inf, d.depth)),
            "'depth' has NaN/inf values in valid interaction row 5",
        ),
        (
            lambda d: _with(d, flags=np.where(np.arange(240) < 238, 1, 0).astype(np.uint8)),
            "2 valid interactions .* too few for 3 regions",
        ),
    ],
)
def test_bad_data_gets_a_clear_error(data, tmp_path, change, match) -> None:
    bad = change(data)
    with pytest.raises(DataError, match=match):
        fit_all(load_config_dict(small_config_dict()), bad, tmp_path / "m", progress=False)
    assert not (tmp_path / "m").exists()


def test_failed_fit_keeps_an_earlier_models_folder(fitted: Path, data, tmp_path) -> None:
    before = (fitted / INPUTS_FILE).read_bytes()
    bad = _with(data, depth=np.full_like(data.depth, np.nan))
    with pytest.raises(DataError, match="NaN/inf"):
        fit_all(load_config_dict(small_config_dict()), bad, fitted, progress=False)
    assert (fitted / INPUTS_FILE).read_bytes() == before
    assert not list(fitted.parent.glob(".models.partial-*"))


def test_refuses_to_overwrite_a_foreign_folder(data, tmp_path) -> None:
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(DataError, match="not a latentim models folder"):
        fit_all(load_config_dict(small_config_dict()), data, tmp_path, progress=False)
    assert (tmp_path / "notes.txt").read_text() == "keep me"


def test_corrupted_models_folder(fitted: Path, tmp_path) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(fitted, copy)
    (copy / "vae.pt").write_bytes(b"garbage")
    with pytest.raises(DataError, match=r"vae.pt is corrupted"):
        load_fitted(copy)
    shutil.copy(fitted / "vae.pt", copy / "vae.pt")
    (copy / "gmms.npz").unlink()
    with pytest.raises(DataError, match=r"gmms.npz is missing"):
        load_fitted(copy)
    with pytest.raises(DataError, match=r"manifest\.json is missing"):
        load_fitted(tmp_path)


def _save_npz(data, path: Path, drop: str | None = None) -> Path:
    fields = {f: getattr(data, f) for f in INTERACTION_FIELDS if f != drop}
    np.savez(path, **fields)
    return path


def test_cli_fit_writes_models_and_reports_bad_data_in_one_line(data, tmp_path, capsys) -> None:
    import yaml

    cfg = tmp_path / "small.yaml"
    small = small_config_dict()
    small["representation"]["vae"]["epochs"] = 2
    cfg.write_text(yaml.safe_dump(small))
    good = _save_npz(data, tmp_path / "d.npz")
    with pytest.raises(SystemExit) as ok:
        main(
            [
                "fit",
                "--data",
                str(good),
                "--out",
                str(tmp_path / "m"),
                "--config",
                str(cfg),
                "-q",
                "--no-figures",
                "--set",
                "representation.autoencoder.epochs=1",
            ]
        )
    assert ok.value.code in (0, None)
    assert (tmp_path / "m" / INPUTS_FILE).is_file()
    capsys.readouterr()
    broken = _save_npz(data, tmp_path / "broken.npz", drop="effect")
    with pytest.raises(SystemExit) as err:
        main(["fit", "--data", str(broken), "--out", str(tmp_path / "m2"), "-q"])
    assert err.value.code == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"error: data set {broken}: field 'effect' is missing"]
    with pytest.raises(SystemExit) as bad_cfg:
        main(
            [
                "fit",
                "--data",
                str(good),
                "--out",
                str(tmp_path / "m3"),
                "--set",
                "representation.regions.n_regions=1",
            ]
        )
    assert bad_cfg.value.code == 2


def test_vae_latent_usage_reports_every_dimension(fitted: Path) -> None:
    models = load_fitted(fitted)
    sae = models.stored_spaces().concatenated()
    usage = models.vae.latent_usage(sae)
    assert len(usage.kl_per_dim) == 3 and min(usage.kl_per_dim) >= -1e-6
    assert usage.n_active == sum(usage.active)
    latent = np.load(fitted / INPUTS_FILE)["latent"]  # mu(z) of every interaction
    np.testing.assert_allclose(
        models.vae.encode(sae).std(axis=0, ddof=1), latent.std(axis=0, ddof=1), rtol=1e-3
    )


def test_the_manifest_and_the_regions_summarise_the_fit(fitted: Path) -> None:
    from latentim.fit import read_manifest, read_regions
    from latentim.fit.figures import purity_table_markdown

    manifest, regions = read_manifest(fitted), read_regions(fitted)
    assert manifest["n_interactions"] == 240 and 0 < manifest["n_valid"] <= 240
    for method, title in (("latent", "LatentIM (latent space)"), ("random", "RandomIM")):
        table = purity_table_markdown(regions, method, manifest["n_regions"])
        assert table.startswith(f"**{title}, 3 regions**") and table.count("\n| R") == 3
    assert manifest["elbow"]["counts"][0] == 2 and manifest["elbow"]["counts"][-1] == 6
    assert "latent" in manifest["elbow"]["found"]
