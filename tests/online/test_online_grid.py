"""The online teachers in a grid (latentim.online.grid): their records over LatentIM's
regions, by hand and against their loops, and a grid of them the same at -j 1 and -j 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import latentim.online  # noqa: F401  (registers the online teachers)
from latentim.config import LatentIMConfig
from latentim.config.exploration import ExplorationConfig
from latentim.contract import ONLINE_TEACHERS, PROBE_DECOMPOSITION_FILE
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.runner import Grid, run_grid, shards_of
from latentim.exploration.shards import ONLINE_RUNNERS
from latentim.exploration.synthetic import synthetic_data, write_synthetic_inputs
from latentim.online.grid import SPLIT_RULES, RecordObserver, run_online_teacher
from latentim.online.regions import OnlineRegion, OnlineSpec, run_online

CFG = ExplorationConfig(hidden_units=16, K=32, steps=12, probe_every=6)


class Constant:
    """A stand-in forward model that predicts one effect everywhere."""

    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.full((len(x), 5), self.value, dtype=np.float32)


def test_the_probe_is_each_point_predicted_by_its_leaf_counted_per_latentim_region() -> None:
    # 4 points, y = 0 except point 3 (all 1); LatentIM regions {0, 1} and {2, 3};
    # leaf A = {0, 2} predicts 0, leaf B = {1, 3} predicts 0.5
    x = np.zeros((4, 13), dtype=np.float32)
    y = np.zeros((4, 5), dtype=np.float32)
    y[3] = 1.0
    data = ExplorationData(
        x, y, np.zeros(5), np.ones(5), {"labels_latent_k2": np.array([0, 0, 1, 1])}
    )
    spec = RunSpec(0, "latent", "riac", 0.3, 2, seed=0, K=2, kappa=2, steps=1)
    obs = RecordObserver(data, spec, CFG.model_copy(update={"decomposed_probes": True}), 1)
    leaves = [
        OnlineRegion(0, np.array([0, 2]), Constant(0.0)),  # type: ignore[arg-type]
        OnlineRegion(1, np.array([1, 3]), Constant(0.5)),  # type: ignore[arg-type]
    ]
    obs.probe(0, leaves)
    # region 0: point 0 exact, point 1 off by 0.5 on 5 channels: (0 + 0.25) / 2
    # region 1: point 2 exact, point 3 off by 0.5: (0 + 0.25) / 2
    np.testing.assert_allclose(obs.probes[0, :, 0], [0.125, 0.125])
    np.testing.assert_allclose(obs.channel_mse[0], 0.125)
    assert obs.n_unseen[0].tolist() == [2, 2]  # nothing drawn yet
    obs.drew(1, np.array([1, 2]), np.array([0.4, 0.2]))  # a step's points: one per region
    assert obs.errors[1].tolist() == [0.4, 0.2] and obs.chosen[1] == 0  # tie: the lowest
    assert obs.n_train[1].tolist() == [1, 1]
    rec = obs.record(np.array([0]))
    assert rec.decomposition is not None
    np.testing.assert_array_equal(rec.decomposition.routed_n_points, [0, 0])  # no routing
    assert np.isnan(rec.decomposition.routed_channel_mse).all()


@pytest.fixture(scope="module")
def data() -> ExplorationData:
    return synthetic_data(n=400, n_regions=2, seed=4)


def test_an_online_teachers_probe_is_the_error_of_its_final_leaves(data) -> None:
    spec = RunSpec(0, "latent", "riac", 0.3, 2, seed=3, K=32, kappa=16, steps=12)
    rec = run_online_teacher(data, spec, CFG)
    loop = run_online(
        data,
        OnlineSpec(seed=3, steps=12, K=32, kappa=16, rule=SPLIT_RULES["riac"]),
        CFG,
    )
    pred = np.empty_like(data.y)
    for leaf in loop.leaves:
        pred[leaf.pool] = leaf.model.predict(data.x[leaf.pool])
    for m, pts in enumerate(data.region_points("labels_latent_k2", 2)):
        mse = ((pred[pts] - data.y[pts]).astype(np.float64) ** 2).mean()
        assert rec.probes[-1, m, 0] == pytest.approx(mse, rel=1e-5)
    # weighted by n_points, the regions give back the loop's own probe over the pool
    np.testing.assert_allclose(rec.weighted_mse(), loop.wmse, rtol=1e-5)
    assert rec.probe_steps.tolist() == loop.probe_steps.tolist() == [0, 6, 12]
    explore = rec.chosen[spec.n_boot :]
    assert ((explore >= 0) & (explore < 2)).all() and (rec.chosen[: spec.n_boot] == -1).all()
    assert rec.n_train[-1].sum() == len({p for leaf in loop.leaves for p in leaf.taken})


def test_every_online_teacher_is_registered_and_kept_in_shards_of_its_own() -> None:
    assert set(ONLINE_TEACHERS) <= set(ONLINE_RUNNERS)
    specs = [
        RunSpec(i, "latent", s, 0.3, 2, seed=i)
        for i, s in enumerate(["ime", "ime", "riac", "riac", "riac", "fc"])
    ]
    assert [[s.run_id for s in shard] for shard in shards_of(specs, 2, ONLINE_TEACHERS)] == [
        [0, 1],
        [2, 3],
        [4],
        [5],
    ]
    assert len(shards_of(specs, 2)) == 3  # without online names: cut as before


def _tables(folder: Path) -> dict[str, pd.DataFrame]:
    names = ["runs.parquet", "steps.parquet", "probes.parquet", PROBE_DECOMPOSITION_FILE]
    return {n: pd.read_parquet(folder / n) for n in names}


def test_a_grid_of_online_teachers_is_the_same_at_one_and_two_jobs(tmp_path: Path) -> None:
    inputs = write_synthetic_inputs(
        tmp_path / "models" / "exploration_inputs.npz", n=288, region_counts=[5]
    )
    config = LatentIMConfig.model_validate(
        {"exploration": {"hidden_units": 16, "steps": 10, "probe_every": 5, "shard_runs": 2}}
    )
    grid = Grid.of(
        name="teachers", methods=("latent",), strategies=("fc", *ONLINE_TEACHERS), runs=1
    )
    one = run_grid(config, inputs, tmp_path / "j1", grid, n_jobs=1, progress=False)
    two = run_grid(config, inputs, tmp_path / "j2", grid, n_jobs=2, progress=False)
    a, b = _tables(one), _tables(two)
    for name in a:
        pd.testing.assert_frame_equal(a[name], b[name], check_exact=True)
    runs = a["runs.parquet"]
    assert runs["strategy"].tolist() == ["fc", *ONLINE_TEACHERS]
    assert set(runs.loc[runs["strategy"] != "fc", "kernel"]) == {"torch (online loop)"}
    probes = a["probes.parquet"].merge(runs[["run_id", "strategy"]])
    assert probes.groupby("strategy").size().to_dict() == dict.fromkeys(grid.strategies, 3 * 5)
    assert np.isfinite(probes["mse"]).all()
    steps = a["steps.parquet"]
    chosen = steps[(steps["step"] >= 0) & steps["chosen"]]
    assert (chosen.groupby("run_id").size() == 10).all()  # one LatentIM region a step


def test_run_grid_refuses_the_online_teachers_before_their_loops_are_registered(
    tmp_path: Path,
) -> None:
    # a fresh interpreter that never imported latentim.online: the names are known (the
    # default config's grid expands) but their runs are refused, in one line
    import subprocess
    import sys

    inputs = write_synthetic_inputs(tmp_path / "models" / "exploration_inputs.npz", n=100)
    code = (
        "import sys\n"
        "from latentim.config import LatentIMConfig\n"
        "from latentim.config.base import ConfigError\n"
        "from latentim.exploration.runner import Grid, run_grid\n"
        "cfg = LatentIMConfig()\n"
        "assert len(Grid.named(cfg, 'teachers').expand(cfg)) == 220\n"
        "grid = Grid.of(name='teachers', methods=('latent',), strategies=('riac',), runs=1)\n"
        "try:\n"
        f"    run_grid(cfg, {str(inputs)!r}, {str(tmp_path / 'exp')!r}, grid, progress=False)\n"
        "except ConfigError as err:\n"
        "    print(err)\n"
        "    sys.exit(3)\n"
        "assert 'latentim.online' not in sys.modules\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 3, run.stderr[-2000:]
    assert "import latentim.online" in run.stdout and not (tmp_path / "exp").exists()
