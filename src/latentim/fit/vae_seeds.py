"""The VAE seed study: several VAE seeds on the same state codes, how alike their regions are.

Each seed k trains the VAE with its own random streams on the same state codes, scaling
and subset; its latent regions of every count make a complete models folder
``vae_seeds/seed_<k>``. The adjusted Rand index of every pair of seeds per count says how
much the latent regions depend on the VAE's seed.

>>> import numpy as np
>>> adjusted_rand_matrix([np.array([0, 0, 1, 1]), np.array([1, 1, 0, 0])]).tolist()
[[1.0, 1.0], [1.0, 1.0]]
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.metrics import adjusted_rand_score

from latentim.config import LatentIMConfig
from latentim.contract import VAE_SEEDS_DIR, VAE_SEEDS_FILE, VAE_SEEDS_SUMMARY
from latentim.fit.progress import Progress
from latentim.fit.seeding import with_vae_seed
from latentim.fit.steps import ElbowScan, FittedRegions, ValidInteractions, form_regions, train_vae
from latentim.fit.threads import FitJobs
from latentim.regions.base import RegionSpaces
from latentim.representation.vae import LatentVAE


def adjusted_rand_matrix(labels: list[np.ndarray]) -> np.ndarray:
    """Adjusted Rand index (sklearn.metrics.adjusted_rand_score) of every pair of labelings."""
    n = len(labels)
    out = np.ones((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            out[i, j] = out[j, i] = adjusted_rand_score(labels[i], labels[j])
    return out


def vae_seed_study(
    stage: Path,
    config: LatentIMConfig,
    n_seeds: int,
    *,
    main: tuple[LatentVAE, np.ndarray, dict[str, Any], FittedRegions],
    spaces: RegionSpaces,
    vae_rows: np.ndarray,
    valid: ValidInteractions,
    counts: list[int],
    elbow: ElbowScan,
    write: Callable[..., None],
    bar: Progress,
    jobs: FitJobs,
) -> None:
    """VAE seeds 0..n_seeds-1 on the same state codes, scaling and subset: for each, the
    latent usage (KL per dimension), the latent regions of every count and their profiles,
    and a complete models folder ``vae_seeds/seed_<k>`` (written by ``write``); the adjusted
    Rand index of every pair of seeds per count. Writes ``vae_seeds.json`` and ``vae_seeds.md``.

    The seed of the main fit (``vae.seed_index``) is not retrained; its folder equals the
    main one except for the elbow scan, which the seed folders hold for the non-latent
    spaces only (the latent scan is not repeated per seed). Each other seed is one job on
    ``jobs`` (its VAE and latent regions); the folders are written here, in seed order.
    """
    main_vae, main_latent, main_summary, main_regions = main
    main_index = config.representation.vae.seed_index
    base = main_regions.without("latent")
    main_latent_regions = main_regions.only("latent")
    # Every other seed is one job (its VAE, its latent regions), run on ``jobs``; the main
    # seed is one only when its latent regions were not fitted (latent not in methods).
    todo = [s for s in range(n_seeds) if s != main_index or not main_latent_regions.formers]
    task = bar.task("VAE seed study", len(todo))
    shared = (config, spaces, vae_rows, valid, counts, main_vae)
    fitted = dict(
        zip(todo, jobs.map(_seed_job, todo, shared, lambda: bar.advance(task)), strict=True)
    )
    records: list[dict[str, Any]] = []
    latent_labels: dict[int, list[np.ndarray]] = {k: [] for k in counts}
    for s in range(n_seeds):
        cfg = with_vae_seed(config, s)
        if s == main_index:
            vae, latent, summary = main_vae, main_latent, main_summary
            latent_regions = fitted[s][3] if s in fitted else main_latent_regions
        else:
            vae, latent, summary, latent_regions = fitted[s]
        folder = stage / VAE_SEEDS_DIR / f"seed_{s}"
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
            latent_labels[k].append(latent_regions.labels[("latent", k)])
        records.append(
            {
                "seed_index": s,
                "folder": f"{VAE_SEEDS_DIR}/seed_{s}",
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
    (stage / VAE_SEEDS_FILE).write_text(json.dumps(study, indent=1))
    (stage / VAE_SEEDS_SUMMARY).write_text(seed_study_markdown(study))


SeedJobShared = tuple[
    LatentIMConfig, RegionSpaces, np.ndarray, ValidInteractions, list[int], LatentVAE
]


def _seed_job(
    s: int, shared: SeedJobShared
) -> tuple[LatentVAE, np.ndarray, dict[str, Any], FittedRegions]:
    """VAE seed ``s`` (the main VAE when it is the main seed) and its latent regions."""
    config, spaces, vae_rows, valid, counts, main_vae = shared
    cfg = with_vae_seed(config, s)
    quiet = Progress(False)  # a worker draws no bar; the caller advances one per seed
    summary: dict[str, Any] = {}
    if s == config.representation.vae.seed_index:  # only its regions are missing
        vae = main_vae
    else:
        vae, summary = train_vae(cfg, spaces, vae_rows, quiet)
    latent = vae.encode(spaces.concatenated())
    here = FitJobs.here(cfg.representation.fit_threads)  # already pinned by the caller
    regions = form_regions(cfg, spaces, vae, ["latent"], counts, valid, quiet, here)
    return vae, latent, summary, regions


def read_seed_study(folder: str | Path, manifest: dict[str, Any]) -> dict[str, Any] | None:
    """The seed study a models folder's manifest names; None if it ran none."""
    entry = manifest.get("vae_seed_study")
    if entry is None:
        return None
    study: dict[str, Any] = json.loads((Path(folder) / entry["file"]).read_text())
    return study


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
