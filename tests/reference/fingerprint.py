"""A fingerprint of everything ``latentim demo`` computes: one SHA-256 per result.

The restructuring promise is "same seed, same bytes": the data store's content hash, the
models' region labels, every Parquet record and every number of the report's tables. The
fingerprint hashes what the numbers are, not how a file happens to be laid out: a
Parquet table is hashed as its values (``to_csv`` with round-trip floats), so that a
change of writer metadata alone does not count, while any changed number does.

Regenerate the stored reference (a deliberate step, e.g. after a lock update):

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 latentim demo --out /tmp/demo -j 2 -q
    python -m tests.reference.fingerprint /tmp/demo > tests/reference/demo_fingerprint.json
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import zarr

# Values that are not results: which kernel ran, and where the files were.
UNSTABLE_COLUMNS = {"kernel"}


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _table(path: Path) -> str:
    df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    df = df.drop(columns=[c for c in df.columns if c in UNSTABLE_COLUMNS])
    return _sha(df.to_csv(index=False, float_format="%.17g").encode())


def _arrays(path: Path) -> dict[str, str]:
    with np.load(path, allow_pickle=False) as npz:
        return {
            f"{name} {npz[name].dtype} {npz[name].shape}": _sha(
                np.ascontiguousarray(npz[name]).tobytes()
            )
            for name in sorted(npz.files)
        }


def models_fingerprint(models: Path) -> dict[str, str]:
    """``{result: sha256}`` of a models folder: every array of its npz files, its tables."""
    out: dict[str, str] = {}
    for name in (
        "exploration_inputs.npz",
        "gmms.npz",
        "scaling.npz",
        "state_codes.npz",
        "routing.npz",
    ):
        for key, digest in _arrays(Path(models) / name).items():
            out[f"{name}:{key}"] = digest
    for name in ("regions.parquet", "elbow.csv", "routing.csv", "predictability.csv"):
        out[name] = _table(Path(models) / name)
    return out


def fingerprint(demo_out: Path) -> dict[str, str]:
    """``{result: sha256}`` for the demo folder ``demo_out`` (``latentim demo --out``)."""
    demo_out = Path(demo_out)
    out: dict[str, str] = {}
    store = zarr.open_group(str(demo_out / "data.zarr"), mode="r")
    out["data.zarr content_hash"] = str(store.attrs["content_hash"])
    for key, digest in models_fingerprint(demo_out / "models").items():
        out[f"models/{key}"] = digest
    for grid in sorted(p for p in (demo_out / "experiments").iterdir() if p.is_dir()):
        for table in sorted(grid.glob("*.parquet")):
            out[f"experiments/{grid.name}/{table.name}"] = _table(table)
    iac = demo_out / "iac"
    for run in sorted((iac / "runs").glob("*.json")):
        out[f"iac/runs/{run.name}"] = _sha(
            json.dumps(json.loads(run.read_text())["run"], sort_keys=True).encode()
        )
    out["iac/test_errors.csv"] = _table(iac / "test_errors.csv")
    for table in sorted((demo_out / "report" / "tables").glob("*.csv")):
        out[f"report/tables/{table.name}"] = _table(table)
    return out


if __name__ == "__main__":
    json.dump(fingerprint(Path(sys.argv[1])), sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")
