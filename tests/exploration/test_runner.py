"""Grid expansion, the experiment folder (``latentim.contract``), and resuming."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from latentim.config import ConfigError, LatentIMConfig, load_config_dict
from latentim.config.exploration import ExplorationConfig, check_epsilon
from latentim.errors import DataError
from latentim.exploration.data_model import RunSpec
from latentim.exploration.runner import Grid, run_grid
from latentim.exploration.selection import STRATEGIES, EpsilonGreedy
from latentim.exploration.synthetic import write_synthetic_inputs
from latentim.regions.formers import REGION_FORMERS, RandomFormer
from latentim.versions import PROVENANCE_KEY, library_versions


def test_thesis_grids_have_the_thesis_sizes() -> None:
    cfg = LatentIMConfig()
    sizes = {name: len(Grid.named(cfg, name).expand(cfg)) for name in cfg.exploration.grids}
    assert sizes == {
        "fig8_2": 200,
        "table8_1": 360,
        "table8_2": 540,
        "strategies": 90,
        "effect_spaces": 60,  # not the thesis's: docs/preregistration.md §4
        "teachers": 220,  # nor this: 7 + 4 online strategies x 20 runs, docs/teachers.md
    }
    fig = Grid.named(cfg, "fig8_2").expand(cfg)
    assert {s.epsilon for s in fig} == {0.3} and {s.n_regions for s in fig} == {5}
    assert len({s.seed for s in fig}) == 200  # independent runs
    table = Grid.named(cfg, "table8_2").expand(cfg)
    assert sorted({s.n_regions for s in table}) == [2, 3, 4, 5, 6, 7]
    sgs = [s for s in Grid.named(cfg, "strategies").expand(cfg) if s.strategy == "sgs"]
    assert all(0 <= s.sgs_region < 5 for s in sgs) and len({s.sgs_region for s in sgs}) > 1


def test_seeds_do_not_shift_when_runs_are_added() -> None:
    cfg = LatentIMConfig()
    few = Grid.of(methods=("latent",), runs=2).expand(cfg)
    more = Grid.of(methods=("latent",), runs=5).expand(cfg)
    assert [s.seed for s in few] == [s.seed for s in more[:2]]


@pytest.fixture
def models(tmp_path: Path) -> Path:
    folder = tmp_path / "models"
    write_synthetic_inputs(folder / "exploration_inputs.npz", n=600, region_counts=[2, 3])
    regions = pd.DataFrame(
        {
            "method": ["latent"] * 3 + ["effect"] * 2,
            "n_regions": [3, 3, 3, 2, 2],
            "region": [0, 1, 2, 0, 1],
            "n_points": [200, 200, 200, 300, 300],
        }
    )
    regions.to_parquet(folder / "regions.parquet")
    return folder


def small(shard_runs: int = 2) -> LatentIMConfig:
    return load_config_dict(
        {
            "exploration": {
                "hidden_units": 16,
                "K": 32,
                "steps": 7,
                "probe_every": 3,
                "n_regions": 3,
                "shard_runs": shard_runs,
            }
        }
    )


def test_experiment_folder_follows_the_contract(models: Path, tmp_path: Path) -> None:
    grid = Grid.of(methods=("latent", "random"), strategies=("ime", "fc"), runs=2)
    exp = run_grid(small(), models, tmp_path / "exp", grid, progress=False)
    runs = pd.read_parquet(exp / "runs.parquet")
    steps = pd.read_parquet(exp / "steps.parquet")
    probes = pd.read_parquet(exp / "probes.parquet")
    assert list(runs["run_id"]) == list(range(8))
    for col in [
        "run_id",
        "grid",
        "method",
        "strategy",
        "epsilon",
        "n_regions",
        "seed",
        "sgs_region",
        "theta",
        "K",
        "kappa",
        "steps",
    ]:
        assert col in runs.columns
    assert len(steps) == 8 * (2 + 7) * 3
    assert sorted(steps["step"].unique()) == list(range(-2, 7))
    assert set(steps.loc[steps["step"] < 0, "phase"]) == {"bootstrap"}
    assert (
        steps[steps["phase"] == "explore"].groupby(["run_id", "step"])["chosen"].sum() == 1
    ).all()
    assert sorted(probes["step"].unique()) == [0, 3, 6, 7]
    for col in ["n_points", "mse", "mae_dx_cm", "mae_dy_cm", "mae_dz_cm", "mae_dphi_deg"]:
        assert probes[col].notna().all()
    regions = pd.read_parquet(exp / "regions.parquet")
    assert set(regions["method"]) == {"latent"}  # only what was run
    header = yaml.safe_load((exp / "experiment.yaml").read_text())
    assert header[PROVENANCE_KEY] == library_versions()  # the install that ran it
    assert runs["kernel"].nunique() == 1
    kernel = runs["kernel"].iloc[0]
    assert kernel == "torch" or re.fullmatch(r"native C \(\d+ float lanes, fused_mlp-\w+\)", kernel)


def test_rerun_skips_finished_shards(models: Path, tmp_path: Path) -> None:
    grid = Grid.of(methods=("latent",), runs=4)
    out = tmp_path / "exp"
    run_grid(small(), models, out, grid, progress=False)
    shards = sorted((out / "shards").iterdir())
    assert len(shards) == 2
    first_mtime = (shards[0] / "steps.parquet").stat().st_mtime_ns
    (shards[1] / "done").unlink()  # as if interrupted while writing shard 1
    before = pd.read_parquet(out / "probes.parquet")
    run_grid(small(), models, out, grid, progress=False)
    assert (shards[0] / "steps.parquet").stat().st_mtime_ns == first_mtime
    pd.testing.assert_frame_equal(before, pd.read_parquet(out / "probes.parquet"))


def test_other_experiment_in_the_same_folder_is_refused(models: Path, tmp_path: Path) -> None:
    out = tmp_path / "exp"
    run_grid(small(), models, out, Grid.of(methods=("latent",), runs=1), progress=False)
    with pytest.raises(DataError, match="already holds a different experiment"):
        run_grid(small(), models, out, Grid.of(methods=("latent",), runs=2), progress=False)


def test_a_folder_from_before_a_new_field_or_grid_resumes(models: Path, tmp_path: Path) -> None:
    """A folder whose record lacks a field added since (its default keeps the earlier
    behaviour) or another grid's entry resumes; a changed value is still refused."""
    out = tmp_path / "exp"
    grid = Grid.of(methods=("latent",), runs=4)
    run_grid(small(), models, out, grid, progress=False)
    record = out / "experiment.yaml"
    header = yaml.safe_load(record.read_text())
    del header["config"]["exploration"]["teachers"]  # as written before the field existed
    header["config"]["exploration"]["grids"].pop("teachers")  # and before the grid
    record.write_text(yaml.safe_dump(header, sort_keys=False))
    shards = sorted((out / "shards").iterdir())
    (shards[1] / "done").unlink()
    before = pd.read_parquet(out / "probes.parquet")
    run_grid(small(), models, out, grid, progress=False)
    pd.testing.assert_frame_equal(before, pd.read_parquet(out / "probes.parquet"))
    header["config"]["exploration"]["K"] = 33  # a value that decides the bytes
    record.write_text(yaml.safe_dump(header, sort_keys=False))
    with pytest.raises(DataError, match="already holds a different experiment"):
        run_grid(small(), models, out, grid, progress=False)


def test_two_processes_give_the_same_records(models: Path, tmp_path: Path) -> None:
    grid = Grid.of(methods=("latent", "effect"), runs=2, region_counts=(2,))
    one = run_grid(small(), models, tmp_path / "one", grid, n_jobs=1, progress=False)
    two = run_grid(small(), models, tmp_path / "two", grid, n_jobs=2, progress=False)
    for name in ("runs", "steps", "probes"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(one / f"{name}.parquet"), pd.read_parquet(two / f"{name}.parquet")
        )


def test_a_strategy_registered_in_the_parent_runs_in_worker_processes(
    models: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class LastRegion:  # defined here, as in a user's script: not importable by a worker
        def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
            return len(lp) - 1

    monkeypatch.setitem(STRATEGIES, "last", lambda spec: LastRegion())
    grid = Grid.of(methods=("latent",), strategies=("last",), runs=4, region_counts=(2,))
    out = run_grid(small(shard_runs=2), models, tmp_path / "exp", grid, n_jobs=2, progress=False)
    steps = pd.read_parquet(out / "steps.parquet")
    chosen = steps[(steps["phase"] == "explore") & steps["chosen"]]
    assert len(chosen) == 4 * small().exploration.steps and (chosen["region"] == 1).all()


def test_runs_take_the_loop_sizes_from_the_config() -> None:
    cfg = small()
    (spec,) = Grid.of(methods=("effect",), runs=1).expand(cfg)
    ex = cfg.exploration
    assert (spec.theta, spec.K, spec.kappa, spec.steps) == (ex.theta, ex.K, ex.kappa, ex.steps)
    assert spec == RunSpec.from_config(
        ex, run_id=0, method="effect", strategy="ime", epsilon=ex.epsilon,
        n_regions=ex.n_regions, seed=spec.seed, grid="custom",
    )  # fmt: skip
    # Left out, the sizes are the config's defaults: written once, in the config.
    bare = RunSpec(0, "latent", "ime", 0.3, 5, seed=0)
    thesis = ExplorationConfig()
    assert (bare.theta, bare.K, bare.kappa, bare.steps) == (
        thesis.theta, thesis.K, thesis.kappa, thesis.steps,
    )  # fmt: skip


def test_a_grid_takes_the_registered_formers_and_strategies(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    cfg = LatentIMConfig()
    grid = Grid.of(methods=("latent", "halves"), strategies=("ime", "last"), runs=1)
    with pytest.raises(ConfigError) as err:
        grid.expand(cfg)
    assert str(err.value) == (
        "grid 'custom': methods ['halves'] unknown; choose from latent, effect, state, action,"
        " random, effect_position, effect_rotation (or load the plug-in that registers yours:"
        " --plugin MODULE, docs/plugins.md)"
    )
    monkeypatch.setitem(REGION_FORMERS, "halves", lambda n, ctx: RandomFormer(n, ctx.seed))
    with pytest.raises(ConfigError, match=r"strategies \['last'\] unknown; choose from ime, fc"):
        grid.expand(cfg)
    monkeypatch.setitem(STRATEGIES, "last", lambda spec: None)
    specs = grid.expand(cfg)
    assert {(s.method, s.strategy, s.labels_key) for s in specs} == {
        (m, st, f"labels_{m}_k5") for m in ("latent", "halves") for st in ("ime", "last")
    }


def test_one_epsilon_rule_everywhere() -> None:
    cfg = LatentIMConfig()
    messages = set()
    for make in (
        lambda: check_epsilon(1.5),
        lambda: EpsilonGreedy(1.5),
        lambda: RunSpec(0, "latent", "ime", 1.5, 5, seed=0),
        lambda: Grid.of(epsilons=(1.5,), runs=1).expand(cfg),
    ):
        with pytest.raises(ConfigError) as err:
            make()
        messages.add(str(err.value))
    assert messages == {"epsilon = 1.5 is outside [0, 1]"}


def test_labels_key_is_the_contract_s() -> None:
    from latentim import contract, exploration

    assert exploration.labels_key is contract.labels_key
    assert RunSpec(0, "halves", "ime", 0.3, 4, seed=0).labels_key == "labels_halves_k4"
