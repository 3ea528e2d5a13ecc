"""The ``latentim`` command line: one Typer app; each stage registers its commands.

Streams: results and paths go to stdout; progress bars and log lines to stderr
(docs/cli.md). Every failure a user can fix is one line on stderr and exit code 2
(a bad value) or 1 (bad data), never a traceback.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Annotated

import typer

from latentim import __version__
from latentim.cli import common
from latentim.config import ConfigError
from latentim.errors import LatentIMError

app = typer.Typer(
    name="latentim",
    help="Intrinsically motivated exploration: IAC (Chapter 5) and LatentIM (Chapters 6-8).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are literal: "[m]" and "[default: x]" stay visible
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"latentim {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            "-V",
            callback=_print_version,
            is_eager=True,
            help="print the version and exit",
        ),
    ] = False,
) -> None:
    import rich

    # Progress bars draw on rich's global console: stderr, so stdout holds only results.
    rich.reconfigure(stderr=True)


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


def _fail(message: str, code: int) -> None:
    if message:  # empty: the group was called without a command and printed its help
        typer.echo(f"error: {message}", err=True)
        common.LOG.error(message, extra={"file_only": True})
    sys.exit(code)


def _usage_hint(err: typer.TyperException) -> str:
    if not err.format_message().strip():
        return ""
    ctx = getattr(err, "ctx", None)
    path = ctx.command_path if ctx is not None else "latentim"
    return f"{err.format_message()} (`{path} -h` lists the options)"


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point: user errors become one line on stderr and a non-zero exit."""
    args = sys.argv[1:] if argv is None else list(argv)
    common.COMMAND_LINE[:] = args
    start = time.perf_counter()
    code: int | None = 1
    try:
        code = app(args=args, prog_name="latentim", standalone_mode=False)
        if code == 130:
            _fail(
                "interrupted: everything written so far is kept; rerun the command to resume", 130
            )
    except (ConfigError, common.FlagError) as err:
        _fail(str(err), 2)
    except LatentIMError as err:
        _fail(str(err), 1)
    except typer.TyperException as err:  # a usage error: unknown option, missing value
        _fail(_usage_hint(err), getattr(err, "exit_code", 2))
    except typer.Abort:
        _fail("aborted", 1)
    finally:
        seconds = time.perf_counter() - start
        exc = sys.exc_info()[1]
        status = exc.code if isinstance(exc, SystemExit) else ("crashed" if exc else code or 0)
        common.LOG.info(f"finished in {seconds:.1f} s, exit {status}", extra={"file_only": True})
        common.stop_logging()
    sys.exit(code or 0)
