"""The ``latentim`` command line: one Typer app; each stage registers its commands."""

from __future__ import annotations

import sys

import typer

from latentim.config import ConfigError
from latentim.errors import LatentIMError

app = typer.Typer(
    name="latentim",
    help="Intrinsically motivated exploration: IAC (Chapter 5) and LatentIM (Chapters 6-8).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)


def _register_commands() -> None:
    # Imported here so that `latentim --help` stays fast and one stage's import error
    # names that stage instead of breaking every command.
    from latentim.cli import config_commands, demo, iac

    for module in (config_commands, iac, demo):
        module.register(app)
    for name in ("data", "fit", "explore", "report", "reproduce", "sensitivity"):
        try:
            module = __import__(f"latentim.cli.{name}", fromlist=["register"])
        except ModuleNotFoundError as err:
            if err.name != f"latentim.cli.{name}":
                raise
            continue
        module.register(app)


_register_commands()


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors become one line on stderr and a non-zero exit."""
    try:
        app(args=argv, prog_name="latentim")
    except ConfigError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)
    except LatentIMError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo(
            "interrupted: everything written so far is kept; rerun the command to resume", err=True
        )
        sys.exit(130)
