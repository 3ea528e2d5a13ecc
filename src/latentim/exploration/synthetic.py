"""Synthetic exploration inputs with regions of known difficulty, for tests and benchmarks.

The true structure has bands along state feature 0: band m's effect is a smooth function
of (state, action) whose frequency grows with m, plus noise that grows with m; with
``unlearnable=(m, ...)`` band m's effect is pure uniform noise. ``labels_latent_k<K>``
follow the bands (band = floor(x0 * K)), the other built-in formers
(``latentim.contract.BUILTIN_METHODS``) cut other features or are random.

>>> d = synthetic_data(n=500, n_regions=2, seed=0)
>>> d.x.shape, d.y.shape, sorted(d.labels)[:2]
((500, 13), (500, 5), ['labels_action_k2', 'labels_effect_k2'])
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from latentim.contract import labels_key
from latentim.exploration.data_model import ExplorationData
from latentim.exploration.streams import stream

EFFECT_MIN = np.array([-0.3, -0.3, -0.05, -1.0, -1.0])
EFFECT_MAX = np.array([0.3, 0.3, 0.25, 1.0, 1.0])


def _band_effect(x: np.ndarray, band: int, n_bands: int, rng: np.random.Generator) -> np.ndarray:
    freq = 1.0 + 2.0 * band
    noise = 0.01 + 0.05 * band / max(1, n_bands - 1)
    direction = rng.normal(size=(x.shape[1], 5)) / np.sqrt(x.shape[1])
    phase = rng.uniform(0, 2 * np.pi, size=5)
    y = 0.5 + 0.35 * np.sin(freq * np.pi * (x @ direction) + phase)
    return np.clip(y + noise * rng.normal(size=y.shape), 0.0, 1.0)


def synthetic_data(
    n: int = 40_000,
    n_regions: int | Iterable[int] = 5,
    seed: int = 0,
    unlearnable: tuple[int, ...] = (),
    n_bands: int = 5,
) -> ExplorationData:
    """``n`` interactions; label arrays for every method and every count in ``n_regions``."""
    rng = stream(seed, "synthetic")
    x = rng.uniform(size=(n, 13)).astype(np.float32)
    x[:, 8:10] = rng.uniform(size=(n, 2))  # (r_path, phi_path), scaled
    x[:, 10:] = np.eye(3, dtype=np.float32)[rng.integers(3, size=n)]  # aperture one-hot
    band = np.minimum((x[:, 0] * n_bands).astype(np.int64), n_bands - 1)
    y = np.empty((n, 5))
    for m in range(n_bands):
        rows = band == m
        if m in unlearnable:
            y[rows] = rng.uniform(size=(int(rows.sum()), 5))
        else:
            y[rows] = _band_effect(x[rows], m, n_bands, rng)
    counts = [n_regions] if isinstance(n_regions, int) else list(n_regions)
    labels: dict[str, np.ndarray] = {}
    for k in counts:

        def cut(v: np.ndarray, k: int = k) -> np.ndarray:
            ranks = np.argsort(np.argsort(v, kind="stable"), kind="stable")
            return np.asarray(ranks * k // len(v), dtype=np.int64)

        labels[labels_key("latent", k)] = np.minimum((x[:, 0] * k).astype(np.int64), k - 1)
        labels[labels_key("effect", k)] = cut(y[:, 0])
        labels[labels_key("state", k)] = cut(x[:, 1])
        labels[labels_key("action", k)] = cut(x[:, 8])
        labels[labels_key("random", k)] = rng.integers(k, size=n).astype(np.int64)
    return ExplorationData(x, y.astype(np.float32), EFFECT_MIN.copy(), EFFECT_MAX.copy(), labels)


def write_synthetic_inputs(
    path: Path, n: int = 40_000, region_counts: Iterable[int] = range(2, 8), seed: int = 0
) -> Path:
    """Write an ``exploration_inputs.npz`` with the arrays and label keys of ``latentim fit``'s."""
    data = synthetic_data(n=n, n_regions=list(region_counts), seed=seed)
    arrays = {
        "state": data.x[:, :8],
        "action": data.x[:, 8:],
        "effect": data.y,
        "effect_min": data.effect_min,
        "effect_max": data.effect_max,
        "index": np.arange(n, dtype=np.int64),
        "object_type": (np.arange(n) % 3).astype(np.int8),
        **data.labels,
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path
