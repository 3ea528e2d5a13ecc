"""``latentim fit --data DATA --out MODELS``: autoencoder, scaling, VAE, regions (6.1-6.4)."""

from __future__ import annotations

from pathlib import Path

import typer

from latentim.cli.common import resolve_config


def register(app: typer.Typer) -> None:
    """Add the ``fit`` command."""

    @app.command("fit")
    def fit(
        data: Path = typer.Option(..., "--data", help="data set: a Zarr store or an .npz"),
        out: Path = typer.Option(..., "--out", help="models folder to write"),
        config: str = typer.Option(None, "--config", help="config file or bundled name"),
        set_: list[str] = typer.Option(None, "--set", help="override KEY=VALUE (repeatable)"),
        progress: bool = typer.Option(True, "--progress/--no-progress"),
        figures: bool = typer.Option(True, "--figures/--no-figures"),
        allow_partial: bool = typer.Option(
            False, "--allow-partial", help="fit on the finished chunks of an unfinished collection"
        ),
        reuse_encoder: Path = typer.Option(
            None,
            "--reuse-encoder",
            help="take the autoencoder and state codes of this models folder (same data,"
            " seed and autoencoder config) instead of training them",
        ),
        vae_seeds: int = typer.Option(
            0,
            "--vae-seeds",
            help="also train VAE seeds 0..N-1 on the same state codes: MODELS/vae_seeds.json,"
            " vae_seeds.md and a models folder MODELS/vae_seeds/seed_<k> per seed",
        ),
    ) -> None:
        """Fit the depth autoencoder, the VAE and every region former; write MODELS."""
        from latentim.representation.pipeline import fit_all, read_interactions

        cfg = resolve_config(config, set_)
        interactions = read_interactions(data, allow_partial=allow_partial)
        out_dir = fit_all(
            cfg,
            interactions,
            out,
            progress=progress,
            data_path=str(data),
            figures=figures,
            reuse_encoder=reuse_encoder,
            vae_seeds=vae_seeds,
        )
        _summary(out_dir, cfg.representation.regions.n_regions)
        typer.echo(f"models written to {out_dir}")


def _summary(out_dir: Path, n_regions: int) -> None:
    """A few lines for the user: reconstruction error, elbow, the latent regions."""
    import json

    import pandas as pd

    from latentim.analysis.representation_figures import purity_table_markdown

    manifest = json.loads((out_dir / "manifest.json").read_text())
    ae = manifest["autoencoder"]
    typer.echo(
        f"autoencoder: reconstruction RMSE {100 * ae['recon_rmse_m_all']:.2f} cm"
        f" over {manifest['n_valid']} valid images"
    )
    counts = manifest["elbow"]["counts"]
    found = ", ".join(f"{m} {k}" for m, k in manifest["elbow"]["found"].items())
    if counts and found:
        typer.echo(f"elbow of the GMM log-likelihood, k = {counts[0]}..{counts[-1]}: {found}")
    usage = manifest["vae"]["latent_usage"]
    kl = ", ".join(f"{v:.3f}" for v in usage["kl_per_dim_nats"])
    typer.echo(
        f"VAE ({manifest['vae']['variant']}): KL per latent dimension {kl} nats,"
        f" {usage['n_active']} active (> {usage['threshold_nats']})"
    )
    for e in manifest["empty_regions"]:
        typer.echo(f"note: {e['method']} k = {e['n_regions']}: empty region(s), {e['reason']}")
    regions = pd.read_parquet(out_dir / "regions.parquet")
    if "latent" in set(regions["method"]):
        typer.echo(purity_table_markdown(regions, "latent", n_regions))
    if "vae_seed_study" in manifest:
        study = json.loads((out_dir / manifest["vae_seed_study"]["file"]).read_text())
        active = ", ".join(str(s["latent_usage"]["n_active"]) for s in study["seeds"])
        ari = study["ari"][str(n_regions)]
        typer.echo(
            f"VAE seed study, {study['n_seeds']} seeds: active dimensions {active};"
            f" ARI of the {n_regions} latent regions between seeds: mean {ari['mean']:.3f},"
            f" min {ari['min']:.3f}, max {ari['max']:.3f} (vae_seeds.md)"
        )
