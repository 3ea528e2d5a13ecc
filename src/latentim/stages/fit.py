"""``fit``: depth encoder, VAE and region formers (Chapter 6) into a models folder."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from pathlib import Path

from latentim.config import LatentIMConfig
from latentim.contract import MANIFEST_FILE, VAE_SEEDS_SUMMARY

LOG = logging.getLogger("latentim")


def _stderr(text: str) -> None:
    print(text, file=sys.stderr)


def run_fit(
    config: LatentIMConfig,
    data: Path,
    out: Path,
    *,
    allow_partial: bool = False,
    valid_only: bool = False,
    figures: bool = True,
    reuse_encoder: Path | None = None,
    vae_seeds: int = 0,
    n_jobs: int = 1,
    progress: bool = True,
    log: Callable[[str], None] = LOG.warning,
    note: Callable[[str], None] = _stderr,
) -> Path:
    """Fit the models folder ``out`` from the data set ``data``; a folder already fitted
    from this config and data is kept (``log`` says so). Returns the models folder.

    ``valid_only`` reads only the valid interactions of a Zarr store (the pipeline's
    reading); ``note`` says when the store was collected with another world.
    """
    from latentim.fit import fit_all, read_interactions
    from latentim.outputs import FIT, writing_folder
    from latentim.resume import fit_inputs, fit_is_current

    with writing_folder(out, FIT) as owned:  # lock, never delete a file fit did not write
        if data.suffix == ".npz" and data.is_file():
            from latentim.data.interactions import check_npz

            check_npz(data)
        if valid_only:
            from latentim.data.store import open_interactions

            interactions = open_interactions(data, only_valid=True)
        else:
            interactions = read_interactions(data, allow_partial=allow_partial)
        other = other_world(config, data)
        if other is not None:
            note(other)
        if not allow_partial and fit_is_current(out, config, data):
            log(f"{out}: already fitted from this config and data; kept")
            return out
        out_dir = fit_all(
            config,
            interactions,
            out,
            progress=progress,
            data_path=str(data),
            figures=figures,
            reuse_encoder=reuse_encoder,
            vae_seeds=vae_seeds,
            n_jobs=n_jobs,
        )
        owned.inputs = fit_inputs(config, data)
    return out_dir


def other_world(config: LatentIMConfig, data: Path) -> str | None:
    """A note when the data set was collected with another world than ``config``
    describes: fit uses the data as collected and the config for everything it fits."""
    if data.suffix == ".npz":
        return None
    from latentim.config import comparable_config
    from latentim.data.store import InteractionStore

    stored = InteractionStore.open(data).attrs.get("config", {})
    theirs = comparable_config({"seed": stored.get("seed"), "tabletop": stored.get("tabletop")})
    ours = comparable_config(
        {"seed": config.seed, "tabletop": config.tabletop.model_dump(mode="json")}
    )
    if theirs == ours:
        return None
    keys = sorted(
        k
        for k in set(ours["tabletop"]) | set(theirs.get("tabletop") or {})
        if (theirs.get("tabletop") or {}).get(k) != ours["tabletop"].get(k)
    )
    what = ["seed"] if theirs.get("seed") != ours["seed"] else []
    what += [f"tabletop.{k}" for k in keys]
    return (
        f"note: {data} was collected with another world ({', '.join(what)} differ from "
        "--config); fit uses the data as collected and --config for the models"
    )


def fit_summary(out_dir: Path, n_regions: int) -> list[str]:
    """A few lines for the user: reconstruction error, elbow, the latent regions."""
    from latentim.fit import read_manifest, read_regions, read_seed_study
    from latentim.fit.figures import purity_table_markdown

    lines = []
    manifest = read_manifest(out_dir)
    ae = manifest["autoencoder"]
    lines.append(
        f"autoencoder: reconstruction RMSE {100 * ae['recon_rmse_m_all']:.2f} cm"
        f" over {manifest['n_valid']} valid images"
    )
    counts = manifest["elbow"]["counts"]
    found = ", ".join(f"{m} {k}" for m, k in manifest["elbow"]["found"].items())
    if counts and found:
        lines.append(f"elbow of the GMM log-likelihood, k = {counts[0]}..{counts[-1]}: {found}")
    usage = manifest["vae"]["latent_usage"]
    kl = ", ".join(f"{v:.3f}" for v in usage["kl_per_dim_nats"])
    lines.append(
        f"VAE ({manifest['vae']['variant']}): KL per latent dimension {kl} nats,"
        f" {usage['n_active']} active (> {usage['threshold_nats']})"
    )
    for e in manifest["empty_regions"]:
        lines.append(f"note: {e['method']} k = {e['n_regions']}: empty region(s), {e['reason']}")
    regions = read_regions(out_dir)
    if not regions.empty and "latent" in set(regions["method"]):
        lines.append(purity_table_markdown(regions, "latent", n_regions))
    study = read_seed_study(out_dir, manifest)
    if study is not None:
        active = ", ".join(str(s["latent_usage"]["n_active"]) for s in study["seeds"])
        ari = study["ari"][str(n_regions)]
        lines.append(
            f"VAE seed study, {study['n_seeds']} seeds: active dimensions {active};"
            f" ARI of the {n_regions} latent regions between seeds: mean {ari['mean']:.3f},"
            f" min {ari['min']:.3f}, max {ari['max']:.3f} ({VAE_SEEDS_SUMMARY})"
        )
    LOG.debug(f"manifest: {out_dir / MANIFEST_FILE}")
    return lines
