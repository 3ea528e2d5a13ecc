"""Counter-based random streams: one independent generator per (run seed, purpose, counters).

The reference loop and the lockstep engine never share a generator whose state depends
on the order of calls; each draw is keyed by what it is for, so both produce the same
numbers whatever order they visit runs and regions in.

>>> a = stream(7, "shuffle", 3, 1).permutation(5)
>>> b = stream(7, "shuffle", 3, 1).permutation(5)
>>> bool((a == b).all())
True
"""

from __future__ import annotations

import zlib

import numpy as np

# Fixed ids: renaming a purpose must not change the numbers of stored experiments.
PURPOSES: dict[str, int] = {
    "init": 1,  # (region): forward-model weights
    "sample": 2,  # (region, pass): order in which a region's points are taken
    "shuffle": 3,  # (global step, region): minibatch order of every epoch of that step
    "select": 4,  # (global step): the strategy's draws (epsilon, random region, ties)
    "sgs": 5,  # (): the region an SGS run explores
    "run": 6,  # (grid id, run id): the seed of a run
    "synthetic": 7,  # (): synthetic test data
}


def stream(seed: int, purpose: str, *counters: int) -> np.random.Generator:
    """The generator for one purpose and counter tuple; counters must be >= 0."""
    if purpose not in PURPOSES:
        raise ValueError(f"unknown stream purpose {purpose!r}; known: {sorted(PURPOSES)}")
    if seed < 0 or any(c < 0 for c in counters):
        raise ValueError(f"stream keys must be >= 0, got seed={seed}, counters={counters}")
    return np.random.default_rng([int(seed), PURPOSES[purpose], *(int(c) for c in counters)])


def run_seed(root_seed: int, grid: str, run_id: int) -> int:
    """The seed of run ``run_id`` of grid ``grid``: independent across runs and grids."""
    grid_id = zlib.crc32(grid.encode())
    return int(stream(root_seed, "run", grid_id, run_id).integers(0, 2**62))
