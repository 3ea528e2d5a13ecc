"""The flags every command shares, and the choices a flag can take.

The flag rule (docs/cli.md): a flag that two commands have means the same thing on
both, with the same short name, help and default. The Annotated aliases below are
the only definitions of the shared flags; a command takes the ones that apply to it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.main

from latentim.errors import LatentIMError
from latentim.parallel import BACKENDS

# ------------------------------------------------------------------ the shared flags
CONFIG_HELP = (
    "config: a YAML file or a bundled name (demo, thesis); `latentim config show NAME` prints it"
)
SET_HELP = "override one config value, KEY=VALUE (repeatable), e.g. --set iac.epsilon=0.2"
SEED_HELP = "root seed of every random stream (the same as --set seed=N)"
JOBS_HELP = "worker processes; 0 = one per CPU core"
QUIET_HELP = "no progress bars, no info lines; warnings, errors and results still print"
VERBOSE_HELP = "more log lines on stderr: -v debug lines of latentim, -vv of every library too"
LOG_FILE_HELP = "also append the log to FILE (a command that writes OUT logs to OUT/latentim.log)"
PLUGIN_HELP = (
    "import MODULE first, which registers your region formers and strategies (repeatable;"
    " installed latentim.plugins entry points are always imported; docs/plugins.md)"
)

ConfigOpt = Annotated[str, typer.Option("--config", "-c", help=CONFIG_HELP)]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help=SET_HELP, metavar="KEY=VALUE")]
SeedOpt = Annotated[int | None, typer.Option("--seed", help=SEED_HELP, metavar="N")]
JobsOpt = Annotated[int, typer.Option("--n-jobs", "-j", help=JOBS_HELP, metavar="N")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help=QUIET_HELP)]
ForceOpt = Annotated[
    bool, typer.Option("--force", help="replace an existing file latentim did not write")
]
VerboseOpt = Annotated[
    int, typer.Option("--verbose", "-v", count=True, help=VERBOSE_HELP, show_default=False)
]
LogFileOpt = Annotated[Path | None, typer.Option("--log-file", help=LOG_FILE_HELP, metavar="FILE")]
PluginOpt = Annotated[
    list[str] | None, typer.Option("--plugin", help=PLUGIN_HELP, metavar="MODULE")
]
DEFAULT_JOBS = 1


def out_option(what: str) -> Any:
    """``-o/--out``: where the command writes (``what`` says which kind of thing)."""
    return typer.Option("--out", "-o", help=f"where to write: {what}")


# ------------------------------------------------------------------------- choices
class FlagError(LatentIMError):
    """A flag's value was refused (exit code 2, like ConfigError).

    Not a ValueError on purpose: raised from a Typer ``parser``, it must pass through
    pydantic's validation unwrapped so that the user sees our one line.
    """


class Choice:
    """A flag whose value is one of ``choices`` (or, ``many=True``, a comma-separated
    list of them, e.g. ``fit,explore,report``). ``open_=True`` lets other names pass,
    to be checked where they are looked up (a config's own grid, a user's strategy).

    ``metavar`` lists the choices in --help; ``complete`` completes them in the shell.
    A refused value is one line: ``--method = 'x': choose pe or v``.
    """

    def __init__(
        self, flag: str, choices: Sequence[str], many: bool = False, open_: bool = False
    ) -> None:
        self.flag = flag
        self.choices = tuple(choices)
        self.many = many
        self.open = open_
        names = "|".join(self.choices) + ("|NAME" if open_ else "")
        self.metavar = f"[{names}]" + (",..." if many else "")

    def __call__(self, value: Any) -> Any:
        if value is None or isinstance(value, tuple):
            return value
        text = str(value)
        items = tuple(v.strip() for v in text.split(",") if v.strip()) if self.many else (text,)
        if not items:
            raise FlagError(f"{self.flag} = {text!r}: empty list")
        unknown = [v for v in items if v not in self.choices]
        if unknown and not self.open:
            listed = ", ".join(self.choices[:-1]) + f" or {self.choices[-1]}"
            what = f"unknown {', '.join(unknown)}; choose from" if self.many else "choose"
            raise FlagError(f"{self.flag} = {text!r}: {what} {listed}")
        return items if self.many else items[0]

    def complete(self, incomplete: str) -> list[str]:
        head, _, last = incomplete.rpartition(",") if self.many else ("", "", incomplete)
        prefix = f"{head}," if head else ""
        return [prefix + c for c in self.choices if c.startswith(last)]

    def option(self, *names: str, help: str, **kwargs: Any) -> Any:
        """The ``typer.Option`` that parses, lists and completes this choice."""
        return typer.Option(
            *names,
            parser=self,
            metavar=self.metavar,
            autocompletion=self.complete,
            help=help,
            **kwargs,
        )


# ------------------------------------------------------------- where heavy stages run
BACKEND = Choice("--backend", BACKENDS)
BackendOpt = Annotated[
    str, BACKEND.option("--backend", help="loky (local cores), dask (a cluster) or sequential")
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="Dask scheduler address, e.g. tcp://host:8786 (with --backend dask only; "
        "the connection and handshake time out after distributed.comm.timeouts.connect)",
    ),
]


# ------------------------------------------------------------------------- plug-ins
def plugin_option() -> Any:
    """``--plugin MODULE`` as a click parameter, for the commands that run a stage.

    latentim.cli.build_command adds it to each of them (with :func:`load_user_parts`
    run before the command), so that no command has to declare it.
    """
    probe = typer.Typer(add_completion=False)

    @probe.command()
    def _probe(plugin: PluginOpt = None) -> None:
        """Only its parameter is used."""

    (param,) = typer.main.get_command(probe).params
    return param


def load_user_parts(modules: Sequence[str] | None) -> None:
    """Import the installed entry points' plug-ins, then each ``--plugin MODULE``."""
    from latentim.plugins import load_entry_points, load_plugins

    load_entry_points()
    load_plugins(modules or ())
