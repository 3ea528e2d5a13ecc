"""Small synthetic data and configs shared by the exploration tests."""

from __future__ import annotations

import pytest
import torch

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import ExplorationData
from latentim.exploration.native import FusedKernel, NativeKernelUnavailable, load_kernel
from latentim.exploration.synthetic import synthetic_data


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def small_data() -> ExplorationData:
    return synthetic_data(n=1500, n_regions=[2, 3], seed=0)


@pytest.fixture
def small_config() -> ExplorationConfig:
    return ExplorationConfig(hidden_units=64, K=32, steps=12, probe_every=5)


@pytest.fixture
def kernel() -> FusedKernel:
    """The fused C kernel; the test is skipped where no compiler can build it."""
    try:
        return load_kernel()
    except NativeKernelUnavailable as exc:
        pytest.skip(f"the native kernel cannot be built here: {exc}")
