"""Reading ``exploration_inputs.npz`` (the edge): validated, with one-line errors."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from latentim.contract import EXPERIMENT_FILE, INPUTS_FILE, REGIONS_FILE, ROUTING_FILE
from latentim.errors import DataError
from latentim.exploration.data_model import ExplorationData

REQUIRED = ("state", "action", "effect", "effect_min", "effect_max")


def inputs_file(path: Path) -> Path:
    """``MODELS`` folder or the npz itself -> the npz path (DataError if missing)."""
    path = Path(path)
    file = path / INPUTS_FILE if path.is_dir() else path
    if not file.is_file():
        raise DataError(f"{file}: exploration inputs not found; {_where_inputs_are(path)}")
    return file


def _where_inputs_are(path: Path) -> str:
    """The hint for a ``--inputs`` that is no models folder: what it is, what to give."""
    if (path / "zarr.json").is_file():  # a data set: fit it, never into it
        return (
            f"{path} is a data set (`latentim collect`); fit it first, `latentim fit --data "
            f"{path} --out MODELS`, and explore with --inputs MODELS"
        )
    if (path / "models").is_dir() and (path / "config.yaml").is_file():
        return f"{path} is a `latentim demo`/`reproduce` folder: give --inputs {path / 'models'}"
    if (path / EXPERIMENT_FILE).is_file():
        return (
            f"{path} is an experiment folder (`latentim explore`); --inputs takes the models "
            f"folder it was explored from (its {EXPERIMENT_FILE} names it)"
        )
    return f"`latentim fit --data DATA --out {path}` writes them"


def check_regions_file(file: Path) -> None:
    """The models folder's ``regions.parquet`` (copied into every experiment, it names the
    regions): readable if there; present if the folder's record says fit wrote it."""
    regions = file.parent / REGIONS_FILE
    if not regions.exists():
        from latentim.outputs import RECORD_NAME, OwnedFiles

        if (file.parent / RECORD_NAME).is_file() and REGIONS_FILE in OwnedFiles(
            file.parent, "fit"
        ).files:
            raise DataError(f"{regions}: missing; refit the models to rewrite it")
        return
    try:
        import pyarrow.parquet as pq

        columns = set(pq.read_schema(regions).names)
        pq.read_table(regions)
    except Exception as err:  # pyarrow raises several types for a damaged file
        raise DataError(
            f"{regions}: cannot be read ({type(err).__name__}); refit the models to rewrite it"
        ) from None
    missing = {"method", "n_regions"} - columns  # what an experiment copies by
    if missing:
        raise DataError(f"{regions}: column(s) {', '.join(sorted(missing))} missing")


def _read_npz(file: Path) -> dict[str, np.ndarray]:
    """Every array of a models-folder npz; DataError naming the file if it cannot be read."""
    try:
        with np.load(file, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise DataError(
            f"{file}: cannot be read ({err.__class__.__name__}: {err}); "
            "refit the models to rewrite it"
        ) from None


def load_inputs(path: Path) -> ExplorationData:
    """Load and check the arrays; labels stay keyed ``labels_<method>_k<K>``."""
    file = inputs_file(path)
    check_regions_file(file)
    arrays = _read_npz(file)
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise DataError(f"{file}: missing array(s) {', '.join(missing)}")
    state, action = arrays["state"], arrays["action"]
    if state.ndim != 2 or state.shape[1] != 8 or action.shape != (len(state), 5):
        raise DataError(
            f"{file}: state {state.shape} / action {action.shape} must be [N, 8] / [N, 5]"
        )
    labels = {k: v for k, v in arrays.items() if k.startswith("labels_")}
    for key, lab in labels.items():
        if lab.shape != (len(state),):
            raise DataError(f"{file}: {key} has shape {lab.shape}, expected [{len(state)}]")
    routed = load_routing(file.parent, labels, len(state))
    try:
        return ExplorationData(
            x=np.concatenate([state, action], axis=1),
            y=arrays["effect"],
            effect_min=arrays["effect_min"],
            effect_max=arrays["effect_max"],
            labels=labels,
            routed=routed,
        )
    except DataError as err:
        raise DataError(f"{file}: {err}") from None


def load_routing(folder: Path, labels: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """The (S, A)-routed labels of the models folder's ``routing.npz``, keyed like the
    labels (``labels_<method>_k<K>``); empty when the folder has none (an older fit)."""
    file = folder / ROUTING_FILE
    if not file.is_file():
        return {}
    arrays = _read_npz(file)
    routed = {}
    for key in labels:
        name = "routed_" + key.removeprefix("labels_")
        if name in arrays:
            if arrays[name].shape != (n,) or not np.issubdtype(arrays[name].dtype, np.integer):
                raise DataError(f"{file}: {name} has shape {arrays[name].shape}, expected [{n}]")
            routed[key] = arrays[name]
    return routed
