"""Section 6.3: the VAE that blends state, action and effect (8 + 5 + 5 = 18D) into 3D.

Encoder 18 -> 9 (ReLU) -> 3 + 3 (mu(z), log sigma(z)); z = mu + sigma * eps
(reparameterisation, Kingma & Welling [35]); decoder 3 -> 9 (ReLU) -> 18 (sigmoid).
Loss = binary cross-entropy summed over the 18 inputs + KL(q(z|x) || N(0, I)),
averaged over the batch; Adam, batch 100. The latent point of an interaction is mu(z).

>>> import numpy as np
>>> x = np.random.default_rng(0).uniform(size=(200, 18)).astype(np.float32)
>>> vae = LatentVAE.create(input_dim=18, hidden_dim=9, latent_dim=3, seed=0)
>>> losses = vae.fit(x, epochs=2, batch_size=100, learning_rate=1e-3, seed=0)
>>> vae.encode(x).shape
(200, 3)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from latentim.errors import DataError


class LatentEncoder(Protocol):
    """What a latent region former needs: fit on scaled [N, 18], encode to [N, d]."""

    def fit(self, x: np.ndarray, **kwargs: Any) -> list[float]: ...

    def encode(self, x: np.ndarray) -> np.ndarray: ...


class VAENet(nn.Module):
    """The network of Section 6.3; the decoder returns logits (sigmoid applied in the loss)."""

    def __init__(self, input_dim: int, hidden_dim: int, latent_dim: int) -> None:
        super().__init__()
        self.input_dim, self.hidden_dim, self.latent_dim = input_dim, hidden_dim, latent_dim
        self.hidden = nn.Sequential(nn.Linear(input_dim, hidden_dim), nn.ReLU())
        self.mu = nn.Linear(hidden_dim, latent_dim)
        self.log_sigma = nn.Linear(hidden_dim, latent_dim)
        self.decoder = nn.Sequential(
            nn.Linear(latent_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, input_dim)
        )

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.hidden(x)
        return self.mu(h), self.log_sigma(h)

    def forward(
        self, x: torch.Tensor, noise: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(decoder logits, mu, log sigma) with z = mu + exp(log sigma) * noise."""
        mu, log_sigma = self.encode(x)
        z = mu + torch.exp(log_sigma) * noise
        return self.decoder(z), mu, log_sigma


def vae_loss(
    logits: torch.Tensor, target: torch.Tensor, mu: torch.Tensor, log_sigma: torch.Tensor
) -> torch.Tensor:
    """BCE(sigmoid(logits), target) summed over features + KL to N(0, I), mean over the batch.

    KL = -1/2 sum(1 + log sigma^2 - mu^2 - sigma^2) (Kingma & Welling [35], Appendix B).
    """
    bce = nn.functional.binary_cross_entropy_with_logits(logits, target, reduction="none")
    kl = -0.5 * (1 + 2 * log_sigma - mu.pow(2) - torch.exp(2 * log_sigma))
    return (bce.sum(dim=1) + kl.sum(dim=1)).mean()


@dataclass
class LatentVAE:
    """A trained (or fresh) VAE; numpy in, numpy out. Inputs must lie in [0, 1]."""

    net: VAENet
    losses: list[float] = field(default_factory=list)

    @classmethod
    def create(cls, input_dim: int, hidden_dim: int, latent_dim: int, seed: int) -> LatentVAE:
        torch.manual_seed(seed)  # layer initialisation draws from the global generator
        return cls(VAENet(input_dim, hidden_dim, latent_dim))

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.net.input_dim:
            raise DataError(f"VAE input must be [N, {self.net.input_dim}], got {list(x.shape)}")
        if not np.all(np.isfinite(x)):
            raise DataError("VAE input contains NaN or inf values")
        if x.size and (x.min() < 0 or x.max() > 1):
            raise DataError(
                f"VAE input must be scaled to [0, 1] (BCE loss); got range"
                f" [{x.min():.3g}, {x.max():.3g}]"
            )
        return x

    def fit(
        self,
        x: np.ndarray,
        *,
        epochs: int = 300,
        batch_size: int = 100,
        learning_rate: float = 1e-3,
        seed: int = 0,
        on_epoch: Callable[[int, float], None] | None = None,
    ) -> list[float]:
        """Train with Adam on ``x`` [N, input_dim] in [0, 1]; returns the mean loss per epoch."""
        data = torch.from_numpy(self._check(x))
        if len(data) == 0:
            raise DataError("VAE: no training points")
        gen = torch.Generator().manual_seed(seed)
        opt = torch.optim.Adam(self.net.parameters(), lr=learning_rate)
        self.net.train()
        n = len(data)
        for epoch in range(epochs):
            order = torch.randperm(n, generator=gen)
            total = 0.0
            for start in range(0, n, batch_size):
                xb = data[order[start : start + batch_size]]
                noise = torch.randn(len(xb), self.net.latent_dim, generator=gen)
                logits, mu, log_sigma = self.net(xb, noise)
                loss = vae_loss(logits, xb, mu, log_sigma)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item() * len(xb)
            self.losses.append(total / n)
            if on_epoch is not None:
                on_epoch(epoch, self.losses[-1])
        self.net.eval()
        return self.losses

    @torch.no_grad()
    def encode(self, x: np.ndarray) -> np.ndarray:
        """The latent point mu(z) of each row: [N, input_dim] -> [N, latent_dim] float32."""
        self.net.eval()
        mu, _ = self.net.encode(torch.from_numpy(self._check(x)))
        return mu.numpy()

    @torch.no_grad()
    def reconstruct(self, x: np.ndarray) -> np.ndarray:
        """sigmoid(decoder(mu(z))): the mean reconstruction, [N, input_dim] in [0, 1]."""
        self.net.eval()
        mu, _ = self.net.encode(torch.from_numpy(self._check(x)))
        return torch.sigmoid(self.net.decoder(mu)).numpy()

    def state(self) -> dict[str, Any]:
        return {
            "input_dim": self.net.input_dim,
            "hidden_dim": self.net.hidden_dim,
            "latent_dim": self.net.latent_dim,
            "losses": self.losses,
            "weights": self.net.state_dict(),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> LatentVAE:
        net = VAENet(state["input_dim"], state["hidden_dim"], state["latent_dim"])
        net.load_state_dict(state["weights"])
        net.eval()
        return cls(net, list(state["losses"]))
