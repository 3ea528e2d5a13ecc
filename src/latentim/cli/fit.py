"""``latentim fit --data DATA --out MODELS``: autoencoder, scaling, VAE, regions (6.1-6.4)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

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
    ) -> None:
        """Fit the depth autoencoder, the VAE and every region former; write MODELS."""
        from latentim.outputs import FIT, writing_folder
        from latentim.representation.pipeline import fit_all, read_interactions
        from latentim.resume import fit_inputs, fit_is_current

        cfg = resolve_config(config, set_)
        with writing_folder(out, FIT) as owned:  # lock, never delete a file fit did not write
            if data.suffix == ".npz" and data.is_file():
                from latentim.data.interactions import check_npz

                check_npz(data)
            interactions = read_interactions(data, allow_partial=allow_partial)
            _note_world(cfg, data)
            if not allow_partial and fit_is_current(out, cfg, data):
                typer.echo(f"{out}: already fitted from this config and data; kept", err=True)
                out_dir = out
            else:
                out_dir = fit_all(
                    cfg, interactions, out, progress=progress, data_path=str(data), figures=figures
                )
                owned.inputs = fit_inputs(cfg, data)
        _summary(out_dir, cfg.representation.regions.n_regions)
        typer.echo(f"models written to {out_dir}")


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
    regions = pd.read_parquet(out_dir / "regions.parquet")
    if "latent" in set(regions["method"]):
        typer.echo(purity_table_markdown(regions, "latent", n_regions))
