"""Section 6.1: a convolutional autoencoder that turns a 128x128 depth image into the 8D state S.

The thesis gives only the sizes (128x128 -> 8D -> 128x128); its Keras layers are lost.
Ours (docs/representation.md): every encoder layer is a convolution of stride s and
kernel 2s with ReLU (the first, s = 4, cuts 128 -> 32; the others halve the side), then
a linear map to the 8D code; the decoder mirrors it with transposed convolutions and
ends in a sigmoid. Depths are scaled to [0, 1] with one (min, max) pair fitted on the
training images; the loss is the binary cross-entropy of the scaled image (the
reconstruction error is reported as MSE / RMSE).

>>> import numpy as np, torch
>>> imgs = np.random.default_rng(0).uniform(0.9, 1.0, (4, 32, 32)).astype(np.float32)
>>> ae = DepthAutoencoder.create(image_size=32, latent_dim=8, channels=[4, 8], seed=0)
>>> ae.encode(imgs).shape, ae.reconstruct(imgs).shape
((4, 8), (4, 32, 32))
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
import torch
from torch import nn

from latentim.errors import DataError


class StateEncoder(Protocol):
    """What the pipeline needs of a state encoder: images [N, H, W] -> codes [N, D]."""

    def encode(self, images: Any) -> np.ndarray: ...


class ConvAutoencoderNet(nn.Module):
    """Stride-2 conv encoder -> linear code -> mirrored transposed-conv decoder (logits)."""

    def __init__(
        self,
        image_size: int,
        latent_dim: int,
        channels: Sequence[int],
        strides: Sequence[int] | None = None,
        batch_norm: bool = False,
    ) -> None:
        super().__init__()
        strides = list(strides) if strides is not None else [2] * len(channels)
        if len(strides) != len(channels) or any(s < 1 for s in strides):
            raise DataError(
                f"autoencoder: strides {strides} must be positive, one per channel entry"
                f" {list(channels)}"
            )
        factor = int(np.prod(strides))
        if image_size % factor:
            raise DataError(
                f"autoencoder: image side {image_size} is not divisible by the product of the"
                f" strides {strides} = {factor}; change representation.autoencoder.strides"
            )
        self.image_size = image_size
        self.latent_dim = latent_dim
        self.channels = list(channels)
        self.strides = strides
        self.batch_norm = batch_norm
        self.code_side = image_size // factor
        flat = self.channels[-1] * self.code_side**2

        enc: list[nn.Module] = []
        c_in = 1
        # kernel 2s, padding s/2: stride s divides the side by exactly s (s=2: the usual 4x4).
        for c, st in zip(self.channels, strides, strict=True):
            enc.append(nn.Conv2d(c_in, c, kernel_size=2 * st, stride=st, padding=st // 2))
            enc += [nn.BatchNorm2d(c), nn.ReLU()] if batch_norm else [nn.ReLU()]
            c_in = c
        self.encoder_conv = nn.Sequential(*enc)
        self.to_code = nn.Linear(flat, latent_dim)

        self.from_code = nn.Sequential(nn.Linear(latent_dim, flat), nn.ReLU())
        dec: list[nn.Module] = []
        rev = [*self.channels[::-1], 1]
        rev_strides = strides[::-1]
        for i, st in enumerate(rev_strides):
            dec.append(
                nn.ConvTranspose2d(
                    rev[i], rev[i + 1], kernel_size=2 * st, stride=st, padding=st // 2
                )
            )
            if i < len(self.channels) - 1:
                dec += [nn.BatchNorm2d(rev[i + 1]), nn.ReLU()] if batch_norm else [nn.ReLU()]
        self.decoder_conv = nn.Sequential(*dec)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """[B, 1, H, W] scaled depth -> [B, latent_dim]."""
        return self.to_code(self.encoder_conv(x).flatten(1))

    def decode_logits(self, code: torch.Tensor) -> torch.Tensor:
        h = self.from_code(code).view(-1, self.channels[-1], self.code_side, self.code_side)
        return self.decoder_conv(h)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Reconstruction in [0, 1] of the scaled input."""
        return torch.sigmoid(self.decode_logits(self.encode(x)))


@dataclass
class DepthAutoencoder:
    """A trained (or fresh) conv autoencoder with its depth scaling; numpy in, numpy out."""

    net: ConvAutoencoderNet
    depth_min: float = 0.0
    depth_max: float = 1.0
    losses: list[float] = field(default_factory=list)

    @classmethod
    def create(
        cls,
        image_size: int,
        latent_dim: int,
        channels: Sequence[int],
        seed: int,
        strides: Sequence[int] | None = None,
        batch_norm: bool = False,
    ) -> DepthAutoencoder:
        torch.manual_seed(seed)  # layer initialisation draws from the global generator
        return cls(ConvAutoencoderNet(image_size, latent_dim, channels, strides, batch_norm))

    def scale(self, images: Any) -> np.ndarray:
        """Depth in metres -> [0, 1] float32 with the fitted (min, max).

        Depths pass through float16 first (0.5 mm steps at 1 m) because the pipeline
        holds the whole data set's images in float16; encoding an image read straight
        from the store therefore gives the same code as during the fit.
        """
        x = np.asarray(images).astype(np.float16).astype(np.float32)
        span = self.depth_max - self.depth_min
        return ((x - self.depth_min) / (span if span > 0 else 1.0)).clip(0.0, 1.0)

    def _check(self, images: Any) -> None:
        shape = tuple(images.shape)
        side = self.net.image_size
        if len(shape) != 3 or shape[1:] != (side, side):
            raise DataError(f"depth images must have shape [N, {side}, {side}], got {list(shape)}")

    def fit_depth_range(self, images: Any) -> None:
        """The (min, max) depth used to scale images to [0, 1]."""
        x = np.asarray(images).astype(np.float16).astype(np.float32)
        self.depth_min, self.depth_max = float(x.min()), float(x.max())

    def fit(
        self,
        images: Any,
        *,
        epochs: int,
        batch_size: int,
        learning_rate: float,
        seed: int,
        loss_name: Literal["bce", "mse"] = "bce",
        on_batch: Callable[[int, float], None] | None = None,
    ) -> list[float]:
        """Train on depth images [N, H, W] in metres; returns the per-epoch mean loss.

        ``loss_name`` "bce" (default): binary cross-entropy of the sigmoid output against the
        [0, 1]-scaled depth. With "mse" on a sigmoid output the nearly constant table
        saturates the sigmoid and the decoder can stall at drawing the empty table
        (measured on the demo set: see docs/representation.md); BCE's gradient does not
        vanish there. Call :meth:`fit_depth_range` first.

        ``on_batch(n_images_done, loss)`` is called after every batch (progress at the edge).
        """
        self._check(images)
        gen = torch.Generator().manual_seed(seed)
        opt = torch.optim.Adam(self.net.parameters(), lr=learning_rate)
        n = images.shape[0]
        self.net.train()
        for _ in range(epochs):
            order = torch.randperm(n, generator=gen).numpy()
            total, count = 0.0, 0
            for start in range(0, n, batch_size):
                rows = np.sort(order[start : start + batch_size])
                x = torch.from_numpy(self.scale(images[rows])).unsqueeze(1)
                logits = self.net.decode_logits(self.net.encode(x))
                if loss_name == "bce":
                    loss = nn.functional.binary_cross_entropy_with_logits(logits, x)
                else:
                    loss = nn.functional.mse_loss(torch.sigmoid(logits), x)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item() * len(rows)
                count += len(rows)
                if on_batch is not None:
                    on_batch(len(rows), loss.item())
            self.losses.append(total / count)
        self.net.eval()
        return self.losses

    @torch.no_grad()
    def _batched(self, images: Any, fn: Callable[[torch.Tensor], torch.Tensor], batch: int) -> Any:
        self._check(images)
        self.net.eval()
        out = []
        for start in range(0, images.shape[0], batch):
            x = torch.from_numpy(self.scale(images[start : start + batch])).unsqueeze(1)
            out.append(fn(x).numpy())
        return np.concatenate(out) if out else np.zeros((0,), np.float32)

    def encode(self, images: Any, batch_size: int = 1024) -> np.ndarray:
        """Depth images [N, H, W] in metres -> codes [N, latent_dim] float32 (the state S)."""
        if images.shape[0] == 0:
            return np.zeros((0, self.net.latent_dim), np.float32)
        return np.asarray(self._batched(images, self.net.encode, batch_size), dtype=np.float32)

    def reconstruct(self, images: Any, batch_size: int = 1024) -> np.ndarray:
        """Depth images [N, H, W] in metres -> reconstructions in metres."""
        rec = self._batched(images, self.net, batch_size)[:, 0]
        return np.asarray(
            self.depth_min + rec * (self.depth_max - self.depth_min), dtype=np.float32
        )

    @torch.no_grad()
    def encode_with_error(
        self, images: Any, batch_size: int = 1024
    ) -> tuple[np.ndarray, np.ndarray]:
        """One pass: codes [N, latent_dim] and per-image reconstruction MSE [N] (scaled units)."""
        self._check(images)
        self.net.eval()
        codes, errors = [], []
        for start in range(0, images.shape[0], batch_size):
            x = torch.from_numpy(self.scale(images[start : start + batch_size])).unsqueeze(1)
            code = self.net.encode(x)
            rec = torch.sigmoid(self.net.decode_logits(code))
            codes.append(code.numpy())
            errors.append((rec - x).pow(2).mean(dim=(1, 2, 3)).numpy())
        if not codes:
            return np.zeros((0, self.net.latent_dim), np.float32), np.zeros(0, np.float32)
        return np.concatenate(codes), np.concatenate(errors)

    def state(self) -> dict[str, Any]:
        return {
            "image_size": self.net.image_size,
            "latent_dim": self.net.latent_dim,
            "channels": self.net.channels,
            "strides": self.net.strides,
            "batch_norm": self.net.batch_norm,
            "depth_min": self.depth_min,
            "depth_max": self.depth_max,
            "losses": self.losses,
            "weights": self.net.state_dict(),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> DepthAutoencoder:
        net = ConvAutoencoderNet(
            state["image_size"],
            state["latent_dim"],
            state["channels"],
            state["strides"],
            state["batch_norm"],
        )
        net.load_state_dict(state["weights"])
        net.eval()
        return cls(net, state["depth_min"], state["depth_max"], list(state["losses"]))
