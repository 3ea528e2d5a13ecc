"""The forward model of a region (Section 6.5): 13 -> hidden (ReLU) -> 5, MSE loss, Adam.

``ForwardModel`` is the interface; ``TorchForwardModel`` is the plain one-``nn.Module``
implementation the reference loop uses. The lockstep engine keeps the same weights
stacked over many models (engine.py). Weights start as Keras's defaults (the thesis used
Keras): Glorot-uniform kernels, zero biases, drawn from the stream (run seed, region).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import nn

from latentim.exploration.streams import stream


@contextmanager
def denormals_flushed(enabled: bool = True) -> Iterator[None]:
    """Flush float denormals to zero inside the block (torch's default, off, after it).

    Adam's moments of parameters whose gradient is zero (dead ReLU units) shrink by
    beta1/beta2 every step into the denormal range, where x86 arithmetic is ~100x slower;
    flushing them changes nothing measurable in the results.
    """
    torch.set_flush_denormal(enabled)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


class ForwardModel(Protocol):
    """Predicts the effect of (state, action); trained a few epochs at a time."""

    def predict(self, x: np.ndarray) -> np.ndarray:
        """[n, 13] -> [n, 5]."""
        ...

    def train_epochs(self, x: np.ndarray, y: np.ndarray, orders: np.ndarray) -> None:
        """One epoch per row of ``orders`` (a permutation of the rows of x)."""
        ...


@dataclass
class MLPWeights:
    """Kernels in Keras layout: w1 [n_in, hidden], w2 [hidden, n_out]."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray

    def flat(self) -> np.ndarray:
        return np.concatenate([self.w1.ravel(), self.b1, self.w2.ravel(), self.b2])


def glorot_uniform(rng: np.random.Generator, fan_in: int, fan_out: int) -> np.ndarray:
    """U(-l, l), l = sqrt(6 / (fan_in + fan_out)): Keras's default kernel initialiser."""
    limit = np.sqrt(6.0 / (fan_in + fan_out))
    return rng.uniform(-limit, limit, size=(fan_in, fan_out)).astype(np.float32)


def init_weights(seed: int, region: int, n_in: int, hidden: int, n_out: int) -> MLPWeights:
    """The initial weights of forward model ``region`` of the run with ``seed``."""
    rng = stream(seed, "init", region)
    w1 = glorot_uniform(rng, n_in, hidden)
    w2 = glorot_uniform(rng, hidden, n_out)
    return MLPWeights(w1, np.zeros(hidden, np.float32), w2, np.zeros(n_out, np.float32))


class TorchForwardModel(nn.Module):
    """One region's FM as a plain ``nn.Module`` with its own ``torch.optim.Adam``.

    >>> fm = TorchForwardModel(init_weights(0, 0, 13, 8, 5))
    >>> fm.predict(np.zeros((2, 13), np.float32)).shape
    (2, 5)
    """

    def __init__(
        self,
        weights: MLPWeights,
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-7,
        batch_size: int = 32,
    ) -> None:
        super().__init__()
        n_in, hidden = weights.w1.shape
        n_out = weights.w2.shape[1]
        self.hidden = nn.Linear(n_in, hidden)
        self.out = nn.Linear(hidden, n_out)
        with torch.no_grad():
            self.hidden.weight.copy_(torch.from_numpy(weights.w1.T.copy()))
            self.hidden.bias.copy_(torch.from_numpy(weights.b1))
            self.out.weight.copy_(torch.from_numpy(weights.w2.T.copy()))
            self.out.bias.copy_(torch.from_numpy(weights.b2))
        self.batch_size = batch_size
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr, betas=betas, eps=eps)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(torch.relu(self.hidden(x)))

    def predict(self, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self(torch.from_numpy(np.ascontiguousarray(x, np.float32))).numpy()

    def train_epochs(self, x: np.ndarray, y: np.ndarray, orders: np.ndarray) -> None:
        xt, yt = torch.from_numpy(x), torch.from_numpy(y)
        for order in orders:
            for start in range(0, len(order), self.batch_size):
                batch = torch.from_numpy(order[start : start + self.batch_size])
                loss = nn.functional.mse_loss(self(xt[batch]), yt[batch])
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()

    def weights(self) -> MLPWeights:
        return MLPWeights(
            self.hidden.weight.detach().numpy().T.copy(),
            self.hidden.bias.detach().numpy().copy(),
            self.out.weight.detach().numpy().T.copy(),
            self.out.bias.detach().numpy().copy(),
        )
