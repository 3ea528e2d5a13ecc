"""Synthetic experiment folders in the exploration engine's format, with planted answers.

Planted so that the analysis has known answers to find:
* weighted MSE decays to a method-specific floor, latent < effect < state < action < random;
* in LatentIM runs each region's LP is a bump peaking at a region-specific step, in the
  thesis's order l_pinch (R3), l_power (R4), n_pinch (R1), n_push (R5), n_power (R2);
* strategies: IME's dy / dphi errors are below FC's, both far below SGS's.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

LATENT_LABELS = ["n_pinch", "n_power", "l_pinch", "l_power", "n_push"]
# Step of each latent region's LP peak (region index -> step), planted order R3, R4, R1, R5, R2.
LATENT_PEAKS = {2: 15.0, 3: 35.0, 0: 60.0, 4: 80.0, 1: 100.0}
FLOORS = {"latent": 0.0068, "effect": 0.0091, "state": 0.0094, "action": 0.0105, "random": 0.0118}
STRATEGY_ERRORS = {"ime": (4.28, 8.06), "fc": (4.44, 8.33), "sgs": (17.99, 8.79)}
REGION_SIZES = np.array([900, 1100, 700, 800, 1000])


def _lp_curves(rng: np.random.Generator, method: str, k: int, steps: int) -> np.ndarray:
    t = np.arange(steps, dtype=float)
    lp = np.empty((k, steps))
    for r in range(k):
        if method == "latent" and k == 5:
            peak = LATENT_PEAKS[r] + rng.normal(0, 3)
            height = 0.004
        else:
            peak = rng.uniform(0, steps)
            height = 0.0015
        lp[r] = height * np.exp(-0.5 * ((t - peak) / 12.0) ** 2)
    return lp + rng.normal(0, 0.0004, lp.shape)


def write_experiment(
    root: Path,
    grid: str,
    n_runs: int = 8,
    steps: int = 121,
    seed: int = 0,
    with_grid_column: bool = True,
    region_counts: tuple[int, ...] = (2, 5),
) -> Path:
    """Write one synthetic experiment folder for ``grid`` under ``root``; return it."""
    rng = np.random.default_rng(seed)
    conditions: list[dict] = []
    if grid == "fig8_2":
        conditions = [{"method": m} for m in FLOORS]
    elif grid == "table8_1":
        conditions = [
            {"method": m, "epsilon": e}
            for e in (0.0, 0.5, 0.7, 1.0)
            for m in ("latent", "effect", "random")
        ]
    elif grid == "table8_2":
        conditions = [
            {"method": m, "n_regions": k}
            for k in region_counts
            for m in ("latent", "effect", "random")
        ]
    elif grid == "strategies":
        conditions = [
            {"method": "latent", "strategy": s, "sgs_region": (i % 5) if s == "sgs" else -1}
            for s in ("ime", "fc", "sgs")
            for i in range(1)
        ]
    runs, step_rows, probe_rows = [], [], []
    run_id = 0
    probe_steps = sorted({*range(0, steps, 10), steps - 1})
    for cond in conditions:
        for i in range(n_runs):
            method = cond["method"]
            k = cond.get("n_regions", 5)
            strategy = cond.get("strategy", "ime")
            sgs_region = cond.get("sgs_region", -1)
            if strategy == "sgs":
                sgs_region = i % k
            runs.append(
                dict(
                    run_id=run_id,
                    grid=grid,
                    method=method,
                    strategy=strategy,
                    epsilon=cond.get("epsilon", 0.3),
                    n_regions=k,
                    seed=1000 + i,
                    sgs_region=sgs_region,
                    theta=16,
                    K=128,
                    kappa=16,
                    steps=steps,
                )
            )
            floor = FLOORS[method] * (1.0 + 0.04 * abs(k - 5))
            if strategy == "sgs":
                floor *= 1.3
            sizes = REGION_SIZES[:k] if k <= len(REGION_SIZES) else np.full(k, 900)
            lp = _lp_curves(rng, method, k, steps)
            t_all = np.arange(-8, steps)
            chosen = rng.integers(k, size=t_all.size)
            lp_full = np.vstack([np.full((8, k), np.nan), lp.T])  # [step, region]
            step_rows.append(
                pd.DataFrame(
                    {
                        "run_id": run_id,
                        "step": np.repeat(t_all, k),
                        "phase": np.repeat(np.where(t_all < 0, "bootstrap", "explore"), k),
                        "region": np.tile(np.arange(k), t_all.size),
                        "chosen": (np.arange(k)[None, :] == chosen[:, None]).ravel(),
                        "error": rng.uniform(0.01, 0.02, t_all.size * k),
                        "lp": lp_full.ravel(),
                    }
                )
            )
            dy, dphi = STRATEGY_ERRORS.get(strategy, (5.0, 9.0))
            for t in probe_steps:
                decay = np.exp(-t / 40.0)
                for r in range(k):
                    mse = floor * (1 + 1.5 * decay) * (1 + rng.normal(0, 0.02))
                    probe_rows.append(
                        (
                            run_id,
                            t,
                            r,
                            int(sizes[r]),
                            mse,
                            3.0 + decay,
                            dy * (1 + 0.5 * decay) * (1 + rng.normal(0, 0.02)),
                            1.0,
                            dphi * (1 + 0.5 * decay) * (1 + rng.normal(0, 0.02)),
                        )
                    )
            run_id += 1
    folder = root / grid
    folder.mkdir(parents=True, exist_ok=True)
    runs_df = pd.DataFrame(runs)
    if not with_grid_column:
        runs_df = runs_df.drop(columns="grid")
    runs_df.to_parquet(folder / "runs.parquet")
    pd.concat(step_rows, ignore_index=True).to_parquet(folder / "steps.parquet")
    pd.DataFrame(
        probe_rows,
        columns=[
            "run_id",
            "step",
            "region",
            "n_points",
            "mse",
            "mae_dx_cm",
            "mae_dy_cm",
            "mae_dz_cm",
            "mae_dphi_deg",
        ],
    ).to_parquet(folder / "probes.parquet")
    region_rows = []
    for method in FLOORS:
        for k in sorted({c.get("n_regions", 5) for c in conditions}):
            for r in range(k):
                label = LATENT_LABELS[r] if (method == "latent" and k == 5) else f"{method}{r}"
                region_rows.append(
                    dict(
                        method=method,
                        n_regions=k,
                        region=r,
                        n_points=900,
                        label=label,
                        share_closed=0.2,
                        share_half_open=0.4,
                        share_open=0.4,
                        share_cup=0.3,
                        share_cylinder=0.3,
                        share_sphere=0.4,
                        share_lifted=0.5,
                        dphi_std_deg=12.0,
                    )
                )
    pd.DataFrame(region_rows).to_parquet(folder / "regions.parquet")
    (folder / "experiment.yaml").write_text(yaml.safe_dump({"grid": grid, "seed": seed}))
    return folder


@pytest.fixture
def make_experiment(tmp_path: Path) -> Callable[..., Path]:
    """Factory: ``make_experiment("fig8_2", n_runs=8)`` -> folder path."""

    def make(grid: str, **kwargs) -> Path:
        return write_experiment(tmp_path / "exp", grid, **kwargs)

    return make


@pytest.fixture(scope="session")
def all_grids(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """One folder per grid (written once per test session)."""
    root = tmp_path_factory.mktemp("grids")
    return [
        write_experiment(root, g, seed=i)
        for i, g in enumerate(("fig8_2", "table8_1", "table8_2", "strategies"))
    ]


@pytest.fixture(scope="session")
def demo_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The report on demo-sized folders (``demo`` config sizes and headers) and a small
    Chapter 5 folder (two seeds per method, so Fig. 5.2 has four trees), built once."""
    from latentim.config import load_config_dict
    from latentim.iac.experiment import compare_methods
    from latentim.report import build_report

    from .demo_sized import write_demo_sized

    root = tmp_path_factory.mktemp("demo_sized")
    iac = root / "iac"
    tiny = {"n_iterations": 160, "split_threshold": 80, "training_sizes": [80, 160],
            "n_test_sets": 2, "test_set_size": 100}  # fmt: skip
    compare_methods(load_config_dict({"iac": tiny}), n_seeds=2, out_dir=iac, progress=False)
    return build_report(write_demo_sized(root / "exp"), root / "report", iac_dir=iac)
