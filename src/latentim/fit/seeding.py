"""The fit's random streams: one named seed per purpose, all derived from the root seed.

>>> derive_seed(0, "vae.init") == derive_seed(0, "vae.init") != derive_seed(0, "vae.train")
True
>>> vae_streams(0), vae_streams(2)
(('vae.init', 'vae.train'), ('vae.init.2', 'vae.train.2'))
"""

from __future__ import annotations

import zlib

import numpy as np

from latentim.config import LatentIMConfig


def derive_seed(root: int, stream: str) -> int:
    """A 32-bit seed for the named random stream, derived from the root seed."""
    ss = np.random.SeedSequence([root, zlib.crc32(stream.encode())])
    return int(ss.generate_state(1)[0])


def vae_streams(seed_index: int) -> tuple[str, str]:
    """The (init, train) random streams of VAE seed ``seed_index`` (0, the main fit's:
    ``vae.init``, ``vae.train``)."""
    if seed_index == 0:
        return "vae.init", "vae.train"
    return f"vae.init.{seed_index}", f"vae.train.{seed_index}"


def with_vae_seed(config: LatentIMConfig, seed_index: int) -> LatentIMConfig:
    """``config`` with ``representation.vae.seed_index`` set to ``seed_index``."""
    rep = config.representation
    vae = rep.vae.model_copy(update={"seed_index": seed_index})
    return config.model_copy(update={"representation": rep.model_copy(update={"vae": vae})})
