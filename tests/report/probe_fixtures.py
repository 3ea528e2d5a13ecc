"""Synthetic probe decompositions (``probe_decomposition.parquet``) with planted answers.

Per method a planted last-step weighted MSE under each probe (``PLANTED``): EffectIM is
best under the thesis probe and below the (S, A) bound (0.02), but worst routed by (S, A),
where StateIM is best. Regions differ in size and in error (a region factor whose
size-weighted mean is 1; the routed probe's counts differ from the regions' own), so only a
correct weighting finds the planted numbers. sin and
cos carry 90 % of every error. probes.parquet's ``mse`` is rewritten to the mean of the
channels, as the engine records it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from latentim.data.predictability import CHANNELS

from .conftest import write_experiment

BOUND = 0.02
# method -> (thesis, routed, unseen, floor), the last step's weighted MSE
PLANTED = {
    "latent": (0.0210, 0.0260, 0.0230, 0.0400),
    "effect": (0.0100, 0.0400, 0.0130, 0.0300),
    "state": (0.0230, 0.0220, 0.0240, 0.0410),
    "action": (0.0250, 0.0240, 0.0260, 0.0420),
    "random": (0.0280, 0.0300, 0.0290, 0.0450),
}
# a channel's share of the five channels' sum: sin and cos 45 % each
SHARES = {"dx": 0.1 / 3, "dy": 0.1 / 3, "dz": 0.1 / 3, "sin": 0.45, "cos": 0.45}


def _channels(total: float) -> dict[str, float]:
    """Per-channel MSE whose mean over the five channels is ``total``."""
    return {c: len(CHANNELS) * total * SHARES[c] for c in CHANNELS}


def _region_factors(sizes: np.ndarray) -> np.ndarray:
    """Per-region factors, size-weighted mean exactly 1, far from 1 one by one."""
    raw = np.linspace(0.5, 1.5, sizes.size)
    return raw / (sizes * raw).sum() * sizes.sum()


def add_decomposition(folder: Path, planted: dict = PLANTED, decay: float = 0.5) -> None:
    """Write ``folder/probe_decomposition.parquet`` and rewrite probes.parquet's mse to
    match: at probe step t each value is planted · (1 + decay · exp(-t / 40)) · (1 + run
    noise), so the last step is near the planted number."""
    runs = pd.read_parquet(folder / "runs.parquet")
    probes = pd.read_parquet(folder / "probes.parquet")
    rng = np.random.default_rng(7)
    noise = {int(r): 1 + rng.normal(0, 0.01) for r in runs["run_id"]}
    method = dict(zip(runs["run_id"], runs["method"], strict=True))
    rows = []
    mse = np.empty(len(probes))
    for (run_id, step), grp in probes.groupby(["run_id", "step"], sort=False):
        sizes = grp["n_points"].to_numpy(dtype=float)
        factors = _region_factors(sizes)
        routed_sizes = sizes[::-1]  # the classifier sends other counts to each region
        routed_factors = _region_factors(routed_sizes)
        level = (1 + decay * np.exp(-float(step) / 40.0)) * noise[int(run_id)]
        thesis, routed, unseen, floor = (v * level for v in planted[method[int(run_id)]])
        floor = planted[method[int(run_id)]][3]  # constant over steps and runs
        for i, (idx, region, n) in enumerate(zip(grp.index, grp["region"], sizes, strict=True)):
            f = factors[i]
            rf = routed_factors[i]
            ch, rch, fch = _channels(thesis * f), _channels(routed * rf), _channels(floor * f)
            mse[probes.index.get_loc(idx)] = thesis * f
            n_unseen = int(n) // 2 if i > 0 else 0  # region 0: every point trained on
            rows.append(
                dict(
                    run_id=int(run_id), step=int(step), region=int(region), n_points=int(n),
                    **{f"mse_{c}": v for c, v in ch.items()},
                    n_unseen=n_unseen,
                    unseen_mse=unseen if n_unseen else np.nan,
                    routed_n_points=int(routed_sizes[i]),
                    routed_mse=routed * rf,
                    **{f"routed_mse_{c}": v for c, v in rch.items()},
                    floor_mse=floor * f,
                    **{f"floor_mse_{c}": v for c, v in fch.items()},
                )
            )  # fmt: skip
    probes["mse"] = mse
    probes.to_parquet(folder / "probes.parquet")
    pd.DataFrame(rows).to_parquet(folder / "probe_decomposition.parquet")


def write_models(folder: Path, bound: float = BOUND, world: dict | None = None) -> Path:
    """A models folder with ``predictability.csv`` (bound per channel and mean),
    ``routing.csv`` and, with ``world``, a ``config.yaml``."""
    folder.mkdir(parents=True, exist_ok=True)
    per = _channels(bound)
    rows = [dict(group="all", channel=c, n=1000, variance=per[c] * 1.05, constant_mse=per[c] *
                 1.05, model_mse=per[c], bound=per[c], ratio=1 / 1.05, best="model")
            for c in CHANNELS]  # fmt: skip
    rows.append(dict(group="all", channel="mean", n=1000, variance=bound * 1.05,
                     constant_mse=bound * 1.05, model_mse=bound, bound=bound, ratio=1 / 1.05,
                     best="model"))  # fmt: skip
    rows.append(dict(group="cup open", channel="mean", n=100, variance=0.9, constant_mse=0.9,
                     model_mse=0.5, bound=0.5, ratio=0.55, best="model"))  # fmt: skip
    pd.DataFrame(rows).to_csv(folder / "predictability.csv", index=False)
    pd.DataFrame(
        dict(key=["latent_k5", "effect_k5"], folds=5, classifier="kNN", accuracy=[0.62, 0.41])
    ).to_csv(folder / "routing.csv", index=False)
    if world is not None:
        (folder / "config.yaml").write_text(yaml.safe_dump(world))
    return folder


def point_at_models(folder: Path, models: Path) -> None:
    """Record ``models`` as the inputs the folder's runs explored (experiment.yaml)."""
    header = yaml.safe_load((folder / "experiment.yaml").read_text()) or {}
    header["inputs"] = {"path": str(models / "exploration_inputs.npz"), "sha256": "0" * 64}
    (folder / "experiment.yaml").write_text(yaml.safe_dump(header))


def probed_fig8_2(root: Path, n_runs: int = 4, steps: int = 41) -> tuple[Path, Path]:
    """A Fig. 8.2 folder with its decomposition and a models folder beside it."""
    folder = write_experiment(root / "exp", "fig8_2", n_runs=n_runs, steps=steps)
    add_decomposition(folder)
    models = write_models(root / "models")
    point_at_models(folder, models)
    return folder, models
