"""The models folder on disk: written in one piece, read back, loaded into models.

A models folder holds :data:`~latentim.contract.INPUTS_FILE` and
:data:`~latentim.contract.REGIONS_FILE` (what ``latentim explore`` reads), the fitted models
(autoencoder, VAE, scaling, GMMs), the resolved config, the elbow scan, the figures and, last,
:data:`~latentim.contract.MANIFEST_FILE`, which marks the folder complete.

The fit writes the folder beside its place and moves it in at the end
(:func:`latentim.atomic.staged_folder`), so an interrupted or failed fit leaves an earlier
models folder untouched. :func:`load_fitted`
rebuilds every model; its region formers give the stored labels again.
"""

from __future__ import annotations

import json
import shutil
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
import yaml

from latentim.config import ConfigError, LatentIMConfig, load_config_dict, load_yaml_text
from latentim.contract import (
    AUTOENCODER_FILE,
    CONFIG_FILE,
    ELBOW_FILE,
    FIGURES_DIR,
    GMMS_FILE,
    INPUTS_FILE,
    MANIFEST_FILE,
    PREDICTABILITY_FILE,
    REGION_COLUMNS,
    REGIONS_FILE,
    ROUTING_FILE,
    ROUTING_TABLE,
    SCALING_FILE,
    STATE_CODES_FILE,
    VAE_FILE,
    former_state_prefix,
    labels_key,
    routed_key,
)
from latentim.data.interactions import Interactions
from latentim.envs.tabletop.names import APERTURE_NAMES
from latentim.errors import DataError
from latentim.fit.seeding import derive_seed
from latentim.fit.steps import (
    ElbowScan,
    FittedRegions,
    StateEncoding,
    ValidInteractions,
    former_context,
)
from latentim.regions.base import RegionFormer, RegionSpaces
from latentim.regions.formers import former_labels, former_names, make_former
from latentim.representation.autoencoder import DepthAutoencoder
from latentim.representation.scaling import SAEScaling
from latentim.representation.vae import LatentVAE

FIT_FORMAT_VERSION = 1
RECONSTRUCTIONS_FIGURE = "ae_reconstructions.png"

# ----------------------------------------------------------------------------- writing


def is_models_folder(folder: Path) -> bool:
    """True if ``folder`` holds a complete models folder (its manifest is written last)."""
    return (Path(folder) / MANIFEST_FILE).is_file()


def check_out_dir(out_dir: Path) -> None:
    """Refuse an ``--out`` that is a file, or a non-empty folder that is no models folder."""
    if out_dir.exists():
        if not out_dir.is_dir():
            raise DataError(f"--out {out_dir}: exists and is not a folder")
        if any(out_dir.iterdir()) and not is_models_folder(out_dir):
            raise DataError(
                f"--out {out_dir}: not empty and not a latentim models folder (no"
                f" {MANIFEST_FILE}); refusing to overwrite it (choose a new or empty folder)"
            )


def methods_in_order(config: LatentIMConfig) -> list[str]:
    """The config's region methods in its order (the effect-space variants after them);
    ``latent`` last when the seed study adds it."""
    methods: list[str] = config.representation.regions.fitted_methods()
    return methods + [m for m in ("latent",) if m not in methods]


@dataclass(frozen=True)
class _Rank:
    """Sort keys that keep the config's method order, then the region count."""

    methods: list[str]

    def key(self, method_and_count: tuple[str, int]) -> tuple[int, int]:
        method, k = method_and_count
        return self.methods.index(method), int(k)

    def row(self, row: dict[str, Any]) -> tuple[int, int]:
        return self.methods.index(row["method"]), int(row["n_regions"])


def write_models(
    folder: Path,
    config: LatentIMConfig,
    *,
    encoding: StateEncoding,
    scaling: SAEScaling,
    spaces: RegionSpaces,
    valid: ValidInteractions,
    vae: LatentVAE,
    latent: np.ndarray,
    regions: FittedRegions,
    elbow: ElbowScan,
    figures: bool,
    manifest: dict[str, Any],
    routing: tuple[dict[str, np.ndarray], pd.DataFrame] | None = None,
    predictability: pd.DataFrame | None = None,
) -> None:
    """Write one complete models folder (the contract of ``latentim explore``).

    ``routing``: the routed label arrays and their table (:mod:`latentim.fit.routing`),
    written as :data:`~latentim.contract.ROUTING_FILE` and ``ROUTING_TABLE``;
    ``predictability``: the (S, A) bound, written as ``PREDICTABILITY_FILE``.
    """
    rank = _Rank(methods_in_order(config))
    inputs: dict[str, Any] = {
        "state": spaces.state.astype(np.float32),
        "action": spaces.action.astype(np.float32),
        "effect": spaces.effect.astype(np.float32),
        "effect_min": scaling.effect.minimum.astype(np.float64),
        "effect_max": scaling.effect.maximum.astype(np.float64),
        "index": valid.index,
        "object_type": valid.object_type,
        "aperture": valid.aperture.astype(np.int8),
        "latent": latent.astype(np.float32),
        **{labels_key(*key): regions.labels[key] for key in sorted(regions.labels, key=rank.key)},
    }
    np.savez(folder / INPUTS_FILE, **inputs)
    rows = sorted(regions.rows, key=rank.row)
    pd.DataFrame(rows, columns=list(REGION_COLUMNS)).to_parquet(folder / REGIONS_FILE, index=False)
    elbow.table.to_csv(folder / ELBOW_FILE, index=False)
    if routing is not None:
        routed, routing_table = routing
        order = [routed_key(*key) for key in sorted(regions.labels, key=rank.key)]
        routed_arrays: dict[str, Any] = {name: routed[name] for name in order}
        np.savez(folder / ROUTING_FILE, **routed_arrays)
        routing_table.to_csv(folder / ROUTING_TABLE, index=False)
    if predictability is not None:
        predictability.to_csv(folder / PREDICTABILITY_FILE, index=False)
    torch.save(encoding.ae.state(), folder / AUTOENCODER_FILE)
    np.savez(folder / STATE_CODES_FILE, state=encoding.state, index=valid.index)
    torch.save(vae.state(), folder / VAE_FILE)
    scaling_arrays: dict[str, Any] = scaling.to_arrays()
    np.savez(folder / SCALING_FILE, **scaling_arrays)
    save_former_states(folder / GMMS_FILE, regions.formers)
    (folder / CONFIG_FILE).write_text(yaml.safe_dump(config.model_dump(mode="json")))
    if figures:
        _write_figures(folder / FIGURES_DIR, config, encoding, latent, inputs, elbow)
    write_manifest(folder, manifest)


def _prefix(key: tuple[str, int]) -> str:
    """The start of the npz names of one former's fitted state: ``latent_k5_``."""
    return former_state_prefix(*key)


def _owner(name: str, keys: list[tuple[str, int]]) -> tuple[str, int] | None:
    """The former whose state ``name`` is: the longest prefix it begins with (a method
    name may hold ``_``: ``a_k2_`` is also the start of ``a_k2_b_k3_...``)."""
    owners = [key for key in keys if name.startswith(_prefix(key))]
    return max(owners, key=lambda key: len(_prefix(key)), default=None)


def save_former_states(path: Path, formers: dict[tuple[str, int], RegionFormer]) -> None:
    """Write every former's fitted state (:meth:`RegionFormer.fitted_state`) into one npz.

    The GMMs' keys are those this file always had (``<method>_k<K>_weights``, ...).
    """
    arrays: dict[str, Any] = {}  # Any: numpy's stubs take savez's **kwds for allow_pickle
    keys = list(formers)
    for (method, k), former in formers.items():
        for attr, value in former.fitted_state().items():
            key = _prefix((method, k)) + attr[:-1]  # means_ -> latent_k5_means
            owner = _owner(key, keys)
            if owner != (method, k):
                raise DataError(
                    f"region former {method!r} (k={k}): its fitted attribute {attr!r} would be"
                    f" stored as {key!r}, which reads back as former {owner}'s; rename it"
                )
            arrays[key] = value
    np.savez(path, **arrays)


def load_former_states(
    path: Path, keys: list[tuple[str, int]]
) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    """The fitted state of each (method, k) of ``keys``, as :func:`save_former_states` wrote."""
    states: dict[tuple[str, int], dict[str, np.ndarray]] = {key: {} for key in keys}
    for name, value in _load_npz(path).items():
        owner = _owner(name, keys)
        if owner is not None:
            states[owner][name.removeprefix(_prefix(owner)) + "_"] = value
    return states


def _write_figures(
    fig_dir: Path,
    config: LatentIMConfig,
    encoding: StateEncoding,
    latent: np.ndarray,
    inputs: dict[str, np.ndarray],
    elbow: ElbowScan,
) -> None:
    from latentim.fit import figures as figs  # matplotlib only when figures are drawn

    fig_dir.mkdir()
    rep = config.representation
    k = rep.regions.n_regions
    if not elbow.table.empty:
        figs.plot_elbow(elbow.table, elbow.found, fig_dir / "elbow.png", used=k)
    if labels_key("latent", k) in inputs:
        figs.plot_latent_scatter(
            latent,
            inputs[labels_key("latent", k)],
            fig_dir / "latent_by_region.png",
            title=f"latent space, {k} GMM regions",
            names=[f"R{i + 1}" for i in range(k)],
        )
    figs.plot_latent_scatter(
        latent,
        inputs["aperture"],
        fig_dir / "latent_by_aperture.png",
        title="latent space by aperture",
        names=list(APERTURE_NAMES),
    )
    if encoding.depth is None:
        if encoding.reconstructions_png is not None:
            shutil.copyfile(encoding.reconstructions_png, fig_dir / RECONSTRUCTIONS_FIGURE)
        return
    depth = encoding.depth
    rng = np.random.default_rng(derive_seed(config.seed, "figures.reconstructions"))
    n_fig = min(rep.autoencoder.n_figure_images, len(depth))
    rows = np.sort(rng.choice(len(depth), n_fig, replace=False))
    originals = depth[rows].astype(np.float32)
    figs.plot_reconstructions(
        originals, encoding.ae.reconstruct(originals), fig_dir / RECONSTRUCTIONS_FIGURE
    )


def write_manifest(folder: Path, manifest: dict[str, Any]) -> None:
    """Write the manifest of ``folder`` (last: it marks the folder complete)."""
    (Path(folder) / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1))


# ----------------------------------------------------------------------------- reading


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of a models folder; DataError if it is missing, corrupted or too old."""
    d = Path(folder)
    if not is_models_folder(d):
        raise DataError(f"models folder {d}: {MANIFEST_FILE} is missing; run `latentim fit` first")
    try:
        manifest: dict[str, Any] = json.loads((d / MANIFEST_FILE).read_text())
    except json.JSONDecodeError as err:
        raise DataError(f"models folder {d}: {MANIFEST_FILE} is corrupted ({err.msg})") from None
    if manifest.get("format_version") != FIT_FORMAT_VERSION:
        raise DataError(
            f"models folder {d}: format_version {manifest.get('format_version')!r}, this"
            f" latentim reads {FIT_FORMAT_VERSION}; refit with `latentim fit`"
        )
    return manifest


def read_config(folder: str | Path) -> LatentIMConfig:
    """The resolved config a models folder was fitted with."""
    path = Path(folder) / CONFIG_FILE
    if not path.is_file():
        raise DataError(f"models folder {folder}: {CONFIG_FILE} is missing")
    return load_config_dict(load_yaml_text(path.read_text(), str(path)), str(path))


def read_regions(folder: str | Path) -> pd.DataFrame:
    """The region profiles of a models folder (columns of
    :data:`~latentim.contract.REGION_COLUMNS`); an empty table if there are none."""
    path = Path(folder) / REGIONS_FILE
    return pd.read_parquet(path) if path.is_file() else pd.DataFrame()


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise DataError(f"models folder: {path.name} is missing ({path})")
    try:
        with np.load(path, allow_pickle=False) as z:  # arrays only, never pickles
            return {name: z[name] for name in z.files}
    except (OSError, ValueError, zlib.error) as err:
        raise DataError(f"models folder: {path} is corrupted ({err})") from None


def _load_torch(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise DataError(f"models folder: {path.name} is missing ({path})")
    try:
        return dict(torch.load(path, weights_only=True))
    except Exception as err:  # torch raises many types on a damaged file
        raise DataError(f"models folder: {path} is corrupted ({type(err).__name__})") from None


# ----------------------------------------------------------------------------- reusing an encoder


@dataclass
class ReuseSource:
    """A models folder whose autoencoder and state codes a fit takes instead of training."""

    path: Path
    manifest: dict[str, Any]

    def encoding(self, data_hash: str, valid_index: np.ndarray) -> StateEncoding:
        """The folder's autoencoder and state codes, if they are those of this data set."""
        where = f"--reuse-encoder {self.path}"
        if self.manifest.get("data_hash_sha256") != data_hash:
            raise DataError(
                f"{where}: fitted on another data set (sha256"
                f" {str(self.manifest.get('data_hash_sha256'))[:12]}…, this one"
                f" {data_hash[:12]}…)"
            )
        codes = _load_npz(self.path / STATE_CODES_FILE)
        state, index = codes.get("state"), codes.get("index")
        if state is None or index is None or not np.array_equal(index, valid_index):
            raise DataError(
                f"{where}: {STATE_CODES_FILE} does not hold the codes of this data set's"
                " valid interactions; refit it with `latentim fit`"
            )
        ae = DepthAutoencoder.from_state(_load_torch(self.path / AUTOENCODER_FILE))
        if state.shape != (len(valid_index), ae.net.latent_dim) or state.dtype != np.float32:
            raise DataError(f"{where}: {STATE_CODES_FILE} state has shape {list(state.shape)}")
        summary = {**self.manifest["autoencoder"], "reused_from": str(self.path)}
        png = self.path / FIGURES_DIR / RECONSTRUCTIONS_FIGURE
        return StateEncoding(ae, state, summary, None, png if png.is_file() else None)


def _first_difference(a: Any, b: Any, prefix: str) -> tuple[str, Any, Any] | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            diff = _first_difference(a.get(key), b.get(key), f"{prefix}.{key}")
            if diff is not None:
                return diff
        return None
    return None if a == b else (prefix, a, b)


def reuse_source(path: Path, config: LatentIMConfig) -> ReuseSource:
    """Check that ``path`` holds an encoder this config would have trained; ConfigError if not."""
    where = f"--reuse-encoder {path}"
    if not path.is_dir():
        raise DataError(f"{where}: not a models folder")
    manifest = read_manifest(path)
    theirs = read_config(path)
    if theirs.seed != config.seed:
        raise ConfigError(
            f"{where}: fitted with seed {theirs.seed}, this config has seed {config.seed};"
            " its autoencoder is not the one this config trains"
        )
    diff = _first_difference(
        theirs.representation.autoencoder.model_dump(mode="json"),
        config.representation.autoencoder.model_dump(mode="json"),
        "representation.autoencoder",
    )
    if diff is not None:
        raise ConfigError(
            f"{where}: {diff[0]} is {diff[1]!r} there and {diff[2]!r} here;"
            " its autoencoder is not the one this config trains"
        )
    if not (path / STATE_CODES_FILE).is_file():
        raise DataError(
            f"{where}: {STATE_CODES_FILE} is missing (fitted by an older latentim);"
            " refit it once with `latentim fit`"
        )
    # The autoencoder's convolutions sum in the order of the thread count: another count
    # trains another encoder (a folder from before the setting existed: count unknown).
    threads = manifest.get("fit_threads")
    if threads != config.representation.fit_threads:
        raise ConfigError(
            f"{where}: fitted with fit_threads {threads if threads is not None else 'unknown'},"
            f" this config has representation.fit_threads = {config.representation.fit_threads};"
            " its autoencoder is not the one this config trains"
        )
    return ReuseSource(path, manifest)


# ----------------------------------------------------------------------------- loading


@dataclass
class FittedModels:
    """Everything ``fit_all`` fitted, as loaded back by :func:`load_fitted`."""

    config: LatentIMConfig
    autoencoder: DepthAutoencoder
    scaling: SAEScaling
    vae: LatentVAE
    formers: dict[tuple[str, int], RegionFormer]
    inputs: dict[str, np.ndarray]
    manifest: dict[str, Any]
    regions: pd.DataFrame = field(default_factory=pd.DataFrame)

    def labels(self, method: str, n_regions: int) -> np.ndarray:
        """The stored labels of the valid interactions (the rows of the inputs file)."""
        key = labels_key(method, n_regions)
        if key not in self.inputs:
            raise DataError(f"models: no labels for method {method!r} with {n_regions} regions")
        return self.inputs[key]

    def stored_spaces(self) -> RegionSpaces:
        """The scaled (S, A, E) of the valid interactions, as stored in the inputs file."""
        return RegionSpaces(self.inputs["state"], self.inputs["action"], self.inputs["effect"])

    def spaces(self, data: Interactions) -> RegionSpaces:
        """Scaled (S, A, E) of every row of ``data``: encode the depth, then scale."""
        ae = self.config.representation.autoencoder
        state = self.autoencoder.encode(data.depth, batch_size=ae.encode_batch_size)
        return RegionSpaces(
            state=self.scaling.state.transform(state),
            action=self.scaling.action.transform(data.action),
            effect=self.scaling.effect.transform(data.effect),
        )

    def predict(self, data: Interactions, method: str, n_regions: int) -> np.ndarray:
        """Recompute the labels of ``data`` from its raw fields with the fitted models."""
        try:
            former = self.formers[(method, n_regions)]
        except KeyError:
            raise DataError(
                f"models: no {method!r} former with {n_regions} regions was fitted"
            ) from None
        return former_labels(method, former, self.spaces(data), n_regions, fit=False)


def load_fitted(models_dir: str | Path) -> FittedModels:
    """Load a models folder written by ``fit_all``; its formers give the same labels.

    Every former is built by its factory and given its stored fitted state: none is
    fitted again. A plug-in's former needs its plug-in imported first
    (:func:`latentim.plugins.load_plugins`).
    """
    d = Path(models_dir)
    manifest = read_manifest(d)
    config = read_config(d)
    ae = DepthAutoencoder.from_state(_load_torch(d / AUTOENCODER_FILE))
    vae = LatentVAE.from_state(_load_torch(d / VAE_FILE))
    scaling = SAEScaling.from_arrays(
        _load_npz(d / SCALING_FILE), clip=config.representation.scaling.clip
    )
    keys = [(m, int(k)) for m in manifest["methods"] for k in manifest["region_counts"]]
    states = load_former_states(d / GMMS_FILE, keys)
    inputs = _load_npz(d / INPUTS_FILE)
    formers: dict[tuple[str, int], RegionFormer] = {}
    for method, k in keys:
        if method not in former_names():
            raise DataError(
                f"models folder {d}: its region former {method!r} is no registered one;"
                " import the plug-in that registers it (latentim.plugins.load_plugins) first"
            )
        former = make_former(method, k, former_context(config, method, k, vae))
        former.load_state(states[(method, k)])
        if not former.is_fitted():
            raise DataError(
                f"models folder {d}: {GMMS_FILE} holds no fitted state of region former"
                f" {method!r} with {k} regions; refit with `latentim fit`"
            )
        formers[(method, k)] = former
    return FittedModels(config, ae, scaling, vae, formers, inputs, manifest, read_regions(d))
