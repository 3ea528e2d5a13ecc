"""``latentim fit --data DATA --out MODELS``: autoencoder, scaling, VAE, regions (6.1-6.4)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from latentim.cli.common import (
    DEFAULT_JOBS,
    LOG,
    LOG_NAME,
    ConfigOpt,
    JobsOpt,
    LogFileOpt,
    QuietOpt,
    SeedOpt,
    SetOpt,
    VerboseOpt,
    out_option,
    resolve_config,
    result,
    start_logging,
)
from latentim.contract import MANIFEST_FILE, VAE_SEEDS_DIR, VAE_SEEDS_FILE, VAE_SEEDS_SUMMARY


def _models_folder(log: Path) -> bool:
    # fit refuses a non-empty folder that is no models folder: log only into a real one
    return (log.parent / MANIFEST_FILE).is_file()


def fit(
    data: Annotated[Path, typer.Option("--data", help="data set: a Zarr store or an .npz")],
    out: Annotated[Path, out_option("models folder (replaced when the fit is done)")],
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    figures: Annotated[bool, typer.Option("--figures/--no-figures")] = True,
    allow_partial: Annotated[
        bool,
        typer.Option(
            "--allow-partial", help="fit on the finished chunks of an unfinished collection"
        ),
    ] = False,
    reuse_encoder: Annotated[
        Path | None,
        typer.Option(
            "--reuse-encoder",
            help="take the autoencoder and state codes of this models folder (same data,"
            " seed and autoencoder config) instead of training them",
        ),
    ] = None,
    vae_seeds: Annotated[
        int,
        typer.Option(
            "--vae-seeds",
            help="also train VAE seeds 0..N-1 on the same state codes:"
            f" MODELS/{VAE_SEEDS_FILE}, {VAE_SEEDS_SUMMARY} and a models folder"
            f" MODELS/{VAE_SEEDS_DIR}/seed_<k> per seed",
        ),
    ] = 0,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
    progress: Annotated[
        bool, typer.Option("--progress/--no-progress", hidden=True, help="old name of -q")
    ] = True,
) -> None:
    """Fit the depth autoencoder, the VAE and every region former; write MODELS."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME, ready=_models_folder)
    from latentim.fit import fit_all, read_interactions
    from latentim.outputs import FIT, writing_folder
    from latentim.resume import fit_inputs, fit_is_current

    cfg = resolve_config(config, set_, seed)
    with writing_folder(out, FIT) as owned:  # lock, never delete a file fit did not write
        if data.suffix == ".npz" and data.is_file():
            from latentim.data.interactions import check_npz

            check_npz(data)
        interactions = read_interactions(data, allow_partial=allow_partial)
        _note_world(cfg, data)
        if not allow_partial and fit_is_current(out, cfg, data):
            LOG.warning(f"{out}: already fitted from this config and data; kept")
            out_dir = out
        else:
            out_dir = fit_all(
                cfg,
                interactions,
                out,
                progress=progress and not quiet,
                data_path=str(data),
                figures=figures,
                reuse_encoder=reuse_encoder,
                vae_seeds=vae_seeds,
                n_jobs=n_jobs,
            )
            owned.inputs = fit_inputs(cfg, data)
    _summary(out_dir, cfg.representation.regions.n_regions)
    result(f"models written to {out_dir}")


def _note_world(cfg: Any, data: Path) -> None:
    """Say so when the data set was collected with another world than --config describes:
    fit uses the data as collected and --config for everything it fits."""
    if data.suffix == ".npz":
        return
    from latentim.config import comparable_config
    from latentim.data.store import InteractionStore

    stored = InteractionStore.open(data).attrs.get("config", {})
    theirs = comparable_config({"seed": stored.get("seed"), "tabletop": stored.get("tabletop")})
    ours = comparable_config({"seed": cfg.seed, "tabletop": cfg.tabletop.model_dump(mode="json")})
    if theirs != ours:
        keys = sorted(
            k
            for k in set(ours["tabletop"]) | set(theirs.get("tabletop") or {})
            if (theirs.get("tabletop") or {}).get(k) != ours["tabletop"].get(k)
        )
        what = ["seed"] if theirs.get("seed") != ours["seed"] else []
        what += [f"tabletop.{k}" for k in keys]
        typer.echo(
            f"note: {data} was collected with another world ({', '.join(what)} differ from "
            "--config); fit uses the data as collected and --config for the models",
            err=True,
        )


def _summary(out_dir: Path, n_regions: int) -> None:
    """A few lines for the user: reconstruction error, elbow, the latent regions."""
    from latentim.fit import read_manifest, read_regions, read_seed_study
    from latentim.fit.figures import purity_table_markdown

    manifest = read_manifest(out_dir)
    ae = manifest["autoencoder"]
    result(
        f"autoencoder: reconstruction RMSE {100 * ae['recon_rmse_m_all']:.2f} cm"
        f" over {manifest['n_valid']} valid images"
    )
    counts = manifest["elbow"]["counts"]
    found = ", ".join(f"{m} {k}" for m, k in manifest["elbow"]["found"].items())
    if counts and found:
        result(f"elbow of the GMM log-likelihood, k = {counts[0]}..{counts[-1]}: {found}")
    usage = manifest["vae"]["latent_usage"]
    kl = ", ".join(f"{v:.3f}" for v in usage["kl_per_dim_nats"])
    result(
        f"VAE ({manifest['vae']['variant']}): KL per latent dimension {kl} nats,"
        f" {usage['n_active']} active (> {usage['threshold_nats']})"
    )
    for e in manifest["empty_regions"]:
        result(f"note: {e['method']} k = {e['n_regions']}: empty region(s), {e['reason']}")
    regions = read_regions(out_dir)
    if not regions.empty and "latent" in set(regions["method"]):
        result(purity_table_markdown(regions, "latent", n_regions))
    study = read_seed_study(out_dir, manifest)
    if study is not None:
        active = ", ".join(str(s["latent_usage"]["n_active"]) for s in study["seeds"])
        ari = study["ari"][str(n_regions)]
        result(
            f"VAE seed study, {study['n_seeds']} seeds: active dimensions {active};"
            f" ARI of the {n_regions} latent regions between seeds: mean {ari['mean']:.3f},"
            f" min {ari['min']:.3f}, max {ari['max']:.3f} ({VAE_SEEDS_SUMMARY})"
        )
    LOG.debug(f"manifest: {out_dir / MANIFEST_FILE}")


def register(app: typer.Typer) -> None:
    """Add the ``fit`` command."""
    app.command("fit")(fit)
