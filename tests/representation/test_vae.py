"""The VAE of Section 6.3: shapes, loss terms by hand, the loss falls, seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from latentim.errors import DataError
from latentim.representation.vae import LatentVAE, vae_loss


def structured(n: int = 600, seed: int = 0) -> np.ndarray:
    """18D points in [0, 1] that live near a 2D manifold."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(size=(n, 2))
    w = rng.uniform(-1, 1, size=(2, 18))
    return (1 / (1 + np.exp(-(t @ w) * 3))).astype(np.float32)


def test_network_shapes_are_the_thesis() -> None:
    vae = LatentVAE.create(18, 9, 3, seed=0)
    net = vae.net
    assert net.hidden[0].weight.shape == (9, 18)
    assert net.mu.weight.shape == (3, 9) and net.log_sigma.weight.shape == (3, 9)
    assert [m.weight.shape for m in net.decoder if hasattr(m, "weight")] == [(9, 3), (18, 9)]
    x = structured(10)
    assert vae.encode(x).shape == (10, 3)
    rec = vae.reconstruct(x)
    assert rec.shape == (10, 18) and rec.min() >= 0 and rec.max() <= 1


def test_loss_terms_by_hand() -> None:
    # logits 0 -> p = 0.5 -> BCE = ln 2 per feature; mu = 0, sigma = 1 -> KL = 0
    logits, target = torch.zeros(2, 18), torch.full((2, 18), 0.3)
    zero = torch.zeros(2, 3)
    assert float(vae_loss(logits, target, zero, zero)) == pytest.approx(18 * math.log(2), rel=1e-6)
    # KL of N(mu, sigma^2) vs N(0, 1) per dim: (mu^2 + sigma^2 - 1 - ln sigma^2) / 2
    mu, log_sigma = torch.full((1, 3), 1.0), torch.full((1, 3), math.log(2.0))
    kl = 3 * (1 + 4 - 1 - math.log(4)) / 2
    got = float(vae_loss(torch.zeros(1, 18), torch.full((1, 18), 0.5), mu, log_sigma))
    assert got == pytest.approx(18 * math.log(2) + kl, rel=1e-6)


def test_loss_falls_and_training_is_seeded() -> None:
    x = structured()
    vae = LatentVAE.create(18, 9, 3, seed=0)
    losses = vae.fit(x, epochs=40, batch_size=100, learning_rate=1e-2, seed=0)
    assert len(losses) == 40
    assert np.mean(losses[-5:]) < 0.9 * losses[0]
    again = LatentVAE.create(18, 9, 3, seed=0)
    again.fit(x, epochs=40, batch_size=100, learning_rate=1e-2, seed=0)
    np.testing.assert_array_equal(again.encode(x), vae.encode(x))
    other = LatentVAE.create(18, 9, 3, seed=1)
    other.fit(x, epochs=40, batch_size=100, learning_rate=1e-2, seed=1)
    assert not np.allclose(other.encode(x), vae.encode(x))


def test_state_round_trip_gives_identical_latents() -> None:
    x = structured(50)
    vae = LatentVAE.create(18, 9, 3, seed=0)
    vae.fit(x, epochs=2, seed=0)
    np.testing.assert_array_equal(LatentVAE.from_state(vae.state()).encode(x), vae.encode(x))


@pytest.mark.parametrize(
    ("x", "match"),
    [
        (np.zeros((4, 17), np.float32), r"must be \[N, 18\]"),
        (np.full((4, 18), 1.5, np.float32), r"scaled to \[0, 1\]"),
        (np.full((4, 18), np.nan, np.float32), "NaN or inf"),
    ],
)
def test_bad_input(x: np.ndarray, match: str) -> None:
    with pytest.raises(DataError, match=match):
        LatentVAE.create(18, 9, 3, seed=0).encode(x)
