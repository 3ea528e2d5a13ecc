"""Paper-scale checks (``pytest -m slow``): the thesis config on the collected data sets."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from latentim.config import load_config
from latentim.fit import fit_all, load_fitted, read_interactions

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _complete(path: Path) -> bool:
    if not path.exists():
        return False
    from latentim.data.store import InteractionStore

    return InteractionStore.open(path).complete


@pytest.mark.skipif(not _complete(ROOT / "data/demo.zarr"), reason="data/demo.zarr not collected")
def test_thesis_config_on_the_demo_set_reloads_identically(tmp_path: Path) -> None:
    data = read_interactions(ROOT / "data/demo.zarr")
    out = fit_all(load_config("thesis"), data, tmp_path / "m", progress=False)
    models = load_fitted(out)
    valid = data.subset(data.valid)
    for method in ("latent", "effect", "state", "action", "random"):
        for k in (2, 5, 7):
            np.testing.assert_array_equal(
                models.predict(valid, method, k), models.labels(method, k)
            )


@pytest.mark.skipif(
    not os.environ.get("LATENTIM_FULL_MODELS"),
    reason="set LATENTIM_FULL_MODELS to a models folder fitted on data/tabletop.zarr",
)
def test_full_models_folder_reproduces_its_labels_from_the_raw_data() -> None:
    from latentim.data.store import open_interactions

    models = load_fitted(os.environ["LATENTIM_FULL_MODELS"])
    valid = open_interactions(models.manifest["data_path"], only_valid=True)  # depth stays lazy
    assert len(valid) == models.manifest["n_valid"]
    spaces = models.spaces(valid)
    np.testing.assert_array_equal(spaces.state, models.inputs["state"])
    for method in ("latent", "effect", "state", "action", "random"):
        k = models.config.representation.regions.n_regions
        labels = models.formers[(method, k)].predict(spaces)
        np.testing.assert_array_equal(labels, models.labels(method, k))
