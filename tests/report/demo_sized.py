"""Synthetic experiment folders the size ``latentim demo`` makes, with the real header.

The records come from :func:`conftest.write_experiment` (planted answers); the grid
sizes (runs per cell, region counts, steps) and ``experiment.yaml`` are those of the
bundled ``demo`` config, as ``latentim explore`` writes them, so that the report's
provenance header reads what a demo run gives.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import yaml

from latentim.config import load_config
from latentim.exploration.runner import Grid

from .conftest import write_experiment

GRIDS = ("fig8_2", "table8_1", "table8_2", "strategies")


def write_demo_sized(root: Path, config: str = "demo") -> list[Path]:
    """One folder per Chapter 8 grid under ``root``, sized as ``config`` says."""
    cfg = load_config(config)
    folders = []
    for i, name in enumerate(GRIDS):
        grid = Grid.named(cfg, name)
        folder = write_experiment(
            root,
            name,
            n_runs=grid.runs,
            steps=cfg.exploration.steps,
            seed=i,
            region_counts=tuple(grid.region_counts or (cfg.exploration.n_regions,)),
        )
        header = {
            "grid": grid.to_dict(),
            "n_runs": len(pd.read_parquet(folder / "runs.parquet")),
            "inputs": {"path": str(root / "models" / "exploration_inputs.npz"), "sha256": "0" * 64},
            "config": cfg.model_dump(mode="json"),
        }
        (folder / "experiment.yaml").write_text(yaml.safe_dump(header, sort_keys=False))
        folders.append(folder)
    return folders
