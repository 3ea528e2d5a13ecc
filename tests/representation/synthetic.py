"""Synthetic interactions with a known structure, for the representation, region and fit tests.

Depth: a 1.0 m table with a disc (the object) whose radius and height depend on the
object type. Effects: closed apertures push (dz = 0); open / half-open ones lift
(dz = 0.2 m) the object types they "fit", and push the others.
"""

from __future__ import annotations

import numpy as np

from latentim.data.interactions import Interactions

RADIUS_PX = (4.0, 6.0, 8.0)  # per object type, on a 32x32 image
HEIGHT_M = (0.15, 0.10, 0.06)


def make_interactions(
    n: int = 240, side: int = 32, seed: int = 0, n_invalid: int = 0
) -> Interactions:
    rng = np.random.default_rng(seed)
    object_type = (np.arange(n) % 3).astype(np.int8)
    aperture = (np.arange(n) // 3 % 3).astype(np.int64)
    yy, xx = np.mgrid[:side, :side]
    r2 = (yy - side / 2 + 0.5) ** 2 + (xx - side / 2 + 0.5) ** 2
    scale = side / 32
    depth = np.ones((n, side, side), dtype=np.float32)
    for i in range(n):
        radius = RADIUS_PX[object_type[i]] * scale * rng.uniform(0.9, 1.1)
        depth[i][r2 <= radius**2] = 1.0 - HEIGHT_M[object_type[i]]
    action = np.zeros((n, 5), dtype=np.float32)
    action[:, 0] = rng.uniform(0.26, 0.31, n)
    action[:, 1] = rng.uniform(0, 2 * np.pi, n)
    action[np.arange(n), 2 + aperture] = 1.0
    lifted = (aperture == 2) | ((aperture == 1) & (object_type != 2))
    dphi = rng.uniform(-0.3, 0.3, n)
    effect = np.stack(
        [
            np.cos(action[:, 1]) * 0.1 * ~lifted + rng.normal(0, 0.005, n),
            np.sin(action[:, 1]) * 0.1 * ~lifted + rng.normal(0, 0.005, n),
            np.where(lifted, 0.2 + rng.normal(0, 0.01, n), rng.normal(0, 0.002, n)),
            np.sin(dphi),
            np.cos(dphi),
        ],
        axis=1,
    ).astype(np.float32)
    flags = np.zeros(n, dtype=np.uint8)
    flags[rng.choice(n, n_invalid, replace=False)] = 1
    return Interactions(
        depth=depth,
        object_type=object_type,
        object_params=rng.uniform(size=(n, 2)).astype(np.float32),
        action=action,
        effect=effect,
        flags=flags,
        index=np.arange(n, dtype=np.int64),
    )


def small_config_dict(seed: int = 0) -> dict:
    """A config that fits the synthetic set in a few seconds."""
    return {
        "seed": seed,
        "representation": {
            "autoencoder": {"channels": [4, 8], "strides": [2, 2], "epochs": 2, "batch_size": 32},
            "vae": {"epochs": 20, "train_fraction": 0.5, "batch_size": 50},
            "regions": {
                "region_counts": [2, 3],
                "n_regions": 3,
                "elbow_max": 6,
                "elbow_methods": ["latent", "effect"],
                "n_init": 3,  # the default 10 is slow on 2 busy cores; >1 still exercised
            },
        },
        # exploration asks only for the k fitted above (the config refuses any other)
        "exploration": {
            "n_regions": 3,
            "grids": {
                "fig8_2": {"methods": ["latent", "effect"]},
                "table8_2": {"methods": ["latent", "effect"], "region_counts": [2, 3]},
            },
        },
    }
