"""Paper-scale checks (``pytest -m slow``): full-size FMs, 40,000 points, 400 steps."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import RunSpec
from latentim.exploration.engine import run_lockstep
from latentim.exploration.reference import run_reference
from latentim.exploration.synthetic import synthetic_data

pytestmark = pytest.mark.slow


def test_engine_and_reference_agree_in_distribution_without_replay() -> None:
    """Free-running (no replay), the two implementations make the same choices until float
    differences flip an argmax, and end with the same weighted-MSE statistics."""
    data = synthetic_data(n=10_000, n_regions=5, seed=1)
    cfg = ExplorationConfig(steps=100)
    specs = [RunSpec(i, "latent", "ime", 0.3, 5, seed=500 + i, steps=100) for i in range(8)]
    fast = run_lockstep(data, specs, cfg)
    ref = [run_reference(data, s, cfg) for s in specs]
    agree = np.mean([np.mean(a.chosen == b.chosen) for a, b in zip(fast, ref, strict=True)])
    assert agree > 0.5
    final_fast = np.array([r.weighted_mse()[-1] for r in fast])
    final_ref = np.array([r.weighted_mse()[-1] for r in ref])
    assert abs(final_fast.mean() - final_ref.mean()) < 2 * final_ref.std(ddof=1) / np.sqrt(8) + 1e-4


def test_full_run_learns_and_lp_decays() -> None:
    data = synthetic_data(n=40_000, n_regions=5, seed=0)
    cfg = ExplorationConfig()
    specs = [RunSpec(i, m, "ime", 0.3, 5, seed=900 + i) for i, m in enumerate(["latent", "random"])]
    for res in run_lockstep(data, specs, cfg):
        wmse = res.weighted_mse()
        assert len(wmse) == 41 and wmse[-1] < wmse[0]
        lp = res.lp[res.spec.n_boot :]
        assert np.abs(lp[-50:]).mean() < np.abs(lp[:50]).mean()
