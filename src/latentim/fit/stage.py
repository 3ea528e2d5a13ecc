"""The fit stage (Chapter 6): fit everything on a data set and write the models folder.

``fit_all`` runs, on the valid interactions (flags == 0), the steps of
:mod:`latentim.fit.steps`:

1. the depth autoencoder (Section 6.1) -> the 8D state S of every interaction;
2. per-feature [0, 1] scaling of S, A, E;
3. the VAE on 10 % of the interactions (Section 6.3) -> the 3D latent mu(z) of all;
4. every region former (latent, effect, state, action, random) for every region count,
   the elbow scan of the GMM log-likelihood (Section 6.4) and the region profiles (8.1);

and writes the models folder (:mod:`latentim.fit.artifacts`): the fitted models, the
config and a hash of the data set, the inputs and region profiles that ``latentim
explore`` reads, and figures. ``load_fitted`` re-creates the labels identically.

Two additions: ``reuse_encoder`` takes the autoencoder and the state codes of an earlier
models folder of the same data instead of training (the expensive step), and
``vae_seeds`` runs the VAE seed study (:mod:`latentim.fit.vae_seeds`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from latentim.atomic import staged_folder
from latentim.config import ConfigError, LatentIMConfig
from latentim.contract import PREDICTABILITY_FILE, ROUTING_FILE, ROUTING_TABLE, VAE_SEEDS_FILE
from latentim.data.interactions import Interactions
from latentim.errors import DataError
from latentim.fit.artifacts import (
    FIT_FORMAT_VERSION,
    check_out_dir,
    methods_in_order,
    read_manifest,
    reuse_source,
    write_manifest,
    write_models,
)
from latentim.fit.progress import Progress
from latentim.fit.reading import data_hash_start, load_depth, validate_interactions
from latentim.fit.routing import (
    CLASSIFIER_NAME,
    ROUTING_FOLDS,
    fit_predictability,
    route_label_arrays,
)
from latentim.fit.steps import (
    ElbowScan,
    FittedRegions,
    StateEncoding,
    ValidInteractions,
    elbow_scan,
    fit_scaling,
    fit_state_encoder,
    form_regions,
    train_vae,
)
from latentim.fit.threads import FitJobs, pinned_threads
from latentim.fit.vae_seeds import vae_seed_study
from latentim.parallel import open_pool
from latentim.representation.vae import LatentVAE
from latentim.versions import PROVENANCE_KEY, library_versions


def fit_all(
    config: LatentIMConfig,
    data: Interactions,
    out_dir: Path,
    progress: bool = True,
    data_path: str | None = None,
    figures: bool = True,
    reuse_encoder: str | Path | None = None,
    vae_seeds: int = 0,
    n_jobs: int = 1,
) -> Path:
    """Fit the autoencoder, scaling, VAE and every region former; write the models folder.

    ``reuse_encoder``: a models folder fitted on the same data with the same seed and
    autoencoder config; its autoencoder and state codes are taken instead of training
    (only the data hash is computed). ``vae_seeds`` >= 2: also run the VAE seed study
    (:func:`~latentim.fit.vae_seeds.vae_seed_study`). ``n_jobs`` local processes (<= 0:
    one per core) run the independent fits: the elbow's GMMs, the formers, the VAE seeds.
    Every process, this one included, runs at ``representation.fit_threads`` threads, so
    the models are the same bytes for any ``n_jobs`` and any machine. Returns ``out_dir``.
    Raises DataError (naming the field and value) on bad data, ConfigError on an unusable
    option.
    """
    out_dir = Path(out_dir)
    rep = config.representation
    rcfg = rep.regions
    if vae_seeds == 1 or vae_seeds < 0:
        raise ConfigError(f"--vae-seeds {vae_seeds}: give 0 (no study) or at least 2 seeds")
    check_out_dir(out_dir)
    source = reuse_source(Path(reuse_encoder), config) if reuse_encoder is not None else None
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
    threads = rep.fit_threads
    with (
        pinned_threads(threads),
        open_pool("loky", n_jobs) as pool,  # its processes start at the first job
        Progress(progress) as bar,
        staged_folder(out_dir) as stage,
    ):
        jobs = FitJobs(pool, threads)
        jobs.warm_up()  # the workers import torch while the autoencoder trains here
        t0 = time.perf_counter()
        hasher = data_hash_start(data)
        rows_kept = valid_rows if source is None else np.empty(0, dtype=np.int64)
        depth = load_depth(data, rows_kept, bar, hasher)
        data_hash = hasher.hexdigest()
        timings["read_depth"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        valid_index = np.asarray(data.index)[valid_rows].astype(np.int64)
        if source is None:
            ae, state, ae_summary = fit_state_encoder(rep.autoencoder, depth, seed, bar)
            encoding = StateEncoding(ae, state, ae_summary, depth)
        else:
            encoding = source.encoding(data_hash, valid_index)
        timings["autoencoder"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        action = np.asarray(data.action, dtype=np.float64)[valid_rows]
        valid = ValidInteractions(
            index=valid_index,
            action=action,
            effect=np.asarray(data.effect, dtype=np.float64)[valid_rows],
            object_type=np.asarray(data.object_type)[valid_rows].astype(np.int8),
            aperture=np.argmax(action[:, 2:5], axis=1),
        )
        scaling, spaces, vae_rows = fit_scaling(config, encoding.state, valid)
        vae, vae_summary = train_vae(config, spaces, vae_rows, bar)
        latent = vae.encode(spaces.concatenated())
        timings["scaling_and_vae"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        elbow = elbow_scan(rcfg, spaces, latent, seed, bar, jobs)
        timings["elbow"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        regions = form_regions(config, spaces, vae, rcfg.fitted_methods(), counts, valid, bar, jobs)
        timings["region_formers"] = time.perf_counter() - t0

        # The (S, A) inputs exactly as exploration reads them (float32, then 13 wide).
        x_sa = np.concatenate(
            [spaces.state.astype(np.float32), spaces.action.astype(np.float32)], axis=1
        )
        t0 = time.perf_counter()
        predictability = None
        if rep.predictability_folds:
            predictability = fit_predictability(
                x_sa,
                spaces.effect.astype(np.float32),
                valid.object_type,
                valid.aperture,
                rep.predictability_folds,
                seed,
            )
        timings["predictability"] = time.perf_counter() - t0
        routing_cache: dict[tuple[str, int], Any] = {}

        def write(
            folder: Path,
            cfg: LatentIMConfig,
            vae_k: LatentVAE,
            latent_k: np.ndarray,
            regions_k: FittedRegions,
            elbow_k: ElbowScan,
            vae_summary_k: dict[str, Any],
            extra: dict[str, Any],
        ) -> None:
            t_route = time.perf_counter()
            routing = route_label_arrays(x_sa, regions_k.labels, seed, routing_cache)
            timings["routing"] = timings.get("routing", 0.0) + time.perf_counter() - t_route
            write_models(
                folder,
                cfg,
                encoding=encoding,
                scaling=scaling,
                spaces=spaces,
                valid=valid,
                vae=vae_k,
                latent=latent_k,
                regions=regions_k,
                elbow=elbow_k,
                figures=figures,
                routing=routing,
                predictability=predictability,
                manifest={
                    "format_version": FIT_FORMAT_VERSION,
                    "data_path": data_path,
                    "data_hash_sha256": data_hash,
                    "n_interactions": len(data),
                    "n_valid": n_valid,
                    "seed": seed,
                    # decides the numbers (the order of every parallel sum), as the seed does
                    "fit_threads": threads,
                    "methods": [
                        m
                        for m in methods_in_order(cfg)
                        if any(f == m for f, _ in regions_k.formers)
                    ],
                    "region_counts": counts,
                    "n_regions": rcfg.n_regions,
                    "elbow": {"counts": elbow_k.counts, "found": elbow_k.found},
                    "autoencoder": encoding.summary,
                    "vae": vae_summary_k,
                    "empty_regions": regions_k.empty,
                    "routing": {
                        "file": ROUTING_FILE,
                        "table": ROUTING_TABLE,
                        "classifier": CLASSIFIER_NAME,
                        "folds": ROUTING_FOLDS,
                    },
                    "predictability": (
                        {"file": PREDICTABILITY_FILE, "folds": rep.predictability_folds}
                        if predictability is not None
                        else None
                    ),
                    **extra,
                    "torch_version": torch.__version__,
                    PROVENANCE_KEY: library_versions(),
                },
            )

        t0 = time.perf_counter()
        study: dict[str, Any] = {}
        if vae_seeds:
            study = {"vae_seed_study": {"n_seeds": vae_seeds, "file": VAE_SEEDS_FILE}}
            vae_seed_study(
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
                jobs=jobs,
            )
            timings["vae_seed_study"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write(stage, config, vae, latent, regions, elbow, vae_summary, study)
        timings["write"] = time.perf_counter() - t0
        # the timings are known only now: rewrite the manifest with them
        manifest = read_manifest(stage)
        manifest["timings_s"] = timings
        write_manifest(stage, manifest)
    return out_dir
