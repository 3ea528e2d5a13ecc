"""The edge of the representation stage: fit everything on a data set, save it, load it back.

``fit_all`` runs, on the valid interactions (flags == 0):

1. the depth autoencoder (Section 6.1) -> the 8D state S of every interaction;
2. per-feature [0, 1] scaling of S, A, E;
3. the VAE on 10 % of the interactions (Section 6.3) -> the 3D latent mu(z) of all;
4. every region former (latent, effect, state, action, random) for every region count,
   the elbow scan of the GMM log-likelihood (Section 6.4) and the region profiles (8.1);

and writes the models folder: the fitted models, the config and a hash of the data
set, ``exploration_inputs.npz`` and ``regions.parquet`` (the contract read by
``latentim explore``) and figures. ``load_fitted`` re-creates the labels identically.

Two additions: ``reuse_encoder`` takes the autoencoder and the state codes of an earlier
models folder of the same data instead of training (the expensive step), and
``vae_seeds`` runs the VAE seed study (several VAE seeds on the same codes, each a
complete models folder ``vae_seeds/seed_<k>``, the adjusted Rand index between seeds).

The folder is written in a staging directory and moved into place at the end, so an
interrupted or failed fit leaves an earlier models folder untouched.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd
import torch
import yaml
from sklearn.metrics import adjusted_rand_score
from sklearn.mixture import GaussianMixture

from latentim.config import ConfigError, LatentIMConfig, load_config_dict
from latentim.config.representation import AutoencoderConfig, RegionsConfig
from latentim.data.interactions import Interactions
from latentim.envs.tabletop.names import ACTION_DIM, APERTURE_NAMES, EFFECT_DIM, OBJECT_NAMES
from latentim.errors import DataError
from latentim.regions.base import RegionFormer, RegionSpaces, SpaceName
from latentim.regions.characterise import characterise_regions
from latentim.regions.elbow import find_elbow
from latentim.regions.formers import (
    FormerContext,
    GMMFormer,
    LatentGMMFormer,
    RandomFormer,
    SpaceGMMFormer,
    empty_region_reason,
    empty_regions,
    make_former,
)
from latentim.regions.gmm import GMMParams, fit_gmm
from latentim.representation.autoencoder import DepthAutoencoder
from latentim.representation.scaling import SAEScaling
from latentim.representation.vae import LatentVAE

FIT_FORMAT_VERSION = 1
MANIFEST = "manifest.json"
INPUTS_FILE = "exploration_inputs.npz"
REGIONS_FILE = "regions.parquet"
STATE_CODES_FILE = "state_codes.npz"
SEEDS_FILE = "vae_seeds.json"
SEEDS_SUMMARY = "vae_seeds.md"
SEEDS_DIR = "vae_seeds"
REQUIRED_FIELDS = ("depth", "object_type", "object_params", "action", "effect", "flags", "index")
REGION_COLUMNS = [
    "method",
    "n_regions",
    "region",
    "n_points",
    "label",
    "share_closed",
    "share_half_open",
    "share_open",
    "share_cup",
    "share_cylinder",
    "share_sphere",
    "share_lifted",
    "dphi_std_deg",
]


def derive_seed(root: int, stream: str) -> int:
    """A 32-bit seed for the named random stream, derived from the root seed."""
    ss = np.random.SeedSequence([root, zlib.crc32(stream.encode())])
    return int(ss.generate_state(1)[0])


def labels_key(method: str, n_regions: int) -> str:
    """Name of a label array in exploration_inputs.npz, e.g. ``labels_latent_k5``."""
    return f"labels_{method}_k{n_regions}"


# ----------------------------------------------------------------------------- validation


def validate_interactions(data: Any, image_size: int | None = None) -> None:
    """Raise DataError naming the first missing field, wrong shape or non-finite value.

    Depth images are checked for NaN/inf while they are read (they may be lazy).
    """
    for name in REQUIRED_FIELDS:
        if getattr(data, name, None) is None:
            raise DataError(f"data set: field {name!r} is missing")
    n = int(np.asarray(data.action).shape[0]) if np.ndim(data.action) >= 1 else -1
    shapes = {
        "action": (n, ACTION_DIM),
        "effect": (n, EFFECT_DIM),
        "object_type": (n,),
        "flags": (n,),
        "index": (n,),
    }
    for name, want in shapes.items():
        got = tuple(np.shape(getattr(data, name)))
        if got != want:
            raise DataError(
                f"data set: field {name!r} has shape {list(got)}, expected {list(want)}"
            )
    if np.shape(data.object_params)[:1] != (n,):
        raise DataError(
            f"data set: field 'object_params' has {np.shape(data.object_params)[:1]} rows,"
            f" expected {n}"
        )
    depth_shape = tuple(data.depth.shape)
    if len(depth_shape) != 3 or depth_shape[0] != n:
        raise DataError(
            f"data set: field 'depth' has shape {list(depth_shape)}, expected [{n}, H, W]"
        )
    if image_size is not None and depth_shape[1:] != (image_size, image_size):
        raise DataError(
            f"data set: depth images are {depth_shape[1]}x{depth_shape[2]},"
            f" the autoencoder expects {image_size}x{image_size}"
        )
    valid = np.asarray(data.flags) == 0
    for name in ("action", "effect"):
        bad = ~np.isfinite(np.asarray(getattr(data, name), dtype=np.float64)) & valid[:, None]
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise DataError(
                f"data set: field {name!r} has {int(bad.sum())} NaN/inf values in valid"
                f" interactions (first in row {row}, index {int(np.asarray(data.index)[row])})"
            )
    ot = np.asarray(data.object_type)[valid]
    if ot.size and (ot.min() < 0 or ot.max() >= len(OBJECT_NAMES)):
        raise DataError(
            f"data set: field 'object_type' has values outside 0..{len(OBJECT_NAMES) - 1}"
        )
    onehot = np.asarray(data.action)[valid, 2:5]
    if onehot.size and not np.allclose(onehot.sum(axis=1), 1.0):
        raise DataError("data set: action[:, 2:5] must be a one-hot aperture in every valid row")


def read_interactions(path: str | Path, allow_partial: bool = False) -> Interactions:
    """Open a data set: a Zarr store (via latentim.data.store) or an ``.npz`` of the fields.

    An unfinished Zarr collection is refused unless ``allow_partial``.
    """
    p = Path(path)
    if not p.exists():
        raise DataError(f"data set {str(path)!r} does not exist")
    if p.suffix == ".npz":
        try:
            arrays = np.load(p)
        except (OSError, ValueError) as err:
            raise DataError(f"data set {p}: not a readable .npz file ({err})") from None
        missing = [f for f in REQUIRED_FIELDS if f not in arrays.files]
        if missing:
            raise DataError(f"data set {p}: field {missing[0]!r} is missing")
        return Interactions(**{f: arrays[f] for f in REQUIRED_FIELDS})
    try:
        from latentim.data.store import open_interactions
    except ImportError:
        raise DataError(
            "reading a Zarr data set needs latentim.data.store, which is not installed yet;"
            " pass an .npz file of the Interactions fields instead"
        ) from None
    return open_interactions(p, only_valid=False, allow_partial=allow_partial)


# ----------------------------------------------------------------------------- progress


class _Progress:
    """A rich progress bar at the edge; a no-op when disabled."""

    def __init__(self, enabled: bool) -> None:
        self.bar: Any = None
        if enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn("{task.description:<26}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                transient=False,
            )

    def __enter__(self) -> _Progress:
        if self.bar is not None:
            self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)

    def task(self, description: str, total: int) -> Any:
        return self.bar.add_task(description, total=total) if self.bar is not None else None

    def advance(self, task: Any, n: float = 1) -> None:
        if self.bar is not None and task is not None:
            self.bar.advance(task, n)


# ----------------------------------------------------------------------------- depth


def _row_chunk(depth: Any) -> int:
    chunks = getattr(depth, "chunks", None)
    first = int(chunks[0]) if chunks else 512
    return max(first, (1024 // first) * first if first < 1024 else first)


def load_depth(
    data: Interactions, rows: np.ndarray, progress: _Progress, hasher: Any
) -> np.ndarray:
    """The depth images of ``rows`` (sorted indices) as float16 metres, read chunk by chunk.

    Every chunk of the whole data set is hashed (the data hash covers all rows).
    """
    depth = data.depth
    n, h, w = (int(s) for s in depth.shape)
    out = np.empty((len(rows), h, w), dtype=np.float16)
    keep = np.zeros(n, dtype=bool)
    keep[rows] = True
    step = _row_chunk(depth)
    task = progress.task("reading depth images", n)
    filled = 0
    for start in range(0, n, step):
        stop = min(n, start + step)
        chunk = np.ascontiguousarray(np.asarray(depth[start:stop]), dtype=np.float32)
        hasher.update(chunk.tobytes())
        sel = chunk[keep[start:stop]]
        bad = ~np.isfinite(sel)
        if bad.any():
            local = int(np.argwhere(bad.any(axis=(1, 2)))[0][0])
            row = int(np.flatnonzero(keep[start:stop])[local]) + start
            raise DataError(
                f"data set: field 'depth' has NaN/inf values in valid interaction row {row}"
                f" (index {int(data.index[row])})"
            )
        out[filled : filled + len(sel)] = sel
        filled += len(sel)
        progress.advance(task, stop - start)
    return out


def data_hash_start(data: Interactions) -> Any:
    h = hashlib.sha256()
    for name in REQUIRED_FIELDS[1:]:
        arr = np.ascontiguousarray(np.asarray(getattr(data, name)))
        h.update(f"{name}:{arr.dtype.str}:{arr.shape}".encode())
        h.update(arr.tobytes())
    return h


# ----------------------------------------------------------------------------- results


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
        """The stored labels of the valid interactions (rows of exploration_inputs.npz)."""
        key = labels_key(method, n_regions)
        if key not in self.inputs:
            raise DataError(f"models: no labels for method {method!r} with {n_regions} regions")
        return self.inputs[key]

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
        return former.predict(self.spaces(data))


# ----------------------------------------------------------------------------- fit


def _check_out_dir(out_dir: Path) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise DataError(f"--out {out_dir}: exists and is not a folder")
        if any(out_dir.iterdir()) and not (out_dir / MANIFEST).is_file():
            raise DataError(
                f"--out {out_dir}: not empty and not a latentim models folder; refusing to"
                " overwrite it (choose a new or empty folder)"
            )


@contextmanager
def _staging(out_dir: Path) -> Iterator[Path]:
    """Yield a fresh folder next to ``out_dir``; on success it replaces ``out_dir``."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    stage = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir()
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
    if out_dir.exists():
        out_dir.rename(old)
    stage.rename(out_dir)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)


def _profiles_rows(
    method: str,
    k: int,
    labels: np.ndarray,
    aperture: np.ndarray,
    object_type: np.ndarray,
    effect: np.ndarray,
    cfg: RegionsConfig,
) -> list[dict[str, Any]]:
    dphi = np.arctan2(effect[:, 3], effect[:, 4])
    rows = []
    for p in characterise_regions(
        labels,
        k,
        aperture=aperture,
        object_type=object_type,
        dz=effect[:, 2],
        dphi=dphi,
        lifted_threshold_m=cfg.lifted_threshold_m,
        label_share=cfg.label_share,
    ):
        row: dict[str, Any] = {
            "method": method,
            "n_regions": k,
            "region": p.region,
            "n_points": p.n_points,
            "label": p.label,
        }
        for name, share in zip(APERTURE_NAMES, p.aperture_shares, strict=True):
            row[f"share_{name}"] = share
        for name, share in zip(OBJECT_NAMES, p.object_shares, strict=True):
            row[f"share_{name}"] = share
        row["share_lifted"] = p.share_lifted
        row["dphi_std_deg"] = p.dphi_std_deg
        rows.append(row)
    return rows


def vae_streams(seed_index: int) -> tuple[str, str]:
    """The (init, train) random streams of VAE seed ``seed_index`` (0: ``vae.init``,
    ``vae.train``, the streams of every fit before the seed study existed)."""
    if seed_index == 0:
        return "vae.init", "vae.train"
    return f"vae.init.{seed_index}", f"vae.train.{seed_index}"


def with_vae_seed(config: LatentIMConfig, seed_index: int) -> LatentIMConfig:
    """``config`` with ``representation.vae.seed_index`` set to ``seed_index``."""
    rep = config.representation
    vae = rep.vae.model_copy(update={"seed_index": seed_index})
    return config.model_copy(update={"representation": rep.model_copy(update={"vae": vae})})


@dataclass
class _Encoder:
    """The state encoder's products: the autoencoder, the 8D code of every valid image."""

    ae: DepthAutoencoder
    state: np.ndarray  # [N_valid, latent_dim] float32, exactly the autoencoder's output
    summary: dict[str, Any]
    depth: np.ndarray | None  # the valid images; None when the encoder is reused
    reconstructions_png: Path | None = None  # the reused folder's figure, copied


@dataclass
class _Valid:
    """The raw fields of the valid interactions that the regions are characterised by."""

    index: np.ndarray
    action: np.ndarray
    effect: np.ndarray
    object_type: np.ndarray
    aperture: np.ndarray


@dataclass
class _Regions:
    """Fitted region formers, their labels, profiles (8.1) and the empty regions."""

    formers: dict[tuple[str, int], RegionFormer] = field(default_factory=dict)
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    rows: list[dict[str, Any]] = field(default_factory=list)
    empty: list[dict[str, Any]] = field(default_factory=list)

    def select(self, keep: Callable[[str], bool]) -> _Regions:
        """The formers, labels, rows and empty regions of the methods ``keep`` accepts."""
        return _Regions(
            {key: f for key, f in self.formers.items() if keep(key[0])},
            {
                k: v
                for k, v in self.labels.items()
                if keep(k.removeprefix("labels_").rsplit("_k", 1)[0])
            },
            [r for r in self.rows if keep(r["method"])],
            [e for e in self.empty if keep(e["method"])],
        )

    def without(self, method: str) -> _Regions:
        return self.select(lambda m: m != method)

    def only(self, method: str) -> _Regions:
        return self.select(lambda m: m == method)

    def merged(self, other: _Regions) -> _Regions:
        return _Regions(
            {**self.formers, **other.formers},
            {**self.labels, **other.labels},
            self.rows + other.rows,
            self.empty + other.empty,
        )


@dataclass
class _Elbow:
    table: pd.DataFrame
    counts: list[int]
    found: dict[str, int | None]

    def without(self, method: str) -> _Elbow:
        return _Elbow(
            self.table[self.table["method"] != method].reset_index(drop=True),
            self.counts,
            {m: k for m, k in self.found.items() if m != method},
        )


def fit_all(
    config: LatentIMConfig,
    data: Interactions,
    out_dir: Path,
    progress: bool = True,
    data_path: str | None = None,
    figures: bool = True,
    reuse_encoder: str | Path | None = None,
    vae_seeds: int = 0,
) -> Path:
    """Fit the autoencoder, scaling, VAE and every region former; write the models folder.

    ``reuse_encoder``: a models folder fitted on the same data with the same seed and
    autoencoder config; its autoencoder and state codes are taken instead of training
    (only the data hash is computed). ``vae_seeds`` >= 2: also run the VAE seed study
    (:func:`_vae_seed_study`). Returns ``out_dir``. Raises DataError (naming the field and
    value) on bad data, ConfigError on an unusable option.
    """
    out_dir = Path(out_dir)
    rep = config.representation
    rcfg = rep.regions
    if vae_seeds == 1 or vae_seeds < 0:
        raise ConfigError(f"--vae-seeds {vae_seeds}: give 0 (no study) or at least 2 seeds")
    _check_out_dir(out_dir)
    source = _reuse_source(Path(reuse_encoder), config) if reuse_encoder is not None else None
    validate_interactions(data, image_size=None)
    if data.depth.shape[1] != data.depth.shape[2]:
        raise DataError(f"data set: depth images must be square, got {list(data.depth.shape[1:])}")

    valid_rows = np.flatnonzero(np.asarray(data.flags) == 0)
    n_valid = len(valid_rows)
    counts = rcfg.all_counts()
    if n_valid < max(counts):
        raise DataError(
            f"data set has {n_valid} valid interactions (flags == 0), too few for"
            f" {max(counts)} regions (representation.regions.region_counts / n_regions)"
        )
    timings: dict[str, float] = {}
    seed = config.seed
    with _Progress(progress) as bar, _staging(out_dir) as stage:
        t0 = time.perf_counter()
        hasher = data_hash_start(data)
        rows_kept = valid_rows if source is None else np.empty(0, dtype=np.int64)
        depth = load_depth(data, rows_kept, bar, hasher)
        data_hash = hasher.hexdigest()
        timings["read_depth"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        valid_index = np.asarray(data.index)[valid_rows].astype(np.int64)
        if source is None:
            ae, state, ae_summary = _fit_state_encoder(rep.autoencoder, depth, seed, bar)
            encoder = _Encoder(ae, state, ae_summary, depth)
        else:
            encoder = source.encoder(data_hash, valid_index)
        timings["autoencoder"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        action = np.asarray(data.action, dtype=np.float64)[valid_rows]
        valid = _Valid(
            index=valid_index,
            action=action,
            effect=np.asarray(data.effect, dtype=np.float64)[valid_rows],
            object_type=np.asarray(data.object_type)[valid_rows].astype(np.int8),
            aperture=np.argmax(action[:, 2:5], axis=1),
        )
        scaling, spaces, vae_rows = _fit_scaling(config, encoder.state, valid)
        vae, vae_summary = _train_vae(config, spaces, vae_rows, bar)
        latent = vae.encode(spaces.concatenated())
        timings["scaling_and_vae"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        elbow = _elbow_scan(rcfg, spaces, latent, seed, bar)
        timings["elbow"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        regions = _form_regions(config, spaces, vae, list(rcfg.methods), counts, valid, bar)
        timings["region_formers"] = time.perf_counter() - t0

        def write(
            folder: Path,
            cfg: LatentIMConfig,
            vae_k: LatentVAE,
            latent_k: np.ndarray,
            regions_k: _Regions,
            elbow_k: _Elbow,
            vae_summary_k: dict[str, Any],
            extra: dict[str, Any],
        ) -> None:
            _write_models(
                folder,
                cfg,
                encoder=encoder,
                scaling=scaling,
                spaces=spaces,
                valid=valid,
                vae=vae_k,
                latent=latent_k,
                regions=regions_k,
                elbow=elbow_k,
                figures=figures,
                manifest={
                    "format_version": FIT_FORMAT_VERSION,
                    "data_path": data_path,
                    "data_hash_sha256": data_hash,
                    "n_interactions": len(data),
                    "n_valid": n_valid,
                    "seed": seed,
                    "methods": [
                        m
                        for m in _methods_in_order(cfg)
                        if any(f == m for f, _ in regions_k.formers)
                    ],
                    "region_counts": counts,
                    "n_regions": rcfg.n_regions,
                    "elbow": {"counts": elbow_k.counts, "found": elbow_k.found},
                    "autoencoder": encoder.summary,
                    "vae": vae_summary_k,
                    "empty_regions": regions_k.empty,
                    **extra,
                    "torch_version": torch.__version__,
                },
            )

        t0 = time.perf_counter()
        study: dict[str, Any] = {}
        if vae_seeds:
            study = {"vae_seed_study": {"n_seeds": vae_seeds, "file": SEEDS_FILE}}
            _vae_seed_study(
                stage,
                config,
                vae_seeds,
                main=(vae, latent, vae_summary, regions),
                spaces=spaces,
                vae_rows=vae_rows,
                valid=valid,
                counts=counts,
                elbow=elbow.without("latent"),
                write=write,
                bar=bar,
            )
            timings["vae_seed_study"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write(stage, config, vae, latent, regions, elbow, vae_summary, study)
        timings["write"] = time.perf_counter() - t0
        # the timings are known only now: rewrite the manifest with them
        manifest = json.loads((stage / MANIFEST).read_text())
        manifest["timings_s"] = timings
        (stage / MANIFEST).write_text(json.dumps(manifest, indent=1))
    return out_dir


def _methods_in_order(config: LatentIMConfig) -> list[str]:
    """The config's region methods in its order; ``latent`` last when the seed study adds it."""
    methods: list[str] = list(config.representation.regions.methods)
    return methods + [m for m in ("latent",) if m not in methods]


@dataclass
class _ReuseSource:
    """A models folder whose autoencoder and state codes a fit takes instead of training."""

    path: Path
    manifest: dict[str, Any]

    def encoder(self, data_hash: str, valid_index: np.ndarray) -> _Encoder:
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
        ae = DepthAutoencoder.from_state(_load_torch(self.path / "autoencoder.pt"))
        if state.shape != (len(valid_index), ae.net.latent_dim) or state.dtype != np.float32:
            raise DataError(f"{where}: {STATE_CODES_FILE} state has shape {list(state.shape)}")
        summary = {**self.manifest["autoencoder"], "reused_from": str(self.path)}
        png = self.path / "figures" / "ae_reconstructions.png"
        return _Encoder(ae, state, summary, None, png if png.is_file() else None)


def _read_manifest(d: Path) -> dict[str, Any]:
    if not (d / MANIFEST).is_file():
        raise DataError(f"models folder {d}: {MANIFEST} is missing; run `latentim fit` first")
    try:
        manifest: dict[str, Any] = json.loads((d / MANIFEST).read_text())
    except json.JSONDecodeError as err:
        raise DataError(f"models folder {d}: {MANIFEST} is corrupted ({err.msg})") from None
    if manifest.get("format_version") != FIT_FORMAT_VERSION:
        raise DataError(
            f"models folder {d}: format_version {manifest.get('format_version')!r}, this"
            f" latentim reads {FIT_FORMAT_VERSION}; refit with `latentim fit`"
        )
    return manifest


def _read_config(d: Path) -> LatentIMConfig:
    path = d / "config.yaml"
    if not path.is_file():
        raise DataError(f"models folder {d}: config.yaml is missing")
    return load_config_dict(yaml.safe_load(path.read_text()), str(path))


def _first_difference(a: Any, b: Any, prefix: str) -> tuple[str, Any, Any] | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            diff = _first_difference(a.get(key), b.get(key), f"{prefix}.{key}")
            if diff is not None:
                return diff
        return None
    return None if a == b else (prefix, a, b)


def _reuse_source(path: Path, config: LatentIMConfig) -> _ReuseSource:
    """Check that ``path`` holds an encoder this config would have trained; ConfigError if not."""
    where = f"--reuse-encoder {path}"
    if not path.is_dir():
        raise DataError(f"{where}: not a models folder")
    manifest = _read_manifest(path)
    theirs = _read_config(path)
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
    return _ReuseSource(path, manifest)


def _fit_state_encoder(
    acfg: AutoencoderConfig, depth: np.ndarray, seed: int, bar: _Progress
) -> tuple[DepthAutoencoder, np.ndarray, dict[str, Any]]:
    """Section 6.1: train the depth autoencoder; the 8D state of every image; its error."""
    n = len(depth)
    rng = np.random.default_rng(derive_seed(seed, "autoencoder.subset"))
    if acfg.max_train_images and acfg.max_train_images < n:
        train_rows = np.sort(rng.choice(n, acfg.max_train_images, replace=False))
    else:
        train_rows = np.arange(n)
    ae = DepthAutoencoder.create(
        int(depth.shape[1]),
        acfg.latent_dim,
        acfg.channels,
        derive_seed(seed, "autoencoder.init"),
        acfg.strides,
        acfg.batch_norm,
    )
    train_images = depth[train_rows] if len(train_rows) < n else depth
    ae.fit_depth_range(train_images)
    task = bar.task("training autoencoder", acfg.epochs * len(train_rows))
    ae.fit(
        train_images,
        epochs=acfg.epochs,
        batch_size=acfg.batch_size,
        learning_rate=acfg.learning_rate,
        seed=derive_seed(seed, "autoencoder.train"),
        loss_name=acfg.loss,
        on_batch=lambda k, _loss: bar.advance(task, k),
    )
    del train_images
    task = bar.task("encoding depth images", n)
    codes, per_image_mse = [], []
    for start in range(0, n, acfg.encode_batch_size):
        c, e = ae.encode_with_error(
            depth[start : start + acfg.encode_batch_size], acfg.encode_batch_size
        )
        codes.append(c)
        per_image_mse.append(e)
        bar.advance(task, len(c))
    image_mse = np.concatenate(per_image_mse)
    held_out = np.setdiff1d(np.arange(n), train_rows)
    span = ae.depth_max - ae.depth_min
    summary = {
        "train_images": len(train_rows),
        "epochs": acfg.epochs,
        "loss_per_epoch": ae.losses,
        "recon_mse_scaled_all": float(image_mse.mean()),
        "recon_rmse_m_all": float(np.sqrt(image_mse.mean()) * span),
        "recon_mse_scaled_held_out": float(image_mse[held_out].mean()) if len(held_out) else None,
        "depth_min_m": ae.depth_min,
        "depth_max_m": ae.depth_max,
    }
    return ae, np.concatenate(codes), summary


def _fit_scaling(
    config: LatentIMConfig, state: np.ndarray, valid: _Valid
) -> tuple[SAEScaling, RegionSpaces, np.ndarray]:
    """Draw the VAE's subset (6.3), scale S, A, E to [0, 1]; (scaling, spaces, subset rows)."""
    rep = config.representation
    n = len(state)
    n_vae = max(1, round(rep.vae.train_fraction * n))
    vae_rng = np.random.default_rng(derive_seed(config.seed, "vae.subset"))
    vae_rows = np.sort(vae_rng.choice(n, n_vae, replace=False))
    fit_rows = vae_rows if rep.scaling.fit_on == "vae_train" else np.arange(n)
    scaling = SAEScaling.fit(
        state[fit_rows], valid.action[fit_rows], valid.effect[fit_rows], clip=rep.scaling.clip
    )
    spaces = RegionSpaces(
        state=scaling.state.transform(state),
        action=scaling.action.transform(valid.action),
        effect=scaling.effect.transform(valid.effect),
    )
    return scaling, spaces, vae_rows


def _train_vae(
    config: LatentIMConfig, spaces: RegionSpaces, vae_rows: np.ndarray, bar: _Progress
) -> tuple[LatentVAE, dict[str, Any]]:
    """Train the VAE (6.3) of ``representation.vae`` on its subset; its latent usage on all."""
    vcfg = config.representation.vae
    init_stream, train_stream = vae_streams(vcfg.seed_index)
    sae = spaces.concatenated()
    vae = LatentVAE.create(
        sae.shape[1],
        vcfg.hidden_dim,
        vcfg.latent_dim,
        derive_seed(config.seed, init_stream),
        variant=vcfg.variant,
    )
    label = f"training VAE (seed {vcfg.seed_index})" if vcfg.seed_index else "training VAE"
    task = bar.task(label, vcfg.epochs)
    vae.fit(
        sae[vae_rows],
        epochs=vcfg.epochs,
        batch_size=vcfg.batch_size,
        learning_rate=vcfg.learning_rate,
        seed=derive_seed(config.seed, train_stream),
        on_epoch=lambda _e, _l: bar.advance(task),
    )
    summary = {
        "variant": vcfg.variant,
        "seed_index": vcfg.seed_index,
        "streams": {"init": init_stream, "train": train_stream},
        "train_points": len(vae_rows),
        "epochs": vcfg.epochs,
        "loss_per_epoch": vae.losses,
        "latent_usage": vae.latent_usage(sae, vcfg.active_kl_nats).to_dict(),
    }
    return vae, summary


def _form_regions(
    config: LatentIMConfig,
    spaces: RegionSpaces,
    vae: LatentVAE,
    methods: list[str],
    counts: list[int],
    valid: _Valid,
    bar: _Progress,
) -> _Regions:
    """Every former of ``methods`` for every count: labels, profiles (8.1), empty regions.

    An empty region is recorded (method, count, regions, why), never refused: the
    exploration grid skips that cell and says so.
    """
    rcfg = config.representation.regions
    params = GMMParams.from_config(rcfg)
    out = _Regions()
    task = bar.task("fitting region formers", len(methods) * len(counts))
    for method in methods:
        for k in counts:
            ctx = FormerContext(
                seed=derive_seed(config.seed, f"regions.{method}.k{k}"),
                gmm=params,
                latent_encoder=vae.encode,
                random_balanced=rcfg.random_balanced,
            )
            former = make_former(method, k, ctx)
            labels = former.fit_predict(spaces).astype(np.int64)
            out.formers[(method, k)] = former
            out.labels[labels_key(method, k)] = labels
            out.rows += _profiles_rows(
                method, k, labels, valid.aperture, valid.object_type, valid.effect, rcfg
            )
            empty = empty_regions(labels, k)
            if empty:
                out.empty.append(
                    {
                        "method": method,
                        "n_regions": k,
                        "regions": empty,
                        "reason": empty_region_reason(former, empty),
                    }
                )
            bar.advance(task)
    return out


def _elbow_scan(
    rcfg: RegionsConfig, spaces: RegionSpaces, latent: np.ndarray, seed: int, bar: _Progress
) -> _Elbow:
    """Section 6.4: per-sample average log-likelihood for elbow_min..elbow_max Gaussians."""
    params = replace(GMMParams.from_config(rcfg), n_init=rcfg.elbow_n_init)
    counts = [k for k in range(rcfg.elbow_min, rcfg.elbow_max + 1) if k <= len(latent)]
    methods = [m for m in rcfg.elbow_methods if m != "random"]
    rows: list[dict[str, Any]] = []
    found: dict[str, int | None] = {}
    task = bar.task("elbow scan (GMM fits)", len(methods) * len(counts))
    for method in methods:
        x = (
            latent.astype(np.float64)
            if method == "latent"
            else spaces.space(cast(SpaceName, method))
        )
        scores = []
        for k in counts:
            gmm = fit_gmm(x, k, params, derive_seed(seed, f"elbow.{method}.k{k}"))
            scores.append(float(gmm.score(x)))
            rows.append({"method": method, "n_components": k, "score": scores[-1]})
            bar.advance(task)
        found[method] = find_elbow(counts, scores) if len(scores) >= 3 else None
    return _Elbow(pd.DataFrame(rows, columns=["method", "n_components", "score"]), counts, found)


def adjusted_rand_matrix(labels: list[np.ndarray]) -> np.ndarray:
    """Adjusted Rand index (sklearn.metrics.adjusted_rand_score) of every pair of labelings."""
    n = len(labels)
    out = np.ones((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            out[i, j] = out[j, i] = adjusted_rand_score(labels[i], labels[j])
    return out


def _vae_seed_study(
    stage: Path,
    config: LatentIMConfig,
    n_seeds: int,
    *,
    main: tuple[LatentVAE, np.ndarray, dict[str, Any], _Regions],
    spaces: RegionSpaces,
    vae_rows: np.ndarray,
    valid: _Valid,
    counts: list[int],
    elbow: _Elbow,
    write: Callable[..., None],
    bar: _Progress,
) -> None:
    """VAE seeds 0..n_seeds-1 on the same state codes, scaling and subset: for each, the
    latent usage (KL per dimension), the latent regions of every count and their profiles,
    and a complete models folder ``vae_seeds/seed_<k>``; the adjusted Rand index of every
    pair of seeds per count. Writes ``vae_seeds.json`` and ``vae_seeds.md``.

    The seed of the main fit (``vae.seed_index``) is not retrained; its folder equals the
    main one except for the elbow scan, which the seed folders hold for the non-latent
    spaces only (the latent scan is not repeated per seed).
    """
    main_vae, main_latent, main_summary, main_regions = main
    main_index = config.representation.vae.seed_index
    base = main_regions.without("latent")
    main_latent_regions = main_regions.only("latent")
    records: list[dict[str, Any]] = []
    latent_labels: dict[int, list[np.ndarray]] = {k: [] for k in counts}
    for s in range(n_seeds):
        cfg = with_vae_seed(config, s)
        if s == main_index:
            vae, latent, summary = main_vae, main_latent, main_summary
        else:
            vae, summary = _train_vae(cfg, spaces, vae_rows, bar)
            latent = vae.encode(spaces.concatenated())
        if s == main_index and main_latent_regions.formers:
            latent_regions = main_latent_regions
        else:
            latent_regions = _form_regions(cfg, spaces, vae, ["latent"], counts, valid, bar)
        folder = stage / SEEDS_DIR / f"seed_{s}"
        folder.mkdir(parents=True)
        write(
            folder,
            cfg,
            vae,
            latent,
            latent_regions.merged(base),
            elbow,
            summary,
            {"vae_seed_of": {"parent": "../..", "seed_index": s}},
        )
        for k in counts:
            latent_labels[k].append(latent_regions.labels[labels_key("latent", k)])
        records.append(
            {
                "seed_index": s,
                "folder": f"{SEEDS_DIR}/seed_{s}",
                "streams": summary["streams"],
                "final_loss": summary["loss_per_epoch"][-1],
                "latent_usage": summary["latent_usage"],
                "empty_regions": latent_regions.empty,
                "regions": latent_regions.rows,
            }
        )
    ari = {}
    for k in counts:
        matrix = adjusted_rand_matrix(latent_labels[k])
        pairs = matrix[np.triu_indices(n_seeds, 1)]
        ari[str(k)] = {
            "matrix": matrix.tolist(),
            "mean": float(pairs.mean()),
            "min": float(pairs.min()),
            "max": float(pairs.max()),
        }
    study = {
        "n_seeds": n_seeds,
        "variant": config.representation.vae.variant,
        "root_seed": config.seed,
        "n_regions": config.representation.regions.n_regions,
        "region_counts": counts,
        "active_kl_nats": config.representation.vae.active_kl_nats,
        "seeds": records,
        "ari": ari,
    }
    (stage / SEEDS_FILE).write_text(json.dumps(study, indent=1))
    (stage / SEEDS_SUMMARY).write_text(seed_study_markdown(study))


def seed_study_markdown(study: dict[str, Any]) -> str:
    """A short report of ``vae_seeds.json``: latent usage, region labels and ARI per seed."""
    k = study["n_regions"]
    lines = [
        f"# VAE seed study: {study['n_seeds']} seeds, variant {study['variant']}",
        "",
        "Same state codes, scaling and VAE subset; seed k trains with the streams shown."
        f" Active dimension: mean KL > {study['active_kl_nats']} nats.",
        "",
        f"| seed | final loss | KL per dim (nats) | active | latent regions, k = {k} |",
        "|---|---|---|---|---|",
    ]
    for rec in study["seeds"]:
        usage = rec["latent_usage"]
        kl = ", ".join(f"{v:.3f}" for v in usage["kl_per_dim_nats"])
        regions = [r for r in rec["regions"] if r["n_regions"] == k]
        labels = ", ".join(f"{r['label']} ({r['n_points']})" for r in regions)
        lines.append(
            f"| {rec['seed_index']} | {rec['final_loss']:.3f} | {kl} | {usage['n_active']}"
            f" | {labels} |"
        )
    lines += ["", "Adjusted Rand index of the latent regions between seeds:", ""]
    lines += ["| k | mean | min | max |", "|---|---|---|---|"]
    for count, a in study["ari"].items():
        lines.append(f"| {count} | {a['mean']:.3f} | {a['min']:.3f} | {a['max']:.3f} |")
    matrix = study["ari"][str(k)]["matrix"]
    n = len(matrix)
    lines += ["", f"ARI matrix, k = {k}:", ""]
    lines.append("| seed | " + " | ".join(str(i) for i in range(n)) + " |")
    lines.append("|---" * (n + 1) + "|")
    for i, row in enumerate(matrix):
        lines.append(f"| {i} | " + " | ".join(f"{v:.3f}" for v in row) + " |")
    return "\n".join(lines) + "\n"


def _write_models(
    folder: Path,
    config: LatentIMConfig,
    *,
    encoder: _Encoder,
    scaling: SAEScaling,
    spaces: RegionSpaces,
    valid: _Valid,
    vae: LatentVAE,
    latent: np.ndarray,
    regions: _Regions,
    elbow: _Elbow,
    figures: bool,
    manifest: dict[str, Any],
) -> None:
    """Write one complete models folder (the contract of ``latentim explore``)."""
    rank = _Rank(_methods_in_order(config))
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
        **{k: regions.labels[k] for k in sorted(regions.labels, key=rank.labels)},
    }
    np.savez(folder / INPUTS_FILE, **inputs)
    rows = sorted(regions.rows, key=rank.row)
    pd.DataFrame(rows, columns=REGION_COLUMNS).to_parquet(folder / REGIONS_FILE, index=False)
    elbow.table.to_csv(folder / "elbow.csv", index=False)
    torch.save(encoder.ae.state(), folder / "autoencoder.pt")
    np.savez(folder / STATE_CODES_FILE, state=encoder.state, index=valid.index)
    torch.save(vae.state(), folder / "vae.pt")
    scaling_arrays: dict[str, Any] = scaling.to_arrays()
    np.savez(folder / "scaling.npz", **scaling_arrays)
    _save_gmms(folder / "gmms.npz", regions.formers)
    (folder / "config.yaml").write_text(yaml.safe_dump(config.model_dump(mode="json")))
    if figures:
        _write_figures(folder, config, encoder, latent, inputs, elbow)
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=1))


@dataclass(frozen=True)
class _Rank:
    """Sort keys that keep the config's method order, then the region count."""

    methods: list[str]

    def labels(self, key: str) -> tuple[int, int]:
        method, k = key.removeprefix("labels_").rsplit("_k", 1)
        return self.methods.index(method), int(k)

    def row(self, row: dict[str, Any]) -> tuple[int, int]:
        return self.methods.index(row["method"]), int(row["n_regions"])


def _save_gmms(path: Path, formers: dict[tuple[str, int], RegionFormer]) -> None:
    arrays: dict[str, Any] = {}
    for (method, k), former in formers.items():
        if isinstance(former, GMMFormer) and former.gmm is not None:
            g = former.gmm
            for attr in ("weights_", "means_", "covariances_", "precisions_cholesky_"):
                arrays[f"{method}_k{k}_{attr.rstrip('_')}"] = np.asarray(getattr(g, attr))
    np.savez(path, **arrays)


def _write_figures(
    folder: Path,
    config: LatentIMConfig,
    encoder: _Encoder,
    latent: np.ndarray,
    inputs: dict[str, np.ndarray],
    elbow: _Elbow,
) -> None:
    from latentim.fit import figures as figs

    fig_dir = folder / "figures"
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
    if encoder.depth is None:
        if encoder.reconstructions_png is not None:
            shutil.copyfile(encoder.reconstructions_png, fig_dir / "ae_reconstructions.png")
        return
    depth = encoder.depth
    rng = np.random.default_rng(derive_seed(config.seed, "figures.reconstructions"))
    n_fig = min(rep.autoencoder.n_figure_images, len(depth))
    rows = np.sort(rng.choice(len(depth), n_fig, replace=False))
    originals = depth[rows].astype(np.float32)
    figs.plot_reconstructions(
        originals, encoder.ae.reconstruct(originals), fig_dir / "ae_reconstructions.png"
    )


# ----------------------------------------------------------------------------- load


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise DataError(f"models folder: {path.name} is missing ({path})")
    try:
        with np.load(path) as z:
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


def _rebuild_gmm(
    arrays: dict[str, np.ndarray], prefix: str, covariance_type: str
) -> GaussianMixture:
    try:
        weights = arrays[f"{prefix}_weights"]
        g = GaussianMixture(n_components=len(weights), covariance_type=covariance_type)
        g.weights_ = weights
        g.means_ = arrays[f"{prefix}_means"]
        g.covariances_ = arrays[f"{prefix}_covariances"]
        g.precisions_cholesky_ = arrays[f"{prefix}_precisions_cholesky"]
    except KeyError as err:
        raise DataError(f"models folder: gmms.npz lacks {err.args[0]!r}") from None
    return g


def load_fitted(models_dir: str | Path) -> FittedModels:
    """Load a models folder written by :func:`fit_all`; its formers give the same labels."""
    d = Path(models_dir)
    manifest = _read_manifest(d)
    config = _read_config(d)
    rcfg = config.representation.regions
    ae = DepthAutoencoder.from_state(_load_torch(d / "autoencoder.pt"))
    vae = LatentVAE.from_state(_load_torch(d / "vae.pt"))
    scaling = SAEScaling.from_arrays(
        _load_npz(d / "scaling.npz"), clip=config.representation.scaling.clip
    )
    gmms = _load_npz(d / "gmms.npz")
    inputs = _load_npz(d / INPUTS_FILE)
    params = GMMParams.from_config(rcfg)
    formers: dict[tuple[str, int], RegionFormer] = {}
    for method in manifest["methods"]:
        for k in manifest["region_counts"]:
            s = derive_seed(config.seed, f"regions.{method}.k{k}")
            if method == "random":
                formers[(method, k)] = RandomFormer(k, s, rcfg.random_balanced)
                continue
            gmm_former: GMMFormer = (
                LatentGMMFormer(vae.encode, k, params, s)
                if method == "latent"
                else SpaceGMMFormer(method, k, params, s)
            )
            gmm_former.gmm = _rebuild_gmm(gmms, f"{method}_k{k}", rcfg.covariance_type)
            formers[(method, k)] = gmm_former
    regions_path = d / REGIONS_FILE
    regions = pd.read_parquet(regions_path) if regions_path.is_file() else pd.DataFrame()
    return FittedModels(config, ae, scaling, vae, formers, inputs, manifest, regions)


__all__ = [
    "FittedModels",
    "derive_seed",
    "fit_all",
    "labels_key",
    "load_fitted",
    "read_interactions",
    "validate_interactions",
]
