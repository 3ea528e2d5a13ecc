"""Experiment records (the edge): RunRecords -> the Parquet tables of an experiment folder.

The writing side of the experiment folder described in :mod:`latentim.contract`;
:mod:`latentim.report.records` is the reading side. ``runs.parquet`` one row per
run, ``steps.parquet`` one row per (run, step, region), ``probes.parquet`` one row per
(run, probe step, region), their columns those of the contract. Shards are written to
``EXP/shards/shard_XXXX/`` and concatenated at the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from latentim.contract import (
    EFFECT_CHANNELS,
    PROBE_COLUMNS,
    PROBE_DECOMPOSITION_COLUMNS,
    PROBE_DECOMPOSITION_FILE,
    PROBE_METRICS,
    PROBES_FILE,
    RUN_COLUMNS,
    RUNS_FILE,
    STEP_COLUMNS,
    STEPS_FILE,
)
from latentim.errors import DataError
from latentim.exploration.data_model import RunRecord

TABLES: tuple[str, ...] = (RUNS_FILE, STEPS_FILE, PROBES_FILE)  # what a shard holds
# ... and, with exploration.decomposed_probes, the probes beside the thesis's
DECOMPOSED_TABLES: tuple[str, ...] = (*TABLES, PROBE_DECOMPOSITION_FILE)


def shard_tables(decomposed: bool) -> tuple[str, ...]:
    """The tables a shard holds (and an experiment folder gets merged)."""
    return DECOMPOSED_TABLES if decomposed else TABLES


def runs_frame(results: Sequence[RunRecord], kernel: str | None = None) -> pd.DataFrame:
    """One row per run; ``kernel`` (the training kernel that made them) as a last column."""
    rows = []
    for r in results:
        row = {k: v for k, v in asdict(r.spec).items() if k in RUN_COLUMNS}
        row["n_exhausted_regions"] = int(r.exhausted.sum())
        row["min_region_points"] = int(r.n_points.min())
        rows.append(row)
    frame = pd.DataFrame(rows, columns=[*RUN_COLUMNS, "n_exhausted_regions", "min_region_points"])
    frame = frame.astype({"run_id": "int64", "seed": "int64", "epsilon": "float64"})
    if kernel is not None:
        frame["kernel"] = kernel
    return frame


def steps_frame(results: Sequence[RunRecord]) -> pd.DataFrame:
    parts = []
    for r in results:
        n_global, k = r.errors.shape
        n_boot = r.spec.n_boot
        step = np.arange(n_global) - n_boot
        chosen = np.zeros((n_global, k), dtype=bool)
        chosen[:n_boot] = True
        rows = np.arange(n_boot, n_global)
        chosen[rows, r.chosen[n_boot:]] = True
        parts.append(
            pd.DataFrame(
                {
                    "run_id": np.full(n_global * k, r.spec.run_id, dtype=np.int64),
                    "step": np.repeat(step, k).astype(np.int64),
                    "phase": np.repeat(np.where(step < 0, "bootstrap", "explore"), k),
                    "region": np.tile(np.arange(k), n_global).astype(np.int64),
                    "chosen": chosen.ravel(),
                    "error": r.errors.ravel(),
                    "lp": r.lp.ravel(),
                    "n_train": r.n_train.ravel().astype(np.int64),
                }
            )
        )
    frame = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=STEP_COLUMNS)
    frame["phase"] = frame["phase"].astype("category")
    return frame


def probes_frame(results: Sequence[RunRecord]) -> pd.DataFrame:
    parts = []
    for r in results:
        n_probe, k, _ = r.probes.shape
        data = {
            "run_id": np.full(n_probe * k, r.spec.run_id, dtype=np.int64),
            "step": np.repeat(r.probe_steps, k).astype(np.int64),
            "region": np.tile(np.arange(k), n_probe).astype(np.int64),
            "n_points": np.tile(r.n_points, n_probe).astype(np.int64),
        }
        for i, name in enumerate(PROBE_METRICS):
            data[name] = r.probes[:, :, i].ravel()
        parts.append(pd.DataFrame(data))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=PROBE_COLUMNS)


def probe_decomposition_frame(results: Sequence[RunRecord]) -> pd.DataFrame:
    """One row per (run, probe step, region): the columns of
    :data:`~latentim.contract.PROBE_DECOMPOSITION_COLUMNS` (decomposition.py)."""
    parts = []
    for r in results:
        d = r.decomposition
        if d is None:
            raise ValueError(f"run {r.spec.run_id}: recorded without the decomposed probes")
        n_probe, k = d.n_unseen.shape
        data: dict[str, np.ndarray] = {
            "run_id": np.full(n_probe * k, r.spec.run_id, dtype=np.int64),
            "step": np.repeat(r.probe_steps, k).astype(np.int64),
            "region": np.tile(np.arange(k), n_probe).astype(np.int64),
            "n_points": np.tile(r.n_points, n_probe).astype(np.int64),
        }
        for c, name in enumerate(EFFECT_CHANNELS):
            data[f"mse_{name}"] = d.channel_mse[:, :, c].ravel()
        data["n_unseen"] = d.n_unseen.ravel().astype(np.int64)
        data["unseen_mse"] = d.unseen_mse.ravel()
        data["routed_n_points"] = np.tile(d.routed_n_points, n_probe).astype(np.int64)
        data["routed_mse"] = d.routed_mse.ravel()
        for c, name in enumerate(EFFECT_CHANNELS):
            data[f"routed_mse_{name}"] = d.routed_channel_mse[:, :, c].ravel()
        data["floor_mse"] = np.tile(d.floor_mse, n_probe)
        for c, name in enumerate(EFFECT_CHANNELS):
            data[f"floor_mse_{name}"] = np.tile(d.floor_channel_mse[:, c], n_probe)
        parts.append(pd.DataFrame(data, columns=list(PROBE_DECOMPOSITION_COLUMNS)))
    if not parts:
        return pd.DataFrame(columns=list(PROBE_DECOMPOSITION_COLUMNS))
    return pd.concat(parts, ignore_index=True)


def write_shard(results: Sequence[RunRecord], folder: Path, kernel: str | None = None) -> None:
    """Write one shard's tables; the ``done`` marker is written last, atomically.

    ``kernel`` names the training kernel that made the results (runs.parquet's ``kernel``).
    Runs recorded with the decomposed probes also get ``probe_decomposition.parquet``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    runs_frame(results, kernel).to_parquet(folder / RUNS_FILE, index=False)
    steps_frame(results).to_parquet(folder / STEPS_FILE, index=False)
    probes_frame(results).to_parquet(folder / PROBES_FILE, index=False)
    if results and all(r.decomposition is not None for r in results):
        probe_decomposition_frame(results).to_parquet(
            folder / PROBE_DECOMPOSITION_FILE, index=False
        )
    tmp = folder / "done.tmp"
    tmp.write_text(",".join(str(r.spec.run_id) for r in results) + "\n")
    tmp.replace(folder / "done")


def shard_done(
    folder: Path, run_ids: Sequence[int] | None = None, decomposed: bool = False
) -> bool:
    """True if the shard's tables are all there, readable, and hold exactly its runs.

    A shard damaged since (a truncated Parquet, a deleted table) or written with another
    ``exploration.shard_runs`` (other run ids) is not done: it is run again, and every
    run gives the same bytes from its seed. With ``decomposed`` (the config's
    ``exploration.decomposed_probes``) a shard without ``probe_decomposition.parquet`` (one
    written before it existed) is not done either.
    """
    try:
        listed = [int(v) for v in (folder / "done").read_text().split(",") if v.strip()]
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    if run_ids is not None and sorted(listed) != sorted(int(r) for r in run_ids):
        return False
    for table in shard_tables(decomposed):
        try:
            ids = pd.read_parquet(folder / table, columns=["run_id"])["run_id"]
        except Exception:  # pyarrow raises several types for a damaged file
            return False
        if set(ids.tolist()) != set(listed) or (table == RUNS_FILE and len(ids) != len(listed)):
            return False
    return True


def merge_shards(shard_folders: Sequence[Path], out_dir: Path, decomposed: bool = False) -> None:
    """Concatenate the shards' tables into ``out_dir/{runs,steps,probes}.parquet`` (and
    ``probe_decomposition.parquet`` with ``decomposed``), each replaced atomically."""
    for table in shard_tables(decomposed):
        frames = [_read_table(f / table) for f in shard_folders]
        frame = pd.concat(frames, ignore_index=True).sort_values(
            ["run_id"] if table == RUNS_FILE else ["run_id", "step", "region"], kind="stable"
        )
        tmp = out_dir / f"{table}.tmp"
        frame.to_parquet(tmp, index=False)
        tmp.replace(out_dir / table)


def _read_table(path: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except Exception as err:  # pyarrow raises several types for a damaged file
        raise DataError(
            f"{path}: cannot be read ({type(err).__name__}); rerun the same command to "
            "recompute that shard"
        ) from None
