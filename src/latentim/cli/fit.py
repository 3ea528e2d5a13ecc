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
    ) -> None:
        """Fit the depth autoencoder, the VAE and every region former; write MODELS."""
        from latentim.representation.pipeline import fit_all, read_interactions

        cfg = resolve_config(config, set_)
        interactions = read_interactions(data)
        out_dir = fit_all(
            cfg, interactions, out, progress=progress, data_path=str(data), figures=figures
        )
        typer.echo(f"models written to {out_dir}")
