"""What a rerun may skip: a stage whose output is complete and made from the same inputs.

The fit stage writes its folder in one piece (``fit.stage.fit_all``), so
it cannot resume halfway; but a rerun of ``demo`` or ``reproduce`` after a kill during
explore must not refit: a refit rewrites ``exploration_inputs.npz`` (its zip entries
carry the time), so the experiment folder would no longer match its inputs. The models
folder's record (``latentim.outputs``) keeps what it was fitted from: the seed, the
``representation`` section and the data set's content hash.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from latentim.config import LatentIMConfig, comparable_config
from latentim.contract import MANIFEST_FILE
from latentim.outputs import RECORD_NAME, OwnedFiles


def data_identity(data: str | Path) -> str:
    """The content hash of a store (cached when complete), or the sha256 of an ``.npz``."""
    from latentim.outputs import file_sha256

    path = Path(data)
    if path.is_file():
        return f"sha256:{file_sha256(path)}"
    from latentim.data.store import dataset_hash

    return f"content:{dataset_hash(path)}"


def fit_inputs(config: LatentIMConfig, data: str | Path) -> dict[str, Any]:
    """What decides a models folder: seed, representation section, data content."""
    return {
        "seed": config.seed,
        "representation": comparable_config(config.representation.model_dump(mode="json")),
        "data": data_identity(data),
    }


def fit_is_current(models: str | Path, config: LatentIMConfig, data: str | Path) -> bool:
    """True if ``models`` is a whole models folder fitted from this config and data."""
    models = Path(models)
    if not (models / RECORD_NAME).is_file() or not (models / MANIFEST_FILE).is_file():
        return False
    owned = OwnedFiles(models, "fit")
    if MANIFEST_FILE not in owned.files or not owned.all_ours():
        return False
    return owned.inputs == fit_inputs(config, data)
