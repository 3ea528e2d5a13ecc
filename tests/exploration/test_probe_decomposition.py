"""The probes beside the thesis's (issue 22): per channel, unseen points, (S, A)-routed, floor.

Each is held to a plain numpy recomputation, to the reference loop, and to synthetic worlds
whose answer is known.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from latentim.config import load_config_dict
from latentim.config.exploration import ExplorationConfig
from latentim.contract import (
    PROBE_DECOMPOSITION_COLUMNS,
    PROBE_DECOMPOSITION_FILE,
    PROBES_FILE,
    ROUTING_FILE,
    SHARDS_DIR,
)
from latentim.exploration import (
    weighted_by_count,
    weighted_channel_mse,
    weighted_decomposition,
    weighted_floor_mse,
    weighted_routed_mse,
    weighted_unseen_mse,
)
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.engine import LockstepEngine, run_lockstep
from latentim.exploration.record_writer import probe_decomposition_frame, shard_done
from latentim.exploration.reference import run_reference
from latentim.exploration.synthetic import write_synthetic_inputs
from latentim.fit.routing import route_out_of_fold

HIDDEN = 64


@pytest.fixture(params=["native", "torch"])
def kernel_config(
    request: pytest.FixtureRequest, small_config: ExplorationConfig
) -> ExplorationConfig:
    if request.param == "native":
        request.getfixturevalue("kernel")  # skips where it cannot be built
    return small_config.model_copy(update={"engine_kernel": request.param})


def _routed(data: ExplorationData, seed: int = 0) -> ExplorationData:
    """``data`` with every label array routed by the fit's k-NN router."""
    routed = {k: route_out_of_fold(data.x, v, seed=seed).routed for k, v in data.labels.items()}
    return replace(data, routed=routed)


def _predict(flat: np.ndarray, x: np.ndarray, hidden: int = HIDDEN) -> np.ndarray:
    """A forward model's predictions in float64 numpy from its Keras-layout weights."""
    n_in = x.shape[1]
    w1 = flat[: n_in * hidden].reshape(n_in, hidden)
    b1 = flat[n_in * hidden : (n_in + 1) * hidden]
    w2 = flat[(n_in + 1) * hidden : (n_in + 6) * hidden].reshape(hidden, 5)
    b2 = flat[(n_in + 6) * hidden :]
    return np.maximum(x.astype(np.float64) @ w1 + b1, 0.0) @ w2 + b2


def _specs(steps: int = 12) -> list[RunSpec]:
    return [
        RunSpec(0, "latent", "ime", 0.3, 3, seed=11, steps=steps, K=32),
        RunSpec(1, "effect", "fc", 0.3, 2, seed=12, steps=steps, K=32),
        RunSpec(2, "random", "sgs", 0.3, 3, seed=13, sgs_region=1, steps=steps, K=32),
    ]


def test_engine_equals_a_numpy_recomputation_from_its_weights(
    small_data: ExplorationData, kernel_config: ExplorationConfig
) -> None:
    data = _routed(small_data)
    engine = LockstepEngine(data, _specs(), kernel_config)
    results = engine.run()
    y = data.y.astype(np.float64)
    for r, res in enumerate(results):
        d = res.decomposition
        assert d is not None
        key, k = res.spec.labels_key, res.spec.n_regions
        points = data.region_points(key, k)
        routed = data.routed_points(key, k)
        assert routed is not None
        for m in range(k):
            pred = _predict(engine.weights(r, m), data.x)
            sq = (pred - y) ** 2
            pts = points[m]
            np.testing.assert_allclose(d.channel_mse[-1, m], sq[pts].mean(0), rtol=2e-4)
            unseen = ~engine.samplers[engine.offsets[r] + m].drawn_mask()
            assert d.n_unseen[-1, m] == unseen.sum() == len(pts) - res.n_train[-1, m]
            if unseen.any():
                np.testing.assert_allclose(d.unseen_mse[-1, m], sq[pts[unseen]].mean(), rtol=2e-4)
            assert d.routed_n_points[m] == len(routed[m])
            np.testing.assert_allclose(
                d.routed_channel_mse[-1, m], sq[routed[m]].mean(0), rtol=2e-4
            )
            np.testing.assert_allclose(d.floor_channel_mse[m], y[pts].var(axis=0), rtol=1e-9)
        # the channels' mean is the thesis's mse (summed otherwise, so within float error)
        np.testing.assert_allclose(d.channel_mse.mean(-1), res.probes[:, :, 0], rtol=1e-4)


def test_engine_equals_reference(
    small_data: ExplorationData, kernel_config: ExplorationConfig
) -> None:
    data = _routed(small_data)
    specs = _specs()
    rng = np.random.default_rng(5)
    replay = {s.run_id: rng.integers(s.n_regions, size=s.steps).tolist() for s in specs}
    fast = run_lockstep(data, specs, kernel_config, replay=replay)
    for i, spec in enumerate(specs):
        ref = run_reference(data, spec, kernel_config, replay=replay[spec.run_id])
        a, b = fast[i].decomposition, ref.decomposition
        assert a is not None and b is not None
        np.testing.assert_array_equal(a.n_unseen, b.n_unseen)
        np.testing.assert_array_equal(a.routed_n_points, b.routed_n_points)
        for name in ("channel_mse", "unseen_mse", "routed_channel_mse"):
            np.testing.assert_allclose(
                getattr(a, name), getattr(b, name), rtol=1e-3, atol=1e-5, err_msg=name
            )
        np.testing.assert_allclose(a.floor_channel_mse, b.floor_channel_mse, rtol=1e-12)


def _deterministic_world(n: int = 1200, seed: int = 0) -> ExplorationData:
    """Effect a deterministic function of (S, A); regions a function of (S, A) too."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, 13)).astype(np.float32)
    y = np.column_stack(
        [
            0.5 + 0.4 * np.sin(3 * x[:, 0]),
            x[:, 1] * x[:, 2],
            x[:, 3] ** 2,
            0.5 + 0.3 * np.cos(2 * x[:, 0] + x[:, 4]),
            x[:, 5],
        ]
    ).astype(np.float32)
    labels = np.minimum((x[:, 0] * 3).astype(np.int64), 2)
    return ExplorationData(x, y, np.zeros(5), np.ones(5), {"labels_latent_k3": labels})


def test_routed_equals_thesis_where_regions_and_effect_follow_from_s_a(
    small_config: ExplorationConfig,
) -> None:
    world = _deterministic_world()
    labels = world.labels["labels_latent_k3"]
    # A region that is a function of (S, A) routes to itself: the routed probe is the thesis's.
    data = replace(world, routed={"labels_latent_k3": labels.copy()})
    spec = RunSpec(0, "latent", "ime", 0.3, 3, seed=1, steps=12, K=32)
    res = run_lockstep(data, [spec], small_config)[0]
    d = res.decomposition
    assert d is not None
    np.testing.assert_array_equal(d.routed_n_points, res.n_points)
    np.testing.assert_allclose(d.routed_channel_mse, d.channel_mse, rtol=1e-5)
    np.testing.assert_allclose(weighted_routed_mse(d), res.weighted_mse(), rtol=1e-4)
    # ... and the fit's router finds nearly all of them from (S, A): the two stay close.
    x = world.x.copy()
    x[:, 1:] *= 0.05  # the feature the regions are cut on dominates the distances
    routed = route_out_of_fold(x, labels, seed=0)
    assert routed.accuracy > 0.97
    data = replace(world, routed={"labels_latent_k3": routed.routed})
    d2 = run_lockstep(data, [spec], small_config)[0].decomposition
    assert d2 is not None
    np.testing.assert_allclose(weighted_routed_mse(d2), res.weighted_mse(), rtol=0.1)


def test_the_floor_of_a_noise_channel_is_its_within_region_variance(
    small_config: ExplorationConfig,
) -> None:
    world = _deterministic_world(seed=3)
    y = world.y.copy()
    y[:, 2] = np.random.default_rng(4).uniform(size=len(y))  # dz: pure noise
    data = replace(world, y=y)
    spec = RunSpec(0, "latent", "ime", 0.3, 3, seed=2, steps=4, K=32)
    res = run_lockstep(data, [spec], small_config.model_copy(update={"steps": 4}))[0]
    d = res.decomposition
    assert d is not None
    labels = data.labels["labels_latent_k3"]
    for m in range(3):
        noise = y[labels == m, 2].astype(np.float64)
        assert d.floor_channel_mse[m, 2] == pytest.approx(np.var(noise), rel=1e-9)
        assert d.floor_channel_mse[m, 2] == pytest.approx(1 / 12, rel=0.2)  # U(0, 1)
    floor_dz = weighted_by_count(d.floor_channel_mse[:, 2], res.n_points)
    assert floor_dz == pytest.approx(
        sum(np.var(y[labels == m, 2].astype(np.float64)) * (labels == m).sum() for m in range(3))
        / len(y)
    )
    assert weighted_floor_mse(d, res.n_points) == pytest.approx(
        float((d.floor_channel_mse.mean(1) * res.n_points).sum() / res.n_points.sum())
    )


def test_unseen_is_the_thesis_probe_before_training_and_nan_once_all_are_drawn(
    small_config: ExplorationConfig,
) -> None:
    rng = np.random.default_rng(0)
    n = 300
    labels = np.zeros(n, dtype=np.int64)
    labels[:20] = 1  # region 1 has 20 points < K = 32: all drawn by bootstrapping
    data = ExplorationData(
        rng.uniform(size=(n, 13)).astype(np.float32),
        rng.uniform(size=(n, 5)).astype(np.float32),
        np.zeros(5),
        np.ones(5),
        {"labels_latent_k2": labels},
    )
    spec = RunSpec(0, "latent", "ime", 0.3, 2, seed=0, K=32, steps=6)
    cfg = small_config.model_copy(update={"steps": 6, "probe_every": 3})
    engine = LockstepEngine(data, [spec], cfg)
    probes = engine._probe()  # before any training: nothing seen
    channel, n_unseen, unseen, _ = engine._decomposition_now()
    np.testing.assert_array_equal(n_unseen[0], [280, 20])
    np.testing.assert_allclose(unseen[0], probes[0, :, 0], rtol=1e-5)
    np.testing.assert_allclose(channel[0].mean(-1), probes[0, :, 0], rtol=1e-5)
    res = LockstepEngine(data, [spec], cfg).run()[0]
    d = res.decomposition
    assert d is not None
    assert (d.n_unseen[:, 1] == 0).all() and np.isnan(d.unseen_mse[:, 1]).all()
    assert (d.n_unseen[:, 0] == 280 - res.n_train[-1, 0]).any()  # the last probe
    # the region with unseen points alone carries the weighted unseen error
    np.testing.assert_allclose(weighted_unseen_mse(d), d.unseen_mse[:, 0])
    # no routing: NaN routed columns, zero routed points
    assert (d.routed_n_points == 0).all() and np.isnan(d.routed_mse).all()
    assert np.isnan(weighted_routed_mse(d)).all()


def test_the_weighted_forms() -> None:
    values = np.array([[1.0, 2.0], [3.0, np.nan]])  # [P=2, k=2]
    counts = np.array([[1, 3], [2, 0]])
    np.testing.assert_allclose(weighted_by_count(values, counts), [7 / 4, 3.0])
    assert np.isnan(weighted_by_count(np.array([np.nan]), np.array([0])))
    per_channel = np.arange(12, dtype=float).reshape(1, 2, 6)[..., :5]  # [P=1, k=2, 5]
    np.testing.assert_allclose(
        weighted_by_count(per_channel, np.array([1, 3]), region_axis=-2),
        (per_channel[0, 0] + 3 * per_channel[0, 1])[None] / 4,
    )


def test_the_table_its_weighted_forms_and_the_switch(
    small_data: ExplorationData, small_config: ExplorationConfig
) -> None:
    data = _routed(small_data)
    results = run_lockstep(data, _specs(), small_config)
    frame = probe_decomposition_frame(results)
    assert list(frame.columns) == list(PROBE_DECOMPOSITION_COLUMNS)
    assert len(frame) == sum(len(r.probe_steps) * r.spec.n_regions for r in results)
    summary = weighted_decomposition(frame).set_index(["run_id", "step"])
    for r in results:
        d = r.decomposition
        assert d is not None
        rows = summary.loc[r.spec.run_id]
        np.testing.assert_allclose(rows["mse"], r.weighted_mse(), rtol=1e-4)
        np.testing.assert_allclose(
            rows[[f"mse_{c}" for c in ("dx", "dy", "dz", "sin", "cos")]],
            weighted_channel_mse(d, r.n_points),
        )
        np.testing.assert_allclose(rows["unseen_mse"], weighted_unseen_mse(d))
        np.testing.assert_allclose(rows["routed_mse"], weighted_routed_mse(d))
        np.testing.assert_allclose(rows["floor_mse"], weighted_floor_mse(d, r.n_points))
    off = small_config.model_copy(update={"decomposed_probes": False})
    plain = run_lockstep(data, _specs(), off)
    for a, b in zip(results, plain, strict=True):
        assert b.decomposition is None
        np.testing.assert_array_equal(a.probes, b.probes)  # the thesis's probe: unchanged
        np.testing.assert_array_equal(a.errors, b.errors)


def _config(**exploration: object) -> object:
    return load_config_dict(
        {
            "exploration": {
                "hidden_units": 16,
                "K": 32,
                "steps": 6,
                "probe_every": 3,
                "n_regions": 2,
                "shard_runs": 2,
                **exploration,
            },
        }
    )


def test_explore_writes_the_table_and_an_old_models_folder_gets_nan_and_one_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    from latentim.exploration.runner import Grid, run_grid

    inputs = write_synthetic_inputs(tmp_path / "models" / "exploration_inputs.npz", 800)
    grid = Grid.of("g", methods=("latent", "effect"), runs=2)
    with caplog.at_level(logging.WARNING, logger="latentim"):
        out = run_grid(_config(), inputs, tmp_path / "exp", grid, progress=False)  # type: ignore[arg-type]
    warnings = [r for r in caplog.records if "routing" in r.getMessage()]
    assert len(warnings) == 1 and "refit" in warnings[0].getMessage()
    table = pd.read_parquet(out / PROBE_DECOMPOSITION_FILE)
    assert list(table.columns) == list(PROBE_DECOMPOSITION_COLUMNS)
    assert table["routed_mse"].isna().all() and (table["routed_n_points"] == 0).all()
    assert table["mse_dx"].notna().all() and table["floor_mse"].notna().all()
    probes = pd.read_parquet(out / PROBES_FILE)
    np.testing.assert_array_equal(
        table[["run_id", "step", "region"]], probes[["run_id", "step", "region"]]
    )

    # With routing.npz beside the inputs the routed columns are filled.
    with np.load(inputs) as npz:
        x = np.concatenate([npz["state"], npz["action"]], axis=1)
        routed = {
            "routed_" + k.removeprefix("labels_"): route_out_of_fold(x, npz[k], seed=0).routed
            for k in npz.files
            if k.startswith("labels_")
        }
    np.savez(inputs.parent / ROUTING_FILE, **routed)  # type: ignore[arg-type]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="latentim"):
        out2 = run_grid(_config(), inputs, tmp_path / "exp2", grid, progress=False)  # type: ignore[arg-type]
    assert not [r for r in caplog.records if "routing" in r.getMessage()]
    table2 = pd.read_parquet(out2 / PROBE_DECOMPOSITION_FILE)
    assert table2["routed_mse"].notna().any() and (table2["routed_n_points"] > 0).any()
    pd.testing.assert_frame_equal(pd.read_parquet(out2 / PROBES_FILE), probes)

    # A shard written without the table is not done when the config asks for it: resume
    # recomputes it, and the merged table comes back the same.
    shard = out2 / SHARDS_DIR / "shard_0000"
    assert shard_done(shard, [0, 1], decomposed=True)
    (shard / PROBE_DECOMPOSITION_FILE).unlink()
    assert shard_done(shard, [0, 1]) and not shard_done(shard, [0, 1], decomposed=True)
    run_grid(_config(), inputs, out2, grid, progress=False)  # type: ignore[arg-type]
    pd.testing.assert_frame_equal(pd.read_parquet(out2 / PROBE_DECOMPOSITION_FILE), table2)

    # Switched off: no table, the others the same.
    out3 = run_grid(
        _config(decomposed_probes=False),
        inputs,
        tmp_path / "exp3",
        grid,
        progress=False,  # type: ignore[arg-type]
    )
    assert not (out3 / PROBE_DECOMPOSITION_FILE).exists()
    pd.testing.assert_frame_equal(pd.read_parquet(out3 / PROBES_FILE), probes)


def test_sharing_the_probes_predictions_changes_no_byte(
    small_data: ExplorationData,
    small_config: ExplorationConfig,
    kernel: object,  # skips where the native kernel cannot be built
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The native path predicts the points of both probes in one call; every probe, every
    decomposed probe and every weight are the bytes of predicting each probe's points apart."""
    import latentim.exploration.engine as engine_module

    config = small_config.model_copy(update={"engine_kernel": "native"})
    data = _routed(small_data)
    calls = {"shared": 0}
    real = LockstepEngine._shared_predictions

    def counting(self: LockstepEngine, *args: object) -> object:
        got = real(self, *args)  # type: ignore[arg-type]
        calls["shared"] += got is not None
        return got

    monkeypatch.setattr(LockstepEngine, "_shared_predictions", counting)
    # several runs of one method: the probes predict for several models at once
    specs = [
        *_specs(),
        *(RunSpec(3 + i, "latent", "ime", 0.3, 3, seed=20 + i, steps=12, K=32) for i in range(3)),
    ]
    shared = run_lockstep(data, specs, config)
    assert calls["shared"] > 0
    monkeypatch.setattr(engine_module, "PROBE_SHARED_FLOATS", 0)  # never fits: apart
    calls["shared"] = 0
    apart = run_lockstep(data, specs, config)
    assert calls["shared"] == 0
    for a, b in zip(shared, apart, strict=True):
        np.testing.assert_array_equal(a.probes, b.probes)
        da, db = a.decomposition, b.decomposition
        assert da is not None and db is not None
        for name in ("channel_mse", "unseen_mse", "routed_channel_mse", "n_unseen"):
            np.testing.assert_array_equal(getattr(da, name), getattr(db, name), err_msg=name)
