"""The lockstep engine against the plain reference loop, and the loop's invariants."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.engine import LockstepEngine, run_lockstep
from latentim.exploration.reference import run_reference
from latentim.exploration.streams import stream


@pytest.fixture(params=["native", "torch"])
def kernel_config(
    request: pytest.FixtureRequest, small_config: ExplorationConfig
) -> ExplorationConfig:
    """small_config with each training kernel: both are held to the reference."""
    if request.param == "native":
        request.getfixturevalue("kernel")  # skips where it cannot be built
    return small_config.model_copy(update={"engine_kernel": request.param})


def mixed_specs(steps: int = 12, K: int = 32) -> list[RunSpec]:
    """Different methods, strategies, epsilons and region counts in one batch."""
    return [
        RunSpec(0, "latent", "ime", 0.3, 3, seed=11, steps=steps, K=K),
        RunSpec(1, "effect", "fc", 0.3, 2, seed=12, steps=steps, K=K),
        RunSpec(2, "random", "sgs", 0.3, 3, seed=13, sgs_region=1, steps=steps, K=K),
        RunSpec(3, "state", "ime", 0.0, 3, seed=14, steps=steps, K=K),
    ]


def test_engine_equals_reference_on_replayed_selection(
    small_data: ExplorationData, kernel_config: ExplorationConfig
) -> None:
    specs = mixed_specs()
    rng = np.random.default_rng(5)
    replay = {s.run_id: rng.integers(s.n_regions, size=s.steps).tolist() for s in specs}
    engine = LockstepEngine(small_data, specs, kernel_config)
    fast = engine.run(replay=replay)
    for i, spec in enumerate(specs):
        ref = run_reference(small_data, spec, kernel_config, replay=replay[spec.run_id])
        np.testing.assert_array_equal(fast[i].chosen, ref.chosen)
        np.testing.assert_array_equal(fast[i].n_train, ref.n_train)
        np.testing.assert_allclose(fast[i].errors, ref.errors, rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(fast[i].lp, ref.lp, rtol=1e-3, atol=1e-6)
        np.testing.assert_allclose(fast[i].probes, ref.probes, rtol=1e-3, atol=1e-4)


def test_engine_weights_equal_reference_weights(
    small_data: ExplorationData, kernel_config: ExplorationConfig
) -> None:
    from latentim.exploration.forward_model import TorchForwardModel, init_weights
    from latentim.exploration.sampling import RegionSampler, epoch_orders

    spec = RunSpec(0, "latent", "fc", 0.3, 2, seed=3, steps=4, K=32)
    engine = LockstepEngine(small_data, [spec], kernel_config)
    engine.run()
    # Rebuild region 0's model by hand: 2 bootstrap batches + FC visits at steps 0 and 2.
    pts = small_data.region_points(spec.labels_key, 2)[0]
    sampler = RegionSampler(pts, spec.seed, 0)
    fm = TorchForwardModel(init_weights(spec.seed, 0, 13, 64, 5), batch_size=32)
    for g in (0, 1, 2, 4):
        sampler.draw(spec.kappa)
        train = sampler.training_set()
        fm.train_epochs(
            small_data.x[train], small_data.y[train], epoch_orders(spec.seed, g, 0, len(train), 5)
        )
    np.testing.assert_allclose(engine.weights(0, 0), fm.weights().flat(), rtol=1e-4, atol=1e-5)


def test_seeded_run_is_identical_twice(
    small_data: ExplorationData, kernel_config: ExplorationConfig
) -> None:
    a = run_lockstep(small_data, mixed_specs(), kernel_config)
    b = run_lockstep(small_data, mixed_specs(), kernel_config)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.chosen, y.chosen)
        np.testing.assert_array_equal(x.errors, y.errors)
        np.testing.assert_array_equal(x.probes, y.probes)


def test_a_run_does_not_depend_on_its_batch(
    small_data: ExplorationData, kernel_config: ExplorationConfig
) -> None:
    alone = run_lockstep(small_data, mixed_specs()[:1], kernel_config)[0]
    together = run_lockstep(small_data, mixed_specs(), kernel_config)[0]
    np.testing.assert_array_equal(alone.chosen, together.chosen)
    np.testing.assert_allclose(alone.errors, together.errors, rtol=1e-5, atol=1e-7)


def test_bootstrapping_records_K_over_kappa_errors_per_model(
    small_data: ExplorationData,
) -> None:
    cfg = ExplorationConfig(hidden_units=16, K=64, kappa=16, steps=3, probe_every=5)
    spec = RunSpec(0, "latent", "ime", 0.3, 3, seed=1, K=64, kappa=16, steps=3)
    res = run_lockstep(small_data, [spec], cfg)[0]
    boot = res.errors[: spec.n_boot]
    assert spec.n_boot == 4
    assert np.isfinite(boot).all()  # every FM, every bootstrap batch
    np.testing.assert_array_equal(res.n_train[: spec.n_boot], np.outer([16, 32, 48, 64], [1, 1, 1]))
    explore = res.errors[spec.n_boot :]
    assert (np.isfinite(explore).sum(axis=1) == 1).all()  # only the chosen region
    assert np.isfinite(res.lp[spec.n_boot :]).all() and np.isnan(res.lp[: spec.n_boot]).all()


def test_region_smaller_than_asked_for_is_recycled_and_reported() -> None:
    rng = np.random.default_rng(0)
    n = 300
    labels = np.zeros(n, dtype=np.int64)
    labels[:20] = 1  # region 1 has 20 points < K = 32
    data = ExplorationData(
        rng.uniform(size=(n, 13)).astype(np.float32),
        rng.uniform(size=(n, 5)).astype(np.float32),
        np.zeros(5),
        np.ones(5),
        {"labels_latent_k2": labels},
    )
    cfg = ExplorationConfig(hidden_units=16, K=32, steps=6, probe_every=3)
    spec = RunSpec(0, "latent", "sgs", 0.3, 2, seed=0, sgs_region=1, K=32, steps=6)
    for res in (run_lockstep(data, [spec], cfg)[0], run_reference(data, spec, cfg)):
        assert res.exhausted.tolist() == [False, True]
        assert res.n_train[:, 1].max() == 20  # distinct points only
        assert np.isfinite(res.errors[:, 1][res.chosen != 0]).all()
    dup = cfg.model_copy(update={"exhausted_sampling": "duplicate"})
    res = run_lockstep(data, [spec], dup)[0]
    assert res.n_train[-1, 1] == 32 + 6 * 16


def test_probe_weighted_mse_and_units(
    small_data: ExplorationData, small_config: ExplorationConfig
) -> None:
    res = run_lockstep(small_data, mixed_specs()[:1], small_config)[0]
    assert res.probe_steps.tolist() == [0, 5, 10, 12]
    w = res.n_points / res.n_points.sum()
    np.testing.assert_allclose(res.weighted_mse(), res.probes[:, :, 0] @ w)
    assert res.n_points.sum() == len(small_data.x)
    assert (res.probes[:, :, 4] >= 0).all() and (res.probes[:, :, 4] <= 180).all()


def test_engine_refuses_mixed_schedules(
    small_data: ExplorationData, small_config: ExplorationConfig
) -> None:
    specs = [mixed_specs(steps=12)[0], mixed_specs(steps=13)[1]]
    with pytest.raises(ValueError, match="share"):
        LockstepEngine(small_data, specs, small_config)


def test_probe_sums_by_hand() -> None:
    import torch

    from latentim.exploration.probes import probe_sums, sums_to_metrics

    span = torch.tensor([0.6, 0.6, 0.3, 2.0, 2.0], dtype=torch.float64)
    e_min = torch.tensor([-0.3, -0.3, -0.05, -1.0, -1.0], dtype=torch.float64)
    # True effect: dx = 0, dphi = 0 (sin 0, cos 1); predicted dx = +6 cm, dphi = 90 deg.
    y = (torch.tensor([[0.0, 0.0, 0.0, 0.0, 1.0]], dtype=torch.float64) - e_min) / span
    pred = (torch.tensor([[0.06, 0.0, 0.0, 1.0, 0.0]], dtype=torch.float64) - e_min) / span
    metrics = sums_to_metrics(probe_sums(pred[None], y, e_min, span), 1)[0]
    assert metrics[1].item() == pytest.approx(6.0)
    assert metrics[4].item() == pytest.approx(90.0)
    expected_mse = float(((pred - y) ** 2).mean())
    assert metrics[0].item() == pytest.approx(expected_mse)


def test_streams_are_keyed_not_sequential() -> None:
    a = stream(1, "shuffle", 4, 2).permutation(10)
    stream(1, "shuffle", 4, 3).permutation(10)  # another key in between changes nothing
    b = stream(1, "shuffle", 4, 2).permutation(10)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, stream(1, "shuffle", 5, 2).permutation(10))
