"""The fitting steps of Chapter 6 and what they produce, one function per step.

1. :func:`fit_state_encoder`: the depth autoencoder (Section 6.1) -> the 8D state S;
2. :func:`fit_scaling`: per-feature [0, 1] scaling of S, A, E, and the VAE's subset;
3. :func:`train_vae`: the VAE on that subset (Section 6.3), its latent usage on all;
4. :func:`elbow_scan`: the GMM log-likelihood against the component count (Section 6.4);
5. :func:`form_regions`: every region former for every count, the region profiles (8.1).

Each step takes arrays and the config and returns arrays and dataclasses; nothing here
reads or writes a file (:mod:`latentim.fit.artifacts` does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from latentim.config import LatentIMConfig
from latentim.config.representation import AutoencoderConfig, RegionsConfig
from latentim.contract import former_seed_name
from latentim.envs.tabletop.names import APERTURE_NAMES, OBJECT_NAMES
from latentim.fit.progress import Progress
from latentim.fit.seeding import derive_seed, vae_streams
from latentim.fit.threads import FitJobs
from latentim.regions.base import RegionFormer, RegionSpaces
from latentim.regions.characterise import characterise_regions
from latentim.regions.elbow import find_elbow
from latentim.regions.formers import (
    FormerContext,
    empty_region_reason,
    empty_regions,
    former_labels,
    make_former,
    space_features,
)
from latentim.regions.gmm import GMMParams, fit_gmm
from latentim.representation.autoencoder import DepthAutoencoder
from latentim.representation.scaling import SAEScaling
from latentim.representation.vae import LatentVAE

# ----------------------------------------------------------------------------- products


@dataclass
class StateEncoding:
    """The state encoder's products: the autoencoder, the 8D code of every valid image."""

    ae: DepthAutoencoder
    state: np.ndarray  # [N_valid, latent_dim] float32, exactly the autoencoder's output
    summary: dict[str, Any]
    depth: np.ndarray | None  # the valid images; None when the encoder is reused
    reconstructions_png: Path | None = None  # the reused folder's figure, copied


@dataclass
class ValidInteractions:
    """The raw fields of the valid interactions that the regions are characterised by."""

    index: np.ndarray
    action: np.ndarray
    effect: np.ndarray
    object_type: np.ndarray
    aperture: np.ndarray


@dataclass
class FittedRegions:
    """Fitted region formers and their labels, keyed by (method, n_regions); the region
    profiles (8.1) and the empty regions."""

    formers: dict[tuple[str, int], RegionFormer] = field(default_factory=dict)
    labels: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)
    rows: list[dict[str, Any]] = field(default_factory=list)
    empty: list[dict[str, Any]] = field(default_factory=list)

    def select(self, keep: Callable[[str], bool]) -> FittedRegions:
        """The formers, labels, rows and empty regions of the methods ``keep`` accepts."""
        return FittedRegions(
            {key: f for key, f in self.formers.items() if keep(key[0])},
            {key: v for key, v in self.labels.items() if keep(key[0])},
            [r for r in self.rows if keep(r["method"])],
            [e for e in self.empty if keep(e["method"])],
        )

    def without(self, method: str) -> FittedRegions:
        return self.select(lambda m: m != method)

    def only(self, method: str) -> FittedRegions:
        return self.select(lambda m: m == method)

    def merged(self, other: FittedRegions) -> FittedRegions:
        return FittedRegions(
            {**self.formers, **other.formers},
            {**self.labels, **other.labels},
            self.rows + other.rows,
            self.empty + other.empty,
        )


@dataclass
class ElbowScan:
    """The per-sample log-likelihood of every (method, component count), and each elbow."""

    table: pd.DataFrame
    counts: list[int]
    found: dict[str, int | None]

    def without(self, method: str) -> ElbowScan:
        return ElbowScan(
            self.table[self.table["method"] != method].reset_index(drop=True),
            self.counts,
            {m: k for m, k in self.found.items() if m != method},
        )


# ----------------------------------------------------------------------------- steps


def fit_state_encoder(
    acfg: AutoencoderConfig, depth: np.ndarray, seed: int, bar: Progress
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


def fit_scaling(
    config: LatentIMConfig, state: np.ndarray, valid: ValidInteractions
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


def train_vae(
    config: LatentIMConfig, spaces: RegionSpaces, vae_rows: np.ndarray, bar: Progress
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


def elbow_scan(
    rcfg: RegionsConfig,
    spaces: RegionSpaces,
    latent: np.ndarray,
    seed: int,
    bar: Progress,
    jobs: FitJobs,
) -> ElbowScan:
    """Section 6.4: per-sample average log-likelihood for elbow_min..elbow_max Gaussians.

    One job per (space, count) on ``jobs``."""
    params = replace(GMMParams.from_config(rcfg), n_init=rcfg.elbow_n_init)
    counts = [k for k in range(rcfg.elbow_min, rcfg.elbow_max + 1) if k <= len(latent)]
    methods = rcfg.scanned_spaces()
    task = bar.task("elbow scan (GMM fits)", len(methods) * len(counts))
    xs = {
        m: latent.astype(np.float64) if m == "latent" else space_features(m, spaces)
        for m in methods
    }
    items = [
        (xs[m], k, params, derive_seed(seed, former_seed_name(m, k, "elbow")))
        for m in methods
        for k in counts
    ]
    scores = iter(jobs.map(_elbow_job, items, None, lambda: bar.advance(task)))
    rows: list[dict[str, Any]] = []
    found: dict[str, int | None] = {}
    for method in methods:
        curve = [next(scores) for _ in counts]
        rows += [
            {"method": method, "n_components": k, "score": v}
            for k, v in zip(counts, curve, strict=True)
        ]
        found[method] = find_elbow(counts, curve) if len(curve) >= 3 else None
    return ElbowScan(pd.DataFrame(rows, columns=["method", "n_components", "score"]), counts, found)


def _elbow_job(item: tuple[np.ndarray, int, GMMParams, int], _shared: None) -> float:
    x, k, params, seed = item
    return float(fit_gmm(x, k, params, seed).score(x))


def former_context(
    config: LatentIMConfig, method: str, n_regions: int, vae: LatentVAE
) -> FormerContext:
    """What the factory of ``method`` gets at ``n_regions`` (the fit and the loading alike)."""
    rcfg = config.representation.regions
    return FormerContext(
        seed=derive_seed(config.seed, former_seed_name(method, n_regions)),
        gmm=GMMParams.from_config(rcfg),
        latent_encoder=vae.encode,
        random_balanced=rcfg.random_balanced,
    )


def form_regions(
    config: LatentIMConfig,
    spaces: RegionSpaces,
    vae: LatentVAE,
    methods: list[str],
    counts: list[int],
    valid: ValidInteractions,
    bar: Progress,
    jobs: FitJobs,
) -> FittedRegions:
    """Every former of ``methods`` for every count: labels, profiles (8.1), empty regions.

    One job per (method, count) on ``jobs``. An empty region is recorded (method, count,
    regions, why), never refused: the exploration grid skips that cell and says so.
    """
    rcfg = config.representation.regions
    task = bar.task("fitting region formers", len(methods) * len(counts))
    keys = [(method, k) for method in methods for k in counts]
    fitted = jobs.map(_former_job, keys, (spaces, vae, config), lambda: bar.advance(task))
    out = FittedRegions()
    for (method, k), (former, labels) in zip(keys, fitted, strict=True):
        out.formers[(method, k)] = former
        out.labels[(method, k)] = labels
        out.rows += profile_rows(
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
    return out


def _former_job(
    item: tuple[str, int], shared: tuple[RegionSpaces, LatentVAE, LatentIMConfig]
) -> tuple[RegionFormer, np.ndarray]:
    method, k = item
    spaces, vae, config = shared
    former = make_former(method, k, former_context(config, method, k, vae))
    return former, former_labels(method, former, spaces, k)


def profile_rows(
    method: str,
    k: int,
    labels: np.ndarray,
    aperture: np.ndarray,
    object_type: np.ndarray,
    effect: np.ndarray,
    cfg: RegionsConfig,
) -> list[dict[str, Any]]:
    """The rows of :data:`~latentim.contract.REGION_COLUMNS` of one former (Section 8.1)."""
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
