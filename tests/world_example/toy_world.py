"""A toy world for latentim's collector: a block on a table, pushed, and no MuJoCo.

``python toy_world.py OUT`` collects a data set of 9 interactions from it into the Zarr
store OUT, and prints how many rows the store holds and how far the block moved on average.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from latentim.config import load_config
from latentim.config.tabletop import TableTopConfig
from latentim.data.collect import collect
from latentim.data.store import InteractionStore
from latentim.envs.world import WorldRow


class ToyWorld:
    """Interaction ``index`` pushes the block along ``phi``, 3, 7 or 10 cm by the hand's
    aperture; the depth image shows the block before the push."""

    def __init__(self, cfg: TableTopConfig) -> None:
        self.image_size = cfg.camera.image_size  # the store checks it against the config
        self.n_objects = len(cfg.objects)

    def interact(self, seed: int, index: int) -> WorldRow:
        rng = np.random.default_rng([seed, index])  # (seed, index) alone decide the row
        r, phi = rng.uniform(0.26, 0.31), rng.uniform(0, 2 * np.pi)  # the checked ranges
        # every block of 9 indices holds each (object, aperture) once, as the table-top's
        combination = index % (3 * self.n_objects)
        object_type, aperture = divmod(combination, 3)
        depth = np.full((self.image_size, self.image_size), 1.0, np.float32)
        side = self.image_size // 4
        depth[side : 2 * side, side : 2 * side] = 0.95  # the block, 5 cm high
        moved = 0.1 * (aperture + 1) / 3
        return WorldRow(
            depth=depth,
            object_type=object_type,
            object_params=np.array([0.03, 0.05, 0.0], np.float32),  # radius, height, yaw
            action=np.array([r, phi, *np.eye(3)[aperture]], np.float32),
            effect=np.array([moved * np.cos(phi), moved * np.sin(phi), 0, 0, 1], np.float32),
            flags=0,
        )

    def drain_warnings(self) -> list[str]:
        return []  # nothing is simulated, so nothing warns


if __name__ == "__main__":
    config = load_config("demo")
    config.tabletop.collection.n_per_combination = 1  # 9 interactions
    store = collect(config, Path(sys.argv[1]), n_jobs=1, progress=False, world=ToyWorld)
    rows = InteractionStore.open(store).interactions()
    moved = np.linalg.norm(rows.effect[:, :2], axis=1).mean()
    print(f"{len(rows)} interactions, the block moved {100 * moved:.1f} cm on average")
