"""A region former's fitted state is its attributes ending in ``_`` (scikit-learn's rule).

The models folder stores that state through the ``RegionFormer`` interface and loads it
back into a former built by its factory: nothing is fitted again, a plug-in's former
included. The end-to-end test runs ``latentim fit`` and ``latentim explore`` with a
plug-in whose ``fit`` writes a line to a log each time it runs, then loads the models
folder in a third process: the log must hold the fit's lines only, and the loaded former
must give the stored labels.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import latentim
from latentim.contract import GMMS_FILE, INPUTS_FILE, INTERACTION_FIELDS, labels_key
from latentim.errors import DataError, NotFittedError
from latentim.fit.artifacts import load_fitted, load_former_states, save_former_states
from latentim.regions import RegionFormer, RegionSpaces
from representation.synthetic import make_interactions

# A plug-in of its own module, so that each process imports it by name. Its state is an
# array and a number; the name holds a "_", as the npz names' separator does.
PLUGIN = """
import os

import numpy as np

from latentim.regions import RegionFormer, register_former


class DzCuts(RegionFormer):
    def fit(self, spaces):
        with open(os.environ["FIT_LOG"], "a") as log:
            log.write(f"fit k={self.n_regions}\\n")
        quantiles = np.linspace(0, 1, self.n_regions + 1)[1:-1]
        self.edges_ = np.quantile(spaces.effect[:, 2], quantiles)
        self.n_seen_ = len(spaces)
        return self

    def predict(self, spaces):
        self.check_is_fitted()
        return np.searchsorted(self.edges_, spaces.effect[:, 2], side="right").astype(np.int64)


register_former("dz_cuts", lambda n_regions, context: DzCuts(n_regions))
"""

CONFIG = {
    "representation": {
        "autoencoder": {"channels": [4, 8], "strides": [2, 2], "epochs": 1, "batch_size": 32},
        "vae": {"epochs": 2, "train_fraction": 0.5, "batch_size": 50},
        "regions": {
            "methods": ["effect", "dz_cuts"],
            "region_counts": [2, 3],
            "n_regions": 2,
            "elbow_max": 3,
            "elbow_methods": [],
            "n_init": 1,
        },
    },
    "exploration": {
        "hidden_units": 16,
        "K": 16,
        "kappa": 4,
        "steps": 10,
        "n_regions": 2,
        "probe_every": 5,
        "shard_runs": 2,
        # a grid of the k fitted above (the thesis's table8_2 asks for 2..7, refused here)
        "grids": {"fig8_2": {"methods": ["effect", "dz_cuts"]}},
    },
}

# Run in a process of its own: load the plug-in, load the folder, predict, report.
LOAD = """
import json, sys
from latentim.fit import load_fitted
from latentim.plugins import load_plugins

load_plugins(["dz_cut_parts"])
models = load_fitted(sys.argv[1])
out = {}
for k in (2, 3):
    former = models.formers[("dz_cuts", k)]
    again = former.predict(models.stored_spaces())
    out[k] = {
        "same": bool((again == models.labels("dz_cuts", k)).all()),
        "n_seen": type(former.n_seen_).__name__ + " " + str(former.n_seen_),
        "edges": former.edges_.tolist(),
    }
print(json.dumps(out))
"""


def _latentim(args: list[str | Path], env: dict[str, str]) -> str:
    command = [sys.executable, "-m", "latentim", *map(str, args)]
    run = subprocess.run(command, capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr[-2000:]
    return run.stdout


def test_a_plugin_former_is_fitted_once_and_loads_back_in_another_process(
    tmp_path: Path,
) -> None:
    (tmp_path / "dz_cut_parts.py").write_text(PLUGIN)
    data = make_interactions(n=120)
    np.savez(tmp_path / "data.npz", **{f: getattr(data, f) for f in INTERACTION_FIELDS})
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(CONFIG))
    log = tmp_path / "fits.log"
    src = str(Path(latentim.__file__).resolve().parents[1])
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(tmp_path), src]),
        "FIT_LOG": str(log),
        "OMP_NUM_THREADS": "1",
    }
    models, plugin = tmp_path / "models", ["--plugin", "dz_cut_parts"]
    common = ["-c", tmp_path / "config.yaml", "-q", *plugin]
    fit = ["fit", "--data", tmp_path / "data.npz", "--out", models, "--no-figures"]
    _latentim([*fit, *common], env)
    fitted = log.read_text().splitlines()
    assert sorted(fitted) == ["fit k=2", "fit k=3"]  # once per region count
    explore = ["explore", "--inputs", models, "--out", tmp_path / "exp", "-j", "1"]
    _latentim(
        [*explore, "--methods", "dz_cuts,effect", "--strategies", "ime", "--runs", "1", *common],
        env,
    )
    assert (tmp_path / "exp" / "runs.parquet").is_file()

    # The state is in the models folder, as arrays (no pickles), beside the GMMs'.
    with np.load(models / GMMS_FILE, allow_pickle=False) as z:
        names = set(z.files)
        edges = z["dz_cuts_k3_edges"]
    assert {"dz_cuts_k2_edges", "dz_cuts_k2_n_seen", "dz_cuts_k3_edges"} <= names
    assert {"effect_k2_weights", "effect_k3_precisions_cholesky"} <= names
    assert edges.shape == (2,)

    run = subprocess.run(
        [sys.executable, "-c", LOAD, str(models)], capture_output=True, text=True, env=env
    )
    assert run.returncode == 0, run.stderr[-2000:]
    loaded = json.loads(run.stdout)
    assert loaded["2"]["same"] and loaded["3"]["same"]
    assert loaded["2"]["n_seen"] == "int64 120"  # a number comes back as one
    np.testing.assert_array_equal(loaded["3"]["edges"], edges)
    assert log.read_text().splitlines() == fitted  # explore and loading fitted nothing
    with np.load(models / INPUTS_FILE) as inputs:
        dz = inputs["effect"][:, 2]
        stored = inputs[labels_key("dz_cuts", 2)]
    np.testing.assert_array_equal(stored, (dz > np.median(dz)).astype(np.int64))

    # Without the plug-in, loading names the former to load, in one line.
    with pytest.raises(DataError, match=r"region former 'dz_cuts' is no registered one") as err:
        load_fitted(models)
    assert "\n" not in str(err.value)


class Cuts(RegionFormer):
    def fit(self, spaces: RegionSpaces) -> Cuts:
        self.cut_ = np.median(spaces.effect[:, 2])
        return self

    def predict(self, spaces: RegionSpaces) -> np.ndarray:
        self.check_is_fitted()
        return (spaces.effect[:, 2] > self.cut_).astype(np.int64)


def _spaces() -> RegionSpaces:
    rng = np.random.default_rng(0)
    return RegionSpaces(*(rng.uniform(size=(20, d)) for d in (8, 5, 5)))


def test_predicting_before_fit_is_one_line_naming_the_former() -> None:
    with pytest.raises(NotFittedError) as err:
        Cuts(2).predict(_spaces())
    assert str(err.value) == "Cuts region former is not fitted: call fit before predict"
    with pytest.raises(NotFittedError, match="Cuts region former is not fitted"):
        Cuts(2).fitted_state()


def test_state_that_is_no_array_is_refused_naming_the_former_and_attribute() -> None:
    former = Cuts(2).fit(_spaces())
    former.model_ = {"cut": 0.5}  # type: ignore[attr-defined]
    with pytest.raises(
        DataError, match=r"Cuts region former: fitted attribute 'model_' is a dict;"
    ):
        former.fitted_state()
    former.model_ = np.array([object()])  # type: ignore[attr-defined]
    with pytest.raises(DataError, match="'model_' is an array of objects"):
        former.fitted_state()


def test_the_state_round_trips_through_the_npz(tmp_path: Path) -> None:
    spaces = _spaces()
    fitted = {("cuts", 2): Cuts(2).fit(spaces), ("cuts_k2_x", 2): Cuts(2).fit(spaces)}
    save_former_states(tmp_path / "s.npz", fitted)
    states = load_former_states(tmp_path / "s.npz", list(fitted))
    # "cuts_k2_x_k2_cut" begins with "cuts_k2_" too: it is the longer name's
    assert states == {key: {"cut_": np.median(spaces.effect[:, 2])} for key in fitted}
    again = Cuts(2).load_state(states[("cuts", 2)])
    np.testing.assert_array_equal(again.predict(spaces), fitted[("cuts", 2)].predict(spaces))
    # An attribute whose stored name would read back as another former's is refused.
    clash = Cuts(2).fit(spaces)
    clash.x_k2_cut_ = 1.0  # type: ignore[attr-defined]
    with pytest.raises(DataError, match="'x_k2_cut_' would be stored as 'cuts_k2_x_k2_cut'"):
        save_former_states(tmp_path / "t.npz", {("cuts", 2): clash, ("cuts_k2_x", 2): clash})
