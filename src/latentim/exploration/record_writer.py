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
    PROBE_COLUMNS,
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


def write_shard(results: Sequence[RunRecord], folder: Path, kernel: str | None = None) -> None:
    """Write one shard's three tables; the ``done`` marker is written last, atomically.

    ``kernel`` names the training kernel that made the results (runs.parquet's ``kernel``).
    """
    folder.mkdir(parents=True, exist_ok=True)
    runs_frame(results, kernel).to_parquet(folder / RUNS_FILE, index=False)
    steps_frame(results).to_parquet(folder / STEPS_FILE, index=False)
    probes_frame(results).to_parquet(folder / PROBES_FILE, index=False)
    tmp = folder / "done.tmp"
    tmp.write_text(",".join(str(r.spec.run_id) for r in results) + "\n")
    tmp.replace(folder / "done")


def shard_done(folder: Path, run_ids: Sequence[int] | None = None) -> bool:
    """True if the shard's tables are all there, readable, and hold exactly its runs.

    A shard damaged since (a truncated Parquet, a deleted table) or written with another
    ``exploration.shard_runs`` (other run ids) is not done: it is run again, and every
    run gives the same bytes from its seed.
    """
    try:
        listed = [int(v) for v in (folder / "done").read_text().split(",") if v.strip()]
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    if run_ids is not None and sorted(listed) != sorted(int(r) for r in run_ids):
        return False
    for table in TABLES:
        try:
            ids = pd.read_parquet(folder / table, columns=["run_id"])["run_id"]
        except Exception:  # pyarrow raises several types for a damaged file
            return False
        if set(ids.tolist()) != set(listed) or (table == RUNS_FILE and len(ids) != len(listed)):
            return False
    return True


def merge_shards(shard_folders: Sequence[Path], out_dir: Path) -> None:
    """Concatenate the shards' tables into ``out_dir/{runs,steps,probes}.parquet``."""
    for table in TABLES:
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
