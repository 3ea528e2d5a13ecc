"""The (S, A) routing of the region labels and the predictability bound, as the fit writes them."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from latentim.config import load_config_dict
from latentim.contract import (
    INPUTS_FILE,
    MANIFEST_FILE,
    PREDICTABILITY_FILE,
    ROUTING_COLUMNS,
    ROUTING_FILE,
    ROUTING_TABLE,
    labels_key,
    routed_key,
)
from latentim.data.predictability import predictability_bound
from latentim.fit import fit_all
from latentim.fit.routing import route_out_of_fold
from representation.synthetic import make_interactions, small_config_dict


def _points(n: int = 600, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(size=(n, 13))


@pytest.mark.filterwarnings("ignore:The number of unique classes:UserWarning")
def test_a_points_own_label_never_routes_it() -> None:
    x = _points(300)
    ids = np.arange(len(x))  # every point its own region: only its own label could be right
    r = route_out_of_fold(x, ids, seed=0)
    assert r.accuracy == 0.0
    assert r.splitter == "KFold"  # regions of one point: no stratification


def test_labels_that_are_a_function_of_x_route_well() -> None:
    x = _points()
    x[:, 2:] *= 0.1  # the label's two features dominate the distances
    labels = (x[:, 0] > 0.5).astype(np.int64) + 2 * (x[:, 1] > 0.5)
    r = route_out_of_fold(x, labels, seed=0)
    assert r.accuracy > 0.95
    assert (r.splitter, r.folds, r.neighbours) == ("StratifiedKFold", 5, 15)
    random = route_out_of_fold(x, np.random.default_rng(1).integers(4, size=len(x)), seed=0)
    assert random.accuracy < 0.4  # chance is 0.25: labels independent of x


def test_a_small_region_lowers_the_folds() -> None:
    x = _points(200)
    labels = np.zeros(len(x), dtype=np.int64)
    labels[:3] = 1  # 3 points: 3 stratified folds, each with one of them held out
    r = route_out_of_fold(x, labels, seed=0)
    assert (r.splitter, r.folds) == ("StratifiedKFold", 3)
    assert r.routed.shape == (200,) and r.routed.dtype == np.int64


def test_the_seed_decides_the_folds() -> None:
    x = _points()
    labels = np.random.default_rng(2).integers(3, size=len(x))
    a, b = (route_out_of_fold(x, labels, seed=s).routed for s in (0, 0))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, route_out_of_fold(x, labels, seed=1).routed)


@pytest.mark.parametrize(
    ("x", "labels", "match"),
    [
        (np.zeros((5, 3, 1)), np.zeros(5, dtype=int), "x: shape"),
        (np.zeros((5, 3)), np.zeros(4, dtype=int), "labels: shape"),
        (np.zeros((5, 3)), np.zeros(5), "labels: shape"),
        (np.full((5, 3), np.nan), np.zeros(5, dtype=int), "NaN"),
    ],
)
def test_bad_input_names_the_argument(x: np.ndarray, labels: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        route_out_of_fold(x, labels, seed=0)


ROUTE_SCRIPT = """
import hashlib, sys
import numpy as np
from latentim.fit.routing import route_out_of_fold
x = np.random.default_rng(0).uniform(size=(3000, 13))
labels = (x[:, 0] * 5).astype(np.int64)
labels[np.random.default_rng(1).uniform(size=3000) < 0.3] = 2
print(hashlib.sha256(route_out_of_fold(x, labels, seed=7).routed.tobytes()).hexdigest())
"""


def test_routing_does_not_depend_on_the_thread_count() -> None:
    digests = set()
    for threads in ("1", "2"):
        env = {**os.environ, "OMP_NUM_THREADS": threads, "OPENBLAS_NUM_THREADS": threads}
        run = subprocess.run(
            [sys.executable, "-c", ROUTE_SCRIPT], capture_output=True, text=True, env=env
        )
        assert run.returncode == 0, run.stderr[-2000:]
        digests.add(run.stdout.strip())
    assert len(digests) == 1


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fit") / "models"
    cfg = load_config_dict(small_config_dict())
    return fit_all(cfg, make_interactions(n=240, n_invalid=12, seed=0), out, progress=False)


def test_the_fit_routes_every_label_array(fitted: Path) -> None:
    with np.load(fitted / INPUTS_FILE) as npz:
        inputs = {k: npz[k] for k in npz.files}
    with np.load(fitted / ROUTING_FILE) as npz:
        routed = {k: npz[k] for k in npz.files}
    table = pd.read_csv(fitted / ROUTING_TABLE)
    assert list(table.columns) == list(ROUTING_COLUMNS)
    keys = sorted(k for k in inputs if k.startswith("labels_"))
    assert sorted(table["key"]) == keys
    x = np.concatenate([inputs["state"], inputs["action"]], axis=1)
    for row in table.itertuples():
        labels = inputs[labels_key(row.method, row.n_regions)]
        r = routed[routed_key(row.method, row.n_regions)]
        assert r.shape == labels.shape and r.dtype == np.int64
        assert row.accuracy == pytest.approx(np.mean(r == labels))
        assert r.min() >= 0 and r.max() < row.n_regions
    # the state former's regions are a function of S: (S, A) routes them better than random
    acc = table.set_index("key")["accuracy"]
    assert acc[labels_key("state", 2)] > acc[labels_key("random", 2)]
    assert x.shape[1] == 13


def test_the_fit_writes_the_predictability_bound(fitted: Path) -> None:
    import json

    manifest = json.loads((fitted / MANIFEST_FILE).read_text())
    table = pd.read_csv(fitted / PREDICTABILITY_FILE)
    with np.load(fitted / INPUTS_FILE) as npz:
        x = np.concatenate([npz["state"], npz["action"]], axis=1)
        effect = npz["effect"]
    again = predictability_bound(x, effect, None, folds=5, seed=manifest["seed"])
    overall = table[table["group"] == "all"].reset_index(drop=True)
    pd.testing.assert_frame_equal(overall, again[again["group"] == "all"].reset_index(drop=True))
    assert len(set(table["group"])) > 1  # per object x aperture too
    assert manifest["predictability"] == {"file": PREDICTABILITY_FILE, "folds": 5}
    assert manifest["routing"]["file"] == ROUTING_FILE
    assert "predictability" in manifest["timings_s"] and "routing" in manifest["timings_s"]


def test_no_bound_with_zero_folds(tmp_path: Path) -> None:
    raw = small_config_dict()
    raw.setdefault("representation", {})["predictability_folds"] = 0
    out = fit_all(
        load_config_dict(raw),
        make_interactions(n=120, n_invalid=0, seed=1),
        tmp_path / "m",
        progress=False,
        figures=False,
    )
    assert not (out / PREDICTABILITY_FILE).exists() and (out / ROUTING_FILE).is_file()
    digest = hashlib.sha256((out / ROUTING_TABLE).read_bytes()).hexdigest()
    assert digest  # written


def test_one_fold_is_refused() -> None:
    from latentim.config import ConfigError

    with pytest.raises((ConfigError, ValueError), match="predictability_folds"):
        load_config_dict({"representation": {"predictability_folds": 1}})
