"""IME on synthetic regions of known difficulty: easy first, then the harder one; noise last."""

from __future__ import annotations

import numpy as np

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.engine import run_lockstep

EASY, NOISE, HARD = 0, 1, 2


def three_regions(n: int = 6000) -> ExplorationData:
    """Region 0: a linear effect; 1: uniform noise (unlearnable); 2: a learnable sine."""
    rng = np.random.default_rng(0)
    x = rng.uniform(size=(n, 13)).astype(np.float32)
    labels = np.arange(n, dtype=np.int64) % 3
    w = 2 * rng.normal(size=(13, 5)) / np.sqrt(13)
    y = np.empty((n, 5))
    y[labels == EASY] = 0.5 + 0.15 * ((x[labels == EASY] - 0.5) @ w)
    y[labels == NOISE] = rng.uniform(size=(int((labels == NOISE).sum()), 5))
    y[labels == HARD] = 0.5 + 0.4 * np.sin(3 * (x[labels == HARD] - 0.5) @ w)
    return ExplorationData(
        x, y.astype(np.float32), np.zeros(5), np.ones(5), {"labels_latent_k3": labels}
    )


def test_ime_explores_easy_while_its_lp_is_high_then_moves_on() -> None:
    # theta = 4 and K = 144 (9 bootstrap errors = 2*theta+1) so that every LP is a full
    # Eq. 6.1 window from the first step; a small FM keeps the test fast.
    steps, theta, K = 180, 4, 144
    cfg = ExplorationConfig(hidden_units=64, K=K, theta=theta, steps=steps, probe_every=60)
    specs = [
        RunSpec(i, "latent", "ime", 0.3, 3, seed=100 + i, theta=theta, K=K, steps=steps)
        for i in range(6)
    ]
    results = run_lockstep(three_regions(), specs, cfg)
    n_boot = K // 16
    chosen = np.stack([r.chosen[n_boot:] for r in results])
    lp = np.stack([r.lp[n_boot:] for r in results])

    def share(region: int, start: int, stop: int) -> float:
        return float((chosen[:, start:stop] == region).mean())

    # While the easy region's LP is high, it gets most steps.
    assert share(EASY, 30, 110) > 0.5
    # Its LP decays as it is learned...
    assert lp[:, 30:60, EASY].mean() > 5 * abs(lp[:, -30:, EASY].mean())
    # ...and IME moves on to the harder learnable region.
    assert share(HARD, steps - 50, steps) > share(HARD, 30, 110) + 0.1
    # The unlearnable region gets little beyond the epsilon-random picks (0.3 / 3 = 0.1).
    assert share(NOISE, 30, steps) < 0.25
