"""The fused C kernel: the same training step and predictions as torch, and its fallbacks."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from latentim.config.exploration import ExplorationConfig
from latentim.exploration import native
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.engine import (
    LockstepEngine,
    kernel_label,
    select_kernel,
    to_engine_layout,
)
from latentim.exploration.forward_model import TorchForwardModel, init_weights
from latentim.exploration.native import (
    FusedKernel,
    NativeKernelUnavailable,
    forget_kernel,
    load_kernel,
)


@pytest.fixture
def fresh_kernel_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """An empty kernel cache, and load_kernel's memo forgotten before and after."""
    monkeypatch.setenv("LATENTIM_CACHE_DIR", str(tmp_path))
    forget_kernel()
    yield tmp_path
    forget_kernel()


def _inputs(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, 13)).astype(np.float32)
    y = rng.uniform(size=(n, 5)).astype(np.float32)
    return x, y


@pytest.mark.parametrize(("n", "batch_size"), [(37, 32), (64, 16), (5, 32)])
def test_training_step_equals_torch_adam(kernel: FusedKernel, n: int, batch_size: int) -> None:
    """Three models, partial last batches included, against nn.Module + torch.optim.Adam."""
    hidden, epochs = 2 * kernel.lanes, 3
    x, y = _inputs(200)
    x1 = np.ascontiguousarray(np.c_[x, np.ones(len(x), np.float32)])
    rng = np.random.default_rng(1)
    models = np.array([2, 0, 1])
    sets = [rng.choice(len(x), size=n, replace=False) for _ in models]
    orders = [np.stack([s[rng.permutation(n)] for _ in range(epochs)]) for s in sets]
    inits = [init_weights(7, m, 13, hidden, 5) for m in range(3)]
    params = np.stack([to_engine_layout(w) for w in inits])
    exp_avg, exp_avg_sq = np.zeros_like(params), np.zeros_like(params)
    steps = np.zeros(3, dtype=np.int64)
    for _ in range(2):  # twice: Adam's step counts and moments carry over
        kernel.train(
            params, exp_avg, exp_avg_sq, steps, models, x1, y,
            np.concatenate([o.ravel() for o in orders]),
            np.arange(len(models)) * n * epochs,
            np.full(len(models), n),
            epochs=epochs, batch_size=batch_size, hidden_units=hidden,
            lr=1e-3, beta1=0.9, beta2=0.999, eps=1e-7,
        )  # fmt: skip
    per_epoch = -(-n // batch_size)
    assert steps.tolist() == [2 * epochs * per_epoch] * 3
    for u, m in enumerate(models):
        fm = TorchForwardModel(inits[m], batch_size=batch_size)
        for _ in range(2):
            fm.train_epochs(x, y, orders[u])  # orders hold row indices of x
        np.testing.assert_allclose(params[m], to_engine_layout(fm.weights()), rtol=1e-4, atol=1e-6)


def test_predict_equals_torch_forward(kernel: FusedKernel) -> None:
    hidden = kernel.lanes
    x, _ = _inputs(100)
    x1 = np.ascontiguousarray(np.c_[x, np.ones(len(x), np.float32)])
    inits = [init_weights(3, m, 13, hidden, 5) for m in range(2)]
    params = np.stack([to_engine_layout(w) for w in inits])
    rows = np.arange(0, 100, 3)
    shared = kernel.predict(params, np.array([1, 0]), x1, rows, hidden)
    own = kernel.predict(params, np.array([0, 1]), x1, np.stack([rows, rows[::-1]]), hidden)
    for u, m in enumerate([1, 0]):
        expected = TorchForwardModel(inits[m]).predict(x[rows])
        np.testing.assert_allclose(shared[u], expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        own[1], TorchForwardModel(inits[1]).predict(x[rows[::-1]]), rtol=1e-5, atol=1e-6
    )


def test_kernel_refuses_bad_arrays(kernel: FusedKernel) -> None:
    hidden = kernel.lanes
    x, _ = _inputs(10)
    x1 = np.ascontiguousarray(np.c_[x, np.ones(len(x), np.float32)])
    params = np.stack([to_engine_layout(init_weights(0, 0, 13, hidden, 5))])
    with pytest.raises(ValueError, match="params must be a C-contiguous float32"):
        kernel.predict(params.astype(np.float64), np.array([0]), x1, np.arange(3), hidden)
    with pytest.raises(ValueError, match="point index out of range"):
        kernel.predict(params, np.array([0]), x1, np.array([0, 10]), hidden)
    with pytest.raises(ValueError, match="model index out of range"):
        kernel.predict(params, np.array([1]), x1, np.arange(3), hidden)
    with pytest.raises(ValueError, match="hidden units need rows of"):
        kernel.predict(params, np.array([0]), x1, np.arange(3), 2 * hidden)
    with pytest.raises(ValueError, match="expected \\[points, 14\\]"):
        kernel.predict(params, np.array([0]), np.ascontiguousarray(x), np.arange(3), hidden)
    moments = [np.zeros_like(params), np.zeros_like(params), np.zeros(1, np.int64)]
    y = np.zeros((len(x1), 5), np.float32)
    with pytest.raises(ValueError, match="a slice of orders"):  # 2 epochs of 4 need 8 indices
        kernel.train(
            params, *moments, np.array([0]), x1, y, np.arange(6), np.array([0]), np.array([4]),
            epochs=2, batch_size=2, hidden_units=hidden, lr=1e-3, beta1=0.9, beta2=0.999,
            eps=1e-7,
        )  # fmt: skip


def test_auto_falls_back_to_torch_when_hidden_units_do_not_fit(
    kernel: FusedKernel, small_data: ExplorationData
) -> None:
    odd = kernel.lanes + 1
    with pytest.warns(RuntimeWarning, match=f"hidden_units = {odd} is not a multiple"):
        assert select_kernel("auto", odd) is None
    with pytest.raises(NativeKernelUnavailable, match="engine_kernel = native"):
        select_kernel("native", odd)
    cfg = ExplorationConfig(hidden_units=odd, K=32, steps=2, probe_every=2)
    spec = RunSpec(0, "latent", "ime", 0.3, 2, seed=0, K=32, steps=2)
    with pytest.warns(RuntimeWarning):
        engine = LockstepEngine(small_data, [spec], cfg)
    assert engine.kernel is None and kernel_label(engine.kernel) == "torch"
    assert np.isfinite(engine.run()[0].probes).all()


def test_no_compiler_is_reported_and_auto_falls_back(
    fresh_kernel_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(native, "_compiler", lambda: None)
    with pytest.raises(NativeKernelUnavailable, match="no C compiler found"):
        load_kernel()
    with pytest.warns(RuntimeWarning, match="training with torch"):
        assert select_kernel("auto", 64) is None
    with pytest.raises(NativeKernelUnavailable, match=r"set exploration\.engine_kernel=torch"):
        select_kernel("native", 64)
    assert select_kernel("torch", 64) is None  # no warning, no compiler needed


def test_a_failing_compiler_names_its_error(
    fresh_kernel_cache: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'fakecc: error: unsupported target' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    calls = []
    real_compile = native._compile

    def counted_compile(*args: object) -> str | None:
        calls.append(args)
        return real_compile(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(native, "_compile", counted_compile)
    with pytest.raises(NativeKernelUnavailable, match="unsupported target"):
        load_kernel()
    assert len(calls) == len(native.FLAG_SETS)  # every flag set tried, each once
    assert not list((fresh_kernel_cache / "kernels").glob("*.so"))  # nothing half-written
    with pytest.raises(NativeKernelUnavailable, match="unsupported target"):
        load_kernel()  # the failure is remembered: not compiled again
    assert len(calls) == len(native.FLAG_SETS)


def test_the_build_is_cached_per_source_and_machine(
    kernel: FusedKernel, fresh_kernel_cache: Path
) -> None:
    first = load_kernel()
    assert first.path.parent == fresh_kernel_cache / "kernels"
    built = first.path.stat().st_mtime_ns
    forget_kernel()
    again = load_kernel()
    assert again.path == first.path and again.path.stat().st_mtime_ns == built


def _build_with(flags: list[str], folder: Path) -> FusedKernel:
    from importlib import resources

    cc = native._compiler()
    if cc is None:
        pytest.skip("no C compiler")
    out = folder / f"fused_mlp-{len(flags)}.so"
    with resources.as_file(resources.files("latentim.exploration") / native.SOURCE) as src:
        error = native._compile(cc, src, flags, out)
    if error is not None:
        pytest.skip(f"cannot build with {flags}: {error}")
    return native._bind(out)


def test_the_numbers_do_not_depend_on_the_vector_width(tmp_path: Path) -> None:
    """An AVX-512 build (16 lanes) trains and predicts the same bytes as an 8-lane build of
    the same source on the same machine: a data set explored on either gives one result."""
    wide = _build_with(["-O3", "-march=native", "-fno-math-errno"], tmp_path)
    if wide.lanes == 8:
        pytest.skip("this CPU has no AVX-512: its build is the 8-lane one")
    narrow = _build_with(["-O3", "-march=native", "-mno-avx512f", "-fno-math-errno"], tmp_path)
    assert narrow.lanes == 8
    hidden, epochs, n = 64, 2, 45
    x, y = _inputs(300, seed=3)
    x1 = np.ascontiguousarray(np.c_[x, np.ones(len(x), np.float32)])
    rng = np.random.default_rng(4)
    models = np.array([1, 0])
    orders = np.concatenate([rng.choice(len(x), size=n * epochs) for _ in models]).astype(np.int64)
    start = np.stack([to_engine_layout(init_weights(5, m, 13, hidden, 5)) for m in range(2)])
    got = []
    for kernel in (wide, narrow):
        params = start.copy()
        exp_avg, exp_avg_sq = np.zeros_like(params), np.zeros_like(params)
        steps = np.zeros(2, dtype=np.int64)
        kernel.train(
            params, exp_avg, exp_avg_sq, steps, models, x1, y, orders,
            np.arange(len(models)) * n * epochs, np.full(len(models), n),
            epochs=epochs, batch_size=16, hidden_units=hidden,
            lr=1e-3, beta1=0.9, beta2=0.999, eps=1e-7,
        )  # fmt: skip
        pred = kernel.predict(params, models, x1, np.arange(len(x)), hidden)
        got.append((params, exp_avg, exp_avg_sq, pred))
    names = ("weights", "exp_avg", "exp_avg_sq", "predictions")
    for a, b, name in zip(got[0], got[1], names, strict=True):
        assert np.array_equal(a, b), f"{name}: {np.sum(a != b)} values differ"
