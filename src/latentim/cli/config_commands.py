"""``latentim config show``: print the fully resolved config."""

from __future__ import annotations

from typing import Annotated

import typer
import yaml

from latentim.cli.common import resolve_config

config_app = typer.Typer(help="Inspect configs.", no_args_is_help=True)


@config_app.command("show")
def show(
    config: Annotated[
        str, typer.Argument(help="YAML file or bundled name (demo, thesis)")
    ] = "thesis",
    set_: Annotated[list[str] | None, typer.Option("--set", help="override KEY=VALUE")] = None,
) -> None:
    """Print every value of CONFIG after defaults and overrides are applied."""
    cfg = resolve_config(config, set_)
    typer.echo(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))


def register(app: typer.Typer) -> None:
    app.add_typer(config_app, name="config")
