"""``latentim fit --data DATA --out MODELS``: autoencoder, scaling, VAE, regions (6.1-6.4)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from latentim.cli.log import LOG_NAME, note_other_mujoco, result, start_logging
from latentim.cli.options import (
    DEFAULT_JOBS,
    ConfigOpt,
    JobsOpt,
    LogFileOpt,
    QuietOpt,
    SeedOpt,
    SetOpt,
    VerboseOpt,
    out_option,
)
from latentim.contract import MANIFEST_FILE, VAE_SEEDS_DIR, VAE_SEEDS_FILE, VAE_SEEDS_SUMMARY
from latentim.stages import load_config, run_fit
from latentim.stages.fit import fit_summary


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
) -> None:
    """Fit the depth autoencoder, the VAE and every region former; write MODELS."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME, ready=_models_folder, staged=True)
    cfg = load_config(config, set_, seed)
    note_other_mujoco()
    out_dir = run_fit(
        cfg,
        data,
        out,
        allow_partial=allow_partial,
        figures=figures,
        reuse_encoder=reuse_encoder,
        vae_seeds=vae_seeds,
        n_jobs=n_jobs,
        progress=not quiet,
        note=lambda text: typer.echo(text, err=True),
    )
    for line in fit_summary(out_dir, cfg.representation.regions.n_regions):
        result(line)
    result(f"models written to {out_dir}")


def register(app: typer.Typer) -> None:
    """Add the ``fit`` command."""
    app.command("fit")(fit)
