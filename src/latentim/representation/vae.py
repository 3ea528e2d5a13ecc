"""Section 6.3: the VAE that blends state, action and effect (8 + 5 + 5 = 18D) into 3D.

Encoder 18 -> 9 (ReLU) -> 3 + 3 (mu(z) and a spread head); decoder 3 -> 9 (ReLU) -> 18
(sigmoid). Loss = binary cross-entropy summed over the 18 inputs + KL(q(z|x) || N(0, I)),
averaged over the batch; Adam, batch 100. The latent point of an interaction is mu(z).

Two variants (``representation.vae.variant``):

* ``keras`` -- the Keras VAE example of the time (keras/examples/variational_autoencoder.py,
  Keras 2.2-2.3, 2019): Glorot-uniform weights and zero biases, a log-variance head with
  z = mu + exp(log_var / 2) * eps, Keras's Adam (epsilon 1e-7, added to sqrt(v) before the
  bias correction: :class:`KerasAdam`) and Keras's binary cross-entropy on the sigmoid output
  (clipped to [1e-7, 1 - 1e-7]).
* ``torch_default`` -- PyTorch's layer initialisation, a log-sigma head with
  z = mu + exp(log_sigma) * eps, ``torch.optim.Adam`` (epsilon 1e-8) and BCE on the logits.

>>> import numpy as np
>>> x = np.random.default_rng(0).uniform(size=(200, 18)).astype(np.float32)
>>> vae = LatentVAE.create(input_dim=18, hidden_dim=9, latent_dim=3, seed=0)
>>> losses = vae.fit(x, epochs=2, batch_size=100, learning_rate=1e-3, seed=0)
>>> vae.encode(x).shape
(200, 3)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, get_args

import numpy as np
import torch
from torch import nn

from latentim.config.representation import VAEVariant
from latentim.errors import DataError

VAE_VARIANTS: tuple[VAEVariant, ...] = get_args(VAEVariant)
KERAS_EPSILON = 1e-7  # keras.backend.epsilon(): Adam's epsilon and the BCE clip
ACTIVE_KL_NATS = 0.01  # a latent dimension with mean KL above this is active


class VAENet(nn.Module):
    """The network of Section 6.3; the decoder returns logits (sigmoid applied in the loss).

    The spread head is ``log_sigma`` (variant ``torch_default``) or ``log_var`` (``keras``),
    named after what it outputs; :meth:`encode` gives (mu, log sigma) and :meth:`posterior`
    (mu, log sigma^2) for either.
    """

    def __init__(
        self,
        input_dim: int,
        hidden_dim: int,
        latent_dim: int,
        variant: VAEVariant = "torch_default",
    ) -> None:
        super().__init__()
        if variant not in VAE_VARIANTS:
            raise DataError(f"VAE variant {variant!r} is unknown; choose from {VAE_VARIANTS}")
        self.input_dim, self.hidden_dim, self.latent_dim = input_dim, hidden_dim, latent_dim
        self.variant: VAEVariant = variant
        self.hidden = nn.Sequential(nn.Linear(input_dim, hidden_dim), nn.ReLU())
        self.mu = nn.Linear(hidden_dim, latent_dim)
        head = nn.Linear(hidden_dim, latent_dim)
        self.head_name = "log_var" if variant == "keras" else "log_sigma"
        self.add_module(self.head_name, head)
        self.decoder = nn.Sequential(
            nn.Linear(latent_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, input_dim)
        )

    def heads(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, raw spread head): log sigma (torch_default) or log sigma^2 (keras)."""
        h = self.hidden(x)
        return self.mu(h), getattr(self, self.head_name)(h)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, log sigma) of q(z|x)."""
        mu, head = self.heads(x)
        return mu, (0.5 * head if self.variant == "keras" else head)

    def posterior(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, log sigma^2) of q(z|x)."""
        mu, head = self.heads(x)
        return mu, (head if self.variant == "keras" else 2 * head)

    def forward(
        self, x: torch.Tensor, noise: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(decoder logits, mu, raw spread head) with z = mu + sigma * noise."""
        mu, head = self.heads(x)
        if self.variant == "keras":
            z = mu + torch.exp(0.5 * head) * noise
        else:
            z = mu + torch.exp(head) * noise
        return self.decoder(z), mu, head


def glorot_uniform_(net: nn.Module, generator: torch.Generator) -> None:
    """Keras's default Dense initialisation: W ~ U(-b, b), b = sqrt(6 / (fan_in + fan_out)),
    biases 0 (Glorot & Bengio 2010); layers in module order, one generator."""
    with torch.no_grad():
        for layer in net.modules():
            if isinstance(layer, nn.Linear):
                fan_out, fan_in = layer.weight.shape
                bound = math.sqrt(6.0 / (fan_in + fan_out))
                layer.weight.uniform_(-bound, bound, generator=generator)
                if layer.bias is not None:
                    layer.bias.zero_()


def gaussian_kl(mu: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, sigma^2) || N(0, 1)) per dimension = -1/2 (1 + log sigma^2 - mu^2 - sigma^2)
    (Kingma & Welling [35], Appendix B)."""
    return -0.5 * (1 + log_var - mu.pow(2) - torch.exp(log_var))


def vae_loss(
    logits: torch.Tensor, target: torch.Tensor, mu: torch.Tensor, log_sigma: torch.Tensor
) -> torch.Tensor:
    """BCE(sigmoid(logits), target) summed over features + KL to N(0, I), mean over the batch.

    The ``torch_default`` loss; its spread head is log sigma, so log sigma^2 = 2 log sigma.
    """
    bce = nn.functional.binary_cross_entropy_with_logits(logits, target, reduction="none")
    kl = gaussian_kl(mu, 2 * log_sigma)
    return (bce.sum(dim=1) + kl.sum(dim=1)).mean()


def keras_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Keras's binary_crossentropy on a sigmoid output, per element: the probability is
    clipped to [eps, 1 - eps] and turned back into a logit (Keras 2.2 TensorFlow backend)."""
    p = torch.sigmoid(logits).clamp(KERAS_EPSILON, 1 - KERAS_EPSILON)
    return nn.functional.binary_cross_entropy_with_logits(
        torch.log(p / (1 - p)), target, reduction="none"
    )


def keras_vae_loss(
    logits: torch.Tensor, target: torch.Tensor, mu: torch.Tensor, log_var: torch.Tensor
) -> torch.Tensor:
    """The Keras example's loss: mean(original_dim * mean_features(BCE) + sum_dims(KL))."""
    reconstruction = keras_bce(logits, target).mean(dim=1) * target.shape[1]
    return (reconstruction + gaussian_kl(mu, log_var).sum(dim=1)).mean()


class KerasAdam(torch.optim.Optimizer):
    """Adam as Keras 2.2-2.3 applies it (Kingma & Ba [94], Section 2's efficient form):

        m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
        p -= lr sqrt(1 - b2^t) / (1 - b1^t) * m / (sqrt(v) + eps),   eps = 1e-7

    ``torch.optim.Adam`` instead adds eps to sqrt(v / (1 - b2^t)): the same rule with an
    epsilon 1 / sqrt(1 - b2^t) times larger (31.6x at step 1, tending to 1x).
    """

    def __init__(
        self,
        params: Iterable[torch.Tensor],
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = KERAS_EPSILON,
    ) -> None:
        super().__init__(params, {"lr": lr, "betas": betas, "eps": eps})

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> None:  # type: ignore[override]
        for group in self.param_groups:
            b1, b2 = group["betas"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                state = self.state[p]
                if not state:
                    state["step"] = 0
                    state["m"] = torch.zeros_like(p)
                    state["v"] = torch.zeros_like(p)
                state["step"] += 1
                t = state["step"]
                m, v = state["m"], state["v"]
                m.mul_(b1).add_(p.grad, alpha=1 - b1)
                v.mul_(b2).addcmul_(p.grad, p.grad, value=1 - b2)
                lr_t = group["lr"] * math.sqrt(1 - b2**t) / (1 - b1**t)
                p.addcdiv_(m, v.sqrt().add_(group["eps"]), value=-lr_t)


@dataclass(frozen=True)
class LatentUsage:
    """How much each latent dimension is used: the mean KL of q(z|x) to N(0, 1) per dimension
    over the data, and how many exceed ``threshold_nats`` (the active dimensions)."""

    kl_per_dim: tuple[float, ...]
    threshold_nats: float

    @property
    def n_active(self) -> int:
        return sum(kl > self.threshold_nats for kl in self.kl_per_dim)

    @property
    def active(self) -> tuple[bool, ...]:
        return tuple(kl > self.threshold_nats for kl in self.kl_per_dim)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kl_per_dim_nats": list(self.kl_per_dim),
            "threshold_nats": self.threshold_nats,
            "n_active": self.n_active,
            "active": list(self.active),
        }


@dataclass
class LatentVAE:
    """A trained (or fresh) VAE; numpy in, numpy out. Inputs must lie in [0, 1]."""

    net: VAENet
    losses: list[float] = field(default_factory=list)

    @classmethod
    def create(
        cls,
        input_dim: int,
        hidden_dim: int,
        latent_dim: int,
        seed: int,
        variant: VAEVariant = "torch_default",
    ) -> LatentVAE:
        """A fresh network initialised from ``seed`` as its variant does."""
        if variant == "keras":
            # Build without touching the global generator, then draw the Glorot weights.
            with torch.random.fork_rng(devices=[]):
                net = VAENet(input_dim, hidden_dim, latent_dim, variant)
            glorot_uniform_(net, torch.Generator().manual_seed(seed))
            return cls(net)
        torch.manual_seed(seed)  # layer initialisation draws from the global generator
        return cls(VAENet(input_dim, hidden_dim, latent_dim, variant))

    @property
    def variant(self) -> VAEVariant:
        return self.net.variant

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
        keras = self.variant == "keras"
        opt: torch.optim.Optimizer = (
            KerasAdam(self.net.parameters(), lr=learning_rate)
            if keras
            else torch.optim.Adam(self.net.parameters(), lr=learning_rate)
        )
        loss_fn = keras_vae_loss if keras else vae_loss
        self.net.train()
        n = len(data)
        for epoch in range(epochs):
            order = torch.randperm(n, generator=gen)
            total = 0.0
            for start in range(0, n, batch_size):
                xb = data[order[start : start + batch_size]]
                noise = torch.randn(len(xb), self.net.latent_dim, generator=gen)
                logits, mu, head = self.net(xb, noise)
                loss = loss_fn(logits, xb, mu, head)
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
        mu, _ = self.net.heads(torch.from_numpy(self._check(x)))
        return mu.numpy()

    @torch.no_grad()
    def reconstruct(self, x: np.ndarray) -> np.ndarray:
        """sigmoid(decoder(mu(z))): the mean reconstruction, [N, input_dim] in [0, 1]."""
        self.net.eval()
        mu, _ = self.net.heads(torch.from_numpy(self._check(x)))
        return torch.sigmoid(self.net.decoder(mu)).numpy()

    @torch.no_grad()
    def latent_usage(self, x: np.ndarray, threshold_nats: float = ACTIVE_KL_NATS) -> LatentUsage:
        """Mean KL(q(z|x) || N(0, 1)) per latent dimension over the rows of ``x``, in nats,
        and the active dimensions (KL above ``threshold_nats``)."""
        self.net.eval()
        mu, log_var = self.net.posterior(torch.from_numpy(self._check(x)))
        kl = gaussian_kl(mu.double(), log_var.double()).mean(dim=0)
        return LatentUsage(tuple(float(v) for v in kl), threshold_nats)

    def state(self) -> dict[str, Any]:
        return {
            "input_dim": self.net.input_dim,
            "hidden_dim": self.net.hidden_dim,
            "latent_dim": self.net.latent_dim,
            "variant": self.variant,
            "losses": self.losses,
            "weights": self.net.state_dict(),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> LatentVAE:
        # a state that names no variant holds the torch_default network
        net = VAENet(
            state["input_dim"],
            state["hidden_dim"],
            state["latent_dim"],
            state.get("variant", "torch_default"),
        )
        net.load_state_dict(state["weights"])
        net.eval()
        return cls(net, list(state["losses"]))
