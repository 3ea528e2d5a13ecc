"""``latentim config show``: print the fully resolved config."""

from __future__ import annotations

from typing import Annotated

import typer
import yaml

from latentim.cli.log import start_logging
from latentim.cli.options import CONFIG_HELP, LogFileOpt, QuietOpt, SeedOpt, SetOpt, VerboseOpt
from latentim.config import ConfigError
from latentim.stages import load_config

config_app = typer.Typer(help="Inspect configs.", no_args_is_help=True)


@config_app.command("show")
def show(
    config: Annotated[
        str | None, typer.Argument(help="YAML file or bundled name (demo, thesis)")
    ] = None,
    config_opt: Annotated[
        str | None, typer.Option("--config", "-c", help=CONFIG_HELP, show_default="thesis")
    ] = None,
    set_: SetOpt = None,
    seed: SeedOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Print every value of CONFIG after defaults and overrides are applied."""
    start_logging(verbose, quiet, log_file)
    if config is not None and config_opt is not None and config != config_opt:
        raise ConfigError(f"config {config!r} and --config {config_opt!r}: give one of them")
    cfg = load_config(config or config_opt or "thesis", set_, seed)
    typer.echo(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))


def register(app: typer.Typer) -> None:
    app.add_typer(config_app, name="config")
